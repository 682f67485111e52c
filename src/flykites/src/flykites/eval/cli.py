"""Evaluation commands of ``flykites``: ``compare``, ``report``, ``paired``, ``diverge`` and ``bench``.

Each command returns an exit code; bad input raises
:class:`flykites.errors.InputError`, which the main command prints as one line
(exit status 2).
"""

import os
from typing import List, Optional

from ..errors import InputError, did_you_mean


def _int_arg(text: str, name: str, minimum: int) -> int:
    try:
        value = int(text)
    except (TypeError, ValueError):
        raise InputError("<cli>", f"expected a whole number, got {text!r}", field=name) from None
    if value < minimum:
        raise InputError("<cli>", f"expected a number >= {minimum}, got {value}", field=name)
    return value


def parse_seeds(text: str) -> List[int]:
    """``N`` -> seeds 0..N-1; ``a,b,c`` -> those seeds; ``a-b`` -> a..b inclusive."""
    text = str(text).strip()
    try:
        if "," in text:
            seeds = [int(s) for s in text.split(",") if s.strip()]
        elif "-" in text.lstrip("-"):
            lo, hi = text.split("-", 1)
            seeds = list(range(int(lo), int(hi) + 1))
        else:
            count = int(text)
            if count <= 0:
                raise InputError("<cli>", f"expected a seed count > 0, got {count}", field="--seeds")
            seeds = list(range(count))
    except ValueError:
        raise InputError("<cli>", f"expected N, a,b,c or a-b, got {text!r}", field="--seeds") from None
    if not seeds:
        raise InputError("<cli>", f"no seeds in {text!r}", field="--seeds")
    return seeds            # compare() refuses negative seeds


def parse_methods(text: str) -> List[str]:
    """``--methods``: known method names separated by commas.  A misspelt name
    stops the command before any run (the harness would only report every
    run of it as failed, minutes later)."""
    from ..methods import available_methods
    methods = [m.strip() for m in str(text).split(",") if m.strip()]
    if not methods:
        raise InputError("<cli>", "expected method names separated by commas", field="--methods")
    known = available_methods()
    for name in methods:
        if name not in known:
            raise InputError("<cli>", f"unknown method {name!r}{did_you_mean(name, known)} "
                                      f"(expected one of: {', '.join(known)})", field="--methods")
    return methods


def cmd_compare(args) -> int:
    from .compare import compare
    time_limit = None
    if args.time_limit is not None:
        try:
            time_limit = float(args.time_limit)
        except ValueError:
            raise InputError("<cli>", f"expected a number, got {args.time_limit!r}", field="--time-limit") from None
        if not time_limit > 0:
            raise InputError("<cli>", f"expected a number > 0, got {time_limit}", field="--time-limit")
    if args.config and not os.path.isfile(args.config):
        raise InputError(args.config, "config file not found", field="--config")
    result = compare(worlds=args.worlds, methods=parse_methods(args.methods), seeds=parse_seeds(args.seeds),
                     workers=_int_arg(args.workers, "--workers", 1), out=args.out,
                     robots=_int_arg(args.robots, "--robots", 1),
                     random_tasks=_int_arg(args.random_tasks, "--random-tasks", 0),
                     time_limit_s=time_limit, config_path=args.config, progress=not args.quiet)
    print(f"{len(result.runs)} runs: {result.executed} executed, {result.cached} cached, "
          f"{result.failed} failed")
    print(f"wrote {result.files['table.md']}, {result.files['table.csv']}, {result.files['report.html']}")
    for line in result.repeats:
        print(f"  same mission: {line}")
    if result.repeats:
        print("  (a speed_spread in --config, e.g. config/speed_spread.yaml, keeps seeds apart)")
    if result.failed:
        for run in result.runs:
            if run.status == "failed":
                print(f"  failed: {run.world}/{run.method}/seed {run.seed}: {run.error} "
                      f"({os.path.join(run.run_dir, 'error.txt')})")
    return 1 if result.failed else 0


def cmd_report(args) -> int:
    from .report import report_from_dir
    print(f"wrote {report_from_dir(args.dir)}")
    return 0


def _print_and_write(text: str, out: Optional[str]) -> int:
    """Print a markdown report and, with ``--out FILE``, also write it there
    (the path is checked by :func:`_check_out_file` before the report is made)."""
    print(text)
    if out:
        from ..outputs import write_text
        os.makedirs(os.path.dirname(os.path.abspath(out)), exist_ok=True)
        write_text(out, text)
        print(f"wrote {out}")
    return 0


def _check_out_file(path: Optional[str], field: str = "--out") -> None:
    if path:
        from ..run_folder import check_output_file
        check_output_file(path, field)


