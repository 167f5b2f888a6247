"""The chip parser: any byte stream, split anywhere, resynchronising on '+'."""

from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st

from babi.errors import ProtocolError
from babi.protocol import MotorCode
from firmware_emulator.chip import MAX_RUN, WHITESPACE, Chip, Frame, Garbage

codes = st.tuples(*[st.sampled_from("012")] * 5).map(lambda d: MotorCode.parse("".join(d) + "+"))
whitespace = st.binary(max_size=3).map(lambda b: bytes(b" \r\n"[x % 3] for x in b))


def is_valid(chunk: bytes) -> bool:
    try:
        MotorCode.parse(chunk)
    except ProtocolError:
        return False
    return True


# A garbage chunk: bytes without '+', then '+', that is not a valid code once the
# chip has skipped the whitespace in front of it, and short enough not to overflow.
garbage_chunks = (
    st.binary(max_size=MAX_RUN)
    .filter(lambda b: b"+" not in b)
    .map(lambda b: b + b"+")
    .filter(lambda c: not is_valid(c.lstrip(bytes(WHITESPACE))))
)


def feed_split(data: bytes, cuts: list[int]) -> tuple[Chip, list]:
    chip = Chip()
    events = []
    points = sorted({c % (len(data) + 1) for c in cuts})
    start = 0
    for point in [*points, len(data)]:
        events += chip.feed(data[start:point], 1.0)
        start = point
    return chip, events


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=400), st.lists(st.integers(min_value=0), max_size=12))
def test_any_bytes_never_raise_and_every_byte_is_accounted_for(data: bytes, cuts: list[int]) -> None:
    chip, events = feed_split(data, cuts)
    frames = [e for e in events if isinstance(e, Frame)]
    garbage = [e for e in events if isinstance(e, Garbage)]
    assert len(frames) + len(garbage) == len(events)
    accounted = 6 * len(frames) + sum(len(g.data) for g in garbage) + chip.whitespace_skipped + len(chip.pending)
    assert accounted == len(data)
    assert chip.frame_count == len(frames) and chip.garbage_count == len(garbage)
    assert len(chip.pending) <= MAX_RUN
    assert all(len(g.data) <= MAX_RUN + 1 for g in garbage)


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=300), st.lists(st.integers(min_value=0), min_size=1, max_size=12))
def test_split_at_any_point_gives_the_same_result(data: bytes, cuts: list[int]) -> None:
    whole = Chip()
    expected = whole.feed(data, 1.0)
    chip, events = feed_split(data, cuts)
    assert events == expected
    assert chip.pending == whole.pending


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(whitespace, codes), max_size=30), whitespace)
def test_every_frame_of_a_clean_stream_is_accepted(items: list[tuple[bytes, MotorCode]], tail: bytes) -> None:
    data = b"".join(ws + bytes(code) for ws, code in items) + tail
    chip = Chip()
    events = chip.feed(data, 2.5)
    assert events == [Frame(2.5, code) for _, code in items]
    assert chip.garbage_count == 0 and chip.pending == b""


@settings(max_examples=200, deadline=None)
@given(st.lists(st.one_of(codes, garbage_chunks), max_size=25), st.lists(st.integers(min_value=0), max_size=8))
def test_garbage_is_counted_and_frames_around_it_survive(items: list[MotorCode | bytes], cuts: list[int]) -> None:
    data = b"".join(bytes(item) if isinstance(item, MotorCode) else item for item in items)
    chip, events = feed_split(data, cuts)
    expected = [
        Frame(1.0, item) if isinstance(item, MotorCode) else Garbage(1.0, item.lstrip(bytes(WHITESPACE)))
        for item in items
    ]
    assert events == expected
    assert chip.garbage_count == sum(1 for item in items if isinstance(item, bytes))


def test_a_chunk_ending_in_plus_is_discarded_whole() -> None:
    chip = Chip()
    assert chip.feed(b"xx00002+00001+", 0.0) == [Garbage(0.0, b"xx00002+"), Frame(0.0, MotorCode.parse("00001+"))]


def test_echo_style_newlines_between_frames_are_ignored() -> None:
    chip = Chip()
    events = chip.feed(b"00002+\n", 0.0) + chip.feed(b"\r\n 01200+\n", 0.1)
    assert events == [Frame(0.0, MotorCode.parse("00002+")), Frame(0.1, MotorCode.parse("01200+"))]
    assert chip.garbage_count == 0 and chip.whitespace_skipped == 5


def test_whitespace_inside_a_frame_makes_it_garbage() -> None:
    chip = Chip()
    assert chip.feed(b"000 02+", 0.0) == [Garbage(0.0, b"000 02+")]


def test_frame_split_over_two_reads_takes_the_time_of_its_last_byte() -> None:
    chip = Chip()
    assert chip.feed(b"012", 1.0) == []
    assert chip.pending == b"012"
    assert chip.feed(b"00+", 1.5) == [Frame(1.5, MotorCode.parse("01200+"))]


def test_an_overlong_run_is_discarded_and_the_rest_up_to_plus_too() -> None:
    chip = Chip()
    events = chip.feed(b"a" * (MAX_RUN + 1), 0.0)
    assert events == [Garbage(0.0, b"a" * (MAX_RUN + 1))]
    # Still inside the bad run: even a well-formed tail up to '+' is not trusted.
    assert chip.feed(b"00002+", 0.1) == [Garbage(0.1, b"00002+")]
    assert chip.feed(b"00002+", 0.2) == [Frame(0.2, MotorCode.parse("00002+"))]
    assert chip.garbage_count == 2


def test_non_ascii_and_control_bytes_are_garbage_not_errors() -> None:
    chip = Chip()
    events = chip.feed(b"\xff\x00\x1b[A0000\xe9+00000+", 0.0)
    assert events == [Garbage(0.0, b"\xff\x00\x1b[A0000\xe9+"), Frame(0.0, MotorCode.parse("00000+"))]


def test_flush_reports_an_unfinished_frame_as_discarded() -> None:
    chip = Chip()
    chip.feed(b"00002+012", 0.0)
    assert chip.flush(1.0) == [Garbage(1.0, b"012")]
    assert chip.flush(1.0) == [] and chip.pending == b"" and chip.garbage_count == 1
