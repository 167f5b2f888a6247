"""Named designs (an emotion's face and motion) on disk, for the daemon to show and play.

A design is saved as ``NAME.json`` in the store directory: by default ``designs`` under the
user's data dir (platformdirs), or ``$BABI_DESIGN_DIR``, or a directory given explicitly.
Loading looks in the store first and then in the designs shipped with babi
(`babi/design/defaults/`: pleasure, sadness, anger, surprise), so a user's own "anger"
overrides the shipped one and the four emotions always exist.
"""

from __future__ import annotations

import json
import os
import re
import time
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import platformdirs

from babi.design.atomic_file import remove_stale_temps, write_atomic
from babi.design.document import read_document, read_text
from babi.design.face import Frame, face_svg, talking_svg
from babi.design.genes import Genes, motion_from_genes
from babi.errors import DesignError
from babi.motions import Motion, normalize_name

SCHEMA = "babi.design"
SCHEMA_VERSION = 1
EMOTIONS = ("pleasure", "sadness", "anger", "surprise")
ENV_DIR = "BABI_DESIGN_DIR"
_NAME = re.compile(r"^[a-z0-9][a-z0-9_]{0,63}$")
MAX_DESIGN_BYTES = 256 * 1024


def design_name(name: str) -> str:
    """Normalized like motion names (``"Big Smile"`` -> ``big_smile``); a file-safe word."""
    key = normalize_name(name)
    if not _NAME.match(key):
        raise DesignError(
            f"design name {name!r} must be letters, digits, spaces, '-' or '_' (up to 64), starting with a letter or digit"
        )
    return key


@dataclass(frozen=True, slots=True)
class Design:
    name: str
    genes: Genes
    description: str = ""
    created: float = field(default=0.0, compare=False)

    def face_svg(self, frame: Frame = "a") -> str:
        return face_svg(self.genes, frame=frame)

    def talking_svg(self) -> str:
        return talking_svg(self.genes)

    def motion(self) -> Motion:
        return motion_from_genes(
            self.genes, self.name, description=self.description or f"designed motion for {self.name}"
        )

    def as_dict(self) -> dict[str, Any]:
        return {
            "schema": SCHEMA,
            "version": SCHEMA_VERSION,
            "name": self.name,
            "genes": list(self.genes.values),
            "genes_by_name": self.genes.as_dict(),
            "description": self.description,
            "created": self.created,
        }

    def to_json(self) -> str:
        return json.dumps(self.as_dict(), indent=2) + "\n"

    @classmethod
    def from_json(cls, text: str, *, source: str) -> Design:
        data = read_document(text, source=source, schema=SCHEMA, version=SCHEMA_VERSION, kind="design")
        name = data.get("name")
        if not isinstance(name, str):
            raise DesignError(f"{source}: field 'name' must be a string")
        genes = data.get("genes")
        if not isinstance(genes, list):
            raise DesignError(f"{source}: field 'genes' must be a list of 10 whole numbers 0..10")
        try:
            g = Genes.of(genes)
        except DesignError as exc:
            raise DesignError(f"{source}: field 'genes': {exc}") from None
        description = data.get("description", "")
        if not isinstance(description, str):
            raise DesignError(f"{source}: field 'description' must be a string")
        created = data.get("created", 0.0)
        if not isinstance(created, (int, float)) or isinstance(created, bool):
            raise DesignError(f"{source}: field 'created' must be a time in seconds")
        try:
            key = design_name(name)
        except DesignError as exc:
            raise DesignError(f"{source}: field 'name': {exc}") from None
        return cls(key, g, description, float(created))


def default_store_dir() -> Path:
    env = os.environ.get(ENV_DIR)
    if env:
        return Path(env)
    return platformdirs.user_data_path("babi", appauthor=False) / "designs"


def defaults_dir() -> Path:
    return Path(str(resources.files("babi.design").joinpath("defaults")))


class DesignStore:
    def __init__(self, root: str | Path | None = None, *, include_defaults: bool = True) -> None:
        self.root = Path(root) if root is not None else default_store_dir()
        self.include_defaults = include_defaults

    def path_for(self, name: str) -> Path:
        return self.root / f"{design_name(name)}.json"

    def save(self, design: Design, *, overwrite: bool = True) -> Path:
        key = design_name(design.name)
        path = self.root / f"{key}.json"
        if not overwrite and path.exists():
            raise DesignError(f"{path}: a design named {key!r} exists already")
        stamped = Design(key, design.genes, design.description, design.created or time.time())
        write_atomic(path, stamped.to_json().encode("utf-8"))
        return path

    def load(self, name: str) -> Design:
        """The user's design `name`, else the shipped one (`DesignError` if it cannot be read)."""
        key = design_name(name)
        for path in self._candidates(key):
            if os.path.lexists(path):
                return self._read(path)
        raise DesignError(f"no design named {key!r} (known: {', '.join(self.names()) or 'none'}; store: {self.root})")

    def remove(self, name: str) -> None:
        path = self.path_for(name)
        try:
            path.unlink()
        except FileNotFoundError:
            raise DesignError(f"{path}: no saved design named {design_name(name)!r}") from None

    def names(self) -> list[str]:
        found = {p.stem for d in self._dirs_existing() for p in d.glob("*.json") if _NAME.match(p.stem)}
        return sorted(found)

    def load_shipped(self, name: str) -> Design | None:
        """The design of this name shipped with babi, if there is one."""
        key = design_name(name)
        path = defaults_dir() / f"{key}.json"
        return self._read(path) if path.is_file() else None

    def is_shipped(self, name: str) -> bool:
        key = design_name(name)
        return not (self.root / f"{key}.json").is_file() and (defaults_dir() / f"{key}.json").is_file()

    def _candidates(self, key: str) -> list[Path]:
        paths = [self.root / f"{key}.json"]
        if self.include_defaults:
            paths.append(defaults_dir() / f"{key}.json")
        return paths

    def _dirs_existing(self) -> list[Path]:
        dirs = [self.root] + ([defaults_dir()] if self.include_defaults else [])
        return [d for d in dirs if d.is_dir()]

    @staticmethod
    def _read(path: Path) -> Design:
        remove_stale_temps(path)
        try:
            text = read_text(path, kind="design", limit=MAX_DESIGN_BYTES)
        except FileNotFoundError:
            raise DesignError(f"{path}: cannot read design: it does not exist") from None
        design = Design.from_json(text, source=str(path))
        if design.name != path.stem:
            raise DesignError(f"{path}: the file is named {path.stem!r} but holds design {design.name!r}")
        return design
