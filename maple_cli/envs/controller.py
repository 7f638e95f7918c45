"""robosuite's side of the controller layer: the OSC_POSE config and the gripper's speed.

The atomic action maths and `ArmController` live in `maple_cli.control` (no robosuite
import); the lean substep loop that replaces robosuite's per-substep controller stack lives in
`maple_cli.envs.lean_loop`.
"""

from __future__ import annotations

from robosuite.controllers import load_composite_controller_config


def osc_config(robot: str = "Panda") -> dict:
    """robosuite 1.5 BASIC composite config with the arm on absolute world-frame OSC_POSE."""
    config = load_composite_controller_config(controller="BASIC", robot=robot)
    arm = dict(config["body_parts"]["right"])
    arm.update(input_type="absolute", input_ref_frame="world", position_limits=None)
    config["body_parts"] = {"right": arm}
    return config


GRIPPER_STEPS_TO_CLOSE = 4
"""Control steps from fully open to fully closed (reference, robosuite 1.1). robosuite 1.5
moves the Panda gripper's command once per control step by its `speed` (0.2: 10 steps), so
the controller sets the speed to 2 / GRIPPER_STEPS_TO_CLOSE on the env's gripper."""


def match_gripper_speed(gripper, steps: int = GRIPPER_STEPS_TO_CLOSE) -> None:
    """Give one gripper instance the reference's open-to-closed time (its class is swapped
    for a subclass whose `speed` property returns 2 / steps; other instances are untouched)."""
    cls = type(gripper)
    if not isinstance(getattr(cls, "speed", None), property):
        return
    speed = 2.0 / steps
    gripper.__class__ = type(f"Maple{cls.__name__}", (cls,), {"speed": property(lambda _: speed)})
