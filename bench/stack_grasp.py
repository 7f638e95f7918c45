"""Why a Stack policy's grasps miss: the yaw they turn, and counterfactual grasps.

    python bench/stack_grasp.py runs/table/stack/maple/seed_0 --seeds $(seq 7 46) [--turn]

First, from the run's logs: its training grasps after the high-entropy phase, by how far
the gripper had to turn to the call's yaw (from where the call found it), with the share
that finished inside the primitive's step cap (the gripper closes only at the end) and the
share that left cube A held (task reward >= HELD after the call). Then, per seed, the task
is reset and one grasp call made from the reset state, four ways: the policy's own grasp
parameters (its deterministic grasp head), the policy's position with the scripted plan's
yaw (`grip_yaw(cubeA_yaw, pi / 2, cubeB - cubeA)`: across two faces of cube A, the fingers
opening away from cube B), the plan's position (`cubeA + [0, 0, -0.005]`) with the
policy's yaw, and the plan's grasp. Each call's outcome: cube A held after it (robosuite's
own grasp test), and cube B pushed more than 5 mm across the table. Per call of the
policy's own arm: the yaw error against the nearest face-aligned yaw (0-45 degrees), the
position error (xy; z against the cube where the reset finds it, 1 cm above its resting
height, as robosuite spawns it), the atomic steps used and whether the primitive finished
(its step cap stops it otherwise). `--primitives primitives/lift_cross` builds the task
with the original's crossing order. `--turn` makes each grasp follow the plan's turn (a
push with no displacement to above the grasp's point at its yaw, then a release), so that
no yaw is left to turn inside the grasp's step cap. Which arm lifts the hold rate tells
whether the yaw, the position or neither is what misses (issue #14, the Stack cell). Give
seeds outside the run's evaluation seeds (drawn from SeedSequence([seed, 1]); small
integers are not among them).
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np
import torch
from probe_agent import load_agent
from signals import kept_calls

from maple_cli import run_folder as rf
from maple_cli.control import wrap_angle, yaw_of_quat
from maple_cli.envs.factory import build_env
from maple_cli.logging.readers import iter_messages
from maple_cli.plans import state_names, to_unit
from maple_cli.primitives.interpreter import bind
from maple_cli.runner import saved_spec

TURN_Z = 0.85  # the plan's turn height, 1 cm above a resting cube A's top
ARMS = ("policy", "plan yaw", "plan position", "plan")

HELD = 1.1
"""Task reward after a call at or above which cube A is held: robosuite pays max(stage) x
reward_scale / 2, grasped 0.5 x 2.5 = 1.25 at least, not grasped 0.25 x 2.5 at most."""
RESET_YAW = -math.pi / 2  # the arm's reset pose (robosuite's joint noise: +-0.05 rad)
ROTATION_BINS = (0.0, 0.2, 0.4, 0.6, 0.8, 1.0, 1.4, 3.2)  # a wrapped turn is at most pi


def face_error(gripper_yaw: float, cube_yaw: float) -> float:
    """Degrees (0-45) between a gripper yaw (c = -world yaw) and the nearest yaw across a
    cube's faces (period pi / 2)."""
    e = (gripper_yaw + cube_yaw) % (math.pi / 2)
    return math.degrees(min(e, math.pi / 2 - e))


def turn(env, pos: np.ndarray, yaw: float) -> None:
    """The plan's turn: a push with no displacement to above `pos` (z TURN_Z) at `yaw`, then
    a release, so that the grasp after it has no yaw left to turn and opens no finger."""
    push = env.names.index("push")
    world = {"src": np.array([pos[0], pos[1], TURN_Z]), "yaw": np.array([yaw])}
    env.step(push, to_unit(env.library[push], world, env))
    env.step(env.names.index("release"), np.zeros(env.max_param_dim, dtype=np.float32))


