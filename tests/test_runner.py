"""The training runner on the toy PAMDP: run folder, determinism, stop/resume, discards."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml
from toy_pamdp import ToyPAMDP

from maple_cli import run_folder as rf
from maple_cli.logging.readers import read_episodes
from maple_cli.run_folder import RunFolderError
from maple_cli.runner import Counters, Runner, TrainingDiverged, checkpoint_counters
from maple_cli.spec.schema import ExperimentSpec

VOLATILE = ("wall_s", "updates_per_s")


def toy_spec(**sections: dict) -> ExperimentSpec:
    data = {
        "name": "toy",
        "task": {"env": "Lift", "horizon": 6, "reward_scale": 1.0},
        "library": {"names": ["miss", "hit"]},
        "agent": {
            "hidden_sizes": [32, 32],
            "batch_size": 64,
            "buffer_size": 5000,
            "lr": 1e-3,
            "tau": 5e-3,
            "max_calls": 6,
            "high_entropy": {"epochs": 0},
        },
        "train": {
            "epochs": 6,
            "warmup_steps": 60,
            "expl_steps_per_epoch": 60,
            "train_steps_per_epoch": 30,
            "checkpoint_every": 2,
        },
        "eval": {"every": 2, "episodes": 5, "final_episodes": 8},
        "device": "cpu",
    }
    for key, value in sections.items():
        data[key] = {**data.get(key, {}), **value}
    return ExperimentSpec.model_validate(data)


def stable(rows: list[dict]) -> list[dict]:
    return [{k: v for k, v in r.items() if k not in VOLATILE} for r in rows]


pytestmark = pytest.mark.usefixtures("one_torch_thread")


def test_run_folder_holds_everything(tmp_path: Path) -> None:
    spec = toy_spec()
    seen: list[dict] = []
    final = Runner(
        spec, tmp_path, budget="toy", command="maple run x", env=ToyPAMDP(), progress=seen.append
    ).run()
    assert final is not None

    info = json.loads((tmp_path / "run.json").read_text())
    for key in (
        "name",
        "task",
        "baseline",
        "seed",
        "budget",
        "version",
        "git_rev",
        "command",
        "status",
        "pid",
        "started",
        "updated",
        "epoch",
        "total_epochs",
        "atomic_steps",
        "error",
    ):
        assert key in info, key
    assert info["status"] == "done" and info["epoch"] == 6 and info["budget"] == "toy"
    assert info["command"] == "maple run x" and info["error"] is None

    saved = ExperimentSpec.model_validate(yaml.safe_load((tmp_path / "spec.yaml").read_text()))
    assert saved == spec

    rows = [json.loads(line) for line in (tmp_path / "metrics.jsonl").read_text().splitlines()]
    assert [r["epoch"] for r in rows] == [2, 4, 6]
    assert [r["episodes"] for r in rows] == [5, 5, 8]
    steps = [r["atomic_steps"] for r in rows]
    assert steps == sorted(steps) and steps[-1] >= 60 + 6 * 60
    for r in rows:
        assert 0 <= r["success_rate"] <= 1 and 0 <= r["reward_norm"] <= 100
        assert r["losses"] and r["alpha_task"] > 0 and r["alpha_param"] > 0
        assert r["updates_per_s"] > 0
    assert rows[-1]["grad_steps"] == 6 * 30

    assert set(final) >= {
        "success_rate",
        "reward_norm",
        "episodes",
        "atomic_steps",
        "sketches",
        "successes",
    }
    assert final["episodes"] == 8 and len(final["sketches"]) == len(final["successes"]) == 8
    assert all(s and set(s) <= {"miss", "hit"} for s in final["sketches"])
    assert final["success_rate"] == rows[-1]["success_rate"]

    ckpt = rf.load_checkpoint(tmp_path)
    assert ckpt["counters"]["epoch"] == 6 and ckpt["buffer"]["size"] > 0
    assert set(ckpt["rng"]) >= {"numpy", "python", "torch", "runner"}
    # the episode logs hold what the run did: the final evaluation's episodes, as final.json
    logged = read_episodes(tmp_path, modes=("eval",))
    assert not logged.warnings
    last = [e for e in logged.episodes if e["epoch"] == 5]  # evaluated before epoch 6 counted
    assert [e["sketch"] for e in last] == final["sketches"]
    assert [e["success"] for e in last] == final["successes"]
    assert sum(e["mode"] == "eval" for e in logged.episodes) == 5 + 5 + 8

    assert seen and {"atomic_steps", "epoch", "last_success", "updates_per_s", "eta_s"} <= set(
        seen[-1]
    )
    assert [p["atomic_steps"] for p in seen] == sorted(p["atomic_steps"] for p in seen)


class RecordingRunner(Runner):
    """A runner that keeps every output of the agent's update, in order."""

    def _build(self) -> None:
        super()._build()
        self.updates: list[dict[str, float]] = []
        update = self.agent.update

        def recorded(batch, epoch):
            out = update(batch, epoch)
            self.updates.append(out)
            return out

        self.agent.update = recorded


