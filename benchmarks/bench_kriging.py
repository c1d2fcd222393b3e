"""Speed and accuracy of the kriging package against its peers, in one run.

Reference problem (issue 3): m = 500 training sites, n = 6 inputs like KR 500-3 joint
angles (radians, a measurement region inside the axis limits), p = 3 smooth error
components of ~1 mm with 0.01 mm Gaussian measurement noise; held-out RMSE against the
noise-free truth on 2000 further sites; prediction speed on 100,000 sites.

Rows:
  ours <corr> est     Kriging(corr, regr=1, nugget='estimate')  (the recommended setting)
  ours <corr> dace    Kriging(corr, regr=1) with DACE's nugget (interpolates the noise)
  ours gauss boxmin   the same likelihood searched with DACE's boxmin (reference)
  select (7 x LOO)    kriging.select over the seven models, nugget='estimate'
  sklearn GPR         GaussianProcessRegressor, C * RBF(anisotropic) + WhiteKernel, one fit
                      per output, normalize_y, inputs standardised as ours
  SMT KRG             smt.surrogate_models.KRG (squar_exp, per output) if importable; run in
                      a subprocess with a time limit (--smt-timeout)

Peers are benchmark-only dependencies (pip install scikit-learn smt).  Usage::

    python benchmarks/bench_kriging.py [--quick] [--no-smt] [--smt-timeout 300]
    python benchmarks/bench_kriging.py --sections predict --model seriesA.npz   # prediction table
"""

from __future__ import annotations

import argparse
import json
import os
import re
import resource
import subprocess
import sys
import tempfile
import time

import numpy as np

import kriging
from kriging import CORRELATIONS, Kriging, select

DEG = np.pi / 180.0
# a measurement region inside the KR 500-3 axis limits (A1 +-185, A2 -130..20, A3 -100..144,
# A4 +-350, A5 +-120, A6 +-350 deg)
LO = np.array([-40.0, -100.0, 60.0, -40.0, -40.0, -60.0]) * DEG
HI = np.array([40.0, -50.0, 120.0, 40.0, 40.0, 60.0]) * DEG


def truth(A: np.ndarray) -> np.ndarray:
    """Smooth 3-D position error (mm) of joint angles, geometric-like, ~1 mm."""
    a1, a2, a3, a4, a5, a6 = A.T
    c23, s23 = np.cos(a2 + a3), np.sin(a2 + a3)
    ex = 0.6 * np.cos(a1) * np.sin(a2) + 0.4 * c23 * np.cos(a1) + 0.2 * np.sin(a5) * np.cos(a4) + 0.1 * np.sin(a1 + a6)
    ey = 0.5 * np.sin(a1) * np.cos(a2) - 0.3 * s23 * np.sin(a1) + 0.25 * np.sin(a4) * np.cos(a5) + 0.1 * np.cos(a6)
    ez = 0.7 * np.cos(a2) + 0.35 * s23 + 0.15 * np.cos(a5) * np.sin(a4 + a1) + 0.05 * np.sin(2 * a3)
    return np.column_stack([ex, ey, ez])


def make_data(m: int, seed: int, noise: float = 0.01):
    rng = np.random.default_rng(seed)
    A = LO + (HI - LO) * rng.random((m, 6))
    E = truth(A)
    return A, E, E + noise * rng.standard_normal(E.shape)


def rmse(P, T) -> float:
    return float(np.sqrt(np.mean((np.asarray(P) - T) ** 2)))


def predict_rate(model, Xp, repeat: int = 3) -> float:
    """Points per second, best of ``repeat`` calls (the first also starts the thread pool)."""
    best = float("inf")
    for _ in range(repeat):
        t = time.perf_counter()
        model.predict(Xp)
        best = min(best, time.perf_counter() - t)
    return Xp.shape[0] / best


