"""The state directory a config file names, found without loading the whole config, so
that `babi reminders` starts in a few tens of milliseconds."""

from __future__ import annotations

import tomllib
from pathlib import Path

from babi.paths import resolve_state_dir


def state_dir_of_file(config_file: Path | None) -> Path:
    """The state dir a config file names (only ``daemon.state_dir`` is read from it); the
    daemon's full loader reports every other mistake in the file."""
    configured = ""
    base = None
    if config_file is not None:
        try:
            data = tomllib.loads(Path(config_file).read_text(encoding="utf-8"))
        except (OSError, tomllib.TOMLDecodeError) as exc:
            from babi.errors import ConfigError

            raise ConfigError(f"{config_file}: cannot read config: {exc}") from None
        daemon = data.get("daemon", {})
        configured = str(daemon.get("state_dir", "")) if isinstance(daemon, dict) else ""
        base = Path(config_file).resolve().parent
    return resolve_state_dir(configured, base)
