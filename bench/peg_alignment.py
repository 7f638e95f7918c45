"""Where a PegInsertion policy leaves the peg: its deterministic episodes, call by call.

    python bench/peg_alignment.py runs/search/r22/peg_insertion/maple/seed_100 --seeds 7 8

Per call: the primitive, its used parameters, the call's reward, whether the handle is
held, the peg's (t, d, cos) against the hole after the call (success: |t| <= 0.05, d <
0.05, cos > 0.95; the hole leaves 1 cm of clearance on each side of the shaft, so entering
takes d under ~0.01), and the critic's min-Q, at the state the call starts from, of the
call made and of PUSH (an atomic call straight along the hole's axis, world -y, gripper
closed). `--push-after K` makes every call from the K-th on that push: what a straight
push from the policy's own state would have earned. `--fix dyaw=0 [grip=1 ...]` sets those
entries of the policy's own atomic calls (the counterfactual that tells which entry turns
the peg away from the axis, round 28). Written to tell a policy that never
aligns the peg from one that aligns it and never pushes it in (issue #14, round 22). Give
seeds outside the run's evaluation seeds (drawn from SeedSequence([seed, 1]); small
integers are not among them).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import torch
from probe_agent import greedy_episodes

from maple_cli import control


def min_q(agent, obs: np.ndarray, a: int, x: np.ndarray) -> float:
    """The critics' min Q(s, a, x) (the target the task policy is trained against)."""
    o = torch.as_tensor(obs, dtype=torch.float32).reshape(1, -1)
    with torch.no_grad():
        q = agent.critic(o, torch.tensor([a]), torch.as_tensor(x, dtype=torch.float32)[None])
    return float(q.min())


ATOMIC_ENTRIES = control.atomic_entries("position_yaw", True)  # PegInsertion's controller


def push_call(env) -> tuple[int, np.ndarray]:
    """PUSH: an atomic call straight along the hole's axis (dy = -1), gripper closed."""
    atomic = env.names.index("atomic")
    push = np.zeros(env.max_param_dim, dtype=np.float32)
    push[[1, env.param_dims[atomic] - 1]] = -1.0, 1.0
    return atomic, push


def traces(
    folder: Path,
    seeds: list[int],
    push_after: int | None = None,
    fix: dict[str, float] | None = None,
) -> dict[int, list]:
    """One deterministic episode of the run's last checkpoint per seed; one row per call."""
    fixed = {ATOMIC_ENTRIES.index(name): value for name, value in (fix or {}).items()}

    def override(env, obs, call: int, a: int, x: np.ndarray) -> tuple[int, np.ndarray]:
        atomic, push = push_call(env)
        if push_after is not None and call >= push_after:
            return atomic, push
        if a == atomic and fixed:
            x = x.copy()
            x[list(fixed)] = list(fixed.values())
        return a, x

    def row(env, agent, obs: np.ndarray, a: int, x: np.ndarray) -> dict:
        t, d, cos = env.env.alignment()
        return {
            "held": bool(env.env.handle_grasped()),
            "t": t,
            "d": d,
            "cos": cos,
            "q": min_q(agent, obs, a, x),
            "q_push": min_q(agent, obs, *push_call(env)),
        }

    return greedy_episodes(folder, "PegInsertion", seeds, row, override)


def entry_value(text: str) -> tuple[str, float]:
    """`dyaw=0` -> ("dyaw", 0.0), for --fix."""
    name, _, value = text.partition("=")
    if name not in ATOMIC_ENTRIES or not value:
        raise argparse.ArgumentTypeError(
            f"{text!r}: give ENTRY=VALUE, ENTRY one of {ATOMIC_ENTRIES}"
        )
    return name, float(value)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("run", type=Path)
    ap.add_argument("--seeds", type=int, nargs="+", default=[7])
    ap.add_argument("--push-after", type=int, help="push along the axis from this call on")
    ap.add_argument(
        "--fix",
        nargs="+",
        default=[],
        type=entry_value,
        metavar="ENTRY=VALUE",
        help=f"set entries ({', '.join(ATOMIC_ENTRIES)}) of the policy's atomic calls",
    )
    ap.add_argument("--calls", type=int, default=None, help="print only the first N calls")
    args = ap.parse_args()
    torch.set_num_threads(1)
    for seed, rows in traces(args.run, args.seeds, args.push_after, dict(args.fix)).items():
        first = next((i for i, r in enumerate(rows) if r["success"]), None)
        print(f"### seed {seed}: {len(rows)} calls, first success at call {first}\n")
        print("| call | primitive | params | reward | held | t | d | cos | Q(call) | Q(push) |")
        print("|---|---|---|---|---|---|---|---|---|---|")
        for i, row in enumerate(rows[: args.calls]):
            print(
                f"| {i} | {row['primitive']} | {row['params']} | {row['reward']:.2f} | "
                f"{'yes' if row['held'] else 'no'} | {row['t']:+.3f} | {row['d']:.3f} | "
                f"{row['cos']:+.3f} | {row['q']:.1f} | {row['q_push']:.1f} |"
            )
        print()


if __name__ == "__main__":
    main()
