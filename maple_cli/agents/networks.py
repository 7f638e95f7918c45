"""Networks of the hierarchical SAC agent, written as stacks of independent MLPs.

Every set of same-shaped networks (the k parameter heads, the twin critics) keeps its weights
in one tensor [n, in, out], so that evaluating all of them is one batched matmul per layer
instead of n small ones. `frozen=True` uses detached weights: the policy loss backpropagates
through the critics into the parameters x without computing (and then discarding) the
critics' weight gradients.
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import nn

HIDDEN_BIAS_INIT = 0.1
"""Hidden-layer bias init of the reference's MLPs (rlkit's b_init_value)."""
CRITIC_LAST_INIT = 3e-3
"""Uniform init range of the critics' last layer (rlkit's default init_w)."""
LAYER_NORM_EPS = 1e-5
"""torch's default epsilon of the critics' optional layer normalisation."""
LOG_2 = math.log(2.0)
LOG_SQRT_2PI = 0.5 * math.log(2.0 * math.pi)


def _init_layer(
    w: torch.Tensor, b: torch.Tensor, last_init: float | None, gen: torch.Generator
) -> None:
    """Hidden layers: U(+-1/sqrt(fan_in)) weights, bias 0.1; last layer: U(+-last_init)."""
    with torch.no_grad():
        if last_init is None:
            bound = 1.0 / math.sqrt(w.shape[-2])
            w.uniform_(-bound, bound, generator=gen)
            b.fill_(HIDDEN_BIAS_INIT)
        else:
            w.uniform_(-last_init, last_init, generator=gen)
            b.uniform_(-last_init, last_init, generator=gen)


class StackedMLP(nn.Module):
    """`n` independent ReLU MLPs of one shape, evaluated together with batched matmuls."""

    def __init__(
        self,
        n: int,
        in_dim: int,
        hidden: list[int],
        out_dim: int,
        last_init: float,
        gen: torch.Generator,
        layer_norm: bool = False,
    ) -> None:
        super().__init__()
        self.n = n
        self.layer_norm = layer_norm
        """Normalise every hidden layer's pre-activation (no learned scale or shift)."""
        sizes = [in_dim, *hidden, out_dim]
        self.weights = nn.ParameterList()
        self.biases = nn.ParameterList()
        for i, (a, b) in enumerate(zip(sizes[:-1], sizes[1:], strict=True)):
            w, bias = torch.empty(n, a, b), torch.empty(n, 1, b)
            _init_layer(w, bias, last_init if i == len(sizes) - 2 else None, gen)
            self.weights.append(nn.Parameter(w))
            self.biases.append(nn.Parameter(bias))

    def hidden(self, x: torch.Tensor) -> torch.Tensor:
        """A hidden layer's activation from its pre-activation x (layer norm, then ReLU)."""
        if self.layer_norm:
            x = F.layer_norm(x, x.shape[-1:], eps=LAYER_NORM_EPS)
        return x.relu_()  # in place: neither baddbmm's nor layer_norm's backward needs x

    def forward(self, x: torch.Tensor, frozen: bool = False) -> torch.Tensor:
        """x [N, in] (shared by every network) or [n, N, in] -> [n, N, out]."""
        if x.dim() == 2:
            x = x.expand(self.n, *x.shape)
        last = len(self.weights) - 1
        for i, (w, b) in enumerate(zip(self.weights, self.biases, strict=True)):
            if frozen:
                w, b = w.detach(), b.detach()
            x = torch.baddbmm(b, x, w)
            if i < last:
                x = self.hidden(x)
        return x

    def forward_one(self, x: torch.Tensor, j: int) -> torch.Tensor:
        """Network j alone on x [N, in] -> [N, out]."""
        last = len(self.weights) - 1
        for i, (w, b) in enumerate(zip(self.weights, self.biases, strict=True)):
            x = torch.addmm(b[j], x, w[j])
            if i < last:
                x = self.hidden(x)
        return x

    def forward_rows(self, x: torch.Tensor, idx: torch.Tensor) -> torch.Tensor:
        """Row r through network idx[r]: x [N, in], idx [N] -> [N, out].

        Each network sees only its own rows (one pass over the batch in all), not the whole
        batch: this is how the critic target evaluates the sampled primitive's head.
        """
        if self.n == 1:
            return self.forward_one(x, 0)
        order = torch.argsort(idx, stable=True)
        counts = torch.bincount(idx, minlength=self.n).tolist()
        chunks = torch.split(x.index_select(0, order), counts)
        outs = [self.forward_one(c, j) for j, c in enumerate(chunks) if c.shape[0] > 0]
        out = torch.empty(x.shape[0], outs[0].shape[1], dtype=x.dtype, device=x.device)
        out[order] = torch.cat(outs)
        return out


