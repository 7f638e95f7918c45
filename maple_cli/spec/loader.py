"""Loading specs from YAML with file:line:col kept through inheritance and overrides.

Resolution order, each a deep merge on top of the previous (mappings merge key by key;
lists and scalars replace):

1. the `extends:` chain, parents first (paths relative to the file that names them; a
   parent not found there is looked up in the shipped specs folder, so that a spec of
   your own can say `extends: defaults.yaml` or `extends: lift.yaml` after any install);
2. the baseline's `overrides` from `baselines.yaml`;
3. the budget's `overrides` from `budgets.yaml`, then its `baselines:` overrides for this
   baseline (a per-call setting such as agent.gamma can differ between MAPLE and Atomic);
   then the same two from the spec's own `budgets:` entry of that name, if it has one (a
   task's deviation from a budget, kept with the task and inherited through `extends:`);
4. `--set dotted.key=VALUE` arguments, VALUE parsed as a YAML scalar or flow value.

`baselines.yaml` and `budgets.yaml` are looked up beside the spec, then in the shipped
specs folder (`SPECS_DIR`: the package's data in a wheel install, maple_cli/data/specs;
else the checkout's specs/). Primitives are looked up in `library.dirs`, then in
`PRIMITIVES_DIR` (maple_cli/data/primitives, else the checkout's primitives/).

Every value remembers where it was written, so a validation error names the file, line
and column that set it. YAML is read by `maple_cli.spec.reader` (bounded: see its limits).
"""

from __future__ import annotations

import copy
import json
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ValidationError

from maple_cli.spec.errors import Mark, SpecError
from maple_cli.spec.primitive import PrimitiveSpec
from maple_cli.spec.reader import Located, Path_, YamlProblem, dotted, parse_yaml, read_yaml
from maple_cli.spec.schema import BaselinesFile, BudgetsFile, ExperimentSpec

# Mark, SpecError (maple_cli.spec.errors), Located and read_yaml (maple_cli.spec.reader) stay
# importable from here for older imports; their homes are the modules named.

PACKAGE_DATA = Path(__file__).resolve().parents[1] / "data"
"""Where a wheel ships the project's YAML (maple_cli/data/specs, maple_cli/data/primitives)."""
PROJECT_ROOT = Path(__file__).resolve().parents[2]
"""The checkout (or editable install) root, holding specs/ and primitives/."""


def shipped_dir(name: str) -> Path:
    """The folder of the shipped `specs` or `primitives`: the package's data when installed
    from a wheel, else the checkout's top-level folder."""
    packaged = PACKAGE_DATA / name
    return packaged if packaged.is_dir() else PROJECT_ROOT / name


SPECS_DIR = shipped_dir("specs")
PRIMITIVES_DIR = shipped_dir("primitives")
MAX_PARENTS = 32
"""Longest `extends:` chain (the shipped specs use one parent)."""
LOADER_KEYS = ("extends", "abstract")
"""Top-level keys the loader consumes: `extends: parent.yaml`; `abstract: true` marks a
file of shared defaults that is validated section by section but never run."""


def merge(base: Located, top: Located) -> Located:
    """Deep-merge `top` onto `base`: mappings merge, everything else replaces."""
    data = copy.deepcopy(base.data)
    replaced: set[Path_] = set()
    descended: list[Path_] = []

    def walk(dst: dict, src: dict, path: Path_) -> None:
        for key, value in src.items():
            p = (*path, key)
            if isinstance(value, dict) and isinstance(dst.get(key), dict):
                descended.append(p)
                walk(dst[key], value, p)
                continue
            replaced.add(p)
            dst[key] = copy.deepcopy(value)

    def under_replaced(m: Path_) -> bool:
        return any(m[:n] in replaced for n in range(1, len(m) + 1))

    walk(data, top.data, ())
    marks = {m: v for m, v in base.marks.items() if not under_replaced(m)}
    marks.update({m: v for m, v in top.marks.items() if under_replaced(m)})
    marks.update({p: top.marks[p] for p in descended if p in top.marks})
    return Located(data, marks)


