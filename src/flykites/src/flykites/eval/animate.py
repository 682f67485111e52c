"""An animated GIF of one mission: the map, the robots coloured by mode, the operator."""

import bisect
from typing import Dict, List, Sequence, Tuple

import numpy as np

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.animation import FuncAnimation, PillowWriter  # noqa: E402

from .plots import map_image  # noqa: E402

MODE_COLOURS: Dict[str, str] = {
    "spread": "tab:blue",
    "messenger": "gold",
    "relay": "tab:orange",
    "task": "tab:green",
    "operator": "magenta",
}
OTHER_MODE = "tab:grey"


def mode_at(history: Sequence[Tuple[float, str]], t: float, default: str = "") -> str:
    """The mode in force at time ``t`` s from a (time, mode) change list sorted by time."""
    if not history:
        return default
    k = bisect.bisect_right([h[0] for h in history], t) - 1
    return history[k][1] if k >= 0 else history[0][1]


def frame_indices(n_samples: int, max_frames: int) -> List[int]:
    """At most ``max_frames`` sample indices spread evenly, first and last included."""
    if n_samples <= 0:
        return []
    if n_samples <= max_frames:
        return list(range(n_samples))
    return sorted(set(np.linspace(0, n_samples - 1, max(2, max_frames)).round().astype(int).tolist()))


def animate(result, path: str, fps: int = 10, max_frames: int = 300, trail_s: float = 30.0) -> str:
    """Write a GIF of ``result`` (a MissionResult) to ``path`` and return it.

    Args:
        fps: frames per second of the GIF.
        max_frames: the trajectory samples are thinned to at most this many frames.
        trail_s: length of the fading trail behind each agent, in simulated seconds.
    """
    trace = result.trace
    truth = result.world.truth
    pos = trace.positions_array()
    times = np.asarray(trace.times_s, dtype=float)
    frames = frame_indices(pos.shape[0], max_frames)
    if not frames:
        raise ValueError("the trace has no positions to animate")
    w, h = truth.size_m
    extent = (truth.origin[0], truth.origin[0] + w, truth.origin[1], truth.origin[1] + h)
    fig, ax = plt.subplots(figsize=(6.4, 6.4 * h / max(w, 1e-9) + 0.6), dpi=80)
    ax.imshow(map_image(truth, result.engine.union_map if result.engine is not None else None),
              origin="lower", extent=extent, interpolation="nearest")
    names = list(trace.names)
    is_op = np.array([n == "operator" for n in names])
    robots_dot = ax.scatter([], [], s=28, edgecolors="k", linewidths=0.4, zorder=4)
    op_dot = ax.scatter([], [], s=110, marker="*", c="magenta", edgecolors="k", zorder=5)
    trails = [ax.plot([], [], "-", lw=0.7, alpha=0.5, color="magenta" if op else "tab:blue")[0]
              for op in is_op]
    for task in result.metrics.get("tasks", []) or []:
        ax.scatter([task["location"][0]], [task["location"][1]], s=70, marker="*", c="red",
                   edgecolors="k", zorder=3)
    label = ax.set_title("")
    ax.set_xlim(extent[0], extent[1])
    ax.set_ylim(extent[2], extent[3])
    ax.set_xticks([])
    ax.set_yticks([])
    for mode, colour in MODE_COLOURS.items():
        ax.scatter([], [], c=colour, s=20, label=mode)
    ax.legend(loc="upper right", fontsize=6)
    fig.tight_layout()

    def draw(k: int):
        t = times[k]
        xy = pos[k]
        colours = [MODE_COLOURS.get(mode_at(trace.modes.get(n, []), t), OTHER_MODE) for n in names]
        robots = ~is_op
        robots_dot.set_offsets(xy[robots] if robots.any() else np.zeros((0, 2)))
        robots_dot.set_facecolor([c for c, r in zip(colours, robots) if r])
        op_dot.set_offsets(xy[is_op] if is_op.any() else np.zeros((0, 2)))
        lo = bisect.bisect_left(trace.times_s, t - trail_s)
        for j, line in enumerate(trails):
            line.set_data(pos[lo:k + 1, j, 0], pos[lo:k + 1, j, 1])
        label.set_text(f"{result.world.name} / {result.metrics.get('method', '')}  t = {t:6.0f} s")
        return [robots_dot, op_dot, label] + trails

    anim = FuncAnimation(fig, draw, frames=frames, blit=False)
    anim.save(path, writer=PillowWriter(fps=fps))
    plt.close(fig)
    return path
