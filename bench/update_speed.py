"""Gradient updates per second at paper sizes: our agent against the reference's pattern.

(a) `maple_cli.agents` (every head once per batch, heads and twin critics as batched
matmuls, critics frozen in the policy loss, one backward pass).
(b) A re-statement of the original code's computation pattern (UT-Austin-RPL/maple,
SACHybridTrainer + PAMDPPolicy): the batch tiled k times and every head run on all k*B rows,
the critics evaluated on the tiled batch with their weight gradients computed (and then
zeroed), every head run on next_obs for the target, separate networks, optimisers and
backward passes, Polyak update parameter by parameter.

Both run interleaved in one process, on the same batch, so machine load hits both alike.
The update's FLOPs are counted analytically (forward and backward of every GEMM that the
implementation runs) and compared with the rate of a large torch.mm measured in the same run.

    python bench/update_speed.py                     # paper sizes, 2 threads
    python bench/update_speed.py --rounds 3 --seconds 5 --threads 1
    OMP_WAIT_POLICY=ACTIVE python bench/update_speed.py --out bench/results/update_speed_active.json
    python bench/update_speed.py --device cuda --out bench/results/update_speed_cuda.json
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import statistics
import time
from pathlib import Path

# Sleeping, not spinning, OpenMP workers: with other processes on the same cores, spinning
# threads made a 2-thread update 7x slower here. Export OMP_WAIT_POLICY=ACTIVE to compare.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

import torch  # noqa: E402
import torch.nn.functional as F  # noqa: E402
from torch import nn  # noqa: E402

from maple_cli.agents import ReplayBuffer, make_agent  # noqa: E402
from maple_cli.spec.schema import AgentSpec  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results"


# ------------------------------------------------------------------ FLOP counting
def gemm(m: int, k: int, n: int, *, dw: bool, dx: bool) -> int:
    """FLOPs of an [m, k] x [k, n] GEMM forward, plus its weight / input gradients."""
    return 2 * m * k * n * (1 + int(dw) + int(dx))


def mlp_flops(m: int, sizes: list[int], *, train: bool, input_grad: bool = False) -> int:
    """FLOPs of one MLP on m rows; train: weight gradients; input_grad: dX of layer 1 too."""
    total = 0
    for i, (a, b) in enumerate(zip(sizes[:-1], sizes[1:], strict=True)):
        total += gemm(m, a, b, dw=train, dx=train and (i > 0 or input_grad))
    return total


def ours_flops(b: int, o: int, k: int, d: int, h: list[int]) -> int:
    """GEMM FLOPs of one maple_cli update (method maple)."""
    critic_in = o + k + d
    f = 0
    # critic target (no grad): task policy and the sampled head on next_obs, target critics
    f += mlp_flops(b, [o, *h, k], train=False)
    f += mlp_flops(b, [o, *h, 2 * d], train=False)
    f += 2 * mlp_flops(b, [critic_in, *h, 1], train=False)
    # critic loss on the batch's (a, x)
    f += 2 * mlp_flops(b, [critic_in, *h, 1], train=True)
    # policy loss: task policy, each head once on B rows
    f += mlp_flops(b, [o, *h, k], train=True)
    f += k * mlp_flops(b, [o, *h, 2 * d], train=True)
    # frozen critics for every primitive: s-projection once, x part and deeper layers k times,
    # input gradients only (dX), no weight gradients
    f += 2 * gemm(b, o, h[0], dw=False, dx=False)
    f += 2 * gemm(k * b, d, h[0], dw=False, dx=True)
    for a, c in zip(h, [*h[1:], 1], strict=True):
        f += 2 * gemm(k * b, a, c, dw=False, dx=True)
    return f


def reference_flops(b: int, o: int, k: int, d: int, h: list[int]) -> int:
    """GEMM FLOPs of one update in the reference's pattern."""
    critic_in = o + k + d
    f = 0
    f += mlp_flops(b, [o, *h, k], train=True)  # task policy on obs
    f += k * mlp_flops(k * b, [o, *h, 2 * d], train=True)  # every head on the tiled batch
    f += 2 * mlp_flops(k * b, [critic_in, *h, 1], train=True, input_grad=True)  # Q, dW wasted
    f += 2 * mlp_flops(b, [critic_in, *h, 1], train=True)  # critic loss
    f += mlp_flops(b, [o, *h, k], train=False)  # task policy on next_obs
    f += k * mlp_flops(b, [o, *h, 2 * d], train=False)  # every head on next_obs
    f += 2 * mlp_flops(b, [critic_in, *h, 1], train=False)  # target critics
    return f