class Critics(nn.Module):
    """n critics Q_i(s, one-hot(a), x) (two: the paper's twins; agent.n_critics), stacked;
    the first layer is split by input part. Every use takes their min.

    Splitting W1 = [W_s; W_a; W_x] lets `all_primitives` evaluate Q(s, a, x_a) for every
    primitive a at the cost of one s-projection per batch row: the one-hot part is a row of
    W_a, and only the x part and the deeper layers run k times. `layer_norm` normalises
    every hidden layer's pre-activation (agent.critic_layer_norm). `param_mask` [k, d]
    multiplies primitive a's x by its row before Q sees it (agent.mask_unused_params: zeros
    where a primitive does not use an entry); None leaves x as it is.
    """

    def __init__(
        self,
        obs_dim: int,
        k: int,
        d: int,
        hidden: list[int],
        gen: torch.Generator,
        layer_norm: bool = False,
        param_mask: torch.Tensor | None = None,
        n: int = 2,
    ) -> None:
        super().__init__()
        h = hidden[0]
        w1, b1 = torch.empty(n, obs_dim + k + d, h), torch.empty(n, 1, h)
        _init_layer(w1, b1, None, gen)
        self.obs_dim, self.k, self.d, self.n = obs_dim, k, d, n
        # not persistent: the checkpoint's shape stays the paper's; the spec rebuilds it
        self.register_buffer("param_mask", param_mask, persistent=False)
        self.w1 = nn.Parameter(w1)
        self.b1 = nn.Parameter(b1)
        self.rest = StackedMLP(n, h, hidden[1:], 1, CRITIC_LAST_INIT, gen, layer_norm)

    def forward(
        self, obs: torch.Tensor, action: torch.Tensor, params: torch.Tensor
    ) -> torch.Tensor:
        """Q of the batch's own (a, x): obs [B, O], action [B] int64, params [B, d] -> [n, B]."""
        onehot = F.one_hot(action, self.k).to(obs.dtype)
        if self.param_mask is not None:
            params = params * self.param_mask[action]
        x = torch.cat([obs, onehot, params], dim=1).expand(self.n, -1, -1)
        h = self.rest.hidden(torch.baddbmm(self.b1, x, self.w1))
        return self.rest(h).squeeze(-1)

    def all_primitives(
        self, obs: torch.Tensor, params: torch.Tensor, frozen: bool = False
    ) -> torch.Tensor:
        """Q(s, a, x_a) for every primitive a: obs [B, O], params [k or 1, B, d] -> [n, k, B].

        params with a leading 1 (the flat baseline) is the same x for every primitive.
        """
        w1, b1 = (self.w1.detach(), self.b1.detach()) if frozen else (self.w1, self.b1)
        o, k, n = self.obs_dim, self.k, self.n
        w_s, w_a, w_x = w1[:, :o], w1[:, o : o + k], w1[:, o + k :]
        batch = obs.shape[0]
        hs = torch.baddbmm(b1, obs.expand(n, -1, -1), w_s)  # [n, B, H]
        base = (hs.unsqueeze(1) + w_a.unsqueeze(2)).view(n, k * batch, -1)  # [n, k B, H]
        if params.shape[0] == 1:  # one x for every primitive
            params = params.expand(k, -1, -1)
        if self.param_mask is not None:
            params = params * self.param_mask.unsqueeze(1)
        x = params.reshape(1, k * batch, -1).expand(n, -1, -1)
        h = self.rest.hidden(torch.baddbmm(base, x, w_x))
        return self.rest(h, frozen=frozen).view(n, k, batch)


def tanh_gaussian(
    mean: torch.Tensor,
    log_std: torch.Tensor,
    eps: torch.Tensor,
    mask: torch.Tensor | None = None,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Reparameterised x = tanh(mean + std * eps) and log pi(x), summed over the last axis
    (over the entries where `mask`, broadcast to x, is 1, when given).

    log(1 - tanh(u)^2) is written as 2 (log 2 - u - softplus(-2u)), exact and stable where
    the reference's log(1 - tanh(u)^2 + 1e-6) saturates.
    """
    u = mean + log_std.exp() * eps
    gauss = -0.5 * eps.square() - log_std - LOG_SQRT_2PI
    squash = 2.0 * (LOG_2 - u - F.softplus(-2.0 * u))
    if mask is None:  # summed apart, as before the mask existed (the same floats)
        return torch.tanh(u), gauss.sum(-1) - squash.sum(-1)
    return torch.tanh(u), ((gauss - squash) * mask).sum(-1)


def sample_categorical(logp: torch.Tensor, u: torch.Tensor) -> torch.Tensor:
    """Inverse-CDF draw from log-probabilities logp [B, k] with uniforms u [B] -> [B] int64."""
    cdf = logp.exp().cumsum(-1)
    return (cdf < u.unsqueeze(-1)).sum(-1).clamp_(max=logp.shape[-1] - 1)
