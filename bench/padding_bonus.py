"""How much of each primitive's Q comes from the parameter entries it does not use
(issue #14; agent.mask_unused_params).

    python bench/padding_bonus.py RUN [--seeds 500 501 ...] [--samples 512] [--json]

A head outputs the library's largest parameter size; a primitive reads only its own first
d_a entries. Where the critic sees the rest (the paper's padding), the head's loss moves
those entries to wherever the critic rates them highest, so Q at the greedy parameters can
carry a bonus for entries that change nothing. Per reset state (the given seeds; the
default 500-519 is not among the evaluation seeds) and primitive: Q at the greedy
parameters (tanh of the head's mean; the twin critics' min) minus the mean Q with the
unused entries drawn uniformly from [-1, 1] and the used ones kept, and the std of Q over
those draws. Medians over the states. A masked run's bonus is 0 by construction.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import torch
from probe_agent import greedy_q, has_checkpoint, opened_run, reset_state_parser


def bonus(folder: Path, seeds: list[int], samples: int) -> dict:
    """{primitive: {"used", "q_greedy", "bonus", "std"}}: medians over the reset states."""
    g = torch.Generator().manual_seed(0)
    rows = []
    with opened_run(folder) as (spec, env, agent, _):
        names, dims = list(spec.library.names), list(env.param_dims)
        if agent.variant.shared_head:
            raise SystemExit(f"error: {folder}: a {spec.agent.method} run (one head for every "
                             "primitive); this probe reads per-primitive heads")  # fmt: skip
        for seed in seeds:
            o = torch.as_tensor(env.reset(seed), dtype=torch.float32)[None]
            with torch.no_grad():
                mean, _ = agent._mean_log_std(agent.heads(o))  # [heads, 1, d]
                q = greedy_q(agent, o, mean)[:, 0]
                x = torch.tanh(mean).expand(-1, samples, -1).clone()
                for k, dk in enumerate(dims):
                    n = x.shape[-1] - dk
                    x[k, :, dk:] = torch.rand(samples, n, generator=g) * 2 - 1
                qu = agent.critic.all_primitives(o.expand(samples, -1), x, frozen=True)
                qu = qu.min(0).values  # [k, samples]
            rows.append((q.numpy(), qu.mean(1).numpy(), qu.std(1).numpy()))
    q, qm, qs = (np.array([r[i] for r in rows]) for i in range(3))
    return {
        name: {
            "used": dims[k],
            "q_greedy": float(np.median(q[:, k])),
            "bonus": float(np.median(q[:, k] - qm[:, k])),
            "std": float(np.median(qs[:, k])),
        }
        for k, name in enumerate(names)
    }


def render(folder: Path, out: dict) -> str:
    d = max(r["used"] for r in out.values())
    lines = [f"### {folder}: Q from the unused parameter entries (of {d})\n"]
    lines.append(
        "| primitive | entries used | Q, greedy | greedy - unused drawn | std over draws |"
    )
    lines.append("|---|---|---|---|---|")
    for name, r in out.items():
        lines.append(
            f"| {name} | {r['used']} | {r['q_greedy']:.1f} | {r['bonus']:.2f} | {r['std']:.2f} |"
        )
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = reset_state_parser(__doc__)
    ap.add_argument("--samples", type=int, default=512, help="draws of the unused entries")
    ap.add_argument("--json", action="store_true", help="print JSON instead of the table")
    args = ap.parse_args(argv)
    torch.set_num_threads(1)
    if not has_checkpoint(args.run):
        return 2
    out = bonus(args.run, args.seeds, args.samples)
    print(json.dumps(out, indent=1) if args.json else render(args.run, out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
