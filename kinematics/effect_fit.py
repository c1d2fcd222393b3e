"""Which non-geometric effects explain a calibrated robot's residuals, and how large they are.

The residuals of a kinematic calibration (:func:`kinematics.calibration.calibrate`) are
what the D-H geometry cannot explain. The candidate effects
(:mod:`kinematics.effect_terms`: compliance of the drives and of the joints' bearings
under gravity with a known or estimated payload, cyclic errors of each axis at any
harmonic, backlash, couplings between axes, thermal drift, an error of the measurement frame) are small
perturbations of the geometry. :mod:`kinematics.effect_select` scores them on the
linearised problem and selects a set stepwise; this module refits the geometry and the
selected effects jointly on the exact model and predicts with them.

Model (:func:`model_positions`)
-------------------------------
For commanded axes ``A``: ``A' = A + Σ ΔA(p)`` (compliance, gear, backlash); the TCP of
the calibrated table at ``A'`` with the tool; the arm scaled about the base by
``1 + Σ s(p)`` (thermal, the tool is not scaled); joint tilts move the TCP by
``Σ δφ × (p − o_k)``; a base-frame error finally maps it into the measurement frame,
``R(rx, ry)·p + t``. All effects enter to first order in their size and are exact in
the configuration.

Refit (:func:`fit_effects`)
---------------------------
Nonlinear least squares (trust region, analytic Jacobian) on the geometry parameters
the calibration kept and every effect parameter. Single-axis compliance terms are merged
into one term sharing the payload mass when it is estimated (bounded to 0 … the arm's
mass); a thermal time constant is freed (bounded to 1/50 … 20 run lengths).

Magnitudes reported (:meth:`EffectModel.family_estimate`): compliance ``c`` per axis
and ``c⊥`` per tilting joint (rad/N·m) and the payload (kg) when estimated; gear
amplitude ``√(a²+b²)`` and phase ``atan2(b, a)`` of ``amp·sin(h·A + φ)`` per axis and
harmonic, and the RMS of each axis' whole cyclic error; backlash half-play ``b`` (rad);
coupling ratio ``c`` (rad/rad) or amplitude and phase per term;
thermal ``s∞ = κ·ΔT∞``, ``τ``, the scale change over the run ``κ·ΔT(t_end)`` and
``ΔT∞`` for κ of steel (11.5e-6 /K), or ``κ_amb`` per K of the ``temp`` column; base
shift (mm) and tilt (rad).

No kriging and no KRL here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from .effect_geometry import apply_geometry, geometry_columns, geometry_parameter_names
from .effect_select import (
    _one_blas_thread, CandidateScore, EffectScan, EffectSelection, SelectionStep, identify, scan_effects, select_effects,
)
from .effect_inputs import EffectData, Kinematics, effect_data
from .effect_terms import (
    AXIS_NAMES, COUPLING_HARMONICS, DEFAULT_HARMONICS, FAMILIES, KAPPA_STEEL_PER_K, BacklashTerm, BaseTerm,
    ComplianceTerm, CouplingTerm, EffectTerm, GearTerm, ThermalTempTerm, ThermalTimeTerm, _rotvec_matrix,
    candidate_terms, visible_axes,
)
from .jacobian import TcpJacobians, tcp_jacobians
from .robot import DHTable, RobotModel

__all__ = [
    "AXIS_NAMES", "FAMILIES", "KAPPA_STEEL_PER_K", "DEFAULT_HARMONICS", "EffectData", "effect_data", "EffectTerm",
    "ComplianceTerm", "GearTerm", "BacklashTerm", "ThermalTimeTerm", "ThermalTempTerm", "BaseTerm", "CouplingTerm",
    "COUPLING_HARMONICS", "candidate_terms", "visible_axes", "geometry_parameter_names", "geometry_columns", "CandidateScore", "EffectScan",
    "scan_effects", "identify", "SelectionStep", "EffectSelection", "select_effects", "EffectModel",
    "fit_effects", "fit_effect", "refit_subset", "merge_terms", "geometry_model", "model_positions", "equivalent_joint_errors",
    "equivalent_scale",
]


# --------------------------------------------------------------------------- the model


def model_positions(robot: RobotModel, table: DHTable, tool_mm, terms, params, data: EffectData,
                    *, geometry_names=None):
    """TCP positions (N, 3) of the geometry with ``terms`` (parameters ``params``), measurement frame.

    With ``geometry_names`` also the Jacobian (N, 3, p) — geometry columns first (in
    that order), then each term's — and the :class:`Kinematics` of the evaluation.
    """
    tool = np.asarray(tool_mm, dtype=float)
    axes = data.axes_rad
    off = [t.joint_offsets(p, data) for t, p in zip(terms, params)]
    off = [o for o in off if o is not None]
    ax = axes + sum(off) if off else axes
    jac = tcp_jacobians(robot, ax, table=table, tool_offset_mm=tool)
    flange = jac.position - jac.rotation @ tool
    ds = [s for s in (t.length_scale(p, data) for t, p in zip(terms, params)) if s is not None]
    arm = jac.position + flange * sum(ds)[:, None] if ds else jac.position
    kin = Kinematics(robot=robot, table=table, axes_rad=ax, jac=jac, flange_mm=flange, arm_mm=arm)
    disp = [v for v in (t.displacement(p, data, kin) for t, p in zip(terms, params)) if v is not None]
    if disp:
        arm = arm + sum(disp)
    kin.point_mm = arm
    rot, shift = np.eye(3), np.zeros(3)
    for t, p in zip(terms, params):
        fm = t.frame_motion(p)
        if fm is not None:
            rot, shift = _rotvec_matrix(fm[0]), fm[1]
    kin.base_rot = rot
    pos = arm @ rot.T + shift
    if geometry_names is None:
        return pos
    cols = [np.einsum("ij,njk->nik", rot, geometry_columns(jac, geometry_names))]
    for t, p in zip(terms, params):
        c = t.columns(p, data, kin)
        cols.append(c if t.in_measurement_frame else np.einsum("ij,njk->nik", rot, c))
    return pos, np.concatenate(cols, axis=-1), kin


def _label_of(terms) -> str:
    return "geometry" if not terms else ", ".join(t.label for t in terms)


@dataclass(frozen=True)
class EffectModel:
    """Geometry + effects, fitted jointly; predicts TCP positions.

    Attributes
    ----------
    table, tool_offset_mm : the geometry (refitted together with the effects).
    terms : tuple of EffectTerm (empty = geometry alone).
    params, std : per term, parameters and standard errors in the term's units.
    residuals_mm : (N, 3) measured − predicted on the fitting points.
    sigma_mm : residual standard deviation per coordinate.
    notes : remarks of the fit.
    """

    table: DHTable
    tool_offset_mm: np.ndarray
    terms: tuple
    params: tuple
    std: tuple
    residuals_mm: np.ndarray
    sigma_mm: float
    success: bool = True
    run_end_s: float | None = None
    run_scale_change: float | None = None
    notes: tuple = field(default_factory=tuple)

    @property
    def term(self) -> EffectTerm | None:
        """The first (strongest) term, or None for the geometry alone."""
        return self.terms[0] if self.terms else None

    @property
    def label(self) -> str:
        return _label_of(self.terms)

    def families(self) -> list[str]:
        """Effect families in the model, in the order they first appear."""
        out = []
        for t in self.terms:
            if t.effect not in out:
                out.append(t.effect)
        return out

    def without(self, families) -> "EffectModel":
        """The same fitted parameters with the terms of ``families`` left out (no refit)."""
        keep = [i for i, t in enumerate(self.terms) if t.effect not in set(families)]
        return replace(self, terms=tuple(self.terms[i] for i in keep), params=tuple(self.params[i] for i in keep),
                       std=tuple(self.std[i] for i in keep))

    def predict(self, robot: RobotModel, data: EffectData) -> np.ndarray:
        """TCP positions (N, 3), mm, of the model at the points of ``data``."""
        for t in self.terms:
            if not t.available(data):
                need = {"time": "time", "temp": "temp"}.get(t.driver, "torques")
                raise ValueError(f"the {t.label} model needs the {need} of every point")
        return model_positions(robot, self.table, self.tool_offset_mm, self.terms, self.params, data)

    # -- magnitudes --------------------------------------------------------------------
    def estimate(self) -> dict:
        """Magnitudes of the first term's family (see :meth:`family_estimate`)."""
        return self.family_estimate(self.term.effect) if self.terms else {}

    def family_estimate(self, family: str, primary: EffectTerm | None = None) -> dict:
        """The magnitudes of one effect family in physical units (module docstring).

        ``primary``: the term whose size the top-level keys give (gear: ``amplitude_rad``,
        ``harmonic``…; backlash: ``b_rad``); default the family's first term.
        """
        items = [(t, p, s) for t, p, s in zip(self.terms, self.params, self.std) if t.effect == family]
        if not items:
            return {}
        if primary is not None:
            items.sort(key=lambda it: it[0] != primary)
        fn = {"compliance": _compliance_estimate, "gear": _gear_estimate, "backlash": _backlash_estimate,
              "base": _base_estimate, "coupling": _coupling_estimate}.get(family)
        if fn is not None:
            return fn(items)
        t, p, s = items[0]
        out = _thermal_estimate(t, p, s)
        if self.run_scale_change is not None:
            out.update(run_end_s=self.run_end_s, scale_change=self.run_scale_change,
                       delta_t_run_k=self.run_scale_change / KAPPA_STEEL_PER_K)
        return out


