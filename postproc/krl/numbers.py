"""KRL number spellings: reading them and writing a new value in the style of the old one.

Writing rule (:func:`format_like`), chosen so a compensated program keeps the look of the
file the controller wrote and still resolves 0.1 µm:

* fixed point stays fixed point with at least as many decimals as the original and never
  fewer than ``min_decimals`` (4, i.e. 1e-4 mm); when the original is written the way the
  controller writes REALs (at most 9 significant digits) the decimals are capped so the new
  spelling has at most 9 significant digits, but never below ``min_decimals``;
  trailing zeros are kept (``-150.000`` → ``-150.0012``, ``1190.05884`` → ``1190.05931``);
* an integer spelling (``X 10``) stays an integer only if the new value is integral;
* exponent spellings (``1.00000E+19``) keep the exponent letter, exponent sign and width;
* a leading ``+`` is kept for non-negative values; ``-0.0000`` is written ``0.0000``.

Integers (S, T, TOOL_NO...) keep decimal, ``'B0101'`` binary or ``'HFF'`` hexadecimal
spelling with at least the original digit count (:func:`format_int_like`).
"""

from __future__ import annotations

import math
import re

import numpy as np

NUMBER_RE = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[Ee][+-]?\d+)?")
BINHEX_RE = re.compile(r"'[BbHh] ?[0-9A-Fa-f]*'")
_PARTS = re.compile(r"([+-]?)(\d*)(?:(\.)(\d*))?(?:([Ee])([+-]?)(\d+))?\Z")

#: Never fewer decimals than this when rewriting a REAL (1e-4 mm resolution).
MIN_DECIMALS = 4


def parse_number(text: str) -> float:
    """Value of a KRL numeric literal (REAL, INT, ``'B..'`` or ``'H..'``)."""
    t = text.strip()
    if t.startswith("'"):
        return float(parse_int(t))
    return float(t)


def parse_int(text: str) -> int:
    """KRL integer literal: decimal, ``'B0101'`` binary or ``'HFF'`` hexadecimal."""
    t = text.strip()
    if t.startswith("'") and t.endswith("'") and len(t) >= 3:
        kind, digits = t[1].upper(), t[2:-1].strip()
        return int(digits, 2 if kind == "B" else 16)
    return int(t)


def format_like(value: float, original: str, min_decimals: int = MIN_DECIMALS) -> str:
    """``value`` spelled in the style of the number token ``original`` (see module doc)."""
    value = float(value)
    if value - value != 0.0:      # inf or nan
        raise ValueError(f"cannot write non-finite value {value!r}")
    m = _PARTS.match(original.strip())
    if not m or original.strip().startswith("'"):
        raise ValueError(f"not a KRL REAL spelling: {original!r}")
    sign, ip, dot, frac, e, esign, edigits = m.groups()
    if e:
        frac = frac or ""
        # exponent spelling: enough mantissa digits for 1e-4 absolute resolution
        exp = int(math.floor(math.log10(abs(value)))) if value != 0 else 0
        d = max(len(frac), min(15, exp + min_decimals))
        s = f"{value:.{d}E}"
        mant, ex = s.split("E")
        exn = int(ex)
        es = "-" if exn < 0 else ("+" if esign == "+" else "")
        s = f"{mant}{e}{es}{abs(exn):0{max(1, len(edigits))}d}"
    elif not dot and value == int(value) and abs(value) < 1e15:
        s = str(int(value))
    else:
        d = len(frac) if frac else 0
        if d < min_decimals:
            d = min_decimals
        if len((ip + frac).lstrip("0") if frac else ip.lstrip("0")) <= 9:
            a = abs(value)
            cap = 9 - (len(str(int(a))) if a >= 1 else 0)
            if cap < d:
                d = cap if cap > min_decimals else min_decimals
        s = f"{value:.{d}f}"
    if s[0] == "-" and float(s) == 0.0:
        s = s[1:]
    if sign == "+" and s[0] != "-":
        s = "+" + s
    return s


