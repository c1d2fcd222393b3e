"""Which effects the calibrated residual supports: the linear scan and stepwise selection.

Near the calibrated geometry every candidate (:mod:`kinematics.effect_terms`) moves
the TCP linearly in its parameters, so one Gauss–Newton step jointly in the
identifiable geometry parameters (D-H + tool, the set the calibration kept) and any set
of candidates is a linear least-squares problem. The geometry columns are projected out
once (QR); a candidate is then a k-column regression on the projected residual, and
adding one to a chosen set is a rank-k update.

This is also why an effect whose columns resemble a D-H parameter's is hard to see:
only the part of its columns orthogonal to the geometry carries information (a constant
gravity torque is a θ offset, a torque varying like cos A2 much like a D-H length). On
the KR 500-3 in the seed's drilling box with 300 kg, 400 points and c = 0.5e-7 rad/N·m,
the signal energy in units of the noise variance falls by calibration from 815 655 to
790 (A2), 71 316 to 33 (A3) and 2 180 to 0.6 (A5). :attr:`CandidateScore.detectable_min`
states the smallest effect each candidate could reveal in the data at hand.

Criteria
--------
* ``delta_bic = n·ln(RSS₁/RSS₀) + k·ln n`` (n = 3N coordinates, noise variance
  estimated from the residual, k extra parameters).
* ``criterion = delta_bic + 2·ln(F·M_f)``: a prior that gives "no further effect" and
  "one more" equal odds and splits the latter evenly over the F families and, within a
  family, over its M_f hypotheses still open (240 for gear at the first step). It is the
  BIC of the posterior odds — a Bonferroni-like correction of the multiple testing that
  keeps a noise-only residual at ``none``.
* ``cv_gain = 1 − RMS_loo(with) / RMS_loo(without)``: exact leave-one-point-out
  prediction errors of the linear model (the three coordinates of a point leave
  together; PRESS through the 3×3 blocks of the hat matrix, no refits), geometry
  included.

:func:`scan_effects` scores every candidate alone on top of the geometry (the table of
the report). :func:`select_effects` adds candidates one at a time, the lowest criterion
first, while it is below ``−margin`` (default 10, "very strong" on the BIC scale) and
the leave-one-out gain is above ``min_gain``; candidates in one ``group`` exclude each
other (one compliance per axis, one thermal time constant, one base frame). A family
stays selected only when, as a whole and on top of all the other selected terms, it
shortens the points' leave-one-out residuals by more than :data:`FAMILY_LOO_SIGMAS`
standard errors of the paired mean (weakest family out first, then the others judged
again): terms join one at a time, and a family of them can end up holding only what the
others explain.

No kriging and no KRL here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .effect_geometry import calibrated_kinematics, geometry_columns, geometry_parameter_names
from .effect_loo import _hat_blocks, _loo_sq, _orth, _orthonormal, _press, configuration_groups
from .effect_inputs import EffectData
from .effect_terms import FAMILIES, EffectTerm, GearTerm
from .robot import RobotModel

__all__ = [
    "CandidateScore", "EffectScan", "scan_effects",
    "identify", "SelectionStep", "EffectSelection", "select_effects",
]

@dataclass
class _Design:
    """The calibrated residual and every candidate's normalised columns, geometry projected out.

    ``EpT`` (C, n_obs) holds the columns as rows (a candidate's columns contiguous);
    ``groups`` maps a column count k to (candidate indices, their column indices (M, k),
    their Gram matrices (M, k, k)).
    """

    n_pts: int
    n_obs: int
    n_geometry: int
    q: np.ndarray          # orthonormal geometry basis (n_obs, g)
    r: np.ndarray          # residual, measured − model (n_obs,)
    rp: np.ndarray         # residual with the geometry projected out
    terms: list
    slices: list
    enorm: np.ndarray      # column norms of the raw candidate columns
    EpT: np.ndarray        # projected normalised columns, one row each (C, n_obs)
    blocks: np.ndarray     # hat blocks of the geometry (N, 3, 3)
    geometry: np.ndarray   # raw geometry columns (n_obs, g)
    groups: dict
    family: np.ndarray     # family index of every candidate (into FAMILIES)
    group_id: np.ndarray   # exclusion group of every candidate (−1: none)


#: A family stays in the selection only when, on top of all the other selected terms, it
#: shortens the training points' leave-one-out residuals by more than this many standard
#: errors of the paired mean: the standard its held-out gain is judged by
#: (:data:`postproc.study.diagnose_effects.GAIN_SIGMAS`).
FAMILY_LOO_SIGMAS = 2.0
#: Candidates evaluated together (bounds the working arrays to ~50 MB).
_CHUNK_BYTES = 50e6


def _design(robot, calibration, xyz_mm, data, terms) -> _Design:
    xyz = np.asarray(xyz_mm, dtype=float)
    n_pts = len(xyz)
    names = geometry_parameter_names(calibration)
    kin = calibrated_kinematics(robot, calibration, data.axes_rad)
    n_obs = 3 * n_pts
    r = (xyz - kin.jac.position).reshape(-1)
    G = geometry_columns(kin.jac, names).reshape(n_obs, -1)
    q, _, _ = _orth(G)
    terms = [t for t in terms if t.available(data)]
    sizes = [t.n_params for t in terms]
    starts = np.concatenate([[0], np.cumsum(sizes)]).astype(int)
    slices = [slice(int(starts[i]), int(starts[i + 1])) for i in range(len(terms))]
    EpT = np.empty((int(starts[-1]), n_obs))
    enorm = np.ones(int(starts[-1]))
    step = max(1, int(_CHUNK_BYTES // (8 * n_obs * max(max(sizes, default=1), 1))))
    for c0 in range(0, len(terms), step):
        part = range(c0, min(c0 + step, len(terms)))
        e = np.concatenate([terms[i].columns(terms[i].start(), data, kin).reshape(n_obs, -1) for i in part], axis=1)
        nrm = np.linalg.norm(e, axis=0)
        nrm[nrm == 0] = 1.0
        e /= nrm
        e -= q @ (q.T @ e)
        rows = slice(slices[part[0]].start, slices[part[-1]].stop)
        EpT[rows] = e.T
        enorm[rows] = nrm
    groups = {}
    for k in sorted(set(sizes)):
        ix = np.array([i for i, n in enumerate(sizes) if n == k])
        cols = starts[ix][:, None] + np.arange(k)
        gram = np.concatenate([_gram(EpT[cols[c:c + step]]) for c in range(0, len(ix), step)])
        groups[k] = (ix, cols, gram)
    gid, keys = [], {}
    for t in terms:
        gid.append(-1 if t.group is None else keys.setdefault(t.group, len(keys)))
    return _Design(n_pts=n_pts, n_obs=n_obs, n_geometry=G.shape[1], q=q, r=r, rp=r - q @ (q.T @ r), terms=terms,
                   slices=slices, enorm=enorm, EpT=EpT, blocks=_hat_blocks(q), geometry=G, groups=groups,
                   family=np.array([FAMILIES.index(t.effect) for t in terms], dtype=int),
                   group_id=np.array(gid, dtype=int))


def _gram(X: np.ndarray) -> np.ndarray:
    return X @ X.transpose(0, 2, 1)


def _raw_columns(robot, calibration, data, terms) -> np.ndarray:
    """Unnormalised columns of ``terms`` at the calibrated geometry (n_obs, Σk)."""
    kin = calibrated_kinematics(robot, calibration, data.axes_rad)
    n_obs = 3 * len(data)
    return np.concatenate([t.columns(t.start(), data, kin).reshape(n_obs, -1) for t in terms], axis=1)


def _fits(d: _Design, X: np.ndarray, b: np.ndarray, gram: np.ndarray):
    """Batched regressions of the residual on each candidate's columns X (M, k, n_obs):
    (coefficients (M, k), RSS reduction (M,), smallest singular value (M,), usable (M,))."""
    s_min = np.sqrt(np.clip(np.linalg.eigvalsh(gram)[:, 0], 0.0, None))
    ok = s_min >= 1e-9 * math.sqrt(d.n_obs)
    coef = np.zeros(b.shape)
    if ok.any():
        coef[ok] = np.linalg.solve(gram[ok], b[ok][:, :, None])[:, :, 0]
    return coef, np.sum(b * coef, axis=1), s_min, ok


def _press_many(d: _Design, blocks: np.ndarray, rp: np.ndarray, X: np.ndarray, gram: np.ndarray) -> np.ndarray:
    """PRESS of the model with each candidate's columns X (M, k, n_obs, projected) added."""
    L = np.linalg.cholesky(gram)
    W = np.linalg.solve(L, X)                                    # orthonormal rows (M, k, n_obs)
    e = rp - np.einsum("mkn,mk->mn", W, W @ rp)
    Wp = W.reshape(len(W), W.shape[1], d.n_pts, 3)
    hb = blocks + np.einsum("mkni,mknj->mnij", Wp, Wp)
    return _loo_sq(hb, e.reshape(len(W), d.n_pts, 3))


# --------------------------------------------------------------------------- scan


@dataclass(frozen=True)
class CandidateScore:
    """A candidate's linear fit on the calibrated residual (alone, on top of the geometry).

    ``params``/``std`` in the term's units; ``rss_mm2`` residual sum of squares;
    ``delta_bic``, ``prior_penalty``, ``criterion`` (see the module docstring);
    ``cv_rms_mm``/``cv_gain`` leave-one-point-out; ``rms_gain`` the in-sample RMS
    reduction (relative); ``detectable_min`` the effect size (amplitude for gear) whose
    expected criterion reaches ``−margin`` — smaller effects cannot be told from noise here.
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
    folds: int | None = None   # None: leave-one-point-out

    def best(self, effect: str | None = None):
        for s in self.scores:
            if effect is None or s.term.effect == effect:
                return s
        return None

    def of(self, pred) -> list:
        return [s for s in self.scores if pred(s.term)]


def _family_sizes(terms) -> dict:
    return {f: sum(1 for t in terms if t.effect == f) for f in FAMILIES}


def _prior(fam_sizes: dict, effect: str) -> float:
    n_fam = max(sum(1 for v in fam_sizes.values() if v), 1)
    return 2.0 * math.log(n_fam * max(fam_sizes[effect], 1))


def scan_effects(robot: RobotModel, calibration, xyz_mm: np.ndarray, data: EffectData, terms: list[EffectTerm],
                 *, margin: float = 10.0, min_gain: float = 0.0) -> EffectScan:
    """Fit every candidate alone jointly with the calibrated geometry (one linear step) and score it.

    Parameters
    ----------
    robot : RobotModel
    calibration : CalibrationResult
        Geometry the residuals are taken against (its fitted parameter set is the
        geometry part of every candidate's regression).
    xyz_mm : (N, 3) measured TCP positions, robot base frame, mm.
    data : EffectData of the same points.
    terms : candidates (:func:`~kinematics.effect_terms.candidate_terms`).
    margin, min_gain : decision thresholds stored for :func:`identify`.

    Returns
    -------
    EffectScan
        Candidates sorted by criterion (best first).
    """
    with _one_blas_thread():
        d = _design(robot, calibration, xyz_mm, data, terms)
        return _scan(d, margin, min_gain)


def _scan(d: _Design, margin: float, min_gain: float) -> EffectScan:
    n_obs = d.n_obs
    rss0 = float(d.rp @ d.rp)
    dof0 = max(n_obs - d.n_geometry, 1)
    sigma = math.sqrt(rss0 / dof0)
    press0 = _press(d.rp, d.blocks)
    cv_rms0 = math.sqrt(press0 / d.n_pts)
    fam = _family_sizes(d.terms)
    b_all = d.EpT @ d.rp
    scores = [None] * len(d.terms)
    chunk = max(1, int(_CHUNK_BYTES // (8 * 9 * d.n_pts)))
    for k, (ix, cols, gram) in d.groups.items():
        coef, red, s_min, ok = _fits(d, None, b_all[cols], gram)
        press = np.full(len(ix), press0)
        for c in range(0, len(ix), chunk):
            sub = np.arange(c, min(c + chunk, len(ix)))
            sub = sub[ok[sub]]
            if len(sub):
                press[sub] = _press_many(d, d.blocks, d.rp, d.EpT[cols[sub]], gram[sub])
        for j, i in enumerate(ix):
            t = d.terms[i]
            sl = d.slices[i]
            prior = _prior(fam, t.effect)
            if not ok[j]:
                # the geometry (or nothing at all) already explains this column
                scores[i] = CandidateScore(t, np.zeros(k), np.full(k, np.inf), rss0, k * math.log(n_obs), prior,
                                           k * math.log(n_obs) + prior, cv_rms0, 0.0, 0.0, math.inf)
                continue
            rss1 = max(rss0 - float(red[j]), 1e-300)
            cov = rss1 / max(dof0 - k, 1) * np.linalg.inv(gram[j])
            dbic = n_obs * math.log(rss1 / rss0) + k * math.log(n_obs)
            cv_rms = math.sqrt(press[j] / d.n_pts)
            # smallest effect whose expected criterion reaches −margin: E[Δχ²] ≈ λ + k
            lam = max(k * math.log(n_obs) + prior + margin - k, 0.0)
            detect = math.sqrt(lam) * sigma / s_min[j] / d.enorm[sl].min()
            scores[i] = CandidateScore(
                term=t, params=coef[j] / d.enorm[sl], std=np.sqrt(np.clip(np.diag(cov), 0, None)) / d.enorm[sl],
                rss_mm2=rss1, delta_bic=dbic, prior_penalty=prior, criterion=dbic + prior, cv_rms_mm=cv_rms,
                cv_gain=1.0 - cv_rms / cv_rms0 if cv_rms0 > 0 else 0.0,
                rms_gain=1.0 - math.sqrt(rss1 / rss0) if rss0 > 0 else 0.0, detectable_min=detect,
            )
    scores.sort(key=lambda s: s.criterion)
    return EffectScan(scores=tuple(scores), n_obs=n_obs, n_geometry=d.n_geometry, rss0_mm2=rss0, sigma_mm=sigma,
                      cv_rms0_mm=cv_rms0, margin=margin, min_gain=min_gain)


def identify(scan: EffectScan) -> CandidateScore | None:
    """The best single candidate passing both tests (lowest criterion), or None."""
    ok = [s for s in scan.scores if s.criterion < -scan.margin and s.cv_gain > scan.min_gain]
    return ok[0] if ok else None


# --------------------------------------------------------------------------- stepwise selection


@dataclass(frozen=True)
class SelectionStep:
    """One accepted candidate: its criterion and leave-one-out gain at that step, and the
    residual sum of squares (mm²) before and after it."""

    term: EffectTerm
    criterion: float
    delta_bic: float
    prior_penalty: float
    cv_gain: float
    rss_before_mm2: float
    rss_after_mm2: float

    def to_json(self) -> dict:
        return {**self.term.key(), "label": self.term.label, "criterion": float(self.criterion),
                "delta_bic": float(self.delta_bic), "prior_penalty": float(self.prior_penalty),
                "cv_gain": float(self.cv_gain), "rss_before_mm2": float(self.rss_before_mm2),
                "rss_after_mm2": float(self.rss_after_mm2)}


@dataclass(frozen=True)
class EffectSelection:
    """Result of :func:`select_effects`.

    ``scan`` is the first step (every candidate alone); ``steps`` the accepted
    candidates in order; ``params`` their parameters from the joint linear fit with the
    geometry (term units), ``geometry_delta`` the geometry's change in that fit;
    ``stop`` why the selection ended; ``dropped`` the families whose terms joined one by
    one but which, on top of all the others, do not shorten the leave-one-out residuals
    beyond noise: ``{family: z}`` (paired mean gain / its standard error), left out.
    """

    scan: EffectScan
    steps: tuple
    params: tuple
    geometry_delta: np.ndarray
    rss_mm2: float
    cv_rms_mm: float
    stop: str
    dropped: dict = field(default_factory=dict)

    @property
    def terms(self) -> tuple:
        return tuple(s.term for s in self.steps)


def _one_blas_thread():
    """BLAS limited to one thread: these are many small products and factorisations, which
    multi-threaded OpenBLAS slows down (a 6654×25 QR took 1 s instead of 5 ms on a loaded
    2-core machine)."""
    from threadpoolctl import threadpool_limits

    return threadpool_limits(limits=1, user_api="blas")


def select_effects(robot: RobotModel, calibration, xyz_mm: np.ndarray, data: EffectData, terms: list[EffectTerm],
                   *, margin: float = 10.0, min_gain: float = 0.0, max_terms: int = 200,
                   tries: int = 5) -> EffectSelection:
    """Stepwise selection: add the candidate with the lowest criterion while it passes.

    At every step each open candidate is fitted jointly with the geometry and the terms
    already chosen (a rank-k update of the projected residual); the one with the lowest
    criterion joins when its criterion is below ``−margin`` and its leave-one-point-out
    gain above ``min_gain`` (up to ``tries`` candidates are tried in criterion order).
    The prior penalty counts the hypotheses still open in each family.

    Returns
    -------
    EffectSelection
    """
    with _one_blas_thread():
        return _select(robot, calibration, xyz_mm, data, terms, margin, min_gain, max_terms, tries)


def _select(robot, calibration, xyz_mm, data, terms, margin, min_gain, max_terms, tries) -> EffectSelection:
    d = _design(robot, calibration, xyz_mm, data, terms)
    scan = _scan(d, margin, min_gain)
    n_obs = d.n_obs
    # The candidates' columns projected on what is chosen so far are never formed: with Q
    # the orthonormal basis of the chosen columns (geometry already out) and P = Qᵀ·Ep,
    # a candidate's Gram matrix is Epᵀ·Ep − Pᵀ·P and its correlation with the current
    # residual Epᵀ·r (r is orthogonal to Q). One GEMM (C × k) per accepted term.
    rp, blocks = d.rp.copy(), d.blocks
    rss = float(rp @ rp)
    press = _press(rp, blocks)
    open_ = np.ones(len(d.terms), dtype=bool)
    Q = np.zeros((n_obs, 0))
    P = np.zeros((0, d.EpT.shape[0]))
    chosen: list[int] = []
    steps = []
    stop = "no candidate left"
    max_terms = min(max_terms, max((n_obs - d.n_geometry) // 20, 0))
    log_n = math.log(n_obs)
    b_all = d.EpT @ rp          # Epᵀ·r, updated with the new rows of P after every step
    while len(chosen) < max_terms:
        counts = np.bincount(d.family[open_], minlength=len(FAMILIES))
        n_fam = max(int(np.count_nonzero(counts)), 1)
        prior_f = 2.0 * np.log(n_fam * np.maximum(counts, 1))
        cand, crit_all, red_all = [], [], []
        for k, (ix, cols, gram0) in d.groups.items():
            live = open_[ix]
            if not live.any():
                continue
            ix, cols = ix[live], cols[live]
            Pb = P[:, cols]                                  # (s, M, k)
            gram = gram0[live] - np.einsum("smi,smj->mij", Pb, Pb)
            _, red, _, ok = _fits(d, None, b_all[cols], gram)
            ok &= red > 0
            rss1 = np.maximum(rss - red[ok], 1e-300)
            cand.append(ix[ok])
            crit_all.append(n_obs * np.log(rss1 / rss) + k * log_n + prior_f[d.family[ix[ok]]])
            red_all.append(red[ok])
        cand = np.concatenate(cand) if cand else np.zeros(0, int)
        crit_all = np.concatenate(crit_all) if crit_all else np.zeros(0)
        red_all = np.concatenate(red_all) if red_all else np.zeros(0)
        order = np.argsort(crit_all)[:tries]
        accepted = None
        for o in order:
            crit, i = float(crit_all[o]), int(cand[o])
            if crit >= -margin:
                break
            sl = d.slices[i]
            A = d.EpT[sl] - P[:, sl].T @ Q.T                 # the candidate's columns, projected (k, n_obs)
            press1 = float(_press_many(d, blocks, rp, A[None], (A @ A.T)[None])[0])
            gain = 1.0 - math.sqrt(press1 / press) if press > 0 else 0.0
            if gain > min_gain:
                accepted = (crit, i, float(red_all[o]), gain, press1, A)
                break
        if accepted is None:
            stop = ("no candidate below the criterion margin" if not len(order) or crit_all[order[0]] >= -margin
                    else "no candidate with a leave-one-out gain")
            break
        crit, i, red, gain, press, A = accepted
        qq = _orthonormal(A.T)
        blocks = blocks + _hat_blocks(qq)
        c = qq.T @ rp
        rp = rp - qq @ c
        new = (d.EpT @ qq).T                                 # (k, C)
        b_all = b_all - new.T @ c
        Q = np.concatenate([Q, qq], axis=1)
        P = np.concatenate([P, new], axis=0)
        k = d.slices[i].stop - d.slices[i].start
        prior = float(prior_f[d.family[i]])
        dbic = crit - prior
        steps.append(SelectionStep(d.terms[i], crit, dbic, prior, gain, rss, float(rp @ rp)))
        rss = float(rp @ rp)
        chosen.append(i)
        open_[i] = False
        if d.group_id[i] >= 0:
            open_[d.group_id == d.group_id[i]] = False
    else:
        stop = f"term limit ({max_terms})"
    chosen, dropped, rss, press = _prune_families(d, chosen, configuration_groups(data.axes_rad))
    steps = [s for s in steps if s.term in {d.terms[i] for i in chosen}]
    # joint linear fit of the geometry and the chosen terms, physical units
    chosen_terms = [d.terms[i] for i in chosen]
    A = np.concatenate([d.geometry, _raw_columns(robot, calibration, data, chosen_terms)], axis=1) \
        if chosen else d.geometry
    an = np.linalg.norm(A, axis=0)
    an[an == 0] = 1.0
    q, rr = np.linalg.qr(A / an)
    x = np.linalg.lstsq(rr, q.T @ d.r, rcond=None)[0] / an
    params, start = [], d.n_geometry
    for t in chosen_terms:
        params.append(x[start:start + t.n_params])
        start += t.n_params
    return EffectSelection(scan=scan, steps=tuple(steps), params=tuple(params), geometry_delta=x[:d.n_geometry],
                           rss_mm2=rss, cv_rms_mm=math.sqrt(press / d.n_pts), stop=stop, dropped=dropped)


def _loo_basis(d: _Design, idx):
    """Projected residual and orthonormal basis of the chosen terms ``idx`` (geometry out)."""
    if not idx:
        return d.rp, np.zeros((d.n_obs, 0))
    W, _ = np.linalg.qr(np.concatenate([d.EpT[d.slices[i]] for i in idx]).T)
    return d.rp - W @ (W.T @ d.rp), W


def _group_loo_lengths(d: _Design, W: np.ndarray, e: np.ndarray, groups: np.ndarray) -> np.ndarray:
    """Length of every point's residual when its whole configuration group is left out (N,):
    ``(I − H_GG)⁻¹·e_G`` with the hat matrix of the geometry and W; a point alone is the
    3×3 case. Groups of one size are solved together."""
    Q = np.concatenate([d.q, W], axis=1).reshape(d.n_pts, 3, -1)
    E = e.reshape(d.n_pts, 3)
    out = np.empty(d.n_pts)
    order = np.argsort(groups, kind="stable")
    bounds = np.flatnonzero(np.diff(groups[order])) + 1
    members = np.split(order, bounds)
    sizes = np.array([len(m) for m in members])
    for g in np.unique(sizes):
        idx = np.array([m for m, n in zip(members, sizes) if n == g])        # (M, g)
        Qg = Q[idx].reshape(len(idx), 3 * g, -1)
        A = np.eye(3 * g) - Qg @ Qg.transpose(0, 2, 1)
        x = np.linalg.solve(A, E[idx].reshape(len(idx), 3 * g, 1))[:, :, 0]
        out[idx.reshape(-1)] = np.linalg.norm(x.reshape(len(idx), g, 3), axis=2).reshape(-1)
    return out


def _prune_families(d: _Design, chosen: list, groups: np.ndarray) -> tuple:
    """Leave out, weakest first, the families whose leave-one-out gain on top of all the
    other chosen terms is within :data:`FAMILY_LOO_SIGMAS` standard errors.

    Terms join one by one on the criterion and the leave-one-out RMS; a family of them can
    still be what the others explain (a coupling that reshapes a compliance): judged as a
    whole, on top of the rest, it must gain beyond noise. Re-measured configurations
    (``groups``) leave together. Returns (chosen, dropped {family: z}, RSS, PRESS) of what
    is kept."""
    dropped = {}
    while True:
        e, W = _loo_basis(d, chosen)
        length = _group_loo_lengths(d, W, e, groups)
        fams = list(dict.fromkeys(d.terms[i].effect for i in chosen))
        z = {}
        for f in fams:
            e_o, W_o = _loo_basis(d, [i for i in chosen if d.terms[i].effect != f])
            g = _group_loo_lengths(d, W_o, e_o, groups) - length
            se = float(g.std(ddof=1)) / math.sqrt(len(g))
            z[f] = float(g.mean()) / se if se > 0 else math.inf
        weak = min(z, key=z.get) if z else None
        if weak is None or z[weak] > FAMILY_LOO_SIGMAS:
            return chosen, dropped, float(e @ e), float(np.sum(length ** 2))
        dropped[weak] = z[weak]
        chosen = [i for i in chosen if d.terms[i].effect != weak]
