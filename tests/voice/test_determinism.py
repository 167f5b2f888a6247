"""One clip, one result: in any order, paced or fast, through the daemon or standalone (issue 10).

What made vosk's results vary was Kaldi's dither drawing from the C library's global
``rand()`` (babi.voice.asr.decoding_dir); these tests would catch it coming back, and any
other state shared between utterances or threads.
"""

from __future__ import annotations

import asyncio
import json
import random
import wave
from pathlib import Path

from babi.voice.asr import AsrConfig, Recognizer
from babi.voice.capture import PcmBufferSource
from babi.voice.capture.source import SAMPLE_RATE
from babi.voice.frontend import VoiceFrontEnd
from babi.voice.record import record_from
from tests.conftest import babi

from .support import clip, needs_espeak

pytestmark = needs_espeak

CLIPS = [
    ("come on", "en-us", 160, None),
    ("babi dance please", "en-gb", 170, 10.0),
    ("is the shop open today", "en+f3", 140, None),
    ("open up", "en-us", 175, 10.0),
]


def _clip(i: int) -> bytes:
    text, voice, rate, snr = CLIPS[i]
    return clip(text, voice, rate, snr, seed=i).pcm


def _key(records: list[dict]) -> tuple:
    return tuple((r["text"], r["intent"], r["command"], r["end_reason"]) for r in records)


async def _decode(rec: Recognizer, pcm: bytes) -> list[tuple[str, float]]:
    await rec.begin()
    for i in range(0, len(pcm), 960):
        await rec.accept(pcm[i : i + 960])
    readings = await rec.finish_grammar()
    await rec.finish_free()
    return [(r.text, r.score) for r in readings]


async def test_a_clip_decodes_to_the_same_scores_after_other_decodes_and_beside_them(model_path: Path) -> None:
    """Pure recognizer: the n-best scores, not just the text, are equal to the last digit."""
    config = AsrConfig(model_path=model_path)
    grammar = VoiceFrontEnd(PcmBufferSource(b""), on_heard=lambda h: asyncio.sleep(0)).grammar
    pcm = _clip(0)
    async with Recognizer(config, grammar, alternatives=10) as rec:
        first = await _decode(rec, pcm)
        await _decode(rec, _clip(2))
        await _decode(rec, _clip(1))
        again = await _decode(rec, pcm)
        async with Recognizer(config, grammar, alternatives=10) as other:
            beside = await asyncio.gather(_decode(rec, pcm), _decode(other, pcm))
    assert first == again == beside[0] == beside[1]
    assert first and first[0][0] == "come on"


async def _standalone(pcm: bytes, model_path: Path) -> tuple:
    records: list[dict] = []

    async def on_heard(heard) -> None:
        records.append(json.loads(record_from(heard, paced=False).as_json()))

    await VoiceFrontEnd(
        PcmBufferSource(pcm, realtime=False), asr_config=AsrConfig(model_path=model_path), on_heard=on_heard
    ).run()
    return _key(records)


def _wav(path: Path, pcm: bytes) -> Path:
    with wave.open(str(path), "wb") as w:
        w.setnchannels(1)
        w.setsampwidth(2)
        w.setframerate(SAMPLE_RATE)
        w.writeframes(pcm)
    return path


def test_each_clip_gives_one_result_ten_times_shuffled_both_modes_daemon_and_standalone(
    model_path: Path, emulator, daemon_factory, tmp_path: Path
) -> None:
    # Half duplex off: a clip heard while the previous clip's reply still plays would be
    # dropped on purpose, which is timing, not recognition.
    daemon = daemon_factory("--port", emulator.pty, config="[voice]\nhalf_duplex = false\n")
    wavs = [_wav(tmp_path / f"clip{i}.wav", _clip(i)) for i in range(len(CLIPS))]
    runs = [(i, fast) for i in range(len(CLIPS)) for fast in [True] * 5 + [False] * 5]
    random.Random(10).shuffle(runs)
    results: dict[int, set[tuple]] = {i: set() for i in range(len(CLIPS))}
    for i, fast in runs:
        args = ["listen", str(wavs[i]), "--json", "--socket", str(daemon.socket)] + (["--fast"] if fast else [])
        out = babi(*args, timeout=120)
        assert out.returncode == 0, out.stderr
        results[i].add(_key([json.loads(line) for line in out.stdout.splitlines()]))
    order = [i for i in range(len(CLIPS)) for _ in range(10)]
    random.Random(11).shuffle(order)
    for i in order:
        results[i].add(asyncio.run(_standalone(_clip(i), model_path)))
    assert all(len(r) == 1 for r in results.values()), results
    heard = {CLIPS[i][0]: next(iter(r)) for i, r in results.items()}
    assert heard["come on"][0][1:3] == ("command", "come_on")
    # The near-miss never moves the body (a false stop moves nothing).
    assert heard["is the shop open today"][0][2] in (None, "stop")