def _resolve_extends(path: Path, stack: tuple[Path, ...] = ()) -> Located:
    key = path.resolve()
    if key in stack:
        chain = " -> ".join(p.name for p in (*stack, key))
        raise SpecError([f"{path}:1:1: extends: cycle of parents ({chain}); remove one `extends`"])
    if len(stack) > MAX_PARENTS:
        raise SpecError(
            [f"{path}:1:1: extends: more than {MAX_PARENTS} parents in a chain; shorten it"]
        )
    own = read_yaml(path)
    parent = own.data.get("extends")
    if parent is None:
        return own
    mark = own.marks.get(("extends",), Mark(str(path), 1, 1))
    if not isinstance(parent, str):
        raise SpecError([f"{mark}: extends: expected a file name, got {parent!r}"])
    parent_path = path.parent / parent
    if not parent_path.is_file() and (SPECS_DIR / parent).is_file():
        parent_path = SPECS_DIR / parent
    if not parent_path.is_file():
        raise SpecError(
            [
                f"{mark}: extends: parent '{parent}' not found "
                f"(looked for {parent_path} and {SPECS_DIR / parent}); fix the path"
            ]
        )
    base = _resolve_extends(parent_path, (*stack, key))
    base.data.pop("abstract", None)
    merged = merge(base, own)
    merged.data.pop("extends", None)
    return merged


def _overrides_from_set(items: Iterable[str]) -> Located:
    data: dict[str, Any] = {}
    marks: dict[Path_, Mark] = {}
    for item in items:
        where = Mark(f"--set {item}", 0, 0)
        key, sep, raw = item.partition("=")
        if not sep or not key.strip():
            raise SpecError([f"{where}: (set): expected dotted.key=VALUE"])
        try:
            value = parse_yaml(raw, str(where))[0] if raw.strip() else None
        except YamlProblem as exc:
            raise SpecError(
                [f"{where}: {key}: the value is not valid YAML ({exc.message})"]
            ) from None
        parts = key.strip().split(".")
        node = data
        for i, part in enumerate(parts):
            marks[tuple(parts[: i + 1])] = where
            if i == len(parts) - 1:
                node[part] = value
            else:
                node = node.setdefault(part, {})
                if not isinstance(node, dict):
                    raise SpecError([f"{where}: {key}: '{part}' was set to a value above"])
    return Located(data, marks)


def _nested(
    named: Located, name: str, section: str, file: Path, key: Path_ = ("overrides",)
) -> Located:
    """The `overrides` of entry `name` of a baselines/budgets file (or what `key` names
    within the entry: a budget's ("baselines", BASELINE)), as a Located; {} if absent."""
    entries = named.data.get(section) or {}
    if name not in entries:
        known = ", ".join(sorted(entries)) or "none"
        raise SpecError(
            [f"{file}:1:1: {section}: unknown {section[:-1]} '{name}' (known: {known})"]
        )
    data = entries[name] or {}
    for part in key:
        data = data.get(part) or {}
    prefix = (section, name, *key)
    marks = {m[len(prefix) :]: v for m, v in named.marks.items() if m[: len(prefix)] == prefix}
    return Located(copy.deepcopy(data), marks)


def _check_budget_baselines(budgets: Located, file: Path, baselines: Located) -> None:
    """Every baseline a budget overrides by name must exist: a typo would apply nothing."""
    known = baselines.data.get("baselines") or {}
    errors = []
    for budget, entry in (budgets.data.get("budgets") or {}).items():
        for name in (entry or {}).get("baselines") or {}:
            if name not in known:
                mark = budgets.marks.get(
                    ("budgets", budget, "baselines", name), Mark(str(file), 1, 1)
                )
                errors.append(
                    f"{mark}: budgets.{budget}.baselines.{name}: unknown baseline "
                    f"(known: {', '.join(sorted(known))}); fix the name or remove the entry"
                )
    if errors:
        raise SpecError(errors)


def _own_budgets(located: Located, path: Path) -> Located:
    """Take a spec's own `budgets:` section out of its data (it is not a field of the
    experiment: it says how a named budget of budgets.yaml changes for this task) and check
    its shape, that of a budgets file; {} if the spec has none."""
    data = located.data.pop("budgets", None)
    marks = {m: v for m, v in located.marks.items() if m[:1] == ("budgets",)}
    for m in marks:
        del located.marks[m]
    own = Located({} if data is None else {"budgets": data}, marks)
    if data is not None:
        _validate(BudgetsFile, own, str(path))
    return own


