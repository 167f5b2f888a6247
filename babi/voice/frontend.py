"""The voice front end: audio source -> cleanup -> VAD -> vosk -> decision -> `Heard`.

The cleanup stage (`babi.voice.cleanup`, WebRTC noise suppression) runs before the VAD
as well as the recognizer, so both hear the same cleaned audio (figures in docs/voice.md).

Recognition only runs on speech: silence frames go to the VAD and nowhere else. Two
recognizers hear every utterance: a closed-vocabulary one whose grammar is the command
sentences (phrases with fillers, from the intent matcher) plus a sink of common words,
and the model's free recognizer for chat. What the utterance is, command or chat, is
decided on the grammar recognizer's n best readings (`babi.voice.decision`); when its
margin falls short, the free text and a second grammar recognizer on the cleaned audio
give a second opinion. The free text is otherwise only what chat gets. An utterance whose grammar partial is a whole command
sentence ends after ``command_end_silence_ms`` of silence instead of the VAD's
``end_silence_ms`` (``continued_end_silence_ms`` when it does not end in a tail: "please
dance" may go on "for me"), or when the partial has stayed that sentence for
``command_stable_ms`` while the VAD hears only the background (steady noise, babble), and is
decided at once: the command does not wait for the free recognizer.

Half duplex: while the robot speaks (`is_speaking()`), its own voice reaches the
microphone, so only a stop word gets through (barge-in); everything else is dropped.
"""

from __future__ import annotations

import asyncio
import logging
from collections import deque
from collections.abc import AsyncIterator, Awaitable, Callable, Mapping, Sequence
from dataclasses import dataclass, field

from babi.config import AsrConfig, AsrMode, CleanupConfig, DecisionConfig, VadConfig
from babi.intents import DEFAULT_COMMANDS, Command, Intent, IntentMatcher, normalize_text
from babi.languages import MultilingualMatcher
from babi.voice.asr import Recognizer, RecognizerFactory, StreamingRecognizer, strip_unk
from babi.voice.capture.source import AudioFrame, AudioSource, Framer
from babi.voice.cleanup import AudioCleaner
from babi.voice.decision import CommandDecider, Decision
from babi.voice.grammar import grammar_for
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
    intent: Intent | None = None
    """What the front end decided (None for a front end built without commands)."""
    margin: float | None = None
    """The command reading's score margin (`babi.voice.decision.Decision.margin`)."""
    tolerance: float | None = None
    agreement: float | None = None
    """The second opinion of the free text (`babi.voice.decision.Decision.agreement`)."""
    cleaned_margin: float | None = None
    """The second opinion of the cleaned audio (`Decision.cleaned_margin`)."""
    settings: Mapping[str, object] = field(default_factory=dict)
    """The front end's effective settings (noise suppression, grammar size, ...)."""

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


_PAUSE_MS = 90
"""Non-speech this long, then speech again, is a pause; shorter runs are the VAD flickering."""
_QUIET_FRAMES = 10
_QUIET_BELOW_PEAK_DB = 10.0
"""The speaker has stopped when the newest `_QUIET_FRAMES` frames are all this far below the
utterance's loudest: what is left is the background (babble, a fan), not their next word."""


@dataclass(slots=True)
class _Utterance:
    t_start: float
    pos_start: float
    t_last_speech: float
    pos_last_speech: float
    partial: str = ""
    pos_partial: float = 0.0
    """Where the partial last changed."""
    silence_ms: float = 0.0
    """The VAD's non-speech run up to the newest frame."""
    resumed: bool = False
    """Speech came back after a pause since the partial last changed: the speaker goes on."""
    peak_db: float = -120.0
    """The loudest frame the VAD called speech."""
    recent_db: deque[float] = field(default_factory=lambda: deque(maxlen=_QUIET_FRAMES))
    """The newest frames' levels."""
    while_speaking: bool = False

    @property
    def speaker_quiet(self) -> bool:
        return max(self.recent_db, default=-120.0) <= self.peak_db - _QUIET_BELOW_PEAK_DB


