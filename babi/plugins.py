"""Plugins: commands, motions, chat backends, transports and skills, found by entry point
(group ``babi.plugins``) or as modules in the configured plugin directories.

A plugin is a module with ``setup(ctx: PluginContext)``. What it registers is staged and
applied only when `setup` returns, so a plugin that raises half way leaves nothing behind:
it is reported with its name and the daemon runs without it.
"""

from __future__ import annotations

import functools
import importlib
import importlib.metadata
import importlib.util
import logging
import sys
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from types import ModuleType
from typing import Any, cast

from babi.chat.registry import BACKENDS, BackendFactory, register_backend
from babi.intents import Command
from babi.motions import Motion, MotionLibrary, load_motion_file

log = logging.getLogger(__name__)

ENTRY_POINT_GROUP = "babi.plugins"


@dataclass
class PluginInfo:
    name: str
    origin: str
    loaded: bool = False
    error: str | None = None


@dataclass
class Registry:
    """Everything plugins contributed, in load order."""

    commands: list[Command] = field(default_factory=list)
    motions: list[Motion] = field(default_factory=list)
    skills: list[Any] = field(default_factory=list)
    transports: dict[str, Callable[..., Any]] = field(default_factory=dict)
    chat_backends: dict[str, BackendFactory] = field(default_factory=dict)
    owners: dict[int, str] = field(default_factory=dict)
    """id(skill) -> the plugin that added it."""


class PluginContext:
    """What `setup(ctx)` gets: registration calls and the plugin's own config table."""

    def __init__(self, name: str, settings: dict[str, Any]) -> None:
        self.name = name
        self.settings = settings
        self.log = logging.getLogger(f"babi.plugin.{name}")
        self.staged = Registry()

    def add_command(self, command: Command) -> None:
        self.staged.commands.append(command)

    def add_motion(self, motion: Motion) -> None:
        self.staged.motions.append(motion)

    def add_motion_file(self, path: str | Path) -> None:
        self.staged.motions.extend(load_motion_file(path))

    def add_skill(self, skill: Any) -> None:
        """A skill answers utterances before the chat backend (`babi.pipeline.chat.Skill`);
        one with ``async start(host)`` also acts on its own (`babi.pipeline.announce.SkillHost`)."""
        if not callable(getattr(skill, "handle", None)):
            raise TypeError(f"skill {skill!r} has no async handle(text, intent) method")
        self.staged.skills.append(skill)
        self.staged.owners[id(skill)] = self.name

    def add_transport(self, name: str, factory: Callable[..., Any]) -> None:
        self.staged.transports[name] = factory

    def add_chat_backend(self, name: str, factory: BackendFactory) -> None:
        self.staged.chat_backends[name] = factory


@dataclass
class PluginManager:
    registry: Registry = field(default_factory=Registry)
    plugins: list[PluginInfo] = field(default_factory=list)

    def load_all(
        self,
        dirs: Iterable[Path],
        *,
        settings: dict[str, dict[str, Any]] | None = None,
        disabled: Iterable[str] = (),
        entry_points: bool = True,
    ) -> None:
        settings = settings or {}
        skip = set(disabled)
        seen: set[str] = set()
        for name, origin, load in self._discover(dirs, entry_points):
            if name in seen:
                continue
            seen.add(name)
            info = PluginInfo(name=name, origin=origin)
            self.plugins.append(info)
            if name in skip:
                info.error = "disabled in config (daemon.disabled_plugins)"
                continue
            try:
                setup = _setup_of(load())
                ctx = PluginContext(name, dict(settings.get(name, {})))
                setup(ctx)
                self._apply(ctx.staged)
            except Exception as exc:
                info.error = f"{type(exc).__name__}: {exc}"
                log.error("plugin %s (%s) failed to load and is disabled: %s", name, origin, info.error)
                continue
            info.loaded = True
            log.info("plugin %s loaded from %s", name, origin)

    def _apply(self, staged: Registry) -> None:
        for name, factory in staged.chat_backends.items():
            if BACKENDS.get(name) is not factory:
                register_backend(name, factory)
        self.registry.commands.extend(staged.commands)
        self.registry.motions.extend(staged.motions)
        self.registry.skills.extend(staged.skills)
        self.registry.owners.update(staged.owners)
        self.registry.transports.update(staged.transports)
        self.registry.chat_backends.update(staged.chat_backends)

    def skill_failed(self, skill: Any, error: str) -> None:
        """A skill that failed to start: its plugin shows the error in `babi status`."""
        owner = self.registry.owners.get(id(skill))
        for info in self.plugins:
            if info.name == owner:
                info.loaded = False
                info.error = f"skill {getattr(skill, 'name', skill)} failed to start: {error}"

    def add_motions_to(self, library: MotionLibrary) -> None:
        for motion in self.registry.motions:
            library.add(motion)

    def status(self) -> list[dict[str, Any]]:
        return [{"name": p.name, "origin": p.origin, "loaded": p.loaded, "error": p.error} for p in self.plugins]

    @staticmethod
    def _discover(dirs: Iterable[Path], entry_points: bool) -> Iterable[tuple[str, str, Callable[[], Any]]]:
        for directory in dirs:
            if not directory.is_dir():
                continue
            for path in sorted(directory.iterdir()):
                if path.name.startswith(("_", ".")):
                    continue
                if path.suffix == ".py":
                    yield path.stem, str(path), functools.partial(_import_file, path.stem, path)
                elif (path / "__init__.py").is_file():
                    yield path.name, str(path), functools.partial(_import_file, path.name, path / "__init__.py")
        if entry_points:
            for ep in importlib.metadata.entry_points(group=ENTRY_POINT_GROUP):
                yield ep.name, f"entry point {ep.value}", ep.load


def _setup_of(obj: Any) -> Callable[[PluginContext], Any]:
    if isinstance(obj, ModuleType):
        setup = getattr(obj, "setup", None)
        if not callable(setup):
            raise TypeError(f"module {obj.__name__} has no setup(ctx) function")
        return cast(Callable[[PluginContext], Any], setup)
    if callable(obj):
        return cast(Callable[[PluginContext], Any], obj)
    raise TypeError(f"{obj!r} is neither a module with setup(ctx) nor a callable")


def _import_file(name: str, path: Path) -> ModuleType:
    module_name = f"babi_plugin_{name}"
    spec = importlib.util.spec_from_file_location(module_name, path)
    if spec is None or spec.loader is None:
        raise ImportError(f"cannot import {path}")
    module = importlib.util.module_from_spec(spec)
    sys.modules[module_name] = module
    try:
        spec.loader.exec_module(module)
    except BaseException:
        sys.modules.pop(module_name, None)
        raise
    return module
