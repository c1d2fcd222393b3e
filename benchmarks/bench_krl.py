"""Speed of postproc.krl: parse + dump throughput and target resolution time.

    python benchmarks/bench_krl.py [N_POINTS]

Targets: parse + dump >= 10 MB/s; resolving the targets of a 10,000-point program <= 0.5 s.
"""

from __future__ import annotations

import importlib.util
import sys
import time
from pathlib import Path

import numpy as np

from postproc import krl

ROOT = Path(__file__).resolve().parents[1]
SAMPLES = ROOT / "samples" / "programs"


def _make_large():
    spec = importlib.util.spec_from_file_location("make_large", SAMPLES / "make_large.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod.make


def _best(fn, repeat=5):
    """Best of ``repeat`` runs, in CPU seconds of this process (wall time on a shared machine
    also counts other jobs; the two agree on an idle one)."""
    best = float("inf")
    out = None
    for _ in range(repeat):
        t0 = time.process_time()
        out = fn()
        best = min(best, time.process_time() - t0)
    return best, out


def main(argv) -> int:
    n = int(argv[1]) if len(argv) > 1 else 10000
    src_b, dat_b = _make_large()(n)
    config = krl.parse((SAMPLES / "$config.dat").read_bytes(), "$config.dat")
    rows = []
    for label, data, name in (("large .src", src_b, f"large_{n}.src"), ("large .dat", dat_b, f"large_{n}.dat")):
        t, doc = _best(lambda: krl.parse(data, name).dump())
        assert doc == data
        rows.append((f"parse+dump {label}", f"{len(data) / 1e6:.2f} MB", f"{t * 1e3:.1f} ms", f"{len(data) / 1e6 / t:.1f} MB/s", ">= 10 MB/s"))
    both = src_b + dat_b
    t_all = rows and (len(both) / 1e6) / sum(
        _best(lambda d=d, nm=nm: krl.parse(d, nm).dump())[0] for d, nm in ((src_b, "a.src"), (dat_b, "a.dat")))
    rows.append(("parse+dump program", f"{len(both) / 1e6:.2f} MB", "", f"{t_all:.1f} MB/s", ">= 10 MB/s"))
    src = krl.parse(src_b, f"large_{n}.src")
    dat = krl.parse(dat_b, f"large_{n}.dat")
    t, targets = _best(lambda: krl.resolve_targets(src, dat, config), repeat=3)
    ok = sum(t_.compensable for t_ in targets)
    rows.append((f"resolve {len(targets)} targets", "", f"{t * 1e3:.1f} ms", f"{ok} compensable", "<= 500 ms"))
    t_edit, _ = _best(lambda: [tg.set_xyz(tg.values["X"] + 0.01234, tg.values["Y"], tg.values["Z"] - 0.5) for tg in targets], repeat=1)
    rows.append((f"set_xyz on {len(targets)} targets", "", f"{t_edit * 1e3:.1f} ms", "one call per target", ""))
    xyz = np.array([[tg.values["X"] - 0.01234, tg.values["Y"], tg.values["Z"] + 0.5] for tg in targets])
    t_many, _ = _best(lambda: krl.set_xyz_many(targets, xyz), repeat=1)
    rows.append((f"set_xyz_many, {len(targets)} targets", "", f"{t_many * 1e3:.1f} ms", "one call", ""))
    t_dump, _ = _best(lambda: dat.dump())
    rows.append(("dump edited .dat", "", f"{t_dump * 1e3:.1f} ms", "", ""))
    head = ("case", "size", "CPU time", "rate", "target")
    w = [max(len(r[i]) for r in rows + [head]) for i in range(5)]
    for r in [head] + rows:
        print("  ".join(c.ljust(x) for c, x in zip(r, w)))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
