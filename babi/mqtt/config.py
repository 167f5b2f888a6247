"""Where a broker password comes from, and the TLS context (``[mqtt]`` is in `babi.config`).

A password never sits in the config file (it is often world-readable and copied into bug
reports): it comes from the environment variable that ``password_env`` names, or from
``password_file``, which must be readable by its owner only, as ssh demands of a key.
"""

from __future__ import annotations

import os
import ssl
import stat
from pathlib import Path

from babi.config import MqttConfig
from babi.errors import ConfigError

__all__ = ["MqttConfig", "read_password", "tls_context"]


def read_password(config: MqttConfig, *, base_dir: Path | None = None) -> str | None:
    """The broker password, or None when none is configured; `ConfigError` naming the
    variable or file when it is set but unusable."""
    if config.password_env:
        value = os.environ.get(config.password_env)
        if not value:
            raise ConfigError(f"mqtt.password_env names {config.password_env!r}, which is not set (or empty)")
        return value
    if not config.password_file:
        return None
    path = Path(os.path.expanduser(config.password_file))
    if not path.is_absolute() and base_dir is not None:
        path = base_dir / path
    try:
        st = path.stat()
        if st.st_mode & (stat.S_IRWXG | stat.S_IRWXO):
            raise ConfigError(
                f"mqtt.password_file {path} may be read by others (mode {stat.S_IMODE(st.st_mode):04o}); "
                f"run: chmod 600 {path}"
            )
        lines = path.read_text(encoding="utf-8").splitlines()
    except OSError as exc:
        raise ConfigError(f"mqtt.password_file {path}: cannot read it: {exc.strerror or exc}") from None
    if not lines or not lines[0]:
        raise ConfigError(f"mqtt.password_file {path} is empty (the password is its first line)")
    return lines[0]


def tls_context(config: MqttConfig, *, base_dir: Path | None = None) -> ssl.SSLContext | None:
    """The TLS context for the broker connection, None without ``mqtt.tls``."""
    if not config.tls:
        return None

    def resolve(value: str) -> str:
        path = Path(os.path.expanduser(value))
        return str(base_dir / path if base_dir is not None and not path.is_absolute() else path)

    try:
        context = ssl.create_default_context(cafile=resolve(config.tls_ca_file) if config.tls_ca_file else None)
        if config.tls_cert_file:
            context.load_cert_chain(resolve(config.tls_cert_file), resolve(config.tls_key_file))
    except (OSError, ssl.SSLError) as exc:
        raise ConfigError(f"mqtt.tls: cannot load the certificates: {exc}") from None
    if config.tls_insecure:
        context.check_hostname = False
        context.verify_mode = ssl.CERT_NONE
    return context
