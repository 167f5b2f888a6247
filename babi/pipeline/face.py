"""The face on the phone screen (thesis 3.4.2(4), 4.2(4)) and the emotion an answer carries.

An answer's emotion is read from its words (a small per-language lexicon, config
``face.lexicon`` adds to it). The face stage then shows that emotion's designed face
(`babi.design`, thesis chapter 5), animates the mouth while BaBi speaks (Fig. 44:
a -> b -> c), and - when the body is open, free and connected - plays the design's motion.
The current face is written as SVG to ``face.output`` for a screen to show, and is in
`babi status`.

Designs are read again when they change on disk (checked at most every `REFRESH_S` when an
answer's emotion is looked up) or at once when the design studio says one was saved
(`design_saved`), so a design saved in the studio shows and plays without a restart.
"""

from __future__ import annotations

import asyncio
import logging
import math
import re
import time
from collections.abc import Mapping, Sequence
from pathlib import Path

from babi.config import FaceConfig
from babi.design.atomic_file import write_atomic
from babi.design.store import Design, DesignStore
from babi.errors import BabiError, ConfigError
from babi.events import EventBus, FaceChanged, ReplyReady, SpeakingFinished, SpeakingStarted
from babi.intents import normalize_text
from babi.motions import MotionLibrary

log = logging.getLogger(__name__)

LEXICON: dict[str, tuple[str, ...]] = {
    "pleasure": (
        "happy",
        "glad",
        "great",
        "fun",
        "love",
        "nice to",
        "welcome",
        "okay",
        "of course",
        "高兴",
        "开心",
        "喜欢",
        "当然",
        "好的",
    ),
    "sadness": ("sorry", "sad", "don't know", "do not know", "miss you", "goodbye", "对不起", "难过", "不知道", "再见"),
    "anger": ("angry", "not allowed", "stop that", "生气", "不许"),
    "surprise": ("wow", "really", "surprise", "amazing", "哇", "真的吗", "没想到"),
}


class EmotionTagger:
    """The first emotion whose words occur in an answer (word boundaries; Chinese by characters)."""

    def __init__(self, lexicon: Mapping[str, Sequence[str]] = LEXICON, extra: Mapping[str, Sequence[str]] = ()) -> None:  # type: ignore[assignment]
        merged: dict[str, list[str]] = {k: list(v) for k, v in lexicon.items()}
        for emotion, words in dict(extra).items():
            merged.setdefault(emotion, []).extend(words)
        self._patterns = [
            (emotion, re.compile("|".join(_word(normalize_text(w)) for w in words if normalize_text(w))))
            for emotion, words in merged.items()
            if words
        ]

    def tag(self, text: str) -> str | None:
        normalized = normalize_text(text)
        best: tuple[int, str] | None = None
        for emotion, pattern in self._patterns:
            found = pattern.search(normalized)
            if found and (best is None or found.start() < best[0]):
                best = (found.start(), emotion)
        return best[1] if best else None


def _word(phrase: str) -> str:
    body = re.escape(phrase)
    if re.match(r"\w", phrase[0]) and not re.match(r"[\u3400-\u9fff]", phrase[0]):
        body = r"(?<!\w)" + body
    if re.match(r"\w", phrase[-1]) and not re.match(r"[\u3400-\u9fff]", phrase[-1]):
        body += r"(?!\w)"
    return body


def design_motion_name(emotion: str) -> str:
    return f"emotion_{emotion}"


REFRESH_S = 1.0


