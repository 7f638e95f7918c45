"""Figures (matplotlib, Agg backend): learning curves, one PNG per task (two panels against
atomic steps: the normalised task reward, the paper's curve, and the evaluations' success
rate, the table's measure; mean over seeds with a +-std band, one line per method), and
skill maps, one PNG per task and method (the paper's task-sketch figure: one row per solved
final-evaluation episode, each call a segment coloured by primitive, as wide as its atomic
steps)."""

from __future__ import annotations

import re
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from maple_cli.report.aggregate import (  # noqa: E402
    SKILLS_PREFIX,
    Curve,
    SkillRow,
    method_name,
)

COLORS = {
    "maple": "tab:red", "non_atomic": "tab:purple", "open_loop": "tab:green",
    "flat": "tab:orange", "atomic": "tab:blue",
}  # fmt: skip


PRIMITIVE_COLORS = {
    "atomic": "#9e9e9e", "reach": "tab:blue", "grasp": "tab:red", "push": "tab:green",
    "release": "tab:orange", "reach_osc": "tab:purple",
}  # fmt: skip
"""The shipped primitives' colours; other primitives take the tab10 colours left over."""


def file_stem(task: str, prefix: str = "curves_") -> str:
    return prefix + re.sub(r"[^A-Za-z0-9_.-]+", "_", task).strip("_")


def primitive_colors(names: list[str]) -> dict[str, str]:
    taken = {matplotlib.colors.to_rgb(c) for c in PRIMITIVE_COLORS.values()}
    spare = [c for c in plt.get_cmap("tab10").colors if matplotlib.colors.to_rgb(c) not in taken]
    out, i = {}, 0
    for n in names:
        if n in PRIMITIVE_COLORS:
            out[n] = PRIMITIVE_COLORS[n]
        else:
            out[n] = spare[i % len(spare)]
            i += 1
    return out


def plot_skill_map(task: str, method: str, rows: list[SkillRow], path: Path) -> Path:
    """One row per solved episode (seed in the label), calls as coloured segments."""
    names = sorted({n for r in rows for n in r.sketch}, key=lambda n: (n != "atomic", n))
    colors = primitive_colors(names)
    height = max(1.6, 0.28 * len(rows) + 1.2)
    fig, ax = plt.subplots(figsize=(7.2, height), dpi=120)
    for y, r in enumerate(rows):  # one bar call per episode: its calls side by side
        left = np.concatenate(([0], np.cumsum(r.steps)[:-1]))
        ax.barh(y, r.steps, left=left, height=0.8, color=[colors[n] for n in r.sketch],
                edgecolor="white", linewidth=0.4)  # fmt: skip
    ax.set_yticks(range(len(rows)), [f"seed {r.seed}" for r in rows], fontsize=6)
    ax.invert_yaxis()
    ax.set_xlabel("atomic steps")
    ax.set_title(f"{task}: {method_name(method)}, solved final-evaluation episodes", fontsize=9)
    handles = [plt.Rectangle((0, 0), 1, 1, color=colors[n]) for n in names]
    ax.legend(handles, names, fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


def plot_skill_maps(skills: dict[tuple[str, str], list[SkillRow]], out: Path) -> list[Path]:
    """One PNG per (task, method) with solved episodes; returns the files written."""
    out.mkdir(parents=True, exist_ok=True)
    return [
        plot_skill_map(t, m, rows, out / f"{file_stem(f'{t}_{m}', SKILLS_PREFIX)}.png")
        for (t, m), rows in sorted(skills.items())
        if rows
    ]


def _plot_panel(ax, curves: dict[str, Curve], methods: list[str], ylabel: str) -> None:
    """One panel: a line per method (in `methods` order) with its +-std band, on 0-100."""
    for m in [m for m in methods if m in curves]:
        c = curves[m]
        x, y, s = np.array(c.steps), np.array(c.mean), np.array(c.std)
        color = COLORS.get(m)
        label = f"{method_name(m)} ({c.seeds} seed{'s' if c.seeds != 1 else ''})"
        ax.plot(x, y, color=color, label=label, lw=1.8, marker="o" if len(x) < 4 else None)
        ax.fill_between(x, np.clip(y - s, 0, 100), np.clip(y + s, 0, 100), color=color,
                        alpha=0.2, lw=0)  # fmt: skip
    ax.set_xlabel("atomic steps")
    ax.set_ylabel(ylabel)
    ax.set_ylim(0, 100)
    ax.grid(alpha=0.3)
    ax.ticklabel_format(axis="x", style="sci", scilimits=(0, 3))


def plot_task(
    task: str, rewards: dict[str, Curve], success: dict[str, Curve], methods: list[str], path: Path
) -> Path:
    """Write the figure of one task to `path`: task reward (left), success (right)."""
    fig, (left, right) = plt.subplots(1, 2, figsize=(9.0, 3.6), dpi=120)
    _plot_panel(left, rewards, methods, "task reward (normalised, 0-100)")
    _plot_panel(right, success, methods, "evaluation success (%)")
    fig.suptitle(task)
    left.legend(fontsize=8, loc="best")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


def plot_all(
    curves: dict[str, dict[str, Curve]],
    success: dict[str, dict[str, Curve]],
    tasks: list[str],
    methods: list[str],
    out: Path,
) -> list[Path]:
    """One PNG per task that has curves; returns the files written."""
    out.mkdir(parents=True, exist_ok=True)
    return [
        plot_task(t, curves[t], success.get(t, {}), methods, out / f"{file_stem(t)}.png")
        for t in tasks
        if t in curves
    ]
