"""Mode transitions (III-C): ring repair, eq. 8 and re-insertion of relay robots."""

import math
import random

import pytest

from flykites.relay.transitions import (PlannedEvent, SpreadEvent, insert_after, new_links,
                                        reinsertion_plan, relay_to_spread_ok, repair_ring,
                                        ring_from_events, ring_links, ring_neighbours)

SPEED = 0.5


def travel(a, b):
    return math.hypot(b[0] - a[0], b[1] - a[1]) / SPEED


def straight(a, b):
    return [a, b]


def assert_one_cycle(ring, members):
    """Every robot has exactly one predecessor and one successor; one cycle holds all."""
    links = ring_links(ring)
    preds = [p for p, _ in links]
    succs = [s for _, s in links]
    assert sorted(preds) == sorted(members) and sorted(succs) == sorted(members)
    succ_of = dict(links)
    seen, cur = [], ring[0]
    for _ in range(len(ring)):
        seen.append(cur)
        cur = succ_of[cur]
    assert cur == ring[0] and sorted(seen) == sorted(members)


def _is_cyclic_subsequence(sub, ring):
    if not sub:
        return True
    k = ring.index(sub[0])
    rotated = ring[k:] + ring[:k]
    it = iter(rotated)
    return all(name in it for name in sub)


def test_ring_neighbours():
    ring = ["a", "b", "c", "d"]
    assert ring_neighbours(ring, "a") == ("d", "b")
    assert ring_neighbours(ring, "d") == ("c", "a")
    assert ring_neighbours(["a"], "a") == ("a", "a")
    with pytest.raises(ValueError):
        ring_neighbours(ring, "z")


def test_repair_ring_keeps_cyclic_order():
    rng = random.Random(3)
    for _ in range(200):
        n = rng.randint(2, 9)
        ring = [f"r{k}" for k in range(n)]
        rng.shuffle(ring)
        leaving = set(rng.sample(ring, rng.randint(0, n - 1)))
        kept = repair_ring(ring, leaving)
        assert set(kept) == set(ring) - leaving
        assert _is_cyclic_subsequence(kept, ring)
        assert_one_cycle(kept, set(kept))
    with pytest.raises(ValueError):
        repair_ring(["a", "b", "a"], ())


def test_repair_relinks_last_spread_robot_to_first():
    # ring j1 i1 i2 j2 j3: relays i1, i2 leave; j3 -> j1 stays, j1 -> j2 is new
    ring = ["j1", "i1", "i2", "j2", "j3"]
    kept = repair_ring(ring, {"i1", "i2"})
    assert kept == ["j1", "j2", "j3"]
    assert new_links(ring, kept) == [("j1", "j2")]


def test_eq8_true_and_false():
    anchors = [(0.0, 0.0), (10.0, 0.0)]
    events = [(100.0, (0.0, 5.0)), (60.0, (10.0, 5.0))]
    # worst travel: (0,0)->(10,5) = 11.18 m / 0.5 = 22.36 s; latest meeting at 100 s
    assert relay_to_spread_ok(50.0, 20.0, anchors, events, travel)
    assert not relay_to_spread_ok(50.0, 30.0, anchors, events, travel)
    as_events = [SpreadEvent(t, p, "a", "b") for t, p in events]
    assert relay_to_spread_ok(50.0, 20.0, anchors, as_events, travel)
    assert not relay_to_spread_ok(0.0, 0.0, anchors, [], travel)
    assert relay_to_spread_ok(10.0, 5.0, [], events, travel)
    assert not relay_to_spread_ok(0.0, 0.0, anchors, events, lambda a, b: math.inf)


def _scenario():
    # spread ring a -> b -> c; relays r1, r2, r3 near the segment (0,0)-(20,0)
    events = [SpreadEvent(100.0, (0.0, 0.0), "c", "a"),   # c_{j*}: c meets a
              SpreadEvent(220.0, (20.0, 0.0), "a", "b"),  # c_{j*+1}: a meets b
              SpreadEvent(300.0, (30.0, 10.0), "b", "c")]
    relays = {"r1": (5.0, 3.0), "r2": (15.0, 1.0), "r3": (10.0, -5.0)}
    return events, relays


