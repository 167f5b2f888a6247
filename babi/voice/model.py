"""Where vosk models live and which one a recognizer loads.

A model is a 40 MB folder that never belongs in the repository, so it is fetched once into
the user's data dir (`babi.voice.download`, `babi model download`). This module is what the
daemon needs at run time: the known models, the install folder and the resolution order:
an explicit path (config ``voice.asr.model_path``), then ``$BABI_VOSK_MODEL``, then the
installed model for the language.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

from babi.errors import ModelError

MODEL_LIST_URL = "https://alphacephei.com/vosk/models/model-list.json"
MAVEN_CENTRAL = "https://repo.maven.apache.org/maven2"
ENV_MODEL = "BABI_VOSK_MODEL"
ENV_MODELS_DIR = "BABI_MODELS_DIR"
ENV_MODEL_LIST = "BABI_VOSK_MODEL_LIST"
ENV_MAVEN_REPO = "BABI_MAVEN_REPO"

Source = Literal["auto", "official", "maven"]


@dataclass(frozen=True, slots=True)
class MavenArtifact:
    group: str
    artifact: str
    version: str
    asset_dir: str
    """The model folder inside the .aar."""

    @property
    def coordinates(self) -> str:
        return f"{self.group}:{self.artifact}:{self.version}:aar"

    def url(self, repo: str) -> str:
        group_path = self.group.replace(".", "/")
        name = f"{self.artifact}-{self.version}.aar"
        return f"{repo.rstrip('/')}/{group_path}/{self.artifact}/{self.version}/{name}"


@dataclass(frozen=True, slots=True)
class ModelSpec:
    """One downloadable model, as babi knows it."""

    lang: str
    name: str
    """The official folder and zip name, also the install folder name."""
    maven: MavenArtifact | None = None
    blob_hashes: dict[str, str] = field(default_factory=dict)
    """git blob sha1 of key files (relative path -> hex), checked after a Maven fetch."""
    md5: str = ""
    size: int = 0
    """The official zip's md5 and size as Alpha Cephei's model list gives them; when set,
    a download must match them as well as the live list (which could be changed)."""


# Maven's vosk-model-en 0.3.75 is an empty 1.4 KB package; 0.3.45 holds the real
# vosk-model-small-en-us-0.15 (all four blob hashes below match).
KNOWN_MODELS: dict[str, ModelSpec] = {
    "en": ModelSpec(
        lang="en",
        name="vosk-model-small-en-us-0.15",
        maven=MavenArtifact("com.alphacephei", "vosk-model-en", "0.3.45", "assets/model-en-us"),
        blob_hashes={
            "am/final.mdl": "5596b31d4fb9735918975e48abfc04582a561393",
            "graph/Gr.fst": "1f292e6398e94f0c99707d9b205f26056ffb6ac8",
            "graph/HCLr.fst": "9797b2628cba6119d8b9a7dbd9a2cd78126e4075",
            "ivector/final.ie": "93737bf720d6e9e3eed4d0e87431614e33f533b8",
        },
    ),
    # The official small Chinese model (Alpha Cephei's list: lang "cn", 41.9 MiB). No copy
    # of it reaches a machine without the official site (Maven Central and PyPI have none).
    "cn": ModelSpec(
        lang="cn",
        name="vosk-model-small-cn-0.22",
        md5="d1a8e82933dcc7632667c036b0bb3dbb",
        size=43898754,
    ),
}
LANGUAGE_MODELS = {"en": "en", "zh": "cn"}
"""babi's language codes (``daemon.languages``) -> the model list's (Chinese is "cn" there)."""

REQUIRED_PARTS = ("am/final.mdl", "conf/model.conf")


def fetch_command(lang: str = "en") -> str:
    return f"babi model download {lang}"


def models_dir() -> Path:
    """The folder installed models live in (``$BABI_MODELS_DIR`` or the user data dir)."""
    override = os.environ.get(ENV_MODELS_DIR)
    if override:
        return Path(override).expanduser()
    import platformdirs

    return Path(platformdirs.user_data_dir("babi")) / "models"


def spec_for(lang: str) -> ModelSpec:
    try:
        return KNOWN_MODELS[LANGUAGE_MODELS.get(lang, lang)]
    except KeyError:
        known = ", ".join(sorted(KNOWN_MODELS))
        raise ModelError(f"no vosk model known for language {lang!r} (known: {known})") from None


def installed_path(lang: str = "en", root: Path | None = None) -> Path:
    return (root or models_dir()) / spec_for(lang).name


def is_model_dir(path: Path) -> bool:
    return all((path / part).is_file() for part in REQUIRED_PARTS)


def resolve_model_path(configured: str | os.PathLike[str] | None = None, lang: str = "en") -> Path:
    """The model folder to load, or a ModelError that says exactly how to get one."""
    for origin, value in (("voice.asr.model_path", configured), (f"${ENV_MODEL}", os.environ.get(ENV_MODEL))):
        if value:
            path = Path(value).expanduser()
            if not is_model_dir(path):
                raise ModelError(
                    f"{origin} points to {path}, which is not a vosk model folder "
                    f"(needs {', '.join(REQUIRED_PARTS)}); fix the path or run `{fetch_command(lang)}`"
                )
            return path
    path = installed_path(lang)
    if not is_model_dir(path):
        raise ModelError(
            f"no vosk model for {lang!r} at {path}; run `{fetch_command(lang)}` "
            f"(or `{fetch_command(lang)} --source maven` when offline), "
            f"or set voice.asr.model_path / ${ENV_MODEL}"
        )
    return path


@dataclass(frozen=True, slots=True)
class InstalledModel:
    lang: str
    name: str
    path: Path


def list_installed(root: Path | None = None) -> list[InstalledModel]:
    base = root or models_dir()
    found = []
    for spec in KNOWN_MODELS.values():
        path = base / spec.name
        if is_model_dir(path):
            found.append(InstalledModel(spec.lang, spec.name, path))
    return found