HeardHandler = Callable[[Heard], Awaitable[None]]
Commands = Sequence[str] | IntentMatcher | MultilingualMatcher | None
"""What a front end decides with: a matcher, the daemon's matchers, plain phrases, or the built-ins."""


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
        commands: Commands = None,
        on_heard: HeardHandler,
        is_speaking: Callable[[], bool] = lambda: False,
        stop_words: Sequence[str] = ("stop",),
        recognizer: StreamingRecognizer | None = None,
        make_recognizer: RecognizerFactory = Recognizer,
        cleanup: CleanupConfig | None = None,
        decision: DecisionConfig | None = None,
    ) -> None:
        """`recognizer`: one to share (entered by the caller); else the front end makes
        its own for its grammar with `make_recognizer`."""
        self.source = source
        self.vad_config = vad_config or VadConfig()
        self.asr_config = asr_config or AsrConfig()
        self.matcher = _matcher(commands, self.asr_config.lang)
        self.decider = CommandDecider(self.matcher, decision)
        self.stop_words = tuple(map(normalize_text, stop_words))
        self.on_heard = on_heard
        self.is_speaking = is_speaking
        self.stats = FrontEndStats()
        self.grammar = grammar_for(
            self.matcher,
            self.decider.config.sink_words,
            extra=self.stop_words,
            weight=self.decider.config.command_weight,
            negations=self.decider.config.negation_sentences,
        )
        self.cleanup_config = cleanup or CleanupConfig()
        self._recognizer = recognizer
        self._owns_recognizer = recognizer is None
        self._make_recognizer = make_recognizer
        self._detector = SpeechDetector(self.vad_config.aggressiveness, self.vad_config.frame_ms)
        self._segmenter: Segmenter[tuple[AudioFrame, bool, bytes | None]] = Segmenter(self.vad_config)
        self._utt: _Utterance | None = None
        self._queue: asyncio.Queue[Heard | None] = asyncio.Queue()
        self._settings: Mapping[str, object] = {}

    @property
    def settings(self) -> dict[str, object]:
        """The effective settings every record carries."""
        asr = self._recognizer
        return {
            "noise_suppression": self.cleanup_config.noise_suppression,
            "auto_gain_dbfs": self.cleanup_config.auto_gain_dbfs,
            "grammar_sentences": len(getattr(asr, "phrases", self.grammar)),
            "sink_words": self.decider.config.sink_words,
            "command_weight": self.decider.config.command_weight,
            "alternatives": self.decider.config.alternatives,
            "tolerance_moving": self.decider.config.tolerance_moving,
            "tolerance_still": self.decider.config.tolerance_still,
            "free_agreement": self.decider.config.free_agreement,
            "cleaned_grammar": self.cleaned_grammar,
            "negation_sentences": self.decider.config.negation_sentences,
            "end_silence_ms": self.vad_config.end_silence_ms,
            "command_end_silence_ms": self.asr_config.command_end_silence_ms,
            "continued_end_silence_ms": self.asr_config.continued_end_silence_ms,
            "command_stable_ms": self.asr_config.command_stable_ms,
            "max_active": self.asr_config.max_active,
            "batch_ms": self.asr_config.batch_ms,
            "language": self.matcher.language,
        }

    @property
    def cleaned_grammar(self) -> bool:
        """Whether a second grammar recognizer hears the cleaned audio (it needs the cleaner)."""
        return self.decider.config.cleaned_grammar and self.cleanup_config.enabled

    @property
    def recognizer(self) -> StreamingRecognizer | None:
        return self._recognizer

    async def run(self) -> None:
        recognizer = self._recognizer or self._make_recognizer(
            self.asr_config,
            self.grammar,
            alternatives=self.decider.config.alternatives,
            cleaned_grammar=self.cleaned_grammar,
        )
        dispatcher = asyncio.create_task(self._dispatch(), name="babi-voice-dispatch")
        self._settings = {
            **self.settings,
            "grammar_sentences": len(getattr(recognizer, "phrases", self.grammar)),
            "cleaned_grammar": getattr(recognizer, "cleaned_grammar", False),
        }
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

    async def _listen(self, asr: StreamingRecognizer) -> None:
        frame_s = self.vad_config.frame_ms / 1000
        last: AudioFrame | None = None
        cleaner = AudioCleaner(self.cleanup_config) if self.cleanup_config.enabled else None
        async with self.source:
            async for frame in self._vad_frames(self.source):
                # Every frame through the cleaner (it keeps a noise estimate), but only the
                # free recognizer hears the result: see docs/voice.md, "Noise suppression".
                cleaned = cleaner.process(frame.pcm) if cleaner is not None else None
                last = frame
                self.stats.frames += 1
                is_speech = self._detector.is_speech(frame.pcm)
                self.stats.speech_frames += is_speech
                for decision in self._segmenter.feed(self.vad_config.frame_ms, is_speech, (frame, is_speech, cleaned)):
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

    async def _on_decision(self, asr: StreamingRecognizer, decision: object, frame: AudioFrame, frame_s: float) -> None:
        if isinstance(decision, Start):
            frames: tuple[tuple[AudioFrame, bool, bytes | None], ...] = decision.frames
            onset = next(f for f, speech, _ in frames if speech)
            newest = frames[-1][0]
            self._utt = _Utterance(
                t_start=onset.t - frame_s,
                pos_start=onset.pos - frame_s,
                t_last_speech=newest.t,
                pos_last_speech=newest.pos,
            )
            await asr.begin()
            for f, speech, cleaned in frames:
                await self._feed(asr, f, speech, cleaned)
            return
        utt = self._utt
        if utt is None:
            return
        if isinstance(decision, End):
            self._utt = None
            if not decision.accepted:
                self.stats.drop("too_short")
                await asr.reset()
                return
            await self._decide(asr, utt, frame, decision.reason)
            return
        assert isinstance(decision, Speech)
        await self._feed(asr, *decision.frame)
        if self._utt is utt and (reason := self._command_ended(utt, decision.frame[0])) is not None:
            await self._on_decision(asr, self._segmenter.end_now(reason), frame, frame_s)

    def _command_ended(self, utt: _Utterance, frame: AudioFrame) -> EndReason | None:
        """Why a command sentence ends here, before the VAD's end silence: silence after it
        (longer if it may go on), or the partial unchanged for ``command_stable_ms`` of
        audio the VAD calls speech (steady noise and babble are speech to it, and the
        silence never comes), once the newest frames are well below the speaker's level.
        Not after a pause and speech again: the speaker goes on, and the partial lags their
        next word."""
        if self._segmenter.voiced_ms < self.vad_config.min_speech_ms:
            return None
        intent = self.decider.command_in(utt.partial)
        if intent is None or (utt.while_speaking and not (intent.command and intent.command.stop)):
            return None
        cfg = self.asr_config
        stable = cfg.command_stable_ms
        unchanged_ms = (frame.pos - utt.pos_partial) * 1000 + 1e-6
        if stable > 0 and utt.silence_ms == 0 and not utt.resumed and unchanged_ms >= stable and utt.speaker_quiet:
            return EndReason.COMMAND_STABLE
        need = cfg.command_end_silence_ms
        if need <= 0:
            return None
        if not self.matcher.ends_in_tail(utt.partial):
            need = max(need, cfg.continued_end_silence_ms)
        return EndReason.COMMAND_SILENCE if self._segmenter.trailing_silence_ms + 1e-9 >= need else None

    async def _feed(
        self, asr: StreamingRecognizer, frame: AudioFrame, is_speech: bool, cleaned: bytes | None = None
    ) -> None:
        utt = self._utt
        assert utt is not None
        utt.while_speaking |= self.is_speaking()
        level = frame.level_db
        utt.recent_db.append(level)
        if is_speech:
            utt.t_last_speech, utt.pos_last_speech = frame.t, frame.pos
            utt.resumed |= utt.silence_ms >= _PAUSE_MS
            utt.silence_ms = 0.0
            utt.peak_db = max(utt.peak_db, level)
        else:
            utt.silence_ms += self.vad_config.frame_ms
        partial = await asr.accept(frame.pcm, cleaned)
        if partial != utt.partial:
            utt.partial, utt.pos_partial, utt.resumed = partial, frame.pos, False
        self.stats.recognized_frames += 1

    async def _decide(self, asr: StreamingRecognizer, utt: _Utterance, frame: AudioFrame, reason: EndReason) -> None:
        """Grammar readings first: a command is emitted without waiting for the free
        recognizer, whose text only chat needs (it is finished behind, in order)."""
        early = reason in (EndReason.COMMAND_SILENCE, EndReason.COMMAND_STABLE)
        readings, cleaned = await asr.finish_grammars()
        decision = self.decider.decide(readings)
        if decision.is_command:
            free = asr.finish_free_later()
            self._emit(utt, decision, readings[0].text if readings else None, None, frame, early, reason)
            await free
            return
        free_text = await asr.finish_free()
        decision = self.decider.decide(readings, free_text, cleaned)
        self._emit(utt, decision, readings[0].text if readings else None, free_text, frame, early, reason)

    def _emit(
        self,
        utt: _Utterance,
        decision: Decision,
        grammar_text: str | None,
        free_text: str | None,
        frame: AudioFrame,
        early: bool,
        reason: EndReason,
    ) -> None:
        loop = asyncio.get_running_loop()
        text = normalize_text(strip_unk(decision.text))
        intent: Intent | None = decision.intent
        barge_in = utt.while_speaking or self.is_speaking()
        if barge_in:
            command = intent.command if intent is not None else None
            stop = next((w for w in self.stop_words if _contains_phrase(text, w)), None)
            if command is not None and command.stop:
                stop = text
            if stop is None:
                self.stats.drop("while_speaking")
                return
            text = stop
            intent = self.matcher.match(stop)
            if not intent.is_command:
                intent = None
        if not text:
            self.stats.drop("empty")
            return
        self.stats.utterances += 1
        mode = AsrMode.GRAMMAR if decision.is_command else AsrMode.FREE
        self._queue.put_nowait(
            Heard(
                text=text,
                t_speech_start=utt.t_start,
                t_speech_end=utt.t_last_speech,
                t_final=loop.time(),
                early_commit=early,
                mode=mode,
                pos_speech_start=utt.pos_start,
                pos_speech_end=utt.pos_last_speech,
                pos_final=frame.pos,
                barge_in=barge_in,
                grammar_text=grammar_text,
                free_text=free_text,
                end_reason=reason.value,
                intent=intent,
                margin=decision.margin,
                tolerance=decision.tolerance,
                agreement=decision.agreement,
                cleaned_margin=decision.cleaned_margin,
                settings=self._settings,
            )
        )


