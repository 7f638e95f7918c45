"""`maple sweep` end to end: real `maple run` processes with tiny budgets, local and Ray.

Each run is a real training process on real robosuite tasks (Lift, Stack), shrunk by the
smoke budget and --set overrides to a few seconds; a grid of 2 x 2 x 2 runs on the local
pool, and again as Ray tasks on a real local Ray cluster that the test starts and the
sweep joins with --address.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
LIFT, STACK = str(ROOT / "specs/lift.yaml"), str(ROOT / "specs/stack.yaml")
TINY = [
    "--budget", "smoke",
    "--set", "task.horizon=10",
    "--set", "train.warmup_steps=10",
    "--set", "train.expl_steps_per_epoch=10",
    "--set", "train.train_steps_per_epoch=2",
    "--set", "agent.batch_size=8",
    "--set", "agent.buffer_size=1000",
    "--set", "eval.episodes=1",
    "--set", "eval.final_episodes=1",
    "--set", "logging.mcap=false",
    "--set", "device=cpu",
]  # fmt: skip
GRID = [LIFT, STACK, "--baselines", "maple,atomic", "--seeds", "0-1", "--workers", "2"]
KEYS = {f"{t}/{b}/seed_{s}" for t in ("lift", "stack") for b in ("maple", "atomic") for s in (0, 1)}


def sweep(*args: str, timeout: float = 400, **env_vars: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "MUJOCO_GL": "egl", "COLUMNS": "200", **env_vars}
    return subprocess.run(
        [sys.executable, "-m", "maple_cli", "sweep", *args],
        cwd=ROOT, capture_output=True, text=True, timeout=timeout, env=env,
    )  # fmt: skip


def manifest(runs: Path) -> dict[str, dict]:
    return {e["key"]: e for e in json.loads((runs / "sweep.json").read_text())["grid"]}


def run_json(runs: Path, key: str) -> dict:
    return json.loads((runs / key / "run.json").read_text())


def test_dry_run_json_lists_the_grid(tmp_path: Path) -> None:
    res = sweep(
        *GRID, "--runs-dir", str(tmp_path), "--dry-run", "--json", "--cpus-per-run", "2", *TINY
    )
    assert res.returncode == 0, res.stderr
    doc = json.loads(res.stdout)
    assert {r["key"] for r in doc["grid"]} == KEYS
    assert doc["total"] == doc["to_launch"] == 8
    r = next(r for r in doc["grid"] if r["key"] == "stack/atomic/seed_1")
    assert (r["task"], r["action"]) == ("Stack", "run")
    assert r["command"][1:4] == ["-m", "maple_cli", "run"]
    cmd = " ".join(r["command"])
    assert (
        "--baseline atomic --seed 1" in cmd
        and "--budget smoke" in cmd
        and "--set task.horizon=10" in cmd
        and "--threads 2" in cmd  # the run's torch uses the CPUs it holds
    )
    assert not any(tmp_path.iterdir()), "a dry run writes nothing"

    # No SPECS: every task spec of specs/, the paper grid (8 tasks x (6 methods + 3
    # ablations) x 5 seeds).
    res = sweep("--seeds", "0-4", "--dry-run", "--json", "--runs-dir", str(tmp_path))
    assert res.returncode == 0, res.stderr
    doc = json.loads(res.stdout)
    tasks = sorted(p.stem for p in (ROOT / "specs").glob("*.yaml"))
    tasks = [t for t in tasks if t not in ("defaults", "baselines", "budgets")]
    assert doc["baselines"] == [
        "maple", "atomic", "flat", "open_loop", "dac", "non_atomic", "no_aff", "no_reach",
        "no_grasp",
    ]  # fmt: skip
    assert doc["total"] == len(tasks) * 9 * 5 == 360


@pytest.mark.parametrize(
    "args, message",
    [
        (["--baselines", "maple,nope"], "unknown baseline 'nope'"),
        (["--seeds", "0-x"], "--seeds '0-x'"),
        (["--seeds", "3-1"], "is empty"),
        (["--seeds", "0-1000000"], "more than 10000 seeds"),
        (["--set", "agent.nope=1"], "agent.nope: unknown key"),
        (["--backend", "slurm"], "choose local or ray"),
        (["--backend", "ray", "--address", "127.0.0.1:1"], "no Ray cluster answers there"),
    ],
)
def test_bad_input_exits_2(args: list[str], message: str, tmp_path: Path) -> None:
    res = sweep(LIFT, "--runs-dir", str(tmp_path), *args)
    assert res.returncode == 2, res.stderr
    assert message in res.stderr and "Traceback" not in res.stderr
    assert not (tmp_path / "sweep.json").exists()


def test_runs_dir_that_is_a_file_exits_2(tmp_path: Path) -> None:
    (tmp_path / "afile").write_text("")
    res = sweep(LIFT, "--runs-dir", str(tmp_path / "afile"), "--dry-run")
    assert res.returncode == 2 and "is a file; give a folder" in res.stderr, res.stderr


def test_missing_spec_exits_2(tmp_path: Path) -> None:
    res = sweep(str(tmp_path / "nope.yaml"), "--runs-dir", str(tmp_path))
    assert res.returncode == 2 and "no such spec file" in res.stderr, res.stderr


def test_demos_sweep_labels_its_runs_and_checks_plans(tmp_path: Path) -> None:
    """--demos: each run starts with its task's plan (specs/plans/<spec>.yaml) and is
    labelled <baseline>_demos; a baseline whose library cannot run the plan, or a spec
    without a plan, is refused before anything starts."""
    runs = tmp_path / "runs"
    res = sweep(LIFT, "--baselines", "maple", "--demos", "--runs-dir", str(runs), *TINY,
                "--set", "train.demos.episodes=2")  # fmt: skip
    assert res.returncode == 0, res.stderr[-3000:]
    (e,) = manifest(runs).values()
    assert e["key"] == "lift/maple_demos/seed_0" and e["state"] == "done"
    assert e["demos"] == str(ROOT / "specs/plans/lift.yaml")
    assert json.loads((runs / "sweep.json").read_text())["demos"] is True
    folder = runs / "lift/maple_demos/seed_0"
    assert run_json(runs, e["key"])["baseline"] == "maple_demos"
    spec = (folder / "spec.yaml").read_text()
    assert "specs/plans/lift.yaml" in spec and "episodes: 2" in spec

    res = sweep(LIFT, "--baselines", "maple,atomic", "--demos", "--dry-run",
                "--runs-dir", str(tmp_path / "r2"))  # fmt: skip
    assert res.returncode == 2 and "Traceback" not in res.stderr
    assert "--demos with baseline 'atomic'" in res.stderr and "leave 'atomic' out" in res.stderr
    bare = tmp_path / "specs"
    bare.mkdir()
    (bare / "lift.yaml").write_text(f"extends: {ROOT / 'specs/lift.yaml'}\n")
    res = sweep(str(bare / "lift.yaml"), "--demos", "--runs-dir", str(tmp_path / "r3"))
    assert res.returncode == 2 and "Traceback" not in res.stderr
    assert f"--demos needs its scripted plan at {bare / 'plans/lift.yaml'}" in res.stderr
    assert not (tmp_path / "r3").exists()


def test_local_sweep_then_skips_finished_then_resumes_killed(tmp_path: Path) -> None:
    runs = tmp_path / "runs"
    t0 = time.time()
    res = sweep(*GRID, "--runs-dir", str(runs), *TINY)
    first_s = time.time() - t0
    assert res.returncode == 0, res.stderr[-3000:]
    m = manifest(runs)
    assert set(m) == KEYS
    for key, e in m.items():
        assert e["state"] == "done" and e["wall_s"] > 0 and e["returncode"] == 0, e
        assert run_json(runs, key)["status"] == "done"
        assert (runs / key / "final.json").is_file()
        log = (runs / e["log"]).read_text()
        assert "maple_cli run" in log and f"--seed {e['seed']}" in log
    assert json.loads((runs / "sweep.json").read_text())["summary"]["done"] == 8

    # Second invocation: everything finished earlier, nothing relaunched.
    stamps = {k: (runs / k / "run.json").stat().st_mtime_ns for k in KEYS}
    t0 = time.time()
    res = sweep(*GRID, "--runs-dir", str(runs), *TINY)
    assert res.returncode == 0, res.stderr
    assert "8 of 8 runs finished earlier, skipped" in res.stderr
    assert {k: (runs / k / "run.json").stat().st_mtime_ns for k in KEYS} == stamps
    assert time.time() - t0 < first_s / 2
    assert all(e["state"] == "done" and e["wall_s"] > 0 for e in manifest(runs).values())

    # A run killed mid-way leaves run.json at status running with a dead pid: blocked
    # without --resume (exit 1, named), continued with it.
    key = "stack/maple/seed_1"
    dead = subprocess.Popen(["true"])
    dead.wait()
    doc = run_json(runs, key)
    (runs / key / "run.json").write_text(json.dumps({**doc, "status": "running", "pid": dead.pid}))
    res = sweep(*GRID, "--runs-dir", str(runs), *TINY)
    assert res.returncode == 1
    assert f"{key}: killed earlier (pid {dead.pid} is gone); pass --resume" in res.stderr
    assert manifest(runs)[key]["state"] == "failed"
    res = sweep(*GRID, "--runs-dir", str(runs), "--resume", *TINY)
    assert res.returncode == 0, res.stderr[-3000:]
    assert run_json(runs, key)["status"] == "done"
    assert manifest(runs)[key]["state"] == "done"
    assert "--resume" in (runs / manifest(runs)[key]["log"]).read_text()


BROKEN_TASK = """
from maple_cli.envs.tasks import MapleLift


