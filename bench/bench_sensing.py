"""Time the range sensor and the line-of-sight routines on the cave map.

Run by hand: ``.venv/bin/python bench/bench_sensing.py [--scans 200] [--repeat 5]``.
Needs ``../shared/maps/cave_fingers.png`` (0.1 m/pixel, free iff grey >= 250,
row 0 = bottom of the image).  Prints milliseconds per call, wall and CPU
time, best of the repeats (to damp noise from other processes).
"""

import argparse
import sys
import time
from pathlib import Path

import numpy as np
from PIL import Image

from flykites.comm import LineOfSightModel, line_of_sight_many
from flykites.grid import FREE, OCCUPIED, Grid
from flykites.sensing import RangeSensor, ray_trie

MAP = Path(__file__).resolve().parents[1].parent / "shared" / "maps" / "cave_fingers.png"


def load_cave(path: Path) -> Grid:
    """The cave bitmap as a ground-truth grid at 0.1 m/cell."""
    grey = np.asarray(Image.open(path).convert("L"))
    data = np.where(grey[::-1] >= 250, FREE, OCCUPIED).astype(np.int8)
    return Grid(data, 0.1, (0.0, 0.0))


def best_ms(fn, calls: int, repeat: int) -> str:
    """Mean milliseconds per call of ``fn(i)`` over ``calls`` calls, best of ``repeat`` runs:
    wall time and this process's CPU time (the latter ignores other processes' load)."""
    wall = cpu = float("inf")
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        for i in range(calls):
            fn(i)
        wall = min(wall, (time.perf_counter() - t0) / calls * 1e3)
        cpu = min(cpu, (time.process_time() - c0) / calls * 1e3)
    return f"{wall:.3f} ms/call wall, {cpu:.3f} ms/call CPU"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--scans", type=int, default=200)
    parser.add_argument("--pairs", type=int, default=50)
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    if not MAP.exists():
        print(f"map not found: {MAP}", file=sys.stderr)
        return 2
    truth = load_cave(MAP)
    rng = np.random.default_rng(args.seed)
    free_cells = np.argwhere(truth.data == FREE)
    print(f"map {truth.shape[0]}x{truth.shape[1]} cells, {len(free_cells)} free")

    t0 = time.perf_counter()
    ray_trie.cache_clear()
    sensor = RangeSensor(truth, 10.0)
    print(f"RangeSensor init (ray trie, {len(sensor.offsets)} nodes): "
          f"{(time.perf_counter() - t0) * 1e3:.0f} ms")
    spots = truth.centers_of(free_cells[rng.integers(0, len(free_cells), args.scans)])
    seen = [int(np.count_nonzero(sensor.scan(tuple(p)).data != -1)) for p in spots]
    print(f"scan, 10 m at 0.1 m, {args.scans} random free spots: "
          f"{best_ms(lambda i: sensor.scan(tuple(spots[i])), args.scans, args.repeat)} "
          f"(mean {np.mean(seen):.0f} cells observed)")

    # pairs of free cells up to 5 m apart, as the fleet's radio sees them
    occupied = truth.data != FREE
    a = free_cells[rng.integers(0, len(free_cells), args.pairs)]
    angle = rng.uniform(0, 2 * np.pi, args.pairs)
    length = rng.uniform(0, 50, args.pairs)
    b = a + np.stack([length * np.sin(angle), length * np.cos(angle)], axis=1).round().astype(int)
    b = np.clip(b, 0, np.array(truth.shape) - 1)
    print(f"line_of_sight_many, {args.pairs} pairs <= 5 m: "
          f"{best_ms(lambda i: line_of_sight_many(occupied, a, b), 2000, args.repeat)}")
    model = LineOfSightModel(truth, 5.0)
    a_xy, b_xy = truth.centers_of(a), truth.centers_of(b)
    print(f"LineOfSightModel.linked_many, {args.pairs} pairs: "
          f"{best_ms(lambda i: model.linked_many(a_xy, b_xy), 2000, args.repeat)}")
    names = {f"robot_{k}": tuple(a_xy[k]) for k in range(9)}
    print(f"LineOfSightModel.linked_pairs, 9 agents (36 pairs): "
          f"{best_ms(lambda i: model.linked_pairs(names), 2000, args.repeat)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
