"""Hierarchical SAC (MAPLE, paper section "Composing Primitives via RL", Algorithm 1).

Task policy pi_t(a|s): categorical over the k primitives. Parameter policy pi_p(x|s, a): one
tanh-Gaussian head per primitive over the padded dimension d = max d_a. Twin critics
Q(s, one-hot(a), x) with Polyak targets (agent.n_critics: more of them, the min of all).
The policy and temperature losses take the exact expectation over primitives (reference
notes section 6):

    L_pi = mean_s sum_a pi_t(a|s) (alpha_p log pi_p(x_a|s,a) + alpha_t log pi_t(a|s)
                                   - min_i Q_i(s, a, x_a)),   x_a ~ pi_p(.|s, a)

and the critic target samples one a' ~ pi_t(.|s') and x' ~ pi_p(.|s', a'); with
agent.backup_entropy false it leaves out the entropy terms (-alpha log pi) of that sample.
Two bounds on the critic, off as in the paper: agent.critic_layer_norm (layer norm in the
critics' hidden layers) and agent.clip_target (the target clipped at the largest return
per-call rewards can have).

With a fixed task sketch (agent.sketch; paper, "Task Sketch Transfer Experiments") the walk
chooses every primitive: the target takes a' from the transition (the walk's next call; the
walk's end is terminal), the policy loss weights each row by its own primitive (a one-hot
instead of pi_t, so each head learns on the states where it is called), and neither the
task policy nor alpha_task learns.

Deliberate deviations from the original code: the target critics start as copies of the
critics (the original left them at a separate random init); every head runs once per batch
(the original ran every head on a k-times-tiled batch); all randomness comes from seeded
torch generators (the original never seeded torch).
"""

from __future__ import annotations

import copy
import ctypes
import math
import sys
from dataclasses import dataclass

import numpy as np
import torch
import torch.nn.functional as F

from maple_cli.agents.networks import Critics, StackedMLP, sample_categorical, tanh_gaussian
from maple_cli.spec.schema import AgentSpec


@dataclass(frozen=True)
class Variant:
    """What distinguishes the baselines inside the agent (specs/baselines.yaml picks one)."""

    task_input: str
    """"obs": the task policy sees the observation; "call": a one-hot of the call index."""
    shared_head: bool
    """True: one parameter head for every primitive, x sampled independently of a (flat)."""


VARIANTS: dict[str, Variant] = {
    "maple": Variant(task_input="obs", shared_head=False),
    "flat": Variant(task_input="obs", shared_head=True),
    "open_loop": Variant(task_input="call", shared_head=False),
}


def keep_freed_memory() -> None:
    """Ask glibc to keep freed memory for reuse instead of returning it to the OS.

    An update allocates and frees tens of MB of temporaries; by default glibc unmaps them,
    so every step faults in and zeroes fresh pages again (~7000 page faults per paper-size
    update). Process-wide and harmless: the peak heap stays mapped.
    """
    if not sys.platform.startswith("linux"):
        return
    try:
        libc = ctypes.CDLL("libc.so.6")
    except OSError:
        return
    m_trim_threshold, m_mmap_threshold = -1, -3
    libc.mallopt(m_mmap_threshold, 32 * 2**20)  # glibc's maximum
    libc.mallopt(m_trim_threshold, 2**30)