class FaceStage:
    """Follows the bus: replies set the emotion, speaking animates the mouth.

    It is also the chat stage's `Emotions`: it tags an answer's emotion and names the
    designed motion that emotion plays (when ``face.play_motion`` is on).
    """

    def __init__(self, config: FaceConfig, bus: EventBus, *, store: DesignStore | None = None) -> None:
        self.config = config
        self.bus = bus
        self.store = store or DesignStore(config.designs_dir or None)
        self.tagger = EmotionTagger(extra=config.lexicon)
        self.designs: dict[str, Design] = {}
        self.emotion = config.neutral
        self.speaking = False
        self._emotional_text: str | None = None
        self.motions: MotionLibrary | None = None
        self._stamps: dict[str, tuple[str, int, int]] = {}
        self._checked = -math.inf

    def load(self, motions: MotionLibrary) -> None:
        """Load every stored design and add its motion to the library as ``emotion_NAME``."""
        self.motions = motions
        self._checked = time.monotonic()
        for name in self.store.names():
            self._load_design(name)
        if self.config.neutral not in self.designs:
            raise ConfigError(
                f"face.neutral = {self.config.neutral!r} is not a stored design "
                f"(known: {', '.join(sorted(self.designs)) or 'none'})"
            )

    def _stamp(self, name: str) -> tuple[str, int, int]:
        path = self.store.path_for(name)
        try:
            st = path.stat()
        except OSError:
            return ("shipped", 0, 0)
        return (str(path), st.st_mtime_ns, st.st_size)

    def _load_design(self, name: str) -> None:
        stamp = self._stamp(name)
        if self._stamps.get(name) == stamp:
            return
        self._stamps[name] = stamp
        known = name in self.designs
        try:
            design = self.store.load(name)
        except BabiError as exc:
            shipped = None
            if not known and self.store.include_defaults:
                shipped = self.store.load_shipped(name)
            shown = "; keeping the one in use" if known else "; showing the shipped one" if shipped else ""
            log.warning("design %s skipped: %s%s", name, exc, shown)
            if shipped is None:
                return
            design = shipped
        self.designs[design.name] = design
        motion = design.motion()
        assert self.motions is not None
        self.motions.add(
            type(motion)(
                name=design_motion_name(design.name),
                tracks=motion.tracks,
                description=motion.description,
                source=f"design {design.name}",
            )
        )
        if known:
            log.info("design %s changed: %s", design.name, design.genes)

    def refresh(self, *, force: bool = False) -> None:
        """Pick up designs saved since they were loaded (by the studio, or by hand)."""
        now = time.monotonic()
        if self.motions is None or (not force and now - self._checked < REFRESH_S):
            return
        self._checked = now
        try:
            names = self.store.names()
        except OSError as exc:
            log.warning("cannot list the design store %s: %s", self.store.root, exc)
            return
        for name in names:
            self._load_design(name)

    def design_saved(self, design: Design) -> None:
        """The design studio saved `design` (its ``on_saved`` hook): use it from now on."""
        self._checked = -math.inf
        self.refresh(force=True)
        if design.name == self.emotion:
            now = asyncio.get_running_loop().time()
            self.bus.publish(FaceChanged(t=now, emotion=self.emotion, speaking=self.speaking))

    def tag(self, text: str) -> str | None:
        self.refresh()
        return self.tagger.tag(text)

    def motion_for(self, emotion: str) -> str | None:
        self.refresh()
        if not self.config.play_motion or emotion not in self.designs:
            return None
        return design_motion_name(emotion)

    async def run(self) -> None:
        await asyncio.to_thread(self._render)
        async for event in self.bus.subscribe(ReplyReady, SpeakingStarted, SpeakingFinished, maxsize=256):
            if isinstance(event, ReplyReady):
                # An answer's emotion lasts while that answer is spoken; one with none is neutral.
                emotion = event.emotion if event.emotion in self.designs else None
                self.emotion = emotion or self.config.neutral
                self._emotional_text = event.text if emotion else None
            elif isinstance(event, SpeakingStarted):
                self.speaking = True
            elif isinstance(event, SpeakingFinished):
                self.speaking = False
                if event.text == self._emotional_text:
                    self.emotion = self.config.neutral
                    self._emotional_text = None
            self.bus.publish(
                FaceChanged(t=asyncio.get_running_loop().time(), emotion=self.emotion, speaking=self.speaking)
            )
            await asyncio.to_thread(self._render)

    async def show(self, emotion: str) -> None:
        """Show a designed emotion now, until an answer carries another one (the face
        select in Home Assistant, a ``face`` request on the control socket)."""
        if emotion not in self.designs:
            raise BabiError(f"no designed face {emotion!r} (known: {', '.join(sorted(self.designs))})")
        self.emotion = emotion
        self.bus.publish(FaceChanged(t=asyncio.get_running_loop().time(), emotion=emotion, speaking=self.speaking))
        await asyncio.to_thread(self._render)

    def svg(self) -> str:
        design = self.designs[self.emotion]
        return design.talking_svg() if self.speaking else design.face_svg("a")

    def _render(self) -> None:
        if not self.config.output:
            return
        try:
            write_atomic(Path(self.config.output), self.svg().encode("utf-8"))
        except OSError as exc:
            log.warning("cannot write the face to %s: %s", self.config.output, exc)

    def status(self) -> dict[str, object]:
        return {
            "emotion": self.emotion,
            "speaking": self.speaking,
            "designs": sorted(self.designs),
            "output": self.config.output or None,
        }
