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

An expression is arithmetic, not Python: numbers, names, `+ - * / // % **`, unary minus,
[lists] (vectors), indexing and slicing (`cube[0]`, `eef[:2]`) and calls of the helpers
(positional or keyword arguments). Nothing else (attributes, lambdas, comparisons, strings,
comprehensions) parses. It is evaluated by a small interpreter with bounds, so that no
expression can run long or build much: every number is a float, a constant is at most
MAX_CONSTANT in size, a value holds at most MAX_VALUES numbers, and every value must be
finite. A problem at load or during an episode is a PlanError located at the parameter.
A step whose expression names a point that is gone (every marker of Wipe wiped) ends its
repeats; any other evaluation error ends the episode with a PlanError.
"""

from __future__ import annotations

import ast
import math
import operator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from maple_cli.envs.pamdp import PrimitiveEnv
from maple_cli.spec.errors import Mark, SpecError
from maple_cli.spec.primitive import PrimitiveSpec
from maple_cli.spec.reader import read_yaml

MAX_TEXT = 4000
"""Characters in one expression (the longest shipped one, in cleanup.yaml, has ~900)."""
MAX_NODES = 1000
"""Syntax-tree nodes in one expression."""
MAX_DEPTH = 60
"""Nesting depth of one expression's syntax tree."""
MAX_CONSTANT = 1e6
"""Largest magnitude of a number written in an expression (world units are metres)."""
MAX_VALUES = 64
"""Most numbers any value an expression builds may hold (a parameter has at most ~8)."""
MAX_REPEAT = 10_000
"""Largest `repeat` of a step (every call takes at least one atomic step of the budget)."""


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


class ExprError(Exception):
    """An expression that is not allowed or cannot be evaluated (message without location)."""


_BINARY = {
    ast.Add: operator.add,
    ast.Sub: operator.sub,
    ast.Mult: operator.mul,
    ast.Div: operator.truediv,
    ast.FloorDiv: operator.floordiv,
    ast.Mod: operator.mod,
    ast.Pow: operator.pow,
}
_UNARY = {ast.USub: operator.neg, ast.UAdd: operator.pos}
_ALLOWED = "numbers, names, + - * / // % **, unary minus, [lists], indexing and helper calls"


def _short(node: ast.AST) -> str:
    try:
        return _clip(ast.unparse(node), 40)
    except RecursionError:
        return "(a deeply nested term)"


def _value(value: Any, node: ast.AST) -> float | np.ndarray:
    """Check one intermediate value: a real finite float or a small float array."""
    if isinstance(value, bool) or value is None or callable(value):
        raise ExprError(f"'{_short(node)}' is not a number or a vector")
    if isinstance(value, int | float | np.number):
        if isinstance(value, complex | np.complexfloating):
            raise ExprError(f"'{_short(node)}' is not a real number")
        out: float | np.ndarray = float(value)
    else:
        if isinstance(value, complex):
            raise ExprError(f"'{_short(node)}' is not a real number")
        try:
            arr = np.asarray(value)
        except Exception as exc:  # noqa: BLE001 - a ragged or odd value
            raise ExprError(f"'{_short(node)}' is not a vector ({_clip(str(exc), 120)})") from None
        if arr.size > MAX_VALUES:
            raise ExprError(f"'{_short(node)}' builds {arr.size} numbers (at most {MAX_VALUES})")
        if arr.dtype.kind not in "biuf":
            raise ExprError(f"'{_short(node)}' is not a number or a vector")
        out = arr.astype(float)
    if not np.all(np.isfinite(out)):
        raise ExprError(f"'{_short(node)}' is not finite (inf or nan)")
    return out


def _index(node: ast.AST, names: dict[str, Any]) -> int | None:
    if node is None:
        return None
    v = _evaluate(node, names)
    if not isinstance(v, float) or v != int(v):
        raise ExprError(f"index '{_short(node)}' is not a whole number")
    return int(v)


