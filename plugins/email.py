"""Built-in skill: e-mail by voice (thesis 4.2(2): "sending emails"), with a spoken
confirmation before anything leaves.

"send an email to Mom saying I'm late" -> "Send 'I'm late' to Mom?" -> "yes" -> sent by
SMTP (aiosmtplib) -> "Sent." Anything but a yes, "cancel", a stop or silence for
``confirm_timeout_s`` sends nothing. Chinese: "给妈妈发邮件说我晚点到" ->
"把'我晚点到'发给妈妈吗?" -> "是的".

Config ``[plugins.email]``::

    from = "babi@example.org"
    host = "smtp.example.org"
    port = 587
    security = "starttls"          # "starttls", "tls" (implicit, port 465) or "none"
    username = "babi@example.org"  # empty: no login
    password_env = "BABI_SMTP_PASSWORD"   # the NAME of the variable, never the password
    password_file = ""             # or a file holding it, mode 0600 (checked)
    timeout_s = 15
    confirm_timeout_s = 20

    [plugins.email.contacts]
    Mom = "mom@example.org"
    Anna = { address = "anna@example.org", aliases = ["安娜"] }

Contacts are matched by name or alias, ignoring case.
"""

from __future__ import annotations

import logging
import os
import re
import stat
from dataclasses import dataclass, field
from email.message import EmailMessage
from pathlib import Path
from typing import Any

from babi.errors import BabiError
from babi.intents import Intent, normalize_text
from babi.pipeline.followup import FollowUp, SkillAnswer
from babi.plugins import PluginContext

log = logging.getLogger(__name__)

# "send an email to mom saying i'm late", "email mom that i'm late", "send mom an email: ..."
REQUEST = {
    "en": re.compile(
        r"^(?:please |babi |hey )*(?:send (?:an )?(?:e ?mail|message) to (?P<a>.+?)|(?:e ?mail|send) (?P<b>.+?)(?: an? e ?mail)?)"
        r"(?: saying(?: that)?| that| to say(?: that)?| with| telling (?:her|him|them)(?: that)?)\s+(?P<body>.+)$"
    ),
    "zh": re.compile(
        r"^(?:请|波比)*(?:给|向)(?P<a>.+?)发(?:一封|个|封)?(?:邮件|电邮|email)(?:说|告诉[她他]|内容是)[,:]?(?P<body>.+)$|^(?:请|波比)*发(?:一封|个|封)?(?:邮件|电邮)给(?P<b>.+?)(?:说|告诉[她他]|内容是)[,:]?(?P<body2>.+)$"
    ),
}
TRIGGER = {
    "en": re.compile(r"\b(?:e ?mail|send (?:an )?message)\b"),
    "zh": re.compile(r"发(?:一封|个|封)?(?:邮件|电邮)|邮件给"),
}
YES = {
    "en": re.compile(r"^(?:yes|yeah|yep|yup|sure|ok|okay|please do|do it|send it|go ahead|correct|right)\b"),
    "zh": re.compile(r"^(?:是|是的|对|对的|好|好的|可以|行|发吧|发送|确定|嗯)"),
}
TEXTS = {
    "en": {
        "confirm": "Send '{body}' to {name}?",
        "sent": "Sent '{body}' to {name}.",
        "not_sent": "Okay, I did not send it.",
        "timeout": "I did not send the email to {name}.",
        "unknown": "I don't know {name}'s e-mail address. Add it to plugins.email.contacts in the config.",
        "failed": "I could not send the email: {error}",
        "unclear": "Who should I send it to, and what should it say? For example: send an email to Mom saying I'm late.",
        "not_set_up": "E-mail is not set up: {error}",
    },
    "zh": {
        "confirm": "把“{body}”发给{name}吗?",
        "sent": "已把“{body}”发给{name}。",
        "not_sent": "好的,没有发送。",
        "timeout": "给{name}的邮件没有发送。",
        "unknown": "我不知道{name}的邮箱地址。请在配置的 plugins.email.contacts 里添加。",
        "failed": "邮件没有发出去:{error}",
        "unclear": "发给谁,说什么?比如:给妈妈发邮件说我晚点到。",
        "not_set_up": "邮件还没有设置:{error}",
    },
}


