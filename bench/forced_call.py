"""Does the critic rank a primitive where it pays? Force it at a greedy episode's calls and
compare the return it gets with the critic's Q (issue #14).

    python bench/forced_call.py RUN --primitive release [--calls 1 2 3 4 5 6]
        [--seeds 500 501 ...] [--out FILE]

From each reset state (the given seeds; keep the evaluation seeds out, the default 500-519
is not among them) the run's last checkpoint plays one greedy episode, then one more per
call index c in `--calls` in which call c is replaced by `--primitive` (at its head's
greedy parameters) and the greedy policy goes on after it. Episodes are deterministic, so
each forced one shares the greedy one's calls before c. Per (seed, c): the critic's Q at
the state before call c for the greedy pick and for the forced primitive (the min of the
critics at the heads' greedy parameters), and the discounted return (the agent's gamma
per call, its per-call rewards) from call c to the episode's end for both episodes, with
whether each solved the task. A misranking is a state where the forced call returns more
than the greedy one while the critic ranks it below the greedy pick. Returns end at the
time limit, where the critic bootstraps on, so both are cut alike and Q may exceed them.

Stack, round 47's checkpoint: a release forced from a held, aligned hover stacks the cube
and the greedy policy then keeps it stacked (5 per call), while the critic prefers to keep
holding it (atomic, ~3.7 per call).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import torch
from probe_agent import (
    emit,
    greedy_q_at,
    has_checkpoint,
    opened_run,
    play_greedy,
    reset_state_parser,
)

from maple_cli import run_folder as rf
from maple_cli.runner import saved_spec


def discounted(rewards: list[float], gamma: float) -> float:
    """sum_i gamma^i r_i: a return per call from the first reward on."""
    return float(sum(gamma**i * r for i, r in enumerate(rewards)))


def forced_rows(folder: Path, primitive: str, calls: list[int], seeds: list[int]) -> dict:
    """{"names", "gamma", "rows"}: one row per (seed, call) the greedy episode reached:
    the greedy pick there, Q of the pick and of the forced primitive, both returns from
    the call on, whether each episode solved the task, and both episodes' calls."""
    with opened_run(folder) as (spec, env, agent, _):
        names = list(spec.library.names)
        forced, gamma = names.index(primitive), spec.agent.gamma

        def row(env, agent, obs, a, x) -> dict:
            return {"q": greedy_q_at(agent, obs), "pick": int(a)}

        def play(seed: int, at: int | None) -> list[dict]:
            def override(env, obs, call, a, x):
                if call != at:
                    return a, x
                return agent.act(obs, call, deterministic=True, primitive=forced)

            return play_greedy(env, agent, spec.agent.max_calls, [seed], row, override)[seed]

        rows = []
        for seed in seeds:
            greedy = play(seed, None)
            for c in (c for c in calls if c < len(greedy)):
                alt = play(seed, c)
                here = greedy[c]
                rows.append({
                    "seed": seed,
                    "call": c,
                    "pick": names[here["pick"]],
                    "q_pick": here["q"][here["pick"]],
                    "q_forced": here["q"][forced],
                    "g_pick": discounted([r["reward"] for r in greedy[c:]], gamma),
                    "g_forced": discounted([r["reward"] for r in alt[c:]], gamma),
                    "solved_pick": any(r["success"] for r in greedy),
                    "solved_forced": any(r["success"] for r in alt),
                    "calls_pick": [r["primitive"] for r in greedy],
                    "calls_forced": [r["primitive"] for r in alt],
                })  # fmt: skip
    return {"names": names, "gamma": gamma, "rows": rows}


def summary(rows: list[dict], primitive: str) -> dict:
    """Medians of Q minus return for the pick and the forced call, the misrankings, and
    how many of the seeds the greedy policy fails one forced call solves (rescued)."""
    failed = {r["seed"] for r in rows if not r["solved_pick"]}
    rescued = {r["seed"] for r in rows if r["seed"] in failed and r["solved_forced"]}
    rows = [r for r in rows if r["pick"] != primitive]  # forcing the pick changes nothing
    if not rows:
        return {"states": 0}
    better = [r for r in rows if r["g_forced"] > r["g_pick"]]
    return {
        "failed": len(failed),
        "rescued": len(rescued),
        "states": len(rows),
        "bias_pick": float(np.median([r["q_pick"] - r["g_pick"] for r in rows])),
        "bias_forced": float(np.median([r["q_forced"] - r["g_forced"] for r in rows])),
        "forced_better": len(better) / len(rows),
        "misranked": sum(r["q_forced"] < r["q_pick"] for r in better) / len(rows),
        "solved_pick": float(np.mean([r["solved_pick"] for r in rows])),
        "solved_forced": float(np.mean([r["solved_forced"] for r in rows])),
    }


def render(folder: Path, primitive: str, out: dict) -> str:
    rows, s = out["rows"], summary(out["rows"], primitive)
    lines = [
        f"### {folder}: {primitive} forced at greedy calls (gamma {out['gamma']:g})\n",
        f"| seed | call | greedy pick | Q pick | return pick | Q {primitive} | "
        f"return {primitive} | solved (greedy / forced) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['seed']} | {r['call']} | {r['pick']} | {r['q_pick']:.1f} | "
            f"{r['g_pick']:.1f} | {r['q_forced']:.1f} | {r['g_forced']:.1f} | "
            + ("yes" if r["solved_pick"] else "no") + " / "
            + ("yes" if r["solved_forced"] else "no") + " |"
        )  # fmt: skip
    if s["states"] == 0:
        lines.append(f"\nThe greedy policy picked {primitive} at every probed call.")
        return "\n".join(lines) + "\n"
    lines.append(
        f"\nOver the {s['states']} states where the greedy pick is not {primitive}: Q minus "
        f"the return is a median {s['bias_pick']:+.1f} for the greedy pick and "
        f"{s['bias_forced']:+.1f} for {primitive}; {primitive} returns more than the pick in "
        f"{100 * s['forced_better']:.0f}% of them, and the critic ranks it below the pick in "
        f"{100 * s['misranked']:.0f}% (misranked). Episodes solved: "
        f"{100 * s['solved_pick']:.0f}% greedy, {100 * s['solved_forced']:.0f}% forced; of "
        f"the {s['failed']} reset states the greedy episode fails, one forced {primitive} "
        f"solves {s['rescued']}."
    )
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = reset_state_parser(__doc__)
    ap.add_argument("--primitive", required=True, help="the primitive to force, by name")
    ap.add_argument("--calls", type=int, nargs="+", default=[1, 2, 3, 4, 5, 6])
    ap.add_argument("--out", type=Path, help="write the table here (markdown) as well")
    args = ap.parse_args(argv)
    torch.set_num_threads(1)
    if not has_checkpoint(args.run):
        return 2
    names = saved_spec(args.run / rf.SPEC_YAML).library.names
    if args.primitive not in names:
        known = ", ".join(names)
        print(f"error: {args.run}: no primitive {args.primitive!r} in its library (has: "
              f"{known}); give one of those to --primitive", file=sys.stderr)  # fmt: skip
        return 2
    out = forced_rows(args.run, args.primitive, args.calls, args.seeds)
    return emit(render(args.run, args.primitive, out), args.out)


if __name__ == "__main__":
    sys.exit(main())
