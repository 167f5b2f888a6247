"""The trajectory picture."""

from __future__ import annotations

from pathlib import Path

import matplotlib.image
import pytest

from babi.errors import ConfigError
from firmware_emulator.emulator import Emulator
from firmware_emulator.render import render


def busy_emulator() -> Emulator:
    emu = Emulator(watchdog_s=0)
    emu.body.add_box(x_m=0.4, y_m=0.0)
    t = 0.0
    for code, ms in [("00002+", 900), ("00010+", 1000), ("01200+", 500), ("01100+", 2000), ("00000+", 200)]:
        emu.feed(code.encode(), t)
        t += ms / 1000
    emu.feed(b"junk+", t)
    emu.advance(t)
    return emu


def test_png_is_a_real_picture_of_the_run(tmp_path: Path) -> None:
    out = render(busy_emulator(), tmp_path / "sub" / "run.png")
    image = matplotlib.image.imread(out)
    height, width = image.shape[:2]
    assert width > 800 and height > 500
    assert image[..., :3].std() > 0.05  # not a blank canvas


def test_svg_says_what_happened(tmp_path: Path) -> None:
    out = render(busy_emulator(), tmp_path / "run.svg")
    text = out.read_text()
    assert text.lstrip().startswith("<?xml") and "<svg" in text
    assert "discarded runs 1" in text and "height 170" in text


def test_other_extensions_are_refused(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="run.gif"):
        render(Emulator(), tmp_path / "run.gif")
    assert not (tmp_path / "run.gif").exists()
