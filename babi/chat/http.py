"""What the network chat backends share: one httpx client, error mapping, the persona.

Every way a server can fail (refused, too slow, HTTP error, not JSON, wrong JSON) comes
out as one `ChatError` with a message that says which, so `FallbackChat` has a single
thing to catch and the log line says what to fix.
"""

from __future__ import annotations

import asyncio
import json
from collections.abc import Sequence
from typing import Any

import httpx

from babi.chat.backend import Turn, chat_messages
from babi.config import PERSONA
from babi.errors import ChatError, ConfigError


def make_http_client(timeout_s: float = 4.0) -> httpx.AsyncClient:
    """The client all chat backends of a daemon can share (keep-alive, one pool)."""
    return httpx.AsyncClient(timeout=httpx.Timeout(timeout_s), follow_redirects=False)


_NOT_JSON = object()


def _parse_json(body: bytes) -> Any:
    try:
        return json.loads(body)
    except (ValueError, RecursionError):
        return _NOT_JSON


class HttpChat:
    """Base of the JSON-over-HTTP backends; subclasses say where to POST and how to read."""

    name = "http"
    path = ""

    def __init__(
        self,
        base_url: str,
        model: str,
        *,
        client: httpx.AsyncClient | None = None,
        timeout_s: float = 4.0,
        persona: str = PERSONA,
        history_turns: int = 6,
        max_tokens: int = 120,
        temperature: float = 0.7,
        max_reply_bytes: int = 256 * 1024,
    ) -> None:
        if not base_url:
            raise ConfigError(f"{self.name} chat backend needs chat.base_url")
        if not model:
            raise ConfigError(f"{self.name} chat backend needs chat.model")
        self.base_url = base_url.rstrip("/")
        self.url = self.base_url + self.path
        self.model = model
        self.timeout_s = timeout_s
        self.persona = persona
        self.history_turns = history_turns
        self.max_tokens = max_tokens
        self.temperature = temperature
        self.max_reply_bytes = max_reply_bytes
        self._owns_client = client is None
        self._client = client if client is not None else make_http_client(timeout_s)

    def _headers(self) -> dict[str, str]:
        return {}

    def _body(self, messages: list[dict[str, str]]) -> dict[str, Any]:
        raise NotImplementedError

    def _content(self, data: Any) -> Any:
        raise NotImplementedError

    async def reply(self, text: str, history: Sequence[Turn] = ()) -> str:
        """The server's answer within `timeout_s` in all (headers, body and parsing), or `ChatError`.

        The body is read as a stream and given up at `max_reply_bytes`, and parsed on a
        thread: a huge or hostile answer can neither fill memory nor stall the loop, and an
        answer that is complete only after the deadline is not used."""
        messages = chat_messages(self.persona, history, text, self.history_turns)
        loop = asyncio.get_running_loop()
        deadline = loop.time() + self.timeout_s
        late = ChatError(f"{self.name} at {self.url} did not answer within {self.timeout_s:g} s")
        try:
            async with asyncio.timeout_at(deadline):
                status, body = await self._post(messages)
                if status != 200:
                    raise ChatError(
                        f"{self.name} at {self.url} answered HTTP {status}: {body[:200].decode(errors='replace')!r}"
                    )
                data = await asyncio.to_thread(_parse_json, body)
        except TimeoutError:
            raise late from None
        except httpx.TimeoutException:
            raise late from None
        except httpx.HTTPError as exc:
            raise ChatError(f"cannot reach {self.name} at {self.url}: {type(exc).__name__}: {exc}") from None
        if loop.time() > deadline:
            raise late  # the loop was held up past the deadline: the answer came too late
        if data is _NOT_JSON:
            raise ChatError(f"{self.name} at {self.url} answered non-JSON: {body[:200].decode(errors='replace')!r}")
        try:
            content = self._content(data)
        except (KeyError, IndexError, TypeError):
            content = None
        if not isinstance(content, str) or not content.strip():
            raise ChatError(f"{self.name} at {self.url} answered JSON without a reply text: {str(data)[:200]!r}")
        return content.strip()

    async def _post(self, messages: list[dict[str, str]]) -> tuple[int, bytes]:
        limit = self.max_reply_bytes
        too_big = ChatError(
            f"{self.name} at {self.url} answered more than {limit // 1024} KiB; not read further (chat.max_reply_kb)"
        )
        async with self._client.stream(
            "POST", self.url, json=self._body(messages), headers=self._headers(), timeout=self.timeout_s
        ) as response:
            length = response.headers.get("content-length", "")
            if length.isdigit() and int(length) > limit:
                raise too_big
            body = bytearray()
            async for chunk in response.aiter_bytes():
                body += chunk
                if len(body) > limit:
                    raise too_big
            return response.status_code, bytes(body)

    async def aclose(self) -> None:
        if self._owns_client:
            await self._client.aclose()

    def __repr__(self) -> str:
        return f"{type(self).__name__}(url={self.url!r}, model={self.model!r})"
