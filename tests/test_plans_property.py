"""Property test of the plan loader: the shipped plans, mutated (keys deleted, values of the
wrong type, huge numbers, NaN, hostile expressions, truncated text) either load or raise the
project's located error, one line per problem, fast; never another exception."""

from __future__ import annotations

import json
import math
import re
import tempfile
import time
from pathlib import Path
from typing import Any

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from maple_cli.envs import build_env
from maple_cli.plans import Plan, load_plan, run_episode
from maple_cli.spec.errors import SpecError
from maple_cli.spec.loader import load_spec

ROOT = Path(__file__).resolve().parents[1]
TASKS = ("lift", "door", "cleanup", "wipe", "peg_insertion")
LOCATED = re.compile(r"^(?P<file>.+?):(\d+):(\d+): \S")

BAD_EXPRESSIONS = [
    "9 ** 9 ** 9",
    "xy(cube, 9 ** 9 ** 9)",
    "'a' * 10 ** 10",
    "[0] * 10 ** 10",
    "__import__('os')",
    "(lambda: 1)()",
    "eef.__class__",
    "eef.T",
    "eef[99]",
    "eef[0.5]",
    "eef[::0]",
    "1 / 0",
    "eef / 0",
    "sqrt(-1)",
    "10 ** 400",
    "1e308 * 10",
    "vec(*eef)",
    "eef if 1 else eef",
    "[e for e in eef]",
    "nan",
    "grip_yaw()",
    "grip_yaw(0, 0)",
    "toward(1)",
    "clip(eef)",
    "rot(1, 2)",
    "min(eef, eef)",
    "vec",
    "-" * 300 + "1",
    "(" * 300 + "1" + ")" * 300,
    "eef +",
    "f'{eef}'",
    "{'a': 1}",
    "eef == eef",
    "1" * 5000,
    "vec(" + ", ".join(["1"] * 2000) + ")",
]

NUMBERS = st.one_of(
    st.integers(min_value=-(10**30), max_value=10**30),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0, -1, 10**12, 2**63, 1e300, float("nan"), float("inf")]),
)
LEAVES = st.one_of(
    NUMBERS,
    st.booleans(),
    st.none(),
    st.text(max_size=12),
    st.sampled_from(BAD_EXPRESSIONS),
)
VALUES = st.recursive(
    LEAVES,
    lambda inner: st.one_of(
        st.lists(inner, max_size=4), st.dictionaries(st.text(max_size=6), inner, max_size=3)
    ),
    max_leaves=8,
)


@pytest.fixture(scope="module")
def world():
    """The envs of TASKS, their plans' texts and data, and a folder for mutated plans."""
    envs, texts = {}, {}
    for task in TASKS:
        envs[task] = build_env(load_spec(ROOT / f"specs/{task}.yaml"))
        texts[task] = (ROOT / f"specs/plans/{task}.yaml").read_text()
    with tempfile.TemporaryDirectory() as tmp:
        yield envs, texts, Path(tmp)
    for env in envs.values():
        env.close()


def paths_of(data: Any, prefix: tuple = ()) -> list[tuple]:
    out = [prefix]
    if isinstance(data, dict):
        for k, v in data.items():
            out += paths_of(v, (*prefix, k))
    elif isinstance(data, list):
        for i, v in enumerate(data):
            out += paths_of(v, (*prefix, i))
    return out


def mutate(data: Any, path: tuple, action: str, value: Any) -> Any:
    """`data` with the node at `path` deleted or replaced by `value` (or `value` added)."""
    if not path:
        return value if action != "delete" else {}
    parent = data
    for key in path[:-1]:
        parent = parent[key]
    last = path[-1]
    if action == "delete":
        del parent[last]
    elif action == "insert" and isinstance(parent, dict):
        parent[f"{last}_extra"] = value
    else:
        parent[last] = value
    return data


def check(path: Path, env) -> Plan | None:
    """Load a plan; it loads, or every error is one located line naming the file."""
    start = time.monotonic()
    try:
        plan = load_plan(path, env)
    except SpecError as exc:  # PlanError, or the YAML reader's own
        assert exc.errors, "an error without a message"
        for line in exc.errors:
            assert isinstance(line, str) and "\n" not in line, repr(line)
            m = LOCATED.match(line)
            assert m and m["file"] == str(path), line
        plan = None
    assert time.monotonic() - start < 2.0, "loading took too long"
    return plan


def property_test(fn):
    """50 examples, each within a 3 s deadline; a hang fails the test after 120 s."""
    bounded = settings(
        max_examples=50,
        deadline=3000,
        suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
    )
    return pytest.mark.timeout(120)(bounded(given(data=st.data())(fn)))


@property_test
def test_mutated_plans_load_or_fail_located(world, data) -> None:
    envs, texts, tmp = world
    task = data.draw(st.sampled_from(TASKS), label="task")
    plan_data = yaml.safe_load(texts[task])
    every = paths_of(plan_data)
    params = [p for p in every if len(p) == 4 and p[2] == "params"]  # half the draws hit one
    target = data.draw(st.sampled_from(every) | st.sampled_from(params), label="path")
    action = data.draw(st.sampled_from(["delete", "replace", "insert"]), label="action")
    value = data.draw(st.sampled_from(BAD_EXPRESSIONS) | VALUES, label="value")
    mutated = mutate(plan_data, target, action, value)
    path = tmp / f"{task}.yaml"
    path.write_text(yaml.safe_dump(mutated, width=10**6, allow_unicode=True))
    check(path, envs[task])


@property_test
def test_cut_or_spliced_plan_text_loads_or_fails_located(world, data) -> None:
    envs, texts, tmp = world
    task, text = data.draw(st.sampled_from(sorted(texts.items())), label="plan")
    at = data.draw(st.integers(0, len(text)), label="at")
    how = data.draw(st.sampled_from(["truncate", "splice"]), label="how")
    if how == "truncate":
        text = text[:at]
    else:  # a hostile expression in place of whatever follows a `pos:`/`action:` key
        bad = data.draw(st.sampled_from(BAD_EXPRESSIONS), label="bad")
        key = data.draw(st.sampled_from(["pos: ", "action: ", "yaw: ", "repeat: "]), label="key")
        n = text.count(key)
        if n:
            k = data.draw(st.integers(0, n - 1), label="which")
            start = -1
            for _ in range(k + 1):
                start = text.index(key, start + 1)
            end = text.find("\n", start)
            text = text[: start + len(key)] + json.dumps(bad)  # a YAML double-quoted string
            text += "}" if "{" in text[text.rfind("\n", 0, start) : start] else ""
            text += texts[task][end:] if end >= 0 else ""
    path = tmp / f"{task}_text.yaml"
    path.write_text(text)
    plan = check(path, envs[task])
    if plan is not None and task == "lift":  # what loads must also run (cheap on Lift)
        result = run_episode(envs[task], plan, seed=0)
        assert math.isfinite(result.task_reward)