# ------------------------------------------------------------------ the reference pattern
class RefMlp(nn.Module):
    """rlkit-style Mlp: ReLU hidden layers, last layer uniform +-init_w."""

    def __init__(self, sizes: list[int], init_w: float = 1e-3) -> None:
        super().__init__()
        pairs = zip(sizes[:-1], sizes[1:], strict=True)
        self.layers = nn.ModuleList(nn.Linear(a, b) for a, b in pairs)
        nn.init.uniform_(self.layers[-1].weight, -init_w, init_w)
        nn.init.uniform_(self.layers[-1].bias, -init_w, init_w)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        for layer in self.layers[:-1]:
            x = F.relu(layer(x))
        return self.layers[-1](x)


class ReferencePattern:
    """The original trainer's computation for one update (see the module docstring)."""

    def __init__(self, o: int, k: int, d: int, h: list[int], spec: AgentSpec) -> None:
        self.k, self.d, self.spec = k, d, spec
        self.task = RefMlp([o, *h, k])
        self.heads = nn.ModuleList(RefMlp([o, *h, 2 * d]) for _ in range(k))
        self.qf1, self.qf2 = RefMlp([o + k + d, *h, 1], 3e-3), RefMlp([o + k + d, *h, 1], 3e-3)
        self.tqf1, self.tqf2 = RefMlp([o + k + d, *h, 1], 3e-3), RefMlp([o + k + d, *h, 1], 3e-3)
        self.log_alpha_s = torch.zeros(1, requires_grad=True)
        self.log_alpha_p = torch.zeros(1, requires_grad=True)
        lr = spec.lr
        policy_params = [*self.task.parameters(), *self.heads.parameters()]
        self.policy_opt = torch.optim.Adam(policy_params, lr=lr)
        self.qf1_opt = torch.optim.Adam(self.qf1.parameters(), lr=lr)
        self.qf2_opt = torch.optim.Adam(self.qf2.parameters(), lr=lr)
        self.alpha_s_opt = torch.optim.Adam([self.log_alpha_s], lr=lr)
        self.alpha_p_opt = torch.optim.Adam([self.log_alpha_p], lr=lr)

    def _params(self, obs: torch.Tensor, ids: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """ParallelHybridPolicy: every head on every row, then each row's own head picked."""
        outs = torch.stack([head(obs) for head in self.heads], dim=1)
        out = outs[torch.arange(obs.shape[0], device=obs.device), ids]
        mean, log_std = out[:, : self.d], out[:, self.d :].clamp(-20, 2)
        std = log_std.exp()
        u = mean + std * torch.randn_like(mean)
        logp = torch.distributions.Normal(mean, std).log_prob(u).sum(1)
        logp = logp - torch.log(1 - torch.tanh(u) ** 2 + 1e-6).sum(1)
        return torch.tanh(u), logp

    def update(self, batch: dict[str, torch.Tensor]) -> None:
        k, s = self.k, self.spec
        obs, next_obs = batch["obs"], batch["next_obs"]
        b = obs.shape[0]
        target_s, target_p = 0.5 * math.log(k), -float(self.d)
        # policy and alpha losses: every (s, primitive) pair, i.e. the batch tiled k times
        logp_s = F.log_softmax(self.task(obs).clamp(-10, 10), -1).reshape(-1)
        obs_t = obs.repeat_interleave(k, 0)
        ids = torch.arange(k, device=obs.device).repeat(b)
        x, logp_p = self._params(obs_t, ids)
        actions = torch.cat([F.one_hot(ids, k).float(), x], 1)

        def reduce(t: torch.Tensor) -> torch.Tensor:
            return (t * logp_s.exp()).reshape(b, k).sum(1).mean()

        alpha_s_loss = -self.log_alpha_s * reduce(logp_s + target_s).detach()
        alpha_p_loss = -self.log_alpha_p * reduce(logp_p + target_p).detach()
        alpha_s, alpha_p = self.log_alpha_s.exp(), self.log_alpha_p.exp()
        sa = torch.cat([obs_t, actions], 1)
        q_new = torch.min(self.qf1(sa), self.qf2(sa)).squeeze(1)
        policy_loss = reduce(alpha_p * logp_p + alpha_s * logp_s - q_new)
        # critic losses
        sa = torch.cat([obs, F.one_hot(batch["action"], k).float(), batch["params"]], 1)
        q1, q2 = self.qf1(sa).squeeze(1), self.qf2(sa).squeeze(1)
        next_logp = F.log_softmax(self.task(next_obs).clamp(-10, 10), -1)
        next_a = torch.multinomial(next_logp.exp(), 1).squeeze(1)
        next_x, next_logp_p = self._params(next_obs, next_a)
        nsa = torch.cat([next_obs, F.one_hot(next_a, k).float(), next_x], 1)
        tq = torch.min(self.tqf1(nsa), self.tqf2(nsa)).squeeze(1)
        tq = tq - alpha_p * next_logp_p - alpha_s * next_logp.gather(1, next_a[:, None])[:, 0]
        y = (s.reward_scale * batch["reward"] + (1 - batch["done"]) * s.gamma * tq).detach()
        qf1_loss, qf2_loss = F.mse_loss(q1, y), F.mse_loss(q2, y)
        # the original's order of backward passes and steps
        for loss, opt in [
            (alpha_s_loss, self.alpha_s_opt),
            (alpha_p_loss, self.alpha_p_opt),
            (policy_loss, self.policy_opt),
            (qf1_loss, self.qf1_opt),
            (qf2_loss, self.qf2_opt),
        ]:
            opt.zero_grad()
            loss.sum().backward()
            opt.step()
        with torch.no_grad():
            for src, dst in [(self.qf1, self.tqf1), (self.qf2, self.tqf2)]:
                for p, tp in zip(src.parameters(), dst.parameters(), strict=True):
                    tp.data.copy_(tp.data * (1.0 - s.tau) + p.data * s.tau)


# ------------------------------------------------------------------ timing
def sync() -> None:
    """Wait for queued GPU work, so that wall-clock timings cover it (no-op on the CPU)."""
    if torch.cuda.is_available() and torch.cuda.is_initialized():
        torch.cuda.synchronize()


def mm_rate(
    n: int = 4096, reps: int = 6, device: torch.device | None = None
) -> tuple[float, float, float]:
    """fp32 torch.mm rate on n x n matrices (FLOP/s): best single product, sustained over
    all `reps`, and per CPU-second of this process (robust to other processes' load)."""
    a, b = torch.randn(n, n, device=device), torch.randn(n, n, device=device)
    a @ b
    sync()
    best = 0.0
    t0, c0 = time.perf_counter(), time.process_time()
    for _ in range(reps):
        t = time.perf_counter()
        a @ b
        sync()
        best = max(best, 2 * n**3 / (time.perf_counter() - t))
    flops = reps * 2 * n**3
    return best, flops / (time.perf_counter() - t0), flops / (time.process_time() - c0)


def rate(update, batch: dict[str, torch.Tensor], seconds: float) -> tuple[float, float]:
    """Updates per second of wall time and per CPU-second, over at least `seconds`."""
    update(batch)
    sync()
    n, t0, c0 = 0, time.perf_counter(), time.process_time()
    while n < 3 or time.perf_counter() - t0 < seconds:
        update(batch)
        n += 1
        if n % 10 == 0:
            sync()
    sync()
    return n / (time.perf_counter() - t0), n / (time.process_time() - c0)


GEMM_OPS = {"aten::mm", "aten::bmm", "aten::baddbmm", "aten::addmm", "aten::matmul"}


def gemm_share(update, batch: dict[str, torch.Tensor], n: int = 5) -> dict[str, float]:
    """Share of the update's operator time spent in GEMMs, the GEMMs' own time per update
    (what an update would cost if nothing but its GEMMs ran), and the top other operators."""
    from torch.profiler import ProfilerActivity, profile

    update(batch)
    with profile(activities=[ProfilerActivity.CPU]) as prof:
        for _ in range(n):
            update(batch)
    events = prof.key_averages()
    total = sum(e.self_cpu_time_total for e in events)
    gemm = sum(e.self_cpu_time_total for e in events if e.key in GEMM_OPS)
    others = sorted(
        (e for e in events if e.key not in GEMM_OPS), key=lambda e: -e.self_cpu_time_total
    )
    return {
        "gemm_share": gemm / total,
        "gemm_ms_per_update": gemm / n / 1e3,
        "top_other_ops": {e.key: e.self_cpu_time_total / total for e in others[:6]},
    }


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--batch", type=int, default=1024)
    p.add_argument("--obs", type=int, default=50)
    p.add_argument("--k", type=int, default=5)
    p.add_argument("--d", type=int, default=8)
    p.add_argument("--hidden", type=int, nargs="+", default=[256, 256])
    p.add_argument("--threads", type=int, default=os.cpu_count())
    p.add_argument("--rounds", type=int, default=5)
    p.add_argument("--seconds", type=float, default=4.0, help="per implementation per round")
    p.add_argument("--out", type=Path, default=RESULTS / "update_speed.json")
    p.add_argument(
        "--device", default="cpu", choices=["cpu", "cuda"],
        help="cuda: both implementations and the mm rate on the GPU (fp32, TF32 off)",
    )  # fmt: skip
    args = p.parse_args()
    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    device = torch.device(args.device)
    b, o, k, d, h = args.batch, args.obs, args.k, args.d, list(args.hidden)
    spec = AgentSpec(hidden_sizes=h, batch_size=b)
    agent = make_agent(o, [d] * k, spec, device=device, seed=0)
    g = torch.Generator().manual_seed(0)
    batch = {
        "obs": torch.randn(b, o, generator=g),
        "next_obs": torch.randn(b, o, generator=g),
        "call_index": torch.randint(0, 20, (b,), generator=g),
        "next_call_index": torch.randint(0, 20, (b,), generator=g),
        "action": torch.randint(0, k, (b,), generator=g),
        "params": torch.rand(b, d, generator=g) * 2 - 1,
        "reward": torch.randn(b, generator=g),
        "done": (torch.rand(b, generator=g) < 0.05).float(),
    }
    batch = {key: v.to(device) for key, v in batch.items()}
    if device.type == "cuda":
        torch.backends.cuda.matmul.allow_tf32 = False  # fp32 rates, as on the CPU
    with device:  # the reference pattern's networks and temperatures
        ref = ReferencePattern(o, k, d, h, spec)
    f_ours, f_ref = ours_flops(b, o, k, d, h), reference_flops(b, o, k, d, h)
    load_before = os.getloadavg()
    rows = []
    for r in range(args.rounds):
        mm_best, mm_sus, mm_cpu = mm_rate(device=device)
        ours, ours_cpu = rate(lambda bt: agent.update(bt, 1000), batch, args.seconds)
        theirs, theirs_cpu = rate(ref.update, batch, args.seconds)
        rows.append(
            {
                "round": r,
                "mm_gflops": mm_best / 1e9,
                "mm_gflops_sustained": mm_sus / 1e9,
                "mm_gflops_per_cpu_s": mm_cpu / 1e9,
                "ours_ups": ours,
                "ref_ups": theirs,
                "ours_ups_per_cpu_s": ours_cpu,
                "ref_ups_per_cpu_s": theirs_cpu,
            }
        )
        print(
            f"round {r}: mm {mm_best / 1e9:6.1f} GFLOP/s | ours {ours:6.2f} upd/s "
            f"({f_ours * ours / 1e9:6.1f} GFLOP/s) | reference {theirs:6.2f} upd/s | "
            f"x{ours / theirs:4.2f} | per CPU-s: mm {mm_cpu / 1e9:6.1f} GFLOP, ours "
            f"{ours_cpu:5.2f} upd ({f_ours * ours_cpu / 1e9:5.1f} GFLOP), ref {theirs_cpu:5.2f}",
            flush=True,
        )
    load_after = os.getloadavg()
    med = {key: statistics.median(row[key] for row in rows) for key in rows[0] if key != "round"}
    ratios = [row["ours_ups"] / row["ref_ups"] for row in rows]
    best_mm = max(row["mm_gflops"] for row in rows)
    result = {
        "sizes": {"batch": b, "obs": o, "k": k, "d": d, "hidden": h},
        "threads": args.threads,
        "omp_wait_policy": os.environ.get("OMP_WAIT_POLICY"),
        "cpu": platform.processor() or platform.machine(),
        "torch": torch.__version__,
        "load_avg_before": load_before,
        "load_avg_after": load_after,
        "rounds": rows,
        "ours_updates_per_s": med["ours_ups"],
        "reference_updates_per_s": med["ref_ups"],
        "speedup_median": statistics.median(ratios),
        "flops_per_update_ours": f_ours,
        "flops_per_update_reference": f_ref,
        "mm_gflops_median": med["mm_gflops"],
        "mm_gflops_best": best_mm,
        "ours_gflops": f_ours * med["ours_ups"] / 1e9,
        "reference_gflops": f_ref * med["ref_ups"] / 1e9,
        "ours_fraction_of_mm": f_ours * med["ours_ups"] / 1e9 / med["mm_gflops"],
        "speedup_per_cpu_s": med["ours_ups_per_cpu_s"] / med["ref_ups_per_cpu_s"],
        "ours_fraction_of_mm_per_cpu_s": f_ours
        * med["ours_ups_per_cpu_s"]
        / 1e9
        / med["mm_gflops_per_cpu_s"],
        "replay_buffer_nbytes_1e6": ReplayBuffer(1_000_000, o, d, spec.max_calls).nbytes,
    }
    result["device"] = torch.cuda.get_device_name() if device.type == "cuda" else "cpu"
    if device.type == "cpu":  # the CPU profiler's op times are not GPU kernel times
        prof = gemm_share(lambda bt: agent.update(bt, 1000), batch)
        result["ours_profile"] = prof
        result["ours_gemm_only_gflops"] = f_ours / (prof["gemm_ms_per_update"] / 1e3) / 1e9
        result["ours_gemm_only_fraction_of_mm"] = result["ours_gemm_only_gflops"] / med["mm_gflops"]
    print(json.dumps({key: v for key, v in result.items() if key != "rounds"}, indent=1))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=1) + "\n")
    args.out.with_suffix(".md").write_text(summary(result))


