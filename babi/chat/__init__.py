"""Chat: what BaBi answers when an utterance is not a command (thesis 4.2).

``create_backend(ChatConfig(...))`` gives the configured backend, a network one wrapped
in `FallbackChat` so the offline `BuiltinResponder` answers whenever the server cannot.
"""

from babi.chat.backend import ChatBackend, ChatHistory, Turn, chat_messages
from babi.chat.builtin import BuiltinResponder, Rule, default_rules
from babi.chat.fallback import FallbackChat
from babi.chat.http import HttpChat, make_http_client
from babi.chat.ollama import OllamaChat
from babi.chat.openai import OpenAIChat
from babi.chat.registry import BACKENDS, BackendFactory, create_backend, register_backend
from babi.config import PERSONA, ChatConfig

__all__ = [
    "BACKENDS",
    "PERSONA",
    "BackendFactory",
    "BuiltinResponder",
    "ChatBackend",
    "ChatConfig",
    "ChatHistory",
    "FallbackChat",
    "HttpChat",
    "OllamaChat",
    "OpenAIChat",
    "Rule",
    "Turn",
    "chat_messages",
    "create_backend",
    "default_rules",
    "make_http_client",
    "register_backend",
]
