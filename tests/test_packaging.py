"""The package list in pyproject.toml covers every package, and a built wheel has the data."""

from __future__ import annotations

import subprocess
import sys
import tomllib
import zipfile
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent


def test_every_package_directory_is_listed() -> None:
    config = tomllib.loads((REPO / "pyproject.toml").read_text())
    listed = set(config["tool"]["setuptools"]["packages"])
    found = {
        ".".join(init.parent.relative_to(REPO).parts)
        for top in ("babi", "firmware_emulator")
        for init in (REPO / top).rglob("__init__.py")
    }
    assert found - listed == set(), f"add to [tool.setuptools] packages: {sorted(found - listed)}"


def test_wheel_has_the_motions_tunes_and_builtin_plugins(tmp_path: Path) -> None:
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(tmp_path), str(REPO)],
        check=True,
        capture_output=True,
    )
    [wheel] = tmp_path.glob("babi-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    for name in (
        "babi/motions/library.toml",
        "babi/motions/audio/dance.wav",
        "babi/motions/audio/sing.wav",
        "babi_plugins/smalltalk.py",
        "babi_plugins/motions.toml",
        "firmware_emulator/body.py",
        "babi/web/static/face.html",
        "babi/web/static/control.js",
        "babi/design/face.js",
    ):
        assert name in names, name
    # The service as a user installs it from the wheel: the config, the units, their docs.
    for name, source in {
        "babi/data/config.toml": "config.toml",
        "babi/data/babi.service": "packaging/babi.service",
        "babi/data/babi-user.service": "packaging/babi-user.service",
        "babi/data/systemd.md": "docs/systemd.md",
    }.items():
        assert zipfile.ZipFile(wheel).read(name) == (REPO / source).read_bytes(), name
    entry_points = next(n for n in names if n.endswith("entry_points.txt"))
    text = zipfile.ZipFile(wheel).read(entry_points).decode()
    assert "[babi.plugins]" in text and "clock = babi_plugins.clock" in text
    assert "babi = babi.cli:main" in text
