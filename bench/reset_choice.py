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
"""

from __future__ import annotations

import argparse
import sys
from collections import Counter
from pathlib import Path

import numpy as np
import torch
from probe_agent import greedy_episodes, greedy_q

from maple_cli import run_folder as rf
from maple_cli.runner import saved_spec


def reset_rows(folder: Path, seeds: list[int]) -> tuple[list[str], list[dict]]:
    """(primitive names, one row per seed): pi_t and Q at the reset state, the greedy pick,
    Q's argmax, the episode's calls and whether it solved the task."""
    spec = saved_spec(folder / rf.SPEC_YAML)

    def row(env, agent, obs, a, x) -> dict:
        # every call's state is probed (one forward pass); the rows keep the first call's
        o = torch.as_tensor(obs, dtype=torch.float32)[None]
        with torch.no_grad():
            pi = agent._task_logp(o, torch.zeros(1, dtype=torch.int64)).exp()[0]
            mean, _ = agent._mean_log_std(agent.heads(o))
            q = greedy_q(agent, o, mean)[:, 0]
        return {"pi": pi.tolist(), "q": q.tolist(), "greedy": int(a)}

    episodes = greedy_episodes(folder, spec.task.env, seeds, row)
    rows = []
    for seed in seeds:
        ep = episodes[seed]
        head = ep[0]
        rows.append({
            "seed": seed,
            "pi": head["pi"],
            "q": head["q"],
            "greedy": head["greedy"],
            "q_argmax": int(np.argmax(head["q"])),
            "calls": [r["primitive"] for r in ep],
            "solved": any(r["success"] for r in ep),
        })  # fmt: skip
    return list(spec.library.names), rows


def summary(names: list[str], rows: list[dict]) -> dict:
    """The shares and spreads the module docstring lists."""
    q = np.array([r["q"] for r in rows])
    top2 = np.sort(q, axis=1)[:, -2:]
    picks = Counter(names[r["greedy"]] for r in rows)
    return {
        "states": len(rows),
        "greedy_share": {n: picks[n] / len(rows) for n in names if picks[n]},
        "greedy_is_q_argmax": float(np.mean([r["greedy"] == r["q_argmax"] for r in rows])),
        "q_gap_median": float(np.median(top2[:, 1] - top2[:, 0])),
        "q_best_iqr": [float(v) for v in np.percentile(q.max(1), [25, 50, 75])],
        "pi_max_median": float(np.median([max(r["pi"]) for r in rows])),
        "solved": float(np.mean([r["solved"] for r in rows])),
    }


def render(folder: Path, names: list[str], rows: list[dict], first: int) -> str:
    s = summary(names, rows)
    out = [f"### {folder}: greedy choice at {s['states']} reset states\n"]
    pis, qs = (" | ".join(f"{what} {n}" for n in names) for what in ("pi", "Q"))
    out.append(f"| seed | {pis} | {qs} | greedy | Q argmax | first {first} calls | solved |")
    out.append("|---" * (2 * len(names) + 5) + "|")
    for r in rows:
        calls = ", ".join(r["calls"][:first])
        out.append(
            f"| {r['seed']} | " + " | ".join(f"{p:.2f}" for p in r["pi"]) + " | "
            + " | ".join(f"{v:.1f}" for v in r["q"])
            + f" | {names[r['greedy']]} | {names[r['q_argmax']]} | {calls} | "
            + ("yes" if r["solved"] else "no") + " |"
        )  # fmt: skip
    shares = ", ".join(f"{n} {100 * v:.0f}%" for n, v in s["greedy_share"].items())
    lo, mid, hi = s["q_best_iqr"]
    out.append(
        f"\nGreedy picks: {shares}; the greedy pick is Q's argmax in "
        f"{100 * s['greedy_is_q_argmax']:.0f}% of the states; Q's best two primitives differ "
        f"by a median {s['q_gap_median']:.1f}, while Q's best varies over the states "
        f"{lo:.1f} / {mid:.1f} / {hi:.1f} (quartiles); the median largest pi_t is "
        f"{s['pi_max_median']:.2f}; solved {100 * s['solved']:.0f}%."
    )
    return "\n".join(out) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path)
    ap.add_argument("--seeds", type=int, nargs="+", default=list(range(500, 520)))
    ap.add_argument("--first", type=int, default=6, help="calls of each episode shown")
    ap.add_argument("--out", type=Path, help="write the table here (markdown) as well")
    args = ap.parse_args(argv)
    torch.set_num_threads(1)
    if not (args.run / rf.CHECKPOINT).is_file():
        print(f"error: {args.run}: no {rf.CHECKPOINT}; give a run folder with its checkpoint",
              file=sys.stderr)  # fmt: skip
        return 2
    names, rows = reset_rows(args.run, args.seeds)
    text = render(args.run, names, rows, args.first)
    print(text)
    if args.out:
        args.out.write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
