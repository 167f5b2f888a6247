"""The voice corpus: a tuning split and a held-out test split, synthesized once and cached.

The two splits share nothing: other command phrasings (all of them covered by the
default command templates, babi.intents), other chat sentences, other voices (other
synthesizers too), other speaking rates, babble made of other talkers and texts, and the
test split adds a noise type the tuning split never has (pink). Real human recordings
(tests/support/speech.py says where they come from and their licences) are chat
negatives in the test split only. Written before any tuning; tune on ``tune``, report ``test``.

    python benchmarks/voice_corpus.py            # build both splits (progress on stderr), print counts
    python benchmarks/voice_corpus.py --list test

Cache: ``$BABI_CORPUS_DIR`` or ``~/.cache/babi/voice-corpus`` (synthesized speech only;
noise is mixed on load from fixed seeds, so a clip is the same on every machine).
"""

from __future__ import annotations

import argparse
import json
import os
import random
import sys
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from tests.support import speech
from tests.support.speech import RATE, Voice

VERSION = 1
"""Bump when texts, voices or layout change: the cache key includes it."""

# Commands: sentences people say to BaBi, each one a command the default templates cover
# (a command phrase with fillers: "BaBi, ...", "please", "for me", "can you ...").
TUNE_COMMANDS: dict[str, list[str]] = {
    "open": ["open", "open up", "babi open", "please open up", "can you open", "open up for me"],
    "close": ["close", "close up", "fold up", "babi close up", "please close", "could you fold up"],
    "come_on": ["come on", "come here", "babi come here", "come here please", "can you come here", "come on babi"],
    "dance": ["dance", "babi dance", "dance please", "can you dance", "dance for me", "let's dance"],
    "sing": ["sing", "sing a song", "babi sing", "please sing", "sing for me", "can you sing a song"],
    "rotate": ["turn around", "spin", "rotate", "babi turn around", "spin around please", "can you rotate"],
    "stop": ["stop", "stop it", "babi stop", "stop now", "please stop", "stop that"],
    "nod": ["nod", "say yes", "babi nod", "nod please", "can you nod", "nod for me"],
    "look": ["look around", "take a look", "camera up", "babi look around", "please take a look", "look around for me"],
    "back_off": ["go back", "back off", "move back", "babi go back", "please move back", "can you back off"],
}
TEST_COMMANDS: dict[str, list[str]] = {
    "open": ["open please", "hey babi open up", "could you open up please", "unfold", "okay babi open", "open now"],
    "close": ["close up please", "fold up for me", "hey babi close", "shut", "would you close up", "close now"],
    "come_on": [
        "come over here",
        "come to me",
        "hey babi come on",
        "could you come here please",
        "come closer",
        "please come here",
    ],
    "dance": [
        "do a dance",
        "hey babi dance",
        "would you dance for me",
        "dance now",
        "start dancing",
        "please dance for me",
    ],
    "sing": [
        "sing me a song",
        "hey babi sing",
        "would you sing for me",
        "sing something",
        "sing a song please",
        "start singing",
    ],
    "rotate": [
        "do a spin",
        "turn around please",
        "hey babi spin",
        "could you turn around",
        "spin around",
        "rotate now",
    ],
    "stop": ["stop please", "hey babi stop", "stop moving", "halt", "stop right now", "okay stop"],
    "nod": ["nod your head", "hey babi nod", "could you say yes", "nod now", "say yes please", "would you nod"],
    "look": [
        "have a look",
        "look around please",
        "hey babi camera up",
        "could you take a look",
        "take a look around",
        "look around now",
    ],
    "back_off": [
        "back up",
        "go back please",
        "hey babi back off",
        "could you move back",
        "move back now",
        "back off please",
    ],
}

