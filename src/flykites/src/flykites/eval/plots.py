"""Pictures of one mission: the map with trajectories and events, coverage over time."""

from typing import Dict, List, Optional

import numpy as np

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def _extent(truth):
    w, h = truth.size_m
    return (truth.origin[0], truth.origin[0] + w, truth.origin[1], truth.origin[1] + h)


def map_image(truth, explored: Optional[np.ndarray]) -> np.ndarray:
    """RGB image (H, W, 3) of the ground truth (walls black, unexplored free
    light grey) with the explored free area in white."""
    img = np.full(truth.data.shape + (3,), 0.85)
    img[truth.data == 100] = (0.1, 0.1, 0.1)
    if explored is not None:
        img[(explored == 0) & (truth.data == 0)] = (1.0, 1.0, 1.0)
    return img


def plot_map(path: str, result, title: str = "") -> None:
    """``map.png``: truth, explored map, trajectories, meetings, returns, tasks and chains."""
    truth = result.world.truth
    trace = result.trace
    fig, ax = plt.subplots(figsize=(9, 8), dpi=110)
    ax.imshow(map_image(truth, result.engine.union_map), origin="lower", extent=_extent(truth),
              interpolation="nearest")
    pos = trace.positions_array()
    cmap = plt.get_cmap("tab10")
    for k, name in enumerate(trace.names):
        if pos.shape[0] == 0:
            break
        style = dict(lw=0.9, alpha=0.85)
        if name == "operator":
            ax.plot(pos[:, k, 0], pos[:, k, 1], color="magenta", lw=2.0, label="operator")
        else:
            ax.plot(pos[:, k, 0], pos[:, k, 1], color=cmap(k % 10), label=name, **style)
    meet = [ev for ev in trace.events if ev.kind == "meeting"]
    if meet:
        pts = np.array([ev.get("point") for ev in meet], dtype=float)
        ax.scatter(pts[:, 0], pts[:, 1], s=14, c="tab:blue", marker="o", zorder=3, label="meetings")
    rets = [ev for ev in trace.events if ev.kind == "return"]
    if rets:
        pts = np.array([ev.get("point") for ev in rets], dtype=float)
        ax.scatter(pts[:, 0], pts[:, 1], s=30, c="gold", edgecolors="k", marker="s", zorder=3,
                   label="returns")
    for ev in trace.events:
        if ev.kind == "task_assigned" and ev.get("anchors"):
            anchors = np.array(ev.get("anchors"), dtype=float)
            ax.plot(anchors[:, 0], anchors[:, 1], "-o", color="purple", ms=4, lw=1.2, zorder=4)
    for task in result.metrics.get("tasks", []):
        x, y = task["location"]
        done = task["completed_s"] is not None
        ax.scatter([x], [y], s=90, marker="*", c="limegreen" if done else "red", edgecolors="k", zorder=5)
        ax.annotate(f"T{task['id']}", (x, y), xytext=(4, 4), textcoords="offset points", fontsize=8)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(title or f"{result.world.name}: {result.metrics['method']}")
    ax.legend(loc="upper right", fontsize=6, ncol=2)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def plot_coverage(path: str, series: Dict[str, Dict[str, List[float]]], title: str = "") -> None:
    """``coverage.png``: explored share against time.

    ``series`` maps a label to ``{"t": [...], "fleet": [...], "operator": [...]}``
    (fleet may be absent); one colour per label, fleet dashed, operator solid.
    """
    fig, ax = plt.subplots(figsize=(7, 4), dpi=110)
    cmap = plt.get_cmap("tab10")
    for k, (label, s) in enumerate(series.items()):
        t = np.asarray(s["t"])
        if "fleet" in s:
            ax.plot(t, 100 * np.asarray(s["fleet"]), "--", color=cmap(k), lw=1, label=f"{label} fleet")
        ax.plot(t, 100 * np.asarray(s["operator"]), "-", color=cmap(k), lw=1.6, label=f"{label} operator")
    ax.axhline(99, color="grey", lw=0.6, ls=":")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("reachable free area known [%]")
    ax.set_ylim(0, 101)
    ax.set_title(title)
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def coverage_series(trace) -> Dict[str, List[float]]:
    return {"t": list(trace.coverage_t), "fleet": list(trace.fleet_cov), "operator": list(trace.operator_cov)}
