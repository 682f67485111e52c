"""Ctrl-C and SIGTERM: the solvers leave SIGINT to Python, and an interrupted
``flykites run`` keeps the mission so far and leaves no temporary folder."""

import json
import os
import signal
import subprocess
import sys
import textwrap
import time

import pytest

from flykites.run_folder import signals_held

from tests.conftest import REPO

# Both solvers of eq. (5), then a Ctrl-C: OR-Tools' CP-SAT (also the one the
# routing solver schedules its soft time bounds with) catches SIGINT during a
# solve unless told not to, and leaves it at the default action afterwards, so
# this Ctrl-C would kill the process instead of raising KeyboardInterrupt.
_SOLVE_THEN_SIGINT = textwrap.dedent("""
    import os, signal, sys, time
    from flykites.spread.meeting_planner import random_problem, solve_mip, solve_tsptw
    solve = solve_mip if sys.argv[1] == "mip" else solve_tsptw
    solve(random_problem(1, n_frontiers=3, n_candidates=2, n_fixed=1), 0.05)
    try:
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(5)
        print("no KeyboardInterrupt")
    except KeyboardInterrupt:
        print("KeyboardInterrupt")
""")


def _env():
    return dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in sys.path if p))


def _sigint_default() -> None:
    """In the child, before Python starts: a shell that runs the tests in the
    background (``&``) ignores SIGINT, the children inherit that, and Python
    then installs no KeyboardInterrupt handler."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


@pytest.mark.parametrize("solver", ["mip", "tsptw"])
def test_a_ctrl_c_after_a_meeting_solve_raises_keyboard_interrupt(solver):
    proc = subprocess.run([sys.executable, "-c", _SOLVE_THEN_SIGINT, solver], capture_output=True, text=True,
                          timeout=60, env=_env(), preexec_fn=_sigint_default)
    assert proc.returncode == 0, (proc.returncode, proc.stderr[-500:])
    assert proc.stdout.strip() == "KeyboardInterrupt"


def _start_run(world, out, *extra):
    return subprocess.Popen([sys.executable, "-m", "flykites.cli", "run", "--world", str(world),
                             "--out", str(out), *extra], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            env=_env(), preexec_fn=_sigint_default)


def _wait_for_progress(proc, past_s=20.0, timeout_s=60.0):
    """Read the progress bar until the mission is past ``past_s`` simulated seconds."""
    t_end = time.monotonic() + timeout_s
    seen = b""
    while time.monotonic() < t_end:
        chunk = os.read(proc.stderr.fileno(), 4096)
        if not chunk:
            break
        seen += chunk
        for frame in seen.split(b"\r")[:-1]:
            if b" t=" in frame and float(frame.split(b" t=")[1].split(b"s")[0]) > past_s:
                return seen
    raise AssertionError(f"no progress past {past_s} s: {seen[-300:]!r}")


@pytest.mark.parametrize("sig, status, word", [(signal.SIGINT, 130, "interrupted"),
                                                (signal.SIGTERM, 143, "terminated")])
def test_a_run_stopped_during_the_mission_keeps_the_mission_so_far(tmp_path, sig, status, word):
    out = tmp_path / "out"
    proc = _start_run(REPO / "worlds" / "cave.world", out, "--time-limit", "3000")
    try:
        _wait_for_progress(proc)
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    err = err.decode()
    assert proc.returncode == status, err[-500:]
    assert "Traceback" not in err
    last = err.replace("\r", "\n").strip().splitlines()[-1]
    assert last.startswith(f"flykites: {word} at ") and str(out) in last
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["interrupted"] is True
    assert 20.0 < metrics["interrupted_at_s"] == metrics["sim_s"] < 3000.0
    assert metrics["finish_time_s"] is None
    assert (out / "events.jsonl").stat().st_size > 0 and (out / "trajectories.npz").stat().st_size > 100
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]      # no .flykites-* folder left


# A run whose outputs are being written when SIGTERM (or Ctrl-C) comes: the
# signal strikes while map.png is drawn.
_SIGNAL_WHILE_WRITING = textwrap.dedent("""
    import os, signal, sys, time
    import flykites.eval.plots as plots
    from flykites.cli import main
    def plot_map(*args, **kwargs):
        os.kill(os.getpid(), getattr(signal, sys.argv[1]))
        time.sleep(5)
    plots.plot_map = plot_map
    sys.exit(main(["run", "--world", sys.argv[2], "--robots", "2", "--method", "full-comm", "--tasks", "none",
                   "--time-limit", "20", "--quiet", "--out", sys.argv[3]]))
""")


@pytest.mark.parametrize("name, status", [("SIGTERM", 143), ("SIGINT", 130)])
def test_a_signal_while_the_outputs_are_written_leaves_no_temporary_folder(rooms_png, tmp_path, name, status):
    runs = tmp_path / "runs"
    runs.mkdir()
    proc = subprocess.run([sys.executable, "-c", _SIGNAL_WHILE_WRITING, name, str(rooms_png), str(runs / "out")],
                          capture_output=True, text=True, timeout=120, env=_env(), preexec_fn=_sigint_default)
    assert proc.returncode == status, proc.stderr[-500:]
    assert "Traceback" not in proc.stderr
    assert os.listdir(runs) == []


def test_signals_held_delivers_a_signal_after_the_block():
    # Python's own Ctrl-C handler, also when the tests run with SIGINT ignored (see _sigint_default)
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        came = []
        with pytest.raises(KeyboardInterrupt):
            with signals_held():
                os.kill(os.getpid(), signal.SIGINT)
                time.sleep(0.05)
                came.append("inside")         # not stopped by the Ctrl-C ...
        assert came == ["inside"]             # ... which came as the block ended
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    finally:
        signal.signal(signal.SIGINT, previous)