# Chat: questions and statements, near-misses with a command word inside, negations,
# fillers alone. None of them is a command.
TUNE_CHAT = [
    # near-misses
    "the doors were closed early",
    "is the shop open today",
    "opening hours",
    "the closet is full of clothes",
    "i left the window open",
    "we are close to the station",
    "she likes to dance at parties",
    "my brother sings in a choir",
    "the bus stop is near my house",
    "turn off the lights when you leave",
    "i need to go back to work tomorrow",
    "look at that bird",
    "he nodded and walked away",
    "the music made me want to dance",
    "spin the bottle is a silly game",
    "come on that is not true",
    "the store closes at nine",
    "an open book",
    "can you tell me a story about dancing",
    "i sang that song at school",
    "back in the day we had no phones",
    "keep the door closed please",
    "the rotation of the earth takes a day",
    "a dance class on monday",
    "the singer was amazing",
    # negations
    "don't dance",
    "i don't want to dance",
    "please don't open",
    "don't sing now",
    "never close the lid",
    "you should not turn around",
    "i can't sing at all",
    "do not go back",
    # fillers alone
    "babi",
    "hey babi",
    "please",
    "thank you",
    "okay",
    # chat
    "can i chat with you",
    "are you happy",
    "what is newton's first law",
    "tell me a joke",
    "how long should i boil an egg",
    "what time is it now",
    "i had a really nice day today",
    "what is your name",
    "where do you live",
    "do you like music",
    "what is the weather like",
    "how old are you",
    "who made you",
    "my favourite colour is blue",
    "i am going to the market",
    "what should i cook for dinner",
    "how far is the moon",
    "do you have any friends",
    "i feel a little tired",
    "what is two plus two",
    "can you help me with my homework",
    "the train was late again",
    "i like reading books",
    "my cat is sleeping on the sofa",
    "what did you do yesterday",
    "how do plants grow",
    "tell me something interesting",
    "is it going to rain tomorrow",
    "what is the capital of france",
    "i want a cup of tea",
    "good morning",
    "good night",
    "see you later",
    "that sounds great",
    "i don't know",
    "why is the sky blue",
    "how many legs does a spider have",
    "my phone battery is low",
    "we should go for a walk",
    "the movie was too long",
    "where are my keys",
]
TEST_CHAT = [
    # near-misses
    "the museum is open until six",
    "they closed the road for repairs",
    "we danced all night long",
    "the choir will sing on sunday",
    "stop signs are red",
    "the wheels keep turning around",
    "is the pool open on weekends",
    "my sister goes to dance school",
    "close your eyes and relax",
    "i will come back later",
    "come here often",
    "the spinning top fell over",
    "let me look it up",
    "singing makes me happy",
    "open source software is free",
    "a close friend of mine",
    "he looked back at the house",
    "the dancers wore red shoes",
    "turn the page please",
    "can you sing in french",
    "i nodded off during the film",
    "the lid is open",
    "back to the future is a movie",
    "he stopped smoking last year",
    "open the door for the dog",
    # negations
    "don't open up",
    "i don't want you to sing",
    "please don't turn around",
    "never dance again",
    "you don't have to come here",
    "do not close",
    "i won't dance",
    "don't look around",
    # fillers alone
    "okay babi",
    "hi babi",
    "thanks",
    "please babi",
    # chat
    "how are you today",
    "what do you eat",
    "tell me about the stars",
    "i lost my umbrella",
    "can you recommend a good book",
    "how tall is mount everest",
    "what is the meaning of life",
    "my friend is coming to visit",
    "i like cooking pasta",
    "the coffee is too hot",
    "what day is it today",
    "do you dream at night",
    "who is the president",
    "i need new shoes",
    "how do airplanes fly",
    "the garden looks beautiful",
    "what languages do you speak",
    "i forgot my password",
    "can we be friends",
    "how much does it cost",
    "my head hurts",
    "what is your favourite food",
    "i am learning to play guitar",
    "the children are at school",
    "how does a computer work",
    "it is very cold outside",
    "when does the sun set",
    "i really like your voice",
    "what games do you know",
    "have a nice weekend",
    "where is the nearest hospital",
    "my dog loves the park",
    "what is the speed of light",
    "please tell me the news",
    "i am so hungry",
    "the baby is crying",
    "who wrote hamlet",
]

