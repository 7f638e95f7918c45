"""Where a Door policy leaves the latch and the hinge: its deterministic episodes, call by call.

    python bench/door_latch.py runs/table/door/atomic/seed_0 --seeds 7 8 9 --every 10

robosuite's shaped Door reward is 0.25 (1 - tanh(10 * gripper-to-handle)) plus
0.25 |latch| / (pi / 2), capped at 0.25, and 1.0 once the hinge is open past 0.3 rad (each
times reward_scale). A reward that sits at ~40% of the success reward per step can be a
grasp at the handle with the latch turned all the way and a door that never opens; the
reward alone does not say whether the latch turned part-way or fully, or which way the arm
pushes. This prints, per call: the primitive, its parameters, the call's reward, the latch
and hinge angles (rad; the hinge opens positive) and the gripper's distance to the handle,
and per seed a summary line. Written for the Atomic baseline's Door cell (issue #14); any
Door run folder with a checkpoint works. Give seeds outside the run's evaluation seeds
(drawn from SeedSequence([seed, 1]); small integers are not among them).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
from probe_agent import call_table, greedy_episodes, trace_parser


def traces(folder: Path, seeds: list[int]) -> dict[int, list[dict]]:
    """One deterministic episode of the run's last checkpoint per seed; one row per call."""

    def row(env, agent, obs: np.ndarray, a: int, x: np.ndarray) -> dict:
        task = env.env
        return {
            "latch": float(task.sim.data.qpos[task.handle_qpos_addr]),
            "hinge": float(task.sim.data.qpos[task.hinge_qpos_addr]),
            "dist": float(np.linalg.norm(task._gripper_to_handle)),
        }

    return greedy_episodes(folder, "Door", seeds, row)


def summary(rows: list[dict]) -> str:
    latch = np.array([r["latch"] for r in rows])
    hinge = np.array([r["hinge"] for r in rows])
    dist = np.array([r["dist"] for r in rows])
    turned = np.flatnonzero(np.abs(latch) > 1.0)
    first = next((i for i, r in enumerate(rows) if r["success"]), None)
    return (
        f"{len(rows)} calls, first success at call {first}; |latch| max {np.abs(latch).max():.2f}"
        f" rad (> 1.0 from call {turned[0] if turned.size else None}), last {latch[-1]:+.2f};"
        f" hinge max {hinge.max():+.3f}, min {hinge.min():+.3f} rad; gripper to handle"
        f" {dist.min() * 100:.1f}-{dist.max() * 100:.1f} cm, last {dist[-1] * 100:.1f} cm"
    )


def main() -> None:
    args = trace_parser(__doc__).parse_args()
    torch.set_num_threads(1)
    columns = {
        "latch": lambda r: f"{r['latch']:+.2f}",
        "hinge": lambda r: f"{r['hinge']:+.3f}",
        "to handle (cm)": lambda r: f"{r['dist'] * 100:.1f}",
    }
    for seed, rows in traces(args.run, args.seeds).items():
        print(f"### seed {seed}: {summary(rows)}\n")
        print(call_table(rows, columns, args.every) + "\n")


if __name__ == "__main__":
    main()
