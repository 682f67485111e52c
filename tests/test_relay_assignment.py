"""Relay roles: bottleneck assignment (eq. 7) and the ring's relay choice (III-B2)."""

import itertools
import math

import numpy as np
import pytest

from flykites.relay.assignment import (InfeasibleAssignment, assignment_costs,
                                       bottleneck_assignment, brute_force_bottleneck,
                                       relay_robots_after)


def _check_assignment(cost, robots, value):
    n_anchors = cost.shape[1]
    assert robots.shape == (n_anchors,)
    assert len(set(robots.tolist())) == n_anchors          # distinct robots
    assert ((robots >= 0) & (robots < cost.shape[0])).all()
    chosen = cost[robots, np.arange(n_anchors)]
    assert np.isfinite(chosen).all()
    assert chosen.max() == value                             # value is the real bottleneck


def _brute_min_sum_under(cost, bound):
    n_robots, n_anchors = cost.shape
    best = math.inf
    for perm in itertools.permutations(range(n_robots), n_anchors):
        picked = [cost[r, a] for a, r in enumerate(perm)]
        if max(picked) <= bound:
            best = min(best, sum(picked))
    return best


@pytest.mark.parametrize("integer_costs", [False, True])
def test_bottleneck_matches_brute_force_on_random_cases(integer_costs):
    rng = np.random.default_rng(7 + integer_costs)
    for _ in range(250):
        n_anchors = int(rng.integers(1, 6))
        n_robots = int(rng.integers(n_anchors, 7))
        if integer_costs:   # many ties
            cost = rng.integers(0, 4, size=(n_robots, n_anchors)).astype(float)
        else:
            cost = rng.uniform(0.0, 100.0, size=(n_robots, n_anchors))
        if rng.random() < 0.4:  # some robots cannot reach some anchors
            cost[rng.random(cost.shape) < 0.3] = np.inf
        best = brute_force_bottleneck(cost)
        if math.isinf(best):
            with pytest.raises(InfeasibleAssignment):
                bottleneck_assignment(cost)
            continue
        robots, value = bottleneck_assignment(cost)
        assert value == best
        _check_assignment(cost, robots, value)
        # secondary objective: least sum among the bottleneck-optimal ones
        total = cost[robots, np.arange(n_anchors)].sum()
        assert total == pytest.approx(_brute_min_sum_under(cost, best))


def test_bottleneck_prefers_small_max_over_small_sum():
    cost = np.array([[0.0, 5.0],
                     [5.0, 9.0]])
    robots, value = bottleneck_assignment(cost)
    # the min-sum assignment (diagonal: sum 9) has max 9; eq. 7 wants max 5
    assert value == 5.0 and robots.tolist() == [1, 0]
    cost = np.array([[0.0, 50.0],
                     [0.0, 9.0],
                     [49.0, 40.0]])
    robots, value = bottleneck_assignment(cost)
    assert value == 9.0 and robots.tolist() == [0, 1]


def test_all_ties_and_rectangular():
    cost = np.full((4, 2), 3.0)
    robots, value = bottleneck_assignment(cost)
    assert value == 3.0
    _check_assignment(cost, robots, value)


def test_infeasible_and_degenerate_inputs():
    with pytest.raises(InfeasibleAssignment):
        bottleneck_assignment(np.array([[1.0, np.inf], [2.0, np.inf]]))
    with pytest.raises(InfeasibleAssignment):       # fewer robots than anchors
        bottleneck_assignment(np.ones((1, 2)))
    with pytest.raises(ValueError):
        bottleneck_assignment(np.array([[np.nan]]))
    with pytest.raises(ValueError):
        bottleneck_assignment(np.ones(3))
    robots, value = bottleneck_assignment(np.zeros((3, 0)))
    assert robots.shape == (0,) and value == -math.inf
    assert issubclass(InfeasibleAssignment, ValueError)


def test_assignment_costs_are_arrival_times():
    def travel(a, b):
        return math.hypot(b[0] - a[0], b[1] - a[1]) / 0.5

    cost = assignment_costs([10.0, 0.0], [(0.0, 0.0), (3.0, 4.0)],
                            [(0.0, 0.0), (6.0, 8.0)], travel)
    assert cost.shape == (2, 2)
    assert cost.tolist() == [[10.0, 30.0], [10.0, 10.0]]
    robots, value = bottleneck_assignment(cost)
    assert value == 10.0 and robots.tolist() == [0, 1]


def test_relay_robots_after_wraps_and_skips():
    ring = ["r1", "r2", "r3", "r4", "r5"]
    assert relay_robots_after("r2", ring, 2) == ["r3", "r4"]
    assert relay_robots_after("r4", ring, 3) == ["r5", "r1", "r2"]
    assert relay_robots_after("r4", ring, 3, exclude={"r1"}) == ["r5", "r2", "r3"]
    assert relay_robots_after("r4", ring, 0) == []
    # never the messenger itself, even when everyone else is taken
    assert relay_robots_after("r1", ring, 4) == ["r2", "r3", "r4", "r5"]
    with pytest.raises(ValueError):
        relay_robots_after("r1", ring, 5)
    with pytest.raises(ValueError):
        relay_robots_after("r3", ring, 3, exclude=("r4", "r5"))
    with pytest.raises(ValueError):
        relay_robots_after("r9", ring, 1)
