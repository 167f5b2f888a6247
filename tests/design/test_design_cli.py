from __future__ import annotations

import json
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from babi.cli import main


def run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_new_show_export_list(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    store = str(tmp_path / "store")
    code, out, _ = run(capsys, "design", "--store", store, "new", "Calm", "--seed", "3")
    assert code == 0 and "calm:" in out
    saved = json.loads((tmp_path / "store" / "calm.json").read_text())
    # the same seed draws the same design
    run(capsys, "design", "--store", str(tmp_path / "other"), "new", "calm", "--seed", "3")
    assert json.loads((tmp_path / "other" / "calm.json").read_text())["genes"] == saved["genes"]

    code, out, _ = run(
        capsys, "design", "--store", store, "show", "calm", "--svg", str(tmp_path / "f.svg"), "--frame", "b"
    )
    assert code == 0 and "p10 upper_angle" in out and "motion:" in out
    assert ET.parse(tmp_path / "f.svg").getroot().tag.endswith("svg")

    for suffix in (".json", ".svg", ".toml"):
        out_file = tmp_path / f"calm{suffix}"
        code, _, _ = run(capsys, "design", "--store", store, "export", "calm", "--out", str(out_file))
        assert code == 0 and out_file.stat().st_size > 0
    assert json.loads((tmp_path / "calm.json").read_text())["genes"] == saved["genes"]

    code, out, _ = run(capsys, "design", "--store", store, "list")
    names = [line.split()[0] for line in out.splitlines()]
    assert names == ["anger", "calm", "pleasure", "sadness", "surprise"]


def test_user_errors_exit_1_with_a_message(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    store = str(tmp_path)
    code, _, err = run(capsys, "design", "--store", store, "new", "x", "--genes", "1,2,3")
    assert code == 1 and "10 genes" in err
    code, _, err = run(capsys, "design", "--store", store, "show", "nobody")
    assert code == 1 and "no design named 'nobody'" in err
    code, _, err = run(capsys, "design", "--store", store, "export", "anger", "--out", str(tmp_path / "a.png"))
    assert code == 1 and "use .json, .svg or .toml" in err
    run(capsys, "design", "--store", store, "new", "x", "--genes", "1,1,1,1,1,1,1,1,1,1")
    code, _, err = run(capsys, "design", "--store", store, "new", "x", "--seed", "1")
    assert code == 1 and "exists already" in err


def test_the_wireframe_is_each_designs_own(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    files = {}
    for name in ("pleasure", "sadness", "anger", "surprise"):
        files[name] = tmp_path / f"{name}.svg"
        code, out, _ = run(
            capsys, "design", "--store", str(tmp_path / "s"), "show", name, "--wireframe", str(files[name])
        )
        assert code == 0 and "its face" in out
    texts = {name: path.read_text() for name, path in files.items()}
    assert len(set(texts.values())) == 4  # four designs, four figures
    for text in texts.values():
        assert len(ET.fromstring(text).findall(".//{http://www.w3.org/2000/svg}path")) == 32
