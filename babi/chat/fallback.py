"""Keep talking when the chat server does not: the built-in responder takes over.

A child asking BaBi something should get an answer within a second or two whatever the
network does. `FallbackChat` gives the primary backend `timeout_s`; on any failure the
fallback answers at once. While the primary is failing it is not asked again for
`retry_s` (so a dead server does not make every answer wait for a timeout), then probed
with the next request. The log gets one WARNING when failures start and one when the
primary recovers, never one per request.
"""

from __future__ import annotations

import asyncio
import logging
from collections.abc import Sequence

from babi.chat.backend import ChatBackend, Turn
from babi.chat.builtin import BuiltinResponder

log = logging.getLogger(__name__)


class FallbackChat:
    """`primary` with `fallback` behind it (config ``chat.timeout_s``, ``chat.retry_s``)."""

    def __init__(
        self,
        primary: ChatBackend,
        fallback: ChatBackend | None = None,
        *,
        timeout_s: float = 4.0,
        retry_s: float = 15.0,
    ) -> None:
        self.primary = primary
        self.fallback: ChatBackend = fallback if fallback is not None else BuiltinResponder()
        self.timeout_s = timeout_s
        self.retry_s = retry_s
        self.name = f"{primary.name}+{self.fallback.name}"
        self.failing = False
        self.failures = 0
        """Failed or skipped requests since the primary started failing."""
        self.last_error: str | None = None
        self._retry_at = 0.0

    async def reply(self, text: str, history: Sequence[Turn] = ()) -> str:
        loop = asyncio.get_running_loop()
        if self.failing and loop.time() < self._retry_at:
            self.failures += 1
            return await self.fallback.reply(text, history)
        try:
            async with asyncio.timeout(self.timeout_s):
                answer = await self.primary.reply(text, history)
        except Exception as exc:
            self._failed(exc, loop.time())
            return await self.fallback.reply(text, history)
        if self.failing:
            log.warning(
                "chat backend %s recovered after %d request(s) answered by %s",
                self.primary.name,
                self.failures,
                self.fallback.name,
            )
            self.failing = False
            self.failures = 0
        return answer

    def _failed(self, exc: BaseException, now: float) -> None:
        if isinstance(exc, TimeoutError):
            reason = f"no answer within {self.timeout_s:g} s"
        else:
            reason = str(exc) or type(exc).__name__
        self.last_error = reason
        self.failures += 1
        self._retry_at = now + self.retry_s
        if not self.failing:
            self.failing = True
            log.warning(
                "chat backend %s failed (%s); %s answers until it recovers (retry every %g s)",
                self.primary.name,
                reason,
                self.fallback.name,
                self.retry_s,
            )
        else:
            log.debug("chat backend %s still failing: %s", self.primary.name, reason)

    async def aclose(self) -> None:
        try:
            await self.primary.aclose()
        finally:
            await self.fallback.aclose()

    def __repr__(self) -> str:
        return f"FallbackChat({self.primary!r}, {self.fallback!r}, failing={self.failing})"
