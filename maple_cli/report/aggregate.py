"""Aggregation over seeds: the success table, learning curves, f_comp and task sketches.

Standard deviations are over seeds with ddof=0 (numpy's default), as the paper's table
reads (98.0 +- 2.4 is five seeds of 100, 100, 95, 100, 95).
"""

from __future__ import annotations

from collections import Counter, defaultdict
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from maple_cli.report.compositionality import f_comp
from maple_cli.report.load import Run, finite_number, load_manifest, solved_final_episodes
from maple_cli.report.paper import PAPER_SUCCESS

TASK_ORDER = [
    "Lift", "Door", "PickPlaceCan", "Wipe", "Stack", "NutAssemblyRound", "Cleanup",
    "PegInsertion",
]  # fmt: skip
SKILLS_PREFIX = "skills_"
"""File-name prefix of the skill maps (written by plots, sorted into their section by render)."""

METHOD_NAMES = {
    "atomic": "Atomic",
    "flat": "Flat",
    "open_loop": "Open Loop",
    "dac": "DAC",
    "non_atomic": "MAPLE (Non-Atomic)",
    "no_aff": "MAPLE (No Aff)",
    "no_reach": "MAPLE (No Reach)",
    "no_grasp": "MAPLE (No Grasp)",
    "maple_sketch": "MAPLE (fixed sketch)",
    "maple_demos": "MAPLE + plan demos",
    "maple": "MAPLE",
}
"""The paper's row order, MAPLE last (the ablations of its "Ablation Study" before it)."""


def method_name(baseline: str) -> str:
    return METHOD_NAMES.get(baseline, baseline)


def _order(keys: set[str], known: list[str]) -> list[str]:
    return [k for k in known if k in keys] + sorted(keys - set(known))


@dataclass
class Stat:
    """A value over seeds."""

    values: list[float]
    seeds: list[int]

    @property
    def n(self) -> int:
        return len(self.values)

    @property
    def mean(self) -> float:
        return float(np.mean(self.values))

    @property
    def std(self) -> float:
        return float(np.std(self.values))


@dataclass
class Curve:
    steps: list[float]
    mean: list[float]
    std: list[float]
    n: list[int]
    seeds: int


@dataclass
class Efficiency:
    """Per success level (%): the atomic steps of each seed's first evaluation at or above
    it (seeds that never got there left out), and how many seeds were asked."""

    levels: dict[int, Stat]
    seeds: int


LEVELS = (10, 40, 60, 80)
"""Success levels (%) of the steps-to-level table: how sample-efficient a method is, the
measure of the paper's transfer claim (over 5x) read off the evaluations' success curve."""


@dataclass
class Sketches:
    top: list[tuple[list[str], int]]
    solved: int
    episodes: int


@dataclass
class SkillRow:
    """One solved episode of a final evaluation: its primitives and their atomic steps."""

    seed: int
    sketch: list[str]
    steps: list[int]


def skill_rows(runs: list[Run], col: dict[str, str]) -> dict[tuple[str, str], list[SkillRow]]:
    """Solved final-evaluation episodes per (task, method), from final.json, each cut
    after its solving call where `solved_calls` says (records without call_steps, written
    before it existed, are left out)."""
    out: dict[tuple[str, str], list[SkillRow]] = defaultdict(list)
    for r in sorted(runs, key=lambda r: r.seed):
        for names, steps in solved_final_episodes(r.final) or []:
            if steps is not None:
                out[(col[r.label], r.baseline)].append(SkillRow(r.seed, names, steps))
    return dict(out)


@dataclass
class Report:
    root: Path
    runs: list[Run]
    tasks: list[str] = field(default_factory=list)
    methods: list[str] = field(default_factory=list)
    success: dict[tuple[str, str], Stat] = field(default_factory=dict)
    average: dict[str, tuple[float, int]] = field(default_factory=dict)
    """Per method: mean over tasks of the cell means, and how many tasks it covers."""
    curves: dict[str, dict[str, Curve]] = field(default_factory=dict)
    """Per task and method: the normalised task reward (0-100) over training (the paper's
    curves)."""
    success_curves: dict[str, dict[str, Curve]] = field(default_factory=dict)
    """The same for the evaluations' success rate (%), what the table reports at the end."""
    efficiency: dict[tuple[str, str], Efficiency] = field(default_factory=dict)
    """Per (task, method): atomic steps to each of LEVELS."""
    fcomp: dict[tuple[str, str], Stat] = field(default_factory=dict)
    sketches: dict[tuple[str, str], Sketches] = field(default_factory=dict)
    skills: dict[tuple[str, str], list[SkillRow]] = field(default_factory=dict)
    """Per (task, method): the solved final-evaluation episodes with their calls' atomic
    steps (final.json's call_steps), for the skill maps."""
    health: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    paper: dict[tuple[str, str], tuple[float, float]] = field(default_factory=dict)
    """With `--paper`: the paper's (mean, std) final success per (task, method) we have."""
    paper_average: dict[str, tuple[float, int]] = field(default_factory=dict)
    """With `--paper`: per method, the paper's mean over the tasks of our row."""