TUNE_BABBLE_TEXTS = [
    "we walked along the river and talked about the summer holidays",
    "the meeting was moved to thursday because the manager was away",
    "she ordered a sandwich and a glass of orange juice",
    "there is a new bakery on the corner of the street",
    "the children were playing football in the garden",
    "he said the report would be ready by the end of the week",
]
TEST_BABBLE_TEXTS = [
    "the library has a large collection of old maps and letters",
    "my uncle repairs bicycles in a small shop near the harbour",
    "they watched the fireworks from the top of the hill",
    "the recipe needs two eggs a cup of flour and some butter",
    "our neighbours are painting their fence a bright yellow",
    "the flight was delayed for three hours because of fog",
]

TUNE_VOICES = [
    Voice("espeak", "en-us", 150),
    Voice("espeak", "en-us", 175),
    Voice("espeak", "en-gb+f3", 160),
    Voice("espeak", "en-gb-x-rp+m2", 170),
    Voice("espeak", "en-us+f4", 145),
    Voice("flite", "kal16", 1.0),
    Voice("festival", "kal_diphone", 1.0),
]
TEST_VOICES = [
    Voice("espeak", "en-gb-scotland+m4", 135),
    Voice("espeak", "en-029+f2", 165),
    Voice("espeak", "en-us-nyc+m6", 195),
    Voice("espeak", "en-gb-x-gbclan+f5", 150),
    Voice("espeak", "en-gb-x-gbcwmd+m1", 180),
    Voice("flite", "slt", 1.0),
    Voice("flite", "rms", 1.2),
    Voice("flite", "awb", 0.9),
    Voice("festival", "cmu_us_slt_arctic_hts", 1.0),
    Voice("festival", "ked_diphone", 1.15),
]
# Added in the third round (tuning only, the test split untouched): more tuning voices
# and more negations and near-misses, spoken after the first plan so every earlier clip
# stays what it was (`_plan`).
TUNE_EXTRA_VOICES = [
    Voice("espeak", "en-us+m3", 165),
    Voice("espeak", "en-gb+m7", 140),
    Voice("espeak", "en-gb-x-rp+f1", 185),
    Voice("espeak", "en-us+klatt2", 155),
    Voice("flite", "kal", 1.1),
]
TUNE_EXTRA_CHAT = [
    # negations of commands, as people say them
    "don't open it",
    "please do not dance",
    "never spin around",
    "don't come here",
    "do not sing",
    "don't turn around now",
    "please don't close up",
    "i don't want you to spin",
    "don't nod",
    "don't look up there",
    "never go back there",
    "do not rotate",
    "please don't sing a song",
    "don't fold up",
    "do not open up",
    "don't back off",
    # states and near-misses
    "the window is open",
    "the box is closed",
    "is the door open",
    "the gate was open all night",
    "the bakery is closed on sundays",
    "the door is shut",
    "we danced all night",
    "the singer came back",
]
# Commands that end in a tail ("now", "again"): the speaker pauses before it, where an
# early end would cut them (third round, "Endpointing").
TUNE_EXTRA_COMMANDS: dict[str, list[str]] = {
    "open": ["open up now", "babi open again"],
    "close": ["close up now", "fold up again"],
    "come_on": ["come here now", "come on now"],
    "dance": ["dance again", "babi dance now"],
    "sing": ["sing again", "sing a song now"],
    "rotate": ["spin now", "turn around again"],
    "stop": ["stop it now"],
    "nod": ["nod again"],
    "look": ["take a look now"],
    "back_off": ["go back now"],
}
# Added in the sixth round (tuning only): the name after a call ("hi babi ..."), which the
# first plan has only in chat, planned after everything so every earlier clip stays.
TUNE_CALL_COMMANDS: dict[str, list[str]] = {
    "open": ["hi babi open"],
    "close": ["ok babi close up"],
    "come_on": ["hey babi come here"],
    "dance": ["okay babi dance"],
    "sing": ["hi babi sing a song"],
    "rotate": ["hey babi turn around"],
    "stop": ["ok babi stop it"],
    "nod": ["okay babi nod"],
    "look": ["hi babi look around"],
    "back_off": ["hey babi go back"],
}
ADDED_TUNE_COMMANDS = (TUNE_EXTRA_COMMANDS, TUNE_CALL_COMMANDS)
"""The command sentences added to the tuning split after its first plan."""


def _sentences(*tables: dict[str, list[str]]) -> set[str]:
    return {t for table in tables for ts in table.values() for t in ts}


