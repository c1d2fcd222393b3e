"""The fitted error model: kriging of the TCP position error on the axis values.

``error = real − nominal`` TCP position (robot base frame, mm) at the reported axis
values, where the nominal position is the controller's (nominal table, the tool the
points were measured with). Two kinds of model predict it:

* **kriging alone** (the seed paper's): the kriging model is fitted to measured − nominal;
* **hybrid**: a calibrated geometry (actual D-H table, tool and base, see
  :attr:`ErrorModel.geometry`) predicts the real position, and the kriging model is fitted
  to what it leaves: ``error = geometry FK − nominal FK + kriged residual``.

Measured points are in the frame the robot's base was measured in; a calibrated base
maps them into the robot base frame first (:func:`points_in_base`). The kriging model
takes the six axis values (radians; DACE's normalisation makes the unit immaterial to the
fit). The model file is the kriging file (:func:`kriging.save`, no pickle) with this
module's metadata: format, robot, tool, geometry, training region and fit statistics.
Format 1 files (kriging alone, before the hybrid model) still load.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from kinematics import dump_robot_toml, fk_position, inverse, matrix_to_frame, frame_to_matrix, transform_points
from kinematics.description import RobotDescriptionError, loads_robot
from kinematics.robot import RobotModel

from .errors import InputError

__all__ = ["ErrorModel", "FORMAT", "nominal_errors", "geometry_positions", "kriged_errors", "points_in_base",
           "robot_fingerprint", "TrainingRegion"]

FORMAT = "postproc-error-model"
#: 2: the calibrated geometry (hybrid model); 1: kriging alone (still read).
FORMAT_VERSION = 2


def nominal_errors(robot: RobotModel, axes_rad: np.ndarray, xyz_mm: np.ndarray, tool: np.ndarray) -> np.ndarray:
    """Measured − nominal TCP positions (N, 3), mm, at the reported axis values."""
    return np.asarray(xyz_mm, dtype=float) - fk_position(robot, axes_rad, tool_offset_mm=np.asarray(tool)[:3, 3])


def geometry_positions(geometry: RobotModel, axes_rad: np.ndarray) -> np.ndarray:
    """TCP positions (N, 3), mm, in the robot base frame, of a calibrated geometry: its actual
    table with its own (calibrated) tool."""
    return fk_position(geometry, axes_rad, table="actual", tool_offset_mm=np.asarray(geometry.tool)[:3, 3])


def kriged_errors(robot: RobotModel, tool: np.ndarray, geometry: RobotModel | None, axes_rad: np.ndarray,
                  xyz_mm: np.ndarray) -> np.ndarray:
    """What an error model's kriging is fitted to (N, 3), mm: for a hybrid model the measured
    points (measurement frame) mapped into the robot base frame minus the calibrated
    geometry's positions; for kriging alone (``geometry`` None) measured − nominal."""
    if geometry is None:
        return nominal_errors(robot, axes_rad, xyz_mm, tool)
    return points_in_base(geometry, xyz_mm) - geometry_positions(geometry, axes_rad)


def points_in_base(robot: RobotModel, xyz_mm: np.ndarray) -> np.ndarray:
    """Measured points (N, 3) mapped into the robot base frame by the robot's base
    (:attr:`~kinematics.robot.RobotModel.base`, the robot base in the measurement frame)."""
    xyz = np.asarray(xyz_mm, dtype=float)
    if np.array_equal(robot.base, np.eye(4)):
        return xyz
    return transform_points(inverse(robot.base), xyz)


def robot_fingerprint(robot: RobotModel) -> str:
    """Hash of the nominal geometry, mapping and limits: a model is valid only for these."""
    h = hashlib.sha256()
    for arr in (robot.nominal.as_array(), robot.axis_sign, robot.axis_offset, robot.flange, robot.limits):
        h.update(np.ascontiguousarray(arr, dtype=float).tobytes())
    return h.hexdigest()[:16]