def task_labels(runs: list[Run]) -> dict[str, str]:
    """Column label per run label: the robosuite task, or `task (spec name)` where two
    specs share a task."""
    names: dict[str, set[str]] = defaultdict(set)
    for r in runs:
        names[r.task].add(r.name)
    return {r.label: r.task if len(names[r.task]) == 1 else f"{r.task} ({r.name})" for r in runs}


def _task_sort(labels: set[str]) -> list[str]:
    def key(label: str) -> tuple[int, str]:
        base = label.split(" (")[0]
        return (TASK_ORDER.index(base) if base in TASK_ORDER else len(TASK_ORDER), label)

    return sorted(labels, key=key)


def success_table(runs: list[Run], col: dict[str, str]) -> dict[tuple[str, str], Stat]:
    """Final success rate (%) per (task, method) over the seeds that have a final.json."""
    cells: dict[tuple[str, str], Stat] = {}
    for r in sorted(runs, key=lambda r: r.seed):
        if r.final is None:
            continue
        cell = cells.setdefault((col[r.label], r.baseline), Stat([], []))
        cell.values.append(100.0 * float(r.final["success_rate"]))
        cell.seeds.append(r.seed)
    return cells


def learning_curves(
    runs: list[Run], col: dict[str, str], metric: str = "reward_norm", scale: float = 1.0
) -> dict[str, dict[str, Curve]]:
    """An evaluation metric (times `scale`) against atomic steps per task and method, over
    seeds; rows without a finite value of it are left out. Evaluations are matched across
    seeds by epoch (the atomic-step count of an epoch can differ a little between seeds, as
    episodes end at call boundaries)."""
    by: dict[tuple[str, str], list[Run]] = defaultdict(list)
    for r in runs:
        if r.metrics:
            by[(col[r.label], r.baseline)].append(r)
    out: dict[str, dict[str, Curve]] = defaultdict(dict)
    for (task, method), group in by.items():
        points: dict[int, list[tuple[float, float]]] = defaultdict(list)
        for r in group:
            for i, m in enumerate(r.metrics):  # load_run kept rows with finite x
                e, y = m.get("epoch", i), m.get(metric)
                if finite_number(e) and finite_number(y):
                    points[int(e)].append((float(m["atomic_steps"]), scale * float(y)))
        if not points:
            continue
        epochs = sorted(points)
        xs = [float(np.mean([p[0] for p in points[e]])) for e in epochs]
        ys = [[p[1] for p in points[e]] for e in epochs]
        out[task][method] = Curve(
            xs, [float(np.mean(y)) for y in ys], [float(np.std(y)) for y in ys],
            [len(y) for y in ys], len(group),
        )  # fmt: skip
    return dict(out)


def steps_to_levels(
    runs: list[Run], col: dict[str, str], levels: tuple[int, ...] = LEVELS
) -> dict[tuple[str, str], Efficiency]:
    """Per (task, method) over the seeds with evaluations: the atomic steps of each seed's
    first evaluation whose success rate reaches each level (metrics.jsonl's rows, the final
    evaluation's the last of them)."""
    out: dict[tuple[str, str], Efficiency] = {}
    for r in sorted(runs, key=lambda r: r.seed):
        rows = [m for m in r.metrics if finite_number(m.get("success_rate"))]
        if not rows:
            continue
        key = (col[r.label], r.baseline)
        eff = out.setdefault(key, Efficiency({lv: Stat([], []) for lv in levels}, 0))
        eff.seeds += 1
        for lv, stat in eff.levels.items():
            # 1e-9: a rate times 100 can fall a float's width short (0.29 * 100 < 29)
            hit = next((m for m in rows if 100.0 * float(m["success_rate"]) >= lv - 1e-9), None)
            if hit is not None:
                stat.values.append(float(hit["atomic_steps"]))
                stat.seeds.append(r.seed)
    return out


def compositionality(
    runs: list[Run], col: dict[str, str], top: int
) -> tuple[dict[tuple[str, str], Stat], dict[tuple[str, str], Sketches], list[str]]:
    """f_comp per (task, method): computed per seed over its solved final-evaluation
    sketches (each cut after its solving call: Run.solved_eval_sketches), then mean +- std
    over seeds; and the most frequent solved sketches."""
    fc: dict[tuple[str, str], Stat] = {}
    counts: dict[tuple[str, str], Counter] = defaultdict(Counter)
    totals: dict[tuple[str, str], list[int]] = defaultdict(lambda: [0, 0])
    notes = []
    for r in sorted(runs, key=lambda r: r.seed):
        if r.final is None:
            continue
        key = (col[r.label], r.baseline)
        solved, source = r.solved_eval_sketches()
        if source.startswith("mcap"):
            notes.append(f"{r.label}: final.json lacks sketches or solved_calls; used the "
                         f"logged {source}")  # fmt: skip
        elif source.endswith("(whole episodes)"):
            notes.append(f"{r.label}: final.json predates solved_calls and no logs are "
                         "kept: whole episodes, not cut after the solving call")  # fmt: skip
        counts[key].update(tuple(s) for s in solved)
        totals[key][0] += len(solved)
        successes = r.final.get("successes")
        totals[key][1] += len(successes) if isinstance(successes, list) else len(solved)
        score = f_comp(solved)
        if score is not None:
            cell = fc.setdefault(key, Stat([], []))
            cell.values.append(score)
            cell.seeds.append(r.seed)
    sk = {
        k: Sketches([(list(s), n) for s, n in c.most_common(top)], *totals[k])
        for k, c in counts.items()
    }
    return fc, sk, notes


