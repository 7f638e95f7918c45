"""The agent's losses against an independent numpy computation of the formulas.

The numpy side evaluates every network naively (concatenated critic input, each head on its
own, float64) from the agent's weights and the same noise, so it shares no code path with
the batched implementation it checks.
"""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest
import torch

from maple_cli.agents import make_agent
from maple_cli.spec.schema import AgentSpec

OBS, B = 3, 6


pytestmark = pytest.mark.usefixtures("one_torch_thread")


REWARD_MAX = 0.05
"""The task's largest call reward given to the agents: small, so that clip_target bites."""


def _mlp(
    ws: list[np.ndarray], bs: list[np.ndarray], x: np.ndarray, layer_norm: bool = False
) -> np.ndarray:
    for i, (w, b) in enumerate(zip(ws, bs, strict=True)):
        x = x @ w + b
        if i < len(ws) - 1:
            if layer_norm:  # standardise each row: no learned scale or shift
                mu, var = x.mean(-1, keepdims=True), x.var(-1, keepdims=True)
                x = (x - mu) / np.sqrt(var + 1e-5)
            x = np.maximum(x, 0.0)
    return x


def _net(stacked, j: int) -> tuple[list[np.ndarray], list[np.ndarray]]:
    ws = [w[j].detach().double().numpy() for w in stacked.weights]
    bs = [b[j, 0].detach().double().numpy() for b in stacked.biases]
    return ws, bs


def _q(agent, c, e: int, obs, onehot, x) -> np.ndarray:
    """Critic e of the twin critic c (the agent's critic or its target) on (s, a, x)."""
    ws, bs = _net(c.rest, e)
    ws = [c.w1[e].detach().double().numpy(), *ws]
    bs = [c.b1[e, 0].detach().double().numpy(), *bs]
    inp = np.concatenate([obs, onehot, x], axis=1)
    return _mlp(ws, bs, inp, agent.spec.critic_layer_norm)[:, 0]


def _critic(agent, e: int, obs, onehot, x) -> np.ndarray:
    return _q(agent, agent.critic, e, obs, onehot, x)


def _target(agent, e: int, obs, onehot, x) -> np.ndarray:
    return _q(agent, agent.target, e, obs, onehot, x)


def _log_softmax(z: np.ndarray) -> np.ndarray:
    z = z - z.max(axis=1, keepdims=True)
    return z - np.log(np.exp(z).sum(axis=1, keepdims=True))