def _compliance_estimate(items) -> dict:
    out = {"c_rad_per_nm": {}, "std_rad_per_nm": {}}
    for t, p, s in items:
        for i, k in enumerate(t.axes):
            out["c_rad_per_nm"][AXIS_NAMES[k]] = float(p[i])
            out["std_rad_per_nm"][AXIS_NAMES[k]] = float(s[i])
        na = len(t.axes)
        for i, k in enumerate(t.tilt_axes):
            out.setdefault("tilt_c_rad_per_nm", {})[AXIS_NAMES[k]] = float(p[na + i])
            out.setdefault("tilt_std_rad_per_nm", {})[AXIS_NAMES[k]] = float(s[na + i])
        if t.estimate_payload:
            out["payload_kg"], out["payload_std_kg"] = float(p[-1]), float(s[-1])
    if not out["c_rad_per_nm"]:
        del out["c_rad_per_nm"], out["std_rad_per_nm"]
    return out


def _amplitude(p, s):
    amp = float(np.hypot(p[0], p[1]))
    g = np.array([p[0], p[1]]) / amp if amp > 0 else np.zeros(2)
    return amp, float(np.hypot(g[0] * s[0], g[1] * s[1]))


def _gear_estimate(items) -> dict:
    t0, p0, s0 = items[0]
    amp, amp_std = _amplitude(p0, s0)
    out = {"amplitude_rad": amp, "amplitude_std_rad": amp_std,
           "phase_deg": float(np.degrees(np.arctan2(p0[1], p0[0]))), "a_rad": float(p0[0]), "b_rad": float(p0[1]),
           "harmonic": t0.harmonic, "axis": AXIS_NAMES[t0.axis]}
    if len(items) > 1:
        axes = {}
        for t, p, s in sorted(items, key=lambda it: (it[0].axis, it[0].harmonic)):
            a, sd = _amplitude(p, s)
            e = axes.setdefault(AXIS_NAMES[t.axis], {"harmonics": [], "amplitude_rad": [], "amplitude_std_rad": [],
                                                     "phase_deg": []})
            e["harmonics"].append(t.harmonic)
            e["amplitude_rad"].append(a)
            e["amplitude_std_rad"].append(sd)
            e["phase_deg"].append(float(np.degrees(np.arctan2(p[1], p[0]))))
        for e in axes.values():
            # RMS over a revolution of the axis' whole cyclic error (harmonics are orthogonal)
            e["rms_rad"] = float(np.sqrt(0.5 * np.sum(np.square(e["amplitude_rad"]))))
        out["axes"] = axes
        out["n_terms"] = len(items)
    return out


