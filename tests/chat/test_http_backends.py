"""OpenAIChat and OllamaChat against real servers on loopback: request shape and errors."""

from __future__ import annotations

import httpx
import pytest

from babi.chat import PERSONA, ChatHistory, OllamaChat, OpenAIChat, Turn, make_http_client
from babi.errors import ChatError, ConfigError

KEY_ENV = "BABI_TEST_CHAT_KEY"
SECRET = "sk-test-0123456789-very-secret"


async def test_openai_request_shape(chat_server, monkeypatch):
    monkeypatch.setenv(KEY_ENV, SECRET)
    server = await chat_server()
    history = ChatHistory(max_turns=2)
    for i in range(4):
        history.add(f"question {i}", f"answer {i}")
    chat = OpenAIChat(server.base_url, "tiny-model", api_key_env=KEY_ENV, timeout_s=2.0, history_turns=2)
    try:
        answer = await chat.reply("Can I chat with you?", list(history))
    finally:
        await chat.aclose()
    assert answer == "openai says: you said 'Can I chat with you?'"
    path, headers, body = server.requests[0]
    assert path == "/v1/chat/completions"
    assert headers["Authorization"] == f"Bearer {SECRET}"
    assert body["model"] == "tiny-model"
    assert body["stream"] is False
    assert body["messages"] == [
        {"role": "system", "content": PERSONA},
        {"role": "user", "content": "question 2"},
        {"role": "assistant", "content": "answer 2"},
        {"role": "user", "content": "question 3"},
        {"role": "assistant", "content": "answer 3"},
        {"role": "user", "content": "Can I chat with you?"},
    ]


async def test_openai_key_never_in_repr_or_attributes(monkeypatch):
    monkeypatch.setenv(KEY_ENV, SECRET)
    chat = OpenAIChat("http://127.0.0.1:9/v1/", "m", api_key_env=KEY_ENV)
    try:
        assert SECRET not in repr(chat)
        assert all(SECRET not in repr(v) for v in vars(chat).values() if not isinstance(v, httpx.AsyncClient))
        assert chat.url == "http://127.0.0.1:9/v1/chat/completions"
    finally:
        await chat.aclose()


async def test_openai_without_key_sends_no_auth(chat_server):
    server = await chat_server()
    async with make_http_client(2.0) as client:
        chat = OpenAIChat(server.base_url, "local", client=client)
        await chat.reply("hi")
        await chat.aclose()
        assert not client.is_closed, "a shared client belongs to its owner"
    assert "Authorization" not in server.requests[0][1]


def test_openai_missing_key_variable_is_config_error(monkeypatch):
    monkeypatch.delenv(KEY_ENV, raising=False)
    with pytest.raises(ConfigError, match=KEY_ENV):
        OpenAIChat("http://127.0.0.1:1", "m", api_key_env=KEY_ENV)


def test_missing_url_or_model_is_config_error():
    with pytest.raises(ConfigError, match="chat.base_url"):
        OllamaChat("", "m")
    with pytest.raises(ConfigError, match="chat.model"):
        OllamaChat("http://127.0.0.1:1", "")


async def test_ollama_request_shape_and_shared_client(chat_server):
    server = await chat_server()
    async with make_http_client(2.0) as client:
        chat = OllamaChat(server.base_url + "/", "llama3.2:1b", client=client, history_turns=1)
        other = OpenAIChat(server.base_url, "x", client=client)
        answer = await chat.reply("Are you happy?", [Turn("a", "b")])
        await other.reply("hello")
    assert answer == "ollama says: you said 'Are you happy?'"
    path, headers, body = server.requests[0]
    assert path == "/api/chat"
    assert body["stream"] is False
    assert body["model"] == "llama3.2:1b"
    assert body["messages"][0] == {"role": "system", "content": PERSONA}
    assert body["messages"][1:] == [
        {"role": "user", "content": "a"},
        {"role": "assistant", "content": "b"},
        {"role": "user", "content": "Are you happy?"},
    ]
    assert "Authorization" not in headers
    assert server.requests[1][0] == "/v1/chat/completions"


@pytest.mark.parametrize(
    ("mode", "message"),
    [
        ("text", "non-JSON"),
        ("shape", "without a reply text"),
        ("empty", "without a reply text"),
        ("http500", "HTTP 500"),
    ],
)
@pytest.mark.parametrize("backend", [OpenAIChat, OllamaChat])
async def test_garbage_answers_raise_chat_error(chat_server, backend, mode, message):
    server = await chat_server()
    server.mode = mode
    chat = backend(server.base_url, "m", timeout_s=2.0)
    try:
        with pytest.raises(ChatError, match=message):
            await chat.reply("hello")
    finally:
        await chat.aclose()


async def test_dead_and_slow_servers_raise_chat_error(chat_server, dead_url):
    chat = OllamaChat(dead_url, "m", timeout_s=1.0)
    with pytest.raises(ChatError, match="cannot reach"):
        await chat.reply("hello")
    await chat.aclose()
    server = await chat_server()
    server.mode = "slow"
    chat = OpenAIChat(server.base_url, "m", timeout_s=0.2)
    with pytest.raises(ChatError, match="within 0.2 s"):
        await chat.reply("hello")
    await chat.aclose()
