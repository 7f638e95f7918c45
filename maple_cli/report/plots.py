"""Learning-curve figures: one PNG per task, normalised task reward against atomic steps,
mean over seeds with a +-std band, one line per method (matplotlib, Agg backend)."""

from __future__ import annotations

import re
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from maple_cli.report.aggregate import Curve, method_name  # noqa: E402

COLORS = {
    "maple": "tab:red", "non_atomic": "tab:purple", "open_loop": "tab:green",
    "flat": "tab:orange", "atomic": "tab:blue",
}  # fmt: skip


def file_stem(task: str) -> str:
    return "curves_" + re.sub(r"[^A-Za-z0-9_.-]+", "_", task).strip("_")


def plot_task(task: str, curves: dict[str, Curve], methods: list[str], path: Path) -> Path:
    """Write the figure of one task to `path`."""
    fig, ax = plt.subplots(figsize=(5.0, 3.6), dpi=120)
    for m in [m for m in methods if m in curves]:
        c = curves[m]
        x, y, s = np.array(c.steps), np.array(c.mean), np.array(c.std)
        color = COLORS.get(m)
        label = f"{method_name(m)} ({c.seeds} seed{'s' if c.seeds != 1 else ''})"
        ax.plot(x, y, color=color, label=label, lw=1.8, marker="o" if len(x) < 4 else None)
        ax.fill_between(x, np.clip(y - s, 0, 100), np.clip(y + s, 0, 100), color=color,
                        alpha=0.2, lw=0)  # fmt: skip
    ax.set_title(task)
    ax.set_xlabel("atomic steps")
    ax.set_ylabel("task reward (normalised, 0-100)")
    ax.set_ylim(0, 100)
    ax.grid(alpha=0.3)
    ax.ticklabel_format(axis="x", style="sci", scilimits=(0, 3))
    ax.legend(fontsize=8, loc="best")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


def plot_all(curves: dict[str, dict[str, Curve]], tasks: list[str], methods: list[str],
             out: Path) -> list[Path]:  # fmt: skip
    """One PNG per task that has curves; returns the files written."""
    out.mkdir(parents=True, exist_ok=True)
    return [
        plot_task(t, curves[t], methods, out / f"{file_stem(t)}.png") for t in tasks if t in curves
    ]
