"""Candidate non-geometric effects as terms of a position model, linear near zero.

Every term perturbs the calibrated geometry a little: it offsets the axes, scales the
arm, moves the TCP, or moves the frame the points were measured in. Near p = 0 the TCP
moves linearly in the term's parameters; :meth:`EffectTerm.columns` gives ∂TCP/∂p
(N, 3, k). :mod:`kinematics.effect_fit` scans, selects and refits them.

============= ============================= ==============================================
family        term (parameters)             physics
============= ============================= ==============================================
compliance    :class:`ComplianceTerm`       the drive and strain-wave/cycloid gear twist
              ``c_k`` rad/N·m per axis      under the gravity torque they hold:
              (+ payload mass, kg)          ``ΔA_k = −c_k·(τ_k + m·τ¹_k)``; an unknown
                                            payload (a probe) is estimated with ``m``;
              ``c⊥_k`` rad/N·m per joint    the joint's bearing (for A1: the robot's foot
                                            and its mounting) tilts under the moment
                                            perpendicular to the axis:
                                            ``δφ = c⊥·M⊥_k``, ``δp = δφ × (p − o_k)``
gear          :class:`GearTerm`             cyclic error of one axis' transmission or
              ``a, b`` rad                  angle measurement: ``ΔA_k = a·sin(h·A_k) +
                                            b·cos(h·A_k)``; several harmonics per axis
                                            make a periodic error of any shape
backlash      :class:`BacklashTerm` ``b``   ``ΔA_k = b·dir_k``, the flank the axis stops on
coupling      :class:`CouplingTerm`         one axis' angle error driven by another
              ``c`` rad/rad, or ``a, b``    axis' angle: ``ΔA_k = c·A_j`` (a coupled
              rad                           transmission, e.g. a wrist whose A5/A6
                                            drives pass through A4, with its coupling
                                            ratio off), ``ΔA_k = a·sin(h·A_j) +
                                            b·cos(h·A_j)``, h = 1, 2 (cables and hoses
                                            wound up by A_j, an eccentric bearing of
                                            axis j loading axis k)
thermal       :class:`ThermalTimeTerm`      warm-up: lengths × ``1 + s∞(1 − e^{−t/τ})``
thermal       :class:`ThermalTempTerm`      lengths × ``1 + κ_amb·(T − T_ref)``
base          :class:`BaseTerm`             the measurement frame is off the robot's
              ``tx, ty, rx, ry``            base: ``p' = R(rx, ry)·p + t`` (a z shift
                                            and a z turn are ``d1``/``θ1``)
============= ============================= ==============================================

Gravity loads come from :mod:`kinematics.dynamics` on the nominal geometry: the drive
torques ``τ`` (``∂V/∂A``) and the moments perpendicular to each joint axis ``M⊥``. With
an unknown payload the scan uses the links alone (``m = 0``) and the refit estimates
``m`` (a point mass at the description's payload centre, else at the TCP).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .effect_inputs import EffectData, Kinematics

__all__ = [
    "AXIS_NAMES", "FAMILIES", "KAPPA_STEEL_PER_K", "EffectTerm",
    "ComplianceTerm", "GearTerm", "BacklashTerm", "ThermalTimeTerm", "ThermalTempTerm", "BaseTerm", "CouplingTerm",
    "COUPLING_HARMONICS", "candidate_terms", "visible_axes", "DEFAULT_HARMONICS", "MIN_LEVER_RATIO",
]

AXIS_NAMES = tuple(f"A{i}" for i in range(1, 7))
KAPPA_STEEL_PER_K = 11.5e-6
FAMILIES = ("compliance", "gear", "backlash", "thermal", "base", "coupling")
#: Harmonics of the coupling candidates (0: linear in the driving axis' angle).
COUPLING_HARMONICS = (0, 1, 2)
#: Gear harmonics tested by default (cycles per axis revolution). A strain-wave gear's
#: transmission error has components once per output revolution (eccentricity), at low
#: orders from the flexspline's and circular spline's pitch errors, and once and twice per
#: wave-generator revolution (ratio and 2 × ratio per output revolution); an angle
#: encoder's interpolation error repeats with its pole or line count. 1–120 holds the first
#: three and one per wave-generator turn of gears up to 120:1; ``--harmonics`` goes further.
DEFAULT_HARMONICS = range(1, 121)


# --------------------------------------------------------------------------- terms


class EffectTerm:
    """One candidate effect.

    Subclasses set ``effect`` (family), ``param_names``, ``units`` and implement the
    parts of the model they change — :meth:`joint_offsets` (added to the commanded
    axes), :meth:`length_scale` (``s − 1`` of the arm), :meth:`displacement` (TCP motion,
    arm frame), :meth:`frame_motion` (the measurement frame) — and :meth:`columns`.
    ``group`` names a set of mutually exclusive candidates (one of them at most is
    selected), ``None`` for a term that stands alone.
    """

    effect: str = ""
    axis: int | None = None
    harmonic: int | None = None
    driver: str | None = None
    param_names: tuple = ()
    units: tuple = ()
    in_measurement_frame = False   # columns already in the measurement frame (BaseTerm)

    @property
    def n_params(self) -> int:
        return len(self.param_names)

    @property
    def label(self) -> str:  # pragma: no cover - overridden
        return self.effect

    @property
    def group(self):
        return None

    def available(self, data: EffectData) -> bool:
        return True

    def start(self) -> np.ndarray:
        """Parameters of "no effect" (the scan's linearisation point)."""
        return np.zeros(self.n_params)

    def joint_offsets(self, p: np.ndarray, data: EffectData) -> np.ndarray | None:
        return None

    def length_scale(self, p: np.ndarray, data: EffectData) -> np.ndarray | None:
        return None

    def displacement(self, p: np.ndarray, data: EffectData, kin: Kinematics) -> np.ndarray | None:
        return None

    def frame_motion(self, p: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
        """(rotation vector, translation mm) of the measurement frame, or None."""
        return None

    def columns(self, p: np.ndarray, data: EffectData, kin: Kinematics) -> np.ndarray:
        raise NotImplementedError

    def key(self) -> dict:
        return {"effect": self.effect, "axis": None if self.axis is None else AXIS_NAMES[self.axis],
                "harmonic": self.harmonic, "driver": self.driver}


def _axis_columns(kin: Kinematics, k: int) -> np.ndarray:
    return kin.jac.axes[:, :, k]


@dataclass(frozen=True)
class ComplianceTerm(EffectTerm):
    """Joints yielding to the gravity load they carry.

    * axial, each axis ``k`` in ``axes`` (0-based): the drive and its gear twist under
      the torque they hold, ``ΔA_k = −c_k·(τ_k + m·τ¹_k)``;
    * tilt, each joint ``k`` in ``tilt_axes``: the joint's bearing tilts under the
      gravity moment perpendicular to its axis, ``δφ = c⊥_k·(M⊥_k + m·M⊥¹_k)``, and
      everything beyond it turns about the joint's origin ``o_k``:
      ``δp = δφ × (p − o_k)``. For A1 this is the robot's foot and its mounting
      yielding to the overturning moment; for the other joints the bearing's tilt
      stiffness and the bending of the link next to it.

    ``estimate_payload`` adds the payload mass ``m`` (kg) as the last parameter, shared
    by all of them (the data's loads then hold the links alone; ``τ¹``, ``M⊥¹`` are the
    loads of 1 kg at the payload centre). The scan fits ``c`` at ``m = 0``; ``m``
    enters at the refit, where its column ``Σ c·∂p/∂(load)·(load of 1 kg)`` no longer
    vanishes.
    """

    axes: tuple = (1,)
    tilt_axes: tuple = ()
    estimate_payload: bool = False
    effect = "compliance"

    @property
    def axis(self):  # the first (dominant) joint
        return (self.axes + self.tilt_axes)[0]

    @property
    def param_names(self):
        return (tuple(f"c_{AXIS_NAMES[k]}" for k in self.axes) + tuple(f"c_tilt_{AXIS_NAMES[k]}" for k in self.tilt_axes)
                + (("payload_kg",) if self.estimate_payload else ()))

    @property
    def units(self):
        return ("rad/Nm",) * (len(self.axes) + len(self.tilt_axes)) + (("kg",) if self.estimate_payload else ())

    @property
    def label(self) -> str:
        return "compliance " + "+".join([AXIS_NAMES[k] for k in self.axes] + [f"{AXIS_NAMES[k]} tilt" for k in self.tilt_axes])

    @property
    def group(self):
        if len(self.axes) + len(self.tilt_axes) != 1:
            return None
        return ("compliance", self.axes, self.tilt_axes)

    def available(self, data):
        if self.axes and data.tau_nm is None or self.tilt_axes and data.tilt_nm is None:
            return False
        return not self.estimate_payload or data.tau_unit_nm is not None

    def _mass(self, p):
        return p[-1] if self.estimate_payload else 0.0

    def _torque(self, p, data):
        tau = data.tau_nm[:, list(self.axes)]
        if self.estimate_payload:
            tau = tau + p[-1] * data.tau_unit_nm[:, list(self.axes)]
        return tau

    def _tilt(self, p, data, i):
        k = self.tilt_axes[i]
        m = data.tilt_nm[:, k]
        return m + p[-1] * data.tilt_unit_nm[:, k] if self.estimate_payload else m

    def _lever(self, kin, k):
        _, origins = kin.joint_frames()
        return kin.arm_mm - origins[:, k]

    def joint_offsets(self, p, data):
        if not self.axes:
            return None
        out = np.zeros_like(data.axes_rad)
        out[:, list(self.axes)] = -np.asarray(p[:len(self.axes)]) * self._torque(p, data)
        return out

    def displacement(self, p, data, kin):
        if not self.tilt_axes:
            return None
        na = len(self.axes)
        return sum(p[na + i] * np.cross(self._tilt(p, data, i), self._lever(kin, k))
                   for i, k in enumerate(self.tilt_axes))

    def columns(self, p, data, kin):
        na = len(self.axes)
        cols = []
        if self.axes:
            tau = self._torque(p, data)
            cols += [_axis_columns(kin, k) * (-tau[:, i])[:, None] for i, k in enumerate(self.axes)]
        levers = [self._lever(kin, k) for k in self.tilt_axes]
        cols += [np.cross(self._tilt(p, data, i), levers[i]) for i in range(len(self.tilt_axes))]
        if self.estimate_payload:
            dm = np.zeros_like(kin.arm_mm)
            for i, k in enumerate(self.axes):
                dm -= _axis_columns(kin, k) * (p[i] * data.tau_unit_nm[:, k])[:, None]
            for i, k in enumerate(self.tilt_axes):
                dm += p[na + i] * np.cross(data.tilt_unit_nm[:, k], levers[i])
            cols.append(dm)
        return np.stack(cols, axis=-1)


@dataclass(frozen=True)
class GearTerm(EffectTerm):
    """``ΔA_k = a·sin(h·A_k) + b·cos(h·A_k)`` (h cycles per axis revolution)."""

    axis: int = 0
    harmonic: int = 1
    effect = "gear"
    param_names = ("a", "b")
    units = ("rad", "rad")

    @property
    def label(self) -> str:
        return f"gear {AXIS_NAMES[self.axis]} h{self.harmonic}"

    def _basis(self, data):
        ang = self.harmonic * data.axes_rad[:, self.axis]
        return np.sin(ang), np.cos(ang)

    def joint_offsets(self, p, data):
        s, c = self._basis(data)
        out = np.zeros_like(data.axes_rad)
        out[:, self.axis] = p[0] * s + p[1] * c
        return out

    def columns(self, p, data, kin):
        s, c = self._basis(data)
        jk = _axis_columns(kin, self.axis)
        return np.stack([jk * s[:, None], jk * c[:, None]], axis=-1)


@dataclass(frozen=True)
class BacklashTerm(EffectTerm):
    """``ΔA_k = b·dir_k`` (half-play b; the direction of the axis' last motion)."""

    axis: int = 0
    effect = "backlash"
    param_names = ("b",)
    units = ("rad",)

    @property
    def label(self) -> str:
        return f"backlash {AXIS_NAMES[self.axis]}"

    def joint_offsets(self, p, data):
        out = np.zeros_like(data.axes_rad)
        out[:, self.axis] = p[0] * data.direction[:, self.axis]
        return out

    def columns(self, p, data, kin):
        return (_axis_columns(kin, self.axis) * data.direction[:, self.axis][:, None])[:, :, None]


@dataclass(frozen=True)
class CouplingTerm(EffectTerm):
    """Axis ``axis``'s angle error driven by axis ``source``'s angle (``source ≠ axis``).

    ``harmonic`` 0: ``ΔA_k = c·A_j`` (a coupling ratio); h ≥ 1: ``ΔA_k = a·sin(h·A_j) +
    b·cos(h·A_j)``. A constant part is the θ offset of axis k (the geometry's).
    """

    axis: int = 0
    source: int = 1
    harmonic: int = 0
    effect = "coupling"

    @property
    def param_names(self):
        return ("c",) if self.harmonic == 0 else ("a", "b")

    @property
    def units(self):
        return ("rad/rad",) if self.harmonic == 0 else ("rad", "rad")

    @property
    def label(self) -> str:
        src = AXIS_NAMES[self.source]
        return (f"coupling {AXIS_NAMES[self.axis]}~{src}" if self.harmonic == 0
                else f"coupling {AXIS_NAMES[self.axis]}~{src} h{self.harmonic}")

    def key(self):
        return {**super().key(), "source": AXIS_NAMES[self.source]}

    def _basis(self, data):
        q = data.axes_rad[:, self.source]
        if self.harmonic == 0:
            return (q,)
        return np.sin(self.harmonic * q), np.cos(self.harmonic * q)

    def joint_offsets(self, p, data):
        out = np.zeros_like(data.axes_rad)
        out[:, self.axis] = sum(pi * b for pi, b in zip(p, self._basis(data)))
        return out

    def columns(self, p, data, kin):
        jk = _axis_columns(kin, self.axis)
        return np.stack([jk * b[:, None] for b in self._basis(data)], axis=-1)


@dataclass(frozen=True)
class ThermalTimeTerm(EffectTerm):
    """Lengths scale by ``1 + s∞·(1 − exp(−t/τ))``; ``free_tau`` adds ``ln τ`` as a parameter."""

    tau_s: float = 2400.0
    free_tau: bool = False
    effect = "thermal"
    driver = "time"

    @property
    def param_names(self):
        return ("s_inf", "ln_tau") if self.free_tau else ("s_inf",)

    @property
    def units(self):
        return ("1", "ln s") if self.free_tau else ("1",)

    @property
    def label(self) -> str:
        return "thermal (time)" if self.free_tau else f"thermal time tau {self.tau_s / 60:.0f} min"

    @property
    def group(self):
        return ("thermal", "time")

    def key(self):
        return {**super().key(), "tau_s": float(self.tau_s)}

    def available(self, data):
        return data.time_s is not None

    def start(self):
        return np.array([0.0, math.log(self.tau_s)]) if self.free_tau else np.zeros(1)

    def _tau(self, p):
        return float(np.exp(p[1])) if self.free_tau else self.tau_s

    def length_scale(self, p, data):
        return p[0] * (1.0 - np.exp(-data.time_s / self._tau(p)))

    def columns(self, p, data, kin):
        tau = self._tau(p)
        e = np.exp(-data.time_s / tau)
        cols = [kin.flange_mm * (1.0 - e)[:, None]]
        if self.free_tau:
            cols.append(kin.flange_mm * (-p[0] * e * data.time_s / tau)[:, None])
        return np.stack(cols, axis=-1)


@dataclass(frozen=True)
class ThermalTempTerm(EffectTerm):
    """Lengths scale by ``1 + κ_amb·(T − T_ref)`` with the ``temp`` column T."""

    ref_c: float = 20.0
    effect = "thermal"
    driver = "temp"
    param_names = ("kappa_amb",)
    units = ("1/K",)

    @property
    def label(self) -> str:
        return "thermal (temp)"

    @property
    def group(self):
        return ("thermal", "temp")

    def available(self, data):
        return data.temp_c is not None

    def length_scale(self, p, data):
        return p[0] * (data.temp_c - self.ref_c)

    def columns(self, p, data, kin):
        return (kin.flange_mm * (data.temp_c - self.ref_c)[:, None])[:, :, None]


def _rotvec_matrix(w: np.ndarray) -> np.ndarray:
    th = float(np.linalg.norm(w))
    k = np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])
    if th < 1e-12:
        return np.eye(3) + k
    return np.eye(3) + math.sin(th) / th * k + (1 - math.cos(th)) / th ** 2 * (k @ k)


