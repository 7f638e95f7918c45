"""Scripted plans: a sequence of primitive calls whose parameters are expressions.

A plan (specs/plans/<task>.yaml) shows that a library can express a task. Each step names a
primitive of the spec's library and gives its parameters in WORLD units (positions and
deltas in metres, yaw in the gripper's convention, an atomic action as itself); the engine
maps them back into [-1, 1] through the spec's bounds and calls the PAMDP env. Expressions are
evaluated just before their call, on the state then, so a plan is closed-loop across calls:

    steps:
      - primitive: grasp
        params: {pos: "cube + [0, 0, -0.01]", yaw: "grip_yaw(cube_yaw, pi / 2)"}
      - primitive: reach
        params: {pos: "cube + [0, 0, 0.12]"}
        repeat: 1            # optional; a step repeats while the budget lasts

Names an expression may use: every point the task exposes (`maple_points`), `<name>_yaw`
for its yaws, `eef` and `eef_yaw` (the end effector now), `pi`, and the helpers in HELPERS.
"""

from __future__ import annotations

import ast
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from maple_cli.envs.pamdp import PrimitiveEnv
from maple_cli.spec.loader import Mark, SpecError, read_yaml
from maple_cli.spec.primitive import PrimitiveSpec


class PlanError(SpecError):
    """Bad input in a plan file; `errors` are "FILE:LINE:COL: where: message" lines."""


def _grip_yaw_factory(yaw_range: tuple[float, float]):
    lo, hi = yaw_range
    mid = 0.5 * (lo + hi)

    def grip_yaw(world_yaw: float, period: float = math.pi, avoid: Any = None) -> float:
        """Gripper yaw (Rx(pi) Rz(c) convention, c = -world yaw) aligned with an object of yaw
        `world_yaw` and symmetry `period`, inside the yaw range. Among the aligned choices it
        takes the one nearest the range's middle (the reset pose), or, given `avoid` (an xy
        direction, e.g. toward a neighbouring object), the one whose fingers open most
        across that direction, so that they do not strike the neighbour."""
        c0 = -float(world_yaw)
        c0 = mid + ((c0 - mid + 0.5 * period) % period) - 0.5 * period
        cands = [c0 + k * period for k in range(-4, 5) if lo <= c0 + k * period <= hi]
        if not cands:
            return float(min(max(c0, lo), hi))
        if avoid is None:
            return float(min(cands, key=lambda c: abs(c - mid)))
        d = np.asarray(avoid, dtype=float)[:2]
        d = d / max(float(np.linalg.norm(d)), 1e-9)

        def along(c: float) -> float:  # |cos| between the finger axis (site x) and `avoid`
            return abs(math.cos(c) * d[0] - math.sin(c) * d[1])

        return float(min(cands, key=lambda c: (round(along(c), 3), abs(c - mid))))

    return grip_yaw


HELPERS: dict[str, Any] = {
    "pi": math.pi,
    "vec": lambda *v: np.array(v, dtype=float),
    "xy": lambda p, z: np.array([p[0], p[1], z], dtype=float),
    "sin": math.sin,
    "cos": math.cos,
    "sqrt": math.sqrt,
    "atan2": math.atan2,
    "abs": abs,
    "min": min,
    "max": max,
    "clip": lambda v, lo, hi: np.clip(v, lo, hi),
    "norm": lambda v: float(np.linalg.norm(v)),
    "rot": lambda v, a: np.array(
        [v[0] * math.cos(a) - v[1] * math.sin(a), v[0] * math.sin(a) + v[1] * math.cos(a)]
        + list(v[2:]),
        dtype=float,
    ),
}
"""Functions and constants plans may call (`grip_yaw(world_yaw, period)` is added per env).
`rot(v, a)` rotates v's xy part by angle a about z (offsets in an object's frame)."""


@dataclass
class PlanStep:
    primitive: str
    index: int
    params: dict[str, tuple[Any, ast.Expression, Mark]]
    repeat: int
    mark: Mark


@dataclass
class Plan:
    file: str
    steps: list[PlanStep]
    description: str = ""


@dataclass
class EpisodeResult:
    seed: int
    success: bool
    success_final: bool
    task_reward: float
    reward_norm: float
    atomic_steps: int
    sketch: list[str]
    calls: list[dict] = field(default_factory=list)
    extra: dict[str, float] = field(default_factory=dict)

    def summary(self) -> dict:
        return {
            "seed": self.seed,
            "success": self.success,
            "success_final": self.success_final,
            "task_reward": self.task_reward,
            "reward_norm": self.reward_norm,
            "atomic_steps": self.atomic_steps,
            "sketch": self.sketch,
            **self.extra,
        }


def _names(tree: ast.AST) -> set[str]:
    return {n.id for n in ast.walk(tree) if isinstance(n, ast.Name)}


