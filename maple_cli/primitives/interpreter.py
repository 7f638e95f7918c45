"""The interpreter of primitive programs: YAML phases -> one atomic action per control step.

A call binds the policy's parameters (in [-1, 1]) to world values, then runs the phases in
order. Each phase looks at the end effector's current state and emits the next atomic
action, or reports that it is complete; the primitive succeeds when its last phase completes
within the step cap. The vocabulary is small on purpose (see `maple_cli.spec.primitive`):
`move_to` (direct or lift-hover-lower, until within tolerance or for n steps), `gripper`
(hold position, drive the gripper for n steps) and `atomic` (pass an action through).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from maple_cli.control import ArmController, wrap_angle
from maple_cli.spec.primitive import AtomicPhase, GripperPhase, MoveTo, PrimitiveSpec
from maple_cli.spec.schema import WorkspaceSpec

GRIP = {"open": -1.0, "closed": 1.0, "hold": 0.0}


class BindError(ValueError):
    """A primitive refers to something the spec does not provide (e.g. a bounds name)."""


def check_primitive(prim: PrimitiveSpec, workspace: WorkspaceSpec) -> None:
    """Fail early, at build time, when a primitive names a workspace box the spec lacks."""
    for p in prim.params:
        if p.kind == "position" and p.bounds not in workspace.bounds:
            raise BindError(
                f"primitive '{prim.name}': parameter '{p.name}' uses bounds '{p.bounds}', "
                f"not in workspace.bounds ({', '.join(workspace.bounds)})"
            )


def bind(
    prim: PrimitiveSpec, params: np.ndarray, workspace: WorkspaceSpec, atomic_dim: int
) -> dict[str, np.ndarray]:
    """World values of a primitive's parameters from the (already truncated) vector."""
    x = np.clip(np.asarray(params, dtype=float), -1.0, 1.0)
    out: dict[str, np.ndarray] = {}
    i = 0
    for p in prim.params:
        n = p.dim(atomic_dim)
        v = x[i : i + n]
        if v.shape[0] != n:
            raise BindError(f"primitive '{prim.name}' needs {prim.dim(atomic_dim)} parameters")
        i += n
        if p.kind == "position":
            box = workspace.bounds[p.bounds]
            lo, hi = np.asarray(box.low), np.asarray(box.high)
            out[p.name] = lo + (hi - lo) * (v + 1.0) / 2.0
        elif p.kind == "yaw":
            lo, hi = workspace.yaw_range
            out[p.name] = np.array([lo + (hi - lo) * (v[0] + 1.0) / 2.0])
        elif p.kind == "delta":
            out[p.name] = v * np.asarray(p.scale)
        else:
            out[p.name] = v.copy()
    return out


def reached_point(prim: PrimitiveSpec, values: dict[str, np.ndarray]) -> np.ndarray | None:
    """The call's first position parameter (world): where affordances are evaluated."""
    for p in prim.params:
        if p.kind == "position":
            return values[p.name]
    return None


@dataclass
class _MoveState:
    target: np.ndarray
    yaw: float | None
    hovering: bool = False
    count: int = 0


class ProgramRun:
    """One execution of a primitive's program; call `next_action` once per control step."""

    def __init__(
        self,
        prim: PrimitiveSpec,
        values: dict[str, np.ndarray],
        ctrl: ArmController,
        lift_height: float,
    ) -> None:
        self.prim = prim
        self.values = values
        self.ctrl = ctrl
        self.lift_height = lift_height
        self.start = ctrl.pos()
        self.held_yaw = ctrl.yaw() if ctrl.has_yaw else None
        self.index = 0
        self._state: _MoveState | None = None
        self._hold: np.ndarray | None = None
        self._hold_yaw: float | None = None
        self._count = 0

    @property
    def done(self) -> bool:
        return self.index >= len(self.prim.program)

    def _advance(self) -> None:
        self.index += 1
        self._state = None
        self._hold = None
        self._count = 0

    def next_action(self) -> np.ndarray | None:
        """The next atomic action, or None once the last phase is complete."""
        while not self.done:
            phase = self.prim.program[self.index]
            if isinstance(phase, MoveTo):
                a = self._move(phase)
            elif isinstance(phase, GripperPhase):
                a = self._gripper(phase)
            else:
                a = self._atomic(phase)
            if a is not None:
                return a
            self._advance()
        return None

    # -- phases ------------------------------------------------------------------------
    def _move(self, ph: MoveTo) -> np.ndarray | None:
        ctrl = self.ctrl
        st = self._state
        if st is None:
            base = self.start if ph.target == "start" else self.values[ph.target]
            target = np.array(base, dtype=float)
            if ph.offset is not None:
                target = target + self.values[ph.offset]
            target = np.minimum(np.maximum(target, ctrl.low), ctrl.high)
            yaw = float(self.values[ph.yaw][0]) if ph.yaw is not None else self.held_yaw
            st = self._state = _MoveState(target=target, yaw=yaw)
        pos = ctrl.pos()
        grip = GRIP[ph.gripper]
        if ph.steps is not None:
            if st.count >= ph.steps:
                return None
            st.count += 1
            return ctrl.toward(st.target, st.yaw, grip)
        err = st.target - pos
        yaw_ok = (
            not ctrl.has_yaw or ph.yaw is None or abs(wrap_angle(st.yaw - ctrl.yaw())) < ph.yaw_tol
        )
        if math.sqrt(err @ err) < ph.tol and yaw_ok:
            return None
        if ph.path == "direct":
            return ctrl.toward(st.target, st.yaw, grip)
        # lift-hover-lower: up to the travel height, turning to the yaw on the way; across at
        # it (lift_hover once the yaw is reached, lift_cross while still turning: the
        # original's order); down onto the goal only once the yaw is reached
        xy = math.hypot(err[0], err[1])
        if st.hovering:
            st.hovering = xy < 2.0 * ph.tol
        else:
            st.hovering = xy < ph.tol and yaw_ok
        height = max(self.lift_height, st.target[2])
        if st.hovering:
            goal = st.target
        elif pos[2] >= height - ph.tol and (yaw_ok or ph.path == "lift_cross"):
            goal = np.array([st.target[0], st.target[1], height])
        else:
            goal = np.array([pos[0], pos[1], height])
        return ctrl.toward(goal, st.yaw, grip)

    def _gripper(self, ph: GripperPhase) -> np.ndarray | None:
        if self._count >= ph.steps:
            return None
        if self._hold is None:
            self._hold = self.ctrl.pos()
            self._hold_yaw = self.ctrl.yaw() if self.ctrl.has_yaw else None
        self._count += 1
        return self.ctrl.toward(self._hold, self._hold_yaw, GRIP[ph.gripper])

    def _atomic(self, ph: AtomicPhase) -> np.ndarray | None:
        if self._count >= 1:
            return None
        self._count = 1
        return self.values[ph.action]
