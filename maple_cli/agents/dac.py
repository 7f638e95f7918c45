"""DAC: the Double Actor-Critic architecture for learning options (Zhang and Whiteson,
NeurIPS 2019) with PPO, the MAPLE paper's options baseline, on the atomic action space.

An option o has an intra-option policy pi_o(a|s) (a Gaussian: tanh mean, a state-free
softplus std) and a termination function beta_o(s); a master policy pi_Omega(o|s) picks
options. DAC writes the option framework as two augmented MDPs and optimises each with
PPO, sharing one critic Q(s, o):

- the high MDP ("hat"): state (s, o_prev), action o, policy
  pi_hat(o|s, o_prev) = (1 - beta_{o_prev}(s)) [o = o_prev] + beta_{o_prev}(s) pi_Omega(o|s)
  (pi_Omega alone at an episode's first step); its value V(s, o_prev) = sum_o pi_hat Q(s, o);
- the low MDP ("bar"): state (s, o), action a, policy pi_o(a|s); its value Q(s, o).

Every rollout (dac.rollout atomic steps) gives GAE advantages and returns for both MDPs
with their own values; then each MDP in random order gets dac.epochs passes of clipped PPO
over minibatches of dac.minibatch: loss = -min(r A, clip(r, 1 - eps, 1 + eps) A)
- entropy_weight H(pi_hat) (the high MDP only) + 0.5 (ret - v)^2, Adam, gradient norm
clipped. Observations are normalised by running mean and variance (clipped to +-10).

Hyperparameters: the DAC authors' (github.com/ShangtongZhang/DeepRL, branch DAC,
`a_squared_c_ppo_continuous`): 4 options, 64x64 ReLU bodies (one per policy, termination
and critic), Adam lr 3e-4 eps 1e-5, gamma 0.99, GAE lambda 0.95, rollout 2048, 5 epochs,
minibatch 64, clip 0.2, entropy weight 0.01, gradient clip 0.5. Where that code differs
from the paper's formulas we follow the paper and say so: pi_hat uses beta of the previous
option (the code weighs each option by its own beta and lets the sampler renormalise),
and log pi_o is the Gaussian's log density (the code takes log(density + 1e-5)). As in
that code, an episode's end is terminal for the advantage (its time limit included).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from maple_cli.spec.schema import AgentSpec

NORM_CLIP = 10.0
"""Normalised observations are clipped to +-10 (DeepRL's MeanStdNormalizer)."""


class RunningNorm:
    """Running mean and variance of the observations (parallel-merge update)."""

    def __init__(self, dim: int) -> None:
        self.mean = np.zeros(dim)
        self.var = np.ones(dim)
        self.count = 1e-4

    def update(self, x: np.ndarray) -> None:
        x = np.asarray(x, dtype=float).reshape(1, -1)
        n, mean, var = x.shape[0], x.mean(0), x.var(0)
        total = self.count + n
        delta = mean - self.mean
        self.mean = self.mean + delta * n / total
        m2 = self.var * self.count + var * n + delta**2 * self.count * n / total
        self.var, self.count = m2 / total, total

    def __call__(self, x: np.ndarray) -> np.ndarray:
        z = (np.asarray(x, dtype=float) - self.mean) / np.sqrt(self.var + 1e-8)
        return np.clip(z, -NORM_CLIP, NORM_CLIP).astype(np.float32)

    def state_dict(self) -> dict:
        return {"mean": self.mean.copy(), "var": self.var.copy(), "count": self.count}

    def load_state_dict(self, d: dict) -> None:
        self.mean, self.var, self.count = d["mean"].copy(), d["var"].copy(), float(d["count"])


def _body(obs_dim: int, hidden: list[int]) -> nn.Sequential:
    layers: list[nn.Module] = []
    n = obs_dim
    for h in hidden:
        lin = nn.Linear(n, h)
        nn.init.orthogonal_(lin.weight)
        nn.init.zeros_(lin.bias)
        layers += [lin, nn.ReLU()]
        n = h
    return nn.Sequential(*layers)


def _head(n_in: int, n_out: int) -> nn.Linear:
    lin = nn.Linear(n_in, n_out)
    nn.init.orthogonal_(lin.weight)
    lin.weight.data.mul_(1e-3)
    nn.init.zeros_(lin.bias)
    return lin


class OptionNet(nn.Module):
    """Per option: policy body -> tanh mean and a softplus std; termination body ->
    sigmoid beta. Shared: master-policy body -> logits; critic body -> Q(s, o)."""

    def __init__(self, obs_dim: int, act_dim: int, options: int, hidden: list[int]) -> None:
        super().__init__()
        h = hidden[-1]
        self.pi_bodies = nn.ModuleList(_body(obs_dim, hidden) for _ in range(options))
        self.pi_heads = nn.ModuleList(_head(h, act_dim) for _ in range(options))
        self.std_params = nn.Parameter(torch.zeros(options, act_dim))
        self.beta_bodies = nn.ModuleList(_body(obs_dim, hidden) for _ in range(options))
        self.beta_heads = nn.ModuleList(_head(h, 1) for _ in range(options))
        self.master = nn.Sequential(_body(obs_dim, hidden), _head(h, options))
        self.critic = nn.Sequential(_body(obs_dim, hidden), _head(h, options))

    def forward(self, s: torch.Tensor) -> dict[str, torch.Tensor]:
        pis = zip(self.pi_bodies, self.pi_heads, strict=True)
        betas = zip(self.beta_bodies, self.beta_heads, strict=True)
        mean = torch.stack([torch.tanh(head(body(s))) for body, head in pis], 1)
        beta = torch.cat([torch.sigmoid(head(body(s))) for body, head in betas], 1)
        std = F.softplus(self.std_params).unsqueeze(0).expand(s.shape[0], -1, -1)
        return {
            "mean": mean,  # [B, O, d]
            "std": std,  # [B, O, d]
            "beta": beta,  # [B, O]
            "master": F.softmax(self.master(s), -1),  # [B, O]
            "q": self.critic(s),  # [B, O]
        }


def pi_hat(out: dict[str, torch.Tensor], prev: torch.Tensor, init: torch.Tensor) -> torch.Tensor:
    """The high MDP's policy over options [B, O]: keep o_prev with 1 - beta_{o_prev}(s), else
    draw from the master policy; the master policy alone where `init` (an episode's start)."""
    master, beta = out["master"], out["beta"]
    b = beta.gather(1, prev.view(-1, 1))  # [B, 1]: beta of the previous option
    keep = F.one_hot(prev, master.shape[1]).to(master.dtype)
    mixed = (1.0 - b) * keep + b * master
    return torch.where(init.view(-1, 1).bool(), master, mixed)


def log_pi_bar(out: dict[str, torch.Tensor], o: torch.Tensor, a: torch.Tensor) -> torch.Tensor:
    """log pi_o(a|s) [B] of the Gaussian of option o."""
    idx = o.view(-1, 1, 1).expand(-1, 1, out["mean"].shape[-1])
    mean = out["mean"].gather(1, idx).squeeze(1)
    std = out["std"].gather(1, idx).squeeze(1)
    return torch.distributions.Normal(mean, std).log_prob(a).sum(-1)


def gae(
    r: np.ndarray, m: np.ndarray, v: np.ndarray, gamma: float, lam: float
) -> tuple[np.ndarray, np.ndarray]:
    """(advantages, returns) of a rollout: r, m (1 - terminal) [T], v [T + 1] (bootstrap
    last). Returns are the discounted returns bootstrapped from v[T] (as DAC's code)."""
    T = len(r)
    adv, ret = np.zeros(T), np.zeros(T)
    a, g = 0.0, v[T]
    for t in reversed(range(T)):
        g = r[t] + gamma * m[t] * g
        delta = r[t] + gamma * m[t] * v[t + 1] - v[t]
        a = delta + gamma * lam * m[t] * a
        adv[t], ret[t] = a, g
    return adv, ret


def ppo_loss(
    logp: torch.Tensor,
    logp_old: torch.Tensor,
    adv: torch.Tensor,
    v: torch.Tensor,
    ret: torch.Tensor,
    clip: float,
    entropy: torch.Tensor | float = 0.0,
    entropy_weight: float = 0.0,
) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
    """Clipped PPO objective, entropy bonus and value loss of one minibatch."""
    ratio = (logp - logp_old).exp()
    obj = torch.min(ratio * adv, ratio.clamp(1.0 - clip, 1.0 + clip) * adv)
    policy_loss = -obj.mean() - entropy_weight * entropy
    value_loss = 0.5 * (ret - v).square().mean()
    return policy_loss + value_loss, {"policy_loss": policy_loss, "value_loss": value_loss}


_FIELDS = ("s", "a", "o", "prev", "init", "r", "m", "logp_hat", "logp_bar", "v_hat", "v_bar")


class DACAgent:
    """DAC + PPO behind the runner's agent interface: `act`, then `observe` after each
    step; a PPO update runs inside `observe` whenever the rollout is full."""

    on_policy = True

    def __init__(
        self, obs_dim: int, param_dims: list[int], spec: AgentSpec, *, device: Any, seed: int
    ) -> None:
        if len(param_dims) != 1:
            raise ValueError(
                f"agent.method dac runs on the atomic action alone, not a library of "
                f"{len(param_dims)} primitives; use --baseline dac (library [atomic])"
            )
        self.spec, self.cfg = spec, spec.dac
        self.k, self.d = 1, max(1, param_dims[0])
        self.obs_dim = obs_dim
        self.device = torch.device("cpu")  # tiny networks: the CPU is the fast place
        torch.manual_seed(seed)
        self.net = OptionNet(obs_dim, self.d, self.cfg.options, list(self.cfg.hidden_sizes))
        self.opt = torch.optim.Adam(self.net.parameters(), lr=self.cfg.lr, eps=self.cfg.adam_eps)
        self.norm = RunningNorm(obs_dim)
        self.gen = torch.Generator().manual_seed(seed + 1)
        self.np_rng = np.random.default_rng([seed, 7])
        self.rollout: dict[str, list] = {f: [] for f in _FIELDS}
        self.pending: dict[str, Any] | None = None
        self.prev = 0  # the running option of the training episode
        self.eval_prev = 0
        self.updates = 0

    # ---------------------------------------------------------------- acting
    @torch.inference_mode()
    def act(
        self, obs: np.ndarray, call_index: int, deterministic: bool, primitive: int | None = None
    ) -> tuple[int, np.ndarray]:
        """(0, the atomic action clipped to [-1, 1]); training calls are recorded for
        `observe`. call_index 0 starts an episode (the master policy picks the option)."""
        init = call_index == 0
        if not deterministic:
            self.norm.update(obs)
        s = torch.as_tensor(self.norm(obs)).view(1, -1)
        out = self.net(s)
        prev = torch.tensor([0 if init else (self.eval_prev if deterministic else self.prev)])
        ph = pi_hat(out, prev, torch.tensor([init]))
        if deterministic:
            o = int(ph.argmax(-1).item())
            self.eval_prev = o
            a = out["mean"][0, o]
            return 0, a.clamp(-1, 1).numpy().astype(np.float32)
        o = int(torch.multinomial(ph, 1, generator=self.gen).item())
        mean, std = out["mean"][0, o], out["std"][0, o]
        a = mean + std * torch.randn(mean.shape, generator=self.gen)
        self.pending = {
            "s": s[0].numpy().copy(),
            "a": a.numpy().copy(),
            "o": o,
            "prev": int(prev.item()),
            "init": init,
            "logp_hat": float(torch.log(ph[0, o]).item()),
            "logp_bar": float(log_pi_bar(out, torch.tensor([o]), a.view(1, -1)).item()),
            "v_hat": float((ph[0] * out["q"][0]).sum().item()),
            "v_bar": float(out["q"][0, o].item()),
        }
        self.prev = o
        return 0, a.clamp(-1, 1).numpy().astype(np.float32)

    def drop_pending(self) -> None:
        """Forget the last training call (it overran the episode's budget)."""
        self.pending = None

    def observe(self, reward: float, next_obs: np.ndarray, end: bool) -> dict[str, float] | None:
        """Complete the last training call; when the rollout is full, update (returns the
        update's mean losses)."""
        if self.pending is None:
            return None
        p, self.pending = self.pending, None
        p.update(r=float(reward), m=0.0 if end else 1.0)
        for f in _FIELDS:
            self.rollout[f].append(p[f])
        if len(self.rollout["r"]) < self.cfg.rollout:
            return None
        return self._update(next_obs, end)

    # ---------------------------------------------------------------- learning
    @torch.no_grad()
    def _bootstrap(self, next_obs: np.ndarray, end: bool) -> tuple[float, float]:
        s = torch.as_tensor(self.norm(next_obs)).view(1, -1)
        out = self.net(s)
        ph = pi_hat(out, torch.tensor([self.prev]), torch.tensor([end]))
        o = int(torch.multinomial(ph, 1, generator=self.gen).item())
        return float((ph[0] * out["q"][0]).sum().item()), float(out["q"][0, o].item())

    def _update(self, next_obs: np.ndarray, end: bool) -> dict[str, float]:
        c = self.cfg
        ro = {f: np.asarray(v) for f, v in self.rollout.items()}
        self.rollout = {f: [] for f in _FIELDS}
        v_hat_T, v_bar_T = self._bootstrap(next_obs, end)
        targets = {}
        for mdp, vT in (("hat", v_hat_T), ("bar", v_bar_T)):
            v = np.append(ro[f"v_{mdp}"], vT)
            adv, ret = gae(ro["r"], ro["m"], v, self.spec.gamma, c.gae_lambda)
            adv = (adv - adv.mean()) / (adv.std() + 1e-8)
            targets[mdp] = (torch.as_tensor(adv, dtype=torch.float32),
                            torch.as_tensor(ret, dtype=torch.float32))  # fmt: skip
        s = torch.as_tensor(ro["s"], dtype=torch.float32)
        a = torch.as_tensor(ro["a"], dtype=torch.float32)
        o = torch.as_tensor(ro["o"], dtype=torch.long)
        prev = torch.as_tensor(ro["prev"], dtype=torch.long)
        init = torch.as_tensor(ro["init"], dtype=torch.bool)
        with torch.no_grad():
            ph_old = pi_hat(self.net(s), prev, init)
        logs: dict[str, list[float]] = {}
        order = ["hat", "bar"]
        self.np_rng.shuffle(order)
        T = len(ro["r"])
        for mdp in order:
            adv, ret = targets[mdp]
            logp_old = torch.as_tensor(ro[f"logp_{mdp}"], dtype=torch.float32)
            for _ in range(c.epochs):
                perm = self.np_rng.permutation(T)
                for i in range(0, T, c.minibatch):
                    b = torch.as_tensor(perm[i : i + c.minibatch])
                    loss, parts = self.minibatch_loss(
                        mdp, s[b], a[b], o[b], prev[b], init[b], ph_old[b],
                        logp_old[b], adv[b], ret[b],
                    )  # fmt: skip
                    self.opt.zero_grad(set_to_none=True)
                    loss.backward()
                    nn.utils.clip_grad_norm_(self.net.parameters(), c.grad_clip)
                    self.opt.step()
                    for k, v in parts.items():
                        logs.setdefault(f"{k}_{mdp}", []).append(float(v))
        self.updates += 1
        return {k: float(np.mean(v)) for k, v in logs.items()}

    def minibatch_loss(
        self,
        mdp: str,
        s: torch.Tensor,
        a: torch.Tensor,
        o: torch.Tensor,
        prev: torch.Tensor,
        init: torch.Tensor,
        ph_old: torch.Tensor,
        logp_old: torch.Tensor,
        adv: torch.Tensor,
        ret: torch.Tensor,
    ) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        """One MDP's PPO loss on a minibatch (the loss terms of the module docstring)."""
        out = self.net(s)
        if mdp == "hat":
            ph = pi_hat(out, prev, init)
            logp = torch.log(ph.gather(1, o.view(-1, 1)).squeeze(1))
            entropy = -(ph * torch.log(ph.clamp_min(1e-12))).sum(-1).mean()
            v = (ph_old * out["q"]).sum(-1)
            loss, parts = ppo_loss(logp, logp_old, adv, v, ret, self.cfg.clip, entropy,
                                   self.cfg.entropy_weight)  # fmt: skip
            parts["entropy"] = entropy.detach()
            parts["beta"] = out["beta"].gather(1, prev.view(-1, 1)).mean().detach()
        else:
            logp = log_pi_bar(out, o, a)
            v = out["q"].gather(1, o.view(-1, 1)).squeeze(1)
            loss, parts = ppo_loss(logp, logp_old, adv, v, ret, self.cfg.clip)
        return loss, {k: t.detach() for k, t in parts.items()}

    # ---------------------------------------------------------------- checkpoints
    def state_dict(self) -> dict:
        return {
            "meta": {"method": "dac", "d": self.d, "obs_dim": self.obs_dim},
            "net": self.net.state_dict(),
            "opt": self.opt.state_dict(),
            "norm": self.norm.state_dict(),
            "gen": self.gen.get_state(),
            "np_rng": self.np_rng.bit_generator.state,
            "rollout": {f: list(v) for f, v in self.rollout.items()},
            "prev": self.prev,
            "updates": self.updates,
        }

    def load_state_dict(self, d: dict) -> None:
        mine = {"method": "dac", "d": self.d, "obs_dim": self.obs_dim}
        if d["meta"] != mine:
            raise ValueError(f"agent checkpoint is for {d['meta']}, this agent is {mine}")
        self.net.load_state_dict(d["net"])
        self.opt.load_state_dict(d["opt"])
        self.norm.load_state_dict(d["norm"])
        self.gen.set_state(d["gen"])
        self.np_rng.bit_generator.state = d["np_rng"]
        self.rollout = {f: list(v) for f, v in d["rollout"].items()}
        self.prev, self.updates = int(d["prev"]), int(d["updates"])
        self.pending = None
