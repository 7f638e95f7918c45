"""The agent end to end on the toy PAMDP: learning, variants, determinism, checkpoints."""

from __future__ import annotations

import io
import math

import numpy as np
import pytest
import torch
import torch.nn.functional as F
from toy_pamdp import ToyPAMDP

from maple_cli.agents import Agent, ReplayBuffer, make_agent
from maple_cli.agents.sac import clamp_logits
from maple_cli.spec.schema import AgentSpec, ExperimentSpec

CPU = torch.device("cpu")


pytestmark = pytest.mark.usefixtures("one_torch_thread")


def _spec(method: str = "maple", **kw) -> AgentSpec:
    base = {
        "method": method, "hidden_sizes": [64, 64], "lr": 1e-3, "batch_size": 128, "tau": 0.01,
        "reward_scale": 5.0, "max_calls": 8, "high_entropy": {"epochs": 0},
    }  # fmt: skip
    return AgentSpec(**{**base, **kw})


def _episode(agent: Agent, env: ToyPAMDP, deterministic: bool, buf: ReplayBuffer | None) -> float:
    obs, call, ret, done = env.reset(), 0, 0.0, False
    while not done:
        a, x = agent.act(obs, call, deterministic)
        assert x.dtype == np.float32 and x.shape == (env.max_param_dim,)
        assert np.all(np.abs(x) <= 1.0)
        next_obs, r, done, info = env.step(a, x)
        if buf is not None and not info["discard"]:
            buf.add(obs, call, a, x, r, next_obs, call + 1, done)
        obs, call, ret = next_obs, call + 1, ret + r
    return ret


def _train(agent: Agent, env, rounds: int, seed: int = 0, goal: float | None = None) -> int:
    """Algorithm 1 in miniature: warm-up, then rounds of (explore, update); with `goal`,
    stop at the first round whose deterministic evaluation beats it. Returns the rounds run."""
    buf = ReplayBuffer(20_000, env.obs_dim, env.max_param_dim, agent.spec.max_calls)
    rng = np.random.default_rng(seed)
    for _ in range(200):
        _episode(agent, env, False, buf)
    for r in range(rounds):
        for _ in range(20):
            _episode(agent, env, False, buf)
        for _ in range(50):
            stats = agent.update(buf.sample(agent.spec.batch_size, rng), r)
            assert all(math.isfinite(v) for v in stats.values())
        if goal is not None and r % 2 == 1 and _eval(agent, env) > goal:
            return r + 1
    return rounds


def _eval(agent: Agent, env, episodes: int = 100) -> float:
    return float(np.mean([_episode(agent, env, True, None) for _ in range(episodes)]))


def test_maple_reaches_the_optimum_on_the_toy_pamdp() -> None:
    env = ToyPAMDP(seed=0)
    agent = make_agent(env.obs_dim, env.param_dims, _spec(), device=CPU, seed=0)
    assert _eval(agent, env, 50) < 0.2  # an untrained agent does not hit
    rounds = _train(agent, env, rounds=30, goal=0.9)
    assert rounds < 30 and _eval(agent, env) > 0.9  # optimum 1.0: `hit` at once, x = target


@pytest.mark.parametrize("method", ["flat", "open_loop"])
def test_baseline_variants_train(method: str) -> None:
    env = ToyPAMDP(seed=1)
    agent = make_agent(env.obs_dim, env.param_dims, _spec(method), device=CPU, seed=0)
    assert agent.heads.n == (1 if method == "flat" else 2)
    before = [p.detach().clone() for p in agent.heads.parameters()]
    _train(agent, env, rounds=2)
    assert any(not torch.equal(a, b) for a, b in zip(before, agent.heads.parameters(), strict=True))


def _force_primitive(agent: Agent, j: int) -> None:
    """Make the task policy pick primitive j whatever the input (last layer: bias only)."""
    c = agent.spec.logits_clamp
    with torch.no_grad():
        agent.task.weights[-1].zero_()
        agent.task.biases[-1].fill_(-c)
        agent.task.biases[-1][..., j] = c


@pytest.mark.parametrize("method", ["flat", "maple"])
def test_flat_draws_x_independently_of_the_primitive(method: str) -> None:
    """Flat: one parameter distribution for every primitive, so the same noise gives the
    same x whichever primitive the task policy picks; MAPLE's x depends on the primitive."""
    env = ToyPAMDP()
    agent = make_agent(env.obs_dim, env.param_dims, _spec(method), device=CPU, seed=0)
    g = torch.Generator().manual_seed(0)
    with torch.no_grad():
        for p in agent.heads.parameters():
            p.copy_(torch.randn(p.shape, generator=g) * 0.5)
    obs = env.reset(seed=3)
    noise = agent.act_gen.get_state()
    xs = {}
    for j in range(agent.k):
        _force_primitive(agent, j)
        for deterministic in (False, True):
            agent.act_gen.set_state(noise)
            a, x = agent.act(obs, 0, deterministic)
            assert a == j
            xs[j, deterministic] = x
    for deterministic in (False, True):
        same = np.array_equal(xs[0, deterministic], xs[1, deterministic])
        assert same == (method == "flat"), deterministic


