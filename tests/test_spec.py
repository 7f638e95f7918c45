"""The spec schema and loader: every shipped file validates; broken inputs fail clearly."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from maple_cli.spec import SpecError
from maple_cli.spec.loader import load_library, load_spec, resolve_spec
from maple_cli.spec.schema import ExperimentSpec

ROOT = Path(__file__).resolve().parents[1]
TASK_SPECS = sorted(
    p for p in (ROOT / "specs").glob("*.yaml") if p.stem not in {"defaults", "baselines", "budgets"}
)
BASELINES = [
    "maple", "atomic", "flat", "open_loop", "dac", "non_atomic", "no_aff", "no_reach", "no_grasp",
]  # fmt: skip


def maple(*args: str, cwd: Path = ROOT) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "maple_cli", *args], cwd=cwd, capture_output=True, text=True
    )


def test_all_eight_tasks_have_specs() -> None:
    assert {p.stem for p in TASK_SPECS} >= {
        "lift",
        "door",
        "pick_place_can",
        "wipe",
        "stack",
        "nut_assembly",
        "cleanup",
        "peg_insertion",
    }


@pytest.mark.parametrize("baseline", BASELINES)
@pytest.mark.parametrize("spec_path", TASK_SPECS, ids=lambda p: p.stem)
def test_every_task_resolves_under_every_baseline(spec_path: Path, baseline: str) -> None:
    spec = load_spec(spec_path, baseline=baseline)
    assert spec.baseline == baseline
    names = spec.library.names
    if baseline in ("atomic", "dac"):
        assert names == ["atomic"] and spec.affordances.scale == 0
        assert spec.agent.method == ("dac" if baseline == "dac" else "maple")
    elif baseline == "non_atomic":
        assert "atomic" not in names and len(names) >= 2
    elif baseline in ("no_reach", "no_grasp"):
        full = load_spec(spec_path).library.names
        gone = baseline.removeprefix("no_")
        assert names == [n for n in full if n != gone] and spec.affordances.scale == 15.0
    elif baseline == "no_aff":
        assert names == load_spec(spec_path).library.names and spec.affordances.scale == 0
    else:
        assert names[0] == "atomic"
        assert spec.affordances.scale == 15.0
    assert len(load_library(spec)) == len(names)


def test_dac_hyperparameters_are_the_dac_authors() -> None:
    d = load_spec(ROOT / "specs/lift.yaml", baseline="dac").agent.dac
    assert (d.options, d.hidden_sizes, d.lr, d.adam_eps) == (4, [64, 64], 3e-4, 1e-5)
    assert (d.rollout, d.epochs, d.minibatch, d.clip) == (2048, 5, 64, 0.2)
    assert (d.gae_lambda, d.entropy_weight, d.grad_clip) == (0.95, 0.01, 0.5)


def test_paper_hyperparameters_are_the_defaults() -> None:
    spec = load_spec(ROOT / "specs/lift.yaml")
    a = spec.agent
    assert (a.lr, a.batch_size, a.buffer_size, a.tau, a.gamma) == (3e-5, 1024, 1e6, 1e-3, 0.99)
    assert a.hidden_sizes == [256, 256] and a.task_entropy_factor == 0.5
    assert (spec.train.warmup_steps, spec.train.expl_steps_per_epoch) == (30000, 3000)
    assert spec.train.train_steps_per_epoch == 1000 and spec.task.horizon == 150
    assert spec.agent.entropy_targets(5, 8, epoch=0) == (pytest.approx(0.97 * math.log(5)), 0.0)
    assert spec.agent.entropy_targets(5, 8, epoch=200) == (pytest.approx(0.5 * math.log(5)), -8)


def test_task_specific_constants() -> None:
    peg = load_spec(ROOT / "specs/peg_insertion.yaml")
    assert peg.agent.task_entropy_factor == 0.375
    assert peg.workspace.position_limits.high[2] == 1.00
    wipe = load_spec(ROOT / "specs/wipe.yaml")
    assert wipe.task.horizon == 300 and wipe.task.controller == "position"
    assert wipe.library.names == ["atomic", "reach", "push"]
    door = load_spec(ROOT / "specs/door.yaml")
    assert "reach_osc" in door.library.names and door.workspace.lift_height == 1.15
    assert door.affordances.groups["grasp"].threshold == 0.06
    assert door.affordances.groups["reach"].keypoints == "none"
    pnp = load_spec(ROOT / "specs/pick_place_can.yaml")
    assert pnp.affordances.groups["reach"].threshold == (0.15, 0.25, 0.06)
    lift = load_spec(ROOT / "specs/lift.yaml")
    assert lift.affordances.groups["push"].keypoints == []  # empty set: score 0


def test_set_overrides_are_yaml_scalars_and_validated() -> None:
    spec = load_spec(
        ROOT / "specs/lift.yaml", overrides=["agent.batch_size=64", "train.epochs=3", "device=cpu"]
    )
    assert (spec.agent.batch_size, spec.train.epochs, spec.device) == (64, 3, "cpu")
    with pytest.raises(SpecError, match=r"--set agent.batch_size=abc: agent.batch_size: "):
        load_spec(ROOT / "specs/lift.yaml", overrides=["agent.batch_size=abc"])


def test_resolved_spec_round_trips(tmp_path: Path) -> None:
    spec = load_spec(ROOT / "specs/cleanup.yaml", baseline="flat")
    out = tmp_path / "resolved.yaml"
    out.write_text(yaml.safe_dump(spec.model_dump(mode="json"), sort_keys=False))
    again = load_spec(out, baseline="flat")
    assert again == spec


def test_deep_merge_keeps_parent_keys_and_replaces_lists(tmp_path: Path) -> None:
    (tmp_path / "parent.yaml").write_text(
        "task: {env: Lift, horizon: 99}\nlibrary: {names: [atomic, reach]}\n"
        "agent: {lr: 0.1, batch_size: 7}\n"
    )
    (tmp_path / "child.yaml").write_text(
        "extends: parent.yaml\nname: c\nagent: {lr: 0.2}\nlibrary: {names: [atomic]}\n"
    )
    spec = load_spec(tmp_path / "child.yaml")
    assert (spec.agent.lr, spec.agent.batch_size, spec.task.horizon) == (0.2, 7, 99)
    assert spec.library.names == ["atomic"]


# --- the battery of broken inputs: each exits 2, names the file and line, no traceback ---

LIFT = "extends: {root}/specs/lift.yaml\n"
BROKEN = {
    "yaml_syntax": ("task: {env: Lift\nlibrary: [\n", r"bad\.yaml:\d+:\d+: yaml: "),
    "unknown_top_key": (LIFT + "tusk: 1\n", r"bad\.yaml:2:1: tusk: unknown key"),
    "unknown_nested_key": (
        LIFT + "agent:\n  batchsize: 3\n",
        r"bad\.yaml:3:3: agent\.batchsize: unknown key",
    ),
    "wrong_type": (
        LIFT + "agent:\n  batch_size: lots\n",
        r"bad\.yaml:3:3: agent\.batch_size: Input should be a valid integer",
    ),
    "bounds_low_gt_high": (
        LIFT + "workspace:\n  bounds:\n    reach: {low: [0.5, 0, 0.8], high: [0.1, 0.3, 0.9]}\n",
        r"bad\.yaml:4:5: workspace\.bounds\.reach: .*low\[0\]=0\.5 is greater",
    ),
    "threshold_wrong_length": (
        LIFT + "affordances:\n  groups:\n    push: {threshold: [0.1, 0.1]}\n",
        r"bad\.yaml:4:12: affordances\.groups\.push\.threshold: .*needs 3 values",
    ),
    "unknown_primitive": (
        LIFT + "library:\n  names: [atomic, teleport]\n",
        r"bad\.yaml:3:19: library\.names: unknown primitive 'teleport'",
    ),
    "missing_parent": (
        "extends: nowhere.yaml\nname: x\n",
        r"bad\.yaml:1:1: extends: parent 'nowhere\.yaml' not found",
    ),
    "negative_budget": (
        LIFT + "train:\n  epochs: -3\n",
        r"bad\.yaml:3:3: train\.epochs: Input should be greater than",
    ),
    "empty_file": ("", r"bad\.yaml:1:1: \(root\): the file is empty"),
    "name_with_a_path": (
        LIFT + "name: ../../escape\n",
        r"bad\.yaml:2:1: name: .*not usable as a folder name",
    ),
    "negative_hidden_size": (
        LIFT + "agent:\n  hidden_sizes: [-3, 4]\n",
        r"bad\.yaml:3:\d+: agent\.hidden_sizes\.0: Input should be greater than 0",
    ),
    "huge_seed": (LIFT + "seed: 1180591620717411303424\n", r"bad\.yaml:2:1: seed: .*less than"),
    "log_std_bounds_reversed": (
        LIFT + "agent:\n  log_std_bounds: [2, -20]\n",
        r"bad\.yaml:3:\d+: agent\.log_std_bounds: .*low < high",
    ),
    "missing_primitive_dir": (
        LIFT + "library:\n  dirs: [no_such_dir]\n",
        r"bad\.yaml:3:\d+: library\.dirs\.0: no such folder",
    ),
}


@pytest.mark.parametrize("case", sorted(BROKEN))
def test_broken_spec_exits_2_with_file_and_line(case: str, tmp_path: Path) -> None:
    text, pattern = BROKEN[case]
    bad = tmp_path / "bad.yaml"
    bad.write_text(text.replace("{root}", str(ROOT)))
    result = maple("validate", str(bad))
    assert result.returncode == 2, result.stdout + result.stderr
    assert "Traceback" not in result.stdout + result.stderr
    import re

    assert re.search(pattern, result.stdout), result.stdout


@pytest.mark.parametrize(
    ("sidecar", "pattern"),
    [
        (
            "baselines: [maple, atomic]\n",
            r"baselines\.yaml:1:1: baselines: Input should be a valid",
        ),
        ("baselines:\n  maple: a string\n", r"baselines\.yaml:2:3: baselines\.maple: Input"),
        ("baselines:\n  maple: {overrides: [1]}\n", r"baselines\.yaml:2:\d+: .*overrides: Input"),
        ("budgets: 5\n", r"budgets\.yaml:1:1: budgets: Input should be a valid dictionary"),
    ],
)
def test_malformed_sidecar_files_are_located_errors(
    tmp_path: Path, sidecar: str, pattern: str
) -> None:
    """A baselines.yaml / budgets.yaml beside a spec is checked before it is merged."""
    import re

    (tmp_path / "lift.yaml").write_text(LIFT.replace("{root}", str(ROOT)))
    (tmp_path / (sidecar.split(":")[0] + ".yaml")).write_text(sidecar)
    for args in (["validate"], ["spec", "show"], ["sweep", "--dry-run"]):
        result = maple(*args, str(tmp_path / "lift.yaml"))
        out = result.stdout + result.stderr
        assert result.returncode == 2 and "Traceback" not in out, out
        assert re.search(pattern, out), out


def test_an_affordance_group_typo_is_an_error(tmp_path: Path) -> None:
    """A primitive's affordance group must be listed: a typo would otherwise score 1."""
    text = (ROOT / "primitives" / "reach.yaml").read_text()
    (tmp_path / "reach.yaml").write_text(text.replace("affordance: reach", "affordance: reahc"))
    with pytest.raises(SpecError, match=r"primitive 'reach' has affordance 'reahc', not a group"):
        load_spec(ROOT / "specs/lift.yaml", overrides=[f"library.dirs=[{tmp_path}]"])