def _evaluate(node: ast.AST, names: dict[str, Any]) -> Any:
    """Evaluate one node of a checked tree (see _check_tree) on `names`."""
    if isinstance(node, ast.Expression):
        return _evaluate(node.body, names)
    if isinstance(node, ast.Constant):
        return float(node.value)
    if isinstance(node, ast.Name):
        if node.id not in names:
            raise NameError(f"name '{node.id}' is not defined now")
        value = names[node.id]
        if callable(value):
            raise ExprError(f"'{node.id}' is a helper; call it: {node.id}(...)")
        return _value(value, node)
    if isinstance(node, ast.BinOp):
        a, b = _evaluate(node.left, names), _evaluate(node.right, names)
        try:
            with np.errstate(all="ignore"):
                out = _BINARY[type(node.op)](a, b)
        except (ArithmeticError, ValueError, TypeError) as exc:
            raise ExprError(
                f"'{_short(node)}': {_clip(str(exc), 120) or type(exc).__name__}"
            ) from None
        return _value(out, node)
    if isinstance(node, ast.UnaryOp):
        return _value(_UNARY[type(node.op)](_evaluate(node.operand, names)), node)
    if isinstance(node, ast.List | ast.Tuple):
        items = [_evaluate(e, names) for e in node.elts]
        return _value(items, node)
    if isinstance(node, ast.Subscript):
        base = _evaluate(node.value, names)
        if not isinstance(base, np.ndarray):
            raise ExprError(f"'{_short(node.value)}' is a number; only vectors take an index")
        sl = node.slice
        if isinstance(sl, ast.Slice):
            key: Any = slice(
                _index(sl.lower, names), _index(sl.upper, names), _index(sl.step, names)
            )
            if key.step == 0:
                raise ExprError(f"'{_short(node)}': a slice step cannot be zero")
        else:
            key = _index(sl, names)
        try:
            return _value(base[key], node)
        except IndexError as exc:
            raise ExprError(f"'{_short(node)}': {exc}") from None
    if isinstance(node, ast.Call):
        fn = names.get(node.func.id)  # _check_tree allows only a name as the callee
        if not callable(fn):
            raise ExprError(f"'{node.func.id}' is not a helper one can call")
        args = [_evaluate(a, names) for a in node.args]
        kwargs = {k.arg: _evaluate(k.value, names) for k in node.keywords}
        try:
            with np.errstate(all="ignore"):
                out = fn(*args, **kwargs)
        except Exception as exc:  # noqa: BLE001 - a helper's own error is the input's
            raise ExprError(
                f"'{_short(node)}': {type(exc).__name__}: {_clip(str(exc), 120)}"
            ) from None
        return _value(out, node)
    raise ExprError(f"'{_short(node)}' is not allowed (allowed: {_ALLOWED})")


def _check_tree(tree: ast.Expression) -> None:
    """Reject, before anything runs, what the evaluator does not take, and oversize trees."""
    count = 0
    stack: list[tuple[ast.AST, int]] = [(tree.body, 1)]
    while stack:
        node, depth = stack.pop()
        count += 1
        if count > MAX_NODES:
            raise ExprError(f"the expression is too long (at most {MAX_NODES} terms)")
        if depth > MAX_DEPTH:
            raise ExprError(f"the expression nests too deep (at most {MAX_DEPTH} levels)")
        if isinstance(node, ast.Constant):
            v = node.value
            if isinstance(v, bool) or not isinstance(v, int | float):
                raise ExprError(f"{v!r} is not a number (allowed: {_ALLOWED})")
            if not abs(v) <= MAX_CONSTANT:
                raise ExprError(
                    f"the number {_short(node)} is too large (at most {MAX_CONSTANT:g} in size)"
                )
            continue
        if isinstance(node, ast.Name):
            continue
        if isinstance(node, ast.BinOp) and type(node.op) in _BINARY:
            children = [node.left, node.right]
        elif isinstance(node, ast.UnaryOp) and type(node.op) in _UNARY:
            children = [node.operand]
        elif isinstance(node, ast.List | ast.Tuple) and not any(
            isinstance(e, ast.Starred) for e in node.elts
        ):
            children = list(node.elts)
        elif isinstance(node, ast.Subscript):
            sl = node.slice
            parts = [sl.lower, sl.upper, sl.step] if isinstance(sl, ast.Slice) else [sl]
            children = [node.value, *(p for p in parts if p is not None)]
        elif (
            isinstance(node, ast.Call)
            and isinstance(node.func, ast.Name)
            and not any(isinstance(a, ast.Starred) for a in node.args)
            and all(k.arg is not None for k in node.keywords)
        ):
            children = [*node.args, *(k.value for k in node.keywords)]
        else:
            what = {ast.Attribute: "attribute access", ast.Lambda: "lambda"}.get(
                type(node), f"'{_short(node)}'"
            )
            raise ExprError(f"{what} is not allowed (allowed: {_ALLOWED})")
        stack.extend((c, depth + 1) for c in children)