def row(name, fit_s, evals, err, rate, noise=None, note=""):
    ev = "" if evals is None else f"{evals:d}"
    rt = "" if rate is None else f"{rate:,.0f}"
    ns = "" if noise is None else f"{noise:.4f}"
    print(f"{name:<22}{fit_s:>9.2f}{ev:>7}{err:>11.5f}{rt:>12}{ns:>9}  {note}", flush=True)


def sklearn_gpr(X, Y, Xt, Xp, threads):
    """scikit-learn's GaussianProcessRegressor as the issue defines the peer: ConstantKernel *
    RBF (one length scale per input) + WhiteKernel, normalize_y, one regressor per output,
    inputs standardised as ours.  Returns (fit s, held-out predictions, noise variances,
    prediction rate of the first regressor, fit CPU s)."""
    from sklearn.gaussian_process import GaussianProcessRegressor
    from sklearn.gaussian_process.kernels import RBF, ConstantKernel, WhiteKernel
    from threadpoolctl import threadpool_limits

    n = X.shape[1]
    mu, sd = X.mean(0), X.std(0, ddof=1)
    Xs, Xts, Xps = (X - mu) / sd, (Xt - mu) / sd, (Xp - mu) / sd
    P = np.empty((Xt.shape[0], Y.shape[1]))
    t_all, c_all, noise, gps = 0.0, 0.0, [], []
    with threadpool_limits(threads):
        for j in range(Y.shape[1]):
            kern = (ConstantKernel(1.0, (1e-3, 1e3)) * RBF(np.ones(n), (1e-2, 1e3))
                    + WhiteKernel(1e-3, (1e-8, 1e0)))
            gp = GaussianProcessRegressor(kern, normalize_y=True, random_state=0)
            t, c = time.perf_counter(), time.process_time()
            gp.fit(Xs, Y[:, j])
            t_all += time.perf_counter() - t
            c_all += time.process_time() - c
            P[:, j] = gp.predict(Xts)
            noise.append(gp.kernel_.k2.noise_level * gp._y_train_std ** 2)
            gps.append(gp)
        t = time.perf_counter()
        gps[0].predict(Xps)
        rate = Xps.shape[0] / (time.perf_counter() - t)
    return t_all, P, noise, rate, c_all


