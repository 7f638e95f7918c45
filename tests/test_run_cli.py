"""`maple run` as a user meets it: refusals, bad input, exit codes, --json on real Lift."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
from test_runner import toy_spec
from toy_pamdp import ToyPAMDP
from typer.testing import CliRunner

from maple_cli.cli import app
from maple_cli.runner import Runner

ROOT = Path(__file__).resolve().parents[1]


def maple_in_process(*args: str):
    """The CLI in this process (no interpreter start-up): exit code and stderr."""
    return CliRunner().invoke(app, list(args))


def maple(*args: str, timeout: float = 120) -> subprocess.CompletedProcess:
    env = {**os.environ, "MUJOCO_GL": "egl", "OMP_NUM_THREADS": "1"}
    return subprocess.run(
        [sys.executable, "-m", "maple_cli", *args],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=timeout,
        env=env,
    )


def finished_toy_run(runs: Path, name: str = "lift", seed: int = 0) -> Path:
    """A finished run folder where `maple run specs/lift.yaml` would write."""
    spec = toy_spec(train={"epochs": 1}, eval={"every": 1, "final_episodes": 2})
    spec = spec.model_copy(update={"name": name, "seed": seed})
    folder = runs / name / "maple" / f"seed_{seed}"
    Runner(spec, folder, env=ToyPAMDP()).run()
    return folder


def test_refuses_a_finished_run_folder(tmp_path: Path) -> None:
    folder = finished_toy_run(tmp_path)
    before = (folder / "metrics.jsonl").read_text()
    out = maple("run", "specs/lift.yaml", "--runs-dir", str(tmp_path), "--no-progress")
    assert out.returncode == 2, out.stderr
    assert "already finished" in out.stderr and "--resume" in out.stderr
    assert "Traceback" not in out.stderr
    assert (folder / "metrics.jsonl").read_text() == before


def test_resume_refuses_a_different_spec(tmp_path: Path) -> None:
    finished_toy_run(tmp_path)
    out = maple_in_process("run", "specs/lift.yaml", "--runs-dir", str(tmp_path), "--resume")
    assert out.exit_code == 2 and "different spec" in out.stderr, out.stderr


def test_bad_spec_exits_2_with_file_line(tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text(
        f"extends: {ROOT / 'specs' / 'defaults.yaml'}\nname: bad\ntask:\n  env: Lift\n"
        "agent:\n  gamma: 2.0\n"
    )
    out = maple("run", str(bad), "--runs-dir", str(tmp_path / "runs"))
    assert out.returncode == 2
    assert f"{bad}:6:" in out.stderr and "agent.gamma" in out.stderr, out.stderr
    assert "Traceback" not in out.stderr
    assert not (tmp_path / "runs").exists()

    out = maple_in_process(
        "run", "specs/lift.yaml", "--budget", "nope", "--runs-dir", str(tmp_path)
    )
    assert out.exit_code == 2 and "unknown budget 'nope'" in out.stderr, out.stderr
    out = maple_in_process(
        "run", "specs/lift.yaml", "--set", "agent.lr=-1", "--runs-dir", str(tmp_path)
    )
    assert out.exit_code == 2 and "--set agent.lr=-1" in out.stderr, out.stderr
    assert not (tmp_path / "lift").exists()


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ("task.env=NoSuchTask", "--set task.env=NoSuchTask: task.env: unknown task 'NoSuch"),
        ("task.module=no_such_mod_xyz", "task.module: cannot import 'no_such_mod_xyz'"),
    ],
)
def test_spec_errors_found_by_the_task_exit_2_and_write_nothing(
    tmp_path: Path, override: str, message: str
) -> None:
    """Errors only the environment build can see are still spec errors: exit 2, no folder."""
    out = maple_in_process(
        "run", "specs/lift.yaml", "--set", override, "--runs-dir", str(tmp_path), "--no-progress"
    )
    assert out.exit_code == 2 and isinstance(out.exception, SystemExit), out.stderr
    assert message in out.stderr, out.stderr
    assert list(tmp_path.iterdir()) == []


def test_a_crash_while_building_the_task_is_recorded(tmp_path: Path) -> None:
    """Not bad input the checks know: a runtime failure, with its traceback in error.log."""
    import json

    out = maple_in_process(
        "run", "specs/lift.yaml", "--set", "task.kwargs.table_full_size=5",
        "--runs-dir", str(tmp_path), "--no-progress",
    )  # fmt: skip
    folder = tmp_path / "lift" / "maple" / "seed_0"
    assert out.exit_code == 1, out.stderr
    assert f"(traceback in {folder / 'error.log'})" in out.stderr, out.stderr
    assert json.loads((folder / "run.json").read_text())["status"] == "failed"
    assert "Traceback" in (folder / "error.log").read_text()


@pytest.mark.parametrize(
    ("damage", "message"),
    [
        (("spec.yaml", "a: ["), "spec.yaml: damaged (YAML at 2:1:"),
        (
            ("spec.yaml", "a: &x [*x]\n"),
            "spec.yaml: damaged (YAML at 1:8: alias *x refers to the value that contains it",
        ),
        (("spec.yaml", "name: 3\n"), "spec.yaml: damaged (ValidationError"),
        (("run.json", "[1]"), "run.json: damaged (not a JSON object)"),
        (("run.json", '{"status": "do'), "run.json: damaged (JSONDecodeError"),
    ],
)
def test_resume_of_a_damaged_run_folder_names_the_file(
    tmp_path: Path, damage: tuple[str, str], message: str
) -> None:
    folder = finished_toy_run(tmp_path)
    name, text = damage
    (folder / name).write_text(text)
    out = maple_in_process("run", "specs/lift.yaml", "--runs-dir", str(tmp_path), "--resume")
    assert out.exit_code == 2, out.stderr
    assert message in out.stderr and "delete its folder" in out.stderr, out.stderr
    assert (folder / name).read_text() == text


def test_resume_of_a_damaged_checkpoint_names_it(tmp_path: Path) -> None:
    import json

    from maple_cli.run_folder import RunFolderError

    folder = finished_toy_run(tmp_path)
    info = json.loads((folder / "run.json").read_text())
    (folder / "run.json").write_text(json.dumps({**info, "status": "stopped"}))
    ckpt = folder / "checkpoints" / "latest.pt"
    ckpt.write_bytes(ckpt.read_bytes()[:1000])
    spec = toy_spec(train={"epochs": 1}, eval={"every": 1, "final_episodes": 2})
    spec = spec.model_copy(update={"name": "lift", "seed": 0})
    with pytest.raises(RunFolderError, match=r"latest\.pt: damaged \(RuntimeError"):
        Runner(spec, folder, env=ToyPAMDP()).run(resume=True)


def test_resume_without_a_run_is_refused(tmp_path: Path) -> None:
    out = maple_in_process("run", "specs/lift.yaml", "--runs-dir", str(tmp_path), "--resume")
    assert out.exit_code == 2 and "no run to resume here" in out.stderr, out.stderr
    assert list(tmp_path.iterdir()) == []


def test_usage_errors_are_one_line() -> None:
    out = maple("run", "specs/lift.yaml", "--seed", "abc")
    assert out.returncode == 2
    lines = [ln for ln in out.stderr.splitlines() if ln.startswith("error:")]
    assert lines == [
        "error: Invalid value for '--seed': Input should be a valid integer, unable to parse "
        "string as an integer (see `maple run --help`)"
    ], out.stderr
    assert "Traceback" not in out.stderr and "╭" not in out.stderr
