"""Config files a user can get wrong, each with the key babi must name (file and line too).

`KEYED` are wrong in one setting: the error must read ``FILE:LINE: KEY: ...``. `WHOLE_FILE`
are not configs at all (UTF-16, binary, nested 5000 deep): the error names the file. Used
by tests/test_config_corpus.py and benchmarks/reliability.py; `{dir}` in a text is the
directory the file is written to (for paths that must or must not exist).
"""

from __future__ import annotations

from pathlib import Path

KEYED: list[tuple[str, str, str]] = [
    # (name, text, the key the error must name)
    ("unknown section key", '[daemon]\nlangauge = "en"\n', "daemon.langauge"),
    ("unknown top key", "nonsense = 1\n", "nonsense"),
    ("language", '[daemon]\nlanguage = "fr"\n', "daemon.language"),
    ("max_pending 0", "[daemon]\nmax_pending = 0\n", "daemon.max_pending"),
    ("max_pending huge", "[daemon]\nmax_pending = 99999999999\n", "daemon.max_pending"),
    ("request timeout inf", "[daemon]\nrequest_timeout_s = inf\n", "daemon.request_timeout_s"),
    ("request timeout nan", "[daemon]\nrequest_timeout_s = nan\n", "daemon.request_timeout_s"),
    ("request timeout negative", "[daemon]\nrequest_timeout_s = -1.0\n", "daemon.request_timeout_s"),
    ("max_connections 0", "[daemon]\nmax_connections = 0\n", "daemon.max_connections"),
    ("idle timeout 0", "[daemon]\nidle_timeout_s = 0\n", "daemon.idle_timeout_s"),
    ("log level", '[daemon]\nlog_level = "loud"\n', "daemon.log_level"),
    ("plugin dirs a string", '[daemon]\nplugin_dirs = "plugins"\n', "daemon.plugin_dirs"),
    ("missing plugin dir", '[daemon]\nplugin_dirs = ["no-such-plugins"]\n', "daemon.plugin_dirs"),
    ("socket group unknown", '[daemon]\nsocket_group = "no-such-group-babi"\n', "daemon.socket_group"),
    ("transport kind", '[transport]\nkind = "usb"\n', "transport.kind"),
    ("serial without port", '[transport]\nkind = "serial"\n', "transport.serial.port"),
    ("baudrate huge", "[transport.serial]\nbaudrate = 99999999999\n", "transport.serial.baudrate"),
    ("baudrate a string", '[transport.serial]\nbaudrate = "fast"\n', "transport.serial.baudrate"),
    ("ble without address", '[transport]\nkind = "ble"\n', "transport.ble.address"),
    ("ble bad address", '[transport.ble]\naddress = "hello"\n', "transport.ble.address"),
    ("ble module", '[transport.ble]\nmodule = "hm99"\n', "transport.ble.module"),
    ("ble uuid", '[transport.ble]\ncharacteristic = "xyz"\n', "transport.ble.characteristic"),
    (
        "backoff max < initial",
        "[transport.link]\nbackoff_initial_s = 5.0\nbackoff_max_s = 1.0\n",
        "transport.link.backoff_max_s",
    ),
    ("backoff jitter 2", "[transport.link]\nbackoff_jitter = 2.0\n", "transport.link.backoff_jitter"),
    ("watchdog negative", "[emulator]\nwatchdog_s = -2.0\n", "emulator.watchdog_s"),
    ("emulator log in a missing dir", '[emulator]\nlog = "{dir}/no/such/dir/frames.jsonl"\n', "emulator.log"),
    ("keepalive a word", '[motion]\nkeepalive_s = "often"\n', "motion.keepalive_s"),
    ("motion policy", '[motion]\npolicy = "shuffle"\n', "motion.policy"),
    ("motion files a string", '[motion]\nfiles = "a.toml"\n', "motion.files"),
    ("missing motion file", '[motion]\nfiles = ["no-such-motions.toml"]\n', "motion.files"),
    ("broken motion file", '[motion]\nfiles = ["{dir}/broken-motions.toml"]\n', "motion.files"),
    ("chat timeout inf", "[chat]\ntimeout_s = inf\n", "chat.timeout_s"),
    ("chat timeout negative", "[chat]\ntimeout_s = -3.0\n", "chat.timeout_s"),
    ("chat timeout 0", "[chat]\ntimeout_s = 0\n", "chat.timeout_s"),
    ("max_tokens negative", "[chat]\nmax_tokens = -5\n", "chat.max_tokens"),
    ("temperature negative", "[chat]\ntemperature = -1.0\n", "chat.temperature"),
    ("temperature nan", "[chat]\ntemperature = nan\n", "chat.temperature"),
    ("max_reply_kb 0", "[chat]\nmax_reply_kb = 0\n", "chat.max_reply_kb"),
    ("openai without url", '[chat]\nbackend = "openai"\nmodel = "m"\n', "chat.base_url"),
    ("ollama without model", '[chat]\nbackend = "ollama"\nbase_url = "http://127.0.0.1:11434"\n', "chat.model"),
    ("api key itself", '[chat]\napi_key_env = "sk-live-123 456"\n', "chat.api_key_env"),
    (
        "api key variable unset",
        '[chat]\nbackend = "openai"\nbase_url = "http://127.0.0.1:9"\nmodel = "m"\n'
        'api_key_env = "BABI_CORPUS_NO_SUCH_KEY"\n',
        "chat.api_key_env",
    ),
    ("chat backend unknown", '[chat]\nbackend = "no-such-backend"\n', "chat.backend"),
    ("misspelt chat key", "[chat]\nbakend = 'openai'\n", "chat.bakend"),
    ("speech engine", '[speech]\nengine = "festival"\n', "speech.engine"),
    ("speech rate 0", "[speech]\nrate_wpm = 0\n", "speech.rate_wpm"),
    ("speech volume 2", "[speech]\nvolume = 2.0\n", "speech.volume"),
    ("player command empty", "[speech]\nplayer_command = []\n", "speech.player_command"),
    ("audio player", '[audio]\nplayer = "vlc"\n', "audio.player"),
    ("face enabled 1", "[face]\nenabled = 1\n", "face.enabled"),
    ("face neutral unknown", '[face]\nneutral = "boredom"\n', "face.neutral"),
    ("command without phrases", "[commands.wave]\nphrases = 3\n", "commands.wave.phrases"),
    (
        "command unknown motion",
        '[commands.wave]\nphrases = ["wave"]\nmotion = "no_such_motion"\n',
        "commands.wave.motion",
    ),
    ("command empty phrase", '[commands.wave]\nphrases = ["!!!"]\n', "commands.wave.phrases"),
    ("vad aggressiveness", "[voice.vad]\naggressiveness = 7\n", "voice.vad.aggressiveness"),
    ("vad frame", "[voice.vad]\nframe_ms = 25\n", "voice.vad.frame_ms"),
    ("vad end silence below a frame", "[voice.vad]\nend_silence_ms = 5\n", "voice.vad.end_silence_ms"),
    ("voice input", '[voice]\ninput = "camera"\n', "voice.input"),
    ("asr mode", '[voice.asr]\nmode = "guess"\n', "voice.asr.mode"),
    ("noise suppression 9", "[voice]\nnoise_suppression = 9\n", "voice.noise_suppression"),
]