SMT_SCRIPT = r"""
import sys, time, json, numpy as np
from smt.surrogate_models import KRG
d = np.load(sys.argv[1])
X, Y, Xt = d["X"], d["Y"], d["Xt"]
out = []
for j in range(int(sys.argv[2])):
    t = time.perf_counter()
    sm = KRG(theta0=[1e-2] * X.shape[1], print_global=False)
    sm.set_training_values(X, Y[:, j]); sm.train()
    out.append((time.perf_counter() - t, sm.predict_values(Xt)[:, 0].tolist()))
    print(json.dumps(out[-1]), flush=True)
"""


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="skip the DACE-nugget rows and SMT")
    ap.add_argument("--no-smt", action="store_true")
    ap.add_argument("--no-sklearn", action="store_true")
    ap.add_argument("--smt-timeout", type=float, default=300.0, help="seconds for SMT (all outputs)")
    ap.add_argument("--smt-outputs", type=int, default=1, help="outputs SMT fits (it is slow)")
    ap.add_argument("--sections", default="small,scaling,real",
                    help="comma-separated: small (m = 500 reference), scaling (m = 500 ... 50,000), "
                         "real (UR10 series through postproc, needs --ur10; ends with the prediction "
                         "table of the full Series A model), predict (that table for --model)")
    ap.add_argument("--model", help="predict section: a model file from `postproc fit` (e.g. Series A's)")
    ap.add_argument("--heldout", help="predict section: its held-out CSV (default: the UR10 Series A one)")
    ap.add_argument("--scaling-sizes", default="500,2000,8000,30000,50000")
    ap.add_argument("--ur10", default="/work/shared/datasets/ur10_ipa",
                    help="folder of the UR10 IPA series (seriesA_grid_*.csv, seriesC_random_*.csv, ur10.toml)")
    ap.add_argument("--worker", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.worker:
        return worker(json.loads(args.worker))
    sections = set(args.sections.split(","))
    if "small" in sections:
        small(args)
    if "scaling" in sections:
        scaling(args)
    if "real" in sections:
        real(args)
    if "predict" in sections:
        if not args.model:
            ap.error("the predict section needs --model")
        held = args.heldout or os.path.join(args.ur10, "seriesA_grid_heldout.csv")
        with tempfile.TemporaryDirectory() as tmp:
            prediction_table(args.model, held, tmp)


def small(args):
    X, E, Y = make_data(500, seed=0)
    Xt, Et, _ = make_data(2000, seed=1)
    Xp = LO + (HI - LO) * np.random.default_rng(2).random((100_000, 6))
    print(f"kriging {kriging.__version__}; numpy {np.__version__}; {os.cpu_count()} CPUs; "
          f"m=500 n=6 p=3, noise 0.01 mm; held-out RMSE vs noise-free truth on 2000 sites")
    print(f"{'model':<22}{'fit s':>9}{'evals':>7}{'RMSE mm':>11}{'predict/s':>12}{'noise':>9}")

    for c in CORRELATIONS:
        k = Kriging(corr=c, regr=1, nugget="estimate").fit(X, Y)
        row(f"ours {c} est", k.fit_time_, k.n_evals_, rmse(k.predict(Xt), Et), predict_rate(k, Xp),
            float(np.sqrt(k.noise_variance_.mean())),
            "bounds: " + ",".join(b.replace("log ", "") for b in k.at_bounds_) if k.at_bounds_ else "")
    # the compact-support models with a theta that puts most pairs beyond their first piece
    # (spline's second branch, clipping at 1): the ranges no longer let the kernel skip it
    for c in ("spherical", "spline"):
        k0 = Kriging(corr=c, regr=1, nugget="estimate").fit(X, Y)
        k = Kriging(corr=c, regr=1, theta=8 * k0.theta_, optimize=False).fit(X, Y)
        row(f"ours {c} theta x8", 0.0, 0, rmse(k.predict(Xt), Et), predict_rate(k, Xp), None,
            "prediction with every branch (not a fit)")
    # like for like with scikit-learn's per-output GPR (constant mean, own kernel per output)
    c0 = time.process_time()
    k = Kriging(corr="gauss", regr=0, nugget="estimate", theta_per_output=True).fit(X, Y)
    ours_po_cpu = time.process_time() - c0
    ours_po = rmse(k.predict(Xt), Et)
    row("ours gauss est/output", k.fit_time_, k.n_evals_, ours_po, predict_rate(k, Xp),
        float(np.sqrt(k.noise_variance_.mean())), "regr=0, theta_per_output (as sklearn)")
    ours_po_time = k.fit_time_
    if not args.quick:
        for c in CORRELATIONS:
            k = Kriging(corr=c, regr=1).fit(X, Y)
            row(f"ours {c} dace", k.fit_time_, k.n_evals_, rmse(k.predict(Xt), Et), None)
        k = Kriging(corr="gauss", regr=1, optimizer="boxmin").fit(X, Y)
        row("ours gauss boxmin", k.fit_time_, k.n_evals_, rmse(k.predict(Xt), Et), None, None,
            "DACE pattern search, DACE nugget")

    t = time.perf_counter()
    sel = select(X, Y, nugget="estimate")
    t_sel = time.perf_counter() - t
    row("select (7 x LOO)", t_sel, sum(r["n_evals"] for r in sel.table if r.get("error") is None),
        rmse(sel.best_model.predict(Xt), Et), None, None, f"best: {sel.best}")

    if not args.no_sklearn:
        try:
            import sklearn  # noqa: F401
        except ImportError:
            print("sklearn GPR: not installed (pip install scikit-learn)")
        else:
            best = float("inf")
            for threads in (1, None):
                t_all, P, noise, rate, c_all = sklearn_gpr(X, Y, Xt, Xp[:20000], threads)
                if threads == 1:
                    sk_cpu = c_all
                label = "1 BLAS thread" if threads == 1 else "default BLAS threads"
                row(f"sklearn GPR ({'1 thr' if threads == 1 else 'dflt'})", t_all, None, rmse(P, Et), rate,
                    float(np.sqrt(np.mean(noise))), f"{t_all / 3:.2f} s per output, {label}")
                best = min(best, t_all)
            print(f"{'':<22}-> ours gauss est/output is {best / ours_po_time:.1f}x faster than the faster "
                  f"sklearn run, RMSE {ours_po:.5f} vs {rmse(P, Et):.5f} ({ours_po / rmse(P, Et):.3f}x)")
            print(f"{'':<22}-> in CPU seconds (load-independent; ours runs its 3 outputs on 2 cores, so its wall "
                  f"time alone is lower): {ours_po_cpu:.2f} s vs sklearn (1 thread) {sk_cpu:.2f} s, "
                  f"{sk_cpu / ours_po_cpu:.1f}x")

    if not (args.no_smt or args.quick):
        try:
            import smt  # noqa: F401
        except ImportError:
            print("SMT KRG: not installed (pip install smt), skipped")
        else:
            import json
            import tempfile
            mu, sd = X.mean(0), X.std(0, ddof=1)
            with tempfile.TemporaryDirectory() as d:
                f = os.path.join(d, "data.npz")
                np.savez(f, X=(X - mu) / sd, Y=Y, Xt=(Xt - mu) / sd)
                try:
                    out = subprocess.run([sys.executable, "-c", SMT_SCRIPT, f, str(args.smt_outputs)],
                                         capture_output=True, text=True, timeout=args.smt_timeout)
                    lines = out.stdout.strip().splitlines()
                except subprocess.TimeoutExpired as e:
                    lines = (e.stdout or b"").decode().strip().splitlines() if isinstance(e.stdout, bytes) \
                        else (e.stdout or "").strip().splitlines()
                    if not lines:
                        print(f"SMT KRG: no output fitted within {args.smt_timeout:.0f} s (1 output)")
                res = [json.loads(ln) for ln in lines if ln.startswith("[")]
                for j, (ts, pred) in enumerate(res):
                    row(f"SMT KRG output {j}", ts, None, rmse(np.array(pred), Et[:, j]), None, None,
                        "1 output (RMSE of that output)")

    print("\nselection table (closed-form LOO, nugget='estimate'):")
    print(sel)


# ------------------------------------------------------------------------------ scaling
#: Points predicted to measure the prediction rate (fewer with the slow exact predictor).
N_RATE = 100_000


def worker(job: dict):
    """One measurement in a fresh process (so that its peak memory is its own); prints a
    JSON line."""
    kind, m = job["kind"], int(job.get("m", 0))
    out = {"kind": kind, "m": m}
    if kind == "chol":
        from scipy.linalg import lapack
        from threadpoolctl import threadpool_limits
        A = np.asfortranarray(np.exp(-0.05 * np.abs(np.subtract.outer(np.arange(m), np.arange(m))) ** 1.5))
        A[np.diag_indices(m)] += 1e-3
        with threadpool_limits(job.get("threads", 1)):
            B = A.copy(order="F")
            t = time.perf_counter()
            c0 = time.process_time()
            lapack.dpotrf(B, lower=1, overwrite_a=1, clean=0)
            out["chol_s"] = time.perf_counter() - t
            out["chol_cpu_s"] = time.process_time() - c0
    else:
        X, E, Y = make_data(m, seed=0)
        Xt, Et, _ = make_data(2000, seed=1)
        Xp = LO + (HI - LO) * np.random.default_rng(2).random((N_RATE, 6))
        c0 = time.process_time()
        if kind == "sklearn":
            t_all, P, _, rate, _ = sklearn_gpr(X, Y, Xt, Xp[:5000], job.get("threads", 1))
            out.update(fit_s=t_all, rmse=rmse(P, Et), rate=rate, cpu_s=time.process_time() - c0)
        else:
            k = Kriging(corr=job.get("corr", "gauss"), nugget="estimate", method=job.get("method", "auto"),
                        theta_per_output=job.get("per_output", False)).fit(X, Y)
            out["cpu_s"] = time.process_time() - c0
            out.update(fit_s=k.fit_time_, method=k.method_, predictor=k.predictor_, evals=int(k.n_evals_),
                       rmse=rmse(k.predict(Xt), Et))
            t = time.perf_counter()
            P = k.predict(Xp)          # the local predictor's build is part of the first call
            out["first_predict_s"] = time.perf_counter() - t
            out["rate"] = predict_rate(k, Xp, repeat=2)
            if k.predictor_ == "local" and k.method_ != "local":
                k.predictor = "exact"
                ne = 5000
                t = time.perf_counter()
                Pe = k.predict(Xp[:ne])
                out["exact_rate"] = ne / (time.perf_counter() - t)
                d = np.linalg.norm(P[:ne] - Pe, axis=1)
                out.update(exact_rmse=rmse(k.predict(Xt), Et), dev_rms=float(np.sqrt(np.mean(d * d))),
                           dev_max=float(d.max()))
    out["peak_mib"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    print(json.dumps(out), flush=True)


def run_worker(job: dict, timeout: float = 3600.0) -> dict:
    """Run :func:`worker` in a subprocess; its result, or ``{'error': ...}``."""
    try:
        p = subprocess.run([sys.executable, os.path.abspath(__file__), "--worker", json.dumps(job)],
                           capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return {"error": f"timeout after {timeout:.0f} s"}
    for line in p.stdout.splitlines()[::-1]:
        if line.startswith("{"):
            return json.loads(line)
    tail = (p.stderr.strip().splitlines() or ["no output"])[-1]
    return {"error": f"exit {p.returncode}: {tail[:120]}"}


def scaling(args):
    """Fit time, peak memory, prediction rate and held-out RMSE as m grows (same problem as
    the m = 500 reference, 6 inputs, 3 outputs, 0.01 noise, gauss, shared theta)."""
    sizes = [int(v) for v in args.scaling_sizes.split(",")]
    print(f"\nscaling: gauss, nugget estimated, shared theta; held-out RMSE vs the noise-free truth on "
          f"2000 sites; prediction rate on {N_RATE:,} points; each row a fresh process (peak RSS)")
    print("(the machine is shared: 'fit s' is wall time; 'CPU s' the fit's CPU time, which bounds the wall time "
          "it would take alone; 'x chol' is CPU s over the CPU s of one m x m Cholesky factorisation, 1 thread)")
    print(f"{'m':>7} {'fit':<22}{'fit s':>9}{'CPU s':>8}{'chol s':>8}{'x chol':>7}{'peak MiB':>9}{'RMSE mm':>10}"
          f"{'predict/s':>11}  notes")
    for m in sizes:
        ch = run_worker({"kind": "chol", "m": m}) if 16.0 * m * m < 4e9 else {"error": "n/a"}
        chol = ch.get("chol_cpu_s")
        jobs = [("ours auto", {"kind": "ours", "m": m})]
        if m <= 2000:
            jobs.append(("ours exact", {"kind": "ours", "m": m, "method": "exact"}))
        if m <= 2000 and not args.no_sklearn:
            jobs.append(("sklearn GPR (1 thr)", {"kind": "sklearn", "m": m, "threads": 1}))
        for name, job in jobs:
            r = run_worker(job)
            if "error" in r:
                print(f"{m:>7} {name:<22}  {r['error']}", flush=True)
                continue
            xc = f"{r['cpu_s'] / chol:7.1f}" if chol else f"{'':>7}"
            cs = f"{chol:8.2f}" if chol else f"{'n/a':>8}"
            note = f"method {r['method']}, {r['predictor']} predictor" if "method" in r else "3 regressors"
            if "exact_rate" in r:
                note += (f"; exact predictor {r['exact_rate']:,.0f}/s, RMSE {r['exact_rmse']:.5f}, "
                         f"local - exact: rms {r['dev_rms']:.1e}, max {r['dev_max']:.1e} mm")
            print(f"{m:>7} {name:<22}{r['fit_s']:>9.1f}{r['cpu_s']:>8.1f}{cs}{xc}{r['peak_mib']:>9.0f}{r['rmse']:>10.5f}"
                  f"{r['rate']:>11,.0f}  {note}", flush=True)
        if m > 2000:
            print(f"{m:>7} {'ours exact / sklearn':<22}  not run: their O(m^2 n) pair arrays (or m^2 kernel "
                  f"matrices with gradients) need ~{16 * m * m * 6 / 2 ** 30:.0f} GiB", flush=True)


# ----------------------------------------------------------------------------- real data
def _timed(cmd) -> tuple[float, float, str, float]:
    """Run a command; (wall s, peak RSS MiB of the child, stdout+stderr, its CPU s)."""
    t = time.perf_counter()
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    out = p.stdout.read()
    _, status, ru = os.wait4(p.pid, 0)     # this child's own peak, not the maximum over children
    p.returncode = os.waitstatus_to_exitcode(status)
    wall = time.perf_counter() - t
    rss = ru.ru_maxrss / 1024.0
    cpu = ru.ru_utime + ru.ru_stime
    if p.returncode:
        raise RuntimeError(f"{' '.join(cmd[:3])} ... failed: {out.strip().splitlines()[-1:]}")
    return wall, rss, out, cpu


def _tool(path) -> str:
    with open(path) as fh:
        for line in fh:
            mt = re.search(r'--tool "([^"]+)"', line)
            if mt:
                return mt.group(1)
    raise ValueError(f"{path}: no --tool in the header")


def _heldout_mean(model, heldout) -> float:
    _, _, out, _ = _timed([sys.executable, "-m", "postproc", "validate", model, heldout, "--json"])
    doc = json.loads(out[out.index("{"):out.rindex("}") + 1])
    return float(doc["compensated"]["mean"])


def real(args):
    """The issue's targets on the UR10 series, through the command line as a user runs it."""
    d = args.ur10
    if not os.path.isdir(d):
        print(f"\nreal data: {d} not found, skipped")
        return
    robot = os.path.join(d, "ur10.toml")
    print("\nreal data (UR10, IPA), `postproc fit` (--corr auto) as a user runs it; each a fresh process")
    print(f"{'run':<44}{'wall s':>8}{'CPU s':>7}{'peak MiB':>9}{'held-out mean mm':>18}  notes")
    with tempfile.TemporaryDirectory() as tmp:
        for series, sizes in (("seriesC_random", (1000, None)), ("seriesA_grid", (2000, None))):
            train = os.path.join(d, f"{series}_train.csv")
            held = os.path.join(d, f"{series}_heldout.csv")
            if not os.path.exists(train):
                continue
            tool = _tool(train)
            for size in sizes:
                src = train
                if size is not None:     # a seeded subsample of the training rows
                    lines = open(train).read().splitlines()
                    head = [ln for ln in lines if ln.startswith("#")]
                    body = [ln for ln in lines if not ln.startswith("#")]
                    keep = np.sort(np.random.default_rng(0).choice(len(body) - 1, size, replace=False)) + 1
                    src = os.path.join(tmp, f"{series}_{size}.csv")
                    with open(src, "w") as fh:
                        fh.write("\n".join(head + [body[0]] + [body[i] for i in keep]) + "\n")
                model = os.path.join(tmp, f"{series}_{size}.npz")
                n = size or (sum(1 for ln in open(train) if ln[:1] not in "#p") )
                wall, rss, out, cpu = _timed([sys.executable, "-m", "postproc", "fit", src, "--robot", robot,
                                         "--tool", tool, "-o", model])
                mt = re.search(r"model (\w+) \(regr", out)
                note = f"picked {mt.group(1) if mt else '?'}"
                mp = re.search(r"prediction: (local|exact) kriging(?:, (\d+) of)?", out)
                if mp:
                    note += f", predicts {mp.group(1)}ly" + (f" ({mp.group(2)} neighbours)" if mp.group(2) else "")
                if series == "seriesA_grid" and size is None:
                    for threads in (1, 2):
                        ch = run_worker({"kind": "chol", "m": n, "threads": threads})
                        if "chol_s" in ch:
                            note += (f"; = {wall / ch['chol_s']:.1f} x one {n}-point Cholesky on {threads} BLAS "
                                     f"thread{'s' if threads > 1 else ''} ({ch['chol_s']:.1f} s, same run)")
                print(f"{series + (f' {size}-row subsample' if size else f' train ({n})'):<44}{wall:>8.1f}{cpu:>7.1f}{rss:>9.0f}"
                      f"{_heldout_mean(model, held):>18.4f}  {note}", flush=True)
                if series == "seriesA_grid" and size is None:
                    prediction_table(model, held, tmp)


#: Neighbourhood sizes of the local predictor's rows in :func:`prediction_table`.
PREDICT_NEIGHBORS = (256, 384, 512, 1024)


def prediction_table(model_path, held, tmp):
    """Prediction rate of a fitted model with the exact predictor, the predictor 'auto' chose
    when the model was saved, and the local one at a few neighbourhood sizes, in one run:
    points/s (wall, 2 threads) and per CPU s, the local predictor's check against the exact
    one (RMS difference over the exact model's predictive SD, per output, at check points
    near the sites; ``predictor='auto'`` needs <= LOCAL_TOLERANCE) and the held-out mean
    through ``postproc validate``.  Points: the model's sites, perturbed."""
    from kriging.scaling import LOCAL_TOLERANCE
    base = kriging.load(model_path)
    X = base.X_mean_ + base.X_std_ * base.S_
    rng = np.random.default_rng(5)
    Xp = X[rng.integers(0, len(X), N_RATE)] + rng.normal(0.0, 0.01, (N_RATE, X.shape[1])) * base.X_std_
    print(f"\nprediction, {os.path.basename(model_path)} ({len(X):,} sites); {N_RATE:,} points near the sites "
          f"(exact: 5,000); check: RMS(local - exact) / predictive SD, 'auto' uses local <= {LOCAL_TOLERANCE}")
    print(f"{'predictor':<26}{'build s':>8}{'points/s':>10}{'/CPU s':>9}{'check ratio':>22}{'held-out mean mm':>18}")
    for L in ("exact", "auto") + PREDICT_NEIGHBORS:
        k = kriging.load(model_path)
        if L == "exact":
            k.predictor = "exact"
        elif L != "auto":
            k.predictor, k.n_neighbors, k.local_, k.local_check_ = "local", L, None, None
        t = time.perf_counter()
        k.predict(Xp[:10])                       # builds the local predictor if not stored
        build = time.perf_counter() - t
        local = k.predictor_ == "local"
        pts = Xp if local else Xp[:5000]
        best = (float("inf"), 0.0)
        for _ in range(2 if local else 1):
            t, c = time.perf_counter(), time.process_time()
            k.predict(pts)
            best = min(best, (time.perf_counter() - t, time.process_time() - c))
        chk = "-"
        if L != "exact":
            ratio = k.local_check().get("ratio")        # absent in files of older versions
            chk = " ".join(f"{r:.3f}" for r in ratio) if ratio else "-"
        path = os.path.join(tmp, f"predict_{L}.npz")
        k.save(path, metadata=k.metadata_)
        if L == "auto":
            name = f"auto: {k.local_[0].neighbors.shape[1]} neighbours" if local else "auto: exact"
        else:
            name = "exact" if L == "exact" else f"local, {L} neighbours"
        name += " (f32)" if local and k.local_[0].single else ""
        print(f"{name:<26}{build if local else 0.0:>8.1f}{len(pts) / best[0]:>10,.0f}{len(pts) / best[1]:>9,.0f}"
              f"{chk:>22}{_heldout_mean(path, held):>18.4f}", flush=True)


if __name__ == "__main__":
    main()