def grasp_once(env, grasp: int, world: dict, turned: bool) -> dict:
    """One grasp call (world values) from the current state, after a turn if `turned`:
    held after it, cube B pushed, steps used, finished."""
    if turned:
        turn(env, world["pos"], float(np.ravel(world["yaw"])[0]))
    before = env.points()["cubeB"][:2]
    _, _, _, info = env.step(grasp, to_unit(env.library[grasp], world, env))
    task = env.env
    return {
        "held": bool(task._check_grasp(gripper=task.robots[0].gripper, object_geoms=task.cubeA)),
        "pushed_b": float(np.linalg.norm(env.points()["cubeB"][:2] - before)) > 0.005,
        "steps": info["atomic_steps"],
        "finished": info["primitive_success"],
    }


def trials(
    folder: Path, seeds: list[int], turned: bool, primitives: Path | None = None
) -> list[dict]:
    """One row per seed: the reset's geometry and each arm's outcome. `primitives`: a folder
    of primitive files searched first (primitives/lift_cross: the original's order)."""
    spec, agent, _ = load_agent(folder)
    if spec.task.env != "Stack":
        raise SystemExit(f"error: {folder}: a {spec.task.env} run; this probe is Stack's")
    if primitives is not None:
        library = spec.library.model_copy(update={"dirs": [str(primitives.resolve())]})
        spec = spec.model_copy(update={"library": library})
    env = build_env(spec)
    grasp = env.names.index("grasp")
    prim = env.library[grasp]
    rows = []
    try:
        for seed in seeds:
            obs = env.reset(seed)
            names = state_names(env)
            _, x = agent.act(obs, 0, deterministic=True, primitive=grasp)
            d = env.param_dims[grasp]
            own = bind(prim, x[:d], env.spec.workspace, env.atomic_dim)
            plan = {
                "pos": names["cubeA"] + np.array([0.0, 0.0, -0.005]),
                "yaw": names["grip_yaw"](
                    names["cubeA_yaw"], math.pi / 2, names["cubeB"] - names["cubeA"]
                ),
            }
            arms = {
                "policy": own,
                "plan yaw": {"pos": own["pos"], "yaw": plan["yaw"]},
                "plan position": {"pos": plan["pos"], "yaw": own["yaw"]},
                "plan": plan,
            }
            row = {
                "seed": seed,
                "yaw_error": face_error(float(np.ravel(own["yaw"])[0]), names["cubeA_yaw"]),
                "xy_error": float(np.linalg.norm(own["pos"][:2] - names["cubeA"][:2])),
                "z_error": float(own["pos"][2] - names["cubeA"][2]),
                "ab": float(np.linalg.norm(names["cubeB"][:2] - names["cubeA"][:2])),
            }
            for arm, world in arms.items():
                if arm != "policy":
                    env.reset(seed)
                row[arm] = grasp_once(env, grasp, world, turned)
            rows.append(row)
    finally:
        env.close()
    return rows


def training_grasps(run: Path, after: int, reset_yaw: float) -> list[tuple[float, bool, bool]]:
    """(yaw the grasp had to turn, finished, held after it) of every training grasp from
    epoch `after` on. A call's starting yaw is the logged end-effector path's pose before
    its first step (each episode's path is logged right after its summary), `reset_yaw`
    for an episode's first call."""
    paths: dict[int, list[dict]] = {}
    episode = None
    for _, m in iter_messages(run, {"/train/episode", "/train/eef_path"}):
        if "poses" in m.data:
            paths[episode] = m.data["poses"]
        else:
            episode = m.data["episode"]
    if not paths:
        raise SystemExit(
            f"error: {run}: no end-effector paths logged; run with logging.atomic_poses true"
        )
    out = []
    for c in kept_calls(run):
        path = paths.get(c["episode"])
        if c["primitive"] != "grasp" or c["epoch"] < after or path is None:
            continue
        start = c["steps_used"] - c["atomic_steps"]
        yaw0 = (
            reset_yaw
            if start == 0
            else yaw_of_quat(path[start - 1]["orientation"][k] for k in "xyzw")
        )
        turn = abs(wrap_angle(c["params_world"]["yaw"][0] - yaw0))
        out.append((turn, bool(c["primitive_success"]), c["task_reward"] >= HELD))
    return out


