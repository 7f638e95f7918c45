"""How often one grasp call holds an object, per primitive library (issue #14).

    python bench/grasp_hold.py specs/stack.yaml cubeA --period 1.5708 [--avoid cubeB] \
        [--turn] [--offsets 0,12,20] [--seeds 7-26] [--libraries default,lift_cross,original]

Per seed the task is reset and one grasp call made at OBJECT's point + (d, d, -5 mm) for each
offset d in mm (along x and y both: sqrt(2) d from the centre, as a policy's grasp misses),
at the object's aligned yaw nearest the reset pose (`grip_yaw(OBJECT_yaw, period)`, the
plans' helper; `--avoid POINT`: the aligned yaw whose fingers open across the direction to
POINT, as Stack's plan takes it, often a larger turn; `--yaw U`: the yaw parameter U in
[-1, 1] whatever the object, 0 the reset pose, +-1 the range's edges; without either the
gripper's own yaw, no turn); then a reach 12 cm straight up with the gripper held. Counted
per library: the grasp finished inside its step cap, the object lifted more than 5 cm by the
reach, the grasp's mean atomic steps. `--turn` makes the plan's turn come first
(bench/stack_grasp.py's: a push with no displacement above the point at the yaw, then a
release), so that no yaw is left to turn inside the grasp. Libraries:
`default` (primitives/), `lift_cross` (primitives/lift_cross: the original's crossing order),
`original` (primitives/original then lift_cross: that order and the original's grasp, whose
gripper closes from the moment the point is reached). Seeds are resets, not evaluation
seeds (those are drawn from SeedSequence([seed, 1])).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
from stack_grasp import turn

from maple_cli.envs.factory import build_env
from maple_cli.plans import state_names, to_unit
from maple_cli.primitives.interpreter import bind
from maple_cli.spec.loader import load_spec

ROOT = Path(__file__).resolve().parents[1]
LIBRARIES = {
    "default": [],
    "lift_cross": ["primitives/lift_cross"],
    "original": ["primitives/original", "primitives/lift_cross"],
}
"""Library folders searched before primitives/, per name."""
BELOW = 0.005
"""The grasp point sits this far below the object's point (the plans' grasp)."""
LIFT = 0.12
"""Height of the reach straight up after the grasp."""
LIFTED = 0.05
"""The object counts as lifted once this far above where it was."""


def holds(spec_path: Path, obj: str, library: str, offsets: list[float], seeds: list[int],
          period: float | None, turned: bool, avoid: str | None = None,
          yaw_unit: float | None = None) -> list[dict]:  # fmt: skip
    """One row per offset (m): grasps finished, objects lifted, mean atomic steps."""
    dirs = ",".join(str(ROOT / d) for d in LIBRARIES[library])
    env = build_env(load_spec(spec_path, overrides=[f"library.dirs=[{dirs}]"]))
    try:
        for name in (obj, avoid or obj):
            if name not in env.points():
                raise SystemExit(
                    f"error: {name}: not a point of this task ({', '.join(env.points())})"
                )
        grasp, reach = env.names.index("grasp"), env.names.index("reach")
        prim = env.library[grasp]
        rows = []
        for off in offsets:
            row = {"offset": off, "finished": 0, "lifted": 0, "steps": 0}
            for seed in seeds:
                env.reset(seed)
                names = state_names(env)
                start = env.points()[obj].copy()
                yaw = env.ctrl.yaw()
                if period is not None:
                    away = None if avoid is None else names[avoid] - start
                    yaw = names["grip_yaw"](names[f"{obj}_yaw"], period, away)
                if yaw_unit is not None:  # the grasp's own mapping of its yaw entry
                    unit = np.array([0.0, 0.0, 0.0, yaw_unit])
                    yaw = float(bind(prim, unit, env.spec.workspace, env.atomic_dim)["yaw"][0])
                pos = start + np.array([off, off, -BELOW])
                if turned:
                    turn(env, pos, yaw)
                world = {"pos": pos, "yaw": np.array([yaw])}
                _, _, _, info = env.step(grasp, to_unit(prim, world, env))
                up = {"pos": start + np.array([0.0, 0.0, LIFT])}
                env.step(reach, to_unit(env.library[reach], up, env))
                row["finished"] += int(info["primitive_success"])
                row["steps"] += info["atomic_steps"] / len(seeds)
                row["lifted"] += int(env.points()[obj][2] > start[2] + LIFTED)
            rows.append(row)
    finally:
        env.close()
    return rows


def seed_range(text: str) -> list[int]:
    """'7-26' -> [7, ..., 26]."""
    lo, _, hi = text.partition("-")
    if not (lo.isdigit() and hi.isdigit() and int(lo) <= int(hi)):
        raise argparse.ArgumentTypeError(f"{text}: give FIRST-LAST, e.g. 7-26")
    return list(range(int(lo), int(hi) + 1))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("spec", type=Path)
    ap.add_argument("object", help="a point of the task, e.g. cubeA, can")
    ap.add_argument("--period", type=float, help="the object's yaw symmetry (cube: pi / 2)")
    ap.add_argument("--avoid", help="a point the fingers open across (Stack's plan: cubeB)")
    ap.add_argument("--yaw", type=float, help="a fixed yaw parameter in [-1, 1]")
    ap.add_argument("--turn", action="store_true", help="the plan's turn before each grasp")
    ap.add_argument("--offsets", default="0,12,20", help="mm, comma-separated")
    ap.add_argument("--seeds", type=seed_range, default=seed_range("7-26"))
    ap.add_argument("--libraries", default=",".join(LIBRARIES))
    args = ap.parse_args(argv)
    offsets = [float(v) / 1000 for v in args.offsets.split(",")]
    n = len(args.seeds)
    where = f" (avoiding {args.avoid})" if args.avoid else ""
    where += f" at yaw parameter {args.yaw:+.1f}" if args.yaw is not None else ""
    start = "after the turn" if args.turn else "from the reset"
    print(f"{args.spec} {args.object}{where}, seeds {args.seeds[0]}-{args.seeds[-1]}, {start}\n")
    cols = " | ".join(f"{o * 1000:.0f} mm: finished, lifted, steps" for o in offsets)
    print(f"| library | {cols} |")
    print("|---|" + "---|" * len(offsets))
    for lib in args.libraries.split(","):
        if lib not in LIBRARIES:
            raise SystemExit(f"error: --libraries: {lib}: one of {', '.join(LIBRARIES)}")
        rows = holds(
            args.spec,
            args.object,
            lib,
            offsets,
            args.seeds,
            args.period,
            args.turn,
            args.avoid,
            args.yaw,
        )
        cells = " | ".join(
            f"{r['finished']}/{n}, {r['lifted']}/{n}, {r['steps']:.1f}" for r in rows
        )
        print(f"| {lib} | {cells} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
