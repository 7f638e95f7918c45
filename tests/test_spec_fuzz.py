"""Property: a mutated shipped spec or primitive either loads or fails with located one-line
SpecErrors, never another exception, and fast.

The mutations are those of a careless or hostile user: lines deleted, duplicated or
re-indented, the text truncated, values replaced by NaN, huge numbers, wrong types,
aliases, alias bombs, tags, merge keys or deep nesting, stray characters. The examples are
fixed (derandomized) so the suite is repeatable; MAPLE_FUZZ_EXAMPLES=2000 runs that many
random ones instead.
"""

from __future__ import annotations

import os
import re
import shutil
import time
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from maple_cli.spec import SpecError
from maple_cli.spec.loader import load_spec, validate_file

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = int(os.environ.get("MAPLE_FUZZ_EXAMPLES", "0"))
SETTINGS = settings(
    max_examples=EXAMPLES or 60,
    derandomize=not EXAMPLES,
    deadline=5000,  # ms per example; the bombs take a few ms
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)
LOCATED = re.compile(r"^(?P<file>[^\n]+?):(?P<line>\d+):(?P<col>\d+): \S")

SPECS = sorted((ROOT / "specs").glob("*.yaml"))
PRIMITIVES = sorted((ROOT / "primitives").glob("*.yaml"))
BOMB = (
    "[&a0 [x, x, x, x, x, x, x, x, x], "
    + ", ".join(f"&a{i} [{', '.join([f'*a{i - 1}'] * 9)}]" for i in range(1, 8))
    + "]"
)
VALUES = [
    ".nan",
    ".inf",
    "-.inf",
    "1.0e+400",
    "1e30",
    "1.0e+30",
    "100000000000000000000000000",
    "-1",
    "0",
    "0.0",
    "[]",
    "{}",
    "null",
    "~",
    "''",
    "yes",
    "on",
    '"007"',
    "2024-02-30",
    "!foo x",
    "!!set {a}",
    "!!int abc",
    "*nope",
    "&a [*a]",
    BOMB,
    "[" * 300 + "]" * 300,
    "{a: " * 100 + "1" + "}" * 100,
    "[1, 2",
    "'unterminated",
    "a: b: c",
    "[.nan, .inf, 1.0e+400]",
    "{low: [.nan, 0, 0], high: [1, 1, 1]}",
    "[1000000000, 1000000000]",
    "\x00",
    "\t",
    "é",
]
LINES = ["<<: {a: 1}", "<<: *nope", "? [a]\n: 1", "---", "- x", "x: &r [*r]", "&a b: 1", "!!str"]
CHARS = list(":[]{}&*!'\"-#|>%@`,?\t\x00\x7f\n ")


@st.composite
def mutated(draw: st.DrawFn, files: list[Path]) -> tuple[Path, str]:
    """A shipped file and its text after one to three mutations."""
    path = draw(st.sampled_from(files))
    lines = path.read_text().splitlines()
    for _ in range(draw(st.integers(1, 3))):
        if not lines:
            lines = [""]
        i = draw(st.integers(0, len(lines) - 1))
        kind = draw(st.integers(0, 7))
        line = lines[i]
        indent = line[: len(line) - len(line.lstrip())]
        if kind == 0:  # delete a line
            del lines[i]
        elif kind == 1:  # replace a value
            key, sep, _ = line.partition(":")
            if sep:
                lines[i] = f"{key}: {draw(st.sampled_from(VALUES))}"
            else:
                lines[i] = f"{indent}- {draw(st.sampled_from(VALUES))}"
        elif kind == 2:  # insert a hostile line
            new = draw(st.sampled_from(LINES + [f"extra: {v}" for v in VALUES]))
            lines.insert(i, indent + new)
        elif kind == 3:  # re-indent
            lines[i] = " " * draw(st.integers(0, 7)) + line.lstrip()
        elif kind == 4:  # duplicate
            lines.insert(i, line)
        elif kind == 5 and line:  # a stray character
            j = draw(st.integers(0, len(line) - 1))
            lines[i] = line[:j] + draw(st.sampled_from(CHARS)) + line[j + 1 :]
        elif kind == 6:  # truncate the text
            text = "\n".join(lines)
            lines = text[: draw(st.integers(0, len(text)))].splitlines()
        else:  # a key of the line under a new name (an unknown field)
            key, sep, rest = line.partition(":")
            if sep and key.strip():
                lines[i] = f"{indent}{key.strip()}x:{rest}"
    return path, "\n".join(lines) + "\n"


def check_errors(exc: SpecError, files: set[str]) -> None:
    """One line each, located at FILE:LINE:COL in a file that was read."""
    assert exc.errors, "a SpecError without messages"
    for message in exc.errors:
        assert message and "\n" not in message and "\r" not in message, exc.errors
        m = LOCATED.match(message)
        assert m, f"not located: {message!r}"
        assert m["file"] in files or Path(m["file"]).is_file(), message
        assert int(m["line"]) >= 1 and int(m["col"]) >= 1, message


@pytest.fixture(scope="module")
def copies(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Writable copies of specs/ and primitives/, restored after every example."""
    root = tmp_path_factory.mktemp("fuzz")
    shutil.copytree(ROOT / "specs", root / "specs")
    shutil.copytree(ROOT / "primitives", root / "primitives")
    return root


def _validate_mutation(copies: Path, folder: str, original: Path, text: str) -> None:
    target = copies / folder / original.name
    target.write_text(text, encoding="utf-8", errors="surrogatepass")
    files = {str(p) for p in (copies / folder).glob("*.yaml")}
    t0 = time.perf_counter()
    try:
        kind = validate_file(target)
        assert kind in {"spec", "primitive", "baseline", "budget", "defaults"}
    except SpecError as exc:
        check_errors(exc, files)
    finally:
        target.write_text(original.read_text())
    assert time.perf_counter() - t0 < 4.0


@SETTINGS
@given(case=mutated(SPECS))
def test_mutated_specs_load_or_fail_located(copies: Path, case: tuple[Path, str]) -> None:
    """Task specs, defaults.yaml, baselines.yaml and budgets.yaml (each validated by kind;
    a task spec is loaded with its parent and both sidecars)."""
    original, text = case
    _validate_mutation(copies, "specs", original, text)


@SETTINGS
@given(case=mutated(PRIMITIVES))
def test_mutated_primitives_load_or_fail_located(copies: Path, case: tuple[Path, str]) -> None:
    original, text = case
    _validate_mutation(copies, "primitives", original, text)


KEYS = [
    "task.horizon",
    "task.observations",
    "task.kwargs",
    "workspace.lift_height",
    "workspace.yaw_range",
    "workspace.bounds.reach.low",
    "workspace.position_limits",
    "affordances.scale",
    "affordances.groups.grasp.threshold",
    "agent.hidden_sizes",
    "agent.lr",
    "agent.log_std_bounds",
    "train.epochs",
    "library.names",
    "library",
    "seed",
    "task",
]


@SETTINGS
@given(key=st.sampled_from(KEYS), value=st.sampled_from(VALUES))
def test_hostile_set_values_load_or_fail_naming_the_field(key: str, value: str) -> None:
    item = f"{key}={value}"
    try:
        load_spec(ROOT / "specs" / "lift.yaml", overrides=[item])
    except SpecError as exc:
        for message in exc.errors:
            assert "\n" not in message, exc.errors
        assert any(m.startswith(f"--set {item}: ") for m in exc.errors) or all(
            LOCATED.match(m) for m in exc.errors
        ), exc.errors
