"""Timings of navigation and frontier detection on the cave map (run by hand).

    .venv/bin/python bench/bench_nav.py [--repeat N] [--stride S]

Loads ``../shared/maps/cave_fingers.png`` (free iff grey >= 250, 0.1 m/pixel,
flipped so the image bottom is row 0) and times, on the fully known map and on
a half-known variant (the free cells within half the largest geodesic distance
from the bottom-left start, plus the walls next to them) and that variant with
unseen "shadow" discs punched in (many small frontiers):
NavGraph build (stride 3), one single-source field, a 15-point distance
matrix, and find_frontiers.  Prints the median and the worst of N runs in ms.
"""

import argparse
import sys
import time
from pathlib import Path
from typing import Callable, List, Tuple

import numpy as np
from scipy import ndimage

from flykites.frontier import find_frontiers
from flykites.nav import NavGraph, traversable

RES = 0.1
ORIGIN = (0.0, 0.0)
RADIUS_M = 0.15
MAP = Path(__file__).resolve().parents[1].parent / "shared" / "maps" / "cave_fingers.png"


def load_cave(path: Path) -> np.ndarray:
    """Ground truth as a fully known int8 map (0 free, 100 occupied), row 0 at the bottom."""
    from PIL import Image
    grey = np.asarray(Image.open(path).convert("L"))
    free = np.flipud(grey >= 250)
    return np.where(free, 0, 100).astype(np.int8)


def half_known(truth: np.ndarray) -> Tuple[np.ndarray, Tuple[float, float]]:
    """The truth seen up to half the largest geodesic distance from the bottom-left start."""
    nav = NavGraph(truth, RES, ORIGIN, RADIUS_M, stride=1)
    start = nav.node_points[np.argmin(nav.node_points.sum(axis=1))]
    field = nav.field(tuple(start))
    assert field is not None
    dist = np.full(truth.shape, np.inf)
    dist[nav.node_cells[:, 0], nav.node_cells[:, 1]] = field.distances
    reach = dist[np.isfinite(dist)]
    seen = dist <= 0.5 * reach.max()
    seen = ndimage.binary_dilation(seen, iterations=3)  # the robot sees a bit around itself
    known_free = seen & (truth == 0)
    walls = ndimage.binary_dilation(known_free, structure=np.ones((3, 3), bool)) & (truth == 100)
    out = np.full(truth.shape, -1, dtype=np.int8)
    out[known_free] = 0
    out[walls] = 100
    return out, (float(start[0]), float(start[1]))


def with_shadows(known: np.ndarray, count: int, seed: int) -> np.ndarray:
    """``known`` with ``count`` unseen discs (radius 2-6 cells) punched into its free space,
    like sensor shadows behind rocks: many small, ragged frontiers."""
    rng = np.random.default_rng(seed)
    out = known.copy()
    free_r, free_c = np.nonzero(known == 0)
    pick = rng.choice(free_r.size, size=count, replace=False)
    rr, cc = np.mgrid[-6:7, -6:7]
    for i, radius in zip(pick, rng.integers(2, 7, size=count)):
        disc = rr ** 2 + cc ** 2 <= radius ** 2
        r = np.clip(free_r[i] + rr[disc], 0, known.shape[0] - 1)
        c = np.clip(free_c[i] + cc[disc], 0, known.shape[1] - 1)
        out[r, c] = -1
    return out


def timed(fn: Callable[[], object], repeat: int) -> Tuple[str, object]:
    """("min / median / max ms", last result) of ``repeat`` calls after one warm-up."""
    result = fn()
    times: List[float] = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        result = fn()
        times.append((time.perf_counter() - t0) * 1e3)
    return (f"{np.min(times):6.2f} / {np.median(times):6.2f} / {np.max(times):6.2f} ms",
            result)


def bench(name: str, data: np.ndarray, repeat: int, rng: np.random.Generator,
          stride: int = 3) -> None:
    print(f"--- {name} (times: min / median / max of the runs)\n"
          f"    map: {data.shape[0]}x{data.shape[1]} cells, "
          f"{int((data == 0).sum())} free, {int((data == -1).sum())} unknown")
    ms, _ = timed(lambda: traversable(data, RADIUS_M / RES), repeat)
    print(f"traversable (r = 1.5 cells): {ms}")
    ms, nav = timed(lambda: NavGraph(data, RES, ORIGIN, RADIUS_M, stride=stride), repeat)
    print(f"NavGraph build (stride {stride}): {ms}  "
          f"[{nav.n_nodes} nodes, {nav.graph.nnz} arcs]")
    pts = nav.node_points[rng.choice(nav.n_nodes, size=64, replace=False)]
    # single-source field on a fresh graph each time (the cache would make it free)
    sources = [tuple(p) for p in pts[:repeat + 1]]

    def one_field() -> object:
        nav._cache.clear()
        return nav.field(sources[0])
    ms, _ = timed(one_field, repeat)
    print(f"field (1 source, no cache):  {ms}")
    ms, f = timed(lambda: nav.field(sources[0]), repeat)
    print(f"field (cached):              {ms}")
    goals = pts[16:31]
    ms, _ = timed(lambda: f.distances_to(goals), repeat)
    print(f"distances_to 15 goals:       {ms}")
    ms, _ = timed(lambda: f.path_to(tuple(goals[0])), repeat)
    print(f"path_to:                     {ms}")
    matrix_pts = [tuple(p) for p in pts[32:47]]

    def matrix() -> object:
        nav._cache.clear()
        return nav.distance_matrix(matrix_pts)
    ms, d = timed(matrix, repeat)
    print(f"distance_matrix 15 points:   {ms}  "
          f"[{int(np.isfinite(d).sum())}/225 finite]")
    ms, fr = timed(lambda: find_frontiers(data, nav, RES, ORIGIN), repeat)
    print(f"find_frontiers (tree built): {ms}  "
          f"[{len(fr)} frontiers]")

    def frontiers_fresh_tree() -> object:
        nav._tree = None
        return find_frontiers(data, nav, RES, ORIGIN)
    ms, _ = timed(frontiers_fresh_tree, repeat)
    print(f"find_frontiers (+KD-tree):   {ms}")


def main(argv: List[str]) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=20)
    parser.add_argument("--stride", type=int, default=3, help="lattice spacing in cells")
    args = parser.parse_args(argv)
    if not MAP.exists():
        print(f"skipped: {MAP} not found")
        return 0
    truth = load_cave(MAP)
    bench("cave, fully known", truth, args.repeat, np.random.default_rng(0), args.stride)
    half, _ = half_known(truth)
    bench("cave, half known", half, args.repeat, np.random.default_rng(0), args.stride)
    bench("cave, half known with 300 shadows", with_shadows(half, 300, seed=1), args.repeat,
          np.random.default_rng(0), args.stride)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
