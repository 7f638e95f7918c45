"""The affordance score (reference section 4) on hand-computed cases."""

from __future__ import annotations

import math

import numpy as np
import pytest

from maple_cli.envs.affordance import group_points, keypoint, score
from maple_cli.spec.schema import AffordanceGroup, Keypoint


def test_none_scores_one_and_empty_scores_zero() -> None:
    assert score(None, np.zeros(3), 0.06, 10.0) == 1.0
    assert score(np.zeros((0, 3)), np.zeros(3), 0.06, 10.0) == 0.0
    assert group_points(AffordanceGroup(keypoints="none"), {}) is None
    assert group_points(None, {}) is None
    assert group_points(AffordanceGroup(keypoints=[]), {}).shape == (0, 3)


def test_inside_the_box_scores_one() -> None:
    p = np.array([[0.1, 0.2, 0.9]])
    assert score(p, np.array([0.15, 0.25, 0.95]), 0.06, 10.0) == 1.0


def test_outside_uses_the_l1_excess_with_sharpness() -> None:
    p = np.array([[0.0, 0.0, 0.0]])
    x = np.array([0.10, -0.08, 0.0])  # excess 0.04 + 0.02 + 0 = 0.06 over th 0.06
    assert score(p, x, 0.06, 10.0) == pytest.approx(1 - math.tanh(0.6))
    assert score(p, x, 0.06, 5.0) == pytest.approx(1 - math.tanh(0.3))


def test_per_axis_threshold_and_nearest_keypoint() -> None:
    th = np.array([0.12, 0.12, 0.04])
    p = np.array([[0.0, 0.0, 0.0], [1.0, 1.0, 1.0]])
    assert score(p, np.array([0.11, -0.11, 0.03]), th, 10.0) == 1.0
    # only z is outside: 0.1 - 0.04 = 0.06
    assert score(p, np.array([0.0, 0.0, 0.10]), th, 10.0) == pytest.approx(1 - math.tanh(0.6))
    # the second keypoint is nearer
    assert score(p, np.array([1.0, 1.0, 1.05]), th, 10.0) == pytest.approx(1 - math.tanh(0.1))


def test_keypoints_from_objects_offsets_fixed_axes_and_absent_objects() -> None:
    objects = {"peg": np.array([0.05, -0.1, 0.8])}
    kp = Keypoint(object="peg", offset=(0.0, 0.0, 0.1), fix=(None, None, 0.95))
    np.testing.assert_allclose(keypoint(kp, objects), [0.05, -0.1, 0.95])
    fixed = Keypoint(point=(0.1, 0.0, 0.8), offset=(0.0, 0.0, 0.1))
    np.testing.assert_allclose(keypoint(fixed, objects), [0.1, 0.0, 0.9])
    group = AffordanceGroup(keypoints=[Keypoint(object="gone")])
    pts = group_points(group, objects)
    assert pts.shape == (0, 3) and score(pts, np.zeros(3), 0.06, 10.0) == 0.0