WHOLE_FILE: list[tuple[str, bytes]] = [
    ("UTF-16 with a byte order mark", '\ufeff[daemon]\nlanguage = "en"\n'.encode("utf-16")),
    ("binary garbage", bytes(range(256)) * 4),
    ("NUL bytes", b'[daemon]\nlanguage = "en\x00"\n'),
    ("not TOML", b"[daemon\nlanguage = en\n"),
    ("arrays nested 5000 deep", b"a = " + b"[" * 5000 + b"]" * 5000 + b"\n"),
    ("inline tables nested 3000 deep", b"a = " + b"{b = " * 3000 + b"1" + b"}" * 3000 + b"\n"),
    ("a 5000-digit number", b"[daemon]\nmax_pending = " + b"9" * 5000 + b"\n"),
    ("Latin-1 text", '[speech]\nvoice = "français"\n'.encode("latin-1")),
]


def write(directory: Path, name: str, text: str | bytes) -> Path:
    """The case as a file in `directory` (with the files some cases point to)."""
    (directory / "broken-motions.toml").write_text('[motions.bad]\nsteps = "nope"\n')
    slug = "".join(c if c.isalnum() else "-" for c in name)
    path = directory / f"{slug}.toml"
    if isinstance(text, str):
        path.write_text(text.replace("{dir}", str(directory)))
    else:
        path.write_bytes(text)
    return path
