"""End-to-end compensation speed: a 10,000-target program (parse, resolve, IK, predict,
iterate, write), excluding the fit. Target (issue 5): ≥ 20,000 targets/s.

One row per program style of ``samples/programs/make_large.py``: ``offline`` (literal
aggregates in the motions, as offline-programming/CAM post-processors write generated
drilling programs), ``data-list`` (``PTP XP1`` with the E6POS in the ``.dat``) and
``inline-form`` (KSS 8.3 teach-pendant inline forms: a FOLD, FDAT_ACT and BAS call per point,
E6POS + FDAT in the ``.dat``: twice the bytes per point). The peer in the same run is the
straightforward way to do the same job: a Python loop that compensates one target at a time
with the same libraries (a few hundred targets, extrapolated).
Run: ``python benchmarks/bench_compensate.py [N]``.
"""

from __future__ import annotations

import importlib.util
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from kinematics import load_robot
from kinematics.cell import DRILLING_TOOL, measure, sample_poses
from kriging import select
from postproc.compensation import compensate_cartesian
from postproc.errormodel import ErrorModel, TrainingRegion, nominal_errors
from postproc.fileio import atomic_write_many
from postproc.krl import load_program
from postproc.program_compensation import compensate_program

SAMPLES = Path(__file__).resolve().parent.parent / "samples" / "programs"


def main(n: int = 10_000, repeat: int = 3) -> None:
    robot = load_robot("kr500-3")
    rng = np.random.default_rng(5)
    m = measure(robot, sample_poses(500, rng), rng, tool=DRILLING_TOOL)
    err = nominal_errors(robot, m.axes_rad, m.xyz_mm, DRILLING_TOOL)
    t0 = time.perf_counter()
    krig = select(m.axes_rad, err, nugget="estimate").best_model  # as 'postproc fit --corr auto'
    t_fit = time.perf_counter() - t0
    model = ErrorModel(krig, robot, DRILLING_TOOL, TrainingRegion.of(m.axes_rad, m.xyz_mm))

    spec = importlib.util.spec_from_file_location("make_large", SAMPLES / "make_large.py")
    make_large = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(make_large)
    print(f"model {krig.corr} (selected as by 'fit --corr auto', not counted: {t_fit:.2f} s); "
          f"{n:,} targets per program; best of {repeat} runs; target >= 20,000 targets/s")
    stages = ("parse", "resolve", "compensate", "write")
    print(f"{'program style':<13}{'MB':>6}" + "".join(f"{s + ' s':>13}" for s in stages)
          + f"{'total s':>9}{'targets/s':>11}{'w/ report':>11}  ")
    last = None
    for style in make_large.STYLES:
        src, dat = make_large.make(n, style)
        best, best_mse = None, None
        for _ in range(repeat):
            t, t_mse, prog, res = _run(src, dat, model, robot, n)
            if best is None or sum(t.values()) < sum(best.values()):
                best = t
            best_mse = t_mse if best_mse is None else min(best_mse, t_mse)
        total = sum(best.values())
        with_report = total - best["compensate"] + best_mse
        print(f"{style:<13}{(len(src) + len(dat)) / 1e6:6.2f}" + "".join(f"{best[s]:13.3f}" for s in stages)
              + f"{total:9.3f}{n / total:11,.0f}{n / with_report:11,.0f}  "
              + ("ok" if n / total >= 20_000 else "MISS") + f" ({res.n_compensated:,} compensated)")
        last = prog

    # peer: one target at a time, same libraries
    peers = [u for u in last.targets if u.compensable][:200]
    k = len(peers)
    t0 = time.perf_counter()
    for u in peers:
        compensate_cartesian(robot, model, u.pose_in_robot()[None], tool=u.tool_matrix, status=[u.status], turn=[u.turn])
    per_target = (time.perf_counter() - t0) / k
    print(f"peer: per-target loop with the same libraries (IK, predict, iterate; no parse/write): "
          f"{1 / per_target:,.0f} targets/s")
    print("'w/ report': the same with the predicted MSE of every target (--report/--json)")


def _run(src: bytes, dat: bytes, model, robot, n: int):
    name = f"large_{n}"
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        (tmp / f"{name}.src").write_bytes(src)
        (tmp / f"{name}.dat").write_bytes(dat)
        (tmp / "$config.dat").write_bytes((SAMPLES / "$config.dat").read_bytes())
        t = {}
        t0 = time.perf_counter()
        prog = load_program(tmp / f"{name}.src", config=tmp / "$config.dat")
        t["parse"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        _ = prog.targets
        t["resolve"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        res = compensate_program(prog, model, robot, with_mse=False)
        t["compensate"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        atomic_write_many({tmp / "out" / f"{name}.src": prog.src.dump(), tmp / "out" / f"{name}.dat": prog.dat.dump()})
        t["write"] = time.perf_counter() - t0
        prog_r = load_program(tmp / f"{name}.src", config=tmp / "$config.dat")
        _ = prog_r.targets
        t0 = time.perf_counter()
        compensate_program(prog_r, model, robot, with_mse=True)
        t_mse = time.perf_counter() - t0
    return t, t_mse, prog, res


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 10_000)
