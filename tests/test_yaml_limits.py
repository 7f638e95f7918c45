"""Hostile YAML: alias bombs, recursive aliases, deep nesting, merge keys, foreign tags and
keys that YAML 1.1 would turn into other things. Every way the spec package reads YAML
(a spec, its parent, baselines.yaml, budgets.yaml, a primitive, a `--set` value) fails
fast with located one-line errors."""

from __future__ import annotations

import os
import re
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import pytest

from maple_cli.spec import SpecError
from maple_cli.spec.loader import load_primitive, load_spec, resolve_spec, validate_file
from maple_cli.spec.reader import MAX_DEPTH, MAX_FILE_BYTES, MAX_NODES, read_yaml

ROOT = Path(__file__).resolve().parents[1]
LIFT = ROOT / "specs" / "lift.yaml"
LOCATED = re.compile(r"^(?P<file>.+?):(?P<line>\d+):(?P<col>\d+): \S")


def list_bomb(levels: int, width: int = 9) -> str:
    """`a0: &a0 [x, ...]`, then `aN: &aN [*aN-1, ...]`: width**levels values once expanded."""
    lines = [f"a0: &a0 [{', '.join(['x'] * width)}]"]
    for i in range(1, levels + 1):
        lines.append(f"a{i}: &a{i} [{', '.join([f'*a{i - 1}'] * width)}]")
    return "\n".join(lines) + "\n"


def map_bomb(levels: int, width: int = 9) -> str:
    """The same bomb made of mappings."""
    lines = ["a0: &a0 {k: v}"]
    for i in range(1, levels + 1):
        items = ", ".join(f"k{j}: *a{i - 1}" for j in range(width))
        lines.append(f"a{i}: &a{i} {{{items}}}")
    return "\n".join(lines) + "\n"


N = 20_000
HOSTILE = {
    # 6 levels: 9**6 = 531,441 values, over MAX_NODES; the old loader took ~23 s on it
    "list_bomb": list_bomb(6),
    "map_bomb": map_bomb(6),
    "self_list": "x: &r [*r]\n",
    "self_map": "x: &r {a: {b: *r}}\n",
    "deep_flow_list": "x: " + "[" * N + "]" * N + "\n",
    "deep_flow_map": "x: " + "{a: " * N + "1" + "}" * N + "\n",
    "deep_block_list": "x:\n" + "- " * N + "1\n",
    "alias_chain_depth": "a0: &a0 [1]\n"
    + "".join(f"a{i}: &a{i} [*a{i - 1}]\n" for i in range(1, 2 * MAX_DEPTH)),
}
FLOW = {  # --set values are one flow value
    "list_bomb": "["
    + "&a0 [x, x, x, x, x, x, x, x, x], "
    + ", ".join(f"&a{i} [{', '.join([f'*a{i - 1}'] * 9)}]" for i in range(1, 7))
    + "]",
    "self_list": "&r [*r]",
    "deep_flow_list": "[" * N + "]" * N,
    "deep_flow_map": "{a: " * N + "1" + "}" * N,
}


def one_located_line(exc: SpecError, file: str | None) -> re.Match | None:
    """Every message is one line; the first starts FILE:LINE:COL (file given) or --set."""
    assert exc.errors, exc
    for line in exc.errors:
        assert "\n" not in line and line.strip() == line and line, exc.errors
    if file is None:
        assert exc.errors[0].startswith("--set "), exc.errors
        return None
    m = LOCATED.match(exc.errors[0])
    assert m and m["file"] == file, exc.errors
    return m


def timed_error(call: Callable[[], object]) -> tuple[SpecError, float]:
    t0 = time.perf_counter()
    with pytest.raises(SpecError) as info:
        call()
    return info.value, time.perf_counter() - t0


