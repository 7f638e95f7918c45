"""What the greedy task policy picks from reset states, and how far apart its critic ranks
the primitives there (issue #14).

    python bench/reset_choice.py RUN [--seeds 500 501 ...] [--first 6] [--out FILE]

A greedy evaluation episode that opens with a call that leaves the state as it is (a
release with nothing held) repeats it until the time limit: the deterministic policy sees
the same state again. Whether that is the critic's ranking or the task policy's lag shows
at the reset: per reset state (the given seeds; keep the evaluation seeds out, the default
500-519 is not among them), the task policy's pi_t(k | s) at call 0, the critic's
Q(s, k, tanh mean_k) (the min of the twin critics at each head's greedy parameters), the
greedy pick and Q's own argmax, then the episode's first `--first` calls and whether it
solved the task. The summary: the greedy picks' shares, how often the greedy pick is Q's
argmax, the median gap between Q's best and second-best primitive against the spread of
Q's best across the reset states, and the median largest pi_t.

Why the gap is small there: if a call leaves the state s as it is, its value is
r + gamma V(s), with V(s) = sum_k pi_t(k | s) Q(s, k) (the critic's target, no entropy
term), so it trails Q's best by (1 - gamma) Q_best + gamma (Q_best - V) - r: the
discount's share of the value plus the task policy's spread under its best. Both terms are
given at the reset states (V at the heads' greedy parameters), with the share of unsolved
episodes that get stuck (a call after which no observation entry moved more than 1e-3, so
the next call repeats it; a release from the reset settles the arm over 2-3 calls first)
and the call where they do. Whether the critic holds the identity there:
bench/bellman_residual.py.
"""

from __future__ import annotations

import sys
from collections import Counter
from pathlib import Path

import numpy as np
import torch
from probe_agent import emit, greedy_episodes, greedy_q_at, has_checkpoint, reset_state_parser

from maple_cli import run_folder as rf
from maple_cli.runner import saved_spec

STUCK_TOL = 1e-3  # largest change of any observation entry for a call to count as a no-op


def reset_rows(folder: Path, seeds: list[int]) -> tuple[list[str], float, list[dict]]:
    """(primitive names, gamma, one row per seed): pi_t and Q at the reset state, the
    greedy pick, Q's argmax and V; the episode's calls, whether it solved the task, and
    where it got stuck (call index, or None)."""
    spec = saved_spec(folder / rf.SPEC_YAML)
    gamma = spec.agent.gamma

    def row(env, agent, obs, a, x) -> dict:
        # every call's state is probed (one forward pass); the rows keep the first call's
        o = torch.as_tensor(obs, dtype=torch.float32)[None]
        with torch.no_grad():
            pi = agent._task_logp(o, torch.zeros(1, dtype=torch.int64))[0].exp()[0]
        return {"pi": pi.tolist(), "q": greedy_q_at(agent, obs), "greedy": int(a), "obs": obs}

    episodes = greedy_episodes(folder, spec.task.env, seeds, row)
    rows = []
    for seed in seeds:
        ep = episodes[seed]
        head = ep[0]
        moves = [np.abs(a["obs"] - b["obs"]).max() for a, b in zip(ep, ep[1:], strict=False)]
        solved = any(r["success"] for r in ep)  # a solved episode may settle after it
        stuck = None if solved else next((i for i, m in enumerate(moves) if m < STUCK_TOL), None)
        rows.append({
            "seed": seed,
            "pi": head["pi"],
            "q": head["q"],
            "greedy": head["greedy"],
            "q_argmax": int(np.argmax(head["q"])),
            "v": float(np.dot(head["pi"], head["q"])),
            "stuck_at": stuck,
            "calls": [r["primitive"] for r in ep],
            "solved": solved,
        })  # fmt: skip
    return list(spec.library.names), gamma, rows


