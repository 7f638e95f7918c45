"""Hostile plans: expressions that would hang or build huge values, NaN, errors that appear
only during an episode, unbounded repeats. Each is a located one-line PlanError (exit 2 from
`maple rollout`), fast."""

from __future__ import annotations

import re
import time
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from maple_cli.cli import app
from maple_cli.envs import build_env
from maple_cli.plans import MAX_REPEAT, PlanError, load_plan, run_episode
from maple_cli.spec.loader import load_spec

ROOT = Path(__file__).resolve().parents[1]
LOCATED = re.compile(r"^\S+\.yaml:\d+:\d+: steps\.\d+\S*: \S")


@pytest.fixture(scope="module")
def lift():
    env = build_env(load_spec(ROOT / "specs/lift.yaml"))
    yield env
    env.close()


def write_plan(tmp_path: Path, params: str, repeat: str = "1", name: str = "plan") -> Path:
    plan = tmp_path / f"{name}.yaml"
    plan.write_text(
        f"steps:\n  - primitive: reach\n    params: {{pos: {params}}}\n    repeat: {repeat}\n"
    )
    return plan


def errors_of(tmp_path: Path, env, params: str, repeat: str = "1", at: int = 3) -> list[str]:
    plan = write_plan(tmp_path, params, repeat)
    start = time.monotonic()
    with pytest.raises(PlanError) as exc:
        load_plan(plan, env)
    assert time.monotonic() - start < 2.0
    for line in exc.value.errors:
        assert "\n" not in line and line.startswith(f"{plan}:{at}:"), line
        assert LOCATED.match(line), line
    return exc.value.errors


HOSTILE = {
    # would run for ever (int power) before the fix
    "tower of powers": ("'xy(cube, 9 ** 9 ** 9)'", "cannot evaluate"),
    "float power overflow": ("'xy(cube, 10 ** 400)'", "cannot evaluate"),
    "huge constant": ("'cube * 10000000000'", "too large"),
    "string repeat": ("\"xy(cube, 'a' * 10 ** 10)\"", "is not a number"),
    "dunder import": ("'__import__(cube)'", "unknown name(s) __import__"),
    "string constant": ("\"vec('os', 0, 0)\"", "'os' is not a number"),
    "lambda": ("'(lambda: cube)()'", "not allowed"),
    "attribute": ("'cube.T'", "attribute access is not allowed"),
    "private attribute": ("'cube.__class__'", "attribute access is not allowed"),
    "comprehension": ("'[c for c in cube]'", "not allowed"),
    "comparison": ("'cube if cube[0] > 0 else eef'", "not allowed"),
    "starred": ("'vec(*cube)'", "not allowed"),
    "big vector": ("'[" + ", ".join(["cube"] * 30) + "] * 0'", "builds 90 numbers"),
    "long text": ("'" + "+".join(["cube"] * 1000) + "'", "longer than"),
    "deep nesting": ("'" + "-" * 100 + "cube'", "nests too deep"),
    "too many terms": ("'vec(" + ",".join(["1"] * 1100) + ")'", "too long"),
    "huge integer literal": ("'xy(cube, " + "9" * 400 + ")'", "too large"),
    "division by zero": ("'cube / 0'", "not finite"),
    "float division by zero": ("'xy(cube, 1 / 0)'", "division by zero"),
    "sqrt of a negative": ("'xy(cube, sqrt(-1))'", "math domain error"),
    "nan from yaml": ("[0.1, 0.2, .nan]", "not a finite number"),
    "inf from yaml": (".inf", "not a finite number"),
    "bool from yaml": ("[true, 0, 1]", "expected an expression or a number list"),
    "multi-line text": ("'cube +\n\n      [0, 0,'", "cannot parse"),
}


@pytest.mark.timeout(30)
@pytest.mark.parametrize("case", sorted(HOSTILE))
def test_hostile_expressions_are_located_errors(tmp_path: Path, lift, case: str) -> None:
    params, message = HOSTILE[case]
    errors = errors_of(tmp_path, lift, params)
    assert len(errors) == 1 and message in errors[0], errors


@pytest.mark.timeout(30)
@pytest.mark.parametrize("repeat", [str(10**12), "0", "true", "2.5", str(MAX_REPEAT + 1)])
def test_repeat_is_bounded(tmp_path: Path, lift, repeat: str) -> None:
    errors = errors_of(tmp_path, lift, "cube", repeat=repeat, at=4)
    assert any(
        f"steps.0.repeat: expected a whole number from 1 to {MAX_REPEAT}" in e for e in errors
    )


