"""What the effect terms (:mod:`kinematics.effect_terms`) are evaluated on: the per-point
inputs of a measurement run (gravity torques and moments, approach directions, time and
temperature) and the kinematic context of one evaluation.

No kriging and no KRL here.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .effects import approach_directions
from .robot import RobotModel

__all__ = ["EffectData", "effect_data", "Kinematics"]


# --------------------------------------------------------------------------- per-point inputs


@dataclass(frozen=True)
class EffectData:
    """Per-point inputs of the effect models, rows in visiting order.

    ``tau_nm`` (N, 6) drive torques ``∂V/∂A`` with the known payload (links only when
    ``payload_known`` is False); ``tau_unit_nm`` the torques of 1 kg at the payload
    centre; ``tilt_nm``/``tilt_unit_nm`` (N, 6, 3) the same for the gravity moment
    perpendicular to each joint axis, base frame. All None without link inertials.
    """

    axes_rad: np.ndarray
    direction: np.ndarray
    tau_nm: np.ndarray | None
    time_s: np.ndarray | None = None
    temp_c: np.ndarray | None = None
    payload_kg: np.ndarray | None = None
    tau_unit_nm: np.ndarray | None = None
    tilt_nm: np.ndarray | None = None
    tilt_unit_nm: np.ndarray | None = None
    payload_known: bool = True

    def __len__(self) -> int:
        return len(self.axes_rad)


def _perpendicular(moments: np.ndarray, z: np.ndarray) -> np.ndarray:
    return moments - np.einsum("nki,nki->nk", moments, z)[:, :, None] * z


def effect_data(
    robot: RobotModel,
    axes_rad: np.ndarray,
    *,
    payload_kg=None,
    payload_known: bool = True,
    time_s: np.ndarray | None = None,
    temp_c: np.ndarray | None = None,
    direction: np.ndarray | None = None,
    start_rad: np.ndarray | None = None,
    tool_offset_mm: np.ndarray | None = None,
) -> EffectData:
    """The :class:`EffectData` of N points given in visiting order.

    Parameters
    ----------
    payload_kg : scalar or (N,), optional
        Known payload (None = the description's); ignored when ``payload_known`` is False.
    payload_known : bool
        False: the payload (e.g. a measuring probe) is unknown and the compliance refit
        estimates it; the torques are then the links' alone plus the 1 kg unit loads.
    direction : (N, 6), optional
        Approach directions (±1) from the real run order; default from the row order.
    tool_offset_mm : (3,), optional
        Where an estimated payload sits when the description names no payload centre.
    """
    axes = np.atleast_2d(np.asarray(axes_rad, dtype=float))
    n = len(axes)
    tau = tau_u = tilt = tilt_u = None
    pl = None if payload_kg is None else np.broadcast_to(np.asarray(payload_kg, float), (n,)).copy()
    if robot.inertials:
        from .dynamics import gravity_moments, gravity_torques

        com = robot.payload_com_mm
        if not payload_known and not np.any(com) and tool_offset_mm is not None:
            com = np.asarray(tool_offset_mm, dtype=float)
        known = (payload_kg if payload_kg is not None else robot.payload_kg) if payload_known else 0.0
        tau = gravity_torques(robot, axes, payload_kg=known)
        m0, z, _ = gravity_moments(robot, axes, payload_kg=known, payload_com_mm=com)
        tilt = _perpendicular(m0, z)
        if not payload_known:
            m1, _, _ = gravity_moments(robot, axes, payload_kg=1.0, payload_com_mm=com)
            tilt_u = _perpendicular(m1, z) - tilt
            # drive torque of 1 kg: the axial moment (M·z = −sign·τ, see gravity_moments)
            tau_u = -np.einsum("nki,nki->nk", m1 - m0, z) * robot.axis_sign
            pl = None
    if direction is None:
        direction = approach_directions(axes, start_rad)
    return EffectData(
        axes_rad=axes, direction=np.asarray(direction, dtype=float), tau_nm=tau,
        time_s=None if time_s is None else np.asarray(time_s, dtype=float),
        temp_c=None if temp_c is None else np.asarray(temp_c, dtype=float), payload_kg=pl,
        tau_unit_nm=tau_u, tilt_nm=tilt, tilt_unit_nm=tilt_u, payload_known=payload_known,
    )


# --------------------------------------------------------------------------- evaluation context


@dataclass
class Kinematics:
    """What the terms' columns need at the current model (one evaluation).

    ``jac``: :class:`~kinematics.jacobian.TcpJacobians` at the offset axes (arm frame);
    ``flange_mm`` the flange origins; ``arm_mm`` the TCP of the scaled arm, before the
    joint tilts (their lever arms); ``point_mm`` after them, before the base motion;
    ``base_rot`` the base rotation; ``frames`` (rotations, origins) of the D-H frames,
    filled on demand by :meth:`joint_frames`.
    """

    robot: RobotModel
    table: object
    axes_rad: np.ndarray
    jac: object
    flange_mm: np.ndarray
    arm_mm: np.ndarray
    base_rot: np.ndarray = field(default_factory=lambda: np.eye(3))
    frames: tuple | None = None
    point_mm: np.ndarray | None = None

    def joint_frames(self):
        if self.frames is None:
            from .fk import fk_frames

            self.frames = fk_frames(self.robot.table(self.table), self.robot.joint_from_axes(self.axes_rad))
        return self.frames