@dataclass
class PlanStep:
    primitive: str
    index: int
    params: dict[str, tuple[Any, ast.Expression, Mark]]
    repeat: int
    mark: Mark
    number: int = 0
    """The step's index in the plan's `steps` list (for messages)."""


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


def _number_text(value: Any) -> str | None:
    """A YAML number or list of numbers as expression text; None if it is not one."""
    if isinstance(value, bool):
        return None
    if isinstance(value, int | float):
        if not abs(value) <= MAX_CONSTANT:  # also nan and inf
            raise ExprError(f"{value!r} is not a finite number of at most {MAX_CONSTANT:g}")
        return repr(float(value))
    if isinstance(value, list) and len(value) <= MAX_VALUES:
        items = [_number_text(v) for v in value]
        return None if None in items else "[" + ", ".join(items) + "]"
    return None


def _compile(text: Any, mark: Mark, where: str, errors: list[str]) -> ast.Expression | None:
    if not isinstance(text, str):
        try:
            written = _number_text(text)
        except ExprError as exc:
            errors.append(f"{mark}: {where}: {exc}")
            return None
        if written is None:
            errors.append(f"{mark}: {where}: expected an expression or a number list")
            return None
        text = written
    if len(text) > MAX_TEXT:
        errors.append(f"{mark}: {where}: the expression is longer than {MAX_TEXT} characters")
        return None
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except SyntaxError as exc:
        errors.append(f"{mark}: {where}: cannot parse '{_clip(text)}' ({exc.msg})")
        return None
    except (RecursionError, MemoryError):
        errors.append(f"{mark}: {where}: cannot parse '{_clip(text)}' (it nests too deep)")
        return None
    except ValueError as exc:  # e.g. an integer literal of thousands of digits
        errors.append(f"{mark}: {where}: cannot parse '{_clip(text)}' ({exc})")
        return None
    try:
        _check_tree(tree)
    except ExprError as exc:
        errors.append(f"{mark}: {where}: {exc}")
        return None
    return tree


