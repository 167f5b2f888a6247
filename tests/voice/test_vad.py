"""The segmenter on synthetic durations, and webrtcvad on real audio."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from babi.errors import ConfigError
from babi.voice.capture.source import frame_bytes
from babi.voice.vad import End, EndReason, Segmenter, Speech, SpeechDetector, Start, VadConfig
from tests.support.clips import silence

from .support import clip, needs_espeak

CFG = VadConfig(
    frame_ms=30, speech_start_ms=90, pre_roll_ms=300, end_silence_ms=480, min_speech_ms=150, max_utterance_ms=3000
)


def feed(seg: Segmenter[int], pattern: str, ms: float = 30) -> list:
    """Feed one frame per character ('#' speech, '.' non-speech); payload = frame index."""
    out = []
    for i, c in enumerate(pattern):
        out += seg.feed(ms, c == "#", i)
    return out


def kinds(decisions: list) -> str:
    return "".join({Start: "S", Speech: "p", End: "E"}[type(d)] for d in decisions)


def test_utterance_starts_after_speech_start_ms_and_keeps_pre_roll() -> None:
    seg: Segmenter[int] = Segmenter(CFG)
    out = feed(seg, "." * 20 + "###")
    assert kinds(out) == "S"
    start = out[0]
    # 300 ms of pre-roll (10 frames) plus the 3 onset frames, oldest first.
    assert start.frames == tuple(range(10, 23))
    assert start.pre_roll_ms == pytest.approx(300)


def test_two_speech_frames_are_not_enough_and_a_gap_resets_the_onset() -> None:
    seg: Segmenter[int] = Segmenter(CFG)
    assert feed(seg, "..##.##.##....") == []
    assert not seg.in_utterance


def test_pre_roll_is_short_when_speech_starts_at_once() -> None:
    seg: Segmenter[int] = Segmenter(CFG)
    start = feed(seg, "###")[0]
    assert start.frames == (0, 1, 2) and start.pre_roll_ms == 0


def test_ends_after_end_silence_and_not_on_a_shorter_pause() -> None:
    seg: Segmenter[int] = Segmenter(CFG)
    out = feed(seg, "#" * 10 + "." * 15 + "#" * 5 + "." * 16)
    assert kinds(out) == "S" + "p" * 7 + "p" * 15 + "p" * 5 + "p" * 16 + "E"
    end = out[-1]
    assert end.reason is EndReason.SILENCE and end.accepted
    assert end.trailing_silence_ms == pytest.approx(480)
    assert end.voiced_ms == pytest.approx(450)
    assert not seg.in_utterance


def test_too_little_speech_is_not_accepted() -> None:
    seg: Segmenter[int] = Segmenter(VadConfig(speech_start_ms=60, min_speech_ms=150, end_silence_ms=300))
    out = feed(seg, "##" + "." * 10)
    assert kinds(out)[0] == "S" and isinstance(out[-1], End)
    assert out[-1].accepted is False and out[-1].voiced_ms == pytest.approx(60)


def test_monologue_is_cut_at_max_length_and_next_utterance_starts() -> None:
    seg: Segmenter[int] = Segmenter(CFG)
    out = feed(seg, "#" * 150)
    ends = [d for d in out if isinstance(d, End)]
    assert [e.reason for e in ends] == [EndReason.MAX_LENGTH] * len(ends)
    assert all(e.duration_ms == pytest.approx(3000) for e in ends)
    assert kinds(out).count("S") >= 2


def test_flush_closes_an_open_utterance() -> None:
    seg: Segmenter[int] = Segmenter(CFG)
    feed(seg, "#" * 10)
    (end,) = seg.flush()
    assert end.reason is EndReason.FLUSH and end.accepted
    assert seg.flush() == []


def test_durations_not_frame_counts_drive_it() -> None:
    seg: Segmenter[int] = Segmenter(CFG)
    assert kinds(feed(seg, "#", ms=100)) == "S"
    out = feed(seg, "..", ms=240)
    assert isinstance(out[-1], End) and out[-1].trailing_silence_ms == pytest.approx(480)


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"aggressiveness": 4}, "aggressiveness"),
        ({"frame_ms": 25}, "frame_ms"),
        ({"pre_roll_ms": -1}, "pre_roll_ms"),
        ({"end_silence_ms": 10}, "end_silence_ms"),
        ({"max_utterance_ms": 50}, "max_utterance_ms"),
    ],
)
def test_bad_config_names_the_field(kwargs: dict, field: str) -> None:
    with pytest.raises(ConfigError, match=f"vad.{field}"):
        VadConfig(**kwargs)


@settings(max_examples=200, deadline=None)
@given(
    st.lists(st.tuples(st.sampled_from([10.0, 20.0, 30.0]), st.booleans()), max_size=400),
    st.integers(0, 600),
    st.integers(30, 900),
    st.integers(0, 400),
)
def test_decisions_are_always_well_formed(frames: list, pre_roll: int, end_silence: int, min_speech: int) -> None:
    cfg = VadConfig(pre_roll_ms=pre_roll, end_silence_ms=end_silence, min_speech_ms=min_speech, max_utterance_ms=2000)
    seg: Segmenter[int] = Segmenter(cfg)
    decisions = []
    for i, (ms, speech) in enumerate(frames):
        decisions += seg.feed(ms, speech, i)
    decisions += seg.flush()
    open_ = False
    seen: list[int] = []
    for d in decisions:
        if isinstance(d, Start):
            assert not open_
            open_ = True
            seen += list(d.frames)
            assert d.pre_roll_ms <= pre_roll + 30
        elif isinstance(d, Speech):
            assert open_
            seen.append(d.frame)
        else:
            assert open_
            open_ = False
            assert d.duration_ms <= 2000 + 30
            assert d.accepted == (d.voiced_ms >= min_speech)
    assert not open_
    assert seen == sorted(seen) and len(set(seen)) == len(seen), "each frame goes out at most once, in order"


def test_detector_rejects_wrong_frame_size() -> None:
    det = SpeechDetector(3, 30)
    with pytest.raises(ValueError, match="960 bytes"):
        det.is_speech(b"\0" * 320)


def test_detector_on_silence_and_quiet_noise() -> None:
    det = SpeechDetector(3, 30)
    n = frame_bytes(30)
    for pcm in (silence(2.0), silence(5.0, noise_dbfs=-40, seed=1)):
        frames = [pcm[i : i + n] for i in range(0, len(pcm) - n + 1, n)]
        flags = [det.is_speech(f) for f in frames]
        assert sum(flags[5:]) == 0


@needs_espeak
def test_detector_finds_espeak_speech_where_it_is() -> None:
    c = clip("come on")
    det = SpeechDetector(3, 30)
    n = frame_bytes(30)
    flags = [det.is_speech(c.pcm[i : i + n]) for i in range(0, len(c.pcm) - n + 1, n)]
    voiced = [i * 0.03 for i, f in enumerate(flags) if f]
    assert voiced, "no speech found"
    assert c.speech_start - 0.06 <= voiced[0] <= c.speech_start + 0.1
    assert c.speech_end - 0.1 <= voiced[-1] <= c.speech_end + 0.2