def test_open_loop_task_policy_ignores_the_observation() -> None:
    env = ToyPAMDP()
    agent = make_agent(env.obs_dim, env.param_dims, _spec("open_loop"), device=CPU, seed=0)
    g = torch.Generator().manual_seed(0)
    with torch.no_grad():
        for p in agent.task.parameters():
            p.copy_(torch.randn(p.shape, generator=g) * 0.3)
    obs = torch.randn(5, env.obs_dim, generator=g)
    same_call = agent._task_logp(obs, torch.full((5,), 2))[0]
    assert torch.allclose(same_call, same_call[:1].expand(5, -1))
    other_call = agent._task_logp(obs, torch.full((5,), 3))[0]
    assert not torch.allclose(same_call, other_call)


class OnlyHit(ToyPAMDP):
    """The toy task with a one-primitive library: the k == 1 (atomic baseline) path."""

    names = ["hit"]
    param_dims = [2]


def test_single_primitive_is_plain_sac() -> None:
    env = OnlyHit(seed=2)
    agent = make_agent(env.obs_dim, env.param_dims, _spec(), device=CPU, seed=0)
    assert agent.task is None
    assert _train(agent, env, rounds=16, goal=0.8) < 16
    stats = agent.update(_one_batch(env), 0)
    assert stats["alpha_task"] == 0.0 and stats["entropy_task"] == 0.0
    assert stats["target_entropy_task"] == 0.0


def _one_batch(env) -> dict[str, torch.Tensor]:
    n = 16
    return {
        "obs": torch.randn(n, env.obs_dim), "next_obs": torch.randn(n, env.obs_dim),
        "call_index": torch.zeros(n, dtype=torch.long),
        "next_call_index": torch.ones(n, dtype=torch.long),
        "action": torch.zeros(n, dtype=torch.long), "params": torch.rand(n, env.max_param_dim),
        "reward": torch.randn(n), "done": torch.zeros(n),
    }  # fmt: skip


def _params(agent: Agent) -> list[torch.Tensor]:
    nets = [agent.task, agent.heads, agent.critic, agent.target]
    out = [p.detach().clone() for net in nets if net is not None for p in net.parameters()]
    return [*out, agent.log_alpha_task.detach().clone(), agent.log_alpha_param.detach().clone()]


def _updates(agent: Agent, n: int, seed: int = 0) -> list[dict[str, float]]:
    env = ToyPAMDP(seed=seed)
    buf = ReplayBuffer(1000, env.obs_dim, env.max_param_dim, agent.spec.max_calls)
    for _ in range(100):
        _episode(agent, env, False, buf)
    rng = np.random.default_rng(seed)
    return [agent.update(buf.sample(64, rng), i) for i in range(n)]


def test_same_seed_same_parameters() -> None:
    env = ToyPAMDP()
    a, b, c = (
        make_agent(env.obs_dim, env.param_dims, _spec(), device=CPU, seed=s) for s in (4, 4, 5)
    )
    sa, sb, sc = _updates(a, 20), _updates(b, 20), _updates(c, 20)
    assert sa == sb
    assert all(torch.equal(x, y) for x, y in zip(_params(a), _params(b), strict=True))
    assert sa != sc


def test_targets_start_as_copies_and_follow_by_polyak() -> None:
    env = ToyPAMDP()
    spec = _spec(tau=0.25)
    agent = make_agent(env.obs_dim, env.param_dims, spec, device=CPU, seed=0)
    for p, t in zip(agent.critic.parameters(), agent.target.parameters(), strict=True):
        assert torch.equal(p, t) and not t.requires_grad
    old_t = [t.detach().clone() for t in agent.target.parameters()]
    agent.update(_one_batch(env), 0)
    for p, t, o in zip(agent.critic.parameters(), agent.target.parameters(), old_t, strict=True):
        torch.testing.assert_close(t, 0.75 * o + 0.25 * p.detach())