def _backlash_estimate(items) -> dict:
    t0, p0, s0 = items[0]
    out = {"b_rad": float(p0[0]), "b_std_rad": float(s0[0])}
    if len(items) > 1:
        out["by_axis"] = {AXIS_NAMES[t.axis]: {"b_rad": float(p[0]), "b_std_rad": float(s[0])} for t, p, s in items}
    return out


def _coupling_estimate(items) -> dict:
    """Per term: the coupling ratio (rad/rad) or the amplitude and phase of the harmonic."""
    terms = []
    for t, p, s in items:
        e = {"axis": AXIS_NAMES[t.axis], "source": AXIS_NAMES[t.source], "harmonic": t.harmonic}
        if t.harmonic == 0:
            e.update(ratio=float(p[0]), ratio_std=float(s[0]))
        else:
            amp, amp_std = _amplitude(p, s)
            e.update(amplitude_rad=amp, amplitude_std_rad=amp_std, phase_deg=float(np.degrees(np.arctan2(p[1], p[0]))))
        terms.append(e)
    return {**terms[0], "terms": terms} if len(terms) > 1 else terms[0]


def _base_estimate(items) -> dict:
    _, p, s = items[0]
    return {"shift_mm": [float(p[0]), float(p[1])], "shift_std_mm": [float(s[0]), float(s[1])],
            "tilt_rad": [float(p[2]), float(p[3])], "tilt_std_rad": [float(s[2]), float(s[3])]}


