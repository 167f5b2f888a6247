"""FallbackChat: dead, slow and garbage servers -> the built-in answers in time, logged once."""

from __future__ import annotations

import asyncio
import logging
import time

import pytest

from babi.chat import ChatConfig, FallbackChat, OllamaChat, OpenAIChat, create_backend
from babi.chat.builtin import JOKES

TIMEOUT = 0.3
REQUESTS = 4


def _warnings(caplog) -> list[str]:
    return [r.getMessage() for r in caplog.records if r.name == "babi.chat.fallback" and r.levelno == logging.WARNING]


async def _ask_many(chat: FallbackChat) -> list[tuple[str, float]]:
    out = []
    for _ in range(REQUESTS):
        t0 = time.monotonic()
        answer = await chat.reply("Can I chat with you?")
        out.append((answer, time.monotonic() - t0))
    return out


@pytest.mark.parametrize("mode", ["dead", "slow", "text", "shape", "http500"])
@pytest.mark.parametrize("backend", [OpenAIChat, OllamaChat])
async def test_failing_server_gets_builtin_answer_in_time_logged_once(chat_server, dead_url, caplog, backend, mode):
    caplog.set_level(logging.DEBUG, logger="babi.chat")
    if mode == "dead":
        url = dead_url
    else:
        server = await chat_server()
        server.mode = mode
        url = server.base_url
    # retry_s=0: every request really goes to the failing server first.
    chat = FallbackChat(backend(url, "m", timeout_s=TIMEOUT), timeout_s=TIMEOUT, retry_s=0)
    try:
        results = await _ask_many(chat)
    finally:
        await chat.aclose()
    for answer, elapsed in results:
        assert answer == "Of course you can!"
        assert elapsed < TIMEOUT + 0.5
    warnings = _warnings(caplog)
    assert len(warnings) == 1, warnings
    assert "failed" in warnings[0] and backend.name in warnings[0]
    assert chat.failing and chat.failures == REQUESTS
    if mode != "dead":
        assert len(server.requests) == REQUESTS


async def test_outer_deadline_holds_even_if_primary_ignores_its_timeout(caplog):
    class Stuck:
        name = "stuck"

        async def reply(self, text, history=()):
            await asyncio.sleep(30)
            return "never"

        async def aclose(self):
            return None

    chat = FallbackChat(Stuck(), timeout_s=TIMEOUT)
    t0 = time.monotonic()
    assert await chat.reply("Are you happy?") == "I am very happy to meet you."
    assert time.monotonic() - t0 < TIMEOUT + 0.5
    assert f"no answer within {TIMEOUT:g} s" in _warnings(caplog)[0]


async def test_recovery_logged_once_and_primary_answers_again(chat_server, caplog):
    caplog.set_level(logging.WARNING, logger="babi.chat")
    server = await chat_server()
    server.mode = "http500"
    chat = FallbackChat(OllamaChat(server.base_url, "m", timeout_s=1.0), timeout_s=1.0, retry_s=0)
    try:
        for _ in range(3):
            assert await chat.reply("tell me a joke") in JOKES
        server.mode = "ok"
        answers = [await chat.reply("hello") for _ in range(3)]
    finally:
        await chat.aclose()
    assert answers == ["ollama says: you said 'hello'"] * 3
    warnings = _warnings(caplog)
    assert len(warnings) == 2, warnings
    assert "failed" in warnings[0] and "HTTP 500" in warnings[0]
    assert "recovered after 3 request(s)" in warnings[1]
    assert not chat.failing


async def test_while_failing_the_primary_is_skipped_until_retry(chat_server):
    server = await chat_server()
    server.mode = "slow"
    chat = FallbackChat(OpenAIChat(server.base_url, "m", timeout_s=TIMEOUT), timeout_s=TIMEOUT, retry_s=60)
    try:
        await chat.reply("hi")
        t0 = time.monotonic()
        for _ in range(5):
            assert await chat.reply("What is your name?")
        skipped_elapsed = time.monotonic() - t0
    finally:
        await chat.aclose()
    assert len(server.requests) == 1
    assert skipped_elapsed < TIMEOUT, "skipped requests must not wait for the dead primary"


async def test_create_backend_wraps_network_backends(chat_server):
    server = await chat_server()
    config = ChatConfig(backend="ollama", base_url=server.base_url, model="m", timeout_s=1.0)
    chat = create_backend(config)
    try:
        assert isinstance(chat, FallbackChat)
        assert chat.name == "ollama+builtin"
        assert await chat.reply("hello") == "ollama says: you said 'hello'"
    finally:
        await chat.aclose()
