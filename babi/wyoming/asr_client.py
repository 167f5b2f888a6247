"""A remote Wyoming speech-to-text service behind the front end's recognizer seam.

`WyomingRecognizer` does what `babi.voice.asr.Recognizer` does (begin, accept audio,
finish in two steps, reset), over one Wyoming connection per utterance, since Wyoming
ASR servers (faster-whisper, another BaBi) close or reset after each transcript. The
client's grammar travels as ``transcript_terms`` and its decision settings in the
``transcribe`` context; `babi serve asr` builds the same recognizers from them, hears the
cleaned audio where the client sends it, and sends the grammar views' n best readings
before the free text (`babi.wyoming.describe`): a command is decided on the same readings,
as soon, as with the local recognizer.

Partial text: a babi server answers every chunk with one ``transcript-chunk``, so
`accept` waits for it and the early commit works exactly as with the local recognizer
(the cost is one loopback or LAN round trip per 30 ms frame). Other servers stream
partials when they like, or not at all: `accept` then returns the latest one it has.

Every failure - no connection, a dropped one, an ``error`` event, no answer within
``timeout_s`` - is a `ServiceError`; `babi.voice.fallback` turns that into the local
recognizer answering.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
from collections.abc import Sequence
from types import TracebackType
from typing import Any, Self

from wyoming.asr import Transcribe, Transcript, TranscriptChunk
from wyoming.audio import AudioChunk, AudioStart, AudioStop
from wyoming.client import AsyncClient
from wyoming.error import Error
from wyoming.event import Event
from wyoming.info import Describe, Info

from babi.config import AsrMode
from babi.errors import ServiceError
from babi.voice.asr import Alternative, Hypothesis
from babi.voice.capture.source import SAMPLE_RATE
from babi.wyoming.describe import ASR_PROGRAM, CLEANED_AUDIO, READINGS

log = logging.getLogger(__name__)

_DONE = object()


async def describe(uri: str, timeout_s: float) -> Info:
    """The service's ``info``, or `ServiceError` naming what went wrong."""
    client = _client(uri, timeout_s)
    try:
        async with asyncio.timeout(timeout_s):
            await client.connect()
            await client.write_event(Describe().event())
            while True:
                event = await client.read_event()
                if event is None:
                    raise ServiceError(f"Wyoming service {uri} closed the connection before its info")
                if Info.is_type(event.type):
                    return Info.from_event(event)
    except TimeoutError:
        raise ServiceError(f"Wyoming service {uri}: no info within {timeout_s:g} s") from None
    except OSError as exc:
        raise ServiceError(f"Wyoming service {uri} unreachable: {exc.strerror or exc}") from None
    finally:
        with contextlib.suppress(Exception):
            await client.disconnect()


def _client(uri: str, timeout_s: float) -> AsyncClient:
    try:
        return AsyncClient.from_uri(uri, connect_timeout=timeout_s)
    except ValueError as exc:
        raise ServiceError(f"bad Wyoming uri {uri!r}: {exc}") from None


