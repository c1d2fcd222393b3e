"""Near-singularity and near-limit warnings of the compensation report (issue 5)."""

from __future__ import annotations

import numpy as np
import pytest

from kinematics import load_robot
from kinematics.fk import fk_dh
from postproc.compensation import NEAR_SHOULDER_MM, pose_warnings


@pytest.fixture(scope="module")
def robot():
    return load_robot("kr500-3")


def _wrist_radius_mm(robot, axes_deg):
    _, pw = fk_dh(robot.nominal, robot.joint_from_axes(np.radians(np.atleast_2d(axes_deg))), upto=4)
    return np.hypot(pw[:, 0], pw[:, 1])


def test_each_singularity_and_limit_is_named(robot):
    axes = np.array([
        [0, -90, 90, 0, 30, 0],          # HOME-like, clear of everything
        [0, -90, 90, 0, 0.5, 0],         # A5 ~ 0: wrist
        [0, -90, -3.07, 0, 30, 0],       # A3 at the elbow switch: stretched elbow
        [0, -90.5, -31, 0, 30, 0],       # wrist point on the A1 axis: shoulder
        [184, -90, 90, 0, 30, 0],        # A1 one degree from its +185 limit
    ])
    w = pose_warnings(robot, np.radians(axes))
    assert w[0] == []
    assert w[1] == ["near wrist singularity (A5 ~ 0)"]
    assert w[2] == ["near stretched-elbow singularity"]
    assert len(w[3]) == 1 and w[3][0].startswith("near shoulder singularity")
    assert w[4] == ["A1 within 2 deg of its limit"]


def test_shoulder_warning_follows_the_distance_to_the_a1_axis(robot):
    # A3 scanned through the folded-up arm: the warning is on exactly where the wrist point is
    # nearer than NEAR_SHOULDER_MM to the A1 axis
    a3 = np.linspace(-60, 0, 241)
    axes = np.column_stack([np.zeros_like(a3), np.full_like(a3, -90.5), a3, np.zeros_like(a3),
                            np.full_like(a3, 30.0), np.zeros_like(a3)])
    radius = _wrist_radius_mm(robot, axes)
    flagged = np.array([any(s.startswith("near shoulder") for s in w) for w in pose_warnings(robot, np.radians(axes))])
    assert flagged.any() and (~flagged).any()
    assert np.array_equal(flagged, radius < NEAR_SHOULDER_MM)


def test_unsolved_rows_get_no_warning(robot):
    w = pose_warnings(robot, np.array([[np.nan] * 6, np.radians([0, -90.5, -31, 0, 30, 0])]))
    assert w[0] == [] and w[1] and w[1][0].startswith("near shoulder")
