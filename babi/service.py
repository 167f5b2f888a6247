"""Install babi as a systemd service, the way docs/systemd.md describes, in one command.

`install_system` does what the recipe did by hand and what it got wrong: it creates the
``babi`` user with only the groups this host has (no ``bluetooth`` group without BlueZ),
makes the state directory before anything runs as that user, writes the config and the
unit from the copies shipped in the package (``babi/data``), and fetches the speech model
as the service user. `root` puts it all under another directory (a container image being
built, or a test): users are then made with ``useradd --prefix`` and nothing is started.
`install_user` writes a ``systemctl --user`` unit instead.
"""

from __future__ import annotations

import ipaddress
import logging
import os
import re
import shutil
import subprocess
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from urllib.parse import urlsplit

from babi.errors import BabiError

log = logging.getLogger(__name__)

USER = "babi"
GROUPS = ("dialout", "bluetooth", "audio")
"""Serial adapters, BLE through BlueZ, the sound card: joined where the host has them."""
CONFIG = Path("/etc/babi/config.toml")
STATE = Path("/var/lib/babi")
UNIT = Path("/etc/systemd/system/babi.service")
PROTECTED = (Path("/home"), Path("/root"), Path("/run/user"))
"""What ProtectHome= hides from the service: babi must not be installed there."""


class ServiceError(BabiError):
    """The service cannot be installed as asked; the message says what to change."""


def shipped(name: str) -> str:
    """A file shipped in ``babi/data``: config.toml, babi.service, babi-user.service, systemd.md."""
    return resources.files("babi").joinpath("data", name).read_text(encoding="utf-8")


def shipped_path(name: str) -> Path:
    return Path(str(resources.files("babi").joinpath("data", name)))


def defaults_text() -> str:
    """The documented defaults: config.toml as shipped (`babi config defaults`)."""
    return shipped("config.toml")


@dataclass
class Report:
    """What an install did, line by line, and what is left for the user to run."""

    done: list[str] = field(default_factory=list)
    next: list[str] = field(default_factory=list)

    def did(self, line: str) -> None:
        log.info("%s", line)
        self.done.append(line)


def render_unit(
    template: str,
    *,
    exec_start: str,
    groups: Sequence[str] | None = None,
    documentation: str | None = None,
) -> str:
    """The shipped unit with this host's ExecStart, supplementary groups and docs path."""
    text = re.sub(r"(?m)^ExecStart=.*$", lambda _: f"ExecStart={exec_start}", template, count=1)
    if groups is not None:
        line = f"SupplementaryGroups={' '.join(groups)}" if groups else ""
        text = re.sub(r"(?m)^SupplementaryGroups=.*\n", lambda _: f"{line}\n" if line else "", text, count=1)
    if documentation:
        text = re.sub(
            r"(?m)^(Description=.*)$", lambda m: f"{m.group(1)}\nDocumentation={documentation}", text, count=1
        )
    return text


def python_command(executable: str | None = None) -> str:
    """How the unit starts this very installation of babi."""
    return f"{executable or sys.executable} -m babi"


def check_reachable_by_service(executable: str) -> None:
    path = Path(executable).absolute()
    for hidden in PROTECTED:
        if path.is_relative_to(hidden):
            raise ServiceError(
                f"babi runs from {path}, under {hidden}, which the service cannot see (ProtectHome=yes): "
                "install it where the service can, e.g. python3 -m venv /opt/babi/venv && "
                "/opt/babi/venv/bin/pip install babi, then run /opt/babi/venv/bin/babi service install"
            )