def _thermal_estimate(t, p, s) -> dict:
    if isinstance(t, ThermalTimeTerm):
        tau = float(np.exp(p[1])) if t.free_tau else t.tau_s
        return {"driver": "time", "s_inf": float(p[0]), "s_inf_std": float(s[0]), "tau_s": tau,
                "delta_t_inf_k": float(p[0] / KAPPA_STEEL_PER_K), "kappa_per_k": KAPPA_STEEL_PER_K}
    if isinstance(t, ThermalTempTerm):
        return {"driver": "temp", "kappa_amb_per_k": float(p[0]), "kappa_amb_std_per_k": float(s[0]),
                "ref_c": t.ref_c, "kappa_per_k": KAPPA_STEEL_PER_K}
    return {n: float(v) for n, v in zip(t.param_names, p)}


# --------------------------------------------------------------------------- refit


def merge_terms(terms, params, *, estimate_payload: bool = False) -> tuple[list, list]:
    """Terms ready for the joint refit: single-axis compliance terms become one
    :class:`ComplianceTerm` (axes and tilting joints in selection order; with
    ``estimate_payload`` the payload mass joins, starting at 0 kg); a thermal time term
    gets a free time constant. The other terms pass through."""
    out_t, out_p = [], []
    comp = [(t, np.asarray(p, float)) for t, p in zip(terms, params) if isinstance(t, ComplianceTerm)]
    first_comp = next((i for i, t in enumerate(terms) if isinstance(t, ComplianceTerm)), None)
    for i, (t, p) in enumerate(zip(terms, params)):
        p = np.asarray(p, dtype=float)
        if isinstance(t, ComplianceTerm):
            if i != first_comp:
                continue
            axes = tuple(k for c, _ in comp for k in c.axes)
            tilt = tuple(k for c, _ in comp for k in c.tilt_axes)
            c_ax = [v for c, q in comp for v in q[:len(c.axes)]]
            c_tilt = [v for c, q in comp for v in q[len(c.axes):len(c.axes) + len(c.tilt_axes)]]
            t = ComplianceTerm(axes=axes, tilt_axes=tilt, estimate_payload=estimate_payload)
            p = np.array(c_ax + c_tilt + ([0.0] if estimate_payload else []))
        elif isinstance(t, ThermalTimeTerm) and not t.free_tau:
            t = replace(t, free_tau=True)
            p = np.array([p[0] if p.size else 0.0, math.log(t.tau_s)])
        out_t.append(t)
        out_p.append(p)
    return out_t, out_p


