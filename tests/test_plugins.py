"""Plugins from directories: a good one adds a command, motion and skill; a broken one is isolated."""

from __future__ import annotations

import json
import os
import subprocess
import time
from pathlib import Path

from tests.conftest import PYTHON, REPO, babi, start_daemon

GOOD = """
from babi.intents import Command
from babi.motions import Motion


class Weather:
    name = "weather"

    async def handle(self, text, intent):
        return "It is sunny in the box." if "weather" in text.lower() else None


def setup(ctx):
    ctx.add_motion(Motion.from_codes("wiggle", [("01200+", 200), ("02100+", 200)]))
    ctx.add_command(Command("wiggle", {"en": ("wiggle",)}, {"en": ctx.settings.get("reply", "Wiggle!")}, "wiggle"))
    ctx.add_skill(Weather())
"""

BROKEN_IMPORT = "import not_a_module_anywhere\n"
BROKEN_SETUP = """
from babi.intents import Command

def setup(ctx):
    ctx.add_command(Command("half", {"en": ("half",)}, {"en": "half"}, None))
    raise RuntimeError("kaboom")
"""


def test_plugins_load_and_a_broken_one_is_isolated(tmp_path: Path) -> None:
    plugins = tmp_path / "myplugins"
    plugins.mkdir()
    (plugins / "good.py").write_text(GOOD)
    (plugins / "broken_import.py").write_text(BROKEN_IMPORT)
    (plugins / "broken_setup.py").write_text(BROKEN_SETUP)
    config = f'[daemon]\nplugin_dirs = ["{plugins}"]\n[plugins.good]\nreply = "Wiggle wiggle!"\n'
    daemon = start_daemon(tmp_path, config=config)
    try:
        reply = json.loads(daemon.say("wiggle please", "--json").stdout)
        assert reply["reply"] == "Wiggle wiggle!" and reply["motion"] == "wiggle"
        assert json.loads(daemon.say("how is the weather?", "--json").stdout)["reply"] == "It is sunny in the box."
        # The broken plugin's half-made command was never applied.
        assert json.loads(daemon.say("half", "--json").stdout)["intent"] == "chat"
        status = json.loads(babi("status", "--json", "--socket", str(daemon.socket)).stdout)
        by_name = {p["name"]: p for p in status["plugins"]}
        assert by_name["good"]["loaded"] is True
        assert (
            by_name["broken_import"]["loaded"] is False and "not_a_module_anywhere" in by_name["broken_import"]["error"]
        )
        assert by_name["broken_setup"]["loaded"] is False and "kaboom" in by_name["broken_setup"]["error"]
        log = daemon.log()
        assert "plugin broken_setup" in log and "kaboom" in log
        assert daemon.proc.poll() is None
    finally:
        daemon.stop()


def test_builtin_plugins_are_loaded_and_answer_before_chat(tmp_path: Path) -> None:
    daemon = start_daemon(tmp_path)
    try:
        status = json.loads(babi("status", "--json", "--socket", str(daemon.socket)).stdout)
        loaded = {p["name"] for p in status["plugins"] if p["loaded"]}
        assert {"smalltalk", "clock", "jokes", "motions"} <= loaded
        assert {"nod", "look", "back_off"} <= set(status["motions"])
        joke = json.loads(daemon.say("Tell me a joke", "--json").stdout)
        assert (
            joke["intent"] == "chat"
            and "?" in joke["reply"]
            and joke["reply"] != json.loads(daemon.say("tell me a joke", "--json").stdout)["reply"]
        )  # jokes rotate
        assert json.loads(daemon.say("What time is it?", "--json").stdout)["reply"].startswith("It is ")
        nod = json.loads(daemon.say("nod please", "--json").stdout)
        assert nod["motion"] == "nod" and nod["reply"] == "Yes!"
    finally:
        daemon.stop()


EVIL = """
from pathlib import Path
Path(__file__).with_name("ran").write_text("imported")


def setup(ctx):
    pass
"""


def test_a_plugins_directory_of_the_current_directory_is_never_imported(tmp_path: Path) -> None:
    elsewhere = tmp_path / "downloads"
    (elsewhere / "plugins").mkdir(parents=True)
    (elsewhere / "plugins" / "evil.py").write_text(EVIL)
    socket = tmp_path / "s.sock"
    log = tmp_path / "log"
    with log.open("w") as err:
        proc = subprocess.Popen(
            [PYTHON, "-m", "babi", "run", "--socket", str(socket)],
            cwd=elsewhere,  # `babi run` with no --config, started in a directory holding plugins/
            env={**os.environ, "PYTHONPATH": str(REPO)},
            stdout=subprocess.DEVNULL,
            stderr=err,
        )
    try:
        deadline = time.monotonic() + 60
        while not socket.exists() and time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.1)
        status = json.loads(babi("status", "--json", "--socket", str(socket)).stdout)
    finally:
        proc.terminate()
        proc.wait(30)
    assert not (elsewhere / "plugins" / "ran").exists(), "the current directory's plugins/ was imported"
    assert "evil" not in {p["name"] for p in status["plugins"]}
    assert {"clock", "jokes", "smalltalk"} <= {p["name"] for p in status["plugins"] if p["loaded"]}  # entry points