_FIXED = re.compile(r"-?(?:\d+\.\d*|\.\d+)\Z")
_ALL_FIXED = re.compile(r"(?:-?+(?:\d++\.\d*+|\.\d++)\n)*+-?+(?:\d++\.\d*+|\.\d++)")   # joined by newlines


def format_many(values, originals, min_decimals: int = MIN_DECIMALS) -> list[str]:
    """:func:`format_like` of many values at once (the same spellings).

    Fixed-point originals (the controller's spelling) are handled together: their decimals
    from string lengths, the integer digits of the new values with numpy, and one ``%``
    formatting per distinct decimals count; other spellings go through :func:`format_like`.
    """
    vals = np.asarray(values, dtype=float).reshape(-1)
    if len(vals) != len(originals):
        raise ValueError(f"{len(vals)} values for {len(originals)} spellings")
    if len(vals) < 32:       # a few numbers: numpy's per-call cost is more than it saves
        return [format_like(v, o, min_decimals) for v, o in zip(vals.tolist(), originals)]
    out: list = [None] * len(vals)
    if _ALL_FIXED.fullmatch("\n".join(originals)):     # the usual case: one match checks them all
        fast = list(range(len(vals)))
    else:
        fast = []
        for i, o in enumerate(originals):
            if _FIXED.match(o):
                fast.append(i)
            else:
                out[i] = format_like(vals[i], o, min_decimals)
        if not fast:
            return out
    # decimals and significant digits of the fixed-point spellings, by numpy
    arr = np.array([originals[i] for i in fast])
    dec = np.char.str_len(arr) - np.char.find(arr, ".") - 1
    s = np.char.lstrip(arr, "-0.")
    capped = np.char.str_len(s) - (np.char.find(s, ".") >= 0) <= 9
    v = vals[fast]
    if not np.all(np.isfinite(v)):
        raise ValueError(f"cannot write non-finite value {v[~np.isfinite(v)][0]!r}")
    whole = np.floor(np.abs(v))
    with np.errstate(divide="ignore"):
        nint = np.where(whole >= 1, np.floor(np.log10(np.maximum(whole, 1.0))) + 1, 0.0)
    nint -= (nint > 0) & (10.0 ** (nint - 1) > whole)       # log10 rounded up at 10^k - tiny
    nint += (nint > 0) & (10.0 ** nint <= whole)
    d = np.maximum(np.asarray(dec), min_decimals)
    d = np.where(capped, np.maximum(min_decimals, np.minimum(d, 9 - nint)), d).astype(int)
    fast = np.asarray(fast)
    # '-0.0000' is written '0.0000': only negative values below one unit of the last decimal
    tiny = np.signbit(v) & (v > -(10.0 ** -d.astype(float)))   # -0.0 included
    for dv in np.unique(d).tolist():
        sel = np.flatnonzero(d == dv)
        texts = (("%." + str(dv) + "f|") * len(sel) % tuple(v[sel].tolist())).split("|")
        idx = fast[sel].tolist()
        for k in np.flatnonzero(tiny[sel]).tolist():
            s = texts[k]
            if float(s) == 0.0:
                texts[k] = s[1:]
        for i, s in zip(idx, texts):
            out[i] = s
    return out


def format_int_like(value: int, original: str) -> str:
    """Integer ``value`` in the spelling of ``original`` (decimal, ``'B..'`` or ``'H..'``)."""
    value = int(value)
    t = original.strip()
    if t.startswith("'") and len(t) >= 3:
        if value < 0:
            raise ValueError(f"cannot write negative {value} as {original!r}")
        kind = t[1]
        space = " " if t[2:3] == " " else ""
        digits = t[2:-1].strip()
        body = format(value, "b" if kind in "Bb" else "X")
        if kind in "h" or (digits and digits.islower()):
            body = body.lower()
        return f"'{kind}{space}{body.zfill(len(digits))}'"
    return str(value)