def fit_effects(
    robot: RobotModel,
    calibration,
    xyz_mm: np.ndarray,
    data: EffectData,
    terms,
    *,
    p0=None,
    max_nfev: int = 50,
) -> EffectModel:
    """Refit ``terms`` jointly with the calibration's geometry parameters (nonlinear LS).

    ``terms`` as they come out of :func:`merge_terms` (or any list of distinct terms);
    ``p0`` their starting parameters (default each term's :meth:`start`).
    """
    with _one_blas_thread():
        return _fit_effects(robot, calibration, xyz_mm, data, terms, p0, max_nfev)


def _fit_effects(robot, calibration, xyz_mm, data, terms, p0, max_nfev) -> EffectModel:
    from scipy.optimize import least_squares   # here: scipy.optimize costs 0.2 s at every start-up

    xyz = np.asarray(xyz_mm, dtype=float)
    names = geometry_parameter_names(calibration)
    table0, tool0 = calibration.table, np.asarray(calibration.tool_offset_mm, dtype=float)
    terms = list(terms)
    p0 = [t.start() for t in terms] if p0 is None else [np.asarray(p, dtype=float).copy() for p in p0]
    sizes = [t.n_params for t in terms]
    ng = len(names)
    cuts = np.cumsum([ng] + sizes)

    def split(x):
        return [x[cuts[i]:cuts[i + 1]] for i in range(len(terms))]

    cache = {}

    def evaluate(x):
        key = x.tobytes()
        if key not in cache:
            cache.clear()
            tab, tool = apply_geometry(table0, tool0, names, x[:ng])
            pos, J, _ = model_positions(robot, tab, tool, terms, split(x), data, geometry_names=names)
            cache[key] = ((pos - xyz).reshape(-1), J.reshape(3 * len(xyz), -1))
        return cache[key]

    x0 = np.concatenate([np.zeros(ng)] + p0)
    lo = np.full(len(x0), -np.inf)
    hi = np.full(len(x0), np.inf)
    for t, c in zip(terms, cuts[:-1]):
        if isinstance(t, ThermalTimeTerm) and t.free_tau:
            span = float(np.ptp(data.time_s)) or 1.0
            lo[c + 1], hi[c + 1] = math.log(span / 50), math.log(span * 20)
        if isinstance(t, ComplianceTerm) and t.estimate_payload:
            lo[c + t.n_params - 1], hi[c + t.n_params - 1] = 0.0, max(robot.total_link_mass, 1.0)
    fin = np.isfinite(lo) & np.isfinite(hi)
    pad = 1e-9 * (hi[fin] - lo[fin])
    x0[fin] = np.clip(x0[fin], lo[fin] + pad, hi[fin] - pad)
    _, J0 = evaluate(x0)
    cn = np.linalg.norm(J0, axis=0)
    # columns that vanish at the start (a time constant or a payload with its effect at 0)
    small = cn < 1e-6 * cn.max()
    cn[small] = cn.max() * 1e-3
    sol = least_squares(lambda x: evaluate(x)[0], x0, jac=lambda x: evaluate(x)[1], x_scale=1.0 / cn,
                        bounds=(lo, hi), method="trf", xtol=1e-10, ftol=1e-10, gtol=1e-10, max_nfev=max_nfev)
    x = sol.x
    f, J = evaluate(x)
    dof = max(len(f) - len(x), 1)
    sig = math.sqrt(float(f @ f) / dof)
    cn = np.linalg.norm(J, axis=0)
    cn[cn == 0] = 1.0
    Js = J / cn
    cov = sig ** 2 * np.linalg.pinv(Js.T @ Js) / np.outer(cn, cn)
    std = np.sqrt(np.clip(np.diag(cov), 0, None))
    tab, tool = apply_geometry(table0, tool0, names, x[:ng])
    params, stds = split(x), split(std)
    notes = []
    run_end = change = None
    for t, p, c in zip(terms, params, cuts[:-1]):
        if isinstance(t, ThermalTimeTerm) and t.free_tau and (p[1] <= lo[c + 1] + 1e-6 or p[1] >= hi[c + 1] - 1e-6):
            notes.append(f"time constant at its bound ({np.exp(p[1]):.0f} s): only the drift over the run is determined")
        if isinstance(t, ComplianceTerm) and t.estimate_payload:
            m, hi_m = p[-1], hi[c + t.n_params - 1]
            if m <= 1e-6 or m >= hi_m - 1e-6:
                notes.append(f"estimated payload at its bound ({m:.2f} kg): the data do not determine it")
        ds = t.length_scale(p, data)
        if ds is not None:
            # drift of the arm's scale over the run: first to last point (the temperature
            # column is noisy: its ends are averaged over 5 % of the points, at least 3)
            order = np.argsort(data.time_s) if data.time_s is not None else np.arange(len(ds))
            m = 1 if isinstance(t, ThermalTimeTerm) else max(3, len(ds) // 20)
            change = float(ds[order[-m:]].mean() - ds[order[:m]].mean())
            run_end = float(np.ptp(data.time_s)) if data.time_s is not None else None
    return EffectModel(table=tab, tool_offset_mm=tool, terms=tuple(terms), params=tuple(p.copy() for p in params),
                       std=tuple(s.copy() for s in stds), residuals_mm=-f.reshape(-1, 3), sigma_mm=sig,
                       success=bool(sol.success), run_end_s=run_end, run_scale_change=change, notes=tuple(notes))


def refit_subset(robot: RobotModel, calibration, xyz_mm: np.ndarray, data: EffectData, model: EffectModel,
                 families, *, max_steps: int = 10) -> EffectModel:
    """``model`` with only the terms of ``families``, refitted by Gauss–Newton steps.

    The steps start from the full model's geometry and parameters. The model is linear in
    most parameters, and one step would be the refit; an estimated payload multiplies the
    compliances (``c·(τ + m·τ¹)``), and when the terms left out took part of what a
    compliance explained, the first step overshoots (Series C, a fifth of the points: the
    compliance's held-out gain read −0.0002 mm after one step, +0.0046 mm refitted). So
    the steps go on while they lower the residual (halved when one does not, the payload
    kept within 0 … the arm's mass, as in :func:`fit_effects`), at most ``max_steps``.
    """
    with _one_blas_thread():
        keep = [i for i, t in enumerate(model.terms) if t.effect in set(families)]
        terms = [model.terms[i] for i in keep]
        names = geometry_parameter_names(calibration)
        xyz = np.asarray(xyz_mm, dtype=float)
        cuts = np.cumsum([len(names)] + [t.n_params for t in terms])
        m_hi = max(robot.total_link_mass, 1.0)

        # the payload's index in the parameter vector, per estimating compliance term
        pay = [int(cuts[i + 1]) - 1 for i, t in enumerate(terms) if isinstance(t, ComplianceTerm) and t.estimate_payload]

        def step(A, r, x):
            """Gauss–Newton step and the RSS it predicts; a payload the step would take out of
            0 … m_hi stays at its bound."""
            free = np.ones(A.shape[1], dtype=bool)
            for _ in range(2):
                cn = np.linalg.norm(A[:, free], axis=0)
                cn[cn == 0] = 1.0
                q, rr = np.linalg.qr(A[:, free] / cn)
                dx = np.zeros(A.shape[1])
                dx[free] = np.linalg.lstsq(rr, q.T @ r, rcond=None)[0] / cn
                out = [j for j in pay if free[j] and not 0.0 <= x[j] + dx[j] <= m_hi]
                if not out:
                    break
                free[out] = False
            for j in pay:
                dx[j] = np.clip(x[j] + dx[j], 0.0, m_hi) - x[j]
            lin = r - A @ dx
            return dx, float(lin @ lin)

        tab, tool = model.table, model.tool_offset_mm
        params = [np.asarray(model.params[i], dtype=float) for i in keep]
        pos, J, _ = model_positions(robot, tab, tool, terms, params, data, geometry_names=names)
        rss = float(np.sum((xyz - pos) ** 2))
        for it in range(max_steps):
            if it:
                _, J, _ = model_positions(robot, tab, tool, terms, params, data, geometry_names=names)
            x = np.concatenate([np.zeros(len(names))] + params)
            dx, predicted = step(J.reshape(xyz.size, -1), (xyz - pos).reshape(-1), x)
            for _half in range(6):
                tab1, tool1 = apply_geometry(tab, tool, names, dx[:len(names)])
                p1 = [p + dx[cuts[i]:cuts[i + 1]] for i, p in enumerate(params)]
                pos1 = model_positions(robot, tab1, tool1, terms, p1, data)
                rss1 = float(np.sum((xyz - pos1) ** 2))
                if rss1 <= rss:
                    break
                dx = 0.5 * dx
                predicted = math.inf
            else:
                break
            # the step did what the linear model promised (to 1e-6 of the RSS), or nothing more is gained
            done = abs(rss1 - predicted) <= 1e-6 * rss or rss - rss1 <= 1e-6 * rss
            tab, tool, params, pos, rss = tab1, tool1, p1, pos1, rss1
            if done:
                break
        res = xyz - pos
        A = J.reshape(xyz.size, -1)     # at the last step's start: the std to first order in that step
        cn = np.linalg.norm(A, axis=0)
        cn[cn == 0] = 1.0
        rr = np.linalg.qr(A / cn, mode="r")
        dof = max(xyz.size - A.shape[1], 1)
        sig = math.sqrt(rss / dof)
        std = sig * np.linalg.norm(np.linalg.pinv(rr), axis=1) / cn
        stds = [std[cuts[i]:cuts[i + 1]] for i in range(len(terms))]
    return replace(model, table=tab, tool_offset_mm=tool, terms=tuple(terms), params=tuple(params),
                   std=tuple(stds), residuals_mm=res, sigma_mm=sig, notes=())


def fit_effect(robot, calibration, xyz_mm, data, term, *, p0=None, max_nfev: int = 50) -> EffectModel:
    """:func:`fit_effects` for one term (a thermal time term gets a free time constant)."""
    ts, ps = merge_terms([term], [term.start() if p0 is None else p0])
    return fit_effects(robot, calibration, xyz_mm, data, ts, p0=ps, max_nfev=max_nfev)


def geometry_model(robot: RobotModel, calibration, xyz_mm: np.ndarray) -> EffectModel:
    """The calibrated geometry alone as an :class:`EffectModel` (no terms)."""
    res = -np.asarray(calibration.residuals_mm)
    return EffectModel(table=calibration.table, tool_offset_mm=np.asarray(calibration.tool_offset_mm, float),
                       terms=(), params=(), std=(), residuals_mm=res, sigma_mm=float(calibration.sigma_mm))


# --------------------------------------------------------------------------- views of a residual


def equivalent_joint_errors(jac: TcpJacobians, residual_mm: np.ndarray) -> np.ndarray:
    """Least-squares axis error of each axis alone that explains each point's residual,
    ``J_kᵀ r / |J_k|²`` (N, 6), rad (0 where an axis does not move the TCP)."""
    r = np.asarray(residual_mm, dtype=float)
    num = np.einsum("nik,ni->nk", jac.axes, r)
    den = np.einsum("nik,nik->nk", jac.axes, jac.axes)
    return np.where(den > 1e-12, num / np.where(den > 1e-12, den, 1.0), 0.0)


def equivalent_scale(jac: TcpJacobians, tool_offset_mm: np.ndarray, residual_mm: np.ndarray) -> np.ndarray:
    """Length-scale change of the arm that explains each point's residual, (N,), dimensionless."""
    f = jac.position - jac.rotation @ np.asarray(tool_offset_mm, dtype=float)
    return np.einsum("ni,ni->n", f, np.asarray(residual_mm, float)) / np.einsum("ni,ni->n", f, f)
