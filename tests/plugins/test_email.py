"""The e-mail skill through the daemon against a real SMTP server on 127.0.0.1 (aiosmtpd):
nothing is sent before a spoken yes; credentials from the environment or a 0600 file."""

from __future__ import annotations

import json
import socket
import time
from email import message_from_bytes, policy
from pathlib import Path

import pytest
from aiosmtpd.controller import Controller
from aiosmtpd.smtp import AuthResult, LoginPassword

USER, PASSWORD = "babi@example.org", "s3cret-pw"


class Mailbox:
    def __init__(self) -> None:
        self.messages: list = []
        self.logins: list[tuple[str, str]] = []

    async def handle_DATA(self, server, session, envelope) -> str:
        self.messages.append((envelope.rcpt_tos, message_from_bytes(envelope.content, policy=policy.default)))
        return "250 OK"

    def authenticate(self, server, session, envelope, mechanism, auth_data) -> AuthResult:
        if isinstance(auth_data, LoginPassword):
            login = (auth_data.login.decode(), auth_data.password.decode())
            self.logins.append(login)
            return AuthResult(success=login == (USER, PASSWORD))
        return AuthResult(success=False)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


pytestmark = pytest.mark.filterwarnings("ignore:Requiring AUTH while not requiring TLS")


@pytest.fixture
def smtp():
    box = Mailbox()
    controller = Controller(
        box,
        hostname="127.0.0.1",
        port=free_port(),
        authenticator=box.authenticate,
        auth_required=True,
        auth_require_tls=False,
    )
    controller.start()
    try:
        yield box, controller.port
    finally:
        controller.stop()


def config(port: int, *, password: str = 'password_env = "BABI_TEST_SMTP_PASSWORD"', timeout: float = 20) -> str:
    return f"""
[plugins.email]
from = "{USER}"
host = "127.0.0.1"
port = {port}
security = "none"
username = "{USER}"
{password}
confirm_timeout_s = {timeout}
[plugins.email.contacts]
Mom = {{ address = "mom@example.org", aliases = ["妈妈", "mother"] }}
"""


def say(daemon, text: str) -> dict:
    result = daemon.say(text, "--json")
    assert result.returncode == 0, result.stderr
    return json.loads(result.stdout)


def test_confirmed_mail_is_sent_and_refused_mail_is_not(smtp, daemon_factory) -> None:
    box, port = smtp
    daemon = daemon_factory(config=config(port), env={"BABI_TEST_SMTP_PASSWORD": PASSWORD})
    asked = say(daemon, "send an email to Mom saying I'm late")
    assert asked["reply"] == "Send 'I'm late' to Mom?" and asked["question"] is True
    assert box.messages == []  # nothing before the yes
    assert say(daemon, "yes")["reply"] == "Sent 'I'm late' to Mom."
    [(to, message)] = box.messages
    assert to == ["mom@example.org"] and message["From"] == USER
    assert message.get_content().startswith("I'm late")
    assert box.logins == [(USER, PASSWORD)]
    assert say(daemon, "email mother that the cake is ready")["reply"] == "Send 'The cake is ready' to Mom?"
    assert say(daemon, "no")["reply"] == "Okay, I did not send it."
    say(daemon, "send an email to mom saying call me")
    assert say(daemon, "cancel")["reply"] == "Okay, cancelled."
    say(daemon, "send an email to mom saying open the door")
    assert say(daemon, "open")["reply"] == "Okay, I did not send it."  # the answer, not a command
    assert len(box.messages) == 1
    unknown = say(daemon, "send an email to Bob saying hi")
    assert unknown["reply"].startswith("I don't know bob's e-mail address")


def test_chinese_request_and_a_lapsed_confirmation(smtp, daemon_factory) -> None:
    box, port = smtp
    daemon = daemon_factory(config=config(port, timeout=4.0), env={"BABI_TEST_SMTP_PASSWORD": PASSWORD})
    asked = say(daemon, "给妈妈发邮件说我晚点到")
    assert asked["reply"] == "把“我晚点到”发给妈妈吗?" and asked["language"] == "zh"
    assert say(daemon, "是的")["reply"] == "已把“我晚点到”发给妈妈。"
    assert box.messages[0][1].get_content().startswith("我晚点到")
    say(daemon, "send an email to Mom saying see you")
    time.sleep(4.6)
    assert say(daemon, "yes")["reply"] != "Sent 'See you' to Mom."  # the question had lapsed
    assert "announced 'I did not send the email to Mom.'" in daemon.log()
    assert len(box.messages) == 1


def test_a_password_file_must_be_0600(smtp, daemon_factory, tmp_path: Path) -> None:
    box, port = smtp
    secret = tmp_path / "smtp-password"
    secret.write_text(PASSWORD + "\n")
    secret.chmod(0o644)
    daemon = daemon_factory(config=config(port, password=f'password_file = "{secret}"'))
    say(daemon, "send an email to Mom saying hello")
    refused = say(daemon, "yes")["reply"]
    assert "readable by others (mode 0644)" in refused and f"chmod 600 {secret}" in refused
    assert box.messages == []
    secret.chmod(0o600)
    say(daemon, "send an email to Mom saying hello")
    assert say(daemon, "yes")["reply"] == "Sent 'Hello' to Mom."
    assert len(box.messages) == 1


def test_a_server_that_is_down_or_refuses_is_reported(smtp, daemon_factory) -> None:
    box, port = smtp
    daemon = daemon_factory(config=config(free_port()), env={"BABI_TEST_SMTP_PASSWORD": PASSWORD})
    say(daemon, "send an email to Mom saying hello")
    assert say(daemon, "yes")["reply"].startswith("I could not send the email: ")
    assert say(daemon, "open")["command"] == "open"  # the daemon runs on
    daemon.stop()
    wrong = daemon_factory(config=config(port), env={"BABI_TEST_SMTP_PASSWORD": "wrong"})
    say(wrong, "send an email to Mom saying hello")
    refused = say(wrong, "yes")["reply"]
    assert refused.startswith("I could not send the email: ")
    assert box.messages == []
