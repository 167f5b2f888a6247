from pathlib import Path

import pytest

from babi.errors import MotionLoadError, UnknownMotionError
from babi.motions import MotionLibrary, parse_motions
from babi.protocol import MotorCode

C = MotorCode.parse


def timeline(name: str) -> list[tuple[int, str]]:
    return [(t, str(c)) for t, c in MotionLibrary.builtin()[name].timeline()]


def test_thesis_sequences() -> None:
    assert timeline("open") == [
        (0, "00002+"),
        (300, "00000+"),
        (1300, "00002+"),
        (1600, "00000+"),
        (2600, "00002+"),
        (2900, "00000+"),
        (3900, "00010+"),
        (4900, "00000+"),
    ]
    assert timeline("close") == [(0, "00020+"), (1000, "00001+"), (1900, "00000+")]
    assert timeline("come on") == [(0, "01000+"), (900, "00100+"), (1800, "00000+")]
    assert timeline("rotation")[0] == (0, "01200+")


def test_dance_and_sing_are_concurrent_tracks_with_audio() -> None:
    lib = MotionLibrary.builtin()
    dance = lib["dance"]
    assert len(dance.motor_tracks) == 2 and len(dance.audio_tracks) == 1
    assert dance.audio_tracks[0].audio is not None and dance.audio_tracks[0].audio.is_file()
    # The spin track and the nod track overlap: wheels and lower joint in one code.
    codes = [str(c) for _, c in dance.timeline()]
    assert "01220+" in codes and "01210+" in codes
    assert dance.timeline()[-1][1].is_stop
    assert len(lib["sing"].motor_tracks) == 2


def test_every_builtin_motion_ends_stopped() -> None:
    for motion in MotionLibrary.builtin().values():
        assert motion.timeline()[-1][1].is_stop
        assert motion.timeline()[-1][0] == motion.duration_ms


def load(text: str) -> list:
    return parse_motions(text, source="test.toml", base_dir=Path("."))


def test_errors_name_file_motion_step_and_field() -> None:
    with pytest.raises(
        MotionLoadError, match=r"test.toml: motion 'wave', track 'arm', step 2: field 'code': .*position 3"
    ):
        load(
            '[[motions.wave.tracks]]\nname = "arm"\nsteps = [{ code = "00002+", ms = 10 }, { code = "00702+", ms = 10 }]\n'
        )
    with pytest.raises(MotionLoadError, match=r"step 1: field 'ms'"):
        load('[[motions.wave.tracks]]\nsteps = [{ code = "00002+", ms = "long" }]\n')
    with pytest.raises(MotionLoadError, match=r"step 1: unknown field\(s\) \['speed'\]"):
        load('[[motions.wave.tracks]]\nsteps = [{ code = "00002+", ms = 5, speed = 3 }]\n')
    with pytest.raises(MotionLoadError, match=r"field 'upper_joint': unknown drive"):
        load('[[motions.wave.tracks]]\nsteps = [{ upper_joint = "up", ms = 5 }]\n')
    with pytest.raises(MotionLoadError, match="not valid TOML"):
        load("[[motions.wave.tracks]\n")
    with pytest.raises(MotionLoadError, match="no such file"):
        load(
            '[[motions.wave.tracks]]\nsteps = [{ code = "00002+", ms = 5 }]\n[[motions.wave.tracks]]\naudio = "nope.wav"\n'
        )


def test_two_tracks_claiming_one_motor_is_a_load_error() -> None:
    text = """
[[motions.clash.tracks]]
name = "a"
steps = [{ left_wheel = "forward", ms = 100 }]
[[motions.clash.tracks]]
name = "b"
steps = [{ left_wheel = "reverse", right_wheel = "forward", ms = 100 }]
"""
    with pytest.raises(MotionLoadError, match="tracks 'a' and 'b' both claim motor left_wheel"):
        load(text)
    with pytest.raises(MotionLoadError, match="both claim"):
        load(
            '[[motions.c.tracks]]\nsteps = [{ code = "00002+", ms = 5 }]\n[[motions.c.tracks]]\nsteps = [{ camera_lift = "forward", ms = 5 }]\n'
        )


def test_declared_motors_bound_a_track() -> None:
    with pytest.raises(MotionLoadError, match="does not claim this motor"):
        load('[[motions.m.tracks]]\nmotors = ["left_wheel"]\nsteps = [{ right_wheel = "forward", ms = 5 }]\n')


def test_merge_holds_each_track_and_stops_ended_ones() -> None:
    [motion] = load("""
[[motions.m.tracks]]
name = "wheels"
steps = [{ left_wheel = "forward", ms = 300 }]
[[motions.m.tracks]]
name = "joint"
steps = [{ ms = 100 }, { upper_joint = "forward", ms = 400 }]
""")
    assert [(t, str(c)) for t, c in motion.timeline()] == [
        (0, "02000+"),
        (100, "02002+"),
        (300, "00002+"),
        (500, "00000+"),
    ]


def test_library_overrides_and_unknown_names(tmp_path: Path) -> None:
    lib = MotionLibrary.builtin()
    extra = tmp_path / "mine.toml"
    extra.write_text(
        '[motions.open]\ndescription = "mine"\n[[motions.open.tracks]]\nsteps = [{ code = "00002+", ms = 5 }]\n'
    )
    lib.load_file(extra)
    assert lib["open"].description == "mine"
    assert lib["Come on"].name == "come_on"
    with pytest.raises(UnknownMotionError, match="no motion named 'fly'.*known: .*open"):
        lib["fly"]
    with pytest.raises(MotionLoadError, match="cannot read"):
        lib.load_file(tmp_path / "missing.toml")
