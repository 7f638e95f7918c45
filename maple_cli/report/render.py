"""The report's outputs: Rich tables for the terminal, Markdown to paste into a paper,
CSV and JSON for other tools."""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path
from typing import Any

from rich.console import Console
from rich.table import Table

from maple_cli.report.aggregate import LEVELS, SKILLS_PREFIX, Report, Stat, method_name
from maple_cli.report.compositionality import show
from maple_cli.report.paper import PAPER_SEEDS

DASH = "–"


def cell(s: Stat | None, digits: int = 1, seeds: bool = True) -> str:
    if s is None:
        return DASH
    text = f"{s.mean:.{digits}f} ± {s.std:.{digits}f}"
    return f"{text} ({s.n})" if seeds else text


def average_cell(rep: Report, method: str, paper: bool = False) -> str:
    averages = rep.paper_average if paper else rep.average
    if method not in averages:
        return DASH
    mean, n = averages[method]
    return f"{mean:.1f}" if n == len(rep.tasks) else f"{mean:.1f} ({n}/{len(rep.tasks)} tasks)"


def paper_cell(rep: Report, task: str, method: str) -> str:
    if (task, method) not in rep.paper:
        return DASH
    mean, std = rep.paper[(task, method)]
    return f"{mean:.1f} ± {std:.1f} ({PAPER_SEEDS})"


def success_rows(rep: Report) -> list[list[str]]:
    """One row per method; with `--paper`, the paper's row beneath each method it has."""
    rows = []
    for m in rep.methods:
        rows.append(
            [method_name(m)]
            + [cell(rep.success.get((t, m))) for t in rep.tasks]
            + [average_cell(rep, m)]
        )
        if any((t, m) in rep.paper for t in rep.tasks):
            rows.append(
                [f"{method_name(m)}, paper"]
                + [paper_cell(rep, t, m) for t in rep.tasks]
                + [average_cell(rep, m, paper=True)]
            )
    return rows


def efficiency_rows(rep: Report) -> list[list[str]]:
    """(task, method, one cell per level) rows: thousands of atomic steps to the level,
    mean ± std over the seeds that reached it, and how many of the seeds did."""
    rows = []
    for t in rep.tasks:
        for m in rep.methods:
            eff = rep.efficiency.get((t, m))
            if eff is None:
                continue
            cells = []
            for lv in LEVELS:
                s = eff.levels[lv]
                text = f"{s.mean / 1e3:.0f}k ± {s.std / 1e3:.0f}k" if s.n else DASH
                cells.append(f"{text} ({s.n}/{eff.seeds})")
            rows.append([t, method_name(m), *cells])
    return rows


EFFICIENCY_HEADER = ["Task", "Method", *(f"{lv}%" for lv in LEVELS)]


def fcomp_rows(rep: Report) -> list[list[str]]:
    return [
        [method_name(m)] + [cell(rep.fcomp.get((t, m)), 2) for t in rep.tasks]
        for m in rep.methods
        if any((t, m) in rep.fcomp for t in rep.tasks)
    ]


def sketch_lines(rep: Report, arrow: str = " → ") -> list[tuple[str, str, str, str]]:
    """(task, method, sketch, share) rows: the most frequent solved sketches."""
    rows = []
    for t in rep.tasks:
        for m in rep.methods:
            sk = rep.sketches.get((t, m))
            if sk is None or not sk.top:
                continue
            for sketch, n in sk.top:
                share = f"{n}/{sk.solved} solved ({100 * n / sk.solved:.0f}%)"
                rows.append((t, method_name(m), show(sketch, arrow), share))
    return rows


SUCCESS_NOTE = (
    "Final task success rate (%) of the final evaluation: mean ± std over seeds (ddof 0), "
    "seeds in brackets; Average is the mean over the tasks of the row."
)
PAPER_NOTE = (
    "Rows marked 'paper': the paper's appendix table (5 seeds, ~3M atomic steps a run); "
    "their Average is over the tasks of our row above."
)
FCOMP_NOTE = (
    "Compositionality f_comp (paper eq. 3) of the solved final-evaluation episodes, each "
    "up to the call that solved the task: each non-atomic primitive type one token, each "
    "atomic call a unique token, mean of 1 - Levenshtein / max length over ordered pairs; "
    "per seed, then mean ± std over seeds."
)

EFFICIENCY_NOTE = (
    "Atomic steps (thousands) to each seed's first evaluation with at least that success "
    "rate: mean ± std over the seeds that reached it; in brackets, how many of the seeds "
    "did. A ratio of two rows is how many times fewer steps one method needs."
)

NO_FCOMP = (
    "Compositionality f_comp: not defined yet (no seed has two solved final-evaluation episodes)."
)


