"""The voice front end: audio source -> cleanup -> VAD -> vosk -> `Heard`, one utterance at a time.

The cleanup stage (`babi.voice.cleanup`, WebRTC noise suppression) runs before the VAD
as well as the recognizer, so both hear the same cleaned audio (figures in docs/voice.md).

Recognition only runs on speech: silence frames go to the VAD and nowhere else. A
command can be committed early, before the end-of-utterance silence, when the
recognizer's partial text is exactly a command phrase, has not changed for
``early_commit_ms`` and the VAD has heard that much silence after it: this is what keeps
"open" -> first motor code within the 300 ms budget while chat still waits for a real
pause. A partial that holds one command among unknown words ("[unk] open") is not
committed, but ends the utterance after the shorter ``command_end_silence_ms``.

Half duplex: while the robot speaks (`is_speaking()`), its own voice reaches the
microphone, so only a stop word gets through (barge-in); everything else is dropped.
"""

from __future__ import annotations

import asyncio
import logging
from collections.abc import AsyncIterator, Awaitable, Callable, Sequence
from dataclasses import dataclass, field

from babi.config import AsrConfig, AsrMode, CleanupConfig, VadConfig
from babi.intents import command_phrases, normalize_text
from babi.voice.asr import Hypothesis, Recognizer, command_in, strip_unk
from babi.voice.capture.source import AudioFrame, AudioSource, Framer
from babi.voice.cleanup import AudioCleaner
from babi.voice.vad import End, EndReason, Segmenter, Speech, SpeechDetector, Start

log = logging.getLogger(__name__)


@dataclass(frozen=True, slots=True)
class Heard:
    """One recognized utterance, as the intent stage gets it.

    ``t_*`` are loop times (meaningful as latencies for paced sources and the
    microphone); ``pos_*`` are positions in the audio stream in seconds, meaningful
    whatever the pace.
    """

    text: str
    t_speech_start: float
    t_speech_end: float
    """When the last frame the VAD called speech had been captured."""
    t_final: float
    """When the text was known."""
    early_commit: bool
    mode: AsrMode
    pos_speech_start: float = 0.0
    pos_speech_end: float = 0.0
    pos_final: float = 0.0
    barge_in: bool = False
    """Heard while the robot was speaking (only stop words get through then)."""
    grammar_text: str | None = None
    free_text: str | None = None
    end_reason: str = "silence"

    @property
    def latency(self) -> float:
        """End of speech -> final text, seconds."""
        return self.t_final - self.t_speech_end


@dataclass(slots=True)
class FrontEndStats:
    frames: int = 0
    speech_frames: int = 0
    """Frames the VAD called speech."""
    recognized_frames: int = 0
    """Frames that went to the recognizer."""
    utterances: int = 0
    dropped: dict[str, int] = field(default_factory=dict)

    def drop(self, why: str) -> None:
        self.dropped[why] = self.dropped.get(why, 0) + 1


@dataclass(slots=True)
class _Utterance:
    t_start: float
    pos_start: float
    t_last_speech: float
    pos_last_speech: float
    partial: str = ""
    partial_since: float = 0.0
    committed: bool = False
    while_speaking: bool = False


HeardHandler = Callable[[Heard], Awaitable[None]]


