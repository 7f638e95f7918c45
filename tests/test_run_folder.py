"""The run folder's rules that the runner, the sweep and the report share: the layout, one
state rule (status + liveness of the pid), and what each of them makes of every state."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from maple_cli import run_folder as rf

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def dead_pid() -> int:
    """The pid of a process that has exited and been reaped."""
    p = subprocess.Popen(["true"])
    p.wait()
    return p.pid


def folder_with(tmp_path: Path, doc: object, name: str = "lift/maple/seed_0") -> Path:
    """A run folder whose run.json is `doc` (a string is written as it is)."""
    folder = tmp_path / name
    folder.mkdir(parents=True)
    text = doc if isinstance(doc, str) else json.dumps(doc)
    (folder / "run.json").write_text(text)
    return folder


def test_layout_round_trips() -> None:
    assert rf.run_key("lift", "flat", 3) == "lift/flat/seed_3"
    parts = Path("runs/x", rf.run_key("door", "open_loop", 12)).parts
    assert rf.parse_run_key(parts) == ("door", "open_loop", "12")
    assert rf.parse_run_key(("runs", "lift", "maple")) is None
    assert rf.parse_run_key(("seed_0",)) is None


def test_one_state_rule(tmp_path: Path, dead_pid: int) -> None:
    cases = {
        "running": {"status": "running", "pid": os.getpid()},
        "killed": {"status": "running", "pid": dead_pid},
        "stopped": {"status": "stopped", "pid": dead_pid},
        "done": {"status": "done", "pid": dead_pid},
        "failed": {"status": "failed", "pid": os.getpid(), "error": "boom"},
    }
    for want, doc in cases.items():
        st = rf.folder_state(folder_with(tmp_path, doc, want))
        assert (st.state, st.info) == (want, doc)
    # a pid that is not an int, or none at all, is not a live process
    for i, pid in enumerate([None, "123", True, -1, 2**40]):
        st = rf.folder_state(folder_with(tmp_path, {"status": "running", "pid": pid}, f"p{i}"))
        assert st.state == "killed", pid
    assert rf.folder_state(folder_with(tmp_path, {"status": 7}, "odd")).state == "unknown"
    assert rf.folder_state(folder_with(tmp_path, {}, "bare")).state == "unknown"
    st = rf.folder_state(folder_with(tmp_path, "{not json", "cut"))
    assert st.state == "unreadable" and st.info is None and "JSONDecodeError" in st.why
    st = rf.folder_state(folder_with(tmp_path, "[1]", "list"))
    assert st.state == "unreadable" and st.why == "not a JSON object"
    assert rf.folder_state(tmp_path / "nothing").state == "absent"
    (tmp_path / "empty").mkdir()
    assert rf.folder_state(tmp_path / "empty").state == "absent"
    (tmp_path / "died").mkdir()
    (tmp_path / "died" / "spec.yaml").write_text("name: lift\n")
    assert rf.folder_state(tmp_path / "died").state == "partial"


def test_a_zombie_is_not_alive(tmp_path: Path) -> None:
    """A child killed but not reaped yet still has its pid: it must count as killed."""
    p = subprocess.Popen([sys.executable, "-c", "pass"])
    try:
        while Path(f"/proc/{p.pid}/stat").read_text().split()[2] != "Z":
            pass
        assert not rf.pid_alive(p.pid)
        folder = folder_with(tmp_path, {"status": "running", "pid": p.pid})
        assert rf.folder_state(folder).state == "killed"
    finally:
        p.wait()


def test_runner_sweep_and_report_read_the_same_states(tmp_path: Path, dead_pid: int) -> None:
    """Each state through each user of the rule: `maple run`'s folder check, the sweep's
    plan, the report's run state."""
    from maple_cli.report.load import load_run
    from maple_cli.sweep.job import run_status

    docs = {
        "running": {"status": "running", "pid": os.getpid() + 0},
        "killed": {"status": "running", "pid": dead_pid},
        "stopped": {"status": "stopped"},
        "done": {"status": "done"},
        "failed": {"status": "failed", "error": "boom"},
        "unknown": {"status": "paused"},
        "unreadable": "{",
    }
    # (check_folder with --resume, sweep state, report state)
    want = {
        "running": ("resume", "running", "running"),  # this very process: the runner's own
        "killed": ("resume", "killed", "killed"),
        "stopped": ("resume", "stopped", "stopped"),
        "done": ("done", "done", "done"),
        "failed": ("resume", "failed", "failed"),
        "unknown": ("resume", "stopped", "unknown"),
        "unreadable": (rf.RunFolderError, "damaged", "unknown"),
    }
    root = tmp_path / "runs"
    for state, doc in docs.items():
        folder = folder_with(root, doc, rf.run_key("lift", state, 0))
        (folder / "spec.yaml").write_text("name: lift\n")
        check, sweep_state, report_state = want[state]
        if check is rf.RunFolderError:
            with pytest.raises(rf.RunFolderError, match="run.json: damaged"):
                rf.check_folder(folder, resume=True)
        else:
            assert rf.check_folder(folder, resume=True) == check, state
        with pytest.raises(rf.RunFolderError):  # a started folder needs --resume
            rf.check_folder(folder, resume=False)
        assert run_status(folder)[0] == sweep_state, state
        run = load_run(folder, root)
        assert run.state == report_state, state
        assert run.label == f"lift/{state}/seed_0"
    issues = {s: " ".join(load_run(root / rf.run_key("lift", s, 0), root).issues) for s in docs}
    assert "stopped at a checkpoint" in issues["stopped"] and "--resume" in issues["stopped"]
    assert "unknown status 'paused'" in issues["unknown"]
    assert "run.json unreadable" in issues["unreadable"]