@dataclass(frozen=True)
class TrainingRegion:
    """Axis ranges (rad) and TCP box (mm) of the training points."""

    axes_min: np.ndarray
    axes_max: np.ndarray
    xyz_min: np.ndarray
    xyz_max: np.ndarray

    @classmethod
    def of(cls, axes_rad: np.ndarray, xyz_mm: np.ndarray) -> "TrainingRegion":
        return cls(axes_rad.min(0), axes_rad.max(0), xyz_mm.min(0), xyz_mm.max(0))

    def outside(self, axes_rad: np.ndarray, margin: float = 0.02) -> np.ndarray:
        """Boolean (N, 6): axis beyond the training range by more than ``margin`` of the range."""
        span = np.maximum(self.axes_max - self.axes_min, 1e-9)
        lo = self.axes_min - margin * span
        hi = self.axes_max + margin * span
        a = np.atleast_2d(axes_rad)
        return (a < lo) | (a > hi)

    def to_json(self) -> dict:
        return {
            "axes_min_deg": np.degrees(self.axes_min).tolist(),
            "axes_max_deg": np.degrees(self.axes_max).tolist(),
            "xyz_min_mm": self.xyz_min.tolist(),
            "xyz_max_mm": self.xyz_max.tolist(),
        }

    @classmethod
    def from_json(cls, d: dict) -> "TrainingRegion":
        return cls(
            np.radians(d["axes_min_deg"]), np.radians(d["axes_max_deg"]),
            np.asarray(d["xyz_min_mm"], float), np.asarray(d["xyz_max_mm"], float),
        )