def test_cyclic_parents(tmp_path: Path) -> None:
    (tmp_path / "a.yaml").write_text("extends: b.yaml\nname: a\n")
    (tmp_path / "b.yaml").write_text("extends: a.yaml\n")
    result = maple("validate", str(tmp_path / "a.yaml"))
    assert result.returncode == 2 and "cycle of parents" in result.stdout
    assert "a.yaml" in result.stdout


def test_unknown_baseline() -> None:
    result = maple("spec", "show", "specs/lift.yaml", "--baseline", "nope")
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert "unknown baseline 'nope'" in result.stderr and "baselines.yaml" in result.stderr


def test_missing_file_and_directory(tmp_path: Path) -> None:
    result = maple("validate", str(tmp_path / "missing.yaml"))
    assert result.returncode == 2 and "missing.yaml:1:1: (file): no such file" in result.stdout
    result = maple("validate", str(tmp_path))
    assert result.returncode == 2 and "is a directory" in result.stdout
    result = maple("spec", "show", str(tmp_path))
    assert result.returncode == 2 and "is a directory" in result.stderr


def test_validate_ships_ok() -> None:
    files = sorted(str(p.relative_to(ROOT)) for p in (ROOT / "specs").glob("*.yaml"))
    files += sorted(str(p.relative_to(ROOT)) for p in (ROOT / "primitives").glob("*.yaml"))
    result = maple("validate", *files)
    assert result.returncode == 0, result.stdout
    assert result.stdout.count(": OK") == len(files)


