"""``flykites soak``: many seeded fault-injected missions (see :mod:`flykites.sim.soak`).

Exit status 0 when no run failed, 1 when some did, 2 for bad input.
"""

import argparse
from typing import Any

from ..argtypes import non_negative_int as _non_negative_int
from ..argtypes import positive_float as _positive_float
from ..argtypes import positive_int as _positive_int
from ..errors import InputError


def add_commands(subparsers: Any) -> None:
    """Register ``soak`` on an argparse subparsers object (sets ``func(args) -> int``)."""
    p = subparsers.add_parser("soak", help="many seeded missions with injected faults; counts failures")
    p.add_argument("--seeds", type=_positive_int, required=True, metavar="N", help="seeds FIRST..FIRST+N-1")
    p.add_argument("--first-seed", type=_non_negative_int, default=0, metavar="FIRST")
    p.add_argument("--worlds", nargs="+", required=True, metavar="W",
                   help=".world, map_server .yaml, or .png/.pgm (0.1 m/pixel) files")
    p.add_argument("--faults", default="random", metavar="random|FILE",
                   help="'random' (seeded per run, default) or a fault file for every run")
    p.add_argument("--out", required=True, metavar="DIR", help="folder for soak.json and soak.md")
    p.add_argument("--workers", type=_non_negative_int, default=2, metavar="K",
                   help="worker processes (0: run in this process)")
    p.add_argument("--time-limit", type=_positive_float, default=6000.0, metavar="S",
                   help="mission time limit of each run in seconds (default 6000: twice a slow fault-free "
                        "cave mission, so that 'unserved' means never, not late)")
    p.add_argument("--robots", type=_positive_int, default=8)
    p.add_argument("--deadlock", type=_positive_float, default=300.0, metavar="S",
                   help="mission seconds without progress that count as a deadlock (default 300)")
    p.add_argument("--config", default=None, metavar="F", help="YAML parameter file for every run")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_soak)


def cmd_soak(args: argparse.Namespace) -> int:
    from .soak import soak
    if args.robots > 200:
        raise InputError("<cli>", f"at most 200 robots, got {args.robots}", field="--robots")
    seeds = list(range(args.first_seed, args.first_seed + args.seeds))
    report = soak(seeds, args.worlds, faults=args.faults, out=args.out, workers=args.workers,
                  time_limit_s=args.time_limit, robots=args.robots, deadlock_s=args.deadlock,
                  progress=not getattr(args, "quiet", False), config_path=args.config)
    counts = ", ".join(f"{kind} {n}" for kind, n in report.counts.items())
    print(f"soak: {len(report.runs)} runs, {report.failed_runs} failed ({counts}) in {report.wall_s:.0f} s")
    print(f"wrote {args.out}/soak.json, soak.md")
    kept = sum(1 for r in report.runs if r.trace)
    if kept:
        print(f"kept the traces of {kept} run(s) (failed or with early ends) in {args.out}/traces/")
    return 1 if report.failed_runs else 0


__all__ = ["add_commands", "cmd_soak"]