class Agent:
    """Hierarchical SAC over a primitive library; see the module docstring for the losses."""

    on_policy = False
    """Off-policy: the runner stores transitions in its replay buffer and calls update()."""

    def __init__(
        self,
        obs_dim: int,
        param_dims: list[int],
        spec: AgentSpec,
        *,
        device: torch.device,
        seed: int,
        reward_max: float | None = None,
    ) -> None:
        if not param_dims:
            raise ValueError("agent: the library is empty (param_dims=[]); name a primitive")
        if not spec.hidden_sizes:
            raise ValueError("agent.hidden_sizes: give at least one hidden layer, e.g. [256, 256]")
        self.spec = spec
        self.variant = VARIANTS[spec.method]
        self.device = torch.device(device)
        if self.device.type == "cpu":
            keep_freed_memory()
        self.obs_dim = obs_dim
        self.param_dims = list(param_dims)
        self.k = len(param_dims)
        self.d = max(1, max(param_dims))
        self.fixed_sketch = bool(spec.sketch.primitives)
        """The walk of agent.sketch chooses the primitives (see the module docstring)."""
        hidden = list(spec.hidden_sizes)

        init_gen = torch.Generator().manual_seed(seed)
        task_in = spec.max_calls if self.variant.task_input == "call" else obs_dim
        # k == 1 (the atomic baseline): pi_t(0|s) = 1, no task network, plain SAC.
        self.task = (
            StackedMLP(1, task_in, hidden, self.k, spec.init_w, init_gen) if self.k > 1 else None
        )
        n_heads = 1 if self.variant.shared_head else self.k
        self.heads = StackedMLP(n_heads, obs_dim, hidden, 2 * self.d, spec.init_w, init_gen)
        used = torch.arange(self.d) < torch.tensor(self.param_dims).unsqueeze(1)  # [k, d]
        mask = used.float() if spec.mask_unused_params else None
        self.critic = Critics(
            obs_dim,
            self.k,
            self.d,
            hidden,
            init_gen,
            layer_norm=spec.critic_layer_norm,
            param_mask=mask,
            n=spec.n_critics,
        )
        self.target_max = math.inf
        """The critic target's ceiling (agent.clip_target; inf: no clip)."""
        if spec.clip_target:
            if reward_max is None:
                raise ValueError("agent.clip_target needs the task's reward_max per call")
            if spec.gamma < 1:
                self.target_max = spec.reward_scale * reward_max / (1.0 - spec.gamma)
        self.target = copy.deepcopy(self.critic)
        for p in self.target.parameters():
            p.requires_grad_(False)
        log_alpha0 = math.log(spec.init_alpha)
        self.log_alpha_task = torch.full((1,), log_alpha0, requires_grad=True)
        self.log_alpha_param = torch.full((1,), log_alpha0, requires_grad=True)
        self._to(self.device)

        actor_params = list(self.heads.parameters())
        if self.task is not None:
            actor_params += list(self.task.parameters())
        kw = {"lr": spec.lr, "fused": True}
        self.critic_opt = torch.optim.Adam(self.critic.parameters(), **kw)
        self.actor_opt = torch.optim.Adam(actor_params, **kw)
        alphas = [self.log_alpha_task, self.log_alpha_param]
        alpha_lr = spec.alpha_lr if spec.alpha_lr is not None else spec.lr
        self.alpha_opt = torch.optim.Adam(alphas, **{**kw, "lr": alpha_lr})
        self._critic_params = list(self.critic.parameters())
        self._target_params = list(self.target.parameters())

        self.gen = torch.Generator(device=self.device).manual_seed(seed + 1)
        self.act_gen = torch.Generator(device=self.device).manual_seed(seed + 2)

    def _to(self, device: torch.device) -> None:
        for net in (self.task, self.heads, self.critic, self.target):
            if net is not None:
                net.to(device)
        with torch.no_grad():
            self.log_alpha_task = self.log_alpha_task.to(device).detach().requires_grad_(True)
            self.log_alpha_param = self.log_alpha_param.to(device).detach().requires_grad_(True)

    # ---------------------------------------------------------------- policy pieces
    @property
    def lp_mask(self) -> torch.Tensor | None:
        """[k, d]: the entries each head's log-probability counts (None: all of them), the
        critics' mask (agent.mask_unused_params) where every primitive has its own head."""
        return None if self.variant.shared_head else self.critic.param_mask

    def _task_input(self, obs: torch.Tensor, call_index: torch.Tensor) -> torch.Tensor:
        if self.variant.task_input == "call":
            idx = call_index.clamp(0, self.spec.max_calls - 1)
            return F.one_hot(idx, self.spec.max_calls).to(obs.dtype)
        return obs

    def _task_logits(self, obs: torch.Tensor, call_index: torch.Tensor) -> torch.Tensor:
        """The task network's raw logits [B, k], before the clamp."""
        assert self.task is not None
        return self.task(self._task_input(obs, call_index))[0]

    def _task_logp(
        self, obs: torch.Tensor, call_index: torch.Tensor, logits: torch.Tensor | None = None
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """log pi_t(.|s) [B, k] from the clamped logits, and which raw logits the clamp cut
        (`logits`: the raw ones of `_task_logits`, where the caller has them already)."""
        if logits is None:
            logits = self._task_logits(obs, call_index)
        z, cut = clamp_logits(logits, self.spec.logits_clamp, self.spec.logits_clamp_mode)
        return F.log_softmax(z, dim=-1), cut

    def _mean_log_std(self, out: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        lo, hi = self.spec.log_std_bounds
        return out[..., : self.d], out[..., self.d :].clamp(lo, hi)

    # ---------------------------------------------------------------- acting
    @torch.inference_mode()
    def act(
        self, obs: np.ndarray, call_index: int, deterministic: bool, primitive: int | None = None
    ) -> tuple[int, np.ndarray]:
        """(primitive index, padded params in [-1, 1] as float32 [d]) for one observation;
        `primitive` given (a fixed sketch's walk), only the parameters are chosen."""
        o = torch.as_tensor(obs, dtype=torch.float32, device=self.device).reshape(1, -1)
        a = 0
        if primitive is not None:
            a = int(primitive)
        elif self.task is not None:
            ci = torch.tensor([call_index], device=self.device)
            logp = self._task_logp(o, ci)[0]
            if deterministic:
                a = int(logp.argmax(-1).item())
            else:
                u = torch.rand(1, generator=self.act_gen, device=self.device)
                a = int(sample_categorical(logp, u).item())
        head = 0 if self.variant.shared_head else a
        mean, log_std = self._mean_log_std(self.heads.forward_one(o, head))
        if deterministic:
            x = torch.tanh(mean)
        else:
            eps = torch.randn(mean.shape, generator=self.act_gen, device=self.device)
            x, _ = tanh_gaussian(mean, log_std, eps)
        return a, x[0].to("cpu", torch.float32).numpy().copy()

    # ---------------------------------------------------------------- learning
    def draw_noise(self, batch_size: int) -> dict[str, torch.Tensor]:
        """The update's randomness: a uniform per row for a' ~ pi_t(.|s'), and Gaussian eps
        for x' (one head per row) and for x_a (every head on every row)."""
        g, dev, n = self.gen, self.device, self.heads.n
        return {
            "next_u": torch.rand(batch_size, generator=g, device=dev),
            "next_eps": torch.randn(batch_size, self.d, generator=g, device=dev),
            "eps": torch.randn(n, batch_size, self.d, generator=g, device=dev),
        }

    @torch.no_grad()
    def critic_target(
        self, batch: dict[str, torch.Tensor], noise: dict[str, torch.Tensor]
    ) -> torch.Tensor:
        """The critics' regression target per row, [B]: r + gamma (1 - done) V(s'), V from
        one a' ~ pi_t(.|s') and x' from its head (noise as draw_noise gives it), scored by the
        target critics' min (less the entropy terms where backup_entropy)."""
        s = self.spec
        next_obs, reward, done = batch["next_obs"], batch["reward"], batch["done"]
        if self.fixed_sketch:  # the walk's next primitive (any index where terminal)
            next_a = batch["next_action"].clamp(min=0)
            next_lp_t = torch.zeros_like(reward)
        elif self.task is not None:
            next_logp_t = self._task_logp(next_obs, batch["next_call_index"])[0]
            next_a = sample_categorical(next_logp_t, noise["next_u"])
            next_lp_t = next_logp_t.gather(1, next_a.unsqueeze(1)).squeeze(1)
        else:
            next_a = torch.zeros_like(batch["action"])
            next_lp_t = torch.zeros_like(reward)
        head_idx = torch.zeros_like(next_a) if self.variant.shared_head else next_a
        mean, log_std = self._mean_log_std(self.heads.forward_rows(next_obs, head_idx))
        mask = None if self.lp_mask is None else self.lp_mask[next_a]
        next_x, next_lp_p = tanh_gaussian(mean, log_std, noise["next_eps"], mask)
        soft_v = self.target(next_obs, next_a, next_x).min(0).values
        if s.backup_entropy:
            alpha_t, alpha_p = self.log_alpha_task.exp(), self.log_alpha_param.exp()
            soft_v = soft_v - alpha_t * next_lp_t - alpha_p * next_lp_p
        y = s.reward_scale * reward + (1.0 - done) * s.gamma * soft_v
        if self.target_max < math.inf:
            y = y.clamp(max=self.target_max)
        return y

    def losses(
        self, batch: dict[str, torch.Tensor], epoch: int, noise: dict[str, torch.Tensor]
    ) -> dict[str, torch.Tensor]:
        """Critic, policy and temperature losses (and diagnostics) of one batch."""
        s = self.spec
        obs, action, params = batch["obs"], batch["action"], batch["params"]
        target_t, target_p = s.entropy_targets(self.k, self.d, epoch)
        alpha_t = self.log_alpha_task.detach().exp()
        alpha_p = self.log_alpha_param.detach().exp()
        has_task = self.task is not None
        clamped = torch.zeros((), device=self.device)  # share of task logits the clamp cut

        y = self.critic_target(batch, noise)

        q = self.critic(obs, action, params)  # [n, B]
        q_losses = (q - y).square().mean(1)

        mean, log_std = self._mean_log_std(self.heads(obs))  # [heads, B, d]
        mask = None if self.lp_mask is None else self.lp_mask.unsqueeze(1)
        x, lp_p = tanh_gaussian(mean, log_std, noise["eps"], mask)  # [heads, B, d], [heads, B]
        # per head: the same target per used entry where masked; else the plain float
        target_pk = None if mask is None else target_p * self.lp_mask.sum(1, keepdim=True) / self.d
        q_new = self.critic.all_primitives(obs, x, frozen=True).min(0).values  # [k, B]
        if self.fixed_sketch:  # each row trains the head of the primitive it called
            w = F.one_hot(action, self.k).T.to(lp_p.dtype)  # [k, B]
            policy_loss = (w * (alpha_p * lp_p - q_new)).sum(0).mean()
            ent_t = torch.zeros((), device=self.device)
            ent_p = -(w * lp_p.detach()).sum(0).mean()
            tgt_p = target_p if target_pk is None else (w * target_pk).sum(0).mean()
            alpha_t_loss = torch.zeros((), device=self.device)
        elif has_task:
            logp_t, cut = self._task_logp(obs, batch["call_index"])
            logp_t = logp_t.T  # [k, B]
            clamped = cut.float().mean()
            pi_t = logp_t.exp()
            policy_loss = (pi_t * (alpha_p * lp_p + alpha_t * logp_t - q_new)).sum(0).mean()
            w = pi_t.detach()
            ent_t = -(w * logp_t.detach()).sum(0).mean()
            ent_p = -(w * lp_p.detach()).sum(0).mean()
            tgt_p = target_p if target_pk is None else (w * target_pk).sum(0).mean()
            alpha_t_loss = -(self.log_alpha_task * (target_t - ent_t)).sum()
        else:
            policy_loss = (alpha_p * lp_p - q_new).mean()
            ent_t = torch.zeros((), device=self.device)
            ent_p = -lp_p.detach().mean()
            tgt_p = target_p if target_pk is None else target_pk.mean()
            alpha_t_loss = torch.zeros((), device=self.device)
        alpha_p_loss = -(self.log_alpha_param * (tgt_p - ent_p)).sum()
        return {
            "q1_loss": q_losses[0],
            "q2_loss": q_losses[1:].sum(),  # with agent.n_critics > 2: the others' sum
            "policy_loss": policy_loss,
            "alpha_task_loss": alpha_t_loss,
            "alpha_param_loss": alpha_p_loss,
            "alpha_task": alpha_t.reshape(()) if has_task else torch.zeros((), device=self.device),
            "alpha_param": alpha_p.reshape(()),
            "entropy_task": ent_t,
            "entropy_param": ent_p,
            "q_mean": q.detach().mean(),
            "task_logits_clamped": clamped,
            "target_entropy_task": torch.tensor(target_t),
            "target_entropy_param": torch.as_tensor(tgt_p),
        }

    def update(self, batch: dict[str, torch.Tensor], epoch: int) -> dict[str, float]:
        """One gradient step of critics, policies and temperatures, then the Polyak update.

        All losses are computed from the parameters before the step (as the reference); they
        touch disjoint parameters (alphas and the critic weights in L_pi are detached), so one
        backward pass of their sum gives each network exactly its own loss's gradient.
        """
        out = self.losses(batch, epoch, self.draw_noise(batch["obs"].shape[0]))
        total = out["q1_loss"] + out["q2_loss"] + out["policy_loss"]
        total = total + out["alpha_task_loss"] + out["alpha_param_loss"]
        for opt in (self.critic_opt, self.actor_opt, self.alpha_opt):
            opt.zero_grad(set_to_none=True)
        total.backward()
        self.critic_opt.step()
        self.actor_opt.step()
        self.alpha_opt.step()
        with torch.no_grad():
            torch._foreach_lerp_(self._target_params, self._critic_params, self.spec.tau)
        names = list(out)
        values = torch.stack([out[n].detach().to(self.device, torch.float32) for n in names])
        return dict(zip(names, values.tolist(), strict=True))

    # ---------------------------------------------------------------- checkpoints
    def state_dict(self) -> dict:
        """Networks, target critics, optimisers, log-temperatures and generator states."""
        return {
            "meta": {"method": self.spec.method, "k": self.k, "d": self.d, "obs_dim": self.obs_dim},
            "task": self.task.state_dict() if self.task is not None else None,
            "heads": self.heads.state_dict(),
            "critic": self.critic.state_dict(),
            "target": self.target.state_dict(),
            "log_alpha_task": self.log_alpha_task.detach().cpu().clone(),
            "log_alpha_param": self.log_alpha_param.detach().cpu().clone(),
            "critic_opt": self.critic_opt.state_dict(),
            "actor_opt": self.actor_opt.state_dict(),
            "alpha_opt": self.alpha_opt.state_dict(),
            "gen": self.gen.get_state(),
            "act_gen": self.act_gen.get_state(),
        }

    def load_state_dict(self, d: dict) -> None:
        """Restore what state_dict wrote; the agent must have been built with the same shapes."""
        mine = {"method": self.spec.method, "k": self.k, "d": self.d, "obs_dim": self.obs_dim}
        if d["meta"] != mine:
            raise ValueError(f"agent checkpoint is for {d['meta']}, this agent is {mine}")
        if self.task is not None:
            self.task.load_state_dict(d["task"])
        self.heads.load_state_dict(d["heads"])
        self.critic.load_state_dict(d["critic"])
        self.target.load_state_dict(d["target"])
        with torch.no_grad():
            self.log_alpha_task.copy_(d["log_alpha_task"])
            self.log_alpha_param.copy_(d["log_alpha_param"])
        self.critic_opt.load_state_dict(d["critic_opt"])
        self.actor_opt.load_state_dict(d["actor_opt"])
        self.alpha_opt.load_state_dict(d["alpha_opt"])
        self.gen.set_state(d["gen"])
        self.act_gen.set_state(d["act_gen"])


def clamp_logits(logits: torch.Tensor, c: float, mode: str) -> tuple[torch.Tensor, torch.Tensor]:
    """(logits as pi_t reads them, where the clamp cut them) per agent.logits_clamp_mode.

    absolute: clamped to +-c, which passes no gradient past it. relative: less their largest
    (a shift softmax ignores; detached so the gradient is that of the raw logits), clamped
    below at -2c: the same floor on log pi_t, and the largest are never cut. Both leave
    logits within +-c as they are, up to the shift."""
    if mode == "absolute":
        return logits.clamp(-c, c), logits.abs() > c
    z = logits - logits.max(-1, keepdim=True).values.detach()
    return z.clamp(min=-2 * c), z < -2 * c


def make_agent(
    obs_dim: int,
    param_dims: list[int],
    spec: AgentSpec,
    *,
    device: torch.device,
    seed: int,
    reward_max: float | None = None,
):
    """The agent that `spec.method` names (maple, flat, open_loop: this module's Agent;
    dac: agents.dac.DACAgent). `reward_max`: the largest task reward of one call
    (task.reward_scale), for agent.clip_target."""
    if spec.method == "dac":
        from maple_cli.agents.dac import DACAgent

        return DACAgent(obs_dim, param_dims, spec, device=device, seed=seed)
    return Agent(obs_dim, param_dims, spec, device=device, seed=seed, reward_max=reward_max)