def _left_jacobian(w: np.ndarray) -> np.ndarray:
    th = float(np.linalg.norm(w))
    k = np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])
    if th < 1e-8:
        return np.eye(3) + 0.5 * k
    return np.eye(3) + (1 - math.cos(th)) / th ** 2 * k + (th - math.sin(th)) / th ** 3 * (k @ k)


@dataclass(frozen=True)
class BaseTerm(EffectTerm):
    """The points are measured in a frame slightly off the robot's base.

    ``p_measured = R(rx, ry)·p + (tx, ty, 0)``: a tilt of the base plane and a shift
    in it (a tracker-to-base transformation with an error, or a foot that is not where
    the base frame says). A shift along z and a turn about z are ``d1`` and ``θ1`` of
    the geometry and are not repeated here.
    """

    effect = "base"
    param_names = ("tx", "ty", "rx", "ry")
    units = ("mm", "mm", "rad", "rad")
    in_measurement_frame = True

    @property
    def label(self) -> str:
        return "base frame (tilt, shift)"

    @property
    def group(self):
        return ("base",)

    def frame_motion(self, p):
        return np.array([p[2], p[3], 0.0]), np.array([p[0], p[1], 0.0])

    def columns(self, p, data, kin):
        w, _ = self.frame_motion(p)
        q = (kin.arm_mm if kin.point_mm is None else kin.point_mm) @ kin.base_rot.T   # before the shift
        n = len(q)
        ex = np.broadcast_to([1.0, 0.0, 0.0], (n, 3))
        ey = np.broadcast_to([0.0, 1.0, 0.0], (n, 3))
        # ∂(R(w)·p)/∂w_j = (J_l(w)·e_j) × R(w)·p, J_l the left Jacobian of SO(3)
        jl = _left_jacobian(w)
        return np.stack([ex, ey, np.cross(jl[:, 0], q), np.cross(jl[:, 1], q)], axis=-1)