def test_state_dict_round_trip_resumes_identically() -> None:
    env = ToyPAMDP()
    a = make_agent(env.obs_dim, env.param_dims, _spec(), device=CPU, seed=1)
    _updates(a, 5)
    blob = io.BytesIO()
    torch.save(a.state_dict(), blob)
    blob.seek(0)
    b = make_agent(env.obs_dim, env.param_dims, _spec(), device=CPU, seed=99)
    b.load_state_dict(torch.load(blob, weights_only=False))
    assert all(torch.equal(x, y) for x, y in zip(_params(a), _params(b), strict=True))
    assert _updates(a, 5, seed=7) == _updates(b, 5, seed=7)  # optimisers and generators too
    assert all(torch.equal(x, y) for x, y in zip(_params(a), _params(b), strict=True))
    other = make_agent(env.obs_dim, [1, 2, 3], _spec(), device=CPU, seed=1)
    with pytest.raises(ValueError, match="checkpoint is for"):
        other.load_state_dict(a.state_dict())


def test_deterministic_action_is_argmax_and_tanh_mean() -> None:
    env = ToyPAMDP()
    agent = make_agent(env.obs_dim, env.param_dims, _spec(), device=CPU, seed=0)
    g = torch.Generator().manual_seed(0)
    with torch.no_grad():
        for p in [*agent.task.parameters(), *agent.heads.parameters()]:
            p.copy_(torch.randn(p.shape, generator=g) * 0.2)
    obs = env.reset(seed=3)
    a, x = agent.act(obs, 0, deterministic=True)
    o = torch.as_tensor(obs).reshape(1, -1)
    assert a == int(agent._task_logp(o, torch.zeros(1, dtype=torch.long))[0].argmax())
    mean = agent.heads(o)[a, 0, : agent.d]
    np.testing.assert_allclose(x, torch.tanh(mean).detach().numpy(), rtol=1e-5)
    draws = {agent.act(obs, 0, deterministic=False)[1].tobytes() for _ in range(5)}
    assert len(draws) == 5


def test_entropy_schedule_high_then_the_targets() -> None:
    spec = ExperimentSpec(
        name="t", task={"env": "Lift"}, library={"names": ["a", "b", "c", "d", "e"]},
        agent={"high_entropy": {"epochs": 3, "param_target": 0.0}},
    )  # fmt: skip
    for epoch in (0, 2, 3, 10):
        t, p = spec.agent.entropy_targets(5, 8, epoch)
        assert t == pytest.approx((0.97 if epoch < 3 else 0.5) * math.log(5))
        assert p == (0.0 if epoch < 3 else -8.0)
    assert spec.agent.entropy_targets(1, 8, 10) == (0.0, -8.0)
    given = spec.agent.model_copy(update={"param_entropy_target": -3.5})
    assert given.entropy_targets(5, 8, 10)[1] == -3.5
    assert given.entropy_targets(5, 8, 2)[1] == 0.0


@pytest.mark.parametrize("alpha_lr", [None, 0.05])
def test_temperatures_start_at_init_alpha_and_step_at_alpha_lr(alpha_lr: float | None) -> None:
    """Adam's first step moves each log-temperature by exactly its learning rate."""
    env = ToyPAMDP()
    spec = _spec(lr=1e-4, alpha_lr=alpha_lr, init_alpha=0.2)
    agent = make_agent(env.obs_dim, env.param_dims, spec, device=CPU, seed=0)
    before = [agent.log_alpha_task.item(), agent.log_alpha_param.item()]
    w_before = agent.critic.w1.detach().clone()
    stats = agent.update(_one_batch(env), 0)
    assert stats["alpha_task"] == pytest.approx(0.2) and stats["alpha_param"] == pytest.approx(0.2)
    step = alpha_lr if alpha_lr is not None else spec.lr
    for log_alpha, b in zip((agent.log_alpha_task, agent.log_alpha_param), before, strict=True):
        assert abs(log_alpha.item() - b) == pytest.approx(step, rel=1e-3)
    # the networks keep lr: the largest first Adam step of a critic weight is lr
    w_step = (agent.critic.w1.detach() - w_before).abs().max().item()
    assert w_step == pytest.approx(spec.lr, rel=1e-2)