def test_metrics_rows_average_the_losses_and_keep_the_last_temperatures(tmp_path: Path) -> None:
    """Each row: every loss (the temperatures' own losses too) averaged over the updates
    since the previous row; the temperatures are the last update's values."""
    spec = toy_spec(train={"epochs": 4}, logging={"mcap": False})
    runner = RecordingRunner(spec, tmp_path, env=ToyPAMDP())
    runner.run()
    rows = rf.MetricsFile(tmp_path / "metrics.jsonl").rows()
    per_row = 2 * spec.train.train_steps_per_epoch  # eval.every = 2
    assert len(rows) == 2 and len(runner.updates) == 2 * per_row
    for i, row in enumerate(rows):
        ups = runner.updates[i * per_row : (i + 1) * per_row]
        assert set(row["losses"]) == set(ups[0]) - {"alpha_task", "alpha_param"}
        for key in ("q1_loss", "q2_loss", "policy_loss", "alpha_task_loss", "alpha_param_loss"):
            assert row["losses"][key] == pytest.approx(np.mean([u[key] for u in ups])), key
        assert row["alpha_task"] == ups[-1]["alpha_task"]
        assert row["alpha_param"] == ups[-1]["alpha_param"]


def test_same_seed_same_metrics_other_seed_differs(tmp_path: Path) -> None:
    runs = []
    for name, seed in (("a", 3), ("b", 3), ("c", 4)):
        spec = toy_spec().model_copy(update={"seed": seed})
        Runner(spec, tmp_path / name, env=ToyPAMDP()).run()
        runs.append(rf.MetricsFile(tmp_path / name / "metrics.jsonl").rows())
    assert stable(runs[0]) == stable(runs[1])
    assert stable(runs[0]) != stable(runs[2])


def stop_run(spec: ExperimentSpec, folder: Path, when) -> None:
    """Run the toy until `when(progress)` holds, then stop it at the next safe point."""
    holder: dict[str, Runner] = {}

    def check(p: dict) -> None:
        if when(p):
            holder["r"].request_stop()

    holder["r"] = Runner(spec, folder, env=ToyPAMDP(), progress=check)
    assert holder["r"].run() is None


@pytest.mark.parametrize("stop_at", [100, 250])
def test_stop_then_resume_equals_uninterrupted(tmp_path: Path, stop_at: int) -> None:
    """A stop at a safe point (warm-up, exploration or training) plus --resume reproduces
    the uninterrupted run exactly: the checkpoint holds everything the run depends on."""
    spec = toy_spec(logging={"mcap": False})
    Runner(spec, tmp_path / "full", env=ToyPAMDP()).run()
    full = rf.MetricsFile(tmp_path / "full" / "metrics.jsonl").rows()

    stop_run(spec, tmp_path / "cut", lambda p: p["atomic_steps"] >= stop_at)
    info = json.loads((tmp_path / "cut" / "run.json").read_text())
    assert info["status"] == "stopped" and info["epoch"] < 6

    final = Runner(spec, tmp_path / "cut", env=ToyPAMDP()).run(resume=True)
    assert final is not None
    assert stable(rf.MetricsFile(tmp_path / "cut" / "metrics.jsonl").rows()) == stable(full)
    assert json.loads((tmp_path / "cut" / "run.json").read_text())["status"] == "done"


class RepeatToy(ToyPAMDP):
    """The toy whose episode ends on the step budget only, as the real tasks' do: `hit`
    can be called twice (3 + 3 steps), so the best return is 2."""

    def step(self, index: int, params: np.ndarray):  # type: ignore[override]
        obs, r, _, info = super().step(index, params)
        return obs, r, bool(info["discard"] or info["steps_used"] >= self.horizon), info


class CountingToy(RepeatToy):
    """The budget-only toy that counts the calls it discarded."""

    def __init__(self) -> None:
        super().__init__()
        self.calls = self.discards = 0

    def step(self, index: int, params: np.ndarray):  # type: ignore[override]
        out = super().step(index, params)
        self.calls += 1
        self.discards += bool(out[3]["discard"])
        return out