class VoiceFrontEnd:
    """Runs until the source ends or the task is cancelled; hands each utterance to `on_heard`.

    `on_heard` runs on its own task, in order, so a slow handler never stalls capture.
    """

    def __init__(
        self,
        source: AudioSource,
        vad_config: VadConfig | None = None,
        asr_config: AsrConfig | None = None,
        *,
        commands: Sequence[str] | None = None,
        on_heard: HeardHandler,
        is_speaking: Callable[[], bool] = lambda: False,
        stop_words: Sequence[str] = ("stop",),
        recognizer: Recognizer | None = None,
        cleanup: CleanupConfig | None = None,
    ) -> None:
        self.source = source
        self.vad_config = vad_config or VadConfig()
        self.asr_config = asr_config or AsrConfig()
        self.commands = command_phrases() if commands is None else tuple(map(normalize_text, commands))
        self.stop_words = tuple(map(normalize_text, stop_words))
        self.on_heard = on_heard
        self.is_speaking = is_speaking
        self.stats = FrontEndStats()
        self._phrases = tuple(dict.fromkeys([*self.commands, *self.stop_words]))
        self.cleanup_config = cleanup or CleanupConfig()
        self._recognizer = recognizer
        self._owns_recognizer = recognizer is None
        self._detector = SpeechDetector(self.vad_config.aggressiveness, self.vad_config.frame_ms)
        self._segmenter: Segmenter[tuple[AudioFrame, bool]] = Segmenter(self.vad_config)
        self._utt: _Utterance | None = None
        self._queue: asyncio.Queue[Heard | None] = asyncio.Queue()

    @property
    def recognizer(self) -> Recognizer | None:
        return self._recognizer

    async def run(self) -> None:
        recognizer = self._recognizer or Recognizer(self.asr_config, list(self._phrases))
        dispatcher = asyncio.create_task(self._dispatch(), name="babi-voice-dispatch")
        try:
            if self._owns_recognizer:
                async with recognizer:
                    self._recognizer = recognizer
                    await self._listen(recognizer)
            else:
                await self._listen(recognizer)
            self._queue.put_nowait(None)
            await dispatcher
        finally:
            if not dispatcher.done():
                dispatcher.cancel()
                await asyncio.wait({dispatcher})
            if self._owns_recognizer:
                self._recognizer = None

    async def _dispatch(self) -> None:
        while (heard := await self._queue.get()) is not None:
            try:
                await self.on_heard(heard)
            except Exception:
                log.exception("on_heard failed for %r", heard.text)

    async def _listen(self, asr: Recognizer) -> None:
        frame_s = self.vad_config.frame_ms / 1000
        last: AudioFrame | None = None
        cleaner = AudioCleaner(self.cleanup_config) if self.cleanup_config.enabled else None
        async with self.source:
            async for frame in self._vad_frames(self.source):
                if cleaner is not None:
                    frame = cleaner.frame(frame)
                last = frame
                self.stats.frames += 1
                is_speech = self._detector.is_speech(frame.pcm)
                self.stats.speech_frames += is_speech
                for decision in self._segmenter.feed(self.vad_config.frame_ms, is_speech, (frame, is_speech)):
                    await self._on_decision(asr, decision, frame, frame_s)
            if last is not None:
                for decision in self._segmenter.flush():
                    await self._on_decision(asr, decision, last, frame_s)

    async def _vad_frames(self, source: AudioSource) -> AsyncIterator[AudioFrame]:
        """The source's frames, re-cut to the VAD's frame size when they differ."""
        if getattr(source, "frame_ms", None) == self.vad_config.frame_ms:
            async for frame in source:
                yield frame
            return
        framer = Framer(self.vad_config.frame_ms)
        step = self.vad_config.frame_ms / 1000
        last_t = 0.0
        async for frame in source:
            last_t = frame.t
            pieces = framer.push(frame.pcm)
            for i, pcm in enumerate(pieces):
                yield AudioFrame(pcm, framer.pos - (len(pieces) - 1 - i) * step, frame.t)
        tail = framer.flush()
        if tail is not None:
            yield AudioFrame(tail, framer.pos, last_t)

    async def _on_decision(self, asr: Recognizer, decision: object, frame: AudioFrame, frame_s: float) -> None:
        if isinstance(decision, Start):
            frames: tuple[tuple[AudioFrame, bool], ...] = decision.frames
            onset = next(f for f, speech in frames if speech)
            newest = frames[-1][0]
            self._utt = _Utterance(
                t_start=onset.t - frame_s,
                pos_start=onset.pos - frame_s,
                t_last_speech=newest.t,
                pos_last_speech=newest.pos,
                partial_since=newest.pos,
            )
            await asr.begin()
            for f, speech in frames:
                await self._feed(asr, f, speech)
            return
        utt = self._utt
        if utt is None:
            return
        if isinstance(decision, End):
            self._utt = None
            if utt.committed:
                await asr.reset()
            elif not decision.accepted:
                self.stats.drop("too_short")
                await asr.reset()
            else:
                hyp = await asr.finish()
                self._emit(utt, hyp.text, hyp, frame, early=False, end_reason=decision.reason.value)
            return
        assert isinstance(decision, Speech)
        await self._feed(asr, *decision.frame)
        if self._utt is utt and self._command_heard_then_silence(utt):
            await self._on_decision(asr, self._segmenter.end_now(EndReason.COMMAND_SILENCE), frame, frame_s)

    def _command_heard_then_silence(self, utt: _Utterance) -> bool:
        need = self.asr_config.command_end_silence_ms
        if need <= 0 or utt.committed or self._segmenter.trailing_silence_ms + 1e-9 < need:
            return False
        if self._segmenter.voiced_ms < self.vad_config.min_speech_ms:
            return False
        phrases = self.stop_words if utt.while_speaking else self._phrases
        return command_in(strip_unk(utt.partial), phrases) is not None

    async def _feed(self, asr: Recognizer, frame: AudioFrame, is_speech: bool) -> None:
        utt = self._utt
        assert utt is not None
        utt.while_speaking |= self.is_speaking()
        if is_speech:
            utt.t_last_speech, utt.pos_last_speech = frame.t, frame.pos
        if utt.committed:
            return
        partial = await asr.accept(frame.pcm)
        self.stats.recognized_frames += 1
        if partial != utt.partial:
            utt.partial, utt.partial_since = partial, frame.pos
        self._maybe_commit(asr, utt, frame)

    def _maybe_commit(self, asr: Recognizer, utt: _Utterance, frame: AudioFrame) -> None:
        wait = self.asr_config.early_commit_ms / 1000
        if wait <= 0 or self._segmenter.voiced_ms < self.vad_config.min_speech_ms:
            return
        phrases = self.stop_words if utt.while_speaking else self._phrases
        command = command_in(utt.partial, phrases)
        if command is None:
            return
        need_silence = self.asr_config.early_commit_silence_ms / 1000
        silence = self._segmenter.trailing_silence_ms / 1000
        stable = frame.pos - utt.partial_since
        if stable + 1e-9 < wait or silence + 1e-9 < need_silence:
            return
        utt.committed = True
        grammar_text = utt.partial if asr.partial_mode is AsrMode.GRAMMAR else None
        hyp = Hypothesis(command, asr.partial_mode, grammar_text=grammar_text)
        self._emit(utt, command, hyp, frame, early=True, end_reason="early_commit")

    def _emit(
        self, utt: _Utterance, text: str, hyp: Hypothesis, frame: AudioFrame, *, early: bool, end_reason: str
    ) -> None:
        loop = asyncio.get_running_loop()
        text = normalize_text(strip_unk(text))
        barge_in = utt.while_speaking or self.is_speaking()
        if barge_in:
            stop = next((w for w in self.stop_words if _contains_phrase(text, w)), None)
            if stop is None:
                self.stats.drop("while_speaking")
                return
            text = stop
        if not text:
            self.stats.drop("empty")
            return
        self.stats.utterances += 1
        self._queue.put_nowait(
            Heard(
                text=text,
                t_speech_start=utt.t_start,
                t_speech_end=utt.t_last_speech,
                t_final=loop.time(),
                early_commit=early,
                mode=hyp.mode,
                pos_speech_start=utt.pos_start,
                pos_speech_end=utt.pos_last_speech,
                pos_final=frame.pos,
                barge_in=barge_in,
                grammar_text=hyp.grammar_text,
                free_text=hyp.free_text,
                end_reason=end_reason,
            )
        )


def _contains_phrase(text: str, phrase: str) -> bool:
    return f" {phrase} " in f" {text} "
