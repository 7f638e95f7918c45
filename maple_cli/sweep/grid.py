"""The grid of a sweep: which (spec, baseline, seed) runs, parsed from the command line.

Every spec is loaded and validated once per baseline before anything starts, so a typo
in a spec, a baseline name or a `--set` costs an error line, not a grid of failed runs.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from maple_cli.run_folder import run_key
from maple_cli.spec import SpecError
from maple_cli.spec.loader import (
    demo_overrides,
    demos_label,
    find_sidecar,
    load_spec,
    read_sidecar,
    task_plan,
)
from maple_cli.spec.reader import read_yaml

NOT_TASKS = {"defaults.yaml", "baselines.yaml", "budgets.yaml"}
"""Files of specs/ that are not task specs (shared defaults and override tables)."""


class GridError(ValueError):
    """Bad sweep input; each message is one line naming the option and the fix."""

    def __init__(self, errors: list[str]):
        self.errors = errors
        super().__init__("\n".join(errors))


@dataclass(frozen=True)
class RunItem:
    """One cell of the grid: a `maple run` of `spec` with `baseline` and `seed`."""

    spec: str
    """Path of the spec file, as resolved (absolute)."""
    name: str
    """The spec's `name`: the run folder is <runs>/<name>/<baseline>/seed_<seed>."""
    task: str
    baseline: str
    seed: int
    device: str = "auto"
    demos: str | None = None
    """`--demos`: the task's scripted plan (absolute), whose episodes start the warm-up."""

    @property
    def label(self) -> str:
        """The run's baseline as its folder and report name it: `<baseline>_demos` with
        demonstrations (beyond the paper, never in the baseline's row)."""
        return demos_label(self.baseline) if self.demos else self.baseline

    @property
    def key(self) -> str:
        return run_key(self.name, self.label, self.seed)

    @property
    def run_dir(self) -> str:
        """The run folder, relative to the runs folder."""
        return self.key

    def describe(self) -> dict[str, Any]:
        """The identifying fields that the dry-run listing and the manifest both carry."""
        return {
            "key": self.key,
            "spec": self.spec,
            "name": self.name,
            "task": self.task,
            "baseline": self.label,
            "seed": self.seed,
            "run_dir": self.run_dir,
            **({"demos": self.demos} if self.demos else {}),
        }


@dataclass
class Grid:
    """The expanded grid plus what produced it (for the manifest)."""

    items: list[RunItem]
    specs: list[str]
    baselines: list[str]
    seeds: list[int]
    budget: str | None
    overrides: list[str] = field(default_factory=list)
    demos: bool = False


MAX_SEEDS = 10_000
"""More seeds than this in one sweep is a typo (and a grid too large to list)."""


def parse_seeds(text: str) -> list[int]:
    """'0-4' -> [0..4], '0,3' -> [0, 3], '0-2,7' -> [0, 1, 2, 7]; order kept, no repeats."""
    seeds: list[int] = []
    for part in text.split(","):
        part = part.strip()
        m = re.fullmatch(r"(\d+)(?:-(\d+))?", part)
        if not m:
            raise GridError(
                [
                    f"--seeds '{text}': '{part}' is not a seed; write a range like 0-4 or a "
                    f"list like 0,3"
                ]
            )
        lo = int(m.group(1))
        hi = int(m.group(2)) if m.group(2) is not None else lo
        if hi < lo:
            raise GridError([f"--seeds '{text}': range {part} is empty; write low-high"])
        if len(seeds) + hi - lo + 1 > MAX_SEEDS:
            raise GridError([f"--seeds '{text}': more than {MAX_SEEDS} seeds; is that intended?"])
        seen = set(seeds)
        seeds.extend(s for s in range(lo, hi + 1) if s not in seen)
    return seeds


def discover_specs(specs_dir: Path) -> list[Path]:
    """Every task spec of a folder: its *.yaml files except defaults and override tables."""
    if not specs_dir.is_dir():
        raise GridError(
            [
                f"no specs given and no {specs_dir}/ folder here: name spec files or run from "
                f"the project root"
            ]
        )
    found = sorted(p for p in specs_dir.glob("*.yaml") if p.name not in NOT_TASKS)
    if not found:
        raise GridError([f"{specs_dir}/ holds no task spec (*.yaml): name spec files"])
    return found