def test_validate_checks_the_task_name(tmp_path: Path) -> None:
    """A task name is checked by validate too, located in the file that set it."""
    bad = tmp_path / "bad.yaml"
    bad.write_text(f"extends: {ROOT / 'specs' / 'lift.yaml'}\nname: bad\ntask:\n  env: Lifft\n")
    result = maple("validate", "specs/lift.yaml", str(bad))
    assert result.returncode == 2
    assert "specs/lift.yaml: OK (spec)" in result.stdout
    assert f"{bad}:4:3: task.env: unknown task 'Lifft' (known: " in result.stdout, result.stdout


def test_spec_show_uses_the_run_default_budget() -> None:
    """`spec show` shows what `maple run` would use: the quick budget unless told."""
    quick = yaml.safe_load(maple("spec", "show", "specs/lift.yaml").stdout)
    paper = yaml.safe_load(maple("spec", "show", "specs/lift.yaml", "--budget", "paper").stdout)
    assert quick["train"]["epochs"] < paper["train"]["epochs"]
    assert paper["agent"]["lr"] == 3e-5


@pytest.mark.parametrize("baseline", BASELINES)
def test_the_cpu_budget_discounts_per_call_by_baseline(baseline: str) -> None:
    """The cpu budget's gamma is per call: 0.95 where a call is a primitive, the paper's
    0.99 where every call is one atomic step (its `baselines:` entries); the rest of the
    budget applies to every baseline alike, and --set still has the last word."""
    spec = load_spec(ROOT / "specs/lift.yaml", baseline, "cpu")
    one_step_calls = baseline in ("atomic", "dac")
    assert spec.agent.gamma == (0.99 if one_step_calls else 0.95)
    assert spec.agent.critic_layer_norm and spec.agent.task_entropy_factor == 0.75
    assert spec.agent.mask_unused_params and spec.agent.logits_clamp_mode == "relative"
    assert spec.train.epochs == 130
    forced = load_spec(ROOT / "specs/lift.yaml", baseline, "cpu", ["agent.gamma=0.9"])
    assert forced.agent.gamma == 0.9