def _matcher(commands: Commands, language: str) -> IntentMatcher:
    """The matcher the front end decides with: the recognizer's language's (one model
    hears one language; the daemon's `MultilingualMatcher` has one per language). Plain
    phrases (``babi listen --commands``) become the built-in command that has them, else
    a command of their own that counts as moving the body (the stricter tolerance)."""
    if isinstance(commands, IntentMatcher):
        return commands
    if isinstance(commands, MultilingualMatcher):
        own = commands.matchers.get(language)
        return own if own is not None else IntentMatcher(commands.commands, language=language)
    if commands is None:
        return IntentMatcher(DEFAULT_COMMANDS, language=language)
    builtin = {normalize_text(p): c for c in DEFAULT_COMMANDS for p in c.phrases.get(language, ())}
    phrases: dict[str, list[str]] = {}
    kind: dict[str, Command | None] = {}
    for phrase in filter(None, map(normalize_text, commands)):
        known = builtin.get(phrase)
        name = known.name if known else phrase
        phrases.setdefault(name, []).append(phrase)
        kind[name] = known
    made = []
    for name, items in phrases.items():
        known = kind[name]
        motion = known.motion if known else name
        made.append(Command(name, {language: tuple(items)}, motion=motion, stop=bool(known and known.stop)))
    return IntentMatcher(made, language=language)


def _contains_phrase(text: str, phrase: str) -> bool:
    return f" {phrase} " in f" {text} "
