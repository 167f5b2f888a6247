import pytest
from hypothesis import given
from hypothesis import strategies as st

from babi.errors import BabiError, ProtocolError
from babi.protocol import MOTORS, STOP, Drive, Motor, MotorCode

codes = st.text(alphabet="012", min_size=5, max_size=5).map(lambda s: s + "+")


@given(codes)
def test_every_valid_code_round_trips(text: str) -> None:
    code = MotorCode.parse(text)
    assert str(code) == text
    assert bytes(code) == text.encode()
    assert MotorCode.parse(bytes(code)) == code
    assert MotorCode.from_drives(code.as_dict()) == code


@given(st.text(max_size=12) | st.binary(max_size=12))
def test_any_input_parses_or_fails_with_protocol_error(data: str | bytes) -> None:
    try:
        code = MotorCode.parse(data)
    except ProtocolError as exc:
        assert isinstance(exc, BabiError)
        assert str(exc)
    else:
        assert str(code) == (data.decode() if isinstance(data, bytes) else data)


@given(codes, st.integers(min_value=0, max_value=4), st.characters(exclude_characters="012"))
def test_bad_motor_character_is_named_with_its_position(text: str, index: int, bad: str) -> None:
    broken = text[:index] + bad + text[index + 1 :]
    with pytest.raises(ProtocolError) as info:
        MotorCode.parse(broken)
    if len(broken) == 6:
        assert info.value.position == index + 1
        assert repr(bad) in str(info.value)
        assert MOTORS[index].key in str(info.value)


def test_terminator_and_length_errors() -> None:
    with pytest.raises(ProtocolError, match="position 6"):
        MotorCode.parse("00002-")
    with pytest.raises(ProtocolError, match="5 characters"):
        MotorCode.parse("0000+")
    with pytest.raises(ProtocolError, match="non-ASCII"):
        MotorCode.parse(b"\xff0000+")


def test_motor_order_matches_thesis_fig_34() -> None:
    code = MotorCode.parse("21000+")
    assert code[Motor.CAMERA_LIFT] is Drive.FORWARD
    assert code["left_wheel"] is Drive.REVERSE
    assert code["right_wheel"] is Drive.STOP
    assert MotorCode.parse("00002+")["upper_joint"] is Drive.FORWARD
    assert MotorCode.parse("00010+")["lower_joint"] is Drive.REVERSE
    assert MotorCode.from_drives({"left_wheel": "reverse", "right_wheel": "forward"}) == MotorCode.parse("01200+")
    assert STOP.is_stop and str(STOP) == "00000+"
    assert STOP.replace(upper_joint="2") == MotorCode.parse("00002+")


def test_unknown_motor_and_drive_names() -> None:
    with pytest.raises(ProtocolError, match="unknown motor 'tail'"):
        MotorCode.from_drives({"tail": "forward"})
    with pytest.raises(ProtocolError, match="unknown drive"):
        Drive.parse("sideways")