def known_baselines(spec_path: Path) -> list[str]:
    """Baseline names of the baselines.yaml that the loader uses for this spec."""
    side = find_sidecar(spec_path, "baselines.yaml")
    if not side.is_file():
        raise GridError([f"{spec_path}: no baselines.yaml beside it or in the project specs/"])
    return list((read_sidecar(side, "baselines").data.get("baselines") or {}).keys())


def parse_baselines(text: str, spec_paths: list[Path]) -> list[str]:
    """'all' -> every declared baseline; 'a,b' -> those, each checked against the file."""
    known: list[str] = []
    for p in spec_paths:
        known.extend(b for b in known_baselines(p) if b not in known)
    if text.strip() == "all":
        return known
    names = [b.strip() for b in text.split(",") if b.strip()]
    if not names:
        raise GridError([f"--baselines '{text}': name baselines (a,b) or write all"])
    unknown = [b for b in names if b not in known]
    if unknown:
        raise GridError(
            [
                f"--baselines: unknown baseline '{b}' (declared: {', '.join(known)}); fix the "
                f"name or add it to specs/baselines.yaml"
                for b in unknown
            ]
        )
    return list(dict.fromkeys(names))


def _plan_primitives(plan: Path) -> set[str]:
    """The primitives a plan's steps name (read without an env: the sweep checks each
    baseline's library before anything starts; `maple_cli.plans` checks the rest)."""
    try:
        steps = read_yaml(plan).data.get("steps")
    except SpecError:
        return set()  # the run reports the plan's own errors, located
    if not isinstance(steps, list):
        return set()
    return {
        s["primitive"] for s in steps if isinstance(s, dict) and isinstance(s.get("primitive"), str)
    }


def expand(
    spec_paths: list[Path],
    baselines_text: str = "all",
    seeds_text: str = "0",
    budget: str | None = None,
    overrides: list[str] | None = None,
    demos: bool = False,
) -> Grid:
    """Validate every (spec, baseline) and list the grid, spec-major, then baseline, seed.

    `demos`: every run starts its warm-up with its task's scripted plan (`task_plan`),
    labelled `<baseline>_demos`."""
    overrides = list(overrides or [])
    missing = [p for p in spec_paths if not p.is_file()]
    if missing:
        raise GridError([f"{p}: no such spec file; check the path" for p in missing])
    plans = {p: task_plan(p) for p in spec_paths} if demos else {}
    no_plan = [p for p, plan in plans.items() if not plan.is_file()]
    if no_plan:
        raise GridError(
            [
                f"{p}: --demos needs its scripted plan at {plans[p]}; write one "
                "(docs/primitives_and_tasks.md) or leave this spec out"
                for p in no_plan
            ]
        )
    seeds = parse_seeds(seeds_text)
    baselines = parse_baselines(baselines_text, spec_paths)
    items: list[RunItem] = []
    errors: list[str] = []
    seen: dict[str, str] = {}
    for path in spec_paths:
        plan = plans.get(path)
        for baseline in baselines:
            extra = [*demo_overrides(plan), f"baseline={demos_label(baseline)}"] if plan else []
            try:
                spec = load_spec(
                    path, baseline=baseline, budget=budget, overrides=overrides + extra
                )
            except SpecError as exc:
                errors.extend(e for e in exc.errors if e not in errors)
                continue
            lacking = sorted(_plan_primitives(plan) - set(spec.library.names)) if plan else []
            if lacking:
                errors.append(
                    f"{path}: --demos with baseline '{baseline}': its plan {plan} calls "
                    f"{', '.join(lacking)}, not in that baseline's library "
                    f"({', '.join(spec.library.names)}); leave '{baseline}' out of --baselines"
                )
                continue
            other = seen.setdefault(spec.name, str(path))
            if other != str(path):
                errors.append(
                    f"{path}: name '{spec.name}' is also the name of {other}; two specs "
                    f"would share run folders, rename one"
                )
                break
            items.extend(
                RunItem(
                    str(path.resolve()),
                    spec.name,
                    spec.task.env,
                    baseline,
                    s,
                    spec.device,
                    str(plan.resolve()) if plan else None,
                )  # fmt: skip
                for s in seeds
            )
    if errors:
        raise GridError(errors)
    return Grid(items, [str(p) for p in spec_paths], baselines, seeds, budget, overrides, demos)