def test_reinsertion_orders_by_arrival_and_keeps_one_ring():
    events, relays = _scenario()
    plan = reinsertion_plan(10.0, 20.0, relays, events, travel, straight, ring=["a", "b", "c"])
    assert plan.feasible, plan.reason
    assert plan.j_star == "a" and plan.j_next == "b"
    assert plan.trigger == events[0] and plan.replaced == events[1]
    # arrival t^_i = t_r + t_w + T_Nav(p_i, p^_i): r2 (1 m), r1 (3 m), r3 (5 m)
    assert plan.order == ["r2", "r1", "r3"]
    assert plan.arrival["r2"] == pytest.approx(30.0 + 1.0 / SPEED, abs=0.05)  # nearest vertex
    assert plan.meeting_points["r1"] == pytest.approx((5.0, 0.0), abs=0.2)
    assert [plan.arrival[i] for i in plan.order] == sorted(plan.arrival.values())
    assert plan.new_ring == ["a", "r2", "r1", "r3", "b", "c"]
    assert_one_cycle(plan.new_ring, {"a", "b", "c", "r1", "r2", "r3"})
    # the events follow the new ring from j* to j*+1 and are attendable by both sides
    pairs = [(e.pred, e.succ) for e in plan.events]
    assert pairs == [("a", "r2"), ("r2", "r1"), ("r1", "r3"), ("r3", "b")]
    assert set(pairs) <= set(ring_links(plan.new_ring))
    first = plan.events[0]
    assert first.time_s >= plan.arrival["r2"]
    assert first.time_s >= 100.0 + travel((0.0, 0.0), first.point) - 1e-9
    for prev, cur in zip(plan.events[:-2], plan.events[1:-1]):
        assert cur.time_s >= plan.arrival[cur.succ] - 1e-9
        assert cur.time_s >= prev.time_s + travel(prev.point, cur.point) - 1e-9
    last = plan.events[-1]
    assert isinstance(last, PlannedEvent)
    assert (last.time_s, last.point) == (220.0, (20.0, 0.0))
    assert plan.events[-2].time_s + travel(plan.events[-2].point, last.point) <= 220.0


def test_reinsertion_rebuilds_the_ring_from_the_meetings():
    events, relays = _scenario()
    assert ring_from_events(events) == ["a", "b", "c"]
    plan = reinsertion_plan(10.0, 20.0, relays, events, travel, straight)
    assert plan.feasible and plan.new_ring == ["a", "r2", "r1", "r3", "b", "c"]


def test_reinsertion_skips_meetings_too_early_for_eq8():
    events, relays = _scenario()
    # the relays are released at 80 s: c meets a at 100 s is too early for r3 (> 20 s away)
    plan = reinsertion_plan(60.0, 20.0, relays, events, travel, straight, ring=["a", "b", "c"])
    assert plan.trigger == events[1]            # a meets b at 220 s
    assert plan.j_star == "b" and plan.j_next == "c"
    assert plan.replaced == events[2]
    assert plan.feasible, plan.reason
    assert plan.new_ring[:2] == ["a", "b"] and plan.new_ring[-1] == "c"
    assert_one_cycle(plan.new_ring, {"a", "b", "c", "r1", "r2", "r3"})


def test_reinsertion_infeasible_cases():
    events, relays = _scenario()
    late = reinsertion_plan(1000.0, 0.0, relays, events, travel, straight, ring=["a", "b", "c"])
    assert not late.feasible and late.order == []
    assert late.new_ring == ["a", "b", "c"]
    # handover too tight: c_{j*+1} only 5 s after c_{j*}
    tight = [SpreadEvent(100.0, (0.0, 0.0), "c", "a"), SpreadEvent(105.0, (20.0, 0.0), "a", "b")]
    plan = reinsertion_plan(10.0, 20.0, relays, tight, travel, straight, ring=["a", "b", "c"])
    assert not plan.feasible and "after its planned time" in plan.reason
    assert plan.order == ["r2", "r1", "r3"]   # the plan is still described
    none = reinsertion_plan(0.0, 0.0, relays, [], travel, straight, ring=["a", "b", "c"])
    assert not none.feasible
    trivial = reinsertion_plan(0.0, 0.0, {}, events, travel, straight, ring=["a", "b", "c"])
    assert trivial.feasible and trivial.new_ring == ["a", "b", "c"] and trivial.events == []


def test_insert_after_and_ring_from_events_errors():
    assert insert_after(["a", "b"], "b", ["x", "y"]) == ["a", "b", "x", "y"]
    with pytest.raises(ValueError):
        insert_after(["a", "b"], "a", ["b"])
    with pytest.raises(ValueError):   # two cycles
        ring_from_events([SpreadEvent(1.0, (0, 0), "a", "b"), SpreadEvent(1.0, (0, 0), "b", "a"),
                          SpreadEvent(1.0, (0, 0), "c", "d"), SpreadEvent(1.0, (0, 0), "d", "c")])
    with pytest.raises(ValueError):   # open chain
        ring_from_events([SpreadEvent(1.0, (0, 0), "a", "b")])
