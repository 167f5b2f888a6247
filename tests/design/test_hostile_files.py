"""Corrupt or hostile design files are skipped with a warning; the daemon starts all the same."""

from __future__ import annotations

import json
import logging
import os
from pathlib import Path

import pytest

from babi.config import FaceConfig
from babi.design.cases import CaseBase
from babi.design.genes import Genes
from babi.design.store import Design, DesignStore
from babi.errors import DesignError
from babi.events import EventBus
from babi.motions import MotionLibrary
from babi.pipeline.face import FaceStage


def hostile_store(root: Path) -> Path:
    root.mkdir()
    (root / "pleasure.json").write_text("[" * 100_000 + "]" * 100_000)  # RecursionError in json before
    (root / "anger.json").write_text('{"schema": "babi.design", "version": ' + "9" * 5000 + "}")
    os.mkfifo(root / "surprise.json")  # reading it would block for ever
    (root / "sadness.json").symlink_to("/dev/zero")  # reading it would never end
    (root / "big.json").write_bytes(b" " * (2 * 1024 * 1024))
    (root / ".pleasure.json.999999999.x.tmp").write_text("{")  # a writer killed half way
    return root


@pytest.mark.parametrize("name", ["pleasure", "anger", "surprise", "sadness", "big"])
def test_each_hostile_file_is_a_design_error(tmp_path: Path, name: str) -> None:
    store = DesignStore(hostile_store(tmp_path / "designs"), include_defaults=False)
    with pytest.raises(DesignError) as error:
        store.load(name)
    assert str(tmp_path) in str(error.value)


def test_the_face_skips_them_with_a_warning_and_shows_the_shipped_designs(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    root = hostile_store(tmp_path / "designs")
    face = FaceStage(FaceConfig(designs_dir=str(root)), EventBus())
    motions = MotionLibrary.builtin()
    with caplog.at_level(logging.WARNING, logger="babi.pipeline.face"):
        face.load(motions)
    assert {"pleasure", "anger", "surprise", "sadness"} <= set(face.designs)
    assert "big" not in face.designs
    warned = [r.getMessage() for r in caplog.records]
    assert sum("skipped" in w for w in warned) == 5 and all(len(w) < 1000 for w in warned)
    assert not (root / ".pleasure.json.999999999.x.tmp").exists()


def test_a_hostile_case_base_is_an_error_not_a_crash(tmp_path: Path) -> None:
    path = tmp_path / "cases.json"
    path.write_text(
        json.dumps({"schema": "babi.design.cases", "version": 1, "dimensions": 10, "cases": []})[:-1]
        + ', "x": '
        + "[" * 50_000
        + "]" * 50_000
        + "}"
    )
    with pytest.raises(DesignError, match="nested too deeply"):
        CaseBase.load(path)


def test_a_saved_design_broken_while_running_keeps_the_one_in_use(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    store = DesignStore(tmp_path / "designs")
    mine = Design("anger", Genes((1, 1, 1, 1, 1, 1, 5, 5, 5, 5)))
    store.save(mine)
    face = FaceStage(FaceConfig(), EventBus(), store=store)
    motions = MotionLibrary.builtin()
    face.load(motions)
    assert face.designs["anger"].genes == mine.genes
    store.path_for("anger").write_text("[" * 100_000 + "]" * 100_000)
    with caplog.at_level(logging.WARNING, logger="babi.pipeline.face"):
        face.refresh(force=True)
        face.refresh(force=True)  # the same broken file: said once
    assert face.designs["anger"].genes == mine.genes
    assert motions["emotion_anger"].timeline() == mine.motion().timeline()
    warned = [r.getMessage() for r in caplog.records if "anger" in r.getMessage()]
    assert len(warned) == 1 and "keeping the one in use" in warned[0]