def test_a_live_run_of_another_process_is_refused(tmp_path: Path) -> None:
    p = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(30)"])
    try:
        folder = folder_with(tmp_path, {"status": "running", "pid": p.pid})
        with pytest.raises(rf.RunFolderError, match=f"process {p.pid} is still running"):
            rf.check_folder(folder, resume=True)
    finally:
        p.kill()
        p.wait()
    (folder / "spec.yaml").write_text("name: lift\n")
    assert rf.check_folder(folder, resume=True) == "resume"  # killed now: resumable


def test_a_started_run_without_its_spec_is_not_resumed(tmp_path: Path) -> None:
    """run.json is written after spec.yaml: a run without it was tampered with, and its
    spec could not be compared with the one asked for."""
    folder = folder_with(tmp_path, {"status": "stopped"})
    with pytest.raises(rf.RunFolderError, match=r"spec\.yaml: damaged \(missing\)"):
        rf.check_folder(folder, resume=True)


def test_fresh_folders(tmp_path: Path) -> None:
    assert rf.check_folder(tmp_path / "new", resume=False) == "fresh"
    with pytest.raises(rf.RunFolderError, match="no run to resume here"):
        rf.check_folder(tmp_path / "new", resume=True)
    (tmp_path / "died").mkdir()
    (tmp_path / "died" / "spec.yaml").write_text("")
    with pytest.raises(rf.RunFolderError, match="exists and is not empty"):
        rf.check_folder(tmp_path / "died", resume=False)
    assert rf.check_folder(tmp_path / "died", resume=True) == "fresh"


def test_the_report_and_the_sweep_load_no_torch() -> None:
    """run_folder is shared with the report and the sweep driver: it must stay light."""
    code = (
        "import sys, maple_cli.run_folder, maple_cli.report.load, maple_cli.sweep.job; "
        "print(sorted(m for m in ('torch', 'robosuite', 'mujoco') if m in sys.modules))"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=60
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]"


def test_a_sweep_blocks_a_damaged_run_folder_instead_of_resuming_it(tmp_path: Path) -> None:
    """run.json that does not parse: `maple run --resume` would refuse it, so the sweep
    says so up front (and does not launch a run that can only fail)."""
    from maple_cli.sweep.engine import plan
    from maple_cli.sweep.grid import expand

    root = tmp_path / "runs"
    grid = expand([ROOT / "specs/lift.yaml"], "maple", "0", "smoke", [])
    folder = root / grid.items[0].run_dir
    folder.mkdir(parents=True)
    (folder / "run.json").write_text("{")
    (step,) = plan(grid, root, resume=True)
    assert step.action == "block"
    assert (
        "run.json is damaged (JSONDecodeError" in step.reason and "delete its folder" in step.reason
    )
