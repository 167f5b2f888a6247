"""How fast babi decides what an utterance is, and how soon a failing chat still answers.

1. Intent matching (target: p99 far below the daemon's 20 ms request-to-first-code
   budget): matches a corpus of utterances (the thesis' dialogue 6.2, in English and
   Chinese, plus generated sentences of 3-30 words with and without command phrases)
   and reports the latency distribution per call.
2. Chat fallback (target: every answer within chat.timeout_s + 0.5 s): real aiohttp
   servers on 127.0.0.1 that are dead, slow, or answer garbage; FallbackChat over
   OpenAIChat with retry_s = 0 so every request really hits the failing server.

    python benchmarks/intents_and_chat.py [--n 20000] [--requests 10] [--timeout 0.5]
"""

from __future__ import annotations

import argparse
import asyncio
import logging
import random
import socket
import statistics
import time

from aiohttp import web
from tqdm import tqdm

from babi.chat import FallbackChat, OpenAIChat
from babi.intents import DEFAULT_COMMANDS, IntentMatcher

THESIS_EN = [
    "Open.",
    "Can I chat with you?",
    "Are you happy?",
    "Sing please!",
    "Dance please!",
    "Please tell me how to cook the braised pork?",
    "What is Newton's first law?",
    "Tell me a joke.",
]
THESIS_ZH = [
    "打开。",
    "我能和你聊天吗!",
    "你高兴吗?",
    "唱个歌吧!",
    "跳个舞吧!",
    "红烧肉怎么做?",
    "牛顿第一定律是什么?",
    "说个笑话。",
]
WORDS = [
    "the",
    "robot",
    "please",
    "could",
    "you",
    "now",
    "and",
    "then",
    "a",
    "little",
    "box",
    "happy",
    "tell",
    "me",
    "about",
    "why",
    "where",
    "is",
    "my",
    "friend",
    "today",
    "we",
    "are",
    "going",
    "to",
    "play",
    "in",
    "the",
    "garden",
    "with",
    "music",
]
PHRASES = ["open", "dance", "turn around", "don't open", "stop", "come here", "sing a song"]


def corpus(n: int, rng: random.Random) -> list[tuple[IntentMatcher, str]]:
    en, zh = IntentMatcher(DEFAULT_COMMANDS, "en"), IntentMatcher(DEFAULT_COMMANDS, "zh")
    items = [(en, t) for t in THESIS_EN] + [(zh, t) for t in THESIS_ZH]
    while len(items) < n:
        words = rng.choices(WORDS, k=rng.randint(3, 30))
        if rng.random() < 0.5:
            words.insert(rng.randrange(len(words) + 1), rng.choice(PHRASES))
        items.append((en, " ".join(words).capitalize() + rng.choice([".", "?", "!", ""])))
    return items


def bench_intents(n: int) -> None:
    items = corpus(n, random.Random(1))
    for matcher, text in items[:200]:
        matcher.match(text)
    times: list[float] = []
    best: list[float] = []
    commands = 0
    for matcher, text in tqdm(items, desc="intent match", unit="utt", mininterval=0.5):
        runs = []
        for _ in range(3):
            t0 = time.perf_counter_ns()
            intent = matcher.match(text)
            runs.append((time.perf_counter_ns() - t0) / 1000)
        times.append(runs[0])
        best.append(min(runs))
        commands += intent.kind == "command"
    # First call per utterance: what the daemon sees, including this machine's scheduling
    # noise; best of 3: the matcher's own cost.
    for label, values in (("first call", times), ("best of 3 ", best)):
        values.sort()
        q = statistics.quantiles(values, n=100)
        print(
            f"intent match, {label}, {len(values)} utterances ({commands} commands): "
            f"median {q[49]:.1f} us, p90 {q[89]:.1f} us, p99 {q[98]:.1f} us, max {values[-1]:.1f} us "
            f"(p99 = {q[98] / 20000:.2%} of the 20 ms budget)"
        )


async def serve(mode: str) -> tuple[web.AppRunner, str]:
    async def handle(request: web.Request) -> web.StreamResponse:
        await request.read()
        if mode == "slow":
            await asyncio.sleep(30)
        if mode == "garbage":
            return web.Response(text="<html>oops</html>")
        if mode == "http500":
            return web.Response(status=500, text="boom")
        return web.json_response({"choices": [{"message": {"content": "fine"}}]})

    app = web.Application()
    app.router.add_post("/v1/chat/completions", handle)
    runner = web.AppRunner(app, shutdown_timeout=0.5)
    await runner.setup()
    site = web.TCPSite(runner, "127.0.0.1", 0)
    await site.start()
    host, port = runner.addresses[0][:2]
    return runner, f"http://{host}:{port}"


async def bench_fallback(requests: int, timeout: float) -> None:
    for mode in ("ok", "dead", "slow", "garbage", "http500"):
        runner = None
        if mode == "dead":
            with socket.socket() as sock:
                sock.bind(("127.0.0.1", 0))
                url = f"http://127.0.0.1:{sock.getsockname()[1]}"
        else:
            runner, url = await serve(mode)
        chat = FallbackChat(OpenAIChat(url, "m", timeout_s=timeout), timeout_s=timeout, retry_s=0)
        times = []
        answers = set()
        try:
            for _ in tqdm(range(requests), desc=f"chat {mode:8}", unit="req", leave=False):
                t0 = time.perf_counter()
                answers.add(await chat.reply("Are you happy?"))
                times.append(time.perf_counter() - t0)
        finally:
            await chat.aclose()
            if runner is not None:
                await runner.cleanup()
        worst = max(times)
        verdict = "OK" if worst <= timeout + 0.5 else "OVER"
        print(
            f"chat {mode:8}: median {statistics.median(times) * 1000:7.1f} ms, "
            f"max {worst * 1000:7.1f} ms (limit {(timeout + 0.5) * 1000:.0f} ms: {verdict}); "
            f"answers {sorted(answers)}"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=20000, help="utterances to match")
    parser.add_argument("--requests", type=int, default=10, help="chat requests per server kind")
    parser.add_argument("--timeout", type=float, default=0.5, help="chat.timeout_s")
    args = parser.parse_args()
    logging.getLogger("babi.chat").setLevel(logging.ERROR)  # the one WARNING per server is expected
    bench_intents(args.n)
    asyncio.run(bench_fallback(args.requests, args.timeout))


if __name__ == "__main__":
    main()