class BrokenLift(MapleLift):
    def _load_model(self):
        raise RuntimeError("BrokenLift cannot build its model")
"""


def test_failing_run_does_not_stop_the_others(tmp_path: Path) -> None:
    """A spec that validates (the task exists) but whose run crashes while building it."""
    (tmp_path / "broken_task.py").write_text(BROKEN_TASK)
    broken = tmp_path / "broken.yaml"
    broken.write_text(
        f"extends: {LIFT}\nname: broken\ntask: {{env: BrokenLift, module: broken_task}}\n"
    )
    runs = tmp_path / "runs"
    res = sweep(str(broken), LIFT, "--baselines", "maple", "--seeds", "0", "--workers", "2",
                "--runs-dir", str(runs), *TINY, PYTHONPATH=str(tmp_path))  # fmt: skip
    assert res.returncode == 1, res.stderr
    m = manifest(runs)
    assert m["lift/maple/seed_0"]["state"] == "done"
    bad = m["broken/maple/seed_0"]
    assert bad["state"] == "failed" and bad["returncode"] not in (0, None) and bad["error"]
    assert "BrokenLift cannot build its model" in bad["error"], bad["error"]
    log = runs / bad["log"]
    assert log.is_file()
    line = next(ln for ln in res.stderr.splitlines() if ln.startswith("not finished"))
    assert "broken/maple/seed_0" in line and str(log) in line
    assert "Traceback" not in res.stderr


@pytest.fixture()
def ray_cluster():
    ray = pytest.importorskip("ray")
    ctx = ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        yield ctx.address_info["gcs_address"]
    finally:
        ray.shutdown()


@pytest.mark.timeout(900)  # Ray nices its workers: under load a tiny run took ~380 s
def test_ray_sweep_on_a_real_local_cluster(ray_cluster: str, tmp_path: Path) -> None:
    """One spec, two seeds, two workers: one round of runs, since Ray nices its workers and
    on a machine busy with two training runs each tiny run took 230-380 s (a grid of four
    took two rounds and overran the timeout)."""
    runs = tmp_path / "runs"
    grid = [LIFT, "--baselines", "maple", "--seeds", "0-1", "--workers", "2"]
    res = sweep(*grid, "--backend", "ray", "--address", ray_cluster, "--runs-dir", str(runs),
                *TINY, timeout=800)  # fmt: skip
    assert res.returncode == 0, res.stderr[-3000:]
    doc = json.loads((runs / "sweep.json").read_text())
    assert doc["backend"] == "ray" and doc["summary"]["done"] == 2
    for key, e in manifest(runs).items():
        assert e["state"] == "done" and e["host"], e
        assert run_json(runs, key)["status"] == "done"


def test_plan_decides_from_the_run_folders(tmp_path: Path) -> None:
    """The decision table on hand-written run folders: the states `maple run` leaves."""
    from maple_cli.sweep import expand, plan

    grid = expand([Path(LIFT)], "maple", "0-6")
    dead = subprocess.Popen(["true"])
    dead.wait()
    states = {
        0: {"status": "done"},
        1: {"status": "running", "pid": os.getpid()},
        2: {"status": "running", "pid": dead.pid},
        3: {"status": "stopped", "pid": dead.pid},
        4: {"status": "failed", "error": "boom"},
        5: None,  # files but no run.json: died at start
        6: "absent",
    }
    for seed, doc in states.items():
        folder = tmp_path / f"lift/maple/seed_{seed}"
        if doc == "absent":
            continue
        folder.mkdir(parents=True)
        if doc is None:
            (folder / "spec.yaml").write_text("name: lift\n")
        else:
            (folder / "run.json").write_text(json.dumps(doc))
    got = {s.item.seed: (s.action, s.reason) for s in plan(grid, tmp_path, resume=False)}
    assert [got[i][0] for i in range(7)] == ["skip", "block", "block", "block", "block",
                                             "block", "run"]  # fmt: skip
    assert "already running" in got[1][1] and "pass --resume" in got[2][1]
    assert "boom" in got[4][1]
    resumed = {s.item.seed: s.action for s in plan(grid, tmp_path, resume=True)}
    assert [resumed[i] for i in range(7)] == ["skip", "block", "resume", "resume", "resume",
                                              "resume", "run"]  # fmt: skip