def test_a_budgets_per_baseline_entry_is_checked(tmp_path: Path) -> None:
    """A budget's `baselines:` entry must name a known baseline and hold valid overrides:
    each is a located one-line error, in `maple validate` and when a spec merges it."""
    (tmp_path / "lift.yaml").write_text(LIFT.replace("{root}", str(ROOT)))
    budgets = tmp_path / "budgets.yaml"
    cases = {
        "  b:\n    baselines:\n      atomc: {agent: {gamma: 0.99}}\n": (
            r"budgets\.yaml:4:7: budgets\.b\.baselines\.atomc: unknown baseline \(known: atomic,"
        ),
        "  b:\n    baselines:\n      atomic: {agent: {gamma: 2}}\n": (
            r"budgets\.yaml:4:\d+: agent\.gamma: Input should be less than or equal to 1"
        ),
    }
    import re

    for body, pattern in cases.items():
        budgets.write_text("budgets:\n" + body)
        for args in (["validate", str(budgets)], ["spec", "show", "--budget", "b"]):
            if args[0] == "spec":
                args = [*args[:2], str(tmp_path / "lift.yaml"), *args[2:], "--baseline", "atomic"]
            result = maple(*args)
            out = result.stdout + result.stderr
            assert result.returncode == 2 and "Traceback" not in out, out
            assert re.search(pattern, out), out
    both = "      atomc: {agent: {gamma: 0.99}}\n      atomic: {agent: {gamma: 2}}\n"
    budgets.write_text("budgets:\n  b:\n    baselines:\n" + both)
    result = maple("validate", str(budgets))  # both problems at once, one line each
    out = result.stdout + result.stderr
    assert result.returncode == 2 and "Traceback" not in out, out
    assert re.search(r"budgets\.yaml:4:7: budgets\.b\.baselines\.atomc: unknown", out), out
    assert re.search(r"budgets\.yaml:5:\d+: agent\.gamma: Input should be less", out), out
    budgets.write_text("budgets:\n  b:\n    baselines:\n      atomic: {agent: {gamma: 0.5}}\n")
    for baseline, gamma in (("atomic", 0.5), ("maple", 0.99)):
        result = maple(
            "spec", "show", str(tmp_path / "lift.yaml"), "--budget", "b", "--baseline", baseline
        )
        assert result.returncode == 0, result.stderr
        assert yaml.safe_load(result.stdout)["agent"]["gamma"] == gamma