class EmailError(BabiError):
    """E-mail is not set up, or the SMTP server refused or failed."""


@dataclass(frozen=True, slots=True)
class Contact:
    name: str
    address: str
    aliases: tuple[str, ...] = ()


@dataclass(frozen=True)
class EmailSettings:
    sender: str = ""
    host: str = "localhost"
    port: int = 587
    security: str = "starttls"
    username: str = ""
    password_env: str = ""
    password_file: str = ""
    timeout_s: float = 15.0
    confirm_timeout_s: float = 20.0
    contacts: tuple[Contact, ...] = field(default_factory=tuple)

    @classmethod
    def from_mapping(cls, table: dict[str, Any]) -> EmailSettings:
        where = "plugins.email"
        known = {
            "from",
            "host",
            "port",
            "security",
            "username",
            "password_env",
            "password_file",
            "timeout_s",
            "confirm_timeout_s",
            "contacts",
        }
        unknown = set(table) - known
        if unknown:
            raise TypeError(f"{where}: unknown key(s) {', '.join(sorted(unknown))} (known: {', '.join(sorted(known))})")
        for key in ("from", "host", "security", "username", "password_env", "password_file"):
            if key in table and not isinstance(table[key], str):
                raise TypeError(f"{where}.{key} must be a string, got {table[key]!r}")
        port = table.get("port", 587)
        if isinstance(port, bool) or not isinstance(port, int) or not 0 < port < 65536:
            raise TypeError(f"{where}.port must be a port number, got {port!r}")
        security = table.get("security", "starttls")
        if security not in ("starttls", "tls", "none"):
            raise TypeError(f"{where}.security must be starttls, tls or none, got {security!r}")
        for key in ("timeout_s", "confirm_timeout_s"):
            value = table.get(key, 1)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or value <= 0:
                raise TypeError(f"{where}.{key} must be a number > 0, got {value!r}")
        env = table.get("password_env", "")
        if env and not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", env):
            raise TypeError(f"{where}.password_env must be the NAME of an environment variable, never the password")
        contacts = []
        raw = table.get("contacts", {})
        if not isinstance(raw, dict):
            raise TypeError(f"{where}.contacts must be a table of name = address")
        for name, entry in raw.items():
            aliases: tuple[str, ...]
            if isinstance(entry, str):
                address, aliases = entry, ()
            elif isinstance(entry, dict) and isinstance(entry.get("address"), str):
                address = entry["address"]
                aliases = tuple(entry.get("aliases", ()))
                if not all(isinstance(a, str) and a for a in aliases):
                    raise TypeError(f"{where}.contacts.{name}.aliases must be a list of names")
            else:
                raise TypeError(f"{where}.contacts.{name} must be an address or {{ address = ..., aliases = [...] }}")
            if not re.fullmatch(r"[^@\s]+@[^@\s]+", address):
                raise TypeError(f"{where}.contacts.{name}: {address!r} is not an e-mail address")
            contacts.append(Contact(str(name), address, aliases))
        return cls(
            sender=table.get("from", ""),
            host=table.get("host", "localhost"),
            port=port,
            security=security,
            username=table.get("username", ""),
            password_env=env,
            password_file=table.get("password_file", ""),
            timeout_s=float(table.get("timeout_s", 15.0)),
            confirm_timeout_s=float(table.get("confirm_timeout_s", 20.0)),
            contacts=tuple(contacts),
        )

    def password(self) -> str | None:
        """From the environment variable named, else the 0600 file named, else None."""
        if self.password_env:
            value = os.environ.get(self.password_env)
            if value:
                return value
        if self.password_file:
            path = Path(os.path.expanduser(self.password_file))
            try:
                mode = path.stat().st_mode
            except OSError as exc:
                raise EmailError(f"cannot read plugins.email.password_file {path}: {exc.strerror}") from None
            if mode & (stat.S_IRWXG | stat.S_IRWXO):
                raise EmailError(
                    f"plugins.email.password_file {path} is readable by others (mode {stat.S_IMODE(mode):04o}); "
                    f"run chmod 600 {path}"
                )
            return path.read_text(encoding="utf-8").strip()
        if self.username:
            raise EmailError(
                f"plugins.email.username is {self.username!r} but no password: set ${self.password_env or 'BABI_SMTP_PASSWORD'} "
                "(plugins.email.password_env) or plugins.email.password_file"
            )
        return None

    def find(self, name: str) -> Contact | None:
        wanted = normalize_text(name).removeprefix("my ").strip()
        for contact in self.contacts:
            if wanted in (normalize_text(n) for n in (contact.name, *contact.aliases)):
                return contact
        return None


