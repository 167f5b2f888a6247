from __future__ import annotations

import json
from pathlib import Path

import pytest

from babi.design.genes import Genes
from babi.design.store import EMOTIONS, Design, DesignStore, default_store_dir
from babi.errors import DesignError
from babi.motions import MotionLibrary


def test_the_four_emotions_ship_with_babi(tmp_path: Path) -> None:
    store = DesignStore(tmp_path / "empty")
    assert set(EMOTIONS) <= set(store.names())
    faces = set()
    for name in EMOTIONS:
        design = store.load(name)
        assert design.name == name and store.is_shipped(name)
        faces.add(design.face_svg())
        motion = design.motion()
        assert motion.name == name and motion.timeline()[-1][1].is_stop
    assert len(faces) == 4


def test_save_load_and_override_a_shipped_design(tmp_path: Path) -> None:
    store = DesignStore(tmp_path)
    mine = Design("Anger", Genes((1,) * 10), "my own")
    path = store.save(mine)
    assert path == tmp_path / "anger.json"
    loaded = store.load("anger")
    assert loaded.genes == Genes((1,) * 10) and loaded.description == "my own" and loaded.created > 0
    assert not store.is_shipped("anger")
    store.remove("anger")
    assert store.load("anger").genes != Genes((1,) * 10)  # back to the shipped one
    with pytest.raises(DesignError, match="exists already"):
        store.save(Design("calm", Genes((2,) * 10)))
        store.save(Design("calm", Genes((3,) * 10)), overwrite=False)


def test_unknown_and_bad_names_are_errors(tmp_path: Path) -> None:
    store = DesignStore(tmp_path)
    with pytest.raises(DesignError, match="no design named 'joy'"):
        store.load("joy")
    with pytest.raises(DesignError, match="design name"):
        store.save(Design("../etc", Genes((1,) * 10)))


@pytest.mark.parametrize(
    ("body", "match"),
    [
        ("{", "not valid JSON"),
        (json.dumps({"schema": "babi.design", "version": 2, "name": "x", "genes": [1] * 10}), "version 2 is newer"),
        (json.dumps({"schema": "babi.design", "version": 1, "name": "x", "genes": [1] * 9}), "field 'genes'"),
        (json.dumps({"schema": "babi.design", "version": 1, "name": "y", "genes": [1] * 10}), "holds design 'y'"),
    ],
)
def test_corrupt_design_files_are_errors_naming_the_file(tmp_path: Path, body: str, match: str) -> None:
    (tmp_path / "x.json").write_text(body)
    with pytest.raises(DesignError, match=match) as info:
        DesignStore(tmp_path).load("x")
    assert str(tmp_path / "x.json") in str(info.value)


def test_store_dir_is_platformdirs_or_the_environment(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.delenv("BABI_DESIGN_DIR", raising=False)
    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path / "xdg"))
    assert default_store_dir() == tmp_path / "xdg" / "babi" / "designs"
    monkeypatch.setenv("BABI_DESIGN_DIR", str(tmp_path / "mine"))
    assert DesignStore().root == tmp_path / "mine"


def test_exported_motion_toml_loads_in_the_motion_library(tmp_path: Path) -> None:
    from babi.cli.design import motion_toml

    motion = DesignStore(tmp_path).load("pleasure").motion()
    path = tmp_path / "pleasure.toml"
    path.write_text(motion_toml(motion))
    loaded = MotionLibrary()
    loaded.load_file(path)
    assert loaded["pleasure"].timeline() == motion.timeline()