def health(runs: list[Run], root: Path, col: dict[str, str]) -> list[str]:
    """Runs running, killed or failed, damaged logs, missing seeds (against the sweep
    manifest when there is one, else against the seeds other methods of the task have),
    and seeds recorded twice."""
    lines = [f"{r.label}: {issue}" for r in runs for issue in r.issues]
    manifest, err = load_manifest(root)
    if err:
        lines.append(err)
    if manifest is not None:
        finished = {(r.name, r.baseline, str(r.seed)) for r in runs if r.final is not None}
        for job in manifest["grid"]:
            if not isinstance(job, dict):
                continue
            state = job.get("state", "?")
            if tuple(str(job.get(k)) for k in ("name", "baseline", "seed")) in finished:
                continue
            what = f"{job.get('name', '?')}/{job.get('baseline', '?')} seed {job.get('seed', '?')}"
            why = f"{state}" + (f": {job['error']}" if job.get("error") else "")
            if state == "done":
                why = "done in sweep.json, but its run folder has no final.json"
            lines.append(f"missing: {what} ({why})")
    else:
        seeds: dict[str, set[int]] = defaultdict(set)
        per: dict[tuple[str, str], set[int]] = defaultdict(set)
        for r in runs:
            seeds[col[r.label]].add(r.seed)
            per[(col[r.label], r.baseline)].add(r.seed)
        for (task, method), got in sorted(per.items()):
            lack = sorted(seeds[task] - got)
            if lack:
                lines.append(
                    f"{task}/{method}: no run folder for seed(s) {', '.join(map(str, lack))} "
                    "(other methods of this task have them)"
                )
    return lines + _repeated_seeds(runs, root, col)


def _repeated_seeds(runs: list[Run], root: Path, col: dict[str, str]) -> list[str]:
    """One line per (task, method, seed) with more than one final.json under the folder
    (copied records, a run kept twice): the table would count each as a seed."""
    same: dict[tuple[str, str, int], list[str]] = defaultdict(list)
    for r in runs:
        if r.final is not None:
            where = r.path.relative_to(root) if r.path.is_relative_to(root) else r.path
            same[(col[r.label], r.baseline, r.seed)].append(str(where))
    return [
        f"{task}/{method} seed {seed}: {len(paths)} finished runs ({', '.join(sorted(paths))}), "
        "each counted as a seed in the table; report a folder that holds one of them"
        for (task, method, seed), paths in sorted(same.items())
        if len(paths) > 1
    ]


def build_report(
    runs: list[Run], root: Path, warnings: list[str], top: int = 3, paper: bool = False
) -> Report:
    """Everything the report prints, from loaded runs (`paper`: the paper's success rates
    beside ours, for the methods and tasks it reports)."""
    col = task_labels(runs)
    rep = Report(Path(root), runs, warnings=list(warnings))
    rep.tasks = _task_sort({col[r.label] for r in runs})
    rep.methods = _order({r.baseline for r in runs}, list(METHOD_NAMES))
    rep.success = success_table(runs, col)
    for m in rep.methods:
        means = [rep.success[(t, m)].mean for t in rep.tasks if (t, m) in rep.success]
        if means:
            rep.average[m] = (float(np.mean(means)), len(means))
    if paper:
        _add_paper(rep)
    rep.curves = learning_curves(runs, col)
    rep.success_curves = learning_curves(runs, col, "success_rate", 100.0)
    rep.efficiency = steps_to_levels(runs, col)
    rep.fcomp, rep.sketches, notes = compositionality(runs, col, top)
    rep.skills = skill_rows(runs, col)
    rep.warnings += notes
    rep.health = health(runs, Path(root), col)
    return rep


def _add_paper(rep: Report) -> None:
    """The paper's cells for our (task, method) columns and rows; its average over the
    tasks our row covers, so the two averages compare."""
    for m in rep.methods:
        row = PAPER_SUCCESS.get(m, {})
        cells = {t: row[t] for t in rep.tasks if t in row}
        rep.paper.update({(t, m): v for t, v in cells.items()})
        ours = [cells[t][0] for t in cells if (t, m) in rep.success]
        if ours:
            rep.paper_average[m] = (float(np.mean(ours)), len(ours))
