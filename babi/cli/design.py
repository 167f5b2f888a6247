"""`babi design ...`: named face+motion designs in the design store (thesis chapter 5)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from babi.design.de import initial_population, round_genes
from babi.design.genes import GENE_BOUNDS, GENES, Genes
from babi.design.store import Design, DesignStore, design_name
from babi.design.wireframe import design_pose, wireframe_svg
from babi.errors import DesignError
from babi.motions import Motion


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("design", help="named face and motion designs (emotions)")
    parser.add_argument(
        "--store", metavar="DIR", help="design store directory (default: $BABI_DESIGN_DIR or the user data dir)"
    )
    sub = parser.add_subparsers(dest="design_command", metavar="ACTION", required=True)

    p = sub.add_parser("list", help="list saved and shipped designs")
    p.set_defaults(func=cmd_list)

    p = sub.add_parser("new", help="create a design: given genes, or drawn at random from a seed")
    p.add_argument("name")
    p.add_argument("--seed", type=int, default=None, help="seed for the random draw (repeatable)")
    p.add_argument("--genes", help="ten whole numbers 0..10, e.g. 6,8,7,3,10,5,8,4,9,6")
    p.add_argument("--around", metavar="DESIGN", help="draw near an existing design (Gaussian) instead of uniformly")
    p.add_argument("--description", default="")
    p.add_argument("--force", action="store_true", help="replace a saved design of that name")
    p.set_defaults(func=cmd_new)

    p = sub.add_parser("show", help="print a design's genes and motion; optionally write its face")
    p.add_argument("name")
    p.add_argument("--svg", metavar="FILE", help="write the face as SVG")
    p.add_argument("--frame", choices=("a", "b", "c"), default="a", help="talking frame for --svg (thesis Fig. 44)")
    p.add_argument(
        "--wireframe",
        metavar="FILE",
        help="write the body wireframe (its face, at the pose its motion swings to) as SVG",
    )
    p.set_defaults(func=cmd_show)

    p = sub.add_parser("studio", help="serve the design studio (thesis Fig. 48) in the browser, no daemon needed")
    p.add_argument("--host", default="127.0.0.1", help="loopback address to serve on (default: %(default)s)")
    p.add_argument("--port", type=int, default=8766, help="port (default: %(default)s; 0 picks a free one)")
    p.add_argument("--work-dir", metavar="DIR", help="case bases and session logs (default: the user data dir)")
    p.set_defaults(func=cmd_studio)

    p = sub.add_parser("export", help="write a design as .json (design), .svg (talking face) or .toml (motion)")
    p.add_argument("name")
    p.add_argument("--out", required=True, metavar="FILE")
    p.set_defaults(func=cmd_export)


def _store(args: argparse.Namespace) -> DesignStore:
    return DesignStore(args.store)


def cmd_list(args: argparse.Namespace) -> int:
    store = _store(args)
    names = store.names()
    if not names:
        print(f"no designs (store: {store.root})")
        return 0
    for name in names:
        design = store.load(name)
        where = "shipped" if store.is_shipped(name) else "saved"
        print(f"{name:16s} {design.genes!s:24s} {where:8s} {design.description}")
    return 0


def cmd_new(args: argparse.Namespace) -> int:
    store = _store(args)
    name = design_name(args.name)
    if args.genes is not None:
        if args.seed is not None or args.around:
            raise DesignError("give either --genes or --seed/--around, not both")
        genes = Genes.parse(args.genes)
    else:
        rng = np.random.default_rng(args.seed)
        around = store.load(args.around).genes.values if args.around else None
        x = initial_population(rng, GENE_BOUNDS, 1, around=around)[0]
        genes = Genes(round_genes(x, GENE_BOUNDS))
    path = store.save(Design(name, genes, args.description), overwrite=args.force)
    print(f"{name}: {genes} -> {path}")
    return 0


def cmd_show(args: argparse.Namespace) -> int:
    design = _store(args).load(args.name)
    print(f"design {design.name}" + (f": {design.description}" if design.description else ""))
    for i, (spec, value) in enumerate(zip(GENES, design.genes.values, strict=True), start=1):
        print(f"  p{i:<2d} {spec.key:12s} {value:2d}   {spec.meaning}")
    motion = design.motion()
    timeline = motion.timeline()
    print(
        f"  motion: {motion.duration_ms} ms, {len(timeline)} code changes: "
        + " ".join(f"{t}:{code}" for t, code in timeline[:8])
        + (" ..." if len(timeline) > 8 else "")
    )
    if args.svg:
        _write(Path(args.svg), design.face_svg(args.frame))
        print(f"  face (frame {args.frame}) -> {args.svg}")
    if args.wireframe:
        lower, upper = design_pose(design.genes)
        _write(Path(args.wireframe), wireframe_svg(lower, upper, face=design.genes))
        print(f"  wireframe (its face, at lower {lower:.0f} deg, upper {upper:.0f} deg) -> {args.wireframe}")
    return 0


def cmd_studio(args: argparse.Namespace) -> int:
    import asyncio

    from babi.design.studio.serve import serve

    if not 0 <= args.port <= 65535:
        raise DesignError(f"--port must be 0..65535, got {args.port}")
    work_dir = Path(args.work_dir) if args.work_dir else None
    asyncio.run(
        serve(
            host=args.host,
            port=args.port,
            store=_store(args),
            work_dir=work_dir,
            ready=lambda url: print(f"design studio: {url} (Ctrl-C to stop)", flush=True),
        )
    )
    return 0


def cmd_export(args: argparse.Namespace) -> int:
    design = _store(args).load(args.name)
    out = Path(args.out)
    suffix = out.suffix.lower()
    if suffix == ".json":
        text = design.to_json()
    elif suffix == ".svg":
        text = design.talking_svg()
    elif suffix == ".toml":
        text = motion_toml(design.motion())
    else:
        raise DesignError(f"--out {out}: unknown file type {suffix or '(none)'!r}; use .json, .svg or .toml")
    _write(out, text)
    print(f"{design.name} -> {out}")
    return 0


def motion_toml(motion: Motion) -> str:
    """The motion as a motion-library file (`babi/motions/library.toml` format)."""
    lines = [f"[motions.{motion.name}]", f"description = {json.dumps(motion.description)}"]
    for track in motion.motor_tracks:
        lines.append(f"[[motions.{motion.name}.tracks]]")
        lines.append(f"name = {json.dumps(track.name)}")
        lines.append("motors = [" + ", ".join(json.dumps(m.key) for m in sorted(track.motors)) + "]")
        lines.append("steps = [")
        lines.extend(f'    {{ code = "{step.code}", ms = {step.ms} }},' for step in track.steps)
        lines.append("]")
    return "\n".join(lines) + "\n"


def _write(path: Path, text: str) -> None:
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text, encoding="utf-8")
    except OSError as exc:
        raise DesignError(f"{path}: cannot write: {exc.strerror or exc}") from None