# Speakers who pause between words (espeak's word gap): where a command sentence heard so
# far ("open up") may still go on ("... now"). Third round, "Endpointing".
TUNE_PAUSING_VOICES = [
    Voice("espeak", "en-gb+m7", 150, word_gap_ms=150),
    Voice("espeak", "en-us+f4", 165, word_gap_ms=250),
]
TUNE_BABBLE_VOICES = TUNE_VOICES[:6]
TEST_BABBLE_VOICES = TEST_VOICES[:6]

CONDITIONS: dict[str, list[tuple[str, float | None]]] = {
    "tune": [("clean", None), ("white", 20), ("white", 10), ("babble", 20), ("babble", 10)],
    "test": [("clean", None), ("white", 20), ("white", 10), ("babble", 20), ("babble", 10), ("pink", 20), ("pink", 10)],
}
VOICES_PER_COMMAND = 3
VOICES_PER_CHAT = 2
TAIL_S = 1.3
"""Silence after speech: more than the end-of-utterance silence and the VAD's hangover."""


@dataclass(frozen=True, slots=True)
class Item:
    """One clip of the corpus: speech in [speech_start, speech_end] seconds of `pcm`."""

    split: str
    kind: str
    """``command`` or ``chat``."""
    text: str
    command: str | None
    voice: str
    noise: str
    snr_db: float | None
    pcm: bytes
    speech_start: float
    speech_end: float
    source: str = "synthetic"
    """``synthetic`` or where a human recording comes from."""

    @property
    def condition(self) -> str:
        return "clean" if self.snr_db is None else f"{self.noise} {self.snr_db:g} dB"

    @property
    def key(self) -> str:
        """Unique within a split."""
        return f"{self.kind}|{self.text}|{self.voice}|{self.condition}"

    @property
    def duration(self) -> float:
        return len(self.pcm) / (2 * RATE)


def cache_dir() -> Path:
    root = os.environ.get("BABI_CORPUS_DIR")
    return Path(root) if root else Path.home() / ".cache" / "babi" / "voice-corpus"


def _texts(split: str) -> tuple[dict[str, list[str]], list[str], list[Voice]]:
    if split == "tune":
        return TUNE_COMMANDS, TUNE_CHAT, TUNE_VOICES
    if split == "test":
        return TEST_COMMANDS, TEST_CHAT, TEST_VOICES
    raise ValueError(f"split must be tune or test, got {split!r}")


def _plan(split: str) -> list[tuple[str, str, str | None, Voice]]:
    """(kind, text, command, voice) for every utterance of the split, voices drawn by seed."""
    commands, chat, voices = _texts(split)
    rng = random.Random(f"babi-corpus-{split}-{VERSION}")
    plan: list[tuple[str, str, str | None, Voice]] = []
    for name, sentences in commands.items():
        for text in sentences:
            plan += [("command", text, name, v) for v in rng.sample(voices, VOICES_PER_COMMAND)]
    for text in chat:
        plan += [("chat", text, None, v) for v in rng.sample(voices, VOICES_PER_CHAT)]
    if split == "tune":
        extra = random.Random(f"babi-corpus-tune-extra-{VERSION}")
        for name, sentences in commands.items():
            for text in sentences:
                plan += [("command", text, name, v) for v in extra.sample(TUNE_EXTRA_VOICES, 2)]
        plan += [("chat", text, None, extra.choice(TUNE_EXTRA_VOICES)) for text in chat]
        for text in TUNE_EXTRA_CHAT:
            plan += [("chat", text, None, v) for v in extra.sample(voices + TUNE_EXTRA_VOICES, VOICES_PER_CHAT)]
        for name, sentences in TUNE_EXTRA_COMMANDS.items():
            for text in sentences:
                plan += [("command", text, name, v) for v in extra.sample(voices + TUNE_EXTRA_VOICES, 2)]
        for name, sentences in [*commands.items(), *TUNE_EXTRA_COMMANDS.items()]:
            for text in sentences:
                if len(text.split()) > 1:
                    plan.append(("command", text, name, extra.choice(TUNE_PAUSING_VOICES)))
        calls = random.Random(f"babi-corpus-tune-calls-{VERSION}")
        for name, sentences in TUNE_CALL_COMMANDS.items():
            for text in sentences:
                plan += [("command", text, name, v) for v in calls.sample(voices + TUNE_EXTRA_VOICES, 3)]
    return plan


