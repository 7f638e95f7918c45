"""Hostile but realistic arguments to every command that reads a spec or writes output:
exit 2, one located line on stderr, no traceback, nothing written. And one rule for specs:
what `maple validate` rejects, every command rejects, whatever budget or baseline is merged."""

from __future__ import annotations

import json
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest
from typer.testing import CliRunner

from maple_cli.cli import main

ROOT = Path(__file__).resolve().parents[1]
LIFT = str(ROOT / "specs/lift.yaml")
LIFT_PLAN = str(ROOT / "specs/plans/lift.yaml")


@dataclass
class Result:
    exit_code: int
    stdout: str
    stderr: str
    exception: BaseException | None = None

    @property
    def output(self) -> str:
        return self.stdout + self.stderr


def maple(*args: str) -> Result:
    """The console script's entry point (`main`, which turns usage errors into one line) in
    this process: no interpreter start-up per call."""
    with CliRunner().isolation() as (out, err, _):
        old, sys.argv = sys.argv, ["maple", *args]
        try:
            main()
            code = 0
        except SystemExit as e:
            code = e.code if isinstance(e.code, int) else 1
        except Exception as e:  # noqa: BLE001 - a traceback the user would see
            return Result(1, out.getvalue().decode(), err.getvalue().decode(), e)
        finally:
            sys.argv = old
        return Result(code, out.getvalue().decode(), err.getvalue().decode())


def one_error(r, *needles: str, many: bool = False) -> str:
    """The single error line of a refused command (exit 2, no traceback); with `many`, the
    first of several such lines, one per problem."""
    assert r.exit_code == 2 and r.exception is None, (r.exit_code, r.output, r.exception)
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 or many and lines, r.stderr
    assert all(line.startswith("error: ") for line in lines), r.stderr
    assert "Traceback" not in r.output
    for n in needles:
        assert n in lines[0], lines[0]
    return lines[0]


def files_under(folder: Path) -> set[Path]:
    return {p for p in folder.rglob("*")}


@pytest.fixture
def bad_lr(tmp_path: Path) -> Path:
    """A spec whose own file is invalid; the quick budget's agent.lr would replace the value."""
    spec = tmp_path / "bad_lr.yaml"
    spec.write_text(f"extends: {LIFT}\nname: bad_lr\nagent:\n  lr: -1\n")
    return spec


@pytest.mark.timeout(60)
@pytest.mark.parametrize(
    "command",
    [
        ["run", "--no-progress", "--runs-dir", "RUNS"],
        ["run", "--budget", "paper", "--no-progress", "--runs-dir", "RUNS"],
        ["sweep", "--dry-run", "--baselines", "maple", "--runs-dir", "RUNS"],
        ["sweep", "--dry-run", "--budget", "smoke", "--runs-dir", "RUNS"],
        ["spec", "show"],
        ["spec", "show", "--budget", "paper", "--baseline", "atomic"],
        ["primitives", "--spec"],
        ["rollout", "--plan", LIFT_PLAN, "-n", "1"],
    ],
    ids=lambda c: " ".join(c[:3]),
)
def test_a_file_validate_rejects_is_rejected_by_every_command(
    tmp_path: Path, bad_lr: Path, command: list[str]
) -> None:
    runs = tmp_path / "runs"
    args = [a if a != "RUNS" else str(runs) for a in command]
    head = 2 if args[0] == "spec" else 1
    if args[0] == "primitives":
        args = [*args, str(bad_lr)]
    else:
        args = [*args[:head], str(bad_lr), *args[head:]]
    assert maple("validate", str(bad_lr)).exit_code == 2
    one_error(maple(*args), f"{bad_lr}:4:3: agent.lr")
    assert not runs.exists()


def test_a_set_that_breaks_the_merged_spec_is_rejected_by_a_dry_run(tmp_path: Path) -> None:
    r = maple("sweep", LIFT, "--dry-run", "--set", "agent.lr=-1", "--runs-dir", str(tmp_path))
    one_error(r, "--set agent.lr=-1: agent.lr")


@pytest.mark.parametrize("below", ["", "lift", "lift/maple"])
def test_run_with_a_file_where_the_run_folder_goes_exits_2(tmp_path: Path, below: str) -> None:
    (tmp_path / below).parent.mkdir(parents=True, exist_ok=True)
    blocker = tmp_path / "runs" / below if below else tmp_path / "runs"
    blocker.parent.mkdir(parents=True, exist_ok=True)
    blocker.write_text("not a folder\n")
    before = files_under(tmp_path)
    r = maple("run", LIFT, "--runs-dir", str(tmp_path / "runs"), "--no-progress")
    one_error(r, "--runs-dir", "is a file")
    assert files_under(tmp_path) == before
    assert blocker.read_text() == "not a folder\n"


def test_sweep_with_a_file_where_a_run_folder_goes_exits_2(tmp_path: Path) -> None:
    (tmp_path / "lift").write_text("")
    r = maple("sweep", LIFT, "--dry-run", "--baselines", "maple", "--runs-dir", str(tmp_path))
    one_error(r, f"{tmp_path / 'lift'} is a file")


