"""`babi emulator` is registered and shares the module's flags."""

from __future__ import annotations

import pytest

from babi.cli import build_parser
from firmware_emulator import cli


def test_babi_emulator_parses_the_same_flags() -> None:
    args = build_parser().parse_args(
        ["emulator", "--pty", "--log", "f.jsonl", "--watchdog", "0.5", "--link", "/tmp/x", "--box", "0.3,-0.1"]
    )
    assert args.func is cli.run
    assert args.watchdog == 0.5 and str(args.log) == "f.jsonl" and args.box == [(0.3, -0.1)]


def test_a_bad_box_is_named(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        build_parser().parse_args(["emulator", "--pty", "--box", "here"])
    assert "--box wants X,Y" in capsys.readouterr().err


@pytest.mark.parametrize("flags, message", [(["--watchdog", "-1"], "--watchdog"), (["--step-hz", "0"], "--step-hz")])
def test_bad_numbers_are_refused_with_the_flag_name(
    flags: list[str], message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert cli.main(["--pty", *flags]) == 1
    assert message in capsys.readouterr().err