async def send_email(settings: EmailSettings, to: Contact, body: str) -> None:
    """One message by SMTP; raises `EmailError` with the server's or the network's words."""
    import aiosmtplib

    if not settings.sender:
        raise EmailError("plugins.email.from is empty")
    message = EmailMessage()
    message["From"] = settings.sender
    message["To"] = to.address
    message["Subject"] = body if len(body) <= 60 else body[:57] + "..."
    message.set_content(f"{body}\n\n-- sent by BaBi, on your spoken request")
    password = settings.password()
    try:
        await aiosmtplib.send(
            message,
            hostname=settings.host,
            port=settings.port,
            username=settings.username or None,
            password=password if settings.username else None,
            use_tls=settings.security == "tls",
            start_tls=settings.security == "starttls",
            timeout=settings.timeout_s,
        )
    except aiosmtplib.SMTPException as exc:
        raise EmailError(str(exc)) from exc
    except OSError as exc:
        raise EmailError(f"cannot reach {settings.host}:{settings.port}: {exc.strerror or exc}") from exc


class Email:
    name = "email"

    def __init__(self, settings: EmailSettings) -> None:
        self.settings = settings
        self.sent = 0
        self.failed = 0

    def claims(self, text: str, intent: Intent) -> bool:
        return TRIGGER.get(intent.language, TRIGGER["en"]).search(normalize_text(text)) is not None

    async def handle(self, text: str, intent: Intent) -> SkillAnswer:
        language = intent.language if intent.language in TEXTS else "en"
        t = TEXTS[language]
        normalized = normalize_text(text)
        if not TRIGGER[language].search(normalized):
            return None
        match = REQUEST[language].match(normalized)
        if match is None:
            return t["unclear"]
        groups = match.groupdict()
        name = (groups.get("a") or groups.get("b") or "").strip()
        body = self._body(text, groups.get("body") or groups.get("body2") or "", language)
        contact = self.settings.find(name)
        if contact is None:
            return t["unknown"].format(name=name)
        shown = name if language == "zh" else contact.name

        async def confirm(answer: str, reply_intent: Intent) -> SkillAnswer:
            if not YES[language].search(normalize_text(answer)):
                return t["not_sent"]
            try:
                await send_email(self.settings, contact, body)
            except EmailError as exc:
                self.failed += 1
                log.warning("e-mail to %s not sent: %s", contact.address, exc)
                return t["failed"].format(error=exc)
            self.sent += 1
            return t["sent"].format(body=body, name=shown)

        async def lapsed() -> str:
            return t["timeout"].format(name=shown)

        return FollowUp(
            t["confirm"].format(body=body, name=shown),
            confirm,
            timeout_s=self.settings.confirm_timeout_s,
            on_timeout=lapsed,
        )

    @staticmethod
    def _body(text: str, normalized_body: str, language: str) -> str:
        """The message as said, with its case and apostrophes (the match ran on the
        normalised text): the tail of the original with as many words."""
        if language == "zh":
            return normalized_body.strip()
        words = normalized_body.split()
        original = re.findall(r"[\w'’]+", text)
        tail = original[-len(words) :] if words and len(original) >= len(words) else words
        body = " ".join(tail).replace("’", "'")
        return body[:1].upper() + body[1:]

    def status(self) -> dict[str, Any]:
        return {"contacts": len(self.settings.contacts), "sent": self.sent, "failed": self.failed}


def setup(ctx: PluginContext) -> None:
    ctx.add_skill(Email(EmailSettings.from_mapping(dict(ctx.settings))))