@pytest.mark.timeout(60)
@pytest.mark.parametrize("case", sorted(HOSTILE))
@pytest.mark.parametrize("where", ["spec", "parent", "baselines", "budgets", "primitive"])
def test_hostile_yaml_fails_fast_and_located(case: str, where: str, tmp_path: Path) -> None:
    text = HOSTILE[case]
    child = tmp_path / "spec.yaml"
    if where == "spec":
        bad = child
        bad.write_text(f"extends: {LIFT}\n" + text)
        call = lambda: load_spec(child)  # noqa: E731
    elif where == "parent":
        bad = tmp_path / "parent.yaml"
        bad.write_text(text)
        child.write_text("extends: parent.yaml\nname: child\n")
        call = lambda: load_spec(child)  # noqa: E731
    elif where in ("baselines", "budgets"):
        bad = tmp_path / f"{where}.yaml"
        bad.write_text(f"{where}:\n  maple: {{}}\n  quick: {{}}\n" + text)
        child.write_text(f"extends: {LIFT}\n")
        call = lambda: load_spec(child, budget="quick")  # noqa: E731
    else:
        bad = tmp_path / "reach.yaml"
        bad.write_text((ROOT / "primitives" / "reach.yaml").read_text() + text)
        call = lambda: load_primitive(bad)  # noqa: E731
    exc, seconds = timed_error(call)
    m = one_located_line(exc, str(bad))
    assert m is not None and int(m["line"]) >= 1
    assert seconds < 2.0, f"{seconds:.1f} s: {exc.errors}"


@pytest.mark.timeout(60)
@pytest.mark.parametrize("case", sorted(FLOW))
def test_hostile_set_values_fail_fast(case: str) -> None:
    exc, seconds = timed_error(lambda: load_spec(LIFT, overrides=[f"task.kwargs={FLOW[case]}"]))
    one_located_line(exc, None)
    assert "task.kwargs" in exc.errors[0]
    assert seconds < 2.0, f"{seconds:.1f} s: {exc.errors}"


def test_limit_messages_say_what_and_where(tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text(list_bomb(6))
    exc, _ = timed_error(lambda: read_yaml(bad))
    # a4 = 9**5 = 59,049 values; a5 adds 9 of them, crossing 100,000 at its second alias
    assert re.match(
        rf"{bad}:6:10: a5\.0: alias \*a4 makes the YAML hold more than 100,000", exc.errors[0]
    )
    bad.write_text("top:\n  x: &r [1, *r]\n")
    exc, _ = timed_error(lambda: read_yaml(bad))
    assert exc.errors == [
        f"{bad}:2:13: top.x.1: alias *r refers to the value that contains it "
        "(a recursive structure); remove it"
    ]
    bad.write_text("x: " + "[" * (MAX_DEPTH + 1) + "]" * (MAX_DEPTH + 1) + "\n")
    exc, _ = timed_error(lambda: read_yaml(bad))
    assert exc.errors[0].startswith(
        f"{bad}:1:{3 + MAX_DEPTH}: x{'.0' * (MAX_DEPTH - 1)}: nesting deeper than {MAX_DEPTH}"
    )


def test_within_the_limits_aliases_expand_with_marks(tmp_path: Path) -> None:
    """Aliases are still YAML: they expand (as copies) and keep where they were written."""
    ok = tmp_path / "ok.yaml"
    ok.write_text("a: &a {x: [1, 2]}\nb: *a\nc: [*a, *a]\n" + "d: " + "[" * 60 + "]" * 60 + "\n")
    located = read_yaml(ok)
    assert located.data["b"] == {"x": [1, 2]} and located.data["c"] == [{"x": [1, 2]}] * 2
    located.data["b"]["x"].append(3)
    assert located.data["a"] == {"x": [1, 2]}  # a copy, not a shared object
    assert str(located.marks[("b", "x")]) == f"{ok}:1:8"  # where the anchored value is
    assert str(located.marks[("c", 1, "x", 0)]) == f"{ok}:1:12"
    assert str(located.marks[("c", 1)]) == f"{ok}:3:9"  # where the alias is


def test_node_limit_is_exact(tmp_path: Path) -> None:
    """MAX_NODES values pass; one more is an error (keys and collections count)."""
    ok = tmp_path / "ok.yaml"
    ok.write_text("a: [" + ", ".join(["1"] * (MAX_NODES - 3)) + "]\n")  # root, a, list
    assert len(read_yaml(ok).data["a"]) == MAX_NODES - 3
    ok.write_text("a: [" + ", ".join(["1"] * (MAX_NODES - 2)) + "]\n")
    exc, _ = timed_error(lambda: read_yaml(ok))
    assert "more than 100,000 values" in exc.errors[0]


def test_files_that_are_too_big_or_not_files(tmp_path: Path) -> None:
    big = tmp_path / "big.yaml"
    big.write_text("a: '" + "x" * MAX_FILE_BYTES + "'\n")
    exc, seconds = timed_error(lambda: read_yaml(big))
    assert exc.errors == [f"{big}:1:1: (file): larger than 1,048,576 bytes; split it"]
    fifo = tmp_path / "fifo.yaml"
    os.mkfifo(fifo)  # reading it would block forever
    exc, seconds = timed_error(lambda: read_yaml(fifo))
    assert exc.errors == [f"{fifo}:1:1: (file): not a regular file; give a .yaml file"]


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("<<: {horizon: 5}\n", "2:3: task: merge keys (<<) are not supported"),
        ("env: !foo Lift\n", "2:8: task.env: tag !foo is not supported"),
        ("kwargs: !foo {a: 1}\n", "2:11: task.kwargs: tag !foo is not supported"),
        ("kwargs: !!set {a}\n", "2:11: task.kwargs: tag !!set is not supported"),
        ("!!int 5: x\n", "2:3: task: a key with tag !!int"),
        (
            "kwargs: {a: *nowhere}\n",
            "2:15: task.kwargs.a: alias *nowhere has no anchor &nowhere before it",
        ),
        ("kwargs: {a: &x 1, b: &x 2}\n", "2:24: task.kwargs.b: anchor &x is already defined"),
        ("kwargs: {a: !!binary aGk=}\n", "2:15: task.kwargs.a: tag !!binary is not supported"),
        ("kwargs: {a: !!int abc}\n", "2:15: task.kwargs.a: 'abc' cannot be read as !!int"),
        ("kwargs: {[a]: 1}\n", "2:12: task.kwargs: a key is a mapping or list"),
        ("env: Lift\n---\nx: 1\n", "3:1: (root): a second YAML document"),
        ("env: 'a\x00'\n", "2:10: yaml: character #x0000 is not allowed"),
    ],
)
def test_merge_keys_tags_and_anchors_are_located(tmp_path: Path, text: str, expected: str) -> None:
    """Each is one line at the place it is written (PyYAML gave 4 lines at 1:1)."""
    bad = tmp_path / "bad.yaml"
    bad.write_text(f"task:\n  {text}")
    exc, _ = timed_error(lambda: read_yaml(bad))
    assert len(exc.errors) == 1 and exc.errors[0].startswith(f"{bad}:{expected}"), exc.errors


