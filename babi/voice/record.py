"""What `babi listen` reports of each heard utterance, standalone or through the daemon."""

from __future__ import annotations

import json
import math
from collections.abc import Awaitable, Callable
from dataclasses import asdict, dataclass, field
from typing import Any

from babi.voice.frontend import Heard


@dataclass(slots=True)
class UtteranceRecord:
    """One heard utterance as `babi listen` reports it."""

    text: str
    mode: str
    early_commit: bool
    speech_start_s: float
    """Position in the audio, seconds."""
    speech_end_s: float
    final_after_ms: float
    """Audio the recognizer needed past the end of speech before the text was final."""
    latency_ms: float | None
    """End of speech -> final text in wall time; None when the input was not paced."""
    end_reason: str
    barge_in: bool = False
    intent: str | None = None
    """``command`` or ``chat``, as the front end decided it."""
    command: str | None = None
    margin: float | None = None
    """The command reading's score margin over the best other reading (docs/voice.md)."""
    tolerance: float | None = None
    agreement: float | None = None
    """The free text's closeness to the command when a second opinion was asked (0-100)."""
    cleaned_margin: float | None = None
    """The same command's margin on the cleaned audio, when a second opinion was asked."""
    settings: dict[str, Any] = field(default_factory=dict)
    """The front end's effective settings: noise suppression, grammar size, tolerances."""
    extra: dict[str, Any] = field(default_factory=dict)
    """Fields other handlers add (intent, reply, first code, ...)."""

    def as_json(self) -> str:
        return json.dumps(asdict(self), ensure_ascii=False)

    def as_text(self) -> str:
        timing = f"final {self.final_after_ms:.0f} ms of audio after end of speech"
        if self.latency_ms is not None:
            timing = f"final {self.latency_ms:.0f} ms after end of speech"
        how = "command end" if self.early_commit else self.end_reason
        what = self.command if self.intent == "command" else self.intent
        extra = "".join(f"  {k}={v}" for k, v in self.extra.items())
        return (
            f"[{self.speech_start_s:7.2f} - {self.speech_end_s:7.2f} s] {self.text!r} -> {what}  "
            f"({self.mode}, {how}, {timing}){extra}"
        )


UtteranceHandler = Callable[[Heard], Awaitable[UtteranceRecord]]


def record_from(heard: Heard, *, paced: bool) -> UtteranceRecord:
    return UtteranceRecord(
        text=heard.text,
        mode=heard.mode.value,
        early_commit=heard.early_commit,
        speech_start_s=round(heard.pos_speech_start, 3),
        speech_end_s=round(heard.pos_speech_end, 3),
        final_after_ms=round((heard.pos_final - heard.pos_speech_end) * 1000, 1),
        latency_ms=round(heard.latency * 1000, 1) if paced else None,
        end_reason=heard.end_reason,
        barge_in=heard.barge_in,
        intent=heard.intent.kind if heard.intent else None,
        command=heard.intent.command.name if heard.intent and heard.intent.command else None,
        margin=_finite(heard.margin),
        tolerance=heard.tolerance,
        agreement=None if heard.agreement is None else round(heard.agreement, 1),
        cleaned_margin=_finite(heard.cleaned_margin),
        settings=dict(heard.settings),
    )


def _finite(value: float | None) -> float | None:
    return None if value is None or not math.isfinite(value) else round(value, 3)
