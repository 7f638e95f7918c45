"""Affordance scores (reference section 4): how well a call's reached point suits its group.

score = 1 - tanh(sharpness * min_p sum_axes max(|p - x| - th, 0)): 1 inside some keypoint's
threshold box, falling off with the L1 distance outside it. A group whose keypoints are
`none` scores 1; a group whose keypoint set is empty (declared `[]`, or every named object
absent right now) scores 0, the reference's full penalty.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from maple_cli.spec.schema import AffordanceGroup, Keypoint


def score(
    points: np.ndarray | None,
    x: np.ndarray,
    threshold: float | np.ndarray,
    sharpness: float,
) -> float:
    """Affordance score of reached point `x` against keypoints `points` [n, 3] (None: 1)."""
    if points is None:
        return 1.0
    if len(points) == 0:
        return 0.0
    over = np.maximum(np.abs(np.asarray(points) - np.asarray(x)) - threshold, 0.0)
    return 1.0 - math.tanh(sharpness * float(over.sum(axis=1).min()))


def keypoint(kp: Keypoint, objects: Mapping[str, np.ndarray]) -> np.ndarray | None:
    """World position of one keypoint, or None when its object is absent now."""
    if kp.object is not None:
        base = objects.get(kp.object)
        if base is None:
            return None
        p = np.asarray(base, dtype=float) + kp.offset
    else:
        p = np.asarray(kp.point, dtype=float) + kp.offset
    for axis, value in enumerate(kp.fix):
        if value is not None:
            p[axis] = value
    return p


def group_points(
    group: AffordanceGroup | None, objects: Mapping[str, np.ndarray]
) -> np.ndarray | None:
    """Keypoints of a group from the task's named points; None where the group scores 1."""
    if group is None or group.keypoints == "none":
        return None
    pts = [p for kp in group.keypoints if (p := keypoint(kp, objects)) is not None]
    return np.array(pts, dtype=float).reshape(-1, 3)