def summary(names: list[str], gamma: float, rows: list[dict]) -> dict:
    """The shares, spreads and terms the module docstring lists."""
    q = np.array([r["q"] for r in rows])
    top2 = np.sort(q, axis=1)[:, -2:]
    v = np.array([r["v"] for r in rows])
    stuck = [r["stuck_at"] for r in rows if r["stuck_at"] is not None]
    picks = Counter(names[r["greedy"]] for r in rows)
    return {
        "states": len(rows),
        "greedy_share": {n: picks[n] / len(rows) for n in names if picks[n]},
        "greedy_is_q_argmax": float(np.mean([r["greedy"] == r["q_argmax"] for r in rows])),
        "q_gap_median": float(np.median(top2[:, 1] - top2[:, 0])),
        "q_best_iqr": [float(v) for v in np.percentile(q.max(1), [25, 50, 75])],
        "pi_max_median": float(np.median([max(r["pi"]) for r in rows])),
        "gamma": gamma,
        "discount_term_median": float(np.median((1 - gamma) * q.max(1))),
        "spread_term_median": float(np.median(q.max(1) - v)),
        "stuck_share": len(stuck) / len(rows),
        "stuck_at_median": float(np.median(stuck)) if stuck else None,
        "solved": float(np.mean([r["solved"] for r in rows])),
    }


def render(folder: Path, names: list[str], gamma: float, rows: list[dict], first: int) -> str:
    s = summary(names, gamma, rows)
    out = [f"### {folder}: greedy choice at {s['states']} reset states\n"]
    pis, qs = (" | ".join(f"{what} {n}" for n in names) for what in ("pi", "Q"))
    out.append(
        f"| seed | {pis} | {qs} | greedy | Q argmax | first {first} calls | solved "
        "| stuck at call |"
    )
    out.append("|---" * (2 * len(names) + 6) + "|")
    for r in rows:
        calls = ", ".join(r["calls"][:first])
        out.append(
            f"| {r['seed']} | " + " | ".join(f"{p:.2f}" for p in r["pi"]) + " | "
            + " | ".join(f"{v:.1f}" for v in r["q"])
            + f" | {names[r['greedy']]} | {names[r['q_argmax']]} | {calls} | "
            + ("yes" if r["solved"] else "no") + " | "
            + ("" if r["stuck_at"] is None else str(r["stuck_at"])) + " |"
        )  # fmt: skip
    shares = ", ".join(f"{n} {100 * v:.0f}%" for n, v in s["greedy_share"].items())
    lo, mid, hi = s["q_best_iqr"]
    out.append(
        f"\nGreedy picks: {shares}; the greedy pick is Q's argmax in "
        f"{100 * s['greedy_is_q_argmax']:.0f}% of the states; Q's best two primitives differ "
        f"by a median {s['q_gap_median']:.1f}, while Q's best varies over the states "
        f"{lo:.1f} / {mid:.1f} / {hi:.1f} (quartiles); the median largest pi_t is "
        f"{s['pi_max_median']:.2f}; solved {100 * s['solved']:.0f}%. A call that leaves the "
        f"state as it is trails Q's best by (1 - gamma) Q_best + gamma (Q_best - V) - r: here "
        f"(1 - {gamma:g}) Q_best is a median {s['discount_term_median']:.1f}, Q_best - V "
        f"{s['spread_term_median']:.1f}. {100 * s['stuck_share']:.0f}% of the episodes get "
        "stuck unsolved (a call that leaves the state as it is)"
    )
    if s["stuck_at_median"] is not None:
        out[-1] += f", at call {s['stuck_at_median']:.0f} (median)"
    out[-1] += "."
    return "\n".join(out) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = reset_state_parser(__doc__)
    ap.add_argument("--first", type=int, default=6, help="calls of each episode shown")
    ap.add_argument("--out", type=Path, help="write the table here (markdown) as well")
    args = ap.parse_args(argv)
    torch.set_num_threads(1)
    if not has_checkpoint(args.run):
        return 2
    names, gamma, rows = reset_rows(args.run, args.seeds)
    return emit(render(args.run, names, gamma, rows, args.first), args.out)


if __name__ == "__main__":
    sys.exit(main())