def test_dates_are_text(tmp_path: Path) -> None:
    """No spec field is a date, and a datetime would not survive spec.yaml: a date-like
    value (even an impossible one) is its text."""
    spec = tmp_path / "spec.yaml"
    spec.write_text(
        f"extends: {LIFT}\ntask:\n  kwargs: {{a: 2024-02-30, b: !!timestamp 2001-12-14}}\n"
    )
    assert resolve_spec(spec).data["task"]["kwargs"] == {"a": "2024-02-30", "b": "2001-12-14"}


def test_quoted_and_plain_keys_keep_their_text(tmp_path: Path) -> None:
    """A key is the text as written: "on" stays "on" (not True), "007" stays "007" (not 7)."""
    spec = tmp_path / "spec.yaml"
    spec.write_text(
        f"extends: {LIFT}\ntask:\n  kwargs:\n"
        '    "on": 1\n    "007": 2\n    off: 3\n    010: 4\n    "null": 5\n    1.5: 6\n'
    )
    kwargs = resolve_spec(spec).data["task"]["kwargs"]
    assert kwargs == {"on": 1, "007": 2, "off": 3, "010": 4, "null": 5, "1.5": 6}
    assert all(type(k) is str for k in kwargs)
    with_set = load_spec(LIFT, overrides=['task.kwargs={"on": 1, 007: 2}']).task.kwargs
    assert with_set == {"on": 1, "007": 2}


