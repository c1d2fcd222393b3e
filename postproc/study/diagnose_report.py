"""Readable report of a diagnosis: Markdown with tables and PNG plots.

``write_report(result, DIR)`` writes ``DIR/diagnose.md`` and four figures:

* ``residual_vs_torque.png`` — the calibrated residual as an equivalent error of each axis
  alone (``J_kᵀ r / |J_k|²``, µrad) against that axis' gravity torque (compliance makes
  a slope; the calibration has already absorbed its constant and part of its trend);
* ``periodogram.png`` — per axis A1–A6 and every harmonic tested, the fit improvement
  ``n·ln(RSS₀/RSS₁)`` of the gear candidate, with the level a candidate must exceed
  (the BIC penalty, the multiple-testing prior and the margin);
* ``residual_vs_time.png`` — the residual as an equivalent change of the arm's length
  scale (ppm) against the time of the run, with the ``temp`` column;
* ``cyclic_errors.png`` — for every axis the physics model gives a cyclic (gear) error:
  that error over the measured range of the axis, on the binned partial residual (what
  the model leaves plus the cyclic error, as an error of that axis alone).

Every file is written atomically (:mod:`postproc.fileio`); the figures are drawn on
matplotlib's Agg canvas without pyplot.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from kinematics.effect_fit import FAMILIES

from ..fileio import atomic_write_bytes, atomic_write_text

__all__ = ["write_report", "report_markdown", "FIGURES"]

FIGURES = ("residual_vs_torque.png", "periodogram.png", "residual_vs_time.png", "cyclic_errors.png")


def _png(fig) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, bbox_inches="tight")
    return buf.getvalue()


def _subplots(*args, figsize, **kw):
    """A figure on the Agg canvas without pyplot (no global state, no display needed)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize)
    FigureCanvasAgg(fig)
    return fig, fig.subplots(*args, **kw)


def _binned(x, y, bins=12):
    x, y = np.asarray(x, float), np.asarray(y, float)
    if x.size < 2 or np.ptp(x) == 0:
        return np.array([]), np.array([])
    edges = np.quantile(x, np.linspace(0, 1, bins + 1))
    idx = np.clip(np.searchsorted(edges, x, side="right") - 1, 0, bins - 1)
    xc = np.array([x[idx == b].mean() for b in range(bins) if np.any(idx == b)])
    yc = np.array([y[idx == b].mean() for b in range(bins) if np.any(idx == b)])
    return xc, yc


def _fig_torque(p, res):
    tau = p.get("tau_nm")
    je = p["joint_error_rad"] * 1e6
    if tau is None:
        fig, ax = _subplots(figsize=(6, 2))
        ax.text(0.5, 0.5, "no link inertials: gravity torques unavailable", ha="center", va="center")
        ax.axis("off")
        return fig
    sd = tau.std(axis=0)
    axes = [k for k in range(6) if sd[k] > 1e-6 * max(sd.max(), 1e-300)] or [1]
    fig, axs = _subplots(1, len(axes), figsize=(3.2 * len(axes), 3.0), squeeze=False)
    for a, k in zip(axs[0], axes):
        a.scatter(tau[:, k] / 1e3, je[:, k], s=5, alpha=0.45, color="tab:blue")
        xc, yc = _binned(tau[:, k] / 1e3, je[:, k])
        a.plot(xc, yc, color="tab:red", lw=1.5, label="binned mean")
        hit = res.cause == "compliance" and res.axis == f"A{k + 1}"
        a.set_title(f"A{k + 1}" + ("  (cause)" if hit else ""), fontsize=10)
        a.set_xlabel("gravity torque, kN·m")
        a.axhline(0, color="0.6", lw=0.6)
    axs[0][0].set_ylabel("equivalent axis error, µrad")
    axs[0][0].legend(fontsize=7)
    fig.suptitle("Calibrated residual vs gravity torque", fontsize=11)
    fig.tight_layout()
    return fig


def _fig_periodogram(p, res):
    g = p.get("periodogram")
    fig, ax = _subplots(figsize=(7.5, 3.4))
    if g is None or np.all(np.isnan(g)):
        ax.text(0.5, 0.5, "gear candidates not tested", ha="center", va="center")
        ax.axis("off")
        return fig
    h = np.arange(g.shape[1])
    for k in range(6):
        if np.any(np.isfinite(g[k])):
            ax.plot(h[1:], g[k, 1:], marker="o", ms=3, lw=1, label=f"A{k + 1}")
    thr = p.get("periodogram_threshold")
    if thr is not None:
        ax.axhline(thr, color="k", ls="--", lw=0.8, label="detection level")
    if res.cause == "gear":
        ax.axvline(res.harmonic, color="tab:red", lw=0.8, alpha=0.6)
    ax.set_yscale("symlog", linthresh=10)
    ax.set_ylim(bottom=0)
    ax.set_xlabel("harmonic, cycles per axis revolution")
    ax.set_ylabel("n·ln(RSS₀/RSS₁)")
    ax.set_title("Periodogram of the calibrated residual against each axis angle", fontsize=11)
    ax.legend(fontsize=7, ncol=4)
    fig.tight_layout()
    return fig