def print_table(rep: Report, figures: list[Path], console: Console) -> None:
    """The report on the terminal."""
    t = Table(title="Final task success rate (%)", title_justify="left")
    for h in ["Method", *rep.tasks, "Average"]:
        t.add_column(h, justify="left" if h == "Method" else "right")
    for row in success_rows(rep):
        t.add_row(*row)
    console.print(t)
    console.print(SUCCESS_NOTE, style="dim")
    if rep.paper:
        console.print(PAPER_NOTE, style="dim")
    rows = efficiency_rows(rep)
    if rows:
        t = Table(title="Atomic steps to a success level", title_justify="left")
        for h in EFFICIENCY_HEADER:
            t.add_column(h, justify="left" if h in ("Task", "Method") else "right")
        for row in rows:
            t.add_row(*row)
        console.print(t)
        console.print(EFFICIENCY_NOTE, style="dim")
    rows = fcomp_rows(rep)
    if rows:
        t = Table(title="Compositionality f_comp", title_justify="left")
        for h in ["Method", *rep.tasks]:
            t.add_column(h, justify="left" if h == "Method" else "right")
        for row in rows:
            t.add_row(*row)
        console.print(t)
        console.print(FCOMP_NOTE, style="dim")
    else:
        console.print(NO_FCOMP)
    rows_s = sketch_lines(rep)
    if rows_s:
        t = Table(
            title="Most frequent task sketches (solved final-evaluation episodes)",
            title_justify="left",
        )
        for h in ("Task", "Method", "Sketch", "Share"):
            t.add_column(h, overflow="fold")
        for row in rows_s:
            t.add_row(*row)
        console.print(t)
    curves, skills = split_figures(figures)
    if curves:
        console.print("Learning curves: " + ", ".join(str(f) for f in curves))
    if skills:
        console.print("Skill maps: " + ", ".join(str(f) for f in skills))
    console.print("[bold]Health[/bold]" + ("" if rep.health else ": all runs done, logs intact"))
    for line in rep.health:
        console.print(f"  - {line}", markup=False, highlight=False)
    for line in rep.warnings:
        console.print(f"  warning: {line}", markup=False, highlight=False)


def split_figures(figures: list[Path]) -> tuple[list[Path], list[Path]]:
    """(learning curves, skill maps), told apart by their file names."""
    skills = [f for f in figures if f.stem.startswith(SKILLS_PREFIX)]
    return [f for f in figures if f not in skills], skills


def _md_table(header: list[str], rows: list[list[str]], left: int = 1) -> list[str]:
    """A Markdown table; the first `left` columns left-aligned, the others centred."""
    rule = ["---"] * left + [":---:"] * (len(header) - left)
    out = ["| " + " | ".join(header) + " |", "|" + "|".join(rule) + "|"]
    return out + ["| " + " | ".join(r) + " |" for r in rows]


def to_markdown(rep: Report, figures: list[Path], base: Path | None = None) -> str:
    """Markdown a user can paste into a paper or a README (figure links relative to `base`)."""
    out = [f"# MAPLE results: `{rep.root}`", "", "## Final task success rates (%)", ""]
    out += _md_table(["Method", *rep.tasks, "Average"], success_rows(rep))
    out += ["", SUCCESS_NOTE, *([PAPER_NOTE] if rep.paper else []), ""]
    curves, skills = split_figures(figures)
    for title, note, group in (
        ("Learning curves", "Normalised task reward (0-100, the paper's curves) and the "
         "evaluations' success rate (%) against atomic steps; mean ± std over seeds.", curves),
        ("Skill maps", "One row per solved final-evaluation episode, up to the call that "
         "solved the task; each call a segment coloured by primitive, as wide as its atomic "
         "steps.", skills),
    ):  # fmt: skip
        if not group:
            continue
        out += [f"## {title}", "", note, ""]
        for f in group:
            rel = f.relative_to(base) if base is not None and f.is_relative_to(base) else f
            out.append(f"![{f.stem}]({rel.as_posix()})")
        out.append("")
    rows = efficiency_rows(rep)
    if rows:
        out += ["## Atomic steps to a success level", ""]
        out += _md_table(EFFICIENCY_HEADER, rows, 2)
        out += ["", EFFICIENCY_NOTE, ""]
    rows = fcomp_rows(rep)
    out += ["## Compositionality", ""]
    if rows:
        out += _md_table(["Method", *rep.tasks], rows)
        out += ["", FCOMP_NOTE, ""]
    else:
        out += [NO_FCOMP, ""]
    rows_s = sketch_lines(rep)
    if rows_s:
        out += [
            "## Task sketches",
            "",
            "Most frequent sketches of solved final-evaluation episodes, each up to the call "
            "that solved the task.",
            "",
        ]
        out += _md_table(["Task", "Method", "Sketch", "Share"], [list(r) for r in rows_s], 4)
        out.append("")
    out += ["## Health", ""]
    out += [f"- {line}" for line in rep.health] or ["- all runs done, logs intact"]
    out += [f"- warning: {line}" for line in rep.warnings]
    return "\n".join(out) + "\n"