class WyomingRecognizer:
    """Config ``[voice.asr] backend = "wyoming"``, ``uri``, ``timeout_s``; use ``async with``.

    `phrases`, `alternatives` and `cleaned_grammar` are what `babi.voice.asr.Recognizer`
    takes: a babi server builds the same recognizers from them, so both paths hear alike."""

    name = "wyoming"

    def __init__(
        self,
        uri: str,
        phrases: Sequence[str] = (),
        *,
        alternatives: int = 0,
        cleaned_grammar: bool = False,
        language: str | None = "en",
        timeout_s: float = 2.0,
    ) -> None:
        self.uri = uri
        self.phrases = list(phrases)
        self.alternatives = alternatives
        self.cleaned_grammar = cleaned_grammar
        self.language = language
        self.timeout_s = timeout_s
        self.program: str | None = None
        self.lockstep = False
        """The server answers each chunk with one partial (a babi server)."""
        self._client: AsyncClient | None = None
        self._reader: asyncio.Task[None] | None = None
        self._partials: asyncio.Queue[str | object] = asyncio.Queue()
        self._readings: asyncio.Future[tuple[list[Alternative], list[Alternative]]] | None = None
        self._final: asyncio.Future[Transcript] | None = None
        self._partial = ""
        self._error: ServiceError | None = None
        self._pos_ms = 0

    async def __aenter__(self) -> Self:
        await self.refresh()
        return self

    async def __aexit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        await self._close()

    async def refresh(self) -> None:
        """Ask the service what it is (whether to wait for a partial per chunk)."""
        info = await describe(self.uri, self.timeout_s)
        programs = [p for p in info.asr if p.installed] or info.asr
        if not programs:
            raise ServiceError(f"Wyoming service {self.uri} offers no speech recognition")
        program = programs[0]
        self.program = program.name
        self.lockstep = program.name == ASR_PROGRAM and bool(getattr(program, "supports_transcript_streaming", False))

    async def begin(self) -> None:
        await self._close()
        self._error = None
        self._partial = ""
        self._pos_ms = 0
        self._partials = asyncio.Queue()
        loop = asyncio.get_running_loop()
        self._readings = loop.create_future()
        self._final = loop.create_future()
        client = _client(self.uri, self.timeout_s)
        request = Transcribe(
            language=self.language,
            transcript_terms=self.phrases or None,
            context={"babi": {"alternatives": self.alternatives, "cleaned_grammar": self.cleaned_grammar}},
        )
        try:
            async with asyncio.timeout(self.timeout_s):
                await client.connect()
                await client.write_event(request.event())
                await client.write_event(AudioStart(rate=SAMPLE_RATE, width=2, channels=1, timestamp=0).event())
        except (OSError, TimeoutError) as exc:
            with contextlib.suppress(Exception):
                await client.disconnect()
            raise self._fail(f"cannot start an utterance: {_why(exc, self.timeout_s)}") from None
        self._client = client
        self._reader = asyncio.create_task(self._read(client), name="babi-wyoming-asr-read")

    async def accept(self, pcm: bytes, free_pcm: bytes | None = None) -> str:
        client = self._open()
        chunk = AudioChunk(rate=SAMPLE_RATE, width=2, channels=1, audio=pcm, timestamp=self._pos_ms)
        self._pos_ms += len(pcm) * 1000 // (2 * SAMPLE_RATE)
        try:
            async with asyncio.timeout(self.timeout_s):
                if self.lockstep and free_pcm is not None:
                    await client.write_event(Event(type=CLEANED_AUDIO, payload=free_pcm))
                await client.write_event(chunk.event())
                if self.lockstep:
                    item = await self._partials.get()
                    if item is _DONE:
                        raise self._error or self._fail("the connection closed mid-utterance")
                    assert isinstance(item, str)
                    self._partial = item
        except TimeoutError:
            raise self._fail(f"no partial within {self.timeout_s:g} s") from None
        except OSError as exc:
            raise self._fail(f"sending audio failed: {exc}") from None
        if not self.lockstep:
            while not self._partials.empty():
                item = self._partials.get_nowait()
                if isinstance(item, str):
                    self._partial = item
            if self._error is not None:
                raise self._error
        return self._partial

    async def finish_grammars(self) -> tuple[list[Alternative], list[Alternative]]:
        """A babi server's readings, sent before its free recognizer is finished; another
        server's transcript as the one reading (decided as a whole sentence)."""
        client = self._open()
        readings = self._readings
        assert readings is not None
        try:
            async with asyncio.timeout(self.timeout_s):
                await client.write_event(AudioStop(timestamp=self._pos_ms).event())
                return await readings
        except TimeoutError:
            await self._close()
            raise self._fail(f"no transcript within {self.timeout_s:g} s") from None
        except OSError as exc:
            await self._close()
            raise self._fail(f"sending audio failed: {exc}") from None
        except ServiceError:
            await self._close()
            raise

    def finish_free_later(self) -> asyncio.Future[str | None]:
        return asyncio.ensure_future(self.finish_free())

    async def finish_free(self) -> str | None:
        """The transcript's free text; the utterance's connection is closed."""
        return (await self._transcript()).free_text

    async def reset(self) -> None:
        await self._close()

    # --- internals ------------------------------------------------------------------

    async def _transcript(self) -> Hypothesis:
        final = self._final
        if final is None or self._client is None:
            raise self._error or self._fail("no utterance open (begin first)")
        try:
            async with asyncio.timeout(self.timeout_s):
                return _hypothesis(await final)
        except TimeoutError:
            raise self._fail(f"no transcript within {self.timeout_s:g} s") from None
        finally:
            await self._close()

    def _open(self) -> AsyncClient:
        if self._error is not None:
            raise self._error
        if self._client is None:
            raise self._fail("no utterance open (begin first)")
        return self._client

    def _fail(self, why: str) -> ServiceError:
        error = ServiceError(f"Wyoming ASR {self.uri}: {why}")
        if self._error is None:
            self._error = error
        for waiter in (self._readings, self._final):
            if waiter is not None and not waiter.done():
                waiter.set_exception(error)
                waiter.exception()  # read: the waiter may be gone
        return error

    async def _read(self, client: AsyncClient) -> None:
        try:
            while True:
                event: Event | None = await client.read_event()
                if event is None:
                    self._fail("the service closed the connection")
                    break
                if TranscriptChunk.is_type(event.type):
                    self._partials.put_nowait(TranscriptChunk.from_event(event).text or "")
                elif event.type == READINGS:
                    if self._readings is not None and not self._readings.done():
                        self._readings.set_result(_readings(event.data))
                elif Transcript.is_type(event.type):
                    transcript = Transcript.from_event(event)
                    if self._readings is not None and not self._readings.done():
                        # A server that sends no readings: its text is the one reading.
                        text = _hypothesis(transcript).text
                        self._readings.set_result(([Alternative(text, 0.0)] if text else [], []))
                    if self._final is not None and not self._final.done():
                        self._final.set_result(transcript)
                elif Error.is_type(event.type):
                    self._fail(f"the service said: {Error.from_event(event).text}")
                    break
        except (OSError, asyncio.IncompleteReadError, ValueError) as exc:
            self._fail(f"reading failed: {exc}")
        finally:
            self._partials.put_nowait(_DONE)

    async def _close(self) -> None:
        reader, self._reader = self._reader, None
        client, self._client = self._client, None
        if reader is not None and not reader.done():
            reader.cancel()
            await asyncio.wait({reader})
        if client is not None:
            with contextlib.suppress(Exception):
                await client.disconnect()


