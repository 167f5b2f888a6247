"""A remote recognizer with the local one behind it: the voice never goes deaf.

The rules are the chat fallback's (`babi.chat.fallback`): the remote service gets
``timeout_s`` per step; on any failure the local vosk recognizer answers at once, one
WARNING says so, and the service is not tried again for ``retry_s`` (so a dead server does
not cost every utterance a timeout); then the next utterance probes it, and one line says
when it is back.

A failure mid-utterance loses nothing: the utterance's audio so far is kept, and replayed
into the local recognizer, which decodes faster than real time; the person is answered a
few tens of milliseconds later than usual, not asked to repeat.
"""

from __future__ import annotations

import asyncio
import logging
from types import TracebackType
from typing import Protocol, Self

from babi.errors import ServiceError
from babi.voice.asr import Alternative, StreamingRecognizer

log = logging.getLogger(__name__)


class RemoteRecognizer(StreamingRecognizer, Protocol):
    uri: str

    async def refresh(self) -> None:
        """Ask the service what it is; `ServiceError` if it cannot be reached."""


class ServiceHealth:
    """Whether a remote service is failing, shared by the recognizers that use it (each
    `babi listen` request gets its own recognizer; the service's state outlives them)."""

    def __init__(self, uri: str, retry_s: float = 15.0) -> None:
        self.uri = uri
        self.retry_s = retry_s
        self.failing = False
        self.failures = 0
        self.fallbacks = 0
        """Utterances the local recognizer answered."""
        self.last_error: str | None = None
        self._retry_at = 0.0

    def should_try(self) -> bool:
        return not self.failing or asyncio.get_running_loop().time() >= self._retry_at

    def failed(self, exc: ServiceError) -> None:
        self.failures += 1
        self.last_error = str(exc)
        self._retry_at = asyncio.get_running_loop().time() + self.retry_s
        if not self.failing:
            self.failing = True
            log.warning("%s; the local recognizer answers until it is back (retry every %g s)", exc, self.retry_s)
        else:
            log.debug("still failing: %s", exc)

    def recovered(self) -> None:
        if self.failing:
            log.warning(
                "Wyoming ASR %s is back after %d failure(s); the local recognizer answered %d utterance(s)",
                self.uri,
                self.failures,
                self.fallbacks,
            )
            self.failing = False
            self.failures = 0

    def status(self) -> dict[str, object]:
        return {
            "backend": "wyoming",
            "uri": self.uri,
            "failing": self.failing,
            "last_error": self.last_error,
            "fallback_utterances": self.fallbacks,
        }


class FallbackRecognizer:
    """`primary` (a remote service) with `fallback` (local vosk) behind it."""

    def __init__(
        self,
        primary: RemoteRecognizer,
        fallback: StreamingRecognizer,
        *,
        retry_s: float = 15.0,
        health: ServiceHealth | None = None,
    ) -> None:
        self.primary = primary
        self.fallback = fallback
        self.health = health or ServiceHealth(getattr(primary, "uri", "?"), retry_s)
        self._active: StreamingRecognizer = fallback
        self._audio: list[tuple[bytes, bytes | None]] = []
        self._probe_describe = False

    @property
    def failing(self) -> bool:
        return self.health.failing

    @property
    def fallbacks(self) -> int:
        return self.health.fallbacks

    @property
    def last_error(self) -> str | None:
        return self.health.last_error

    async def __aenter__(self) -> Self:
        await self.fallback.__aenter__()
        self._probe_describe = True
        if self.health.should_try():
            try:
                await self.primary.refresh()
                self._probe_describe = False
            except ServiceError as exc:
                self.health.failed(exc)
        return self

    async def __aexit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        try:
            await self.primary.__aexit__(exc_type, exc, tb)
        finally:
            await self.fallback.__aexit__(exc_type, exc, tb)

    @property
    def using_primary(self) -> bool:
        return self._active is self.primary

    async def begin(self) -> None:
        self._audio = []
        if self.health.should_try():
            try:
                if self._probe_describe:
                    await self.primary.refresh()
                    self._probe_describe = False
                await self.primary.begin()
                self._active = self.primary
                return
            except ServiceError as exc:
                self.health.failed(exc)
        self._active = self.fallback
        self.health.fallbacks += 1
        await self.fallback.begin()

    async def accept(self, pcm: bytes, free_pcm: bytes | None = None) -> str:
        self._audio.append((pcm, free_pcm))
        if self._active is self.primary:
            try:
                return await self.primary.accept(pcm, free_pcm)
            except ServiceError as exc:
                return await self._take_over(exc)
        return await self.fallback.accept(pcm, free_pcm)

    async def finish_grammars(self) -> tuple[list[Alternative], list[Alternative]]:
        if self._active is self.primary:
            try:
                return await self.primary.finish_grammars()
            except ServiceError as exc:
                await self._take_over(exc)
        return await self.fallback.finish_grammars()

    def finish_free_later(self) -> asyncio.Future[str | None]:
        if self._active is not self.primary:
            self._audio = []
            return self.fallback.finish_free_later()
        return asyncio.ensure_future(self._primary_free())

    async def finish_free(self) -> str | None:
        return await self.finish_free_later()

    async def _primary_free(self) -> str | None:
        """The service's free text; if it fails now, the local recognizer hears the
        utterance again (its readings are not used: the decision waits on this text)."""
        try:
            text = await self.primary.finish_free()
        except ServiceError as exc:
            await self._take_over(exc)
            await self.fallback.finish_grammars()
            return await self.fallback.finish_free()
        else:
            self.health.recovered()
            return text
        finally:
            self._audio = []

    async def reset(self) -> None:
        self._audio = []
        if self._active is self.primary:
            try:
                await self.primary.reset()
            except ServiceError as exc:
                self.health.failed(exc)
            return
        await self.fallback.reset()

    async def _take_over(self, exc: ServiceError) -> str:
        """The service failed mid-utterance: the local recognizer hears it all again."""
        self.health.failed(exc)
        await self.primary.reset()
        self._active = self.fallback
        self.health.fallbacks += 1
        await self.fallback.begin()
        partial = ""
        for pcm, free_pcm in self._audio:
            partial = await self.fallback.accept(pcm, free_pcm)
        return partial

    def status(self) -> dict[str, object]:
        return self.health.status()