def test_discarded_calls_are_not_stored_and_rewards_are_normalised(tmp_path: Path) -> None:
    env = CountingToy()
    runner = Runner(toy_spec(), tmp_path, env=env)
    runner._build()
    results = [runner._episode("train", store=True) for _ in range(40)]
    assert env.discards > 0  # the untrained policy overruns the budget sometimes
    assert runner.buffer.size == env.calls - env.discards == sum(r.calls for r in results)
    # An episode ends only when its budget is spent: a time limit, so even the call that
    # spent it is stored non-terminal and its target bootstraps from next_obs.
    n = runner.buffer.size
    spent = runner.buffer.next_obs[:n, 2] == 1.0  # the toy shows steps_used / horizon
    assert spent.sum() > 0 and not runner.buffer.done[:n].any()
    assert runner._norm(6.0) == pytest.approx(100.0)
    assert max(r.task_reward for r in results) <= 1.0


def test_runner_learns_the_toy_task(tmp_path: Path) -> None:
    spec = toy_spec(
        train={"epochs": 15, "train_steps_per_epoch": 100},
        agent={"lr": 3e-3},
        eval={"every": 15, "final_episodes": 20},
        logging={"mcap": False},
    )
    final = Runner(spec, tmp_path, env=RepeatToy()).run()
    rows = rf.MetricsFile(tmp_path / "metrics.jsonl").rows()
    # the untrained policy scores about 0.3 (and 0 after the first epochs of `miss`)
    assert rows[-1]["return_mean"] > 1.7
    assert sum(s == ["hit", "hit"] for s in final["sketches"]) >= 18
    # the solving prefix: up to the first call that solved the task (only a hit can)
    for sketch, ok, n in zip(final["sketches"], final["successes"], final["solved_calls"],
                             strict=True):  # fmt: skip
        assert (n is not None) == ok
        assert n is None or (1 <= n <= len(sketch) and sketch[n - 1] == "hit")


# ------------------------------------------------------------------ real robosuite Lift
BASELINES = ("maple", "atomic", "flat", "open_loop", "non_atomic", "no_aff", "no_reach", "no_grasp")
SHORT = [
    "task.horizon=60",
    "train.warmup_steps=60",
    "train.expl_steps_per_epoch=60",
    "train.train_steps_per_epoch=5",
    "agent.batch_size=32",
    "agent.hidden_sizes=[64, 64]",
    "logging.atomic_poses=false",
]


@pytest.fixture(scope="module")
def lift_sim():
    """One robosuite Lift shared by every baseline (they differ in library and agent)."""
    from maple_cli.envs import make_robosuite_env
    from maple_cli.spec.loader import load_spec

    spec = load_spec(ROOT / "specs" / "lift.yaml", budget="smoke", overrides=SHORT)
    sim = make_robosuite_env(spec)
    yield sim
    sim.close()


ROOT = Path(__file__).resolve().parents[1]


def lift_run(sim, baseline: str, folder: Path) -> tuple[dict, list[dict], ExperimentSpec]:
    from maple_cli.envs import PrimitiveEnv
    from maple_cli.spec.loader import load_library, load_spec

    spec = load_spec(ROOT / "specs" / "lift.yaml", baseline, "smoke", [*SHORT, "device=cpu"])
    env = PrimitiveEnv(spec, sim, load_library(spec))
    final = Runner(spec, folder, env=env).run()
    return final, rf.MetricsFile(folder / "metrics.jsonl").rows(), spec


def check_lift_run(final: dict, rows: list[dict], spec: ExperimentSpec, folder: Path) -> None:
    (row,) = rows
    assert row["epoch"] == 1 and row["grad_steps"] == 5 and row["atomic_steps"] >= 120
    losses = row["losses"]
    assert {"q1_loss", "q2_loss", "policy_loss", "alpha_task_loss", "alpha_param_loss"} <= set(
        losses
    )
    assert all(np.isfinite(v) for v in losses.values()) and 0 <= row["reward_norm"] <= 100
    assert losses["q1_loss"] != losses["q2_loss"]  # twin critics, initialised apart
    library = set(spec.library.names)
    assert {n for s in final["sketches"] for n in s} <= library
    # the skill maps' widths: one count per call, each call at least one atomic step
    assert [len(s) for s in final["call_steps"]] == [len(s) for s in final["sketches"]]
    assert all(n >= 1 and sum(s) <= spec.task.horizon for s in final["call_steps"] for n in s)
    if spec.baseline == "atomic":
        assert library == {"atomic"}
    if spec.baseline == "non_atomic":
        assert "atomic" not in library and library
    assert json.loads((folder / "run.json").read_text())["status"] == "done"
    assert rf.load_checkpoint(folder)["counters"]["grad_steps"] == 5
    logged = read_episodes(folder, modes=("eval",)).episodes  # the final evaluation's
    assert [e["sketch"] for e in logged] == final["sketches"]
    assert [e["success"] for e in logged] == final["successes"]