def _readings(data: dict[str, Any]) -> tuple[list[Alternative], list[Alternative]]:
    """A ``babi-readings`` event's data; a malformed one is a `ServiceError`."""

    def parse(items: object) -> list[Alternative]:
        if not isinstance(items, list):
            raise ValueError(f"readings must be a list, got {type(items).__name__}")
        return [Alternative(str(text), float(score)) for text, score in items]

    try:
        return parse(data.get("readings", [])), parse(data.get("cleaned", []))
    except (TypeError, ValueError) as exc:
        raise ServiceError(f"malformed {READINGS} event: {exc}") from None


def _why(exc: BaseException, timeout_s: float) -> str:
    if isinstance(exc, TimeoutError):
        return f"no answer within {timeout_s:g} s"
    if isinstance(exc, OSError):
        return exc.strerror or str(exc)
    return str(exc) or type(exc).__name__


def _hypothesis(transcript: Transcript) -> Hypothesis:
    text = " ".join((transcript.text or "").lower().split())
    babi = (transcript.context or {}).get("babi") if isinstance(transcript.context, dict) else None
    if isinstance(babi, dict):
        try:
            mode = AsrMode(babi.get("mode", "free"))
        except ValueError:
            mode = AsrMode.FREE
        return Hypothesis(text, mode, grammar_text=babi.get("grammar_text"), free_text=babi.get("free_text"))
    return Hypothesis(text, AsrMode.FREE, free_text=text)
