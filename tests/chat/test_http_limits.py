"""A chat server's answer is bounded in size and in time, and parsed off the loop."""

from __future__ import annotations

import asyncio
import time
from collections.abc import Iterator

import httpx
import pytest

from babi.chat.builtin import BuiltinResponder
from babi.chat.fallback import FallbackChat
from babi.chat.openai import OpenAIChat
from babi.errors import ChatError
from tests.support.faulty_chat import FaultyChatServer, refused_url


@pytest.fixture
def server() -> Iterator[FaultyChatServer]:
    s = FaultyChatServer(slow_s=1.5)
    yield s
    s.close()


def chat(url: str, *, timeout_s: float = 0.6, max_reply_bytes: int = 64 * 1024) -> OpenAIChat:
    return OpenAIChat(url, "m", timeout_s=timeout_s, max_reply_bytes=max_reply_bytes)


async def test_a_huge_answer_is_not_read_past_the_limit(server: FaultyChatServer) -> None:
    server.mode = "huge"
    backend = chat(server.url, timeout_s=10)
    try:
        with pytest.raises(ChatError, match="more than 64 KiB"):
            await backend.reply("hello")
    finally:
        await backend.aclose()
    await asyncio.sleep(0.2)
    assert server.bytes_sent < 20 * 1024 * 1024, f"{server.bytes_sent} bytes went out before the client hung up"


async def test_an_answer_that_completes_after_the_deadline_is_not_used(server: FaultyChatServer) -> None:
    server.mode = "trickle"  # each piece well within httpx's read timeout, the whole past the deadline
    backend = chat(server.url, timeout_s=0.6)
    loop = asyncio.get_running_loop()
    start = loop.time()
    try:
        with pytest.raises(ChatError, match="did not answer within 0.6 s"):
            await backend.reply("hello")
    finally:
        await backend.aclose()
    assert loop.time() - start < 1.2


async def test_a_loop_held_up_past_the_deadline_does_not_let_a_late_answer_through(server: FaultyChatServer) -> None:
    server.mode, server.slow_s = "slow", 0.15
    backend = chat(server.url, timeout_s=0.3)

    async def hold_the_loop() -> None:
        await asyncio.sleep(0.1)
        time.sleep(0.5)  # another part blocks the loop while the answer arrives, before the deadline

    try:
        holder = asyncio.create_task(hold_the_loop())
        with pytest.raises(ChatError, match="did not answer within"):
            await backend.reply("hello")
        await holder
    finally:
        await backend.aclose()


@pytest.mark.parametrize(("mode", "message"), [("deep", "non-JSON"), ("garbage", "non-JSON"), ("http500", "HTTP 500")])
async def test_bad_answers_are_chat_errors(server: FaultyChatServer, mode: str, message: str) -> None:
    server.mode = mode
    backend = chat(server.url, timeout_s=5)
    try:
        with pytest.raises(ChatError, match=message):
            await backend.reply("hello")
    finally:
        await backend.aclose()


@pytest.mark.parametrize("mode", ["refused", "hang", "slow", "http500", "garbage", "huge", "trickle", "deep"])
async def test_the_fallback_answers_within_the_deadline_whatever_the_server_does(
    server: FaultyChatServer, mode: str
) -> None:
    server.mode = mode
    url = refused_url() if mode == "refused" else server.url
    timeout_s = 0.6
    async with httpx.AsyncClient() as client:
        primary = OpenAIChat(url, "m", client=client, timeout_s=timeout_s, max_reply_bytes=64 * 1024)
        fallback = FallbackChat(primary, BuiltinResponder(), timeout_s=timeout_s, retry_s=0)
        loop = asyncio.get_running_loop()
        start = loop.time()
        answer = await fallback.reply("tell me a joke")
        took = loop.time() - start
    assert answer and "LLM" not in answer and fallback.failing
    assert took <= timeout_s + 0.5, f"{mode}: the fallback answered after {took:.2f} s"
