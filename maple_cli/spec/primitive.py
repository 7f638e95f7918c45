"""The primitive schema: a behavior primitive is a YAML file in primitives/, not code.

A primitive declares its parameters (each maps from [-1, 1] through a named workspace box,
the yaw range, or passes an atomic action through), its step cap, its affordance group and
a program of phases. The interpreter (`maple_cli.primitives.interpreter`) runs the phases
as closed-loop control, one atomic action per control step; the primitive succeeds when its
last phase completes before the step cap.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field, model_validator

from maple_cli.spec.schema import MAX_ANGLE, Steps, Strict, Tolerance, Vec3

Gripper = Literal["open", "closed", "hold"]


class Param(Strict):
    """One named parameter block of a primitive."""

    name: str
    kind: Literal["position", "yaw", "delta", "atomic"]
    """position: 3 values through workspace.bounds[bounds]; yaw: 1 value through
    workspace.yaw_range; delta: 3 values in [-1, 1] times `scale` (metres); atomic: the
    controller's whole atomic action (its length depends on the controller)."""
    bounds: str | None = None
    """Workspace box for a position parameter (reach, grasp, push, ...)."""
    scale: Vec3 = (1.0, 1.0, 1.0)
    """Metres per unit of a delta parameter (reference push: 0.25, 0.25, 0.05)."""

    @model_validator(mode="after")
    def _bounds_for_position(self) -> Param:
        if self.kind == "position" and self.bounds is None:
            raise ValueError(f"position parameter '{self.name}' needs `bounds`")
        return self

    def dim(self, atomic_dim: int) -> int:
        return {"position": 3, "yaw": 1, "delta": 3, "atomic": atomic_dim}[self.kind]


class MoveTo(Strict):
    """Move the end effector to a target position (and yaw), one atomic step at a time."""

    op: Literal["move_to"]
    target: str
    """A position parameter's name, or `start` (the end effector at the call's start)."""
    offset: str | None = None
    """A delta parameter's name added to the target."""
    yaw: str | None = None
    """A yaw parameter's name; none holds the current yaw."""
    gripper: Gripper = "hold"
    path: Literal["direct", "lift_hover", "lift_cross"] = "direct"
    """lift_hover: up to workspace.lift_height turning to the yaw, across at that height
    once the yaw is reached, then down; lift_cross: the same, but across while it turns (the
    original's order, faster for large turns); both go down only at the yaw."""
    tol: Tolerance = 0.02
    """Distance (metres) within which the target counts as reached."""
    yaw_tol: float = Field(0.20, gt=0, le=MAX_ANGLE)
    """Yaw error (rad) within which the target yaw counts as reached."""
    steps: Steps | None = None
    """Run exactly this many steps toward the target instead of until within `tol`."""


class GripperPhase(Strict):
    """Hold position and drive the gripper for a fixed number of steps."""

    op: Literal["gripper"]
    gripper: Literal["open", "closed"]
    steps: Steps


class AtomicPhase(Strict):
    """Pass an atomic-action parameter through to the controller for one step."""

    op: Literal["atomic"]
    action: str


Phase = Annotated[MoveTo | GripperPhase | AtomicPhase, Field(discriminator="op")]


class PrimitiveSpec(Strict):
    """One behavior primitive."""

    name: str
    description: str = ""
    params: list[Param] = Field(default_factory=list)
    step_cap: Steps
    """The most atomic steps one call may take (reference: reach 15, grasp 20, push 20)."""
    affordance: str | None = None
    """Affordance group whose keypoints score this primitive's calls; none scores 1. The
    reached point is the first position parameter."""
    program: list[Phase] = Field(min_length=1)

    def dim(self, atomic_dim: int) -> int:
        """Number of policy outputs this primitive reads (the padded vector is truncated)."""
        return sum(p.dim(atomic_dim) for p in self.params)

    @model_validator(mode="after")
    def _references_exist(self) -> PrimitiveSpec:
        names = {p.name: p.kind for p in self.params}
        if len(names) != len(self.params):
            raise ValueError("two parameters share a name")
        want = {
            "target": ("position",),
            "offset": ("delta",),
            "yaw": ("yaw",),
            "action": ("atomic",),
        }
        for i, ph in enumerate(self.program):
            for field, kinds in want.items():
                ref = getattr(ph, field, None)
                if ref is None or (field == "target" and ref == "start"):
                    continue
                if names.get(ref) not in kinds:
                    raise ValueError(
                        f"program[{i}].{field} names '{ref}', which is not a "
                        f"{'/'.join(kinds)} parameter of this primitive"
                    )
        return self