def test_allowed_syntax_still_evaluates(tmp_path: Path, lift) -> None:
    """Indexing, slices, keywords, unary minus, // % ** on floats and vectors."""
    expr = "'vec(cube[0], -cube[1:2][0], (2 ** 3) // 3 % 2 + grip_yaw(world_yaw=0.0) * 0)'"
    plan = load_plan(write_plan(tmp_path, expr), lift)
    from maple_cli.plans import _eval, state_names

    lift.reset(0)
    names = state_names(lift)
    got = _eval(plan.steps[0].params["pos"][1], names)
    cube = names["cube"]
    assert np.allclose(got, [cube[0], -cube[1], 0.0])


def away_from_start(env, expr_of_start: str) -> str:
    """An expression fine at the reset pose that fails once the hand has moved 3 cm."""
    env.reset(0)
    e = env.ctrl.pos()
    start = f"vec({e[0]!r}, {e[1]!r}, {e[2]!r})"
    return expr_of_start.replace("START", start)


@pytest.mark.timeout(60)
def test_an_error_after_the_first_call_ends_the_episode_located(tmp_path: Path, lift) -> None:
    expr = away_from_start(lift, "xy(cube, 0.95 + 0 * sqrt(0.03 - norm(eef - START)))")
    plan = load_plan(write_plan(tmp_path, f"'{expr}'", repeat=str(MAX_REPEAT)), lift)
    with pytest.raises(PlanError) as exc:
        run_episode(lift, plan, seed=0)
    (line,) = exc.value.errors
    assert LOCATED.match(line) and "call 2 of seed 0" in line and "math domain error" in line


@pytest.mark.timeout(60)
def test_nan_during_an_episode_is_a_located_error(tmp_path: Path, lift) -> None:
    """A parameter that becomes inf/NaN mid-episode is an error, not a NaN action."""
    expr = away_from_start(
        lift, "xy(cube, 0.95) + 0 * vec(1, 1, 1) / max(0.03 - norm(eef - START), 0)"
    )
    plan = load_plan(write_plan(tmp_path, f"'{expr}'", repeat="50"), lift)
    with pytest.raises(PlanError) as exc:
        run_episode(lift, plan, seed=0)
    (line,) = exc.value.errors
    assert LOCATED.match(line) and "not finite" in line and "call 2 of seed 0" in line


def test_a_vanished_point_ends_the_steps_repeats(tmp_path: Path, lift, monkeypatch) -> None:
    """A point that is gone (Wipe's markers, all wiped) ends its step's repeats at once and
    the plan goes on with the next step, instead of idling through every repeat."""
    plan_file = tmp_path / "vanish.yaml"
    plan_file.write_text(
        "steps:\n"
        f"  - primitive: reach\n    params: {{pos: 'xy(cube, 0.95)'}}\n    repeat: {MAX_REPEAT}\n"
        "  - primitive: release\n"
    )
    plan = load_plan(plan_file, lift)
    real = lift.points
    calls = {"n": 0}

    def points():
        calls["n"] += 1
        got = real()
        return got if calls["n"] <= 1 else {k: v for k, v in got.items() if k != "cube"}

    monkeypatch.setattr(lift, "points", points)
    result = run_episode(lift, plan, seed=0)
    assert result.sketch == ["reach", "release"]
    assert calls["n"] <= 5, calls


@pytest.mark.timeout(60)
def test_rollout_exits_2_on_an_error_inside_an_episode(tmp_path: Path) -> None:
    """The CLI checks the plan on the state its env was built in, an unseeded reset (up to
    6 cm from seed 0's pose), so the expression must hold at every reset pose: the hand's
    height (0.98-1.05 m after a reset) above 0.94 m, which the first reach, to 0.90 m,
    takes away."""
    height = "norm(eef - xy(eef, 0))"
    expr = f"xy(cube, 0.90 + 0 * sqrt({height} - 0.94))"
    plan = write_plan(tmp_path, f"'{expr}'", repeat=str(MAX_REPEAT))
    r = CliRunner().invoke(app, ["rollout", "specs/lift.yaml", "--plan", str(plan), "-n", "1"])
    assert r.exit_code == 2, r.output
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and f"{plan}:3:" in lines[0] and "Traceback" not in r.output
    assert "call 2 of seed 0" in lines[0], lines[0]  # the episode ran, then ended at the error