def _clip(text: str, limit: int = 60) -> str:
    """Text for a one-line message: no newlines, at most `limit` characters."""
    text = " ".join(text.split())
    return text if len(text) <= limit else text[: limit - 3] + "..."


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
    for key in sorted(unknown, key=str):
        errors.append(
            f"{marks.get((key,), root)}: {_clip(str(key))}: unknown key "
            "(allowed: steps, description, task)"
        )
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
        for key in sorted(set(raw) - {"primitive", "params", "repeat"}, key=str):
            errors.append(
                f"{marks.get(('steps', i, key), smark)}: steps.{i}.{_clip(str(key))}: unknown key "
                "(allowed: primitive, params, repeat)"
            )
        name = raw.get("primitive")
        if not isinstance(name, str) or name not in env.names:
            pm = marks.get(("steps", i, "primitive"), smark)
            errors.append(
                f"{pm}: steps.{i}.primitive: '{_clip(str(name))}' is not in this spec's library "
                f"({', '.join(env.names)})"
            )
            continue
        index = env.names.index(name)
        prim = env.library[index]
        repeat = raw.get("repeat", 1)
        if isinstance(repeat, bool) or not isinstance(repeat, int) or not 1 <= repeat <= MAX_REPEAT:
            errors.append(
                f"{marks.get(('steps', i, 'repeat'), smark)}: steps.{i}.repeat: "
                f"expected a whole number from 1 to {MAX_REPEAT}, got {_clip(repr(repeat))}"
            )
            repeat = 1
        params_raw = raw.get("params")
        params_raw = {} if params_raw is None else params_raw
        if not isinstance(params_raw, dict):
            pm = marks.get(("steps", i, "params"), smark)
            errors.append(f"{pm}: steps.{i}.params: expected a mapping name -> expression")
            continue
        declared = {p.name: p for p in prim.params}
        compiled: dict[str, tuple[Any, ast.Expression, Mark]] = {}
        for pname, text in params_raw.items():
            pmark = marks.get(("steps", i, "params", pname), smark)
            where = f"steps.{i}.params.{_clip(str(pname))}"
            if not isinstance(pname, str) or pname not in declared:
                errors.append(
                    f"{pmark}: {where}: '{name}' has no parameter '{_clip(str(pname))}' "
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
        steps.append(PlanStep(name, index, compiled, repeat, smark, i))
    if not errors:
        values = state_names(env)
        for st in steps:
            prim = env.library[st.index]
            for p in prim.params:
                if p.name not in st.params:
                    continue
                _, tree, pmark = st.params[p.name]
                want = p.dim(env.atomic_dim)
                where = f"steps.{st.number}.params.{p.name}"
                try:
                    got = np.atleast_1d(_eval(tree, values)).size
                except (ExprError, NameError) as exc:
                    errors.append(f"{pmark}: {where}: cannot evaluate: {exc}")
                    continue
                if got != want:
                    errors.append(
                        f"{pmark}: {where}: {st.primitive}'s {p.kind} parameter "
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


def _eval(tree: ast.Expression, names: dict[str, Any]) -> float | np.ndarray:
    """The value of a checked expression on `names`: a finite float or a small float array.
    ExprError if it cannot be evaluated; NameError if it names a point that is gone now."""
    try:
        return _evaluate(tree, names)
    except RecursionError:  # _check_tree bounds the depth; a helper might still recurse
        raise ExprError("the expression nests too deep") from None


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


def _step_values(st: PlanStep, names: dict[str, Any], when: str) -> dict[str, Any] | None:
    """The step's parameters in world units now; None if one names a point that is gone.
    Any other evaluation error is a PlanError located at the parameter."""
    world: dict[str, Any] = {}
    for k, (_, tree, pmark) in st.params.items():
        try:
            world[k] = _eval(tree, names)
        except NameError:
            return None
        except ExprError as exc:
            raise PlanError(
                [f"{pmark}: steps.{st.number}.params.{k}: cannot evaluate at {when}: {exc}"]
            ) from None
    return world


class PlanDriver:
    """A plan's calls one at a time, from the env's state at each call: `next()` gives the
    next (primitive index, params in [-1, 1]) or None when the plan is over (every step
    done, or a step needs a point that is gone). The caller steps the env; `run_episode`
    and the runner's plan-demonstration episodes both drive a plan through it."""

    def __init__(self, env: PrimitiveEnv, plan: Plan, seed: int) -> None:
        self.env, self.plan, self.seed = env, plan, seed
        self._step = self._repeat = 0

    def next(self) -> tuple[int, np.ndarray] | None:
        steps = self.plan.steps
        while self._step < len(steps) and self._repeat >= steps[self._step].repeat:
            self._step, self._repeat = self._step + 1, 0
        if self._step >= len(steps):
            return None
        st = steps[self._step]
        names = state_names(self.env)
        world = _step_values(st, names, f"call {self.env.calls + 1} of seed {self.seed}")
        if world is None:
            # a point the step needs is gone now (e.g. every marker wiped): on to the next step
            self._step, self._repeat = self._step + 1, 0
            return self.next()
        self._repeat += 1
        return st.index, to_unit(self.env.library[st.index], world, self.env)


def run_episode(
    env: PrimitiveEnv, plan: Plan, seed: int, keep_calls: bool = False
) -> EpisodeResult:
    """One seeded episode of a plan; success = task success at any atomic step."""
    env.reset(seed)
    driver = PlanDriver(env, plan, seed)
    sketch: list[str] = []
    calls: list[dict] = []
    reward_sum = 0.0
    success_any = success_final = False
    done = False
    while not done and (call := driver.next()) is not None:
        index, params = call
        _, reward, done, info = env.step(index, params)
        sketch.append(env.names[index])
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