def _tanh_gauss(
    out: np.ndarray, eps: np.ndarray, d: int, bounds, used: int | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """x and log pi(x), the log-probability over the first `used` entries (None: all d)."""
    mean, log_std = out[:, :d], np.clip(out[:, d:], *bounds)
    std = np.exp(log_std)
    u = mean + std * eps
    normal = -0.5 * ((u - mean) / std) ** 2 - np.log(std) - 0.5 * math.log(2 * math.pi)
    per_entry = normal - np.log(1.0 - np.tanh(u) ** 2)
    return np.tanh(u), per_entry[:, :used].sum(1)


def numpy_losses(agent, batch: dict, noise: dict, epoch: int) -> dict[str, float]:
    """MAPLE's losses, written out from the formulas (reference notes section 6)."""
    s, k, d = agent.spec, agent.k, agent.d
    nb = {
        key: v.double().numpy() if v.is_floating_point() else v.numpy() for key, v in batch.items()
    }
    nz = {key: v.double().numpy() for key, v in noise.items()}
    obs, next_obs = nb["obs"], nb["next_obs"]
    alpha_t = math.exp(agent.log_alpha_task.item())
    alpha_p = math.exp(agent.log_alpha_param.item())
    high = epoch < s.high_entropy.epochs
    tgt_t = (s.high_entropy.task_factor if high else s.task_entropy_factor) * math.log(k)
    tgt_t = tgt_t if k > 1 else 0.0
    tgt_p = s.high_entropy.param_target if high else -float(d)

    def task_logits(o, call):
        inp = np.eye(s.max_calls)[call] if s.method == "open_loop" else o
        return _mlp(*_net(agent.task, 0), inp)

    def clamped(o, call):  # (the clamped logits, which raw ones the clamp cut)
        logits, c = task_logits(o, call), s.logits_clamp
        if s.logits_clamp_mode == "relative":  # less the largest, floored at -2c
            rel = logits - logits.max(1, keepdims=True)
            return np.maximum(rel, -2 * c), rel < -2 * c
        return np.clip(logits, -c, c), np.abs(logits) > c

    def task_logp(o, call):
        if k == 1:
            return np.zeros((o.shape[0], 1))
        return _log_softmax(clamped(o, call)[0])

    def clamped_share(o, call):
        return float(clamped(o, call)[1].mean())

    def head(j):
        return 0 if s.method == "flat" else j

    # agent.mask_unused_params: the critics see primitive j's first dims[j] entries only, its
    # head's log-probability counts those (not a shared head's), and its entropy target is
    # the parameter target x dims[j] / d
    masked = s.mask_unused_params
    dims = agent.param_dims if masked else [d] * k
    seen = (np.arange(d) < np.array(dims)[:, None]).astype(float)  # [k, d]

    def used(j):
        return dims[j] if masked and s.method != "flat" else None

    def tgt_p_of(j):
        return tgt_p * (used(j) if used(j) is not None else d) / d

    # critic target: one a' ~ pi_t(.|s') by inverse CDF of next_u, x' from head a'
    # (a fixed sketch: a' is the walk's, stored in the transition, and log pi_t(a'|s') = 0)
    nlp = task_logp(next_obs, nb["next_call_index"])
    cdf = np.cumsum(np.exp(nlp), axis=1)
    a2 = np.minimum((cdf < nz["next_u"][:, None]).sum(1), k - 1)
    if agent.fixed_sketch:
        a2 = np.maximum(nb["next_action"], 0)
        nlp = np.zeros((B, k))
    x2 = np.zeros((B, d))
    lp2 = np.zeros(B)
    for r in range(B):
        out = _mlp(*_net(agent.heads, head(a2[r])), next_obs[r : r + 1])
        xr, lpr = _tanh_gauss(out, nz["next_eps"][r : r + 1], d, s.log_std_bounds, used(a2[r]))
        x2[r], lp2[r] = xr[0] * seen[a2[r]], lpr[0]
    oh2 = np.eye(k)[a2]
    n = agent.spec.n_critics  # every use takes the min over all n critics
    q_next = np.min([_target(agent, e, next_obs, oh2, x2) for e in range(n)], axis=0)
    soft_v = q_next
    if s.backup_entropy:
        soft_v = soft_v - alpha_t * nlp[np.arange(B), a2] - alpha_p * lp2
    y = s.reward_scale * nb["reward"] + (1 - nb["done"]) * s.gamma * soft_v
    if s.clip_target:
        y = np.minimum(y, s.reward_scale * REWARD_MAX / (1 - s.gamma))
    oh = np.eye(k)[nb["action"]]
    x = nb["params"] * seen[nb["action"]]
    qs = [_critic(agent, e, obs, oh, x) for e in range(n)]

    # policy: the exact expectation over primitives, x_j from head j (a fixed sketch: each
    # row's own primitive only, no task entropy)
    logp = task_logp(obs, nb["call_index"])
    pi = np.exp(logp)
    if agent.fixed_sketch:
        pi, logp = np.eye(k)[nb["action"]], np.zeros((B, k))
    policy = np.zeros(B)
    ent_p = np.zeros(B)
    tgt_p_rows = np.zeros(B)
    for j in range(k):
        hj = head(j)
        out = _mlp(*_net(agent.heads, hj), obs)
        xj, lpj = _tanh_gauss(out, nz["eps"][hj], d, s.log_std_bounds, used(j))
        xj = xj * seen[j]
        ohj = np.eye(k)[np.full(B, j)]
        qj = np.min([_critic(agent, e, obs, ohj, xj) for e in range(n)], axis=0)
        policy += pi[:, j] * (alpha_p * lpj + alpha_t * logp[:, j] - qj)
        ent_p += -pi[:, j] * lpj
        tgt_p_rows += pi[:, j] * tgt_p_of(j)
    ent_t = -(pi * logp).sum(1).mean()
    has_task = k > 1 and not agent.fixed_sketch
    return {
        "task_logits_clamped": clamped_share(obs, nb["call_index"]) if has_task else 0.0,
        "q1_loss": float(((qs[0] - y) ** 2).mean()),
        "q2_loss": sum(float(((q - y) ** 2).mean()) for q in qs[1:]),  # n > 2: the others' sum
        "policy_loss": float(policy.mean()),
        "alpha_task_loss": (-agent.log_alpha_task.item() * (tgt_t - ent_t) if has_task else 0.0),
        "alpha_param_loss": -agent.log_alpha_param.item() * (tgt_p_rows.mean() - ent_p.mean()),
    }


def _agent(
    method: str,
    param_dims: list[int],
    seed: int = 0,
    backup_entropy: bool = True,
    sketch: bool = False,
    critic_layer_norm: bool = False,
    clip_target: bool = False,
    mask_unused_params: bool = False,
    logits_clamp: float = 10.0,
    logits_clamp_mode: str = "absolute",
    n_critics: int = 2,
):
    spec = AgentSpec(
        method=method, hidden_sizes=[5, 4], reward_scale=5.0, gamma=0.9, max_calls=4,
        high_entropy={"epochs": 3, "task_factor": 0.9, "param_target": 0.5},
        backup_entropy=backup_entropy,
        sketch={"primitives": ["grasp", "reach"] if sketch else []},
        critic_layer_norm=critic_layer_norm, clip_target=clip_target,
        mask_unused_params=mask_unused_params, logits_clamp=logits_clamp,
        logits_clamp_mode=logits_clamp_mode, n_critics=n_critics,
    )  # fmt: skip
    agent = make_agent(
        OBS, param_dims, spec, device=torch.device("cpu"), seed=seed, reward_max=REWARD_MAX
    )
    g = torch.Generator().manual_seed(seed + 10)
    with torch.no_grad():  # large weights, so that the softmax and the heads are far from flat
        nets = [agent.heads, agent.critic, agent.target] + ([agent.task] if agent.task else [])
        for net in nets:
            for p in net.parameters():
                p.copy_(torch.randn(p.shape, generator=g) * 0.7)
        agent.log_alpha_task.fill_(math.log(0.3))
        agent.log_alpha_param.fill_(math.log(0.7))
    return agent


def _batch(k: int, d: int, seed: int = 0) -> dict[str, torch.Tensor]:
    g = torch.Generator().manual_seed(seed)
    return {
        "obs": torch.randn(B, OBS, generator=g),
        "next_obs": torch.randn(B, OBS, generator=g),
        "call_index": torch.randint(0, 6, (B,), generator=g),  # 6 > max_calls: clamped
        "next_call_index": torch.randint(0, 4, (B,), generator=g),
        "action": torch.randint(0, k, (B,), generator=g),
        "params": torch.rand(B, d, generator=g) * 2 - 1,
        "reward": torch.randn(B, generator=g),
        "done": torch.tensor([0.0, 1.0, 0.0, 0.0, 1.0, 0.0]),
        "next_action": torch.tensor([0, -1, k - 1, 0, -1, k - 1]),  # -1 only where done
    }


def _assert_matches_numpy(agent, batch: dict, epoch: int) -> tuple[dict, dict, dict]:
    """The agent's losses on `batch` against numpy_losses; (got, want, noise)."""
    noise = agent.draw_noise(B)
    got = {key: v.item() for key, v in agent.losses(batch, epoch, noise).items()}
    want = numpy_losses(agent, batch, noise, epoch)
    for key, value in want.items():
        assert got[key] == pytest.approx(value, rel=1e-4, abs=1e-5), key
    return got, want, noise


@pytest.mark.parametrize(
    ("method", "param_dims"),
    [("maple", [1, 2, 2]), ("flat", [1, 2, 2]), ("open_loop", [2, 1, 2]), ("maple", [2])],
)
@pytest.mark.parametrize("epoch", [0, 5])
@pytest.mark.parametrize("backup_entropy", [True, False])
def test_losses_match_numpy(
    method: str, param_dims: list[int], epoch: int, backup_entropy: bool
) -> None:
    agent = _agent(method, param_dims, backup_entropy=backup_entropy)
    batch = _batch(agent.k, agent.d)
    if method == "open_loop":  # numpy's one-hot needs indices inside max_calls
        batch["call_index"] = batch["call_index"].clamp(max=3)
    _, want, _ = _assert_matches_numpy(agent, batch, epoch)
    assert want["q1_loss"] != pytest.approx(want["q2_loss"])  # the twins differ


@pytest.mark.parametrize(("method", "param_dims"), [("maple", [1, 2, 2]), ("flat", [2, 1, 2])])
@pytest.mark.parametrize("epoch", [0, 5])
@pytest.mark.parametrize("backup_entropy", [True, False])
def test_fixed_sketch_losses_match_numpy(
    method: str, param_dims: list[int], epoch: int, backup_entropy: bool
) -> None:
    """Task-sketch transfer: a' from the walk, each row trains its own primitive's head."""
    agent = _agent(method, param_dims, backup_entropy=backup_entropy, sketch=True)
    batch = _batch(agent.k, agent.d)
    got, _, noise = _assert_matches_numpy(agent, batch, epoch)
    free = _agent(method, param_dims, backup_entropy=backup_entropy)  # same weights, no sketch
    other = {key: v.item() for key, v in free.losses(batch, epoch, noise).items()}
    assert other["policy_loss"] != pytest.approx(got["policy_loss"])
    assert got["alpha_task_loss"] == 0.0 and got["entropy_task"] == 0.0


@pytest.mark.parametrize(("method", "param_dims"), [("maple", [1, 2, 2]), ("flat", [2, 1, 2])])
@pytest.mark.parametrize(("layer_norm", "clip"), [(True, False), (False, True), (True, True)])
def test_critic_options_match_numpy(
    method: str, param_dims: list[int], layer_norm: bool, clip: bool
) -> None:
    """agent.critic_layer_norm and agent.clip_target against the numpy formulas."""
    agent = _agent(method, param_dims, critic_layer_norm=layer_norm, clip_target=clip)
    _assert_matches_numpy(agent, _batch(agent.k, agent.d), 5)


@pytest.mark.parametrize(("method", "param_dims"), [("maple", [1, 2, 2]), ("flat", [2, 1, 2])])
@pytest.mark.parametrize("n_critics", [3, 5])
def test_more_critics_match_numpy(method: str, param_dims: list[int], n_critics: int) -> None:
    """agent.n_critics: every critic fits the one target, and the target and the policy
    take the min over all of them, lower than the first two's (the numpy reference takes
    the min over n); a checkpoint restores all n."""
    agent = _agent(method, param_dims, n_critics=n_critics)
    batch = _batch(agent.k, agent.d)
    got, _, noise = _assert_matches_numpy(agent, batch, 5)
    q = agent.critic(batch["obs"], batch["action"], batch["params"]).detach()
    assert q.shape == (n_critics, B)
    saved = copy.deepcopy(agent.state_dict())
    with torch.no_grad():  # the last critic (and its target) 50 lower: now it is the min
        for net in (agent.critic, agent.target):
            net.rest.biases[-1][-1] -= 50.0
    low, _, _ = _assert_matches_numpy(agent, batch, 5)
    assert low["policy_loss"] - got["policy_loss"] > 40.0  # the policy sees the min of all n
    again = _agent(method, param_dims, seed=1, n_critics=n_critics)
    again.load_state_dict(saved)
    other = {key: v.item() for key, v in again.losses(batch, 5, noise).items()}
    assert other == pytest.approx(got)


@pytest.mark.parametrize(
    ("method", "param_dims"), [("maple", [1, 2, 0]), ("flat", [2, 1, 0]), ("maple", [2])]
)
@pytest.mark.parametrize("epoch", [0, 5])
@pytest.mark.parametrize("sketch", [False, True])
def test_masked_params_match_numpy(
    method: str, param_dims: list[int], epoch: int, sketch: bool
) -> None:
    """agent.mask_unused_params against the numpy formulas (a primitive with no parameters
    among them); and it changes the losses where some primitive has unused entries."""
    agent = _agent(
        method, param_dims, mask_unused_params=True, sketch=sketch and len(param_dims) > 1
    )
    batch = _batch(agent.k, agent.d)
    got, _, noise = _assert_matches_numpy(agent, batch, epoch)
    plain = _agent(method, param_dims, sketch=sketch and len(param_dims) > 1)  # same weights
    other = {key: v.item() for key, v in plain.losses(batch, epoch, noise).items()}
    if len(param_dims) > 1:
        assert other["q1_loss"] != pytest.approx(got["q1_loss"])
    else:  # one primitive using every entry: nothing is masked
        assert other == pytest.approx(got)


def test_clip_target_needs_the_reward_bound() -> None:
    spec = AgentSpec(hidden_sizes=[4], clip_target=True)
    with pytest.raises(ValueError, match="clip_target"):
        make_agent(OBS, [1, 2], spec, device=torch.device("cpu"), seed=0)


@pytest.mark.parametrize("layer_norm", [True, False])
def test_critic_layer_norm_makes_q_blind_to_the_first_layer_scale(layer_norm: bool) -> None:
    """Layer norm standardises each hidden layer, so scaling the first layer's weights and
    bias by c > 0 leaves Q as it was; without it Q scales with them."""
    agent = _agent("maple", [1, 2, 2], critic_layer_norm=layer_norm)
    g = torch.Generator().manual_seed(3)
    obs = torch.randn(B, OBS, generator=g)
    x = torch.rand(agent.k, B, agent.d, generator=g) * 2 - 1
    action = torch.randint(0, agent.k, (B,), generator=g)
    before = agent.critic(obs, action, x[0]), agent.critic.all_primitives(obs, x)
    with torch.no_grad():
        agent.critic.w1.mul_(7.0)
        agent.critic.b1.mul_(7.0)
    after = agent.critic(obs, action, x[0]), agent.critic.all_primitives(obs, x)
    for b, a in zip(before, after, strict=True):
        if layer_norm:
            torch.testing.assert_close(a, b, rtol=1e-3, atol=1e-4)  # eps 1e-5 is not scaled
        else:
            assert not torch.allclose(a, b, rtol=1e-2)


@pytest.mark.parametrize(
    ("option", "epoch"), [({"backup_entropy": False}, 0), ({"clip_target": True}, 5)]
)
def test_target_options_change_only_the_critic_losses(option: dict, epoch: int) -> None:
    """Leaving the entropy out of the target, or clipping it, moves the critic losses (the
    clip bites on this batch), nothing else."""
    on, off = _agent("maple", [1, 2, 2]), _agent("maple", [1, 2, 2], **option)
    batch = _batch(on.k, on.d)
    noise = on.draw_noise(B)
    a = {key: v.item() for key, v in on.losses(batch, epoch, noise).items()}
    b = {key: v.item() for key, v in off.losses(batch, epoch, noise).items()}
    assert a["q1_loss"] != pytest.approx(b["q1_loss"])
    for key in ("policy_loss", "alpha_task_loss", "alpha_param_loss", "entropy_task", "q_mean"):
        assert a[key] == b[key], key


def test_clip_target_is_the_largest_discounted_return() -> None:
    agent = _agent("maple", [1, 2, 2], clip_target=True)
    assert agent.target_max == pytest.approx(5.0 * REWARD_MAX / (1 - 0.9))


def test_one_backward_gives_each_network_its_own_gradient() -> None:
    """update() backpropagates the sum of the losses once; check that this equals each
    loss's own gradient on its own parameters (and that L_pi leaves the critics alone)."""
    agent = _agent("maple", [1, 2, 2])
    batch, noise = _batch(agent.k, agent.d), agent.draw_noise(B)
    critic = list(agent.critic.parameters())
    actor = list(agent.heads.parameters()) + list(agent.task.parameters())
    alphas = [agent.log_alpha_task, agent.log_alpha_param]
    out = agent.losses(batch, 5, noise)
    g_critic = torch.autograd.grad(out["q1_loss"] + out["q2_loss"], critic, retain_graph=True)
    g_actor = torch.autograd.grad(out["policy_loss"], actor, retain_graph=True)
    g_pol_critic = torch.autograd.grad(
        out["policy_loss"], critic, retain_graph=True, allow_unused=True
    )
    g_alpha = torch.autograd.grad(out["alpha_task_loss"] + out["alpha_param_loss"], alphas)
    assert all(g is None for g in g_pol_critic)

    out = agent.losses(batch, 5, noise)
    total = sum(out[n] for n in ["q1_loss", "q2_loss", "policy_loss"])
    (total + out["alpha_task_loss"] + out["alpha_param_loss"]).backward()
    for params, grads in [(critic, g_critic), (actor, g_actor), (alphas, g_alpha)]:
        for p, g in zip(params, grads, strict=True):
            torch.testing.assert_close(p.grad, g)
    assert any(g.abs().sum() > 0 for g in g_actor[: len(list(agent.heads.parameters()))])


@pytest.mark.parametrize("layer_norm", [False, True])
def test_critic_all_primitives_equals_one_hot_input(layer_norm: bool) -> None:
    agent = _agent("maple", [1, 2, 2], critic_layer_norm=layer_norm)
    obs = torch.randn(B, OBS)
    x = torch.rand(agent.k, B, agent.d) * 2 - 1
    q_all = agent.critic.all_primitives(obs, x)
    for j in range(agent.k):
        q_j = agent.critic(obs, torch.full((B,), j), x[j])
        torch.testing.assert_close(q_all[:, j], q_j)


@pytest.mark.parametrize(("method", "param_dims"), [("maple", [1, 2, 2]), ("open_loop", [2, 1, 2])])
@pytest.mark.parametrize("mode", ["absolute", "relative"])
def test_clamp_modes_match_numpy(method: str, param_dims: list[int], mode: str) -> None:
    """agent.logits_clamp_mode against the numpy formulas, with a clamp (0.5) that the
    large test weights' logits pass, so that each mode cuts some and the two differ."""
    agent = _agent(method, param_dims, logits_clamp=0.5, logits_clamp_mode=mode)
    batch = _batch(agent.k, agent.d)
    batch["call_index"] = batch["call_index"].clamp(max=3)
    got, _, noise = _assert_matches_numpy(agent, batch, 5)
    assert 0 < got["task_logits_clamped"] < 1
    other = "relative" if mode == "absolute" else "absolute"
    twin = _agent(method, param_dims, logits_clamp=0.5, logits_clamp_mode=other)
    twin_out = {key: v.item() for key, v in twin.losses(batch, 5, noise).items()}
    assert twin_out["policy_loss"] != pytest.approx(got["policy_loss"])
