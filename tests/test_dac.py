"""DAC + PPO (the paper's options baseline): its loss terms against hand computations, its
learning on a small option-friendly task, a real Lift run, and kill -9 then resume."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import torch
from kill9 import kill_after_first_checkpoint
from test_runner import toy_spec
from toy_options import TwoGoals
from typer.testing import CliRunner

from maple_cli import run_folder as rf
from maple_cli.agents.dac import DACAgent, gae, log_pi_bar, pi_hat, ppo_loss
from maple_cli.cli import app
from maple_cli.runner import Runner
from maple_cli.spec.schema import AgentSpec

ROOT = Path(__file__).resolve().parents[1]
pytestmark = pytest.mark.usefixtures("one_torch_thread")


def test_pi_hat_keeps_the_previous_option_unless_it_terminates() -> None:
    out = {
        "master": torch.tensor([[0.5, 0.3, 0.2], [0.1, 0.1, 0.8]]),
        "beta": torch.tensor([[0.9, 0.25, 0.5], [0.2, 0.6, 0.4]]),
    }
    got = pi_hat(out, torch.tensor([1, 2]), torch.tensor([False, True]))
    # row 0: o_prev = 1, beta_1 = 0.25: 0.75 on option 1 plus 0.25 x the master policy
    want0 = [0.25 * 0.5, 0.75 + 0.25 * 0.3, 0.25 * 0.2]
    torch.testing.assert_close(got[0], torch.tensor(want0))
    torch.testing.assert_close(got[1], out["master"][1])  # an episode's start: master alone
    torch.testing.assert_close(got.sum(1), torch.ones(2))


def test_gae_by_hand() -> None:
    r, m = np.array([1.0, 0.0, 2.0]), np.array([1.0, 0.0, 1.0])  # the episode ends at t = 1
    v = np.array([0.5, 0.2, 0.1, 0.4])
    adv, ret = gae(r, m, v, gamma=0.9, lam=0.5)
    d2 = 2.0 + 0.9 * 0.4 - 0.1
    d1 = 0.0 - 0.2  # terminal: no bootstrap
    d0 = 1.0 + 0.9 * 0.2 - 0.5
    np.testing.assert_allclose(adv, [d0 + 0.9 * 0.5 * d1, d1, d2])
    np.testing.assert_allclose(ret, [1.0 + 0.9 * 0.0, 0.0, 2.0 + 0.9 * 0.4])


def test_ppo_loss_by_hand() -> None:
    logp = torch.tensor([math.log(0.6), math.log(0.1)])
    old = torch.tensor([math.log(0.4), math.log(0.2)])
    adv, v, ret = torch.tensor([1.0, -2.0]), torch.tensor([0.5, 1.0]), torch.tensor([1.5, 0.0])
    loss, parts = ppo_loss(logp, old, adv, v, ret, clip=0.2, entropy=torch.tensor(0.7),
                           entropy_weight=0.01)  # fmt: skip
    # ratios 1.5 (clipped to 1.2 for A > 0) and 0.5 (clipped to 0.8, the min for A < 0: 0.5 x -2)
    policy = -((1.2 * 1.0) + min(0.5 * -2.0, 0.8 * -2.0)) / 2 - 0.01 * 0.7
    value = 0.5 * ((1.5 - 0.5) ** 2 + (0.0 - 1.0) ** 2) / 2
    assert parts["policy_loss"].item() == pytest.approx(policy)
    assert parts["value_loss"].item() == pytest.approx(value)
    assert loss.item() == pytest.approx(policy + value)


def _agent(seed: int = 0) -> DACAgent:
    spec = AgentSpec(method="dac", dac={"options": 3, "hidden_sizes": [8, 8]})
    agent = DACAgent(5, [2], spec, device="cpu", seed=seed)
    g = torch.Generator().manual_seed(seed + 3)
    with torch.no_grad():  # far from the tiny initial heads, so every term matters
        for p in agent.net.parameters():
            p.copy_(torch.randn(p.shape, generator=g) * 0.5)
    return agent


def test_minibatch_losses_are_the_two_mdps_ppo_terms() -> None:
    agent = _agent()
    g = torch.Generator().manual_seed(1)
    B = 6
    s, a = torch.randn(B, 5, generator=g), torch.randn(B, 2, generator=g)
    o = torch.tensor([0, 1, 2, 1, 0, 2])
    prev = torch.tensor([1, 1, 0, 2, 0, 2])
    init = torch.tensor([True, False, False, False, True, False])
    ph_old = torch.softmax(torch.randn(B, 3, generator=g), -1)
    logp_old, adv, ret = (torch.randn(B, generator=g) for _ in range(3))
    out = agent.net(s)
    for mdp in ("hat", "bar"):
        loss, parts = agent.minibatch_loss(mdp, s, a, o, prev, init, ph_old, logp_old, adv, ret)
        if mdp == "hat":
            master, beta = out["master"].detach().numpy(), out["beta"].detach().numpy()
            b = beta[np.arange(B), prev][:, None]
            ph = np.where(init.numpy()[:, None], master, (1 - b) * np.eye(3)[prev] + b * master)
            logp = np.log(ph[np.arange(B), o])
            v = (ph_old.numpy() * out["q"].detach().numpy()).sum(1)
            ent = -(ph * np.log(ph)).sum(1).mean()
        else:
            mean, std = out["mean"].detach().numpy(), out["std"].detach().numpy()
            mu, sd = mean[np.arange(B), o], std[np.arange(B), o]
            logp = (-0.5 * ((a.numpy() - mu) / sd) ** 2 - np.log(sd) - 0.5 * np.log(2 * np.pi)).sum(
                1
            )
            v = out["q"].detach().numpy()[np.arange(B), o]
            ent = 0.0
        ratio = np.exp(logp - logp_old.numpy())
        obj = np.minimum(ratio * adv.numpy(), np.clip(ratio, 0.8, 1.2) * adv.numpy())
        w = 0.01 if mdp == "hat" else 0.0
        want = -obj.mean() - w * ent + 0.5 * ((ret.numpy() - v) ** 2).mean()
        assert loss.item() == pytest.approx(want, rel=1e-4, abs=1e-5), mdp
    bar = log_pi_bar(out, o, a)
    assert bar.shape == (B,)


def test_dac_learns_the_two_goal_task(tmp_path: Path) -> None:
    spec = toy_spec(
        task={"horizon": 30}, library={"names": ["atomic"]}, affordances={"scale": 0.0},
        agent={"method": "dac", "dac": {"rollout": 512}},
        train={"epochs": 10, "warmup_steps": 0, "expl_steps_per_epoch": 1024,
               "train_steps_per_epoch": 0},
        eval={"every": 5, "episodes": 20, "final_episodes": 40}, logging={"mcap": False},
    ).model_copy(update={"baseline": "dac"})  # fmt: skip
    final = Runner(spec, tmp_path, env=TwoGoals()).run()
    rows = rf.MetricsFile(tmp_path / "metrics.jsonl").rows()
    # untrained, the point wanders: no episode reaches B; trained, it goes A then B
    assert final["success_rate"] >= 0.8 and rows[-1]["return_mean"] > 2.0
    assert {"policy_loss_hat", "value_loss_bar", "entropy_hat", "beta_hat"} <= set(
        rows[-1]["losses"]
    )
    assert rows[-1]["grad_steps"] == 10 * 1024 // 512


LIFT = ["run", "specs/lift.yaml", "--baseline", "dac", "--budget", "smoke", "--no-progress",
        "--set", "task.horizon=40", "--set", "train.epochs=4", "--set", "train.warmup_steps=40",
        "--set", "train.expl_steps_per_epoch=80", "--set", "agent.dac.rollout=60",
        "--set", "eval.every=2", "--set", "eval.episodes=1"]  # fmt: skip


def test_dac_on_real_lift(tmp_path: Path) -> None:
    r = CliRunner().invoke(app, [*LIFT, "--runs-dir", str(tmp_path), "--json"])
    assert r.exit_code == 0, r.output
    folder = tmp_path / "lift" / "dac" / "seed_0"
    rows = rf.MetricsFile(folder / "metrics.jsonl").rows()
    assert [row["epoch"] for row in rows] == [2, 4] and rows[-1]["grad_steps"] >= 5
    assert all(np.isfinite(v) for v in rows[-1]["losses"].values())
    final = json.loads(r.stdout)
    assert {n for sk in final["sketches"] for n in sk} == {"atomic"}
    assert rf.load_checkpoint(folder)["buffer"] is None  # on-policy: no replay buffer


def test_dac_kill_9_then_resume_gives_the_uninterrupted_run(tmp_path: Path) -> None:
    whole = tmp_path / "whole"
    assert CliRunner().invoke(app, [*LIFT, "--runs-dir", str(whole)]).exit_code == 0
    runs = tmp_path / "runs"
    folder = runs / "lift" / "dac" / "seed_0"
    kill_after_first_checkpoint(
        [*LIFT, "--runs-dir", str(runs), "--set", "train.checkpoint_every=1"], folder, 120
    )
    assert rf.load_checkpoint(folder)["counters"]["epoch"] < 4
    r = CliRunner().invoke(app, [*LIFT, "--runs-dir", str(runs), "--resume",
                                 "--set", "train.checkpoint_every=1"])  # fmt: skip
    assert r.exit_code == 0, r.output
    keys = ("epoch", "atomic_steps", "success_rate", "reward_norm", "return_mean", "losses")
    got = [{k: row[k] for k in keys} for row in rf.MetricsFile(folder / "metrics.jsonl").rows()]
    want = [{k: row[k] for k in keys}
            for row in rf.MetricsFile(whole / "lift/dac/seed_0/metrics.jsonl").rows()]  # fmt: skip
    assert got == want


def test_dac_needs_the_atomic_action(tmp_path: Path) -> None:
    r = CliRunner().invoke(app, ["run", "specs/lift.yaml", "--budget", "smoke", "--set",
                                 "agent.method=dac", "--runs-dir", str(tmp_path)])  # fmt: skip
    assert r.exit_code == 2 and "DAC runs on the atomic action alone" in r.stderr, r.output
    assert not any(tmp_path.iterdir())