#: An axis whose rotation moves the TCP by less than this fraction of the most moving axis'
#: (RMS over the points) is not tested for errors of its angle: e.g. A6 with the TCP on its
#: axis, where a position measurement cannot see it (its parameters would be huge and meaningless).
MIN_LEVER_RATIO = 1e-2


def visible_axes(lever_mm) -> list[int]:
    """Axes whose RMS lever ``|∂TCP/∂A_k|`` (mm/rad, (6,)) is at least
    :data:`MIN_LEVER_RATIO` of the largest."""
    lever = np.asarray(lever_mm, dtype=float)
    return [k for k in range(len(lever)) if lever[k] >= MIN_LEVER_RATIO * lever.max()]


def candidate_terms(
    data: EffectData,
    *,
    effects=FAMILIES,
    harmonics=DEFAULT_HARMONICS,
    gear_axes=range(6),
    backlash_axes=range(6),
    compliance_axes=None,
    coupling_harmonics=COUPLING_HARMONICS,
    tau_grid_s=None,
    lever_mm=None,
) -> list[EffectTerm]:
    """Every candidate the data allow.

    With ``lever_mm`` (RMS ``|∂TCP/∂A_k|`` per axis) the angle errors (gear, backlash,
    axial compliance) of axes below :data:`MIN_LEVER_RATIO` of the largest are left out.

    Compliance per axis whose gravity torque varies (``compliance_axes`` default: the
    axes with ``std(τ_k) > 1e-6·max std``) and tilt per joint whose perpendicular moment
    varies (more than 1e-3 of the largest); all at the known payload, or the links alone
    when it is unknown (the refit estimates it); gear for each axis and harmonic; backlash per axis;
    coupling of each visible axis to every other axis' angle whose range is not nil, at
    ``coupling_harmonics``; thermal against
    time on a grid of τ (default 8 values log-spaced from 1/20 to 4 run lengths) when
    ``time`` is given and against ``temp`` when given; the base frame.
    """
    out: list[EffectTerm] = []
    effects = tuple(effects)
    seen = set(range(6)) if lever_mm is None else set(visible_axes(lever_mm))
    gear_axes = [k for k in gear_axes if k in seen]
    backlash_axes = [k for k in backlash_axes if k in seen]
    if "compliance" in effects and data.tau_nm is not None:
        if compliance_axes is None:
            sd = data.tau_nm.std(axis=0)
            compliance_axes = [k for k in range(6) if sd[k] > 1e-6 * max(sd.max(), 1e-300) and k in seen]
        out += [ComplianceTerm(axes=(int(k),)) for k in compliance_axes]
        if data.tilt_nm is not None:
            sd = np.linalg.norm(data.tilt_nm.std(axis=0), axis=-1)
            out += [ComplianceTerm(axes=(), tilt_axes=(k,)) for k in range(6) if sd[k] > 1e-3 * max(sd.max(), 1e-300)]
    if "gear" in effects:
        out += [GearTerm(axis=int(k), harmonic=int(h)) for k in gear_axes for h in harmonics]
    if "backlash" in effects:
        out += [BacklashTerm(axis=int(k)) for k in backlash_axes]
    if "coupling" in effects:
        moving = np.ptp(data.axes_rad, axis=0) > 1e-6
        out += [CouplingTerm(axis=int(k), source=j, harmonic=int(h)) for k in sorted(seen) for j in range(6)
                if j != k and moving[j] for h in coupling_harmonics]
    if "thermal" in effects:
        if data.time_s is not None:
            span = float(np.ptp(data.time_s))
            if span > 0:
                grid = tau_grid_s if tau_grid_s is not None else span * np.geomspace(1 / 20, 4, 8)
                out += [ThermalTimeTerm(tau_s=float(t)) for t in grid]
        if data.temp_c is not None and np.ptp(data.temp_c) > 0:
            out.append(ThermalTempTerm(ref_c=float(np.mean(data.temp_c))))
    if "base" in effects:
        out.append(BaseTerm())
    return out
