"""Generate a large KSS 8.3 program with N points for benchmarks, in one of three styles.

    python samples/programs/make_large.py N OUTDIR [inline-form|data-list|offline]

writes ``OUTDIR/large_N.src`` and ``OUTDIR/large_N.dat`` (CRLF, KRC4 number style) with N
points on a raster over the wing panel (BASE_DATA[2], TOOL_DATA[1]) with the S and T the
KR 500-3 has there (the raster lies in the measured drilling box, tool forward as in the
samples). Styles:

``inline-form`` (default)
    as the teach pendant writes it: every point an inline form (FOLD, ``FDAT_ACT``,
    ``BAS(#PTP_PARAMS,..)``) with its E6POS, FDAT and a PDAT/LDAT in the ``.dat``;
``data-list``
    ``$TOOL``/``$BASE`` set once, ``PTP XP1`` / ``LIN XP2 C_DIS`` with the E6POS in the ``.dat``;
``offline``
    as offline-programming and CAM post-processors write a generated drilling program:
    literal aggregates in the motions (``LIN {X ..,Y ..,Z ..,A ..,B ..,C ..} C_DIS``, PTPs
    with S and T), ``$TOOL``/``$BASE`` from the data of ``$config.dat``, an almost empty ``.dat``.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

R8 = "%R 8.3.38,%MKUKATPBASIS,%CMOVE"


def _f9(x: float) -> str:
    if x == 0:
        return "0.0"
    n = len(str(int(abs(x)))) if abs(x) >= 1 else 0
    return f"{x:.{max(9 - n, 1)}f}"


def _status_turn(frames_base: np.ndarray):
    """S and T the KR 500-3 has at each point (TOOL_DATA[1], BASE_DATA[2] of the sample $config.dat)."""
    from kinematics import frame_to_matrix, load_robot
    from kinematics.ik import ik

    robot = load_robot("kr500-3")
    tool = frame_to_matrix([0.452100009, -0.312700003, 351.284485, 0.0, -90.0, 0.0])
    base = frame_to_matrix([2041.88318, -438.221497, 812.440613, 0.412699997, -0.203500003, 0.118600003])
    sol = ik(robot, base @ frame_to_matrix(frames_base), tool=tool)
    if not sol.ok.all():
        raise SystemExit(f"{(~sol.ok).sum()} raster points are not reachable")
    return sol.status, sol.turn


STYLES = ("inline-form", "data-list", "offline")


def _inline_forms(src, dat, xs, ys, zs, bs, status, turn):
    for i in range(1, len(xs) + 1):
        x, y, z, b = xs[i - 1], ys[i - 1], zs[i - 1], bs[i - 1]
        p = f"P{i}"
        lin = i % 2 == 0
        if lin:
            src += [f";FOLD LIN {p} CONT Vel=0.2 m/s CPDAT1 Tool[1]:DRILL_EE Base[2]:WING_PANEL_FWD;%{{PE}}{R8},%VLIN,%P 1:LIN, 2:{p}, 3:C_DIS C_DIS, 5:0.2, 7:CPDAT1",
                    "$BWDSTART=FALSE", "LDAT_ACT=LCPDAT1", f"FDAT_ACT=F{p}", "BAS(#CP_PARAMS,0.2)", f"LIN X{p} C_DIS C_DIS", ";ENDFOLD"]
        else:
            src += [f";FOLD PTP {p} CONT Vel=100 % PDAT1 Tool[1]:DRILL_EE Base[2]:WING_PANEL_FWD;%{{PE}}{R8},%VPTP,%P 1:PTP, 2:{p}, 3:C_DIS, 5:100, 7:PDAT1",
                    "$BWDSTART=FALSE", "PDAT_ACT=PPDAT1", f"FDAT_ACT=F{p}", "BAS(#PTP_PARAMS,100)", f"PTP X{p} C_DIS", ";ENDFOLD"]
        dat.append(f"DECL E6POS X{p}={{X {_f9(x)},Y {_f9(y)},Z {_f9(z)},A 0.0,B {_f9(b)},C 0.0,"
                   f"S {status[i - 1]},T {turn[i - 1]},E1 0.0,E2 0.0,E3 0.0,E4 0.0,E5 0.0,E6 0.0}}")
        dat.append(f'DECL FDAT F{p}={{TOOL_NO 1,BASE_NO 2,IPO_FRAME #BASE,POINT2[] " ",TQ_STATE FALSE}}')
    dat.insert(6, "DECL PDAT PPDAT1={VEL 100.000,ACC 100.000,APO_DIST 100.000,APO_MODE #CDIS,GEAR_JERK 100.000,EXAX_IGN 0}")
    dat.insert(7, "DECL LDAT LCPDAT1={VEL 0.200000,ACC 100.000,APO_DIST 100.000,APO_FAC 50.0000,AXIS_VEL 100.000,"
                  "AXIS_ACC 100.000,ORI_TYP #VAR,CIRC_TYP #BASE,JERK_FAC 50.0000,GEAR_JERK 100.000,EXAX_IGN 0}")


def make(n: int, style: str = "inline-form") -> tuple[bytes, bytes]:
    """(src bytes, dat bytes) of a program with ``n`` points in ``style`` (see the module doc)."""
    src = [
        "&ACCESS RVP", "&REL 1", "&PARAM EDITMASK = *", "&PARAM TEMPLATE = C:\\KRC\\Roboter\\Template\\vorgabe",
        f"DEF large_{n}( )", ";FOLD INI;%{PE}", "  ;FOLD BASISTECH INI",
        "    GLOBAL INTERRUPT DECL 3 WHEN $STOPMESS==TRUE DO IR_STOPM ( )", "    INTERRUPT ON 3 ",
        "    BAS (#INITMOV,0 )", "  ;ENDFOLD (BASISTECH INI)", ";ENDFOLD (INI)", "",
    ]
    dat = ["&ACCESS RVP", "&REL 1", f"DEFDAT  large_{n}", ";FOLD EXTERNAL DECLARATIONS;%{PE}%MKUKATPBASIS,%CEXT,%VCOMMON,%P",
           "EXT  BAS (BAS_COMMAND  :IN,REAL  :IN )", ";ENDFOLD (EXTERNAL DECLARATIONS)"]
    cols = 40
    idx = np.arange(n)
    r_all, c_all = np.divmod(idx, cols)
    xs = 40.0 + (c_all * 11.125) % 440.0
    ys = 30.0 + (r_all * 7.375) % 820.0
    zs = 28.0 + 0.0125 * xs + np.where((idx + 1) % 2 == 1, 60.0, 0.0)
    bs = -0.5 + 0.001 * c_all
    status, turn = _status_turn(np.column_stack([xs, ys, zs, np.zeros(n), bs, np.zeros(n)]))
    if style == "inline-form":
        _inline_forms(src, dat, xs, ys, zs, bs, status, turn)
    elif style in ("data-list", "offline"):
        src += ["$TOOL=TOOL_DATA[1]", "$BASE=BASE_DATA[2]", "$VEL.CP=0.2", "$APO.CDIS=0.5"]
        for i in range(1, n + 1):
            x, y, z, b = _f9(xs[i - 1]), _f9(ys[i - 1]), _f9(zs[i - 1]), _f9(bs[i - 1])
            st = f",S {status[i - 1]},T {turn[i - 1]}"
            ptp = i % 2 == 1
            if style == "offline":
                agg = f"{{X {x},Y {y},Z {z},A 0.0,B {b},C 0.0{st if ptp else ''}}}"
                src.append(f"PTP {agg} C_PTP" if ptp else f"LIN {agg} C_DIS")
            else:
                dat.append(f"DECL E6POS XP{i}={{X {x},Y {y},Z {z},A 0.0,B {b},C 0.0{st},"
                           "E1 0.0,E2 0.0,E3 0.0,E4 0.0,E5 0.0,E6 0.0}")
                src.append(f"PTP XP{i} C_PTP" if ptp else f"LIN XP{i} C_DIS")
    else:
        raise ValueError(f"unknown style {style!r}: expected {', '.join(STYLES)}")
    src.append("END")
    dat.append("ENDDAT")
    return ("\r\n".join(src) + "\r\n").encode("latin-1"), ("\r\n".join(dat) + "\r\n").encode("latin-1")


def main(argv: list[str]) -> int:
    n = int(argv[1]) if len(argv) > 1 else 10000
    out = Path(argv[2]) if len(argv) > 2 else Path(".")
    out.mkdir(parents=True, exist_ok=True)
    s, d = make(n, argv[3] if len(argv) > 3 else "inline-form")
    (out / f"large_{n}.src").write_bytes(s)
    (out / f"large_{n}.dat").write_bytes(d)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