def _check_own_budgets(own: Located, path: Path, budgets: Located, file: Path) -> None:
    """A spec's own budget entry must name a budget of budgets.yaml: a typo would apply
    nothing (and --budget with that name would fail far from the typo)."""
    known = budgets.data.get("budgets") or {}
    errors = [
        f"{own.marks.get(('budgets', name), Mark(str(path), 1, 1))}: budgets.{name}: unknown "
        f"budget (known in {file}: {', '.join(sorted(known))}); fix the name or add the "
        "budget there"
        for name in own.data.get("budgets") or {}
        if name not in known
    ]
    if errors:
        raise SpecError(errors)


def read_sidecar(path: Path, section: str) -> Located:
    """A baselines.yaml / budgets.yaml, read and checked against its schema first, so that a
    malformed one is a located SpecError rather than a crash while merging."""
    located = read_yaml(path)
    model = BaselinesFile if section == "baselines" else BudgetsFile
    _validate(model, located, str(path))
    return located


def find_sidecar(spec_path: Path, name: str) -> Path:
    """baselines.yaml / budgets.yaml beside the spec, else the project's specs/ folder."""
    beside = spec_path.parent / name
    return beside if beside.is_file() else SPECS_DIR / name


def format_errors(exc: ValidationError, located: Located, fallback: str) -> list[str]:
    """Turn pydantic errors into FILE:LINE:COL: field.path: message lines.

    pydantic's locations also hold union-member tags ('float', 'list[Keypoint]'): parts
    that are not in the data are skipped, except a missing field's own name.
    """
    seen: set[str] = set()
    lines = []
    for err in exc.errors(include_url=False):
        loc = tuple(err["loc"])
        path: Path_ = ()
        node: Any = located.data
        for i, part in enumerate(loc):
            if (
                isinstance(node, dict)
                and part in node
                or isinstance(node, list)
                and isinstance(part, int)
                and part < len(node)
            ):
                node = node[part]
                path = (*path, part)
            elif err["type"] == "missing" and i == len(loc) - 1:
                path = (*path, part)
        probe = path
        while probe and probe not in located.marks:
            probe = probe[:-1]
        mark = located.marks.get(probe) or located.marks.get(()) or Mark(fallback, 1, 1)
        msg = err["msg"]
        if err["type"] == "extra_forbidden":
            msg = "unknown key; remove it or check its spelling"
        elif err["type"] == "missing":
            msg = "required field is missing"
        key = f"{mark}: {dotted(path)}"
        if any(key.startswith(k) for k in seen):
            continue  # one message per field: the first member of a failed union
        seen.add(key)
        lines.append(f"{key}: {msg}")
    return lines


def _validate(model: type[BaseModel], located: Located, fallback: str) -> Any:
    try:
        return model.model_validate(located.data)
    except ValidationError as exc:
        raise SpecError(format_errors(exc, located, fallback)) from None


def resolve_spec(
    path: str | Path,
    baseline: str = "maple",
    budget: str | None = None,
    overrides: Sequence[str] = (),
) -> Located:
    """The merged spec data (before validation), with marks."""
    path = Path(path)
    located = _resolve_extends(path)
    if located.data.pop("abstract", False):
        raise SpecError(
            [
                f"{path}:1:1: abstract: this file holds shared defaults and is "
                f"not a runnable spec; run a spec that extends it"
            ]
        )
    located.data.setdefault("name", path.stem)
    located.marks.setdefault(("name",), Mark(str(path), 1, 1))
    own = _own_budgets(located, path)
    baselines_file = find_sidecar(path, "baselines.yaml")
    baselines = read_sidecar(baselines_file, "baselines")
    located = merge(located, _nested(baselines, baseline, "baselines", baselines_file))
    if budget is not None or own.data:
        budgets_file = find_sidecar(path, "budgets.yaml")
        budgets = read_sidecar(budgets_file, "budgets")
        _check_budget_baselines(budgets, budgets_file, baselines)
        _check_own_budgets(own, path, budgets, budgets_file)
        _check_budget_baselines(own, path, baselines)
    if budget is not None:
        # general before specific: the budget's overrides, the task's own, then the
        # budget's per-baseline ones and the task's; so a task's change (a per-call gamma)
        # cannot undo a baseline's (Atomic's per-step 0.99), and among layers alike the
        # task's deviation has the last word over the budget, as --set has over all
        sources = [(budgets, budgets_file)]
        if budget in (own.data.get("budgets") or {}):
            sources.append((own, path))
        for key in (("overrides",), ("baselines", baseline)):
            for source, file in sources:
                located = merge(located, _nested(source, budget, "budgets", file, key))
    located.data["baseline"] = baseline
    located = merge(located, _overrides_from_set(overrides))
    _absolute_library_dirs(located)
    _absolute_demo_plan(located)
    return located