def _compile(text: Any, mark: Mark, where: str, errors: list[str]) -> ast.Expression | None:
    if isinstance(text, int | float | list):
        text = repr(text)
    if not isinstance(text, str):
        errors.append(f"{mark}: {where}: expected an expression or a number list")
        return None
    try:
        tree = ast.parse(text, mode="eval")
    except SyntaxError as exc:
        errors.append(f"{mark}: {where}: cannot parse '{text}' ({exc.msg})")
        return None
    # Expressions are arithmetic over named points: no dunder attributes, so an expression
    # cannot climb from a value to Python's internals.
    if any(isinstance(n, ast.Attribute) and n.attr.startswith("_") for n in ast.walk(tree)):
        errors.append(f"{mark}: {where}: '{text}' uses a private attribute; not allowed")
        return None
    return tree


def load_plan(path: str | Path, env: PrimitiveEnv) -> Plan:
    """Read and check a plan against an env: primitives, parameter names, names used in
    expressions, and each expression's length on the env's current state."""
    path = Path(path)
    loc = read_yaml(path)
    data, marks = loc.data, loc.marks
    file = str(path)
    errors: list[str] = []
    root = marks[()]
    unknown = set(data) - {"steps", "description", "task"}
    for key in sorted(unknown):
        errors.append(f"{marks[(key,)]}: {key}: unknown key (allowed: steps, description, task)")
    steps_raw = data.get("steps")
    if not isinstance(steps_raw, list) or not steps_raw:
        raise PlanError([*errors, f"{root}: steps: a plan needs a non-empty list of steps"])
    namespace = namespace_for(env)
    point_names = getattr(env.env, "point_names", None) or tuple(env.points())
    yaw_names = getattr(env.env, "yaw_names", None) or tuple(env.yaws())
    allowed = set(namespace) | set(point_names) | {"eef", "eef_yaw"}
    allowed |= {f"{n}_yaw" for n in yaw_names}
    steps: list[PlanStep] = []
    for i, raw in enumerate(steps_raw):
        smark = marks.get(("steps", i), root)
        if not isinstance(raw, dict):
            errors.append(f"{smark}: steps.{i}: expected a mapping with `primitive`")
            continue
        for key in sorted(set(raw) - {"primitive", "params", "repeat"}):
            errors.append(
                f"{marks[('steps', i, key)]}: steps.{i}.{key}: unknown key "
                "(allowed: primitive, params, repeat)"
            )
        name = raw.get("primitive")
        if name not in env.names:
            pm = marks.get(("steps", i, "primitive"), smark)
            errors.append(
                f"{pm}: steps.{i}.primitive: '{name}' is not in this spec's library "
                f"({', '.join(env.names)})"
            )
            continue
        index = env.names.index(name)
        prim = env.library[index]
        repeat = raw.get("repeat", 1)
        if not isinstance(repeat, int) or repeat < 1:
            errors.append(
                f"{marks.get(('steps', i, 'repeat'), smark)}: steps.{i}.repeat: "
                "expected a whole number >= 1"
            )
            repeat = 1
        params_raw = raw.get("params") or {}
        if not isinstance(params_raw, dict):
            errors.append(f"{smark}: steps.{i}.params: expected a mapping name -> expression")
            continue
        declared = {p.name: p for p in prim.params}
        compiled: dict[str, tuple[Any, ast.Expression, Mark]] = {}
        for pname, text in params_raw.items():
            pmark = marks.get(("steps", i, "params", pname), smark)
            where = f"steps.{i}.params.{pname}"
            if pname not in declared:
                errors.append(
                    f"{pmark}: {where}: '{name}' has no parameter '{pname}' "
                    f"(it has: {', '.join(declared) or 'none'})"
                )
                continue
            tree = _compile(text, pmark, where, errors)
            if tree is None:
                continue
            bad = sorted(_names(tree) - allowed)
            if bad:
                errors.append(
                    f"{pmark}: {where}: unknown name(s) {', '.join(bad)}; this task exposes "
                    f"{', '.join(sorted(allowed - set(namespace)))}"
                )
                continue
            compiled[pname] = (text, tree, pmark)
        for pname in declared:
            if pname not in compiled and pname not in params_raw:
                errors.append(f"{smark}: steps.{i}.params: '{name}' needs parameter '{pname}'")
        steps.append(PlanStep(name, index, compiled, repeat, smark))
    if not errors:
        values = state_names(env)
        for st in steps:
            prim = env.library[st.index]
            for p in prim.params:
                if p.name not in st.params:
                    continue
                _, tree, pmark = st.params[p.name]
                want = p.dim(env.atomic_dim)
                try:
                    got = np.atleast_1d(_eval(tree, values)).size
                except Exception as exc:  # noqa: BLE001 - any evaluation error is bad input
                    errors.append(f"{pmark}: steps params.{p.name}: cannot evaluate ({exc})")
                    continue
                if got != want:
                    errors.append(
                        f"{pmark}: params.{p.name}: {st.primitive}'s {p.kind} parameter "
                        f"'{p.name}' takes {want} value(s), the expression gives {got}"
                    )
    if errors:
        raise PlanError(errors)
    return Plan(file, steps, str(data.get("description", "")))