def _fig_time(p, res):
    s = p["scale"] * 1e6
    t = p.get("time_s")
    x = np.arange(len(s)) if t is None else np.asarray(t) / 60.0
    fig, ax = _subplots(figsize=(7.5, 3.2))
    ax.scatter(x, s, s=5, alpha=0.4, color="tab:blue")
    xc, yc = _binned(x, s, bins=16)
    ax.plot(xc, yc, color="tab:red", lw=1.5, label="binned mean")
    ax.axhline(0, color="0.6", lw=0.6)
    ax.set_xlabel("row (no time column)" if t is None else "time, min")
    ax.set_ylabel("equivalent scale change, ppm")
    temp = p.get("temp_c")
    if temp is not None:
        a2 = ax.twinx()
        a2.plot(x, temp, color="tab:orange", lw=0.7, alpha=0.7)
        a2.set_ylabel("temp, °C", color="tab:orange")
    ax.set_title("Calibrated residual vs time" + ("  (cause: thermal)" if res.cause == "thermal" else ""),
                 fontsize=11)
    ax.legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    return fig


def _fig_cyclic(p, res):
    cyc = p.get("cyclic") or {}
    if not cyc:
        fig, ax = _subplots(figsize=(6, 2))
        ax.text(0.5, 0.5, "no cyclic (gear) error in the physics model", ha="center", va="center")
        ax.axis("off")
        return fig
    axes = sorted(cyc)
    fig, axs = _subplots(len(axes), 1, figsize=(7.5, 2.3 * len(axes)), squeeze=False)
    for a, k in zip(axs[:, 0], axes):
        c = cyc[k]
        xc, yc = _binned(c["points_deg"], c["partial_rad"] * 1e6, bins=max(12, min(90, len(c["points_deg"]) // 25)))
        a.plot(xc, yc, ".", color="tab:blue", ms=4, label="partial residual (binned)")
        a.plot(c["grid_deg"], c["error_rad"] * 1e6, color="tab:red", lw=1.2, label="cyclic error of the model")
        hs = c["harmonics"]
        a.set_title(f"A{k + 1}: {len(hs)} harmonic{'s' if len(hs) > 1 else ''} "
                    f"({', '.join(map(str, hs[:12]))}{', ...' if len(hs) > 12 else ''})", fontsize=9)
        a.set_ylabel("µrad")
        a.axhline(0, color="0.6", lw=0.6)
    axs[-1, 0].set_xlabel("axis angle, deg")
    axs[0, 0].legend(fontsize=7)
    fig.suptitle("Cyclic error of each axis in the physics model", fontsize=11)
    fig.tight_layout()
    return fig


def _f(v, d=4):
    if v is None:
        return "-"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    v = float(v)
    if v != 0 and (abs(v) < 1e-3 or abs(v) >= 1e5):
        return f"{v:.3e}"
    return f"{v:.{d}f}"


def _stat_row(name, st, extra=""):
    return f"| {name} | {_f(st.get('mean_mm'))} | {_f(st.get('max_mm'))} | {_f(st.get('std_mm'))} | {extra} |"


def report_markdown(res) -> str:
    """The report's Markdown text (figures referenced by file name)."""
    L = _header(res)
    L += _simulation_section(res)
    L += ["", "## 2. Effects", ""]
    L += _effects_section(res)
    L += _candidates_section(res)
    L += _heldout_section(res)
    L += _calibration_section(res)
    return "\n".join(L)


def _header(res) -> list[str]:
    """Title, data, the cause and its estimate, the notes."""
    L = ["# Diagnosis of non-geometric errors", ""]
    i = res.info
    L += [f"Robot {i['robot']}; training `{i['train_file']}` ({i['n_train']} points), held-out "
          f"`{i['heldout_file']}` ({i['n_heldout']} points); tool offset {i['tool_offset_mm']} mm; "
          f"payload {_payload_text(i['payload_kg'])}"
          + (f"; approach directions from the run `{i['run_order_file']}`" if i.get("run_order_file") else "")
          + ".", ""]
    if res.cause == "none":
        L.append("**Cause: none** — nothing beyond geometry and noise is supported by the evidence.")
    else:
        what = res.cause + (f" on {res.axis}" if res.axis else "") + (f", harmonic {res.harmonic}" if res.harmonic else "")
        L.append(f"**Cause: {what}.**")
        L.append("")
        L.append("| estimate | value |")
        L.append("|---|---|")
        for k, v in res.estimate.items():
            if k != "axes":
                L.append(f"| {k} | {_fmt_value(v)} |")
    L.append("")
    for n in res.notes:
        L.append(f"> note: {n}")
    return L


def _simulation_section(res) -> list[str]:
    """Section 1: what the simulation promises against the measured kriging, and the noise floors."""
    L = ["", "## 1. What the simulation promises and what the measurements give", ""]
    s = res.simulation
    rep = res.repeatability
    L.append(f"The calibrated geometry taken as the truth and the nominal table as the model "
             f"(noise-free, the paper's section 2.3, {s.get('n_sites', res.info['n_train'])} training configurations): "
             f"best correlation **{s['best_corr']}**, held-out mean "
             f"{_f(s['heldout']['mean_mm'])} mm. Kriging on the measured errors (the paper's approach): best "
             f"**{s['measured_best_corr']}**, held-out mean {_f(s['measured_heldout']['mean_mm'])} mm: what it loses "
             "beyond the promise is what the simulation cannot see, the non-geometric part plus the noise.")
    L.append("")
    L.append(f"Two floors for the noise. *Upper bound*: if all the physics model's training residual (σ "
             f"{_f(s['noise_sigma_mm'])} mm per coordinate) were noise, a perfect model would leave a mean error "
             f"of {_f(s['noise_floor_mean_mm'])} mm (it holds whatever the model misses too). *Measured*: "
             + (f"{rep['n_pairs']} configurations measured twice (all six axes within {rep['tol_deg']:g}°) differ by "
                f"a mean of {_f(rep['floor_mean_mm'] * 2 ** 0.5)} mm, so repeatability and tracker noise alone "
                f"leave a mean of {_f(rep['floor_mean_mm'])} mm (σ {_f(rep['sigma_mm'])} mm per coordinate)."
                if rep.get("n_pairs") else "no configuration was measured twice in these sets, so the "
                "repeatability floor cannot be measured here."))
    L += ["", "| corr | sim. CV mean | sim. held-out mean | sim. held-out max | meas. CV mean | "
          "meas. held-out mean | meas. held-out max |", "|---|---|---|---|---|---|---|"]
    meas = {r["corr"]: r for r in res.heldout["kriging_table"]}
    for r in s["table"]:
        m = meas.get(r["corr"], {})
        if r.get("error"):
            L.append(f"| {r['corr']} | failed | | | | | |")
            continue
        mh = m.get("heldout", {})
        L.append(f"| {r['corr']} | {_f(r['cv_mean_mm'])} | {_f(r['heldout']['mean_mm'])} | "
                 f"{_f(r['heldout']['max_mm'])} | {_f(m.get('cv_mean_mm'))} | {_f(mh.get('mean_mm'))} | "
                 f"{_f(mh.get('max_mm'))} |")
    return L


def _candidates_section(res) -> list[str]:
    """Every candidate alone on top of the geometry, and the figures."""
    L = ["", "### Every candidate alone on top of the geometry", "",
          f"Each candidate fitted jointly with the {res.null['n_geometry_parameters']} identifiable geometry "
          f"parameters on {res.null['n_obs']} coordinates (residual σ {_f(res.null['sigma_mm'])} mm). criterion = "
          f"ΔBIC + 2·ln(families × hypotheses in the family); an effect needs criterion < −{_f(res.evidence.get('margin', 10), 0)} "
          "and a positive leave-one-out gain. `detectable` is the smallest effect of that kind these data could "
          "reveal.", "",
          "| candidate | params | criterion | ΔBIC | penalty | LOO gain | detectable |", "|---|---|---|---|---|---|---|"]
    shown, seen = [], set()
    for c in res.candidates[:12]:
        shown.append(c)
        seen.add(c["label"])
    for fam in FAMILIES:
        for c in res.candidates:
            if c["effect"] == fam:
                if c["label"] not in seen:
                    shown.append(c)
                    seen.add(c["label"])
                break
    for c in shown:
        ps = ", ".join(f"{k} {_f(v)}" for k, v in c["params"].items())
        L.append(f"| {c['label']} | {ps} | {c['criterion']:.1f} | {c['delta_bic']:.1f} | {c['prior_penalty']:.1f} | "
                 f"{100 * c['cv_gain']:+.2f} % | {_f(c['detectable_min'])} |")
    L += ["", "![periodogram](periodogram.png)", "", "![cyclic errors](cyclic_errors.png)", "",
          "![residual vs torque](residual_vs_torque.png)", "", "![residual vs time](residual_vs_time.png)", ""]
    return L


def _heldout_section(res) -> list[str]:
    """Section 3: the held-out table of every model."""
    L = ["## 3. Held-out points", "", "| model | mean, mm | max, mm | std, mm | |", "|---|---|---|---|---|"]
    h = res.heldout
    L.append(_stat_row("uncompensated (nominal)", h["uncompensated"]))
    L.append(_stat_row("kriging (paper)", h["kriging"], h["kriging"].get("corr", "")))
    L.append(_stat_row("geometric (calibrated)", h["geometric"]))
    L.append(_stat_row("physics (geometry + effects)", h["effect_model"]))
    L.append(_stat_row("extended (physics + kriging)", h["extended"], h["extended"].get("corr", "")))
    L += ["", f"Extended model against the paper's kriging: {100 * h['gain_over_kriging']:+.1f} % of the mean "
          f"error ({_f(h['gain_over_kriging_mm'])} mm).", ""]
    return L


def _calibration_section(res) -> list[str]:
    """The calibration the study started from."""
    c = res.calibration
    L = ["## Calibration", "", f"{c['n_parameters']} parameters fitted ({', '.join(c['parameters'])}); fixed as "
          f"unidentifiable: {', '.join(c['fixed']) or 'none'}; condition {c['condition']:.0f}; training residual "
          f"mean {_f(c['train']['mean_mm'])} mm, σ {_f(c['sigma_mm'])} mm per coordinate.", ""]
    L += ["Robot descriptions whose actual table is the seed's Table 1 use the printed (rounded) values "
          "(DESIGN.md); the calibration here starts from the nominal table and never reads it.", ""]
    return L


def _payload_text(p) -> str:
    if p is None:
        return "from the description"
    if p == "estimated":
        return "unknown (estimated by the compliance model)"
    return f"{p} kg"


def _effects_section(res) -> list[str]:
    L = []
    if not res.effects:
        return ["No effect passes the criterion and the leave-one-out test: the calibrated geometry is the model."]
    ev = res.evidence
    L.append(f"Stepwise selection: {ev.get('n_steps', len(res.selection))} terms joined ({ev.get('stop', '')}). "
             "Families in the order of the training residual they remove; each is measured on the held-out "
             "points on top of the families before it (refitted), the gain is the paired drop of the mean error "
             "length ± its standard error, *share* the part of the calibrated geometry's held-out mean square.")
    L += ["", "| effect | terms | held-out mean before, mm | after, mm | gain, mm | ± se | share | |",
          "|---|---|---|---|---|---|---|---|"]
    for e in res.effects:
        h = e["heldout"]
        L.append(f"| {e['effect']} | {e['n_terms']} | {_f(h['mean_before_mm'])} | {_f(h['mean_after_mm'])} | "
                 f"{_f(h['gain_mm'])} | {_f(h['se_mm'])} | {100 * h['share']:.1f} % | "
                 f"{'beyond noise' if h['beyond_noise'] else 'within noise'} |")
    L += ["", "| effect | estimate |", "|---|---|"]
    for e in res.effects:
        est = {k: v for k, v in e["estimate"].items() if k != "axes"}
        L.append(f"| {e['effect']} | " + "; ".join(f"{k} {_fmt_value(v)}" for k, v in est.items()) + " |")
    gear = next((e for e in res.effects if e["effect"] == "gear"), None)
    if gear and "axes" in gear["estimate"]:
        L += ["", "| axis | harmonics (cycles/rev) | largest amplitudes, µrad | RMS of the cyclic error, µrad |",
              "|---|---|---|---|"]
        for ax, g in gear["estimate"]["axes"].items():
            top = sorted(zip(g["amplitude_rad"], g["harmonics"]), reverse=True)[:5]
            L.append(f"| {ax} | {', '.join(map(str, g['harmonics']))} | "
                     + ", ".join(f"h{h}: {a * 1e6:.0f}" for a, h in top) + f" | {g['rms_rad'] * 1e6:.0f} |")
    L += ["", "<details><summary>Selection steps</summary>", "", "| step | term | criterion | LOO gain |",
          "|---|---|---|---|"]
    for i, st in enumerate(res.selection, 1):
        L.append(f"| {i} | {st['label']} | {st['criterion']:.1f} | {100 * st['cv_gain']:+.2f} % |")
    L += ["", "</details>"]
    return L


def _fmt_value(v) -> str:
    if isinstance(v, dict):
        return "{" + ", ".join(f"{a}: {_fmt_value(x)}" for a, x in v.items()) + "}"
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_fmt_value(x) for x in v) + "]"
    if isinstance(v, (int, float, np.floating, np.integer)) and not isinstance(v, bool):
        return _f(v)
    return str(v)


def write_report(res, directory) -> Path:
    """Write ``diagnose.md`` and the figures into ``directory``; returns the Markdown path."""
    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    p = res.plots
    for name, fn in zip(FIGURES, (_fig_torque, _fig_periodogram, _fig_time, _fig_cyclic)):
        atomic_write_bytes(d / name, _png(fn(p, res)))
    out = d / "diagnose.md"
    atomic_write_text(out, report_markdown(res))
    return out