def test_a_yaml_11_spelling_and_its_quoted_twin_are_the_same_key(tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text('x:\n  on: 1\n  "on": 2\n')
    exc, _ = timed_error(lambda: read_yaml(bad))
    assert exc.errors == [f"{bad}:3:3: x.on: duplicate key"]


def test_a_quoted_key_is_an_unknown_field_by_its_text(tmp_path: Path) -> None:
    spec = tmp_path / "spec.yaml"
    spec.write_text(f'extends: {LIFT}\nlogging:\n  "yes": 1\n')
    exc, _ = timed_error(lambda: load_spec(spec))
    assert exc.errors == [f"{spec}:3:3: logging.yes: unknown key; remove it or check its spelling"]


def test_spec_error_messages_are_single_lines() -> None:
    assert SpecError(["a\nb", "c\r\nd"]).errors == ["a b", "c d"]


@pytest.mark.timeout(60)
def test_cli_alias_bomb_exits_2_with_one_line_fast(tmp_path: Path) -> None:
    """Through the real CLI: a 12-level bomb (9**12 values) is one line, exit 2, < 10 s."""
    bomb = tmp_path / "bomb.yaml"
    bomb.write_text(
        f"extends: {LIFT}\ntask:\n  kwargs:\n"
        + "".join("    " + line + "\n" for line in list_bomb(12).splitlines())
    )
    for args, stream in ((["validate"], "stdout"), (["spec", "show"], "stderr")):
        t0 = time.perf_counter()
        out = subprocess.run(
            [sys.executable, "-m", "maple_cli", *args, str(bomb)],
            cwd=ROOT,
            capture_output=True,
            text=True,
            timeout=10,
        )
        seconds = time.perf_counter() - t0
        text = getattr(out, stream)
        assert out.returncode == 2, out.stdout + out.stderr
        assert "Traceback" not in out.stdout + out.stderr
        lines = text.splitlines()  # spec show prefixes "error: " on stderr
        assert len(lines) == 1 and lines[0].removeprefix("error: ").startswith(f"{bomb}:9:")
        assert "more than 100,000 values" in lines[0]
        assert seconds < 10


def test_validate_file_reports_hostile_files_as_spec_errors(tmp_path: Path) -> None:
    """`maple validate` reads any kind of file: the reader's limits apply before the kind."""
    for case, text in HOSTILE.items():
        bad = tmp_path / f"{case}.yaml"
        bad.write_text(text)
        exc, seconds = timed_error(lambda bad=bad: validate_file(bad))
        one_located_line(exc, str(bad))
        assert seconds < 2.0, case


@pytest.mark.parametrize(
    ("text", "overrides", "expected"),
    [
        ("library: [atomic]\n", [], r"bad\.yaml:2:1: library: Input should be a valid dictionary"),
        ("name: x\n", ["library=.nan"], r"--set library=\.nan: library: Input should be"),
        ("name: x\n", ['library.dirs=["a\\0b"]'], r"library\.dirs\.0: no such folder"),
    ],
)
def test_a_malformed_library_is_a_spec_error(
    tmp_path: Path, text: str, overrides: list[str], expected: str
) -> None:
    """The loader looks into `library` before validation; a wrong shape is still reported."""
    bad = tmp_path / "bad.yaml"
    bad.write_text(f"extends: {LIFT}\n{text}")
    with pytest.raises(SpecError) as info:
        load_spec(bad, overrides=overrides)
    assert re.search(expected, info.value.errors[0]), info.value.errors


def test_text_that_is_not_utf8_is_located() -> None:
    """A --set argument that was not UTF-8 arrives with surrogates: one line, no crash."""
    with pytest.raises(SpecError) as info:
        load_spec(LIFT, overrides=["task.env=\udcff"])
    assert info.value.errors == [
        "--set task.env=\udcff: task.env: the value is not valid YAML "
        "(yaml: the text is not valid UTF-8; write it in UTF-8)"
    ]


def test_a_control_character_after_non_ascii_text_is_located_by_character(
    tmp_path: Path,
) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("a: 1\nbé: \x07\n")
    with pytest.raises(SpecError) as info:
        read_yaml(bad)
    assert info.value.errors == [f"{bad}:2:5: yaml: character #x0007 is not allowed in YAML text"]


def test_a_long_chain_of_parents_is_an_error_not_a_recursion(tmp_path: Path) -> None:
    """Each parent is read in a nested call: the chain is bounded (MAX_PARENTS)."""
    from maple_cli.spec.loader import MAX_PARENTS

    (tmp_path / "p0.yaml").write_text(f"extends: {LIFT}\n")
    for i in range(1, 400):
        (tmp_path / f"p{i}.yaml").write_text(f"extends: p{i - 1}.yaml\n")
    # p{n} -> ... -> p0 -> lift.yaml -> defaults.yaml: n + 3 files, n + 2 parents
    spec = load_spec(tmp_path / f"p{MAX_PARENTS - 2}.yaml")
    assert spec.task.env == "Lift"
    timed_error(lambda: load_spec(tmp_path / f"p{MAX_PARENTS - 1}.yaml"))
    exc, seconds = timed_error(lambda: load_spec(tmp_path / "p399.yaml"))
    assert exc.errors[0].endswith(
        f"extends: more than {MAX_PARENTS} parents in a chain; shorten it"
    )
    assert LOCATED.match(exc.errors[0]) and seconds < 2.0