def _absolute_library_dirs(located: Located) -> None:
    """Relative library.dirs become absolute, relative to the file that set them (before
    validation: anything that is not a list of strings is left for the schema to report)."""
    library = located.data.get("library")
    dirs = library.get("dirs") if isinstance(library, dict) else None
    if not isinstance(dirs, list):
        return
    for i, d in enumerate(dirs):
        mark = located.marks.get(("library", "dirs", i))
        if isinstance(d, str) and mark and "\0" not in d and not Path(d).is_absolute():
            base = Path(mark.file).parent if Path(mark.file).exists() else Path.cwd()
            dirs[i] = str((base / d).resolve())


def _absolute_demo_plan(located: Located) -> None:
    """A relative train.demos.plan becomes absolute, relative to the file that set it (the
    command line's --set: the working folder), as library.dirs."""
    train = located.data.get("train")
    demos = train.get("demos") if isinstance(train, dict) else None
    plan = demos.get("plan") if isinstance(demos, dict) else None
    mark = located.marks.get(("train", "demos", "plan"))
    if isinstance(plan, str) and plan and "\0" not in plan and not Path(plan).is_absolute():
        base = Path(mark.file).parent if mark and Path(mark.file).exists() else Path.cwd()
        demos["plan"] = str((base / plan).resolve())


DEMO_EPISODES = 20
"""Plan episodes of `--demos` unless `--demo-episodes` says otherwise."""


def demos_label(baseline: str) -> str:
    """The baseline of a run with plan demonstrations: labelled, so that its numbers never
    sit in `baseline`'s row (the schema refuses train.demos under another label)."""
    return f"{baseline}_demos"


def demo_overrides(plan: Path, episodes: int = DEMO_EPISODES) -> list[str]:
    """The overrides of a run with plan demonstrations (beyond the paper); the run's
    baseline must also become `demos_label(baseline)` (`maple run --demos`, `maple sweep
    --demos`)."""
    return [
        f"train.demos.plan={json.dumps(str(plan.resolve()))}",
        f"train.demos.episodes={episodes}",
    ]


def task_plan(spec_path: Path) -> Path:
    """Where a task spec's scripted plan lives: plans/<spec's stem>.yaml beside it."""
    return spec_path.parent / "plans" / f"{spec_path.stem}.yaml"


def load_spec(
    path: str | Path,
    baseline: str = "maple",
    budget: str | None = None,
    overrides: Sequence[str] = (),
) -> ExperimentSpec:
    """Load, merge and validate a spec; its library must resolve to primitive files."""
    located = resolve_spec(path, baseline, budget, overrides)
    spec = _validate(ExperimentSpec, located, str(path))
    errors = []
    for i, d in enumerate(spec.library.dirs):
        if not Path(d).is_dir():
            marks = located.marks
            mark = marks.get(("library", "dirs", i)) or marks.get(("library", "dirs"))
            mark = mark or Mark(str(path), 1, 1)
            errors.append(
                f"{mark}: library.dirs.{i}: no such folder '{d}' (relative paths are relative "
                "to the spec file)"
            )
    for i, name in enumerate(spec.library.names):
        try:
            _find_primitive(name, spec.library.dirs)
        except FileNotFoundError as exc:
            mark = _library_mark(located, name, i) or Mark(str(path), 1, 1)
            errors.append(f"{mark}: library.names: {exc}")
    if errors:
        raise SpecError(errors)
    groups = spec.affordances.groups
    for i, prim in enumerate(load_library(spec)):
        if prim.affordance is not None and prim.affordance not in groups:
            mark = _library_mark(located, prim.name, i) or Mark(str(path), 1, 1)
            errors.append(
                f"{mark}: library.names: primitive '{prim.name}' has affordance "
                f"'{prim.affordance}', not a group of affordances.groups "
                f"({', '.join(groups) or 'none'}); add it, e.g. "
                f"`{prim.affordance}: {{keypoints: none}}` to score it 1"
            )
    if errors:
        raise SpecError(errors)
    return spec


