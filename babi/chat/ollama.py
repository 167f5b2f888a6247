"""An Ollama chat backend, for a local model on the dock host or the LAN."""

from __future__ import annotations

from typing import Any

from babi.chat.http import HttpChat


class OllamaChat(HttpChat):
    """POST ``{base_url}/api/chat`` with ``stream: false`` (config ``chat.backend = "ollama"``)."""

    name = "ollama"
    path = "/api/chat"

    def _body(self, messages: list[dict[str, str]]) -> dict[str, Any]:
        return {
            "model": self.model,
            "messages": messages,
            "stream": False,
            "options": {"num_predict": self.max_tokens, "temperature": self.temperature},
        }

    def _content(self, data: Any) -> Any:
        return data["message"]["content"]
