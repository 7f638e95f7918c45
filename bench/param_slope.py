"""Where each parameter head sits in its box, and which way the critic pulls it (issue #14).

    python bench/param_slope.py RUN [--n 4096] [--bins grasp:3] [--json FILE]

Over the newest `--n` replay states of a run's last checkpoint, per primitive and used
parameter: the median greedy value tanh(mean), the share of states where it sits at the box's
edge (|tanh mean| > 0.9), the median std of the head's Gaussian (before the tanh: how far
the training policy explores around the greedy value, in the box's half-widths near its
middle), the critic's slope dQ/dx there (min of the twin critics, median over
the states) and the share of states where that slope has the median's sign, and Q over the
parameter's range with the other parameters at their greedy values. The policy loss moves a
head's mean along the slope; where the task's reward does not depend on a parameter (a yaw
that every face of a cube accepts), a slope of one sign across states is what pushes the head
to an edge. Padded dimensions are left out of the rows (the environment ignores them); one
line gives their median std per primitive: how much of the parameter entropy they hold.

`--bins PRIMITIVE:DIM` adds the data behind the slope: the stored rewards of that primitive's
calls by the parameter's value (five bins over [-1, 1]), in successive windows of the buffer
(oldest first: the warm-up's uniform draws, then the policy's). A parameter that the reward
does not rank shows flat bins in the warm-up; later windows rank the bins the head has moved
to only because the calls stored there came later, when the other parameters were better.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import torch
from probe_agent import load_agent, newest

EDGE = 0.9
"""|tanh mean| above which a greedy parameter counts as at its box's edge."""
GRID = (-1.0, -0.5, 0.0, 0.5, 1.0)
"""Values of one parameter at which Q is profiled, the others held at their greedy values."""
BINS = np.linspace(-1.0, 1.0, 6)
"""Edges of the five parameter bins of `--bins`."""
WINDOWS = 6
"""Successive buffer windows of `--bins`, oldest first."""


def slopes(spec, agent, state: dict, n: int) -> dict:
    """One row per primitive and used parameter over the newest `n` transitions of a loaded
    checkpoint (`load_agent`): the greedy value, its share at the edge, the policy's own
    spread there (the Gaussian's std before the tanh), the critic's slope and Q over the
    GRID."""
    names, dims = list(spec.library.names), agent.param_dims  # the agent's are the task's
    idx, obs = newest(state, n)
    with torch.no_grad():
        mean, log_std = agent._mean_log_std(agent.heads(obs))  # [heads, B, d]
    greedy, std = torch.tanh(mean), log_std.exp()
    if greedy.shape[0] == 1:  # one shared head (flat): the same x for every primitive
        greedy, std = greedy.expand(agent.k, -1, -1), std.expand(agent.k, -1, -1)
    x = greedy.clone().requires_grad_(True)
    q = agent.critic.all_primitives(obs, x, frozen=True).min(0).values  # [k, B]
    (grad,) = torch.autograd.grad(q.sum(), x)
    rows, pads = [], []
    for a, (name, dim) in enumerate(zip(names, dims, strict=True)):
        for j in range(dim):
            g = grad[a, :, j].numpy()
            v = greedy[a, :, j].detach().numpy()
            med = float(np.median(g))
            profile = []
            with torch.no_grad():
                for value in GRID:
                    xs = greedy.detach().clone()
                    xs[a, :, j] = value
                    qa = agent.critic.all_primitives(obs, xs, frozen=True).min(0).values[a]
                    profile.append(float(qa.mean()))
            rows.append({
                "primitive": name,
                "dim": j,
                "greedy_median": float(np.median(v)),
                "at_edge": float(np.mean(np.abs(v) > EDGE)),
                "std_median": float(std[a, :, j].median()),
                "slope_median": med,
                "slope_agree": float(np.mean(np.sign(g) == np.sign(med))),
                "q_profile": profile,
            })  # fmt: skip
        if dim < std.shape[-1]:  # the padded dimensions' spread, for the entropy they hold
            pads.append({"primitive": name, "dims": std.shape[-1] - dim,
                         "std_median": float(std[a, :, dim:].median())})  # fmt: skip
    return {
        "epoch": state.get("counters", {}).get("epoch"),
        "transitions": len(idx),
        "rows": rows,
        "padded": pads,
    }