def _stat(s: Stat) -> dict[str, Any]:
    """A Stat as plain data; mean and std null when no seed has a value."""
    mean, std = (s.mean, s.std) if s.n else (None, None)
    return {"mean": mean, "std": std, "n": s.n, "seeds": s.seeds, "values": s.values}


def to_dict(rep: Report, figures: list[Path]) -> dict[str, Any]:
    """The whole report as plain data."""
    return {
        "runs_dir": str(rep.root),
        "tasks": rep.tasks,
        "methods": [{"key": m, "name": method_name(m)} for m in rep.methods],
        "success": [
            {"task": t, "method": m, **_stat(s)} for (t, m), s in sorted(rep.success.items())
        ],
        "average": [{"method": m, "mean": v, "tasks": n} for m, (v, n) in rep.average.items()],
        "paper": [
            {"task": t, "method": m, "mean": v, "std": sd, "n": PAPER_SEEDS}
            for (t, m), (v, sd) in sorted(rep.paper.items())
        ],
        "paper_average": [
            {"method": m, "mean": v, "tasks": n} for m, (v, n) in rep.paper_average.items()
        ],
        "steps_to_level": [
            {"task": t, "method": m, "level": lv, "of_seeds": eff.seeds, **_stat(s)}
            for (t, m), eff in sorted(rep.efficiency.items())
            for lv, s in eff.levels.items()
        ],
        "compositionality": [
            {"task": t, "method": m, **_stat(s)} for (t, m), s in sorted(rep.fcomp.items())
        ],
        "sketches": [
            {
                "task": t,
                "method": m,
                "solved": sk.solved,
                "episodes": sk.episodes,
                "top": [{"sketch": s, "count": n} for s, n in sk.top],
            }  # fmt: skip
            for (t, m), sk in sorted(rep.sketches.items())
        ],
        **{
            key: {
                t: {
                    m: {"atomic_steps": c.steps, "mean": c.mean, "std": c.std, "n": c.n}
                    for m, c in cs.items()
                }
                for t, cs in curves.items()
            }
            for key, curves in (("curves", rep.curves), ("success_curves", rep.success_curves))
        },
        "runs": [
            {
                "label": r.label,
                "task": r.task,
                "baseline": r.baseline,
                "seed": r.seed,
                "state": r.state,
                "path": str(r.path),
                "success_rate": (r.final or {}).get("success_rate"),
            }  # fmt: skip
            for r in rep.runs
        ],
        "figures": [str(f) for f in figures],
        "health": rep.health,
        "warnings": rep.warnings,
    }


def to_json(rep: Report, figures: list[Path]) -> str:
    return json.dumps(to_dict(rep, figures), indent=2) + "\n"


def to_csv(rep: Report) -> str:
    """One row per number: metric, task, method, mean, std, seeds."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["metric", "task", "method", "mean", "std", "n_seeds", "seeds"])

    def row(metric: str, t: str, m: str, s: Stat) -> None:
        seeds = " ".join(map(str, s.seeds))
        w.writerow([metric, t, method_name(m), f"{s.mean:.4f}", f"{s.std:.4f}", s.n, seeds])

    for m in rep.methods:
        for t in rep.tasks:
            if (t, m) in rep.success:
                row("success_rate_pct", t, m, rep.success[(t, m)])
        if m in rep.average:
            v, n = rep.average[m]
            w.writerow(["success_rate_pct", f"Average ({n} tasks)", method_name(m), f"{v:.4f}"])
        for t in rep.tasks:
            if (t, m) in rep.paper:
                v, sd = rep.paper[(t, m)]
                w.writerow(["paper_success_rate_pct", t, method_name(m), f"{v:.4f}", f"{sd:.4f}",
                            PAPER_SEEDS, ""])  # fmt: skip
    for m in rep.methods:
        for t in rep.tasks:
            if (t, m) in rep.fcomp:
                row("f_comp", t, m, rep.fcomp[(t, m)])
    for (t, m), eff in sorted(rep.efficiency.items()):
        for lv, s in eff.levels.items():
            if s.n:
                row(f"atomic_steps_to_{lv}pct", t, m, s)
    return buf.getvalue()
