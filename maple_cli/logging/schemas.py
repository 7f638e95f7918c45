"""JSON Schemas of the episode-log channels (MCAP `jsonschema` encoding).

Poses use Foxglove's well-known schemas (`foxglove.PoseInFrame`, `foxglove.PosesInFrame`),
so Foxglove's 3D panel draws them without configuration; the other channels are maple's own.
"""

from __future__ import annotations

import json

_TIME = {
    "type": "object",
    "title": "time",
    "properties": {
        "sec": {"type": "integer", "minimum": 0},
        "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999},
    },
}
_VECTOR3 = {
    "type": "object",
    "title": "foxglove.Vector3",
    "properties": {"x": {"type": "number"}, "y": {"type": "number"}, "z": {"type": "number"}},
}
_QUATERNION = {
    "type": "object",
    "title": "foxglove.Quaternion",
    "properties": {
        "x": {"type": "number"},
        "y": {"type": "number"},
        "z": {"type": "number"},
        "w": {"type": "number"},
    },
}
_POSE = {
    "type": "object",
    "title": "foxglove.Pose",
    "properties": {"position": _VECTOR3, "orientation": _QUATERNION},
}

POSE_IN_FRAME = {
    "title": "foxglove.PoseInFrame",
    "description": "A timestamped pose in a named coordinate frame",
    "type": "object",
    "properties": {
        "timestamp": _TIME,
        "frame_id": {"type": "string"},
        "pose": _POSE,
    },
}

POSES_IN_FRAME = {
    "title": "foxglove.PosesInFrame",
    "description": "An array of timestamped poses in a named coordinate frame",
    "type": "object",
    "properties": {
        "timestamp": _TIME,
        "frame_id": {"type": "string"},
        "poses": {"type": "array", "items": _POSE},
    },
}

_NUM = {"type": "number"}
_INT = {"type": "integer"}
_BOOL = {"type": "boolean"}
_MODE = {"type": "string", "enum": ["train", "eval"]}

PRIMITIVE_CALL = {
    "title": "maple.PrimitiveCall",
    "description": "One primitive call of an episode (a PAMDP step)",
    "type": "object",
    "properties": {
        "episode": _INT,
        "call": {**_INT, "description": "call index within the episode, from 0"},
        "mode": _MODE,
        "epoch": {**_INT, "description": "epoch of the segment this call is logged in"},
        "primitive": {"type": "string"},
        "params": {
            "type": "array",
            "items": _NUM,
            "description": "policy output in [-1, 1], truncated to the primitive's dimension",
        },
        "params_world": {
            "type": "object",
            "additionalProperties": {"type": "array", "items": _NUM},
            "description": "the parameters in world units (metres, radians), by name",
        },
        "reward": {**_NUM, "description": "task reward minus the affordance penalty"},
        "task_reward": {**_NUM, "description": "env reward of the call's last atomic step"},
        "task_reward_sum": {**_NUM, "description": "env reward summed over the atomic steps"},
        "affordance": {**_NUM, "minimum": 0, "maximum": 1},
        "atomic_steps": _INT,
        "steps_used": {**_INT, "description": "atomic steps used in the episode so far"},
        "primitive_success": _BOOL,
        "task_success": {**_BOOL, "description": "at the call's end"},
        "task_success_any": {**_BOOL, "description": "at any atomic step of the call"},
        "discard": {**_BOOL, "description": "the call overran the episode budget"},
        "sim_time": {**_NUM, "description": "simulated seconds since the run began"},
    },
    "required": ["episode", "call", "mode", "primitive", "params", "reward"],
}

EPISODE_SUMMARY = {
    "title": "maple.EpisodeSummary",
    "description": "One finished episode",
    "type": "object",
    "properties": {
        "episode": _INT,
        "mode": _MODE,
        "epoch": _INT,
        "return": {**_NUM, "description": "sum of the calls' rewards (affordance included)"},
        "task_reward": {**_NUM, "description": "task reward summed over the atomic steps"},
        "reward_norm": {**_NUM, "description": "task_reward / (horizon x reward_scale) x 100"},
        "success": {**_BOOL, "description": "task success at any atomic step"},
        "sketch": {"type": "array", "items": {"type": "string"}},
        "atomic_steps": _INT,
        "calls": _INT,
        "seed": {**_INT, "description": "the reset seed: with the calls, the episode again"},
        "sim_time": _NUM,
    },
    "required": ["episode", "mode", "sketch"],
}

METRICS = {
    "title": "maple.Metrics",
    "description": "One evaluation of the run (the same object as a metrics.jsonl line)",
    "type": "object",
    "properties": {
        "epoch": _INT,
        "atomic_steps": _INT,
        "success_rate": {**_NUM, "minimum": 0, "maximum": 1},
        "reward_norm": {**_NUM, "description": "normalised task reward, 0-100"},
        "return_mean": _NUM,
        "episodes": _INT,
        "losses": {"type": "object", "additionalProperties": _NUM},
    },
}

SCHEMAS: dict[str, dict] = {
    s["title"]: s for s in (POSE_IN_FRAME, POSES_IN_FRAME, PRIMITIVE_CALL, EPISODE_SUMMARY, METRICS)
}


def schema_bytes(name: str) -> bytes:
    """The schema named `name`, encoded as the MCAP Schema record's data."""
    return json.dumps(SCHEMAS[name], separators=(",", ":")).encode()
