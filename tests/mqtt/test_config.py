"""The [mqtt] table: bounds named by key, and where a password may come from."""

from __future__ import annotations

from pathlib import Path

import pytest

from babi.config import MqttConfig, parse_config
from babi.errors import ConfigError
from babi.mqtt.config import read_password, tls_context


def test_off_by_default_and_the_node_falls_back_to_a_topic_safe_host_name() -> None:
    config = parse_config("").mqtt
    assert config.enabled is False
    assert config.discovery_prefix == "homeassistant"
    assert config.node and all(c.isalnum() or c in "_-" for c in config.node)
    assert parse_config('[mqtt]\nnode_id = "kitchen-2"\n').mqtt.node == "kitchen-2"


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("[mqtt]\nport = 0\n", "x.toml:2: mqtt.port: must be 1..65535, got 0"),
        ('[mqtt]\nnode_id = "a/b"\n', "x.toml:2: mqtt.node_id: may hold only letters"),
        ('[mqtt]\ntopic_prefix = "babi/#"\n', "x.toml:2: mqtt.topic_prefix: must be a topic without wildcards"),
        (
            '[mqtt]\npassword_env = "hunter2 !"\n',
            "x.toml:2: mqtt.password_env: must be the NAME of an environment variable",
        ),
        (
            '[mqtt]\npassword_env = "A"\npassword_file = "/x"\n',
            "x.toml:3: mqtt.password_file: is set and so is mqtt.password_env; choose one",
        ),
        ('[mqtt]\ntls_cert_file = "c.pem"\n', "x.toml:2: mqtt.tls_cert_file: needs mqtt.tls_key_file"),
        (
            "[mqtt]\nbackoff_initial_s = 5.0\nbackoff_max_s = 1.0\n",
            "x.toml:3: mqtt.backoff_max_s: must be >= mqtt.backoff_initial_s (5)",
        ),
        ("[mqtt]\nhost = 1883\n", "x.toml:2: mqtt.host: must be a string"),
    ],
)
def test_bad_values_name_the_key(text: str, message: str) -> None:
    with pytest.raises(ConfigError, match=None) as err:
        parse_config(text, source="x.toml")
    assert message in str(err.value)


def test_password_from_the_environment(monkeypatch) -> None:
    monkeypatch.setenv("BABI_T_PW", "pw1")
    assert read_password(MqttConfig(password_env="BABI_T_PW")) == "pw1"
    monkeypatch.delenv("BABI_T_PW")
    with pytest.raises(ConfigError, match="'BABI_T_PW', which is not set"):
        read_password(MqttConfig(password_env="BABI_T_PW"))
    assert read_password(MqttConfig()) is None


def test_password_file_must_be_private(tmp_path: Path) -> None:
    path = tmp_path / "pw"
    path.write_text("pw2\nignored\n")
    path.chmod(0o600)
    assert read_password(MqttConfig(password_file="pw"), base_dir=tmp_path) == "pw2"
    path.chmod(0o640)
    with pytest.raises(ConfigError, match=r"may be read by others \(mode 0640\); run: chmod 600"):
        read_password(MqttConfig(password_file=str(path)))
    path.chmod(0o600)
    path.write_text("")
    with pytest.raises(ConfigError, match="is empty"):
        read_password(MqttConfig(password_file=str(path)))
    with pytest.raises(ConfigError, match="cannot read it"):
        read_password(MqttConfig(password_file=str(tmp_path / "missing")))


def test_tls_context(tmp_path: Path) -> None:
    assert tls_context(MqttConfig()) is None
    context = tls_context(MqttConfig(tls=True, tls_insecure=True))
    assert context is not None and context.check_hostname is False
    with pytest.raises(ConfigError, match="mqtt.tls: cannot load the certificates"):
        tls_context(MqttConfig(tls=True, tls_ca_file=str(tmp_path / "none.pem")))
