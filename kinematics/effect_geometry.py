"""The calibrated geometry inside the effect design: which D-H and tool parameters the
calibration fitted, their columns ∂TCP/∂p, and the geometry with a step applied.

No kriging and no KRL here.
"""

from __future__ import annotations

import re

import numpy as np

from .effect_inputs import Kinematics
from .jacobian import TcpJacobians, tcp_jacobians
from .robot import DH_PARAMETER_NAMES, DHTable, RobotModel

__all__ = ["geometry_parameter_names", "geometry_columns", "apply_geometry", "calibrated_kinematics"]

_PARAM_RE = re.compile(r"(theta|d|a|alpha|beta)(\d+)")
_TOOL_NAMES = ("tool_x", "tool_y", "tool_z")


def geometry_parameter_names(calibration) -> list[str]:
    """Names of the parameters a :class:`~kinematics.calibration.CalibrationResult` fitted
    (base parameters are not supported here: the points must be in the robot base frame;
    a base-frame error is the ``base`` effect)."""
    names = [p.name for p in calibration.parameters if p.fixed is None]
    if any(n.startswith("base_") for n in names):
        raise ValueError("effect identification needs points in the robot base frame (calibration without base)")
    return names


def _dh_index(name: str) -> tuple[int, int]:
    m = _PARAM_RE.fullmatch(name)
    if m is None:
        raise ValueError(f"unknown geometry parameter {name!r}")
    return int(m.group(2)) - 1, DH_PARAMETER_NAMES.index(m.group(1))


def geometry_columns(jac: TcpJacobians, names) -> np.ndarray:
    """∂TCP/∂(geometry parameters), (N, 3, p), mm per mm or per rad."""
    cols = []
    for n in names:
        if n in _TOOL_NAMES:
            cols.append(jac.tool[:, :, _TOOL_NAMES.index(n)])
        else:
            j, i = _dh_index(n)
            cols.append(jac.dh[:, :, j, i])
    return np.stack(cols, axis=-1) if cols else np.zeros(jac.position.shape + (0,))


def apply_geometry(table: DHTable, tool: np.ndarray, names, delta) -> tuple[DHTable, np.ndarray]:
    """``table`` and ``tool`` with the named parameters changed by ``delta``."""
    arr = table.as_array().copy()
    tool = np.array(tool, dtype=float)
    for n, v in zip(names, delta):
        if n in _TOOL_NAMES:
            tool[_TOOL_NAMES.index(n)] += v
        else:
            arr[_dh_index(n)] += v
    return DHTable.from_array(arr), tool


def _flange_position(jac: TcpJacobians, tool_offset_mm: np.ndarray) -> np.ndarray:
    return jac.position - jac.rotation @ np.asarray(tool_offset_mm, dtype=float)


def calibrated_kinematics(robot: RobotModel, calibration, axes_rad: np.ndarray) -> Kinematics:
    """:class:`~kinematics.effect_inputs.Kinematics` of the calibrated geometry (no effect)."""
    jac = tcp_jacobians(robot, axes_rad, table=calibration.table, tool_offset_mm=calibration.tool_offset_mm)
    return Kinematics(robot=robot, table=calibration.table, axes_rad=np.asarray(axes_rad, float), jac=jac,
                      flange_mm=_flange_position(jac, calibration.tool_offset_mm), arm_mm=jac.position)