def namespace_for(env: PrimitiveEnv) -> dict[str, Any]:
    ns = dict(HELPERS)
    ns["grip_yaw"] = _grip_yaw_factory(env.spec.workspace.yaw_range)
    ctrl = env.ctrl

    def toward(target: Any, grip: float = 0.0) -> np.ndarray:
        """The atomic action that moves the end effector toward `target` (fine alignment
        beyond a primitive's tolerance), gripper `grip`, yaw held."""
        return ctrl.toward(np.asarray(target, dtype=float), None, grip)

    ns["toward"] = toward
    return ns


def state_names(env: PrimitiveEnv) -> dict[str, Any]:
    """The names an expression sees now: helpers, task points and yaws, the end effector."""
    ns = namespace_for(env)
    ns.update(env.points())
    ns.update({f"{k}_yaw": v for k, v in env.yaws().items()})
    ns["eef"] = env.ctrl.pos()
    ns["eef_yaw"] = env.ctrl.yaw()
    return ns


def _eval(tree: ast.Expression, names: dict[str, Any]) -> Any:
    value = eval(compile(tree, "<plan>", "eval"), {"__builtins__": {}}, names)  # noqa: S307
    if isinstance(value, list | tuple):
        value = np.asarray(value, dtype=float)
    return value


def to_unit(prim: PrimitiveSpec, world: dict[str, np.ndarray], env: PrimitiveEnv) -> np.ndarray:
    """The inverse of the parameter mapping: world values -> the padded vector in [-1, 1]."""
    ws = env.spec.workspace
    out = np.zeros(env.max_param_dim)
    i = 0
    for p in prim.params:
        n = p.dim(env.atomic_dim)
        v = np.atleast_1d(np.asarray(world.get(p.name, np.zeros(n)), dtype=float))
        if p.kind == "position":
            box = ws.bounds[p.bounds]
            lo, hi = np.asarray(box.low), np.asarray(box.high)
            u = 2.0 * (v - lo) / np.maximum(hi - lo, 1e-9) - 1.0
        elif p.kind == "yaw":
            lo, hi = ws.yaw_range
            u = 2.0 * (v - lo) / max(hi - lo, 1e-9) - 1.0
        elif p.kind == "delta":
            scale = np.asarray(p.scale)
            u = np.divide(v, scale, out=np.zeros_like(v), where=scale != 0)
        else:
            u = v
        out[i : i + n] = np.clip(u, -1.0, 1.0)
        i += n
    return out


def run_episode(
    env: PrimitiveEnv, plan: Plan, seed: int, keep_calls: bool = False
) -> EpisodeResult:
    """One seeded episode of a plan; success = task success at any atomic step."""
    env.reset(seed)
    sketch: list[str] = []
    calls: list[dict] = []
    reward_sum = 0.0
    success_any = success_final = False
    done = False
    for st in plan.steps:
        prim = env.library[st.index]
        for _ in range(st.repeat):
            if done:
                break
            names = state_names(env)
            try:
                world = {k: _eval(tree, names) for k, (_, tree, _) in st.params.items()}
            except NameError:
                continue  # a point the step needs is gone now (e.g. every marker wiped)
            params = to_unit(prim, world, env)
            _, reward, done, info = env.step(st.index, params)
            sketch.append(st.primitive)
            reward_sum += info["task_reward_sum"]
            success_any = success_any or info["task_success_any"]
            success_final = info["task_success"]
            if keep_calls:
                calls.append(
                    {k: info[k] for k in info if k not in ("eef", "objects")} | {"reward": reward}
                )
    extra = {}
    if hasattr(env.env, "maple_wiped_fraction"):
        extra["wiped_fraction"] = float(env.env.maple_wiped_fraction())
    scale = env.horizon * env.spec.task.reward_scale
    return EpisodeResult(
        seed=seed,
        success=bool(success_any),
        success_final=bool(success_final),
        task_reward=float(reward_sum),
        reward_norm=float(100.0 * reward_sum / scale),
        atomic_steps=int(env.steps_used),
        sketch=sketch,
        calls=calls,
        extra=extra,
    )


def run_plan(env: PrimitiveEnv, plan: Plan, episodes: int, seed: int = 0) -> list[EpisodeResult]:
    """Episodes seeded seed, seed + 1, ..."""
    return [run_episode(env, plan, seed + i) for i in range(episodes)]


def summarize(results: list[EpisodeResult]) -> dict:
    n = max(1, len(results))
    out = {
        "episodes": [r.summary() for r in results],
        "success_rate": sum(r.success for r in results) / n,
        "task_reward_mean": sum(r.task_reward for r in results) / n,
        "reward_norm_mean": sum(r.reward_norm for r in results) / n,
        "atomic_steps_mean": sum(r.atomic_steps for r in results) / n,
    }
    if results and "wiped_fraction" in results[0].extra:
        out["wiped_fraction_mean"] = sum(r.extra["wiped_fraction"] for r in results) / n
    return out
