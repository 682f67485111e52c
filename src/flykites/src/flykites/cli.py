"""The ``flykites`` command.

Bad input (a malformed world, task, fault or config file; an out-of-range
value) prints one line ``flykites: error: FILE:LINE: FIELD: what was expected``
on stderr and exits with status 2, never a traceback.
"""

import argparse
import os
import signal
import sys
import threading
from typing import List, Optional

from .argtypes import non_negative_int as _non_negative_int
from .argtypes import positive_float as _positive_float
from .argtypes import positive_int as _positive_int
from .errors import InputError
from .world.tasks import tasks_file_beside




def add_run_parser(sub) -> None:
    from .methods import available_methods
    p = sub.add_parser("run", help="run one mission in the embedded simulator")
    p.add_argument("--world", required=True, help="Stage .world, map_server .yaml, or .png/.pgm image")
    p.add_argument("--tasks", default=None,
                   help="task file (default: WORLD.tasks.yaml beside the world if present; 'none' for no tasks)")
    p.add_argument("--random-tasks", type=int, default=0, metavar="K",
                   help="place K tasks with a seeded generator (for maps without a task file)")
    p.add_argument("--robots", type=_positive_int, default=8)
    p.add_argument("--method", default="flykites", choices=available_methods())
    p.add_argument("--seed", type=_non_negative_int, default=0, help="mission seed (>= 0)")
    p.add_argument("--time-limit", type=_positive_float, default=None, metavar="S")
    p.add_argument("--config", default=None, help="YAML parameter file (default: built-in defaults = config/flykites.yaml)")
    p.add_argument("--resolution", type=_positive_float, default=None, help="image maps: metres per pixel")
    p.add_argument("--faults", default=None, help="YAML fault schedule")
    p.add_argument("--bag", default=None, help="also write a ROS 1 bag of the mission")
    p.add_argument("--out", default=None, help="output folder (metrics.json, events.jsonl, trajectories.npz, "
                                                "map.png, coverage.png, report)")
    p.add_argument("--animate", action="store_true", help="also write DIR/mission.gif (needs --out)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_run)


def load_inputs(args):
    """World, tasks and config from the command-line arguments."""
    from .config import load_config
    from .world.model import load_world
    from .world.tasks import load_tasks, random_tasks
    config = load_config(args.config)
    if args.resolution is not None and os.path.splitext(args.world)[1].lower() not in (".png", ".pgm"):
        raise InputError("<cli>", "applies to .png/.pgm maps only (a .world gives its size in metres, "
                                  "a map_server .yaml its resolution)", field="--resolution")
    world = load_world(args.world, resolution=config.resolution_m, image_resolution=args.resolution)
    tasks_path = args.tasks
    if tasks_path is None:
        tasks_path = tasks_file_beside(args.world)
    tasks = []
    if tasks_path and tasks_path.lower() != "none":
        tasks = load_tasks(tasks_path, world)
    if args.random_tasks:
        if args.random_tasks < 0:
            raise InputError("<cli>", "expected K >= 0", field="--random-tasks")
        if args.tasks is not None and args.tasks.lower() != "none":
            raise InputError("<cli>", "give --tasks FILE or --random-tasks K, not both", field="--random-tasks")
        tasks = random_tasks(world, args.random_tasks, seed=args.seed)
    if args.robots > 200:
        raise InputError("<cli>", f"at most 200 robots, got {args.robots}", field="--robots")
    return world, tasks, config


def warn_about_inputs(world_path: str, world, tasks, config) -> None:
    """Inputs that are valid but will not do what a user may expect (stderr)."""
    from .world.tasks import tasks_never_seen
    if world.sensor_range_m is not None and abs(world.sensor_range_m - config.sensor_range_m) > 1e-9:
        sys.stderr.write(f"flykites: warning: {world_path} gives its ranger a range of {world.sensor_range_m:g} m; "
                         f"the mission senses {config.sensor_range_m:g} m (sensor_range_m of the config)\n")
    never = tasks_never_seen(world, tasks, config.robot_radius_m, config.task_visibility_m)
    if never:
        sys.stderr.write(f"flykites: warning: no robot can ever see task(s) {', '.join(map(str, never))} "
                         f"from where it can drive: the mission will run to its time limit\n")


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised in the main thread by :func:`cmd_run`'s handler, so that
    ``kill`` stops a run the way Ctrl-C does (exit status 143, not 130)."""


def _raise_terminated(signum, frame) -> None:
    raise Terminated()


INTERRUPT_WORDS = {130: "interrupted", 143: "terminated"}   # exit status -> what stopped the run


def interrupt_status(exc: BaseException) -> int:
    """The exit status for an interrupt: 143 for SIGTERM, 130 for Ctrl-C."""
    cause = getattr(exc, "cause", None)
    return 143 if isinstance(exc, Terminated) or isinstance(cause, Terminated) else 130


def cmd_run(args) -> int:
    """``flykites run``.  Ctrl-C or SIGTERM during the mission writes the mission
    so far to ``--out`` (metrics.json marked ``interrupted``, events.jsonl,
    trajectories.npz) and exits 130 / 143; during the writing of the outputs
    it leaves no temporary folder behind."""
    if threading.current_thread() is not threading.main_thread():
        return _cmd_run(args)                   # signal handlers belong to the main thread
    previous = signal.signal(signal.SIGTERM, _raise_terminated)
    try:
        return _cmd_run(args)
    finally:
        signal.signal(signal.SIGTERM, previous)


def _cmd_run(args) -> int:
    from .run_folder import check_bag_path, check_run_folder
    from .sim.mission import MissionInterrupted, run_mission
    world, tasks, config = load_inputs(args)
    # Output paths are checked before the mission, which a bad one would otherwise lose.
    if args.out:
        check_run_folder(args.out)
    if args.bag:
        check_bag_path(args.bag, args.out)
    if args.animate and not args.out:
        raise InputError("<cli>", "--animate writes DIR/mission.gif: give --out DIR", field="--animate")
    warn_about_inputs(args.world, world, tasks, config)
    faults = None
    if args.faults:
        from .sim.faults import check_schedule, load_faults
        faults = load_faults(args.faults)
        check_schedule(faults, args.robots, world, [t.id for t in tasks])
    try:
        result = run_mission(world, method=args.method, robots=args.robots, seed=args.seed, config=config,
                             tasks=tasks, time_limit_s=args.time_limit, progress=not args.quiet,
                             faults=faults)
    except MissionInterrupted as stop:
        return _interrupted_run(args, stop)
    m = result.metrics
    if args.out:
        # Written before anything is printed: a closed pipe (``| head``) must not lose the run.
        write_run_outputs(args.out, result, bag=args.bag)
    print(summary_text(m))
    if args.out:
        print(f"wrote {args.out}/metrics.json, events.jsonl, trajectories.npz, map.png, coverage.png, tasks.png, "
              f"report.html")
        if getattr(args, "animate", False):
            from .eval.animate import animate
            animate(result, os.path.join(args.out, "mission.gif"))
            print(f"wrote {args.out}/mission.gif")
    elif args.bag:
        from .eval.bag import write_bag
        target = check_bag_path(args.bag, None)
        os.makedirs(os.path.dirname(target), exist_ok=True)
        write_bag(target, result)
    return 0


def _interrupted_run(args, stop) -> int:
    """The mission stopped early (:class:`~flykites.sim.mission.MissionInterrupted`):
    its trace so far goes to ``--out`` (no plots: the user wants out), in one line."""
    status = interrupt_status(stop)
    line = f"flykites: {INTERRUPT_WORDS[status]} at {stop.result.metrics['interrupted_at_s']:.1f} s of simulated time"
    if args.out:
        write_run_outputs(args.out, stop.result, partial=True)
        line += f"; the mission so far is in {args.out} (metrics.json, events.jsonl, trajectories.npz)"
    sys.stderr.write(line + "\n")
    return status


def summary_text(m) -> str:
    def fmt(v, unit="s"):
        return "not reached" if v is None else f"{v:.1f} {unit}"
    lines = [
        f"{m['world']} / {m['method']} / {m['robots']} robots / seed {m['seed']}",
        f"  reachable free area {m['reachable_area_m2']:.0f} m^2; fleet knows {100 * m['fleet_coverage']:.1f} %, "
        f"operator {100 * m['operator_coverage']:.1f} %",
        f"  exploration (fleet 99 %): {fmt(m['exploration_time_s'])}; operator map 99 %: {fmt(m['operator_map_time_s'])}",
    ]
    if m.get("tasks"):
        lines.append(f"  tasks: {m['task_completion_pct']:.0f} % done; finish {fmt(m['finish_time_s'])}; "
                     f"latency avg {fmt(m['avg_task_latency_s'])}, max {fmt(m['max_task_latency_s'])}")
    lines.append(f"  meetings {m['meetings']} (+{m['spontaneous_meetings']} spontaneous), returns {m['returns']}, "
                 f"planner calls {m['planner_calls']}")
    lines.append(f"  simulated {m['sim_s']:.0f} s in {m['wall_s']:.1f} s wall ({m['rtf']}x real time)")
    return "\n".join(lines)


def write_run_outputs(out: str, result, bag: Optional[str] = None, partial: bool = False) -> None:
    """Write into a temporary folder first, then move into place, so a failed
    or interrupted run never leaves a half-written output folder (nor the
    temporary one).  ``out`` must pass :func:`flykites.run_folder.check_run_folder`
    (new, empty, or an earlier run's).  ``partial``: only metrics.json and the
    trace files (an interrupted mission)."""
    from .eval.plots import coverage_series, plot_coverage, plot_map
    from .outputs import write_json
    from .run_folder import (bag_target, check_run_folder, new_staging_folder, remove_staging_folder,
                             replace_run_folder)
    from .sim.trace_files import write_trace_files
    real_out = check_run_folder(out)
    tmp = new_staging_folder(real_out)
    kept = False
    try:
        write_json(os.path.join(tmp, "metrics.json"), result.metrics)
        write_trace_files(tmp, result.trace)
        if not partial:
            plot_map(os.path.join(tmp, "map.png"), result)
            plot_coverage(os.path.join(tmp, "coverage.png"),
                          {result.metrics["method"]: coverage_series(result.trace)},
                          title=f"{result.world.name}: coverage")
            try:
                from .eval.report import write_run_report
            except ImportError:
                write_run_report = None
            if write_run_report is not None:
                write_run_report(tmp, result)
            if bag:
                from .eval.bag import write_bag
                target = bag_target(bag, out)
                if not os.path.isabs(bag):          # inside the run folder, its sub-folders kept
                    target = os.path.join(tmp, os.path.relpath(target, real_out))
                os.makedirs(os.path.dirname(target), exist_ok=True)
                write_bag(target, result)
        try:
            replace_run_folder(tmp, real_out)
        except InputError:
            kept = True                          # the folder changed during the run: keep ours
            raise
    except BaseException:
        if not kept:
            remove_staging_folder(tmp)
        raise


class _Parser(argparse.ArgumentParser):
    """argparse that reports a bad argument in one line (exit 2), no usage block."""

    def error(self, message: str) -> None:  # type: ignore[override]
        command = self.prog[len("flykites"):].strip()        # "run", "world generate"; "" for the top level
        self.exit(2, f"flykites: error: {command + ': ' if command else ''}{message}\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="flykites", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", parser_class=_Parser)
    add_run_parser(sub)
    try:
        from .world.cli import add_world_commands
        add_world_commands(sub)
    except ImportError:
        pass
    for module_name in ("eval.cli", "sim.soak_cli"):
        try:
            module = __import__(f"flykites.{module_name}", fromlist=["add_commands"])
            module.add_commands(sub)
        except ImportError:
            pass
    return parser


def main(argv: Optional[List[str]] = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except InputError as exc:
        sys.stderr.write(f"flykites: error: {exc}\n")
        return 2
    except KeyboardInterrupt as exc:
        status = interrupt_status(exc)
        sys.stderr.write(f"flykites: {INTERRUPT_WORDS[status]}\n")
        return status
    except BrokenPipeError:
        # The reader of our output went away (``| head``): stop quietly, as other tools do.
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 0


if __name__ == "__main__":
    sys.exit(main())