def summary(r: dict) -> str:
    """The result as a short Markdown table (written next to the JSON)."""
    s = r["sizes"]
    cpu = r.get("device", "cpu") == "cpu"  # per CPU-second figures mean nothing on a GPU
    lines = [
        f"# Update speed: batch {s['batch']}, obs {s['obs']}, k {s['k']}, d {s['d']}, "
        f"hidden {s['hidden']}, {r['threads']} thread(s) (OMP_WAIT_POLICY "
        f"{r['omp_wait_policy']}), torch {r['torch']}, device {r.get('device', 'cpu')}",
        "",
        f"Load average before / after: {r['load_avg_before'][0]:.2f} / "
        f"{r['load_avg_after'][0]:.2f} (1 min).",
        "",
        "| | ours | reference pattern |",
        "|---|---|---|",
        f"| GFLOP per update (GEMMs, fwd + bwd) | {r['flops_per_update_ours'] / 1e9:.2f} | "
        f"{r['flops_per_update_reference'] / 1e9:.2f} |",
        f"| updates/s (wall, median of rounds) | {r['ours_updates_per_s']:.2f} | "
        f"{r['reference_updates_per_s']:.2f} |",
        f"| achieved GFLOP/s | {r['ours_gflops']:.1f} | {r['reference_gflops']:.1f} |",
        "",
        f"Speed-up (median of per-round ratios): {r['speedup_median']:.2f}x"
        + (f"; per CPU-second: {r['speedup_per_cpu_s']:.2f}x." if cpu else "."),
        f"torch.mm 4096 rate: {r['mm_gflops_median']:.1f} GFLOP/s (median of per-round best); "
        f"ours reaches {100 * r['ours_fraction_of_mm']:.0f}% of it"
        + (f" ({100 * r['ours_fraction_of_mm_per_cpu_s']:.0f}% per CPU-second)." if cpu else "."),
        f"Replay buffer, 1e6 calls at these sizes: {r['replay_buffer_nbytes_1e6'] / 1e6:.0f} MB.",
        "",
    ]
    if "ours_profile" in r:
        prof = r["ours_profile"]
        top = ", ".join(f"{k} {100 * v:.0f}%" for k, v in prof["top_other_ops"].items())
        lines += [
            f"Operator time of our update: GEMMs {100 * prof['gemm_share']:.0f}%; "
            f"largest others: {top}.",
            f"The update's GEMMs alone take {prof['gemm_ms_per_update']:.1f} ms (profiled): "
            f"{r['ours_gemm_only_gflops']:.1f} GFLOP/s, "
            f"{100 * r['ours_gemm_only_fraction_of_mm']:.0f}% of the torch.mm rate. That is the "
            "ceiling of any implementation that issues these GEMMs, whatever it does around them.",
            "",
        ]
    return "\n".join(lines)


if __name__ == "__main__":
    main()
