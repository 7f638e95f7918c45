"""Where a pick-and-place policy fails: its deterministic episodes, call by call.

    python bench/pick_place_trace.py runs/transfer7/pick_place_bread/maple_sketch/seed_0 \
        --seeds $(seq 7 26) [--every 1] [--calls] [--out FILE.md]

For a PickPlaceCan or PickPlaceBread run's last checkpoint (a fixed-sketch run walks its
sketch, as its evaluation does). robosuite's success test wants two things at once: the
object inside its own quadrant of bin 2 and the gripper more than REACH_CLEAR from it (its
r_reach below 0.6), so an object put in place with the fingers still around it is not a
success. Per call this prints the primitive, its parameters, reward and affordance score,
whether the object is held, its height, its offset from the quadrant's centre and whether
it lies inside the quadrant, and the gripper's distance to it; with `--calls`, every
episode's table, else only the summaries. Each failed episode is put in the first class
that fits: never held, let go outside its quadrant (the last call after which it was no
longer held left it outside), still held at the end, in place with the gripper within
REACH_CLEAR, or other; the last table counts them. Written for issue #15's transfer
experiment (why the fixed sketch stops below learning from scratch). Give seeds outside
the run's evaluation seeds (drawn from SeedSequence([seed, 1]); small integers are not
among them).
"""

from __future__ import annotations

import argparse
from collections import Counter
from pathlib import Path

import numpy as np
import torch
from probe_agent import call_table, emit, greedy_episodes, has_checkpoint

from maple_cli import run_folder as rf
from maple_cli.runner import saved_spec

REACH_CLEAR = float(np.arctanh(0.4) / 10.0)
"""Gripper-to-object distance (m) beyond which robosuite's r_reach = 1 - tanh(10 d) is below
0.6, the second half of PickPlace's success test (~4.2 cm)."""

CLASSES = (
    "success",
    "never held",
    "let go outside its quadrant",
    "still held at the end",
    "in place, gripper within reach",
    "other",
)


def traces(folder: Path, env_name: str, seeds: list[int]) -> dict[int, list[dict]]:
    """One deterministic episode of the run's last checkpoint per seed; one row per call."""

    def row(env, agent, obs: np.ndarray, a: int, x: np.ndarray) -> dict:
        task = env.env
        i = task.object_id
        pos = np.array(task.sim.data.body_xpos[task.obj_body_id[task.obj]])
        eef = np.array(task.sim.data.site_xpos[task.robots[0].eef_site_id["right"]])
        target = np.asarray(task.target_bin_placements[i], dtype=float)
        return {
            "held": bool(
                task._check_grasp(
                    gripper=task.robots[0].gripper, object_geoms=task.objects[i].contact_geoms
                )
            ),
            "z": float(pos[2]),
            "dx": float(pos[0] - target[0]),
            "dy": float(pos[1] - target[1]),
            "in_quadrant": not task.not_in_bin(pos, i),
            "gripper": float(np.linalg.norm(eef - pos)),
        }

    return greedy_episodes(folder, env_name, seeds, row)


def outcome(rows: list[dict]) -> str:
    """The first of CLASSES that fits the episode."""
    if any(r["success"] for r in rows):
        return "success"
    held = [r["held"] for r in rows]
    if not any(held):
        return "never held"
    if held[-1]:
        return "still held at the end"
    drops = [i for i in range(1, len(rows)) if held[i - 1] and not held[i]]
    if drops and not rows[drops[-1]]["in_quadrant"]:
        return "let go outside its quadrant"
    end = rows[-1]
    if end["in_quadrant"] and end["gripper"] <= REACH_CLEAR:
        return "in place, gripper within reach"
    return "other"


def _first(rows: list[dict], key: str) -> int | None:
    return next((i for i, r in enumerate(rows) if r[key]), None)


def summary(rows: list[dict]) -> str:
    end = rows[-1]
    return (
        f"{outcome(rows)}; {len(rows)} calls ({' '.join(r['primitive'] for r in rows)}); held"
        f" from call {_first(rows, 'held')}, height max {max(r['z'] for r in rows):.3f} m; in"
        f" its quadrant from call {_first(rows, 'in_quadrant')}; at the end offset"
        f" ({end['dx'] * 100:.1f}, {end['dy'] * 100:.1f}) cm, gripper"
        f" {end['gripper'] * 100:.1f} cm from it"
    )


def tally(episodes: dict[int, list[dict]]) -> str:
    """How many episodes end in each class."""
    counts = Counter(outcome(rows) for rows in episodes.values() if rows)
    lines = ["| outcome | episodes |", "|---|---|"]
    lines += [f"| {c} | {counts[c]} |" for c in CLASSES if counts[c]]
    return "\n".join(lines)


COLUMNS = {
    "aff": lambda r: f"{r['affordance']:.2f}",
    "held": lambda r: "yes" if r["held"] else "no",
    "z": lambda r: f"{r['z']:.3f}",
    "offset (cm)": lambda r: f"({r['dx'] * 100:.1f}, {r['dy'] * 100:.1f})",
    "in quadrant": lambda r: "yes" if r["in_quadrant"] else "no",
    "gripper (cm)": lambda r: f"{r['gripper'] * 100:.1f}",
}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path)
    ap.add_argument("--seeds", type=int, nargs="+", default=list(range(7, 27)))
    ap.add_argument("--every", type=int, default=1, help="with --calls: every N-th call")
    ap.add_argument("--calls", action="store_true", help="print every episode's calls")
    ap.add_argument("--out", type=Path)
    args = ap.parse_args(argv)
    if not has_checkpoint(args.run):
        return 2
    env_name = saved_spec(args.run / rf.SPEC_YAML).task.env
    if not env_name.startswith("PickPlace"):
        raise SystemExit(f"error: {args.run}: a {env_name} run; this probe is PickPlace's")
    torch.set_num_threads(1)
    episodes = traces(args.run, env_name, args.seeds)
    parts = [f"### {args.run}\n"]
    for seed, rows in episodes.items():
        parts.append(f"- seed {seed}: {summary(rows)}")
        if args.calls:
            parts.append("\n" + call_table(rows, COLUMNS, args.every) + "\n")
    parts.append("\n" + tally(episodes))
    return emit("\n".join(parts) + "\n", args.out)


if __name__ == "__main__":
    raise SystemExit(main())