@pytest.mark.parametrize(
    "args, needle",
    [
        (["--cpus-per-run", "nan"], "--cpus-per-run"),
        (["--gpus-per-run", "inf"], "--gpus-per-run"),
        (["--seeds", "99999999999"], "is above 4294967295"),
        (["--seeds", "4294967295-4294967296"], "is above 4294967295"),
    ],
)
def test_sweep_options_out_of_range_exit_2(tmp_path: Path, args: list[str], needle: str) -> None:
    r = maple(
        "sweep", LIFT, "--dry-run", "--baselines", "maple", "--runs-dir", str(tmp_path), *args
    )
    one_error(r, needle)


@pytest.mark.parametrize(
    "args, needle",
    [
        (["--video", "FILE/x.mp4"], "is a file"),
        (["--video", "DIR.mp4"], "is a folder"),
        (["--video", "x.avi"], "ending in .mp4"),
        (["-n", "100000000"], "--episodes"),
        (["--seed", "4294967295", "-n", "2"], "the last seed passes"),
        (["--seed", "99999999999999999999"], "--seed"),
    ],
)
def test_rollout_options_exit_2_before_anything_runs(
    tmp_path: Path, args: list[str], needle: str
) -> None:
    (tmp_path / "FILE").write_text("")
    (tmp_path / "DIR.mp4").mkdir()
    args = [
        a.replace("FILE", str(tmp_path / "FILE")).replace("DIR", str(tmp_path / "DIR"))
        for a in args
    ]
    before = files_under(tmp_path)
    one_error(maple("rollout", LIFT, "--plan", LIFT_PLAN, *args), needle)
    assert files_under(tmp_path) == before


HOSTILE_FILES = {
    "missing": (None, "no such"),
    "directory": ("dir", "is a directory"),
    "empty": (b"", "empty"),
    "binary": (bytes(range(256)) * 4, ":1:1:"),
    "a list": (b"- a\n- b\n", "expected a mapping"),
    "budgets file": ((ROOT / "specs/budgets.yaml").read_bytes(), "not a task spec"),
}
COMMANDS = {
    "validate": ["validate", "F"],
    "spec show": ["spec", "show", "F"],
    "primitives": ["primitives", "--spec", "F"],
    "run": ["run", "F", "--runs-dir", "RUNS", "--no-progress"],
    "sweep": ["sweep", "F", "--dry-run", "--runs-dir", "RUNS"],
    "rollout spec": ["rollout", "F", "--plan", LIFT_PLAN],
    "rollout plan": ["rollout", LIFT, "--plan", "F"],
}


@pytest.mark.timeout(60)
@pytest.mark.parametrize("kind", sorted(HOSTILE_FILES))
@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_hostile_files_exit_2_in_one_line(tmp_path: Path, command: str, kind: str) -> None:
    content, needle = HOSTILE_FILES[kind]
    many = command == "rollout plan" and kind == "budgets file"  # every wrong key, and no steps
    if many:
        needle = "unknown key"
    if command == "validate" and kind == "budgets file":
        pytest.skip("a budgets file is valid input to validate")
    path = tmp_path / "input.yaml"
    if content == "dir":
        path.mkdir()
    elif content is not None:
        path.write_bytes(content)
    runs = tmp_path / "runs"
    args = [str(path) if a == "F" else str(runs) if a == "RUNS" else a for a in COMMANDS[command]]
    r = maple(*args)
    if command == "validate":  # validate prints its verdicts on stdout, one line per error
        assert r.exit_code == 2 and "Traceback" not in r.output
        lines = r.stdout.strip().splitlines()
        assert lines and all(line.startswith(str(path)) for line in lines), r.stdout
        assert needle in r.stdout or kind == "binary"
    else:
        line = one_error(r, needle, many=many)
        assert str(path) in line
    assert not runs.exists()


def test_a_spec_named_twice_is_swept_once(tmp_path: Path) -> None:
    """Two jobs on one run folder would race; the same file under two names is one spec."""
    r = maple(
        "sweep", LIFT, LIFT, str(Path(LIFT).parent / "." / "lift.yaml"), "--dry-run",
        "--baselines", "maple", "--runs-dir", str(tmp_path), "--json",
    )  # fmt: skip
    assert r.exit_code == 0, r.output
    assert [g["key"] for g in json.loads(r.stdout)["grid"]] == ["lift/maple/seed_0"]


def test_specs_named_twice_keep_their_first_place(tmp_path: Path) -> None:
    door = str(Path(LIFT).parent / "door.yaml")
    r = maple(
        "sweep", door, LIFT, door, "--dry-run", "--baselines", "maple",
        "--runs-dir", str(tmp_path), "--json",
    )  # fmt: skip
    assert r.exit_code == 0, r.output
    keys = [g["key"] for g in json.loads(r.stdout)["grid"]]
    assert keys == ["door/maple/seed_0", "lift/maple/seed_0"]