OWN_BUDGET = """budgets:
  b:
    description: this task needs more epochs under b
    overrides: {train: {epochs: 7}}
    baselines:
      atomic: {agent: {gamma: 0.5}}
"""


def test_a_spec_s_own_budget_entry_applies_after_the_budget(tmp_path: Path) -> None:
    """A task's own `budgets: {B: ...}` changes budget B for that task alone: applied after
    budgets.yaml's entry at each level (overrides, baselines map), inherited by a spec that
    extends it, and --set still has the last word; other budgets and other tasks are left
    as they are."""
    (tmp_path / "budgets.yaml").write_text(
        "budgets:\n  b:\n    overrides: {train: {epochs: 3, warmup_steps: 11}}\n"
        "  c:\n    overrides: {train: {epochs: 4}}\n"
    )
    (tmp_path / "task.yaml").write_text(LIFT.replace("{root}", str(ROOT)) + OWN_BUDGET)
    (tmp_path / "child.yaml").write_text("extends: task.yaml\nname: child\n")
    (tmp_path / "plain.yaml").write_text(LIFT.replace("{root}", str(ROOT)))
    task, child, plain = (tmp_path / f"{n}.yaml" for n in ("task", "child", "plain"))
    for path in (task, child):
        spec = load_spec(path, "maple", "b")
        assert (spec.train.epochs, spec.train.warmup_steps) == (7, 11)
        assert spec.agent.gamma == load_spec(path).agent.gamma  # maple: no entry
        assert load_spec(path, "atomic", "b").agent.gamma == 0.5
        assert load_spec(path, "maple", "c").train.epochs == 4
        assert load_spec(path, "maple", "b", ["train.epochs=9"]).train.epochs == 9
    assert load_spec(plain, "maple", "b").train.epochs == 3
    shown = yaml.safe_load(maple("spec", "show", str(task), "--budget", "b").stdout)
    assert shown["train"]["epochs"] == 7 and "budgets" not in shown
    result = maple("validate", str(task), str(child))
    assert result.returncode == 0 and result.stdout.count(": OK (spec)") == 2, result.stdout


@pytest.mark.parametrize(
    ("task_entry", "baseline", "gamma"),
    [
        ("", "maple", 0.95),
        ("", "atomic", 0.99),
        ("    overrides: {agent: {gamma: 0.9}}\n", "maple", 0.9),
        ("    overrides: {agent: {gamma: 0.9}}\n", "atomic", 0.99),
        ("    baselines: {atomic: {agent: {gamma: 0.5}}}\n", "atomic", 0.5),
        ("    baselines: {maple: {agent: {gamma: 0.5}}}\n", "atomic", 0.99),
    ],
    ids=["budget", "budget_baseline", "task", "task_then_baseline", "task_baseline", "other"],
)
def test_budget_layers_merge_general_before_specific(
    tmp_path: Path, task_entry: str, baseline: str, gamma: float
) -> None:
    """Budget overrides, then the task's, then the budget's per-baseline entry, then the
    task's: a task's change for every baseline (a per-call gamma) cannot undo a
    baseline's own value (Atomic's per-step gamma), while the task's per-baseline entry
    still wins over the budget's, and --set over all."""
    (tmp_path / "budgets.yaml").write_text(
        "budgets:\n  b:\n    overrides: {agent: {gamma: 0.95}}\n"
        "    baselines: {atomic: {agent: {gamma: 0.99}}}\n"
    )
    own = f"budgets:\n  b:\n    description: test\n{task_entry}" if task_entry else ""
    (tmp_path / "task.yaml").write_text(LIFT.replace("{root}", str(ROOT)) + own)
    assert load_spec(tmp_path / "task.yaml", baseline, "b").agent.gamma == gamma
    forced = load_spec(tmp_path / "task.yaml", baseline, "b", ["agent.gamma=0.7"])
    assert forced.agent.gamma == 0.7


