"""Which non-geometric effect explains a calibrated robot's residuals, and how large it is.

The residuals of a kinematic calibration (:func:`kinematics.calibration.calibrate`) are
what the D-H geometry cannot explain. Every candidate effect of :mod:`kinematics.effects`
is a small perturbation of the commanded axes (or of the robot's lengths), so near the
calibrated solution the TCP moves linearly in the effect's parameters:

============ =========================== ============================================
effect       parameters                  Jacobian columns (N, 3, k) at the geometry
============ =========================== ============================================
compliance   ``c_k`` rad/N·m per axis    ``J_k·(−τ_k)`` (``ΔA_k = −c_k·τ_k``)
gear         ``a, b`` rad                ``J_k·sin(h·A_k)``, ``J_k·cos(h·A_k)``
backlash     ``b_k`` rad                 ``J_k·dir_k`` (approach direction, run order)
thermal/time ``s∞ = κ·ΔT∞`` (1)          ``p_flange·(1 − exp(−t/τ))`` on a grid of τ
thermal/temp ``κ_amb`` 1/K               ``p_flange·(T − T_ref)``
============ =========================== ============================================

with ``J_k`` the position Jacobian w.r.t. axis k (:func:`kinematics.jacobian.tcp_jacobians`),
``τ`` the gravity torques of :func:`kinematics.dynamics.gravity_torques` and ``p_flange``
the flange origin (the thermal model of :class:`kinematics.effects.ThermalDrift` scales
the arm, not the tool).

Scan (:func:`scan_effects`)
---------------------------
One Gauss–Newton step from the calibrated solution, jointly in the identifiable geometry
parameters (D-H + tool, the set the calibration kept) and the candidate's parameters, is
a linear least-squares problem. The geometry columns are projected out once (QR); each
candidate is then a k-column regression on the projected residual, so the 180 gear
hypotheses (A1–A6 × 1–30 cycles/rev) cost little. This is also why compliance on a
joint whose gravity torque varies like a D-H parameter's column is hard to see: only the
part of ``J_k·τ_k`` orthogonal to the geometry columns carries information (a constant
torque is a θ offset, a torque varying like cos A2 much like a D-H length). On the
KR 500-3 in the seed's drilling box with 300 kg, 400 points and c = 0.5e-7 rad/N·m, the
signal energy in units of the noise variance falls by calibration from 815 655 to 790
(A2), 71 316 to 33 (A3) and 2 180 to 0.6 (A5): 2–3 % of the amplitude survives, and the
A5 torque varies by only ±40 N·m there. :attr:`CandidateScore.detectable_min` states the
smallest effect each candidate could reveal in the data at hand.

Criteria
--------
* ``delta_bic`` = ``n·ln(RSS₁/RSS₀) + k·ln n`` (n = 3N coordinates; noise variance
  estimated from the residual, k extra parameters).
* ``criterion`` = ``delta_bic + prior_penalty`` where ``prior_penalty = 2·ln(F·M_f)``:
  a prior that gives the null hypothesis and "some effect" equal odds, splits the
  effect's share evenly over the F effect families and, within a family, over its M_f
  hypotheses (180 for gear). It is the BIC of the posterior odds against ``none`` — a
  Bonferroni-like correction of the multiple testing that keeps the null case at ``none``.
* ``cv_gain`` = ``1 − RMS_cv(geometry + effect) / RMS_cv(geometry)``: k-fold over points
  (the geometry refitted in every fold, the held-out fold predicted).

:func:`identify` names the winner: the lowest criterion among the candidates with
``criterion < −margin`` (default 10, "very strong" evidence on the BIC scale) and
``cv_gain > min_gain``; ``none`` otherwise.

Refit (:func:`fit_effect`)
--------------------------
The winner is refitted jointly with the geometry by nonlinear least squares on the
exact model (effect offsets added to the commanded axes, thermal scale on the flange
position); thermal-time frees its time constant. For compliance, further axes join by
forward selection while each passes the same criterion. :class:`EffectModel` predicts
positions for new points (needs their torques, approach directions, time/temperature).

Magnitudes reported (:meth:`EffectModel.estimate`): compliance ``c`` per axis (rad/N·m);
gear amplitude ``√(a²+b²)`` and phase ``atan2(b, a)`` of ``amp·sin(h·A + φ)``; backlash
half-play ``b`` (rad); thermal: ``s∞ = κ·ΔT∞``, ``τ``, the scale change over the run
``κ·ΔT(t_end)`` and ``ΔT∞`` for κ of steel (11.5e-6 /K); thermal against temperature
``κ_amb`` per K of the ``temp`` column.

No kriging and no KRL here.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field, replace

import numpy as np

from .effects import approach_directions
from .jacobian import TcpJacobians, tcp_jacobians
from .robot import DH_PARAMETER_NAMES, DHTable, RobotModel

__all__ = [
    "AXIS_NAMES", "KAPPA_STEEL_PER_K", "EffectData", "effect_data", "EffectTerm", "ComplianceTerm", "GearTerm",
    "BacklashTerm", "ThermalTimeTerm", "ThermalTempTerm", "candidate_terms", "geometry_parameter_names",
    "geometry_columns", "CandidateScore", "EffectScan", "scan_effects", "identify", "EffectModel", "fit_effect",
    "geometry_model", "extend_compliance", "equivalent_joint_errors", "equivalent_scale",
]

AXIS_NAMES = tuple(f"A{i}" for i in range(1, 7))
KAPPA_STEEL_PER_K = 11.5e-6
FAMILIES = ("compliance", "gear", "backlash", "thermal")


# --------------------------------------------------------------------------- per-point inputs


@dataclass(frozen=True)
class EffectData:
    """Per-point inputs of the effect models, rows in visiting order.

    ``tau_nm`` is None when the robot has no inertials (compliance then not testable).
    """

    axes_rad: np.ndarray            # (N, 6) commanded axis values
    direction: np.ndarray           # (N, 6) approach direction, ±1
    tau_nm: np.ndarray | None       # (N, 6) gravity torques ∂V/∂A
    time_s: np.ndarray | None = None
    temp_c: np.ndarray | None = None
    payload_kg: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.axes_rad)


def effect_data(
    robot: RobotModel,
    axes_rad: np.ndarray,
    *,
    payload_kg=None,
    time_s: np.ndarray | None = None,
    temp_c: np.ndarray | None = None,
    start_rad: np.ndarray | None = None,
) -> EffectData:
    """The :class:`EffectData` of N points given in visiting order.

    Gravity torques come from the nominal geometry and the description's inertials with
    ``payload_kg`` (scalar or per point; None = the description's payload) — what
    :class:`kinematics.effects.Compliance` uses. Directions from the visiting order.
    """
    axes = np.atleast_2d(np.asarray(axes_rad, dtype=float))
    tau = None
    if robot.inertials:
        from .dynamics import gravity_torques

        tau = gravity_torques(robot, axes, payload_kg=payload_kg)
    pl = None if payload_kg is None else np.broadcast_to(np.asarray(payload_kg, float), (len(axes),)).copy()
    return EffectData(
        axes_rad=axes, direction=approach_directions(axes, start_rad), tau_nm=tau,
        time_s=None if time_s is None else np.asarray(time_s, dtype=float),
        temp_c=None if temp_c is None else np.asarray(temp_c, dtype=float), payload_kg=pl,
    )


# --------------------------------------------------------------------------- effect terms


def _flange_position(jac: TcpJacobians, tool_offset_mm: np.ndarray) -> np.ndarray:
    return jac.position - jac.rotation @ np.asarray(tool_offset_mm, dtype=float)


class EffectTerm:
    """One candidate effect: joint offsets and/or a length scale, linear near p = 0.

    Subclasses define ``effect`` (family name), ``param_names``, ``units``, ``axis``,
    ``harmonic``, ``driver``, :meth:`joint_offsets`, :meth:`length_scale` and
    :meth:`columns` (∂TCP/∂p, (N, 3, k)).
    """

    effect: str = ""
    axis: int | None = None
    harmonic: int | None = None
    driver: str | None = None
    param_names: tuple = ()
    units: tuple = ()

    @property
    def n_params(self) -> int:
        return len(self.param_names)

    @property
    def label(self) -> str:  # pragma: no cover - overridden
        return self.effect

    def available(self, data: EffectData) -> bool:
        return True

    def joint_offsets(self, p: np.ndarray, data: EffectData) -> np.ndarray | None:
        return None

    def length_scale(self, p: np.ndarray, data: EffectData) -> np.ndarray | None:
        """``s − 1`` (N,) of the arm's lengths, or None."""
        return None

    def columns(self, p: np.ndarray, data: EffectData, jac: TcpJacobians, flange_mm: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def key(self) -> dict:
        return {"effect": self.effect, "axis": None if self.axis is None else AXIS_NAMES[self.axis],
                "harmonic": self.harmonic, "driver": self.driver}


@dataclass(frozen=True)
class ComplianceTerm(EffectTerm):
    """``ΔA_k = −c_k·τ_k`` for each axis in ``axes`` (0-based)."""

    axes: tuple = (1,)
    effect = "compliance"

    @property
    def axis(self):  # the first (dominant) axis
        return self.axes[0]

    @property
    def param_names(self):
        return tuple(f"c_{AXIS_NAMES[k]}" for k in self.axes)

    @property
    def units(self):
        return ("rad/Nm",) * len(self.axes)

    @property
    def label(self) -> str:
        return "compliance " + "+".join(AXIS_NAMES[k] for k in self.axes)

    def available(self, data):
        return data.tau_nm is not None

    def joint_offsets(self, p, data):
        out = np.zeros_like(data.axes_rad)
        for c, k in zip(p, self.axes):
            out[:, k] = -c * data.tau_nm[:, k]
        return out

    def columns(self, p, data, jac, flange_mm):
        return np.stack([jac.axes[:, :, k] * (-data.tau_nm[:, k])[:, None] for k in self.axes], axis=-1)


@dataclass(frozen=True)
class GearTerm(EffectTerm):
    """``ΔA_k = a·sin(h·A_k) + b·cos(h·A_k)``."""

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

    def columns(self, p, data, jac, flange_mm):
        s, c = self._basis(data)
        jk = jac.axes[:, :, self.axis]
        return np.stack([jk * s[:, None], jk * c[:, None]], axis=-1)


@dataclass(frozen=True)
class BacklashTerm(EffectTerm):
    """``ΔA_k = b·dir_k`` (half-play b)."""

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

    def columns(self, p, data, jac, flange_mm):
        return (jac.axes[:, :, self.axis] * data.direction[:, self.axis][:, None])[:, :, None]


@dataclass(frozen=True)
class ThermalTimeTerm(EffectTerm):
    """Lengths scale by ``1 + s∞·(1 − exp(−t/τ))``; ``free_tau`` adds ``ln τ`` as a parameter.

    ``tau_s`` is the time constant (the start value when free).
    """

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

    def key(self):
        return {**super().key(), "tau_s": float(self.tau_s)}

    def available(self, data):
        return data.time_s is not None

    def _tau(self, p):
        return float(np.exp(p[1])) if self.free_tau else self.tau_s

    def length_scale(self, p, data):
        return p[0] * (1.0 - np.exp(-data.time_s / self._tau(p)))

    def columns(self, p, data, jac, flange_mm):
        tau = self._tau(p)
        e = np.exp(-data.time_s / tau)
        cols = [flange_mm * (1.0 - e)[:, None]]
        if self.free_tau:
            cols.append(flange_mm * (-p[0] * e * data.time_s / tau)[:, None])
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

    def available(self, data):
        return data.temp_c is not None

    def length_scale(self, p, data):
        return p[0] * (data.temp_c - self.ref_c)

    def columns(self, p, data, jac, flange_mm):
        return (flange_mm * (data.temp_c - self.ref_c)[:, None])[:, :, None]


def candidate_terms(
    data: EffectData,
    *,
    effects=FAMILIES,
    harmonics=range(1, 31),
    gear_axes=range(6),
    backlash_axes=range(6),
    compliance_axes=None,
    tau_grid_s=None,
) -> list[EffectTerm]:
    """Every candidate the data allow.

    Compliance per axis whose gravity torque varies (``compliance_axes`` default: the
    axes with ``std(τ_k) > 1e-6·max std``); gear for each axis and harmonic; backlash per
    axis; thermal against time on a grid of τ (default 8 values log-spaced from 1/20 to 4
    run lengths) when ``time`` is given and against ``temp`` when given.
    """
    out: list[EffectTerm] = []
    effects = tuple(effects)
    if "compliance" in effects and data.tau_nm is not None:
        if compliance_axes is None:
            sd = data.tau_nm.std(axis=0)
            compliance_axes = [k for k in range(6) if sd[k] > 1e-6 * max(sd.max(), 1e-300)]
        out += [ComplianceTerm(axes=(int(k),)) for k in compliance_axes]
    if "gear" in effects:
        out += [GearTerm(axis=int(k), harmonic=int(h)) for k in gear_axes for h in harmonics]
    if "backlash" in effects:
        out += [BacklashTerm(axis=int(k)) for k in backlash_axes]
    if "thermal" in effects:
        if data.time_s is not None:
            span = float(np.ptp(data.time_s))
            if span > 0:
                grid = tau_grid_s if tau_grid_s is not None else span * np.geomspace(1 / 20, 4, 8)
                out += [ThermalTimeTerm(tau_s=float(t)) for t in grid]
        if data.temp_c is not None and np.ptp(data.temp_c) > 0:
            out.append(ThermalTempTerm(ref_c=float(np.mean(data.temp_c))))
    return out


# --------------------------------------------------------------------------- geometry


_PARAM_RE = re.compile(r"(theta|d|a|alpha|beta)(\d+)")
_TOOL_NAMES = ("tool_x", "tool_y", "tool_z")


def geometry_parameter_names(calibration) -> list[str]:
    """Names of the parameters a :class:`~kinematics.calibration.CalibrationResult` fitted
    (base parameters are not supported here: the points must be in the robot base frame)."""
    names = [p.name for p in calibration.parameters if p.fixed is None]
    bad = [n for n in names if n.startswith("base_")]
    if bad:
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


def _apply_geometry(table: DHTable, tool: np.ndarray, names, delta) -> tuple[DHTable, np.ndarray]:
    arr = table.as_array().copy()
    tool = np.array(tool, dtype=float)
    for n, v in zip(names, delta):
        if n in _TOOL_NAMES:
            tool[_TOOL_NAMES.index(n)] += v
        else:
            arr[_dh_index(n)] += v
    return DHTable.from_array(arr), tool


# --------------------------------------------------------------------------- scan


@dataclass(frozen=True)
class CandidateScore:
    """A candidate's linear fit on the calibrated residual.

    ``params``/``std`` in the term's units; ``rss_mm2`` residual sum of squares;
    ``delta_bic``, ``prior_penalty``, ``criterion`` (see the module docstring);
    ``cv_rms_mm``/``cv_gain`` k-fold; ``rms_gain`` the in-sample RMS reduction
    (relative); ``detectable_min`` the effect size (amplitude for gear) whose expected
    criterion reaches ``−margin`` — smaller effects cannot be told from noise here.
    """

    term: EffectTerm
    params: np.ndarray
    std: np.ndarray
    rss_mm2: float
    delta_bic: float
    prior_penalty: float
    criterion: float
    cv_rms_mm: float
    cv_gain: float
    rms_gain: float
    detectable_min: float

    def to_json(self) -> dict:
        d = dict(self.term.key())
        d.update(label=self.term.label, n_params=self.term.n_params,
                 params={n: float(v) for n, v in zip(self.term.param_names, self.params)},
                 std={n: float(v) for n, v in zip(self.term.param_names, self.std)},
                 units=dict(zip(self.term.param_names, self.term.units)),
                 delta_bic=float(self.delta_bic), prior_penalty=float(self.prior_penalty),
                 criterion=float(self.criterion), cv_rms_mm=float(self.cv_rms_mm), cv_gain=float(self.cv_gain),
                 rms_gain=float(self.rms_gain), detectable_min=float(self.detectable_min))
        if isinstance(self.term, GearTerm):
            d["amplitude_rad"] = float(np.hypot(*self.params))
        return d


@dataclass(frozen=True)
class EffectScan:
    """Result of :func:`scan_effects`: candidates best first and the null model's numbers."""

    scores: tuple
    n_obs: int
    n_geometry: int
    rss0_mm2: float
    sigma_mm: float
    cv_rms0_mm: float
    margin: float
    min_gain: float
    folds: int

    def best(self, effect: str | None = None):
        for s in self.scores:
            if effect is None or s.term.effect == effect:
                return s
        return None

    def of(self, pred) -> list:
        return [s for s in self.scores if pred(s.term)]


def _fold_ids(n_pts: int, k: int, seed: int = 0) -> np.ndarray:
    perm = np.random.default_rng(seed).permutation(n_pts)
    ids = np.empty(n_pts, dtype=int)
    ids[perm] = np.arange(n_pts) % k
    return ids


def _orth(G: np.ndarray):
    """Orthonormal basis of the column space of G (columns scaled first), rank-revealing."""
    if G.shape[1] == 0:
        return np.zeros((G.shape[0], 0)), np.zeros((0, 0)), np.ones(0)
    norms = np.linalg.norm(G, axis=0)
    norms[norms == 0] = 1.0
    q, r = np.linalg.qr(G / norms)
    return q, r, norms


def scan_effects(
    robot: RobotModel,
    calibration,
    xyz_mm: np.ndarray,
    data: EffectData,
    terms: list[EffectTerm],
    *,
    folds: int = 5,
    margin: float = 10.0,
    min_gain: float = 0.0,
    seed: int = 0,
) -> EffectScan:
    """Fit every candidate jointly with the calibrated geometry (one linear step) and score it.

    Parameters
    ----------
    robot : RobotModel
    calibration : CalibrationResult
        Geometry the residuals are taken against (its fitted parameter set is the
        geometry part of every candidate's regression).
    xyz_mm : (N, 3) measured TCP positions, robot base frame, mm.
    data : EffectData of the same points.
    terms : candidates (:func:`candidate_terms`).
    folds : k of the k-fold cross-validation over points.
    margin, min_gain : decision thresholds stored for :func:`identify`.

    Returns
    -------
    EffectScan
        Candidates sorted by criterion (best first).
    """
    xyz = np.asarray(xyz_mm, dtype=float)
    n_pts = len(xyz)
    names = geometry_parameter_names(calibration)
    jac = tcp_jacobians(robot, data.axes_rad, table=calibration.table, tool_offset_mm=calibration.tool_offset_mm)
    flange = _flange_position(jac, calibration.tool_offset_mm)
    r = (xyz - jac.position).reshape(-1)
    G = geometry_columns(jac, names).reshape(3 * n_pts, -1)
    n_obs = 3 * n_pts
    terms = [t for t in terms if t.available(data)]
    blocks, slices, start = [], [], 0
    for t in terms:
        e = t.columns(np.zeros(t.n_params), data, jac, flange).reshape(n_obs, -1)
        blocks.append(e)
        slices.append(slice(start, start + e.shape[1]))
        start += e.shape[1]
    E = np.concatenate(blocks, axis=1) if blocks else np.zeros((n_obs, 0))
    enorm = np.linalg.norm(E, axis=0)
    enorm[enorm == 0] = 1.0
    En = E / enorm

    q, _, _ = _orth(G)
    rp = r - q @ (q.T @ r)
    Ep = En - q @ (q.T @ En)
    rss0 = float(rp @ rp)
    dof0 = max(n_obs - G.shape[1], 1)
    sigma = math.sqrt(rss0 / dof0)
    Etr = Ep.T @ rp

    # k-fold: per fold, the geometry refitted on the training points
    fid = np.repeat(_fold_ids(n_pts, folds, seed), 3)
    fold_data = []
    cv_rss0 = 0.0
    for f in range(folds):
        tr, te = fid != f, fid == f
        qt, rt, gn = _orth(G[tr])
        a = (G[te] / gn) @ np.linalg.pinv(rt) if G.shape[1] else np.zeros((int(te.sum()), 0))
        beta0 = qt.T @ r[tr]
        r_te0 = r[te] - a @ beta0
        qe = qt.T @ En[tr]
        ept = En[tr] - qt @ qe
        rpt = r[tr] - qt @ beta0
        dte = En[te] - a @ qe
        fold_data.append((ept, ept.T @ rpt, dte, r_te0))
        cv_rss0 += float(r_te0 @ r_te0)
    cv_rms0 = math.sqrt(cv_rss0 / n_pts)

    fam_sizes = {f: sum(1 for t in terms if t.effect == f) for f in FAMILIES}
    n_fam = max(sum(1 for v in fam_sizes.values() if v), 1)
    scores = []
    for t, sl in zip(terms, slices):
        k = sl.stop - sl.start
        A = Ep[:, sl]
        gram = A.T @ A
        prior = 2.0 * math.log(n_fam * fam_sizes[t.effect])
        s_min = float(np.sqrt(max(np.linalg.eigvalsh(gram)[0], 0.0)))
        if s_min < 1e-9 * math.sqrt(n_obs):
            # the geometry (or nothing at all) already explains this column
            scores.append(CandidateScore(t, np.zeros(k), np.full(k, np.inf), rss0, k * math.log(n_obs), prior,
                                         k * math.log(n_obs) + prior, cv_rms0, 0.0, 0.0, math.inf))
            continue
        pn = np.linalg.solve(gram, Etr[sl])
        rss1 = max(rss0 - float(Etr[sl] @ pn), 1e-300)
        sig1 = rss1 / max(dof0 - k, 1)
        cov = sig1 * np.linalg.inv(gram)
        dbic = n_obs * math.log(rss1 / rss0) + k * math.log(n_obs)
        crit = dbic + prior
        cv_rss = 0.0
        for ept, etr_f, dte, r_te0 in fold_data:
            g = ept[:, sl].T @ ept[:, sl]
            try:
                pf = np.linalg.solve(g, etr_f[sl])
            except np.linalg.LinAlgError:
                pf = np.linalg.lstsq(g, etr_f[sl], rcond=None)[0]
            res = r_te0 - dte[:, sl] @ pf
            cv_rss += float(res @ res)
        cv_rms = math.sqrt(cv_rss / n_pts)
        # smallest effect whose expected criterion reaches −margin: E[Δχ²] ≈ λ + k
        lam = max(k * math.log(n_obs) + prior + margin - k, 0.0)
        detect = math.sqrt(lam) * sigma / s_min * (1.0 / enorm[sl].min() if k > 1 else 1.0 / enorm[sl][0])
        params = pn / enorm[sl]
        std = np.sqrt(np.clip(np.diag(cov), 0, None)) / enorm[sl]
        scores.append(CandidateScore(
            term=t, params=params, std=std, rss_mm2=rss1, delta_bic=dbic, prior_penalty=prior, criterion=crit,
            cv_rms_mm=cv_rms, cv_gain=1.0 - cv_rms / cv_rms0 if cv_rms0 > 0 else 0.0,
            rms_gain=1.0 - math.sqrt(rss1 / rss0) if rss0 > 0 else 0.0, detectable_min=detect,
        ))
    scores.sort(key=lambda s: s.criterion)
    return EffectScan(scores=tuple(scores), n_obs=n_obs, n_geometry=G.shape[1], rss0_mm2=rss0, sigma_mm=sigma,
                      cv_rms0_mm=cv_rms0, margin=margin, min_gain=min_gain, folds=folds)


def identify(scan: EffectScan) -> CandidateScore | None:
    """The winning candidate (lowest criterion among those passing both tests) or None."""
    ok = [s for s in scan.scores if s.criterion < -scan.margin and s.cv_gain > scan.min_gain]
    return ok[0] if ok else None


# --------------------------------------------------------------------------- joint refit


@dataclass(frozen=True)
class EffectModel:
    """Geometry + (at most one) effect, fitted jointly; predicts TCP positions.

    Attributes
    ----------
    table, tool_offset_mm : the geometry (refitted together with the effect).
    term : EffectTerm or None (None = geometry alone).
    params, std : effect parameters and standard errors in the term's units.
    residuals_mm : (N, 3) measured − predicted on the fitting points.
    sigma_mm : residual standard deviation per coordinate.
    notes : remarks of the fit.
    """

    table: DHTable
    tool_offset_mm: np.ndarray
    term: EffectTerm | None
    params: np.ndarray
    std: np.ndarray
    residuals_mm: np.ndarray
    sigma_mm: float
    success: bool = True
    run_end_s: float | None = None
    run_scale_change: float | None = None
    notes: tuple = field(default_factory=tuple)

    def predict(self, robot: RobotModel, data: EffectData) -> np.ndarray:
        """TCP positions (N, 3), mm, of the model at the points of ``data``."""
        if self.term is not None and not self.term.available(data):
            need = "time" if self.term.driver == "time" else ("temp" if self.term.driver == "temp" else "torques")
            raise ValueError(f"the {self.term.label} model needs the {need} of every point")
        return _model_positions(robot, self.table, self.tool_offset_mm, self.term, self.params, data)[0]

    def estimate(self) -> dict:
        """The effect's magnitudes in physical units (see the module docstring)."""
        t, p, s = self.term, self.params, self.std
        if t is None:
            return {}
        if isinstance(t, ComplianceTerm):
            return {"c_rad_per_nm": {AXIS_NAMES[k]: float(v) for k, v in zip(t.axes, p)},
                    "std_rad_per_nm": {AXIS_NAMES[k]: float(v) for k, v in zip(t.axes, s)}}
        if isinstance(t, GearTerm):
            amp = float(np.hypot(p[0], p[1]))
            g = np.array([p[0], p[1]]) / amp if amp > 0 else np.zeros(2)
            return {"amplitude_rad": amp, "amplitude_std_rad": float(np.hypot(g[0] * s[0], g[1] * s[1])),
                    "phase_deg": float(np.degrees(np.arctan2(p[1], p[0]))), "a_rad": float(p[0]),
                    "b_rad": float(p[1]), "harmonic": t.harmonic}
        if isinstance(t, BacklashTerm):
            return {"b_rad": float(p[0]), "b_std_rad": float(s[0])}
        if isinstance(t, ThermalTimeTerm):
            tau = float(np.exp(p[1])) if t.free_tau else t.tau_s
            out = {"driver": "time", "s_inf": float(p[0]), "s_inf_std": float(s[0]), "tau_s": tau,
                   "delta_t_inf_k": float(p[0] / KAPPA_STEEL_PER_K), "kappa_per_k": KAPPA_STEEL_PER_K}
        elif isinstance(t, ThermalTempTerm):
            out = {"driver": "temp", "kappa_amb_per_k": float(p[0]), "kappa_amb_std_per_k": float(s[0]),
                   "ref_c": t.ref_c, "kappa_per_k": KAPPA_STEEL_PER_K}
        else:
            return {n: float(v) for n, v in zip(t.param_names, p)}
        if self.run_scale_change is not None:
            out.update(run_end_s=self.run_end_s, scale_change=self.run_scale_change,
                       delta_t_run_k=self.run_scale_change / KAPPA_STEEL_PER_K)
        return out


def _model_positions(robot, table, tool, term, p, data, want_jac=False):
    axes = data.axes_rad
    off = None if term is None else term.joint_offsets(p, data)
    ax = axes if off is None else axes + off
    jac = tcp_jacobians(robot, ax, table=table, tool_offset_mm=tool)
    flange = _flange_position(jac, tool)
    ds = None if term is None else term.length_scale(p, data)
    pos = jac.position if ds is None else jac.position + flange * ds[:, None]
    return pos, jac, flange


def geometry_model(robot: RobotModel, calibration, xyz_mm: np.ndarray) -> EffectModel:
    """The calibrated geometry alone as an :class:`EffectModel` (``term`` None)."""
    res = -np.asarray(calibration.residuals_mm)
    return EffectModel(table=calibration.table, tool_offset_mm=np.asarray(calibration.tool_offset_mm, float),
                       term=None, params=np.zeros(0), std=np.zeros(0), residuals_mm=res,
                       sigma_mm=float(calibration.sigma_mm))


def fit_effect(
    robot: RobotModel,
    calibration,
    xyz_mm: np.ndarray,
    data: EffectData,
    term: EffectTerm,
    *,
    p0: np.ndarray | None = None,
    max_nfev: int = 50,
) -> EffectModel:
    """Refit ``term`` jointly with the calibration's geometry parameters (nonlinear LS).

    A :class:`ThermalTimeTerm` is refitted with a free time constant (bounded to
    1/50–20 run lengths).
    """
    from scipy.optimize import least_squares   # here: scipy.optimize costs 0.2 s at every start-up

    xyz = np.asarray(xyz_mm, dtype=float)
    names = geometry_parameter_names(calibration)
    table0, tool0 = calibration.table, np.asarray(calibration.tool_offset_mm, dtype=float)
    ng = len(names)
    if isinstance(term, ThermalTimeTerm) and not term.free_tau:
        term = replace(term, free_tau=True)
        p_start = np.array([0.0 if p0 is None else float(p0[0]), math.log(term.tau_s)])
    else:
        p_start = np.zeros(term.n_params) if p0 is None else np.asarray(p0, dtype=float).copy()
    ne = term.n_params
    cache = {}

    def evaluate(x):
        key = x.tobytes()
        if key not in cache:
            cache.clear()
            tab, tool = _apply_geometry(table0, tool0, names, x[:ng])
            pos, jac, flange = _model_positions(robot, tab, tool, term, x[ng:], data)
            J = np.concatenate([geometry_columns(jac, names), term.columns(x[ng:], data, jac, flange)], axis=-1)
            cache[key] = ((pos - xyz).reshape(-1), J.reshape(3 * len(xyz), -1))
        return cache[key]

    x0 = np.concatenate([np.zeros(ng), p_start])
    _, J0 = evaluate(x0)
    cn = np.linalg.norm(J0, axis=0)
    lo = np.full(ng + ne, -np.inf)
    hi = np.full(ng + ne, np.inf)
    if isinstance(term, ThermalTimeTerm):
        span = float(np.ptp(data.time_s)) or 1.0
        lo[-1], hi[-1] = math.log(span / 50), math.log(span * 20)
        x0[-1] = min(max(x0[-1], lo[-1] + 1e-9), hi[-1] - 1e-9)
        # the τ column vanishes with s∞ = 0: give it a scale of its own
        cn[-1] = max(cn[-1], 1e-3 * cn[ng])
    cn[cn == 0] = 1.0
    sol = least_squares(lambda x: evaluate(x)[0], x0, jac=lambda x: evaluate(x)[1], x_scale=1.0 / cn,
                        bounds=(lo, hi), method="trf", xtol=1e-12, ftol=1e-12, gtol=1e-12, max_nfev=max_nfev)
    x = sol.x
    f, J = evaluate(x)
    dof = max(len(f) - len(x), 1)
    sig = math.sqrt(float(f @ f) / dof)
    Js = J / cn
    cov = sig ** 2 * np.linalg.pinv(Js.T @ Js) / np.outer(cn, cn)
    std = np.sqrt(np.clip(np.diag(cov), 0, None))
    tab, tool = _apply_geometry(table0, tool0, names, x[:ng])
    notes = []
    if isinstance(term, ThermalTimeTerm) and (x[-1] <= lo[-1] + 1e-6 or x[-1] >= hi[-1] - 1e-6):
        notes.append(f"time constant at its bound ({np.exp(x[-1]):.0f} s): only the drift over the run is determined")
    run_end = change = None
    ds = term.length_scale(x[ng:], data)
    if ds is not None:
        # drift of the arm's scale over the run: first to last point (the temperature
        # column is noisy: its ends are averaged over 5 % of the points, at least 3)
        order = np.argsort(data.time_s) if data.time_s is not None else np.arange(len(ds))
        m = 1 if isinstance(term, ThermalTimeTerm) else max(3, len(ds) // 20)
        change = float(ds[order[-m:]].mean() - ds[order[:m]].mean())
        run_end = float(np.ptp(data.time_s)) if data.time_s is not None else None
    return EffectModel(table=tab, tool_offset_mm=tool, term=term, params=x[ng:].copy(), std=std[ng:].copy(),
                       residuals_mm=-f.reshape(-1, 3), sigma_mm=sig, success=bool(sol.success),
                       run_end_s=run_end, run_scale_change=change, notes=tuple(notes))


def extend_compliance(
    robot: RobotModel,
    calibration,
    xyz_mm: np.ndarray,
    data: EffectData,
    first: ComplianceTerm,
    *,
    axes=None,
    margin: float = 10.0,
) -> tuple[ComplianceTerm, list[dict]]:
    """Forward selection of further compliance axes after the best single one.

    An axis joins while ``n·ln(RSS_new/RSS) + ln n + 2·ln(M)`` (M = axes still
    candidates) is below ``−margin``, with every step a linear fit jointly with the
    geometry. Returns the term and one record per step tried.
    """
    xyz = np.asarray(xyz_mm, dtype=float)
    names = geometry_parameter_names(calibration)
    jac = tcp_jacobians(robot, data.axes_rad, table=calibration.table, tool_offset_mm=calibration.tool_offset_mm)
    n_obs = 3 * len(xyz)
    r = (xyz - jac.position).reshape(-1)
    G = geometry_columns(jac, names).reshape(n_obs, -1)
    if axes is None:
        sd = data.tau_nm.std(axis=0)
        axes = [k for k in range(6) if sd[k] > 1e-6 * max(sd.max(), 1e-300)]
    cols = {k: ComplianceTerm(axes=(k,)).columns(np.zeros(1), data, jac, None).reshape(n_obs) for k in axes}
    chosen = list(first.axes)
    steps = []

    def rss(sel):
        A = np.column_stack([G] + [cols[k] for k in sel])
        q, _, _ = _orth(A)
        e = r - q @ (q.T @ r)
        return float(e @ e)

    cur = rss(chosen)
    while True:
        rest = [k for k in axes if k not in chosen]
        if not rest:
            break
        trial = {k: rss(chosen + [k]) for k in rest}
        k_best = min(trial, key=trial.get)
        crit = n_obs * math.log(max(trial[k_best], 1e-300) / cur) + math.log(n_obs) + 2 * math.log(len(rest))
        steps.append({"axis": AXIS_NAMES[k_best], "criterion": crit, "accepted": crit < -margin})
        if crit >= -margin:
            break
        chosen.append(k_best)
        cur = trial[k_best]
    return ComplianceTerm(axes=tuple(chosen)), steps


def equivalent_joint_errors(jac: TcpJacobians, residual_mm: np.ndarray) -> np.ndarray:
    """Least-squares axis error of each axis alone that explains each point's residual,
    ``J_kᵀ r / |J_k|²`` (N, 6), rad (0 where an axis does not move the TCP)."""
    r = np.asarray(residual_mm, dtype=float)
    num = np.einsum("nik,ni->nk", jac.axes, r)
    den = np.einsum("nik,nik->nk", jac.axes, jac.axes)
    return np.where(den > 1e-12, num / np.where(den > 1e-12, den, 1.0), 0.0)


def equivalent_scale(jac: TcpJacobians, tool_offset_mm: np.ndarray, residual_mm: np.ndarray) -> np.ndarray:
    """Length-scale change of the arm that explains each point's residual, (N,), dimensionless."""
    f = _flange_position(jac, tool_offset_mm)
    return np.einsum("ni,ni->n", f, np.asarray(residual_mm, float)) / np.einsum("ni,ni->n", f, f)
