"""Render Cleanup and PegInsertion: the initial state and the state the shipped plan leaves.

    MUJOCO_GL=egl python bench/render_tasks.py [--seed 3] [--out docs/img]

Writes <task>_initial.png and <task>_solved.png (offscreen, real simulation). The solved
frame is the state one seeded plan episode leaves, after the gripper lets go and rises
clear (release, then atomic steps up) so that the camera sees the objects; the script
checks that the task is still solved in that frame. Not part of the test suite.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import imageio.v2 as imageio  # noqa: E402
import numpy as np  # noqa: E402

from maple_cli.envs import build_env  # noqa: E402
from maple_cli.plans import load_plan, run_episode  # noqa: E402
from maple_cli.spec.loader import load_spec  # noqa: E402

TASKS = {
    # spec / plan name: camera (defined by the task class)
    "cleanup": "cleanup_view",
    "peg_insertion": "peg_view",
}
SIZE = 512


def frame(env, camera: str) -> np.ndarray:
    return env.env.sim.render(camera_name=camera, width=SIZE, height=SIZE)[::-1]


def clear_the_view(env) -> None:
    """Open the gripper, then move it 20 cm up (outside the episode's budget)."""
    rs, ctrl = env.env, env.ctrl
    for _ in range(4):
        rs.step(ctrl.atomic_to_env(np.array([0.0, 0.0, 0.0, 0.0, -1.0])))
    for _ in range(8):
        rs.step(ctrl.atomic_to_env(np.array([0.0, 0.0, 1.0, 0.0, 0.0])))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=3)
    ap.add_argument("--out", type=Path, default=Path("docs/img"))
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    ok = True
    for name, camera in TASKS.items():
        env = build_env(load_spec(f"specs/{name}.yaml"), render=True)
        plan = load_plan(f"specs/plans/{name}.yaml", env)
        env.reset(args.seed)
        imageio.imwrite(args.out / f"{name}_initial.png", frame(env, camera))
        result = run_episode(env, plan, args.seed)  # resets to the same seeded state
        clear_the_view(env)
        imageio.imwrite(args.out / f"{name}_solved.png", frame(env, camera))
        solved = result.success_final and env.task_success()
        print(
            f"{name}: seed {args.seed}, success {result.success_final} (in the frame: {solved}), "
            f"{result.atomic_steps} atomic steps, sketch {' '.join(result.sketch)}"
        )
        ok = ok and solved
        env.close()
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
