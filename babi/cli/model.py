"""`babi model list|download|path`: install and locate the vosk speech models."""

from __future__ import annotations

import argparse
import sys

from babi.voice import model as models


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("model", help="manage vosk speech models")
    sub = parser.add_subparsers(dest="model_command", metavar="ACTION", required=True)

    p_list = sub.add_parser("list", help="known models and where they are installed")
    p_list.set_defaults(func=_list)

    p_dl = sub.add_parser("download", help="download, verify and install a model")
    p_dl.add_argument("lang", nargs="?", default="en", help="language (default: en)")
    p_dl.add_argument(
        "--source",
        choices=("auto", "official", "maven"),
        default="auto",
        help="official: Alpha Cephei's zip (md5 checked); maven: the Android package on Maven "
        "Central (file hashes checked); auto: official, then maven when it fails (default)",
    )
    p_dl.add_argument("--dir", help=f"install root (default: ${models.ENV_MODELS_DIR} or the user data dir)")
    p_dl.add_argument("--no-progress", action="store_true", help="no progress bar")
    p_dl.set_defaults(func=_download)

    p_path = sub.add_parser("path", help="print the model folder recognition would load")
    p_path.add_argument("lang", nargs="?", default="en")
    p_path.set_defaults(func=_path)


def _list(args: argparse.Namespace) -> int:
    root = models.models_dir()
    installed = {m.lang: m for m in models.list_installed(root)}
    print(f"models dir: {root}")
    for lang, spec in sorted(models.KNOWN_MODELS.items()):
        state = str(installed[lang].path) if lang in installed else f"not installed ({models.fetch_command(lang)})"
        print(f"{lang}\t{spec.name}\t{state}")
    return 0


def _download(args: argparse.Namespace) -> int:
    from pathlib import Path

    root = Path(args.dir).expanduser() if args.dir else None
    progress = not args.no_progress and sys.stderr.isatty()
    from babi.voice.download import download

    path = download(args.lang, source=args.source, root=root, progress=progress)
    print(path)
    return 0


def _path(args: argparse.Namespace) -> int:
    print(models.resolve_model_path(None, args.lang))
    return 0