@pytest.mark.parametrize("baseline", [b for b in BASELINES if b != "maple"])
def test_each_baseline_runs_an_epoch_on_lift(lift_sim, tmp_path: Path, baseline: str) -> None:
    final, rows, spec = lift_run(lift_sim, baseline, tmp_path)
    assert spec.baseline == baseline
    check_lift_run(final, rows, spec, tmp_path)


def test_lift_maple_same_seed_same_metrics(lift_sim, tmp_path: Path) -> None:
    a, rows_a, spec = lift_run(lift_sim, "maple", tmp_path / "a")
    b, rows_b, _ = lift_run(lift_sim, "maple", tmp_path / "b")
    check_lift_run(a, rows_a, spec, tmp_path / "a")
    assert stable(rows_a) == stable(rows_b)
    assert a["sketches"] == b["sketches"] and a["reward_norm"] == b["reward_norm"]


def test_resume_with_fewer_epochs_finishes_with_a_final_evaluation(tmp_path: Path) -> None:
    spec = toy_spec(logging={"mcap": False})
    stop_run(spec, tmp_path, lambda p: p["epoch"] >= 3)
    shorter = spec.model_copy(update={"train": spec.train.model_copy(update={"epochs": 2})})
    final = Runner(shorter, tmp_path, env=ToyPAMDP()).run(resume=True)
    assert final is not None and final["episodes"] == 8 and final["epoch"] == 3
    assert json.loads((tmp_path / "run.json").read_text())["status"] == "done"


def test_checkpoint_counters_resume_and_other_formats_are_refused(tmp_path: Path) -> None:
    """Counters go into the checkpoint as a plain dict (format 1, as before the dataclass);
    a checkpoint of another format or with counters this runner lacks is a named error
    that writes nothing."""
    old = {  # the dict a format-1 checkpoint holds before its first evaluation
        "atomic_steps": 120, "warmup_steps": 60, "epoch": 1, "epoch_expl_steps": 0,
        "epoch_train_steps": 0, "grad_steps": 30, "transitions": 40, "train_episodes": 20,
        "eval_episodes": 0, "sim_steps": 120, "wall_s": 1.5, "metrics_rows": 0,
        "last_success": None,
        "since_eval": {"loss_sums": {"q1_loss": 3.0}, "updates": 30, "train_s": 0.2,
                       "alphas": {"alpha_task": 0.1}},
    }  # fmt: skip
    c = Counters.from_state_dict(old)
    assert c.epoch == 1 and c.since_eval.updates == 30 and c.since_eval.alphas["alpha_task"] == 0.1
    assert c.last_updates_per_s is None
    assert Counters.from_state_dict(c.state_dict()) == c

    spec = toy_spec(logging={"mcap": False})
    stop_run(spec, tmp_path, lambda p: p["epoch"] >= 1)
    good = rf.load_checkpoint(tmp_path)
    assert isinstance(good["counters"], dict) and good["counters"]["epoch"] >= 1
    for bad, message in [
        ({**good, "format": 2}, "checkpoint format 2, this maple reads 1"),
        ({**good, "counters": {**good["counters"], "episodes_seen": 3}}, "episodes_seen"),
    ]:
        rf.save_checkpoint(tmp_path, bad)
        before = (tmp_path / "run.json").read_bytes()
        with pytest.raises(RunFolderError, match=rf"latest\.pt: damaged \(.*{message}"):
            Runner(spec, tmp_path, env=ToyPAMDP()).run(resume=True)
        assert (tmp_path / "run.json").read_bytes() == before
    rf.save_checkpoint(tmp_path, good)
    assert Runner(spec, tmp_path, env=ToyPAMDP()).run(resume=True) is not None


def test_a_run_whose_temperature_overflows_fails_at_that_epoch(tmp_path: Path) -> None:
    """A task-entropy target no policy can reach (10 log k) and a temperature step of 1 per
    update: log alpha_task passes float32's exp range (~88) within epoch 3's updates (30 per
    epoch), as round 40's did (without the entropy bonus in the target, so Q stays finite).
    The run fails there, naming it, and keeps its epoch-2 checkpoint."""
    agent = {"task_entropy_factor": 10.0, "alpha_lr": 1.0, "backup_entropy": False}
    spec = toy_spec(agent=agent)
    with pytest.raises(TrainingDiverged, match=r"epoch [34]: .*alpha_task"):
        Runner(spec, tmp_path, budget="toy", command="maple run x", env=ToyPAMDP()).run()
    info = json.loads((tmp_path / "run.json").read_text())
    assert info["status"] == "failed" and "TrainingDiverged" in info["error"]
    assert (tmp_path / "error.log").is_file()
    assert checkpoint_counters(tmp_path, rf.load_checkpoint(tmp_path)).epoch == 2
    assert not (tmp_path / "final.json").exists()
