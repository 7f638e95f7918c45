"""Which leg of Cleanup a policy completes: its deterministic episodes, call by call.

    python bench/cleanup_legs.py runs/table/cleanup/maple/seed_0 --seeds 7 8 9 --every 5

Cleanup succeeds only when both legs hold at once: the spam resting in the bin (pick and
place) and the jello within JELLO_SUCCESS_DIST of the far-left corner (push). Its shaped
reward is the mean of the two parts, so a reward of ~40% of the success reward per step
can be the jello pushed home with the spam untouched, the spam carried over the bin with
the jello where it lay, or half of each; the reward alone does not say which. This prints,
per call: the primitive, its parameters, the call's reward, whether the spam is grasped,
its height and xy distance to the bin, whether it is in the bin, and the jello's distance
to the corner; per seed a summary line, and a last line counting the legs held at the end.
Written for the Cleanup cells of issue #14; any Cleanup run folder with a checkpoint works.
Give seeds outside the run's evaluation seeds (drawn from SeedSequence([seed, 1]); small
integers are not among them).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
from probe_agent import call_table, greedy_episodes, trace_parser

from maple_cli.envs.cleanup import JELLO_SUCCESS_DIST


def traces(folder: Path, seeds: list[int]) -> dict[int, list[dict]]:
    """One deterministic episode of the run's last checkpoint per seed; one row per call."""

    def row(env, agent, obs: np.ndarray, a: int, x: np.ndarray) -> dict:
        task = env.env
        spam = task.sim.data.body_xpos[task.spam_body_id]
        return {
            "grasped": bool(task._check_grasp(task.robots[0].gripper, object_geoms=task.spam)),
            "spam_z": float(spam[2]),
            "spam_to_bin": float(np.linalg.norm(spam[:2] - task.bin_pos[:2])),
            "in_bin": task.spam_in_bin(),
            "jello": task.jello_to_corner(),
        }

    return greedy_episodes(folder, "Cleanup", seeds, row)


def _first(rows: list[dict], key: str) -> int | None:
    return next((i for i, r in enumerate(rows) if r[key]), None)


def summary(rows: list[dict]) -> str:
    jello = np.array([r["jello"] for r in rows])
    to_bin = np.array([r["spam_to_bin"] for r in rows])
    return (
        f"{len(rows)} calls, first success at call {_first(rows, 'success')}; spam grasped"
        f" from call {_first(rows, 'grasped')}, height max {max(r['spam_z'] for r in rows):.3f}"
        f" m, to the bin min {to_bin.min() * 100:.1f} cm, in the bin from call"
        f" {_first(rows, 'in_bin')} (at the end: {rows[-1]['in_bin']}); jello to the corner"
        f" {jello[0] * 100:.1f} cm after call 0, min {jello.min() * 100:.1f}, last"
        f" {jello[-1] * 100:.1f} (success within {JELLO_SUCCESS_DIST * 100:.0f})"
    )


def legs(episodes: dict[int, list[dict]]) -> str:
    """How many episodes end with each leg held, and with both."""
    ends = [rows[-1] for rows in episodes.values() if rows]
    spam = sum(r["in_bin"] for r in ends)
    jello = sum(r["jello"] < JELLO_SUCCESS_DIST for r in ends)
    both = sum(r["in_bin"] and r["jello"] < JELLO_SUCCESS_DIST for r in ends)
    return (
        f"at the end of {len(ends)} episodes: spam in the bin {spam}, jello at the corner"
        f" {jello}, both {both}"
    )


def main() -> None:
    args = trace_parser(__doc__).parse_args()
    torch.set_num_threads(1)
    columns = {
        "grasped": lambda r: "yes" if r["grasped"] else "no",
        "spam z": lambda r: f"{r['spam_z']:.3f}",
        "to bin (cm)": lambda r: f"{r['spam_to_bin'] * 100:.1f}",
        "in bin": lambda r: "yes" if r["in_bin"] else "no",
        "jello to corner (cm)": lambda r: f"{r['jello'] * 100:.1f}",
    }
    episodes = traces(args.run, args.seeds)
    for seed, rows in episodes.items():
        print(f"### seed {seed}: {summary(rows)}\n")
        print(call_table(rows, columns, args.every) + "\n")
    print(legs(episodes))


if __name__ == "__main__":
    main()