@dataclass
class ErrorModel:
    """A kriging model of the TCP position error plus what it was fitted for.

    Attributes
    ----------
    kriging : kriging.Kriging
        Fitted on axis values (rad) → error (mm, 3 columns).
    robot : RobotModel
        The robot it was fitted for; its whole description travels in the model file, so
        ``compensate`` needs no robot argument.
    tool : ndarray (4, 4)
        TCP in the flange frame the errors were measured at.
    region : TrainingRegion
    stats : dict
        Fit statistics (cross-validated error etc.), JSON-serialisable.
    payload_kg : (float, float) or None
        Range of the payload the measurements were taken with (None: not recorded). Joint
        compliance makes the error depend on the payload, so the model is valid for these.
    geometry : RobotModel or None
        The hybrid model's calibrated geometry: a description of the same robot (same
        nominal table) whose actual table, tool and base are calibrated; the kriging model
        then holds the residual of its positions. None: kriging alone (measured − nominal).
    """

    kriging: object
    robot: RobotModel
    tool: np.ndarray
    region: TrainingRegion
    stats: dict = field(default_factory=dict)
    payload_kg: tuple | None = None
    geometry: RobotModel | None = None

    def __post_init__(self):
        if self.geometry is not None:
            if self.geometry.actual is None:
                raise ValueError("the geometry of a hybrid model needs an actual table")
            if robot_fingerprint(self.geometry) != robot_fingerprint(self.robot):
                raise ValueError(f"the geometry ({self.geometry.source or self.geometry.name}) is calibrated for "
                                 f"another nominal robot than {self.robot.name!r}")

    @property
    def base(self) -> np.ndarray:
        """The robot base in the measurement frame (identity for kriging alone)."""
        return np.eye(4) if self.geometry is None else np.array(self.geometry.base)

    @property
    def kind(self) -> str:
        """``'hybrid'`` (calibrated geometry + kriging) or ``'kriging'`` (kriging alone)."""
        return "kriging" if self.geometry is None else "hybrid"

    def geometric_error(self, axes_rad: np.ndarray) -> np.ndarray:
        """Calibrated − nominal TCP position (N, 3), mm, robot base frame (zeros for kriging alone)."""
        axes = np.atleast_2d(np.asarray(axes_rad, dtype=float))
        if self.geometry is None:
            return np.zeros((len(axes), 3))
        return geometry_positions(self.geometry, axes) - fk_position(self.robot, axes, tool_offset_mm=self.tool[:3, 3])

    def measured_frame_residuals(self, axes_rad: np.ndarray, xyz_mm: np.ndarray, error_mm: np.ndarray) -> np.ndarray:
        """Measured − predicted positions (N, 3), mm, in the measurement frame, for a predicted
        error ``error_mm`` (robot base frame) at the axis values: what compensation leaves."""
        reached = fk_position(self.robot, axes_rad, tool_offset_mm=self.tool[:3, 3]) + error_mm
        return np.asarray(xyz_mm, dtype=float) - transform_points(self.base, reached)

    def check_payload(self, payload_kg: float, tol_kg: float = 5.0) -> None:
        """Refuse a payload outside the one the model was measured with (± ``tol_kg``)."""
        if self.payload_kg is None:
            return
        lo, hi = self.payload_kg
        if not lo - tol_kg <= payload_kg <= hi + tol_kg:
            fitted = f"{lo:g} kg" if lo == hi else f"{lo:g}-{hi:g} kg"
            raise InputError(
                f"the model was measured with a payload of {fitted}, the program runs with {payload_kg:g} kg: "
                "the error changes with payload (joint compliance); measure and fit at this payload"
            )

    def predict(self, axes_rad: np.ndarray, return_mse: bool = False):
        """Predicted error real − nominal (N, 3) mm, robot base frame, at axis values (N, 6) rad
        [, and the kriging MSE (N, 3) mm²]: the calibrated geometry's error (hybrid) plus the
        kriged residual."""
        axes = np.atleast_2d(np.asarray(axes_rad, dtype=float))
        geo = self.geometric_error(axes) if self.geometry is not None else 0.0
        if return_mse:
            y, mse = self.kriging.predict(axes, return_mse=True)
            return (np.asarray(y).reshape(len(axes), 3) + geo,
                    np.maximum(np.asarray(mse).reshape(len(axes), -1), 0.0))
        return np.asarray(self.kriging.predict(axes)).reshape(len(axes), 3) + geo

    def describe(self) -> str:
        """One line: what the model predicts from (for reports)."""
        corr = getattr(self.kriging, "corr", "?")
        if self.geometry is None:
            return f"kriging ({corr}) of measured - nominal"
        g = self.geometry
        what = g.actual_source or g.source or "calibrated geometry"
        base = "" if np.array_equal(g.base, np.eye(4)) else ", base"
        return f"calibrated geometry (D-H table, tool{base}: {what}) + kriging ({corr}) of its residual"

    def prediction(self) -> dict:
        """How the kriging model predicts: ``predictor`` ('exact' or 'local') and ``sites``;
        when its local predictor was checked against the exact one (large models), also the
        ``n_neighbors`` checked last, the check's largest ``ratio`` (RMS difference over the
        exact predictor's predictive SD; None if not finite or no local model could be
        built), its ``tolerance`` and ``agrees``."""
        k = self.kriging
        info = {"predictor": k.predictor_, "sites": int(k.S_.shape[0])}
        check = getattr(k, "local_check_", None)
        if check and check.get("tried"):
            size, worst = check["tried"][-1]       # the check's last size and its largest ratio
            info.update(n_neighbors=int(size), ratio=worst,
                        tolerance=float(check["tolerance"]), agrees=bool(check["agrees"]))
        return info

    def prediction_text(self) -> str:
        """:meth:`prediction` as one line for reports."""
        p = self.prediction()
        if "agrees" not in p:
            return f"prediction: {p['predictor']} kriging predictor ({p['sites']:,} sites)"
        by = "an unbounded part" if p["ratio"] is None else f"{p['ratio']:.2f}"
        if p["predictor"] == "local":
            return (f"prediction: local kriging, {p['n_neighbors']} of {p['sites']:,} sites per neighbourhood "
                    f"(checked against the exact predictor: differs by {by} of its predictive SD, "
                    f"limit {p['tolerance']:.2f})")
        verdict = "agreed, but the exact one was asked for" if p["agrees"] else f"differed by {by} of its predictive SD"
        return (f"prediction: exact kriging predictor ({p['sites']:,} sites; the local one, at "
                f"{p['n_neighbors']} neighbours, {verdict}; limit {p['tolerance']:.2f})")

    def check_robot(self, robot: RobotModel) -> None:
        """Refuse a robot whose nominal geometry differs from the one the model was fitted for."""
        if robot_fingerprint(robot) != robot_fingerprint(self.robot):
            raise InputError(
                f"model was fitted for robot {self.robot.name!r} with another nominal geometry "
                f"than {robot.name!r} ({robot.source}); refit for this robot"
            )

    def tool_frame(self) -> np.ndarray:
        return matrix_to_frame(self.tool)

    # ------------------------------------------------------------------ file
    def save(self, path: str | Path) -> None:
        meta = {
            "format": FORMAT,
            "format_version": FORMAT_VERSION,
            "robot": self.robot.name,
            "robot_fingerprint": robot_fingerprint(self.robot),
            "robot_toml": dump_robot_toml(self.robot),
            "tool_frame": self.tool_frame().tolist(),
            "region": self.region.to_json(),
            "stats": self.stats,
            "payload_kg": None if self.payload_kg is None else [float(v) for v in self.payload_kg],
            "geometry_toml": None if self.geometry is None else dump_robot_toml(self.geometry),
        }
        self.kriging.save(path, metadata=meta)

    @classmethod
    def load(cls, path: str | Path) -> "ErrorModel":
        """Read a model file; a corrupt, foreign or newer file is an :class:`InputError`."""
        from kriging import ModelFileError, load as load_kriging

        from .fileio import protect_input

        path = Path(path)
        if not path.is_file():
            raise InputError(f"{path}: model file not found")
        protect_input(path)
        try:
            krig = load_kriging(path)
        except ModelFileError as exc:
            detail = str(exc).removeprefix(f"{path}: ")
            if "not a zip file" in detail.lower() or "no data left" in detail.lower():
                detail += ": empty, truncated (an interrupted copy?) or not a model"
            raise InputError(f"{path}: not a postproc model file ({detail}); expected the .npz 'postproc fit -o' "
                             "writes") from None
        meta = getattr(krig, "metadata_", None)
        if not isinstance(meta, dict) or meta.get("format") != FORMAT:
            raise InputError(f"{path}: a kriging model, but not a postproc error model (no robot/tool metadata)")
        if int(meta.get("format_version", 0)) > FORMAT_VERSION:
            raise InputError(f"{path}: model format version {meta.get('format_version')} is newer than this tool ({FORMAT_VERSION})")
        try:
            robot = loads_robot(str(meta["robot_toml"]), source=f"{path} (embedded robot)")
            if robot_fingerprint(robot) != str(meta["robot_fingerprint"]):
                raise ValueError("embedded robot description does not match its fingerprint")
            geo_toml = meta.get("geometry_toml")     # absent in format 1
            geometry = None if geo_toml is None else loads_robot(str(geo_toml), source=f"{path} (calibrated geometry)")
            if geometry is not None and not geometry.actual_calibrated:
                raise ValueError("the embedded geometry is not a calibration")
            return cls(
                kriging=krig,
                robot=robot,
                tool=frame_to_matrix(np.asarray(meta["tool_frame"], float)),
                region=TrainingRegion.from_json(meta["region"]),
                stats=dict(meta.get("stats", {})),
                payload_kg=None if meta.get("payload_kg") is None else tuple(float(v) for v in meta["payload_kg"]),
                geometry=geometry,
            )
        except (KeyError, TypeError, ValueError, RobotDescriptionError) as exc:
            raise InputError(f"{path}: model metadata incomplete or corrupt ({exc})") from None