def rotation_table(grasps: list[tuple[float, bool, bool]], after: int) -> list[str]:
    out = [
        f"Training grasps from epoch {after} on, by the yaw each had to turn:",
        "",
        "| turn (rad) | grasps | finished | held after |",
        "|---|---|---|---|",
    ]
    for lo, hi in zip(ROTATION_BINS, ROTATION_BINS[1:], strict=False):
        sel = [g for g in grasps if lo <= g[0] < hi]
        if sel:
            fin = np.mean([g[1] for g in sel])
            held = np.mean([g[2] for g in sel])
            out.append(f"| {lo:.1f}-{hi:.1f} | {len(sel)} | {fin:.0%} | {held:.0%} |")
    return out


def report(rows: list[dict]) -> list[str]:
    n = len(rows)
    out = [
        f"{n} resets; one grasp call from each, four ways.",
        "",
        "| arm | held | cube B pushed | steps (mean) | finished |",
        "|---|---|---|---|---|",
    ]
    for arm in ARMS:
        held = sum(r[arm]["held"] for r in rows)
        pushed = sum(r[arm]["pushed_b"] for r in rows)
        steps = np.mean([r[arm]["steps"] for r in rows])
        done = sum(r[arm]["finished"] for r in rows)
        out.append(f"| {arm} | {held}/{n} | {pushed}/{n} | {steps:.1f} | {done}/{n} |")
    out += [
        "",
        "The policy's own grasps, by its yaw error against cube A's faces:",
        "",
        "| yaw error (deg) | resets | held | xy error (mm, median) | z error (mm, median) |",
        "|---|---|---|---|---|",
    ]
    for lo, hi in ((0, 15), (15, 30), (30, 45.01)):
        sel = [r for r in rows if lo <= r["yaw_error"] < hi]
        if not sel:
            out.append(f"| {lo:.0f}-{hi:.0f} | 0 | - | - | - |")
            continue
        held = sum(r["policy"]["held"] for r in sel)
        xy = 1000 * np.median([r["xy_error"] for r in sel])
        z = 1000 * np.median([r["z_error"] for r in sel])
        out.append(f"| {lo:.0f}-{hi:.0f} | {len(sel)} | {held}/{len(sel)} | {xy:.0f} | {z:+.0f} |")
    out += [
        "",
        "| seed | yaw error | xy error (mm) | z error (mm) | A-B (mm) | " + " | ".join(ARMS) + " |",
    ]
    out.append("|---" * (5 + len(ARMS)) + "|")
    for r in rows:
        cells = [
            ("held" if r[a]["held"] else "-") + (", B pushed" if r[a]["pushed_b"] else "")
            for a in ARMS
        ]
        out.append(
            f"| {r['seed']} | {r['yaw_error']:.0f} | {1000 * r['xy_error']:.0f} | "
            f"{1000 * r['z_error']:+.0f} | {1000 * r['ab']:.0f} | " + " | ".join(cells) + " |"
        )
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("run", type=Path)
    ap.add_argument("--seeds", type=int, nargs="+", default=list(range(7, 27)))
    ap.add_argument(
        "--turn", action="store_true", help="turn to each grasp's yaw first, as the plan does"
    )
    ap.add_argument(
        "--primitives",
        type=Path,
        help="a folder of primitive files used first (primitives/lift_cross)",
    )
    args = ap.parse_args()
    torch.set_num_threads(1)
    after = saved_spec(args.run / rf.SPEC_YAML).agent.high_entropy.epochs
    text = rotation_table(training_grasps(args.run, after, RESET_YAW), after)
    text += ["", *report(trials(args.run, args.seeds, args.turn, args.primitives))]
    print("\n".join(text))


if __name__ == "__main__":
    main()