def cmd_paired(args) -> int:
    from .paired import paired_folders
    _check_out_file(args.out)
    return _print_and_write(paired_folders(args.base, args.other), args.out)


def cmd_diverge(args) -> int:
    from .diverge import diverge
    _check_out_file(args.out)
    return _print_and_write(diverge(args.base, args.other), args.out)


def cmd_bench(args) -> int:
    from ..run_folder import check_output_folder
    from .bench import bench
    check_output_folder(args.out)
    if args.update_benchmarks and args.quick:
        raise InputError("<cli>", "--quick runs small stand-ins, not the benchmarks: they would replace "
                                  "the measured figures in the file", field="--update-benchmarks")
    if args.update_benchmarks:
        # checked now: the benchmark takes minutes, and its figures go into this file at the end
        try:
            with open(args.update_benchmarks, "r", encoding="utf-8") as handle:
                handle.read()
        except (OSError, UnicodeDecodeError):
            raise InputError(args.update_benchmarks, "cannot read it as text (expected BENCHMARKS.md to update)",
                             field="--update-benchmarks") from None
        if not os.access(args.update_benchmarks, os.W_OK):
            raise InputError(args.update_benchmarks, "cannot write it", field="--update-benchmarks")
    report = bench(args.out, update_benchmarks=args.update_benchmarks, quick=args.quick,
                   repeats=_int_arg(args.repeats, "--repeats", 1))
    print(f"wrote {os.path.join(args.out, 'bench.json')}"
          + (f" and updated {args.update_benchmarks}" if args.update_benchmarks else "")
          + f" ({report['bench_wall_s']:.0f} s)")
    return 0


def add_commands(subparsers) -> None:
    """Register ``compare``, ``report``, ``paired``, ``diverge`` and ``bench`` on the main command's subparsers."""
    p = subparsers.add_parser("compare", help="run methods x worlds x seeds in parallel; Table I, plots, report")
    p.add_argument("--worlds", nargs="+", required=True, metavar="W", help="world files")
    p.add_argument("--methods", required=True, metavar="M1,M2", help="comma-separated method names")
    p.add_argument("--seeds", default="3", metavar="N", help="N (seeds 0..N-1), a,b,c or a-b (default 3)")
    p.add_argument("--workers", default=str(max(1, (os.cpu_count() or 2) // 2)), metavar="K",
                   help="parallel processes (default: half the CPUs)")
    p.add_argument("--out", required=True, metavar="DIR")
    p.add_argument("--robots", default="8", metavar="R")
    p.add_argument("--random-tasks", default="0", metavar="K",
                   help="K seeded tasks for worlds without a WORLD.tasks.yaml")
    p.add_argument("--time-limit", default=None, metavar="S", help="simulated seconds per run")
    p.add_argument("--config", default=None, metavar="F", help="YAML parameter file")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_compare)

    p = subparsers.add_parser("report", help="(re)build report.html of a run or compare folder")
    p.add_argument("dir", metavar="DIR")
    p.set_defaults(func=cmd_report)

    p = subparsers.add_parser("paired", help="compare folder OTHER against BASE, seed by seed (two variants)")
    p.add_argument("base", metavar="BASE", help="compare folder of the reference variant")
    p.add_argument("other", metavar="OTHER", help="compare folder of the variant")
    p.add_argument("--out", default=None, metavar="FILE", help="also write the markdown here")
    p.set_defaults(func=cmd_paired)

    p = subparsers.add_parser("diverge", help="where OTHER's runs part from BASE's of the same seed, and the "
                                              "tasks open then (two run or two compare folders)")
    p.add_argument("base", metavar="BASE", help="run folder or compare folder of the reference variant")
    p.add_argument("other", metavar="OTHER", help="run folder or compare folder of the variant")
    p.add_argument("--out", default=None, metavar="FILE", help="also write the markdown here")
    p.set_defaults(func=cmd_diverge)

    p = subparsers.add_parser("bench", help="timing of full missions and a scaling sweep")
    p.add_argument("--out", required=True, metavar="DIR")
    p.add_argument("--update-benchmarks", default=None, metavar="FILE",
                   help="replace the block between <!-- bench:begin --> and <!-- bench:end --> in FILE")
    p.add_argument("--quick", action="store_true", help="a tiny subset on small generated caves")
    p.add_argument("--repeats", default="3", metavar="N", help="runs per short point (median)")
    p.set_defaults(func=cmd_bench)


def main(argv: Optional[List[str]] = None) -> int:
    """Stand-alone entry (``python -m flykites.eval.cli``), same as the main command's."""
    from ..cli import main as flykites_main
    return flykites_main(argv)


if __name__ == "__main__":
    import sys
    sys.exit(main())
