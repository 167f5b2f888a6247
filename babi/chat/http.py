"""What the network chat backends share: one httpx client, error mapping, the persona.

Every way a server can fail (refused, too slow, HTTP error, not JSON, wrong JSON) comes
out as one `ChatError` with a message that says which, so `FallbackChat` has a single
thing to catch and the log line says what to fix.
"""

from __future__ import annotations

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
        self._owns_client = client is None
        self._client = client if client is not None else make_http_client(timeout_s)

    def _headers(self) -> dict[str, str]:
        return {}

    def _body(self, messages: list[dict[str, str]]) -> dict[str, Any]:
        raise NotImplementedError

    def _content(self, data: Any) -> Any:
        raise NotImplementedError

    async def reply(self, text: str, history: Sequence[Turn] = ()) -> str:
        messages = chat_messages(self.persona, history, text, self.history_turns)
        try:
            response = await self._client.post(
                self.url,
                json=self._body(messages),
                headers=self._headers(),
                timeout=self.timeout_s,
            )
        except httpx.TimeoutException:
            raise ChatError(f"{self.name} at {self.url} did not answer within {self.timeout_s:g} s") from None
        except httpx.HTTPError as exc:
            raise ChatError(f"cannot reach {self.name} at {self.url}: {type(exc).__name__}: {exc}") from None
        if response.status_code != 200:
            raise ChatError(f"{self.name} at {self.url} answered HTTP {response.status_code}: {response.text[:200]!r}")
        try:
            data = response.json()
        except (json.JSONDecodeError, UnicodeDecodeError):
            raise ChatError(f"{self.name} at {self.url} answered non-JSON: {response.text[:200]!r}") from None
        try:
            content = self._content(data)
        except (KeyError, IndexError, TypeError):
            content = None
        if not isinstance(content, str) or not content.strip():
            raise ChatError(f"{self.name} at {self.url} answered JSON without a reply text: {str(data)[:200]!r}")
        return content.strip()

    async def aclose(self) -> None:
        if self._owns_client:
            await self._client.aclose()

    def __repr__(self) -> str:
        return f"{type(self).__name__}(url={self.url!r}, model={self.model!r})"