def reward_bins(spec, state: dict, primitive: str, dim: int) -> list[dict]:
    """Per buffer window of a loaded checkpoint (oldest first): its calls of `primitive`,
    their mean parameter `dim`, and per bin of that parameter the count and mean reward."""
    names = list(spec.library.names)
    if primitive not in names:
        raise SystemExit(f"error: --bins: no primitive '{primitive}' (library: {', '.join(names)})")
    buf = state["buffer"]
    width = np.asarray(buf["params"]).shape[1]
    if not 0 <= dim < width:
        raise SystemExit(f"error: --bins {primitive}:{dim}: DIM runs 0-{width - 1}")
    size, ptr, cap = int(buf["size"]), int(buf["ptr"]), int(buf["capacity"])
    order = np.arange(size) if size < cap else (ptr + np.arange(size)) % cap  # oldest first
    action = np.asarray(buf["action"])[order]
    value = np.asarray(buf["params"])[order][:, dim]
    reward = np.asarray(buf["reward"])[order]
    out = []
    for w in np.array_split(np.arange(size), WINDOWS):
        mine = w[action[w] == names.index(primitive)]
        b = np.digitize(value[mine], BINS[1:-1])
        out.append({
            "transitions": [int(w[0]), int(w[-1]) + 1] if len(w) else [0, 0],
            "calls": len(mine),
            "mean_value": float(value[mine].mean()) if len(mine) else None,
            "bins": [
                {"n": int((b == i).sum()),
                 "reward": float(reward[mine][b == i].mean()) if (b == i).any() else None}
                for i in range(len(BINS) - 1)
            ],
        })  # fmt: skip
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path)
    ap.add_argument("--n", type=int, default=4096, help="newest transitions probed")
    ap.add_argument("--bins", metavar="PRIMITIVE:DIM", help="stored rewards by a parameter's value")
    ap.add_argument("--json", type=Path, help="also write the numbers here")
    args = ap.parse_args(argv)
    torch.set_num_threads(1)
    spec, agent, state = load_agent(args.run)
    out = {"run": str(args.run), **slopes(spec, agent, state, args.n)}
    print(f"{out['run']}: epoch {out['epoch']}, {out['transitions']} newest transitions\n")
    grid = " | ".join(f"Q at {g:+.1f}" for g in GRID)
    print(f"| primitive | dim | greedy (median) | at edge | std | dQ/dx (median) | same sign "
          f"| {grid} |")  # fmt: skip
    print("|---|---|---|---|---|---|---|" + "---|" * len(GRID))
    for r in out["rows"]:
        prof = " | ".join(f"{q:.2f}" for q in r["q_profile"])
        print(
            f"| {r['primitive']} | {r['dim']} | {r['greedy_median']:+.2f} | "
            f"{100 * r['at_edge']:.0f}% | {r['std_median']:.3f} | {r['slope_median']:+.3f} | "
            f"{100 * r['slope_agree']:.0f}% | {prof} |"
        )
    pads = ", ".join(f"{r['primitive']} {r['std_median']:.3f} ({r['dims']})" for r in out["padded"])
    print(f"\nPadded dimensions, median std (how many): {pads or 'none'}")
    if args.bins:
        primitive, _, dim = args.bins.partition(":")
        if not dim.isdigit():
            raise SystemExit(f"error: --bins {args.bins}: give PRIMITIVE:DIM, e.g. grasp:3")
        out["bins"] = reward_bins(spec, state, primitive, int(dim))
        edges = [f"{lo:+.1f}..{hi:+.1f}" for lo, hi in zip(BINS[:-1], BINS[1:], strict=True)]
        print(f"\nStored rewards of {primitive}'s calls by parameter {dim} (count: mean reward):\n")
        print(f"| transitions | calls | mean value | {' | '.join(edges)} |")
        print("|---|---|---|" + "---|" * len(edges))
        for w in out["bins"]:
            cells = " | ".join(
                "-" if c["reward"] is None else f"{c['n']}: {c['reward']:.2f}" for c in w["bins"]
            )
            mean = "-" if w["mean_value"] is None else f"{w['mean_value']:+.2f}"
            span = f"{w['transitions'][0]}-{w['transitions'][1]}"
            print(f"| {span} | {w['calls']} | {mean} | {cells} |")
    if args.json:
        args.json.write_text(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