def _synth_cached(text: str, voice: Voice, store: Path) -> np.ndarray:
    path = store / f"{speech.digest(text, voice.label)}.npy"
    if path.exists():
        return np.load(path)
    x = speech.synthesize(text, voice)
    tmp = path.with_suffix(".tmp.npy")
    np.save(tmp, x)
    tmp.replace(path)
    return x


def _progress(total: int, desc: str, enabled: bool):  # type: ignore[no-untyped-def]
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit="clip", file=sys.stderr)


def synthesize_split(split: str, *, progress: bool = True) -> dict[tuple[str, str], np.ndarray]:
    """Clean speech for every (text, voice label) of the split, plus its babble talkers."""
    store = cache_dir() / f"v{VERSION}" / "speech"
    store.mkdir(parents=True, exist_ok=True)
    jobs = {(text, voice.label): (text, voice) for _, text, _, voice in _plan(split)}
    texts, voices = (
        (TUNE_BABBLE_TEXTS, TUNE_BABBLE_VOICES) if split == "tune" else (TEST_BABBLE_TEXTS, TEST_BABBLE_VOICES)
    )
    for text, voice in zip(texts, voices):
        jobs[(text, voice.label)] = (text, voice)
    bar = _progress(len(jobs), f"synthesizing {split}", progress)
    out: dict[tuple[str, str], np.ndarray] = {}
    with ThreadPoolExecutor(max_workers=2) as pool:
        for key, x in zip(jobs, pool.map(lambda tv: _synth_cached(*tv, store), jobs.values())):
            out[key] = x
            if bar is not None:
                bar.update(1)
    if bar is not None:
        bar.close()
    return out


def _noise(kind: str, n: int, rng: np.random.Generator, talkers: list[np.ndarray]) -> np.ndarray | None:
    if kind == "clean":
        return None
    if kind == "white":
        return speech.white(n, rng)
    if kind == "pink":
        return speech.pink(n, rng)
    if kind == "babble":
        return speech.babble(talkers, n, rng)
    raise ValueError(f"unknown noise {kind!r}")


def human_recordings() -> list[speech.Recording]:
    return speech.alsa_recordings() + speech.pocketsphinx_recordings(cache_dir() / "downloads")


def items(split: str, *, progress: bool = True, humans: bool | None = None) -> list[Item]:
    """Every clip of `split` in every condition, mixed from the cached speech."""
    clean = synthesize_split(split, progress=progress)
    texts, voices = (
        (TUNE_BABBLE_TEXTS, TUNE_BABBLE_VOICES) if split == "tune" else (TEST_BABBLE_TEXTS, TEST_BABBLE_VOICES)
    )
    talkers = [clean[(t, v.label)] for t, v in zip(texts, voices)]
    utterances: list[tuple[str, str, str | None, str, np.ndarray, str]] = [
        (kind, text, command, voice.label, clean[(text, voice.label)], "synthetic")
        for kind, text, command, voice in _plan(split)
    ]
    if humans if humans is not None else split == "test":
        for rec in human_recordings():
            utterances.append(("chat", rec.what, None, rec.name, speech.level(rec.audio, -20.0), rec.source))
    out: list[Item] = []
    for noise, snr in CONDITIONS[split]:
        for index, (kind, text, command, voice, x, source) in enumerate(utterances):
            seed = int(speech.digest(split, noise, snr, text, voice, index), 16) % 2**32
            rng = np.random.default_rng(seed)
            lead = rng.uniform(0.5, 0.9) if split == "tune" else rng.uniform(0.4, 1.2)
            lead_n, tail_n = int(lead * RATE), int(TAIL_S * RATE)
            padded = np.concatenate([np.zeros(lead_n, np.float32), x, np.zeros(tail_n, np.float32)])
            mixed = speech.mix(padded, _noise(noise, len(padded), rng, talkers), snr)
            out.append(
                Item(
                    split=split,
                    kind=kind,
                    text=text,
                    command=command,
                    voice=voice,
                    noise=noise,
                    snr_db=snr,
                    pcm=speech.to_pcm16(mixed),
                    speech_start=lead_n / RATE,
                    speech_end=(lead_n + len(x)) / RATE,
                    source=source,
                )
            )
    return out