class System:
    """The host the service goes onto: `root` (/ or a directory standing for it), its users
    and groups (read from root/etc), and how commands run (`run`, replaced in tests only to
    record what would run as another user)."""

    def __init__(self, root: Path = Path("/"), run: Callable[[list[str]], None] | None = None) -> None:
        self.root = root
        self.run = run or _run

    @property
    def is_host(self) -> bool:
        return self.root.resolve() == Path("/")

    def path(self, absolute: Path) -> Path:
        return self.root / absolute.relative_to("/")

    def groups(self) -> set[str]:
        return {line.split(":", 1)[0] for line in _lines(self.path(Path("/etc/group")))}

    def user(self, name: str) -> tuple[int, int] | None:
        for line in _lines(self.path(Path("/etc/passwd"))):
            parts = line.split(":")
            if len(parts) >= 4 and parts[0] == name:
                return int(parts[2]), int(parts[3])
        return None

    def prefix(self) -> list[str]:
        return [] if self.is_host else ["--prefix", str(self.root)]


def install_system(
    system: System,
    *,
    user: str = USER,
    executable: str | None = None,
    model: str | None = "en",
    model_from: Path | None = None,
    chat_url: str = "",
) -> Report:
    """Make the user and its groups, the directories, the config, the unit and the model."""
    report = Report()
    if system.is_host and os.geteuid() != 0:
        raise ServiceError("installing the system service needs root: run it with sudo (or use --user)")
    executable = executable or sys.executable
    check_reachable_by_service(executable)
    wanted = [g for g in GROUPS if g in system.groups()]
    missing = [g for g in GROUPS if g not in wanted]
    ids = system.user(user)
    if ids is None:
        command = [
            "useradd", "--system", "--user-group", "--home-dir", str(STATE), "--no-create-home",
            "--shell", "/usr/sbin/nologin", *system.prefix(),
        ]  # fmt: skip
        if wanted:
            command += ["--groups", ",".join(wanted)]
        system.run([*command, user])
        report.did(f"made the system user {user}" + (f" in groups {', '.join(wanted)}" if wanted else ""))
    elif wanted:
        system.run(["usermod", "--append", "--groups", ",".join(wanted), *system.prefix(), user])
        report.did(f"user {user} exists; added it to {', '.join(wanted)}")
    if missing:
        report.did(f"no {', '.join(missing)} group on this host: skipped (install bluez for BLE, alsa for sound)")
    ids = system.user(user)
    if ids is None:
        raise ServiceError(f"useradd ran but {system.path(Path('/etc/passwd'))} has no user {user}")
    uid, gid = ids

    state = system.path(STATE)
    state.mkdir(parents=True, exist_ok=True)
    os.chown(state, uid, gid)
    state.chmod(0o750)
    report.did(f"state directory {state} (owner {user}, 0750)")
    config = system.path(CONFIG)
    config.parent.mkdir(parents=True, exist_ok=True)
    if config.exists():
        report.did(f"kept the existing {config}")
    else:
        config.write_text(defaults_text(), encoding="utf-8")
        config.chmod(0o644)
        report.did(f"wrote the documented defaults to {config} (edit it, then restart babi)")

    unit = system.path(UNIT)
    unit.parent.mkdir(parents=True, exist_ok=True)
    unit.write_text(
        render_unit(
            shipped("babi.service"),
            exec_start=f"{python_command(executable)} run --config {CONFIG}",
            groups=wanted,
            documentation=f"file://{shipped_path('systemd.md')}",
        ),
        encoding="utf-8",
    )
    unit.chmod(0o644)
    report.did(f"wrote {unit}")
    if chat_url and not _is_loopback(chat_url):
        dropin = unit.with_name("babi.service.d") / "chat-network.conf"
        dropin.parent.mkdir(exist_ok=True)
        dropin.write_text(
            "# chat.base_url is not on this host: let the service reach the network.\n[Service]\nIPAddressDeny=\n",
            encoding="utf-8",
        )
        report.did(f"wrote {dropin}: chat.base_url {chat_url} is not loopback")

    if model_from is not None:
        target = install_model_copy(model_from, state / "babi" / "models", uid, gid)
        report.did(f"copied the speech model to {target}")
    elif model:
        if system.is_host:
            system.run(
                [
                    "runuser",
                    "-u",
                    user,
                    "--",
                    "env",
                    f"HOME={STATE}",
                    f"XDG_DATA_HOME={STATE}",
                    executable,
                    "-m",
                    "babi",
                    "model",
                    "download",
                    model,
                    "--no-progress",
                ]
            )
            report.did(f"downloaded the {model!r} speech model as {user}")
        else:
            models = state / "babi" / "models"
            system.run([executable, "-m", "babi", "model", "download", model, "--no-progress", "--dir", str(models)])
            _chown_tree(state / "babi", uid, gid)
            report.did(f"downloaded the {model!r} speech model into {models} (owner {user})")

    if system.is_host and Path("/run/systemd/system").is_dir():
        system.run(["systemctl", "daemon-reload"])
        report.next.append("sudo systemctl enable --now babi")
    else:
        report.next.append("systemctl daemon-reload && systemctl enable --now babi (on the target host)")
    report.next.append("journalctl -u babi -f; babi status (the socket is /run/babi/babi.sock)")
    return report