@pytest.mark.parametrize(("baseline", "gamma"), [("maple", 0.9), ("atomic", 0.99)])
def test_stack_s_per_call_gamma_leaves_atomic_s_per_step_gamma(baseline: str, gamma: float) -> None:
    """specs/stack.yaml's cpu entry sets gamma 0.9 for every baseline and names no
    baseline: Atomic keeps the budget's 0.99 per atomic step by the layer order alone."""
    assert load_spec(ROOT / "specs/stack.yaml", baseline, "cpu").agent.gamma == gamma


@pytest.mark.parametrize(
    ("entry", "pattern"),
    [
        (
            OWN_BUDGET.replace("  b:", "  bb:"),
            r"task\.yaml:3:3: budgets\.bb: unknown budget \(known in .*budgets\.yaml: b\); fix",
        ),
        (
            OWN_BUDGET.replace("atomic:", "atomc:"),
            r"task\.yaml:7:7: budgets\.b\.baselines\.atomc: unknown baseline \(known: atomic,",
        ),
        (
            OWN_BUDGET.replace("epochs: 7", "epochs: -7"),
            r"task\.yaml:\d+:\d+: train\.epochs: Input should be greater than",
        ),
        (
            OWN_BUDGET.replace("overrides:", "overides:"),
            r"task\.yaml:5:5: budgets\.b\.overides: unknown key",
        ),
    ],
    ids=["unknown_budget", "unknown_baseline", "bad_value", "unknown_key"],
)
def test_a_spec_s_own_budget_entry_is_checked(tmp_path: Path, entry: str, pattern: str) -> None:
    """A broken own-budget entry is one located line, exit 2, from `maple validate` (which
    merges every entry) and from a run's resolution under that budget."""
    import re

    (tmp_path / "budgets.yaml").write_text("budgets:\n  b:\n    overrides: {}\n")
    task = tmp_path / "task.yaml"
    task.write_text(LIFT.replace("{root}", str(ROOT)) + entry)
    for args in (["validate", str(task)], ["spec", "show", str(task), "--budget", "b"]):
        result = maple(*args)
        out = result.stdout + result.stderr
        assert result.returncode == 2 and "Traceback" not in out, out
        assert re.search(pattern, out), out


def test_spec_show_non_atomic_and_bad_set() -> None:
    result = maple("spec", "show", "specs/peg_insertion.yaml", "--baseline", "non_atomic")
    assert result.returncode == 0, result.stderr
    shown = yaml.safe_load(result.stdout)
    assert "atomic" not in shown["library"]["names"] and shown["baseline"] == "non_atomic"
    ExperimentSpec.model_validate(shown)
    result = maple("spec", "show", "specs/peg_insertion.yaml", "--set", "agent.batch_size=abc")
    assert result.returncode == 2
    assert "agent.batch_size" in result.stderr and "valid integer" in result.stderr
    assert "Traceback" not in result.stderr


def test_primitives_table_json() -> None:
    import json

    result = maple("primitives", "--spec", "specs/lift.yaml", "--json")
    assert result.returncode == 0, result.stderr
    doc = json.loads(result.stdout)
    names = [p["name"] for p in doc["primitives"]]
    assert names == ["atomic", "reach", "grasp", "push", "release"]
    assert doc["padded_dim"] == 7  # push: x, y, z, yaw, dx, dy, dz (the original padded to 8)


def test_resolve_keeps_marks_through_baseline() -> None:
    located = resolve_spec(ROOT / "specs/lift.yaml", baseline="atomic")
    mark = located.marks[("library", "names")]
    assert mark.file.endswith("baselines.yaml")