def added(item_key: str) -> bool:
    """Whether a tuning clip (by key) was added after the first plan (third and sixth rounds)."""
    _, text, voice, _ = item_key.split("|")
    extra_commands = _sentences(*ADDED_TUNE_COMMANDS)
    extra_voices = {v.label for v in TUNE_EXTRA_VOICES + TUNE_PAUSING_VOICES}
    return voice in extra_voices or text in TUNE_EXTRA_CHAT or text in extra_commands


def speech_bounds(split: str) -> dict[str, tuple[float, float]]:
    """Where the speech lies in each clip of `split` (`Item.speech_start`, `speech_end`), by
    key, without mixing any noise: the same seeds as `items`."""
    clean = synthesize_split(split, progress=False)
    utterances = [(kind, text, voice.label, len(clean[(text, voice.label)])) for kind, text, _, voice in _plan(split)]
    if split == "test":
        utterances += [("chat", rec.what, rec.name, len(rec.audio)) for rec in human_recordings()]
    out: dict[str, tuple[float, float]] = {}
    for noise, snr in CONDITIONS[split]:
        condition = "clean" if snr is None else f"{noise} {snr:g} dB"
        for index, (kind, text, voice, n) in enumerate(utterances):
            seed = int(speech.digest(split, noise, snr, text, voice, index), 16) % 2**32
            rng = np.random.default_rng(seed)
            lead = rng.uniform(0.5, 0.9) if split == "tune" else rng.uniform(0.4, 1.2)
            lead_n = int(lead * RATE)
            out[f"{kind}|{text}|{voice}|{condition}"] = (lead_n / RATE, (lead_n + n) / RATE)
    return out


def check_disjoint() -> None:
    """The splits share no sentence, voice or babble text (run by the tests)."""
    for a, b, what in (
        (
            _sentences(TUNE_COMMANDS, *ADDED_TUNE_COMMANDS),
            _sentences(TEST_COMMANDS),
            "command",
        ),
        (set(TUNE_CHAT + TUNE_EXTRA_CHAT), set(TEST_CHAT), "chat"),
        (
            {v.label for v in TUNE_VOICES + TUNE_EXTRA_VOICES + TUNE_PAUSING_VOICES},
            {v.label for v in TEST_VOICES},
            "voice",
        ),
        ({v.name for v in TUNE_VOICES + TUNE_EXTRA_VOICES}, {v.name for v in TEST_VOICES}, "voice name"),
        (set(TUNE_BABBLE_TEXTS), set(TEST_BABBLE_TEXTS), "babble text"),
    ):
        shared = a & b
        if shared:
            raise AssertionError(f"{what}s in both splits: {sorted(shared)}")


def describe(all_items: list[Item]) -> dict[str, object]:
    by: dict[str, dict[str, int]] = {}
    for it in all_items:
        row = by.setdefault(it.condition, {"command": 0, "chat": 0})
        row[it.kind] += 1
    return {
        "clips": len(all_items),
        "audio_s": round(sum(it.duration for it in all_items), 1),
        "by_condition": by,
        "voices": sorted({it.voice for it in all_items}),
        "human_recordings": sorted({it.voice for it in all_items if it.source != "synthetic"}),
    }


def iter_split(split: str) -> Iterator[Item]:
    yield from items(split)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--list", choices=["tune", "test"], help="print the clips of a split (JSON lines)")
    parser.add_argument("--no-progress", action="store_true")
    args = parser.parse_args(argv)
    check_disjoint()
    if args.list:
        for it in items(args.list, progress=not args.no_progress):
            row = {k: getattr(it, k) for k in ("kind", "text", "command", "voice", "noise", "snr_db", "source")}
            row.update(speech_start=round(it.speech_start, 3), speech_end=round(it.speech_end, 3))
            print(json.dumps(row))
        return 0
    for split in ("tune", "test"):
        print(split, json.dumps(describe(items(split, progress=not args.no_progress))))
    return 0


if __name__ == "__main__":
    sys.exit(main())