def install_user(
    *,
    config_home: Path | None = None,
    executable: str | None = None,
    model: str | None = "en",
    run: Callable[[list[str]], None] | None = None,
) -> Report:
    """A ``systemctl --user`` unit, and the user's config if there is none yet."""
    run = run or _run
    report = Report()
    home = config_home or Path(os.environ.get("XDG_CONFIG_HOME") or Path.home() / ".config")
    executable = executable or sys.executable
    config = home / "babi" / "config.toml"
    if config.exists():
        report.did(f"kept the existing {config}")
    else:
        config.parent.mkdir(parents=True, exist_ok=True)
        config.write_text(defaults_text(), encoding="utf-8")
        report.did(f"wrote the documented defaults to {config}")
    unit = home / "systemd" / "user" / "babi.service"
    unit.parent.mkdir(parents=True, exist_ok=True)
    unit.write_text(
        render_unit(
            shipped("babi-user.service"),
            exec_start=f"{python_command(executable)} run --config %E/babi/config.toml",
            documentation=f"file://{shipped_path('systemd.md')}",
        ),
        encoding="utf-8",
    )
    report.did(f"wrote {unit}")
    if model:
        run([executable, "-m", "babi", "model", "download", model, "--no-progress"])
        report.did(f"downloaded the {model!r} speech model")
    report.next.append("systemctl --user daemon-reload && systemctl --user enable --now babi")
    report.next.append("loginctl enable-linger $USER (to run it while you are logged out)")
    return report


def install_model_copy(source: Path, models: Path, uid: int, gid: int) -> Path:
    from babi.voice.model import is_model_dir

    if not is_model_dir(source):
        raise ServiceError(f"{source} is not a vosk model folder (see `babi model path`)")
    target = models / source.name
    if target.exists():
        shutil.rmtree(target)
    shutil.copytree(source, target)
    _chown_tree(models.parent, uid, gid)
    return target


def _chown_tree(top: Path, uid: int, gid: int) -> None:
    for directory, _dirs, files in os.walk(top):
        os.chown(directory, uid, gid)
        for name in files:
            os.chown(os.path.join(directory, name), uid, gid, follow_symlinks=False)


def _is_loopback(url: str) -> bool:
    host = urlsplit(url).hostname or ""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def _lines(path: Path) -> list[str]:
    try:
        return [line for line in path.read_text(encoding="utf-8").splitlines() if line and not line.startswith("#")]
    except FileNotFoundError:
        return []


def _run(command: list[str]) -> None:
    log.info("running %s", " ".join(command))
    try:
        subprocess.run(command, check=True, stdin=subprocess.DEVNULL)
    except FileNotFoundError:
        raise ServiceError(f"{command[0]} is not installed on this host") from None
    except subprocess.CalledProcessError as exc:
        raise ServiceError(f"`{' '.join(command)}` failed with exit status {exc.returncode}") from None
