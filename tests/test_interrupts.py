"""Ctrl-C: the solvers leave SIGINT to Python."""

import os
import subprocess
import sys
import textwrap

import pytest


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


@pytest.mark.parametrize("solver", ["mip", "tsptw"])
def test_a_ctrl_c_after_a_meeting_solve_raises_keyboard_interrupt(solver):
    proc = subprocess.run([sys.executable, "-c", _SOLVE_THEN_SIGINT, solver], capture_output=True, text=True,
                          timeout=60, env=_env())
    assert proc.returncode == 0, (proc.returncode, proc.stderr[-500:])
    assert proc.stdout.strip() == "KeyboardInterrupt"