def locate_errors(errors: Sequence[str], located: Located) -> list[str]:
    """Prefix FILE:LINE:COL to errors that start with a field path ("task.env: ...").

    For errors that only a later stage can find (building the task): the mark is that of
    the longest prefix of the path that some file set; other errors pass unchanged.
    """
    out = []
    for err in errors:
        head, sep, _ = err.partition(": ")
        parts = tuple(int(p) if p.isdigit() else p for p in head.split("."))
        mark = None
        if sep and " " not in head:
            for n in range(len(parts), 0, -1):
                mark = located.marks.get(parts[:n])
                if mark is not None:
                    break
        out.append(f"{mark}: {err}" if mark is not None else err)
    return out


def _library_mark(located: Located, name: str, fallback_index: int) -> Mark | None:
    library = located.data.get("library")
    names = (library.get("names") if isinstance(library, dict) else None) or []
    index = names.index(name) if name in names else fallback_index
    return located.marks.get(("library", "names", index)) or located.marks.get(("library", "names"))


def primitive_dirs(extra: Sequence[str] = ()) -> list[Path]:
    """Folders searched for primitive files, in order."""
    return [*(Path(d) for d in extra), PRIMITIVES_DIR]


def _find_primitive(name: str, extra: Sequence[str] = ()) -> Path:
    for folder in primitive_dirs(extra):
        candidate = folder / f"{name}.yaml"
        if candidate.is_file():
            return candidate
    looked = ", ".join(str(d) for d in primitive_dirs(extra))
    raise FileNotFoundError(
        f"unknown primitive '{name}' (no {name}.yaml in {looked}); add the file or fix the name"
    )


def load_primitive(path: str | Path) -> PrimitiveSpec:
    """Load and validate one primitive file; its `name` must match the file name."""
    path = Path(path)
    located = read_yaml(path)
    prim = _validate(PrimitiveSpec, located, str(path))
    if prim.name != path.stem:
        mark = located.marks.get(("name",), Mark(str(path), 1, 1))
        raise SpecError(
            [
                f"{mark}: name: '{prim.name}' differs from the file name "
                f"'{path.stem}'; make them equal"
            ]
        )
    return prim


def load_library(spec: ExperimentSpec) -> list[PrimitiveSpec]:
    """The spec's primitives, in library order."""
    return [load_primitive(_find_primitive(n, spec.library.dirs)) for n in spec.library.names]


def primitive_path(name: str, extra: Sequence[str] = ()) -> Path:
    """The file a primitive name resolves to."""
    return _find_primitive(name, extra)


# A minimal spec that override files are checked against (their keys must exist).
_PROBE = {"name": "probe", "task": {"env": "Lift"}, "library": {"names": ["atomic", "reach"]}}


def validate_file(path: str | Path) -> str:
    """Validate any project YAML file by its kind; returns the kind, raises SpecError."""
    path = Path(path)
    located = read_yaml(path)
    data = located.data
    if "program" in data:
        load_primitive(path)
        return "primitive"
    for section, model in (("baselines", BaselinesFile), ("budgets", BudgetsFile)):
        if section in data and not {"task", "extends"} & data.keys():  # a spec may have budgets
            _validate(model, located, str(path))
            errors = []
            for name, entry in (data[section] or {}).items():
                keys: list[Path_] = [("overrides",)]
                if section == "budgets":
                    keys += [("baselines", b) for b in (entry or {}).get("baselines") or {}]
                for key in keys:
                    probe = merge(
                        Located(copy.deepcopy(_PROBE), {}),
                        _nested(located, name, section, path, key),
                    )
                    try:
                        _validate(ExperimentSpec, probe, str(path))
                    except SpecError as exc:
                        errors.extend(exc.errors)
            if section == "budgets":
                baselines = read_sidecar(find_sidecar(path, "baselines.yaml"), "baselines")
                try:
                    _check_budget_baselines(located, path, baselines)
                except SpecError as exc:
                    errors.extend(exc.errors)
            if errors:
                raise SpecError(errors)
            return section[:-1]
    resolved = _resolve_extends(path)
    if resolved.data.get("abstract"):
        resolved.data.pop("abstract")
        _own_budgets(resolved, path)
        probe = merge(Located(copy.deepcopy(_PROBE), {}), resolved)
        _validate(ExperimentSpec, probe, str(path))
        return "defaults"
    load_spec(path)  # merges (and so checks) the baselines file and the spec's own budgets
    read_sidecar(find_sidecar(path, "budgets.yaml"), "budgets")  # `maple run` merges it too
    for name in resolved.data.get("budgets") or {}:
        load_spec(path, budget=name)  # each of the spec's own budget entries, merged
    return "spec"