def test_masked_critic_is_blind_to_unused_entries_only() -> None:
    """agent.mask_unused_params: Q(s, a, x) does not move when the entries past a's own size
    change (both critic paths, and the target), and does when a used entry changes; off (the
    paper), the padding moves Q. The checkpoint's shapes stay the paper's: a masked agent
    loads an unmasked one's state and then differs only in what the critics see."""
    dims = [3, 1, 0]
    plain = make_agent(4, dims, _spec(), device=CPU, seed=0)
    masked = make_agent(4, dims, _spec(mask_unused_params=True), device=CPU, seed=1)
    masked.load_state_dict(plain.state_dict())
    g = torch.Generator().manual_seed(0)
    obs = torch.randn(5, 4, generator=g)
    x = torch.rand(3, 5, 3, generator=g) * 2 - 1
    for a, dk in enumerate(dims):
        moved = x.clone()
        moved[a, :, dk:] = -moved[a, :, dk:]  # the unused entries only
        act = torch.full((5,), a)
        for agent, blind in ((masked, True), (plain, False)):
            for net in (agent.critic, agent.target):
                q, q2 = net.all_primitives(obs, x)[:, a], net.all_primitives(obs, moved)[:, a]
                one, one2 = net(obs, act, x[a]), net(obs, act, moved[a])
                torch.testing.assert_close(q, one)
                if dk < 3:
                    assert torch.equal(q, q2) == blind and torch.equal(one, one2) == blind
        if dk:
            used = x.clone()
            used[a, :, 0] = -used[a, :, 0]
            assert not torch.equal(masked.critic.all_primitives(obs, x)[:, a],
                                   masked.critic.all_primitives(obs, used)[:, a])  # fmt: skip
    assert masked.state_dict()["critic"].keys() == plain.state_dict()["critic"].keys()


def test_masked_params_entropy_targets_per_used_entry() -> None:
    """With the mask the parameter-entropy target a batch reports is the paper's target x
    d_a / d, weighted by pi_t: a library whose primitives use every entry keeps the paper's."""
    env = ToyPAMDP()
    full = make_agent(env.obs_dim, [2, 2], _spec(mask_unused_params=True), device=CPU, seed=0)
    assert _updates(full, 1)[0]["target_entropy_param"] == pytest.approx(-2.0)
    part = make_agent(env.obs_dim, [2, 0], _spec(mask_unused_params=True), device=CPU, seed=0)
    batch = _one_batch(env)
    out = part.losses(batch, 5, part.draw_noise(len(batch["obs"])))
    pi = part._task_logp(batch["obs"], batch["call_index"])[0].exp()
    assert out["target_entropy_param"].item() == pytest.approx(-2.0 * pi[:, 0].mean().item())


def test_clamp_modes_agree_inside_the_clamp() -> None:
    """Logits within +-c: both modes give the same log pi_t and cut nothing (relative only
    shifts them, which softmax ignores)."""
    g = torch.Generator().manual_seed(0)
    logits = (torch.rand(64, 5, generator=g) * 2 - 1) * 9.9
    (za, cut_a), (zr, cut_r) = (clamp_logits(logits, 10.0, m) for m in ("absolute", "relative"))
    torch.testing.assert_close(F.log_softmax(za, -1), F.log_softmax(zr, -1))
    assert not cut_a.any() and not cut_r.any()


def test_relative_clamp_keeps_the_gradient_the_absolute_one_cuts() -> None:
    """Round 40's raw logits (all past +-10): the absolute clamp cuts every one, its log pi_t
    is uniform over the three at +10 and no gradient reaches any logit; the relative clamp
    cuts only those 20 below the largest, keeps log pi_t >= -20 - log k, and the largest
    two still get a gradient."""
    raw = torch.tensor([[21.7, -15.0, -11.4, 11.2, 41.0]])
    for mode, cut_expected in (("absolute", [1, 1, 1, 1, 1]), ("relative", [0, 1, 1, 1, 0])):
        logits = raw.clone().requires_grad_(True)
        z, cut = clamp_logits(logits, 10.0, mode)
        logp = F.log_softmax(z, -1)
        assert cut.int().tolist() == [cut_expected]
        assert logp.min() >= -20 - math.log(5) - 1e-4
        entropy = -(logp.exp() * logp).sum()
        entropy.backward()
        moved = (logits.grad.abs() > 0).int().tolist()[0]
        assert moved == ([0] * 5 if mode == "absolute" else [1, 0, 0, 0, 1])


@pytest.mark.parametrize("mode", ["absolute", "relative"])
def test_task_network_frozen_past_the_clamp_only_in_absolute_mode(mode: str) -> None:
    """A task network whose logits are all past the clamp (last layer: bias 41 and 21.7):
    the losses report the share cut, and the policy loss's gradient reaches the task
    network in relative mode only."""
    env = ToyPAMDP()
    agent = make_agent(
        env.obs_dim, env.param_dims, _spec(logits_clamp_mode=mode), device=CPU, seed=0
    )
    with torch.no_grad():
        agent.task.weights[-1].zero_()
        agent.task.biases[-1].copy_(torch.tensor([41.0, 21.7]))
    batch = _one_batch(env)
    out = agent.losses(batch, 5, agent.draw_noise(len(batch["obs"])))
    assert out["task_logits_clamped"].item() == (1.0 if mode == "absolute" else 0.0)
    out["policy_loss"].backward()
    grad = sum(p.grad.abs().sum() for p in agent.task.parameters() if p.grad is not None)
    assert (grad > 0) == (mode == "relative")
