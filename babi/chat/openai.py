"""An OpenAI-compatible chat backend: OpenAI itself, llama.cpp's server, vLLM, LM Studio.

The key is read from the environment variable named in config (``chat.api_key_env``)
at each request and goes only into the Authorization header: it is never kept on the
object, so no repr, log line or traceback can show it.
"""

from __future__ import annotations

import os
from typing import Any

from babi.chat.http import HttpChat
from babi.errors import ChatError, ConfigError


class OpenAIChat(HttpChat):
    """POST ``{base_url}/v1/chat/completions`` (config ``chat.backend = "openai"``)."""

    name = "openai"
    path = "/v1/chat/completions"

    def __init__(self, base_url: str, model: str, *, api_key_env: str | None = None, **kwargs: Any) -> None:
        base_url = base_url.rstrip("/")
        if base_url.endswith("/v1"):
            base_url = base_url[: -len("/v1")]
        super().__init__(base_url, model, **kwargs)
        self.api_key_env = api_key_env or None
        if self.api_key_env is not None and not os.environ.get(self.api_key_env):
            raise ConfigError(
                f"names the environment variable {self.api_key_env!r}, which is not set (or empty)",
                key="chat.api_key_env",
            )

    def _headers(self) -> dict[str, str]:
        if self.api_key_env is None:
            return {}
        key = os.environ.get(self.api_key_env)
        if not key:
            raise ChatError(f"environment variable {self.api_key_env!r} (chat.api_key_env) is no longer set")
        return {"Authorization": f"Bearer {key}"}

    def _body(self, messages: list[dict[str, str]]) -> dict[str, Any]:
        return {
            "model": self.model,
            "messages": messages,
            "max_tokens": self.max_tokens,
            "temperature": self.temperature,
            "stream": False,
        }

    def _content(self, data: Any) -> Any:
        return data["choices"][0]["message"]["content"]
