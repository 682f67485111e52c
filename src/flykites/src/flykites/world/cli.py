"""``flykites world ...`` subcommands: ``info`` and ``generate``."""

import argparse
import json
import os
import sys
from typing import Any, Dict, List, Optional

from ..argtypes import non_negative_int
from ..errors import InputError


def add_world_commands(subparsers: Any) -> None:
    """Register ``world info`` and ``world generate`` on an argparse subparsers object.

    Each leaf parser sets ``func(args) -> int`` (the exit code).
    """
    world = subparsers.add_parser("world", help="inspect or generate worlds")
    sub = world.add_subparsers(dest="world_command", metavar="{info,generate}")
    sub.required = True

    info = sub.add_parser("info", help="sizes, areas, connectivity and task relays of a world")
    info.add_argument("file", metavar="FILE", help=".world, map_server .yaml, .png or .pgm")
    info.add_argument("--json", action="store_true", help="print JSON instead of a table")
    info.add_argument("--tasks", metavar="FILE", help="task file to check against the world")
    info.add_argument("--resolution", type=float, default=0.1, metavar="R",
                      help="grid resolution in m/cell (default 0.1)")
    info.add_argument("--image-resolution", type=float, default=None, metavar="M",
                      help="m/pixel of a plain image (default 0.1)")
    info.add_argument("--robots", type=int, default=8, help="robots to place at the start (default 8)")
    info.set_defaults(func=cmd_info)

    gen = sub.add_parser("generate", help="generate the cave or emporium as a Stage world")
    gen.add_argument("kind", choices=["cave", "emporium"])
    gen.add_argument("--seed", type=non_negative_int, required=True, metavar="S")
    gen.add_argument("--scale", type=float, default=1.0, metavar="K",
                     help="size factor in each direction (default 1)")
    gen.add_argument("--robots", type=int, default=8, help="robots at the start (default 8)")
    gen.add_argument("--out", required=True, metavar="PATH.world")
    gen.set_defaults(func=cmd_generate)


def cmd_info(args: argparse.Namespace) -> int:
    from .info import world_info
    from .model import load_world
    from .tasks import load_tasks

    world = load_world(args.file, resolution=args.resolution,
                       image_resolution=getattr(args, "image_resolution", None))
    tasks = load_tasks(args.tasks, world) if args.tasks else None
    info = world_info(world, tasks, robots=getattr(args, "robots", 8))
    if args.json:
        print(json.dumps(info, indent=2))
    else:
        print(format_info(info))
    return 0


def format_info(info: Dict[str, Any]) -> str:
    """A human-readable table of :func:`flykites.world.info.world_info` output."""
    rows = [
        ("name", info["name"]),
        ("source", info.get("source", "")),
        ("size", f"{info['width_m']:g} m x {info['height_m']:g} m "
                 f"({info['cells'][1]} x {info['cells'][0]} cells of {info['resolution_m']:g} m)"),
        ("free area", f"{info['free_area_m2']:.1f} m^2"),
        ("reachable area", f"{info['reachable_area_m2']:.1f} m^2"),
        ("components", str(info["components"])),
        ("operator start", f"({info['operator_start'][0]:g}, {info['operator_start'][1]:g}) m"),
        ("robot starts", f"{len(info['start_cells'])} cells"),
        ("sensor range", "-" if info.get("sensor_range_m") is None else f"{info['sensor_range_m']:g} m"),
    ]
    width = max(len(k) for k, _ in rows)
    lines = [f"{k.ljust(width)}  {v}" for k, v in rows]
    if info["tasks"]:
        lines.append("")
        lines.append(f"{'task':>4}  {'x (m)':>7}  {'y (m)':>7}  {'prio':>4}  {'T (s)':>5}  relays")
        for t in info["tasks"]:
            relays = "unreachable" if t["relays_from_start"] is None else str(t["relays_from_start"])
            lines.append(f"{t['id']:>4}  {t['location'][0]:>7.2f}  {t['location'][1]:>7.2f}  "
                         f"{t['priority']:>4g}  {t['duration_s']:>5g}  {relays}")
    return "\n".join(lines)


def cmd_generate(args: argparse.Namespace) -> int:
    from .generate import check_scale, generate_world_file

    if not args.out.endswith(".world"):
        raise InputError("<cli>", f"--out must end in .world, got {args.out!r}", field="out")
    try:
        check_scale(args.scale)
    except ValueError as exc:
        raise InputError("<cli>", str(exc), field="--scale") from None
    if args.robots < 1:
        raise InputError("<cli>", f"--robots must be >= 1, got {args.robots!r}", field="robots")
    folder = os.path.dirname(os.path.abspath(args.out))
    if not os.path.isdir(folder):
        raise InputError("<cli>", f"folder does not exist: {folder}", field="out")
    if os.path.isdir(args.out):
        raise InputError(args.out, "is a folder; give the path of a .world file", field="--out")
    generate_world_file(args.kind, args.seed, args.out, scale=args.scale, robots=args.robots)
    print(args.out)
    return 0


def main(argv: Optional[List[str]] = None) -> int:
    """Stand-alone entry (``python -m flykites.world.cli``); the package CLI adds the same."""
    parser = argparse.ArgumentParser(prog="flykites")
    add_world_commands(parser.add_subparsers(dest="command"))
    args = parser.parse_args(argv)
    if not hasattr(args, "func"):
        parser.print_help()
        return 2
    try:
        return int(args.func(args))
    except InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
