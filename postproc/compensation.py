"""Compensation of Cartesian and axis targets with a fitted error model.

Cartesian: the robot commanded to ``c`` reaches ``c + e(θ(c))`` where ``θ(c)`` is the
controller's (nominal) IK honouring S/T and ``e`` the predicted error. The command is
the fixed point ``c = target − e(θ(c))``, iterated for all targets at once until every
change is below ``tol_mm``. Orientation, S and T stay as programmed.

Axis (E6AXIS/AXIS): the robot reaches ``FK(θ) + e(θ)``; the axes are corrected so that
it lands on the nominal ``FK(θ)`` of the taught axes with unchanged orientation, by
Newton steps on the 6×6 Jacobian (least squares near singularities).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from kinematics.fk import fk, fk_dh
from kinematics.jacobian import geometric_jacobian
from kinematics.ik import OK, SINGULAR_WRIST, REASONS, elbow_angle_offset, ik
from kinematics.robot import RobotModel

__all__ = ["CartesianResult", "AxisResult", "compensate_cartesian", "compensate_axes", "pose_warnings"]

#: Warn when an axis is this close to a limit, A5 this close to 0, or A3 this close to the
#: stretched-elbow switch.
NEAR_DEG = 2.0
#: Warn when the wrist point is this close to the A1 axis (shoulder singularity: there a
#: 1 mm sideways move turns A1 by 57.3°/distance in mm).
NEAR_SHOULDER_MM = 100.0


@dataclass(frozen=True)
class CartesianResult:
    """Per-target outcome of :func:`compensate_cartesian` (N targets)."""

    command: np.ndarray      # (N, 4, 4) compensated TCP poses, same frame as the targets
    axes_rad: np.ndarray     # (N, 6) axes at the compensated command (NaN if failed)
    error_mm: np.ndarray     # (N, 3) predicted error at the command
    mse_mm2: np.ndarray      # (N,) predicted MSE (sum over x, y, z)
    iterations: int
    converged: np.ndarray    # (N,) bool
    reason: np.ndarray       # (N,) IK reason code of the final IK (kinematics.ik.REASONS)

    @property
    def ok(self) -> np.ndarray:
        return ((self.reason == OK) | (self.reason == SINGULAR_WRIST)) & self.converged

    def replace_rows(self, mask: np.ndarray, other: "CartesianResult") -> "CartesianResult":
        """This result with the rows ``mask`` taken from ``other`` (solved for those rows)."""
        fields = {}
        for name in ("command", "axes_rad", "error_mm", "mse_mm2", "converged", "reason"):
            full = np.array(getattr(self, name), copy=True)
            full[mask] = getattr(other, name)
            fields[name] = full
        return CartesianResult(iterations=max(self.iterations, other.iterations), **fields)


def compensate_cartesian(
    robot: RobotModel,
    model,
    targets_root: np.ndarray,
    *,
    tool: np.ndarray,
    status=None,
    turn=None,
    near_rad: np.ndarray | None = None,
    tol_mm: float = 1e-4,
    max_iter: int = 30,
    with_mse: bool = True,
) -> CartesianResult:
    """Compensated commands for TCP targets (N, 4, 4) in the robot-root frame.

    Parameters
    ----------
    robot : RobotModel (its nominal table is the controller's model)
    model : object with ``predict(axes_rad, return_mse=True) -> (e (N,3), mse (N,3))``
    targets_root : TCP poses the program intends, robot-root frame, mm
    tool : TCP in the flange frame
    status, turn : KUKA S/T per target (None: nearest branch to ``near_rad``)
    tol_mm : stop when every command moved less than this in the last iteration
    with_mse : also predict the kriging MSE at the final command (NaN otherwise); it costs
        about as much as the iterations themselves
    """
    targets = np.asarray(targets_root, dtype=float).reshape(-1, 4, 4)
    n = len(targets)
    cmd = targets.copy()
    converged = np.zeros(n, dtype=bool)
    active = np.arange(n)
    axes = np.full((n, 6), np.nan)
    err = np.zeros((n, 3))
    mse = np.zeros(n)
    reason = np.zeros(n, dtype=int)
    st = None if status is None else np.broadcast_to(np.asarray(status), (n,))
    tt = None if turn is None else np.broadcast_to(np.asarray(turn), (n,))
    nr = None if near_rad is None else np.broadcast_to(np.asarray(near_rad, dtype=float), (n, 6))
    it = 0
    for it in range(1, max_iter + 1):
        res = ik(
            robot, cmd[active], status=None if st is None else st[active], turn=None if tt is None else tt[active],
            near_rad=None if nr is None else nr[active], tool=tool,
        )
        reason[active] = res.reason
        good = res.ok
        axes[active] = res.axes_rad
        e = np.zeros((len(active), 3))
        if np.any(good):
            e[good] = model.predict(res.axes_rad[good])
        err[active] = e
        new_pos = targets[active, :3, 3] - e
        step = np.linalg.norm(new_pos - cmd[active, :3, 3], axis=1)
        cmd[active, :3, 3] = np.where(good[:, None], new_pos, cmd[active, :3, 3])
        done = (step < tol_mm) | ~good
        converged[active[done & good]] = True
        active = active[~done]
        if len(active) == 0:
            break
    # the predicted MSE once, at the axes of the final command (the last step moved it < tol)
    solved = np.all(np.isfinite(axes), axis=1)
    if not with_mse:
        mse[:] = np.nan
    elif np.any(solved):
        _, m = model.predict(axes[solved], return_mse=True)
        mse[solved] = np.asarray(m).sum(axis=1)
    return CartesianResult(cmd, axes, err, mse, it, converged, reason)


@dataclass(frozen=True)
class AxisResult:
    """Outcome of :func:`compensate_axes` (N axis targets)."""

    axes_rad: np.ndarray   # (N, 6) compensated axes
    error_mm: np.ndarray   # (N, 3) predicted error at the compensated axes
    residual_mm: np.ndarray  # (N,) predicted landing error left, mm
    mse_mm2: np.ndarray
    iterations: int
    within_limits: np.ndarray


def compensate_axes(
    robot: RobotModel, model, axes_rad: np.ndarray, *, tool: np.ndarray, tol_mm: float = 1e-4, max_iter: int = 20
) -> AxisResult:
    """Corrected axis targets so the real TCP lands on the taught axes' nominal TCP pose."""
    axes0 = np.atleast_2d(np.asarray(axes_rad, dtype=float))
    goal = fk(robot, axes0, tool=tool)[:, :3, 3]
    axes = axes0.copy()
    off = np.asarray(tool)[:3, 3]
    it = 0
    for it in range(1, max_iter + 1):
        e = model.predict(axes)
        reached = fk(robot, axes, tool=tool)[:, :3, 3] + e
        miss = goal - reached
        if np.all(np.linalg.norm(miss, axis=1) < tol_mm):
            break
        jac, _, _ = geometric_jacobian(robot, axes, tool_offset_mm=off)
        # keep the orientation: zero rotation change; lstsq-like pseudo-inverse is safe at A5 = 0
        rhs = np.concatenate([miss, np.zeros_like(miss)], axis=1)
        axes = axes + (np.linalg.pinv(jac, rcond=1e-10) @ rhs[..., None])[..., 0]
    e, m = model.predict(axes, return_mse=True)
    residual = np.linalg.norm(goal - (fk(robot, axes, tool=tool)[:, :3, 3] + e), axis=1)
    return AxisResult(axes, e, residual, np.asarray(m).sum(axis=1), it, robot.within_limits(axes))


def pose_warnings(robot: RobotModel, axes_rad: np.ndarray, near_deg: float = NEAR_DEG,
                  near_shoulder_mm: float = NEAR_SHOULDER_MM) -> list[list[str]]:
    """Per-point warnings: near axis limits, near the wrist, elbow or shoulder singularity."""
    a = np.atleast_2d(axes_rad)
    lim = np.radians(near_deg)
    lo, hi = robot.limits[:, 0], robot.limits[:, 1]
    near_lim = (a - lo < lim) | (hi - a < lim)
    wrist = np.abs(a[:, 4]) < lim
    # A3 where the wrist point crosses the A2-A3 line (KR 500-3: -3.07 deg)
    switch = (elbow_angle_offset(robot.nominal) - robot.nominal.theta[2] - robot.axis_offset[2]) * robot.axis_sign[2]
    elbow = np.abs(a[:, 2] - switch) < lim
    finite = np.all(np.isfinite(a), axis=1)
    # the wrist point's distance from the A1 axis (the z axis of D-H frame 0)
    _, wrist_point = fk_dh(robot.nominal, robot.joint_from_axes(np.where(finite[:, None], a, 0.0)), upto=4)
    shoulder_mm = np.hypot(wrist_point[:, 0], wrist_point[:, 1])
    out = [[] for _ in range(len(a))]
    for i, j in zip(*np.nonzero(near_lim & finite[:, None])):
        out[i].append(f"A{j + 1} within {near_deg:g} deg of its limit")
    for i in np.flatnonzero(wrist & finite):
        out[i].append("near wrist singularity (A5 ~ 0)")
    for i in np.flatnonzero(elbow & finite):
        out[i].append("near stretched-elbow singularity")
    for i in np.flatnonzero((shoulder_mm < near_shoulder_mm) & finite):
        out[i].append(f"near shoulder singularity (wrist point {shoulder_mm[i]:.0f} mm from the A1 axis)")
    return out


def reason_text(code: int) -> str:
    return REASONS[int(code)]
