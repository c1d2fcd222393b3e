"""Target resolution: every literal target of a program with the tool and base it is reached with.

:func:`resolve_targets` walks the main routine of a ``.src`` in statement order, tracking
``$TOOL``, ``$BASE``, ``FDAT_ACT`` and ``$IPO_MODE`` through

* inline forms: ``FDAT_ACT=FP1`` + ``BAS(#FRAMES)`` / ``BAS(#PTP_PARAMS,..)`` / ``BAS(#CP_PARAMS,..)``
  (TOOL_NO/BASE_NO/IPO_FRAME of the FDAT, looked up in the ``.dat``, then ``$config.dat``);
* ``BAS(#TOOL,n)``, ``BAS(#BASE,n)``; ``$TOOL=``/``$BASE=`` with ``TOOL_DATA[n]``,
  ``BASE_DATA[n]``, ``$NULLFRAME``, literal frames, literal FRAME variables and the ``:``
  operator between them;
* spline ``WITH`` clauses (``$TOOL=STOOL2(F)``, ``$BASE=SBASE(F.BASE_NO)``,
  ``$IPO_MODE=SIPO_MODE(F.IPO_FRAME)``) on a SPLINE block (valid for all its segments) or a
  single spline motion (valid for that motion);
* IF/ELSE and SWITCH branches (each branch from the state before it; where branches end with
  different frames the frame is unknown afterwards), FOR loops with literal bounds (unrolled,
  so ``P[I]`` resolves to each element in execution order), other loops (resolved with the
  state merged over iterations), calls of routines in the same ``.src`` (their effect on the
  frames is followed; their own targets are resolved once, from the state common to every call
  site, or as unknown when the call sites disagree or the routine is an interrupt/trigger
  routine).

Rules (documented choices):

* Every use of a target by a motion is listed separately (``motion``, ``motion_line``); uses of
  one literal share :attr:`Target.decl`. A literal used by several motions is compensable only
  if every use is compensable with the same tool and base.
* Declared position literals (E6POS/POS/FRAME/E6AXIS/AXIS, scalars and array elements) that no
  motion uses are listed with ``motion=None``, not compensable.
* Not compensable, with the reason: relative motions (``_REL``), targets composed with ``:``,
  system variables or expressions, variables assigned at run time (``P.X=...``, ``P=F(...)``,
  passed to a routine whose parameter is not ``:IN``), array elements with an index not known
  statically, partial aggregates, values that are not literal numbers, targets in
  ``$config.dat`` (global data is not rewritten), unknown/undefined/run-time-written
  TOOL_DATA/BASE_DATA, ``$IPO_MODE=#TCP`` (external TCP), and every target whose tool or base
  cannot be followed. E6AXIS/AXIS targets need a known tool (they are compensated in joint
  space through the Jacobian at the TCP) but no base.
* Calls of routines that are not in the ``.src`` (external) are assumed to leave ``$TOOL`` and
  ``$BASE`` unchanged. ``GOTO`` is not followed (statement order is used).
* After a spline motion or block whose ``WITH`` sets ``$TOOL``/``$BASE`` to something other
  than the current frame, the frame is taken as unknown (whether it persists is not relied on).
* A variable declared in the ``.src`` and assigned exactly once, at the top level of the same
  routine, from a literal aggregate before the motion (``HOME={AXIS: A1 0,...}`` then
  ``PTP HOME``) is a literal target edited in the ``.src``.

Matrices are 4×4 in mm (``kinematics.frames``): ``tool_matrix`` is TCP in flange,
``base_matrix`` the base in $WORLD, ``robroot_matrix`` ``$ROBROOT`` (``None`` when no
``$machine.dat`` was given; :meth:`Target.pose_in_robot` then takes it as identity).
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from kinematics.frames import compose, frame_to_matrix, inverse

from .aggregate import _NUMSTART, AXIS_FIELDS, POS_FIELDS, Aggregate, parse_aggregate, value_kind
from .document import Block, Document, Routine, Stmt, TokenRef, ValueRef
from .errors import KrlSyntaxError
from .gcpause import paused_gc
from .numbers import NUMBER_RE

__all__ = ["Target", "FrameRef", "resolve_targets", "frames_of", "set_xyz_many", "POSITION_TYPES"]

POSITION_TYPES = frozenset({"E6POS", "POS", "FRAME", "E6AXIS", "AXIS"})
_CART = frozenset({"E6POS", "POS", "FRAME"})
_AXIS_SET = frozenset(AXIS_FIELDS)
_XYZ_FIELDS = frozenset("XYZ")
_POS_SET = frozenset(POS_FIELDS)
_EYE = np.eye(4)
_EYE.setflags(write=False)

_ID = r"[A-Za-z_$][\w$]*"
_VAR = re.compile(r"\s*(" + _ID + r")\s*(?:\[([^\]]*)\])?\s*\Z")
_INT = re.compile(r"\s*([+-]?\d+)\s*\Z")
_APPROX = re.compile(r"(?:[ \t]+(?:C_PTP|C_DIS|C_ORI|C_VEL|C_SPL|#TOOL|#BASE))+[ \t]*\Z", re.I)
_WITH = re.compile(r"[ \t]WITH[ \t]", re.I)
_BAS = re.compile(r"[ \t]*BAS[ \t]*\([ \t]*#(\w+)[ \t]*(?:,([^)]*))?\)", re.I)
_FOR = re.compile(r"[ \t]*FOR[ \t]+(" + _ID + r")[ \t]*=(.*?)[ \t]TO[ \t](.*?)(?:[ \t]STEP[ \t](.*?))?[ \t]*\Z", re.I)
_DATA_IDX = re.compile(r"\s*(TOOL_DATA|BASE_DATA)\s*\[([^\]]*)\]\s*\Z", re.I)
_STOOL2 = re.compile(r"\s*STOOL2\s*\(\s*(" + _ID + r")\s*\)\s*\Z", re.I)
_SBASE = re.compile(r"\s*SBASE\s*\(\s*(?:(" + _ID + r")\s*\.\s*BASE_NO|([+-]?\d+))\s*\)\s*\Z", re.I)
_SIPO = re.compile(r"\s*SIPO_MODE\s*\(\s*(" + _ID + r")\s*\.\s*IPO_FRAME\s*\)\s*\Z", re.I)
_DO_CALL = re.compile(r"\bDO[ \t]+(" + _ID + r")[ \t]*\(", re.I)
_CALLS = re.compile(r"(" + _ID + r")[ \t]*\(")
_MODE = re.compile(r":\s*(IN|OUT)\b", re.I)
_STATE_VARS = frozenset({"$TOOL", "$BASE", "FDAT_ACT", "$IPO_MODE"})
_CALLING_KINDS = frozenset({"assign", "call", "other", "motion", "interrupt", "trigger"})
_SPLINE_MOTIONS = frozenset({"SPTP", "SLIN", "SCIRC", "SPL", "SPTP_REL", "SLIN_REL", "SCIRC_REL"})
_CIRC_MOTIONS = frozenset({"CIRC", "SCIRC", "CIRC_REL", "SCIRC_REL"})
_NUM = NUMBER_RE.pattern
_XYZ = re.compile(r"\{[ \t]*(?:" + _ID + r"[ \t]*:(?!:)[ \t]*)?[Xx][ \t]+(" + _NUM + r")[ \t]*,[ \t]*[Yy][ \t]+("
                  + _NUM + r")[ \t]*,[ \t]*[Zz][ \t]+(" + _NUM + r")[ \t]*[,}]")
_FDAT_RX = re.compile(r"\{\s*TOOL_NO\s+(\d+)\s*,\s*BASE_NO\s+(\d+)\s*(?:,\s*IPO_FRAME\s+(#\w+)\s*)?[,}]", re.I)


class FrameRef(NamedTuple):
    """A tool or base as followed through the program: label, matrix, or why it is unknown."""

    label: str | None
    matrix: np.ndarray | None
    reason: str | None = None

    @property
    def known(self) -> bool:
        return self.matrix is not None and self.reason is None

    def key(self):
        return (self.label, self.reason)


def _unknown(reason: str) -> FrameRef:
    return FrameRef(None, None, reason)


NULLFRAME = FrameRef("$NULLFRAME", _EYE)


class _State(NamedTuple):
    tool: FrameRef
    base: FrameRef
    fdat: tuple        # (name or None, reason or None)
    ipo: tuple         # ('#BASE'|'#TCP'|None, reason)

    def key(self):
        return (self.tool.key(), self.base.key(), self.fdat, self.ipo)


def _merge(states: list[_State], what: str) -> _State:
    first = states[0]
    if all(s.key() == first.key() for s in states[1:]):
        return first
    def pick(attr, name):
        vals = [getattr(s, attr) for s in states]
        k0 = vals[0].key() if hasattr(vals[0], "key") else vals[0]
        if all((v.key() if hasattr(v, "key") else v) == k0 for v in vals[1:]):
            return vals[0]
        reason = f"{name} differs between {what}"
        return _unknown(reason) if attr in ("tool", "base") else (None, reason)
    return _State(pick("tool", "tool"), pick("base", "base"), pick("fdat", "FDAT_ACT"), pick("ipo", "$IPO_MODE"))


@dataclass(eq=False, slots=True)
class Target:
    """One use of a target by a motion (or a declared literal no motion uses).

    Attributes
    ----------
    index : position in the list returned by :func:`resolve_targets`.
    name : ``XP1``, ``P_DRILL[3]``, ``inline@12:5`` or the operand text for computed targets.
    file, line, col : where the literal values are written (the motion when there is none).
    motion : ``PTP``, ``LIN``, ``CIRC``, ``CIRC-aux``, ``SCIRC-aux``, ``SPL``, ``SLIN``,
        ``SCIRC``, ``SPTP``, ``*_REL``..., or ``None`` for a literal no motion uses.
    motion_file, motion_line : the motion statement.
    kind : ``E6POS``, ``POS``, ``FRAME``, ``E6AXIS``, ``AXIS`` or ``None`` (not a literal).
    values : numeric fields (upper-case names; S and T included as numbers).
    status, turn : S and T when written.
    tool, base : labels (``TOOL_DATA[1]``, ``$NULLFRAME``, ``BASE_DATA[1]:F_OFFS``...).
    tool_matrix, base_matrix, robroot_matrix : 4×4 (mm) when known.
    compensable, reason : whether the tool may rewrite the values, and why not.
    prev : index of the previous motion's target in execution order within the routine
        (the start point of this motion), or ``None``.
    decl : key shared by every use of one literal (``file:NAME`` or ``file:NAME[i]``).
    approx : approximation clause (``C_DIS`` ...) as written.
    refs : field name -> :class:`TokenRef` of every numeric value (for editing).
    """

    index: int
    name: str
    file: str
    line: int
    col: int
    motion: str | None
    motion_file: str | None
    motion_line: int | None
    kind: str | None
    _values: dict | None
    status: int | None
    turn: int | None
    tool: str | None
    base: str | None
    tool_matrix: np.ndarray | None
    base_matrix: np.ndarray | None
    robroot_matrix: np.ndarray | None
    compensable: bool
    reason: str | None
    prev: int | None = None
    decl: str | None = None
    approx: str | None = None
    routine: str | None = None
    doc: Document | None = field(default=None, repr=False)
    _agg: Aggregate | None = field(default=None, repr=False)
    _li: int = field(default=-1, repr=False)
    _refs: dict | None = field(default=None, repr=False)
    _edited: dict | None = field(default=None, repr=False)   # values written before ``values`` was read

    @property
    def values(self) -> dict:
        """Numeric fields (upper-case names) as floats; S and T included."""
        if self._values is None:
            self._values = {} if self._agg is None else self._agg.numbers()
            if self._edited:
                self._values.update(self._edited)
                self._edited = None
        return self._values

    def _written(self, new: dict) -> None:
        """Record values written to the literal (without reading all of them if not read yet)."""
        if self._values is not None:
            self._values.update(new)
        elif self._edited is not None:
            self._edited.update(new)
        else:
            self._edited = dict(new)

    @property
    def refs(self) -> dict:
        """Field name -> :class:`TokenRef` of every numeric value of the literal."""
        if self._refs is None:
            li = self._li
            self._refs = {} if self._agg is None else {
                k: TokenRef(li, f.start, f.end, f.text) for k, f in self._agg.fields.items() if f.kind in ("num", "bh")}
        return self._refs

    # ------------------------------------------------------------- geometry
    def frame(self) -> np.ndarray:
        """``[X, Y, Z, A, B, C]`` (mm, deg) of a Cartesian target."""
        return np.array([self.values[k] for k in POS_FIELDS], dtype=float)

    def axes_deg(self) -> np.ndarray:
        """``[A1..A6]`` (deg) of an E6AXIS/AXIS target."""
        return np.array([self.values[k] for k in AXIS_FIELDS], dtype=float)

    def pose_in_base(self) -> np.ndarray:
        """4×4 of the target in its base frame."""
        return frame_to_matrix(self.frame())

    def pose_in_robot(self) -> np.ndarray:
        """TCP pose in the robot root frame: ``inv($ROBROOT)·$BASE·target``."""
        if self.base_matrix is None:
            raise ValueError(f"{self.name}: base unknown ({self.reason})")
        root = _EYE if self.robroot_matrix is None else self.robroot_matrix
        return compose(inverse(root), self.base_matrix, self.pose_in_base())

    # ----------------------------------------------------------------- edits
    def _set(self, name: str, value: float) -> str:
        if self.doc is None:
            raise ValueError(f"{self.name}: not a literal target")
        ref = self._ref(name)
        if ref is None:
            raise ValueError(f"{self.name}: field {name} is not written as a number")
        text = self.doc.set_number(ref, value)
        self._written({name: float(value)})
        return text

    def _ref(self, name: str) -> TokenRef | None:
        if self._refs is not None or self._agg is None:
            return self.refs.get(name)
        f = self._agg.field(name)
        if f is None or f.kind not in ("num", "bh"):
            return None
        return TokenRef(self._li, f.start, f.end, f.text)

    def set_field(self, name: str, value: float) -> str:
        """Rewrite one numeric field (``X``, ``A1``...); returns the new spelling."""
        return self._set(name.upper(), value)

    def set_xyz(self, x: float, y: float, z: float) -> None:
        """Rewrite X, Y and Z of a Cartesian target; nothing else changes."""
        if self.kind not in _CART:
            raise ValueError(f"{self.name}: set_xyz needs an E6POS/POS/FRAME target, not {self.kind}")
        set_xyz_many([self], np.array([[x, y, z]], dtype=float))

    def set_axes(self, values) -> None:
        """Rewrite A1..A6 (deg) of an E6AXIS/AXIS target."""
        if self.kind not in ("E6AXIS", "AXIS"):
            raise ValueError(f"{self.name}: set_axes needs an E6AXIS/AXIS target, not {self.kind}")
        vals = list(values)
        if len(vals) != 6:
            raise ValueError("set_axes takes six values A1..A6")
        for k, v in zip(AXIS_FIELDS, vals):
            self._set(k, v)

    def set_status_turn(self, s: int | None = None, t: int | None = None) -> None:
        """Rewrite S and/or T keeping their spelling (decimal, 'B..' or 'H..')."""
        for k, v in (("S", s), ("T", t)):
            if v is None:
                continue
            ref = self._ref(k)
            if ref is None:
                raise ValueError(f"{self.name}: no {k} written")
            self.doc.set_int(ref, int(v))
            self._written({k: float(v)})

    def to_dict(self) -> dict:
        """JSON-ready description (frames as ``[X, Y, Z, A, B, C]``)."""
        from kinematics.frames import matrix_to_frame

        def fr(m):
            return None if m is None else [round(float(v), 6) for v in matrix_to_frame(m)]
        return {
            "index": self.index, "name": self.name, "file": self.file, "line": self.line, "col": self.col,
            "motion": self.motion, "motion_file": self.motion_file, "motion_line": self.motion_line,
            "routine": self.routine, "kind": self.kind, "values": self.values, "status": self.status,
            "turn": self.turn, "tool": self.tool, "base": self.base, "tool_frame": fr(self.tool_matrix),
            "base_frame": fr(self.base_matrix), "robroot_frame": fr(self.robroot_matrix),
            "compensable": self.compensable, "reason": self.reason, "prev": self.prev, "decl": self.decl,
            "approx": self.approx,
        }


class _Lit(NamedTuple):
    doc: Document
    name: str
    key: str
    kind: str | None
    agg: Aggregate
    li: int
    where: str         # 'dat', 'src', 'config', 'machine'


class _Mod(NamedTuple):
    line: int
    idx: str | None
    members: str
    depth: int
    routine: str
    value: ValueRef | None
    why: object        # Stmt of an assignment, or the message

    @property
    def what(self) -> str:
        if isinstance(self.why, str):
            return self.why
        st = self.why
        lhs = st.code[st.col0:self.value.start].strip().rstrip("=").strip()
        return f"{lhs} assigned at run time (line {st.line})"


_SPLIT_RX: dict = {}


def _split_top(text: str, sep: str, start: int = 0) -> list[tuple[int, str]]:
    """Split ``text`` at ``sep`` outside (), [], {} and strings; (offset, part) pairs."""
    if sep not in text:
        return [(start, text)]
    rx = _SPLIT_RX.get(sep)
    if rx is None:
        rx = _SPLIT_RX[sep] = re.compile(r'[()\[\]{}]|"[^"]*(?:"|\Z)|' + re.escape(sep))
    out, depth, last = [], 0, 0
    for m in rx.finditer(text):      # only brackets, strings and separators are visited
        ch = m.group()[0]
        if ch in "([{":
            depth += 1
        elif ch in ")]}":
            depth -= 1
        elif ch == sep and depth == 0:
            i = m.start()
            out.append((start + last, text[last:i]))
            last = i + 1
    out.append((start + last, text[last:]))
    return out


def _norm_idx(idx: str) -> str:
    return re.sub(r"\s+", "", idx)


class _Resolver:
    def __init__(self, src: Document, dat, config, machine):
        self.src, self.dat, self.config, self.machine = src, dat, config, machine
        self.routines = {r.name.upper(): r for r in src.routines}
        self.targets: list[Target] = []
        self.lit_cache: dict = {}
        self.frame_cache: dict = {}
        self.loopvars: dict[str, int] = {}
        self.prev: int | None = None
        self.call_states: dict[str, list] = {}
        self.dyn_index: dict[str, int] = {}
        self.frame_uses: dict[str, int] = {}
        self.used: set = set()
        self.consumed_aggs: set = set()
        self.active: list[str] = []
        self.routine_name = ""
        self.robroot = None
        self.modes = self._param_modes()
        self.mods: dict[str, list[_Mod]] = {}
        for r in src.routines:
            self._collect_mods(r.body, 0, r.name.upper())
        if machine is not None:
            ent = machine.data.get("$ROBROOT")
            if ent is not None and ent.value is not None:
                fr = self._frame_of_value(machine, ent.value, "$ROBROOT")
                if fr.matrix is None:
                    line = machine.original_line(ent.value.li)
                    raise KrlSyntaxError(machine.name, ent.value.li + 1, ent.value.start + 1,
                                         "expected a literal frame for $ROBROOT")
                self.robroot = fr.matrix

    # ------------------------------------------------------------ preparation
    def _param_modes(self) -> dict:
        modes = {}
        for r in self.src.routines:
            modes[r.name.upper()] = [("IN" if m and m.group(1).upper() == "IN" else "OUT")
                                     for m in (_MODE.search(p) for p in r.params.split(","))] if r.params.strip() else []
        for doc in (self.dat, self.src):
            if doc is None:
                continue
            for st in doc.statements:
                if st.kind == "other" and st.kw in ("EXT", "EXTFCT", "EXTP", "EXTFCTP"):
                    m = re.search(r"(" + _ID + r")\s*\(([^)]*)\)", st.code)
                    if m and m.group(1).upper() not in modes:
                        ps = m.group(2).split(",") if m.group(2).strip() else []
                        modes[m.group(1).upper()] = [
                            "IN" if (mm := _MODE.search(p)) and mm.group(1).upper() == "IN" else "OUT" for p in ps]
        return modes

    def _collect_mods(self, nodes, depth, routine):
        mods = self.mods
        for node in nodes:
            if type(node) is Block:
                for head, body in node.branches:
                    self._scan_calls(head, depth, routine)
                    self._collect_mods(body, depth + 1, routine)
                continue
            st = node
            kind = st.kind
            if kind == "assign" and st.kw[0] != "$":
                # recorded as (statement, depth, routine); made a _Mod when asked for (_mods_of):
                # most assigned names (FDAT_ACT, PDAT_ACT ...) are never asked about
                entry = mods.get(st.kw)
                if entry is None:
                    mods[st.kw] = [(st, depth, routine)]
                else:
                    entry.append((st, depth, routine))
            if "(" in st.code and kind in _CALLING_KINDS:
                self._scan_calls(st, depth, routine)

    def _mods_of(self, name: str) -> list:
        """Run-time modifications of ``name`` (:class:`_Mod`), in statement order."""
        mods = self.mods.get(name)
        if not mods:
            return []
        for i, m in enumerate(mods):
            if type(m) is tuple:
                st, depth, routine = m
                _, idx, members, ref = st.extra
                mods[i] = _Mod(st.line, None if idx is None else _norm_idx(idx), members.strip(), depth, routine,
                               ref, st)
        return mods

    def _scan_calls(self, st, depth, routine):
        code = st.code
        if "(" not in code:
            return
        for m in _CALLS.finditer(code):
            callee = m.group(1).upper()
            if callee == "BAS" or callee in ("STOOL2", "SBASE", "SIPO_MODE", "SLOAD", "SACC_CP", "SVEL_CP",
                                              "SORI_TYP", "SAPO", "SJERK", "USE_CM_PRO_VALUES"):
                continue
            args_start = m.end()
            depth_p, i = 1, args_start
            while i < len(code) and depth_p:
                if code[i] == "(":
                    depth_p += 1
                elif code[i] == ")":
                    depth_p -= 1
                i += 1
            args = _split_top(code[args_start:i - 1], ",")
            modes = self.modes.get(callee)
            for k, (_, a) in enumerate(args):
                vm = _VAR.match(a)
                if not vm or vm.group(1).startswith("$"):
                    continue
                if modes is not None and k < len(modes) and modes[k] == "IN":
                    continue
                name = vm.group(1).upper()
                if name in self.routines or _INT.match(a):
                    continue
                idx = vm.group(2)
                self.mods.setdefault(name, []).append(
                    _Mod(st.line, None if idx is None else _norm_idx(idx), "", depth, routine, None,
                         f"{a.strip()} passed to {m.group(1)}() at line {st.line} (may be modified)"))

    # ------------------------------------------------------------ data lookup
    def _lookup(self, name: str):
        """(doc, entry, where) of a data-list variable: .dat, then $config.dat, then $machine.dat."""
        for doc, where in ((self.dat, "dat"), (self.config, "config"), (self.machine, "machine")):
            if doc is not None:
                ent = doc.data.get(name)
                if ent is not None:
                    return doc, ent, where
        return None, None, None

    def _literal(self, doc, ref: ValueRef, name: str, key: str, type_name, where) -> _Lit | None:
        ck = (id(doc), ref.li, ref.start)
        lit = self.lit_cache.get(ck)
        if lit is not None:
            return lit
        line = doc.original_line(ref.li)
        if line[ref.start:ref.start + 1] != "{":
            return None
        agg = parse_aggregate(line, ref.start, doc.name, ref.li + 1)
        kind = (type_name or "").upper()
        if kind not in POSITION_TYPES:
            kind = agg.position_kind()
        lit = _Lit(doc, name, key, kind, agg, ref.li, where)
        self.lit_cache[ck] = lit
        return lit

    def _mod_reason(self, name: str, idx_key: str | None) -> str | None:
        mods = self._mods_of(name)
        if not mods:
            return None
        for m in mods:
            if m.idx is None or idx_key is None or m.idx == idx_key or not re.fullmatch(r"[\d,]+", m.idx):
                return m.what
        return None

    def _frame_of_value(self, doc, ref: ValueRef, label: str) -> FrameRef:
        line = doc.original_line(ref.li)
        if line[ref.start:ref.start + 1] != "{":
            return _unknown(f"{label} is not a literal frame")
        agg = parse_aggregate(line, ref.start, doc.name, ref.li + 1)
        vals = agg.numbers()
        missing = [k for k in POS_FIELDS if k not in vals]
        if missing and len(missing) == 6:
            return _unknown(f"{label} is not a frame")
        return FrameRef(label, frame_to_matrix([vals.get(k, 0.0) for k in POS_FIELDS]))

    def _data_frame(self, arr: str, n: int) -> FrameRef:
        fr = self.frame_cache.get((arr, n))
        if fr is not None:
            return fr
        arr = arr.upper()
        ck = (arr, n)
        label = f"{arr}[{n}]"
        if n == 0:
            fr = NULLFRAME
        elif (why := self._mod_reason(arr, str(n))) is not None:
            fr = FrameRef(label, None, why)
        elif self.config is None:
            fr = FrameRef(label, None, f"{label} unknown: no $config.dat given")
        else:
            ent = self.config.data.get(arr)
            ref = None if ent is None else ent.elements.get(str(n))
            typ = self.config.data.get(arr.replace("_DATA", "_TYPE"))
            tref = None if typ is None else typ.elements.get(str(n))
            ttext = None if tref is None else self.config.value_text(tref).strip().upper()
            if ref is None or ttext == "#NONE":
                extra = f" ({arr.replace('_DATA', '_TYPE')}[{n}]=#NONE)" if ttext == "#NONE" else ""
                fr = FrameRef(label, None, f"{label} not defined in {self.config.name}{extra}")
            elif ttext == "#TCP":
                fr = FrameRef(label, None, f"{label} is an external TCP ({arr.replace('_DATA', '_TYPE')}[{n}]=#TCP)")
            else:
                fr = self._frame_of_value(self.config, ref, label)
                if fr.reason is None:
                    fr = FrameRef(label, fr.matrix)
        self.frame_cache[ck] = fr
        return fr

    def _int_of(self, text: str) -> int | None:
        m = _INT.match(text)
        if m:
            return int(m.group(1))
        t = text.strip().upper()
        return self.loopvars.get(t)

    def _fdat(self, name: str):
        """(tool_no, base_no, ipo) of an FDAT variable, or a reason string."""
        key = name.upper()
        why = self._mod_reason(key, None)
        if why:
            return f"FDAT {name}: {why}"
        doc, ent, where = self._lookup(key)
        if ent is None or ent.value is None:
            return f"FDAT {name} not found in the data lists"
        m = _FDAT_RX.match(doc.original_line(ent.value.li), ent.value.start)
        if m:   # the controller's spelling: TOOL_NO, BASE_NO, IPO_FRAME first
            return int(m.group(1)), int(m.group(2)), (m.group(3) or "#BASE").upper()
        agg = doc.aggregate(ent.value)
        f_t, f_b = agg.number("TOOL_NO"), agg.number("BASE_NO")
        if f_t is None or f_b is None:
            return f"FDAT {name} has no literal TOOL_NO/BASE_NO"
        for field_name, v in (("TOOL_NO", f_t), ("BASE_NO", f_b)):
            if not np.isfinite(v) or v != int(v):
                f = agg.field(field_name)
                raise KrlSyntaxError(doc.name, ent.value.li + 1, f.start + 1,
                                     f"an integer {field_name} in FDAT {name}, found {f.text}")
        ipo = agg.texts.get("IPO_FRAME")
        return int(f_t), int(f_b), (ipo.upper() if ipo is not None else "#BASE")

    def _frames_from_fdat(self, state: _State, line: int) -> _State:
        name, why = state.fdat
        if name is None:
            r = why or f"BAS(#FRAMES) at line {line} without FDAT_ACT"
            return state._replace(tool=_unknown(r), base=_unknown(r), ipo=(None, r))
        fd = self._fdat(name)
        if isinstance(fd, str):
            return state._replace(tool=_unknown(fd), base=_unknown(fd), ipo=(None, fd))
        t, b, ipo = fd
        tool, base = self._data_frame("TOOL_DATA", t), self._data_frame("BASE_DATA", b)
        if tool is state.tool and base is state.base and state.ipo[0] == ipo and state.ipo[1] is None:
            return state      # the usual case: the next point of the same tool and base
        return _State(tool, base, state.fdat, (ipo, None))

    # ---------------------------------------------------------- frame values
    def eval_frame(self, st: Stmt, text: str, offset: int, what: str) -> FrameRef:
        parts = _split_top(text, ":", offset)
        labels, mats, reason = [], [], None
        for off, part in parts:
            p = part.strip()
            lead = len(part) - len(part.lstrip())
            fr = self._frame_operand(st, p, off + lead, len(parts) > 1)
            labels.append(fr.label or p)
            if fr.reason is not None or fr.matrix is None:
                reason = reason or fr.reason or f"{what} {p} unknown"
            else:
                mats.append(fr.matrix)
        label = ":".join(labels)
        if reason is not None:
            return FrameRef(label if len(parts) > 1 or labels[0] != text.strip() else labels[0], None,
                            f"{what} = {text.strip()} (line {st.line}): {reason}")
        return FrameRef(label, mats[0] if len(mats) == 1 else compose(*mats))

    def _frame_operand(self, st, p, off, composed) -> FrameRef:
        up = p.upper()
        if up == "$NULLFRAME":
            return NULLFRAME
        m = _DATA_IDX.match(p)
        if m:
            n = self._int_of(m.group(2))
            if n is None:
                return _unknown(f"index of {p} not known statically")
            return self._data_frame(m.group(1), n)
        if p.startswith("{"):
            line = self.src.original_line(st.li)
            agg = parse_aggregate(line, off, self.src.name, st.li + 1)
            vals = agg.numbers()
            bad = [k for k, t in agg.texts.items() if value_kind(t) not in ("num", "bh")]
            if bad:
                return _unknown(f"{', '.join(bad)} not literal numbers")
            if not composed and any(k not in vals for k in POS_FIELDS):
                return _unknown("partial frame aggregate (missing fields keep their run-time values)")
            return FrameRef(f"{{...}}@{st.line}", frame_to_matrix([vals.get(k, 0.0) for k in POS_FIELDS]))
        vm = _VAR.match(p)
        if vm and vm.group(2) is None and not up.startswith("$"):
            why = self._mod_reason(up, None)
            if why:
                return _unknown(why)
            doc, ent, where = self._lookup(up)
            if ent is not None and ent.value is not None:
                self.frame_uses.setdefault(up, st.line)
                return self._frame_of_value(doc, ent.value, vm.group(1))
            return _unknown(f"{p} is not a literal frame in the data lists")
        return _unknown(f"{p} is computed at run time")

    # ---------------------------------------------------------------- walking
    def run(self, nodes, state: _State, record: bool) -> _State:
        for node in nodes:
            if isinstance(node, Block):
                state = self.block(node, state, record)
                continue
            st = node
            k = st.kind
            if k == "motion":
                state = self.motion(st, state, record)
            elif k == "call":
                state = self.call(st, state, record)
            elif k == "assign":
                if st.kw in _STATE_VARS:
                    state = self.assign(st, state)
            elif k in ("interrupt", "trigger") and record:
                m = _DO_CALL.search(st.code)
                if m and m.group(1).upper() in self.routines:
                    self.call_states.setdefault(m.group(1).upper(), []).append(
                        _State(*(_unknown(f"{m.group(1)} runs as an {k} routine (line {st.line})"),) * 2,
                               (None, f"{k} routine"), (None, f"{k} routine")))
        return state

    def assign(self, st, state):
        name, idx, members, ref = st.extra
        kw = st.kw
        if members or (idx is not None and kw in ("$TOOL", "$BASE")):
            if kw in ("$TOOL", "$BASE"):
                r = _unknown(f"{kw}{members} changed at run time (line {st.line})")
                return state._replace(**{"tool" if kw == "$TOOL" else "base": r})
            if kw == "FDAT_ACT":
                return state._replace(fdat=(None, f"FDAT_ACT{members} changed at line {st.line}"))
            return state
        if kw in ("$TOOL", "$BASE"):
            text = self.src.original_line(st.li)[ref.start:ref.end]
            fr = self.eval_frame(st, text, ref.start, kw)
            return state._replace(**{"tool" if kw == "$TOOL" else "base": fr})
        if kw == "FDAT_ACT":
            text = self.src.original_line(st.li)[ref.start:ref.end].strip()
            vm = _VAR.match(text)
            if vm and vm.group(2) is None:
                return _State(state.tool, state.base, (vm.group(1), None), state.ipo)
            return state._replace(fdat=(None, f"FDAT_ACT={text} (line {st.line}) not a literal FDAT"))
        if kw == "$IPO_MODE":
            text = self.src.original_line(st.li)[ref.start:ref.end].strip().upper()
            if text in ("#BASE", "#TCP"):
                return state._replace(ipo=(text, None))
            return state._replace(ipo=(None, f"$IPO_MODE={text} (line {st.line})"))
        return state

    def call(self, st, state, record):
        m = _BAS.match(st.code)
        if m:
            cmd = m.group(1).upper()
            if cmd in ("FRAMES", "PTP_PARAMS", "CP_PARAMS"):
                return self._frames_from_fdat(state, st.line)
            if cmd in ("TOOL", "BASE"):
                n = self._int_of(m.group(2) or "")
                which = "tool" if cmd == "TOOL" else "base"
                if n is None:
                    return state._replace(**{which: _unknown(f"BAS(#{cmd},{m.group(2)}) at line {st.line}: "
                                                             "number not known statically")})
                return state._replace(**{which: self._data_frame(f"{cmd}_DATA", n)})
            return state
        cm = _CALLS.match(st.code, st.col0)
        callee = cm.group(1).upper() if cm else ""
        r = self.routines.get(callee)
        if r is None:
            return state      # external routine: assumed not to change $TOOL/$BASE
        if record:
            self.call_states.setdefault(callee, []).append(state)
        if callee in self.active:
            reason = f"recursive call of {cm.group(1)} at line {st.line}"
            return _State(_unknown(reason), _unknown(reason), (None, reason), (None, reason))
        saved = (self.prev, dict(self.loopvars))
        self.active.append(callee)
        self.loopvars = {}
        try:
            out = self.run(r.body, state, False)
        finally:
            self.active.pop()
            self.prev, self.loopvars = saved
        return out

    def block(self, b: Block, state: _State, record: bool) -> _State:
        kind = b.kind
        if kind in ("IF", "SWITCH"):
            ends = [self.run(body, state, record) for head, body in b.branches]
            has_else = (kind == "IF" and len(b.branches) > 1) or (
                kind == "SWITCH" and any(h.kw == "DEFAULT" for h, _ in b.branches))
            if not has_else:
                ends.append(state)
            return _merge(ends, f"the branches of {kind} at line {b.head.line}")
        if kind in ("SPLINE", "PTP_SPLINE"):
            inner = self.with_clause(b.head, state, len(b.head.kw))
            for head, body in b.branches:
                self.run(body, inner, record)
            return self.after_with(state, inner, b.head)
        body = b.branches[0][1]
        if kind == "FOR":
            m = _FOR.match(b.head.code)
            if m:
                var = m.group(1).upper()
                lo, hi = self._int_of(m.group(2)), self._int_of(m.group(3))
                step = 1 if m.group(4) is None else self._int_of(m.group(4))
                assigned = any(mod.line > b.head.line and (b.end is None or mod.line < b.end.line)
                               for mod in self._mods_of(var))
                if lo is not None and hi is not None and step and not assigned:
                    vals = range(lo, hi + (1 if step > 0 else -1), step)
                    if len(vals) <= 100000:
                        saved = self.loopvars.get(var)
                        for v in vals:
                            self.loopvars[var] = v
                            state = self.run(body, state, record)
                        if saved is None:
                            self.loopvars.pop(var, None)
                        else:
                            self.loopvars[var] = saved
                        return state
        # loop with an unknown number of iterations
        saved_prev = self.prev
        end1 = self.run(body, state, False)
        self.prev = saved_prev
        what = f"iterations of the {kind} loop at line {b.head.line}"
        entry = _merge([state, end1], what)
        end = self.run(body, entry, record)
        if kind in ("LOOP", "REPEAT"):
            return end if entry is state else _merge([entry, end], what)
        return _merge([state, end], what)

    def with_clause(self, st: Stmt, state: _State, kwlen: int) -> _State:
        code = st.code
        m = _WITH.search(code, st.col0 + kwlen)
        if not m:
            return state
        start = m.end()
        for off, part in _split_top(code[start:], ",", start):
            if "=" not in part:
                continue
            lhs, _, rhs = part.partition("=")
            var = lhs.strip().upper()
            roff = off + len(lhs) + 1
            if var == "$TOOL":
                mm = _STOOL2.match(rhs)
                if mm:
                    fd = self._fdat(mm.group(1))
                    state = state._replace(tool=_unknown(fd) if isinstance(fd, str) else self._data_frame("TOOL_DATA", fd[0]))
                else:
                    state = state._replace(tool=self.eval_frame(st, rhs, roff, "$TOOL"))
            elif var == "$BASE":
                mm = _SBASE.match(rhs)
                if mm:
                    if mm.group(1):
                        fd = self._fdat(mm.group(1))
                        state = state._replace(base=_unknown(fd) if isinstance(fd, str) else self._data_frame("BASE_DATA", fd[1]))
                    else:
                        state = state._replace(base=self._data_frame("BASE_DATA", int(mm.group(2))))
                else:
                    state = state._replace(base=self.eval_frame(st, rhs, roff, "$BASE"))
            elif var == "$IPO_MODE":
                mm = _SIPO.match(rhs)
                if mm:
                    fd = self._fdat(mm.group(1))
                    state = state._replace(ipo=(None, fd) if isinstance(fd, str) else (fd[2], None))
                elif rhs.strip().upper() in ("#BASE", "#TCP"):
                    state = state._replace(ipo=(rhs.strip().upper(), None))
                else:
                    state = state._replace(ipo=(None, f"$IPO_MODE={rhs.strip()} (line {st.line})"))
        return state

    def after_with(self, before: _State, inner: _State, st: Stmt) -> _State:
        out = before
        if inner.tool.key() != before.tool.key():
            out = out._replace(tool=_unknown(f"$TOOL after the WITH clause at line {st.line} is not followed"))
        if inner.base.key() != before.base.key():
            out = out._replace(base=_unknown(f"$BASE after the WITH clause at line {st.line} is not followed"))
        return out

    # ---------------------------------------------------------------- motions
    def motion(self, st: Stmt, state: _State, record: bool) -> _State:
        kw = st.kw
        code = st.code
        pos = st.col0 + len(kw)
        spline = kw in _SPLINE_MOTIONS
        inner = state
        end = len(code.rstrip())
        if spline:
            mw = _WITH.search(code, pos)
            if mw:
                inner = self.with_clause(st, state, len(kw))
                end = mw.start()
        if not record:
            return self.after_with(state, inner, st) if inner is not state else state
        body = code[:end]
        approx = None
        if "_" in body[pos:] or "#" in body:
            close = body.rfind("}")
            # after a literal aggregate the clause can only follow its brace (no scan needed)
            ma = _APPROX.match(body, close + 1) if close >= pos else None
            if ma is None:
                ma = _APPROX.search(body, pos)
            if ma:
                approx = ma.group().strip()
                body = body[:ma.start()]
        tail = body[pos:]
        if "," in tail or '"' in tail:
            one = tail.strip()
            # one literal aggregate (the commas are its own): nothing to split
            single = one[:1] == "{" and one.find("}") == len(one) - 1 and one.count("{") == 1 and '"' not in one
            ops = [(pos, tail)] if single else _split_top(tail, ",", pos)
        else:
            ops = [(pos, tail)]
        if kw in _CIRC_MOTIONS:
            ops = [o for o in ops if not o[1].strip().upper().startswith("CA ")][:2]
            roles = [f"{kw}-aux", kw] if len(ops) == 2 else [kw] * len(ops)
        else:
            ops = ops[:1]
            roles = [kw]
        prev = self.prev
        last = None
        for (off, text), role in zip(ops, roles):
            stripped = text.strip()
            lead = text.find(stripped[:1]) if stripped else 0
            last = self.operand(st, stripped, off + lead, role, inner, approx, prev)
        if last is not None:
            self.prev = last
        return self.after_with(state, inner, st) if inner is not state else state

    def _new(self, **kw) -> int:
        idx = len(self.targets)
        t = Target(index=idx, routine=self.routine_name, **kw)
        self.targets.append(t)
        return idx

    def _computed(self, st, text, off, role, state, approx, prev, reason) -> int:
        return self._new(name=text, file=self.src.name, line=st.line, col=off + 1, motion=role,
                         motion_file=self.src.name, motion_line=st.line, kind=None, _values={}, status=None,
                         turn=None, tool=state.tool.label, base=state.base.label,
                         tool_matrix=state.tool.matrix, base_matrix=state.base.matrix,
                         robroot_matrix=self.robroot, compensable=False, reason=reason, prev=prev, approx=approx)

    def operand(self, st, text, off, role, state, approx, prev) -> int:
        rel = role.split("-")[0].endswith("_REL")
        composed = ":" in text and len(_split_top(text, ":")) > 1
        if text.startswith("{") and not composed:
            line = self.src.original_line(st.li)
            agg = parse_aggregate(line, off, self.src.name, st.li + 1)
            self.consumed_aggs.add((st.li, off))
            lit = _Lit(self.src, f"inline@{st.line}:{off + 1}", f"{self.src.name}:inline@{st.line}:{off + 1}",
                       agg.position_kind(), agg, st.li, "src")
            return self.use(lit, st, role, state, approx, prev, "relative motion" if rel else None)
        if composed:
            return self._computed(st, text, off, role, state, approx, prev,
                                  "target composed with the ':' operator at run time")
        vm = _VAR.match(text)
        if not vm:
            return self._computed(st, text, off, role, state, approx, prev, "target computed at run time")
        name, idx = vm.group(1), vm.group(2)
        up = name.upper()
        if up.startswith("$"):
            return self._computed(st, text, off, role, state, approx, prev, f"system variable {name} (run time)")
        key_idx = None
        if idx is not None:
            parts = [p for p in idx.split(",")]
            vals = [self._int_of(p) if p.strip() else None for p in parts]
            if any(v is None and p.strip() for v, p in zip(vals, parts)):
                self.dyn_index.setdefault(up, st.line)
                return self._computed(st, text, off, role, state, approx, prev,
                                      f"index [{idx.strip()}] not known statically")
            key_idx = ",".join("" if v is None else str(v) for v in vals)
        disp = name if key_idx is None else f"{name}[{key_idx}]"
        # variable declared in the .src: literal only through a single top-level assignment
        sent = self.src.data.get(up)
        if sent is not None:
            lit = self._src_literal(up, disp, key_idx, st)
            if isinstance(lit, str):
                return self._computed(st, disp, off, role, state, approx, prev, lit)
            return self.use(lit, st, role, state, approx, prev, "relative motion" if rel else None)
        doc, ent, where = self._lookup(up)
        if ent is None:
            fn = self.dat.name if self.dat is not None else "the .dat (none given)"
            return self._computed(st, disp, off, role, state, approx, prev, f"{disp} not declared in {fn}")
        ref = ent.value if key_idx is None else ent.elements.get(key_idx)
        if ref is None:
            return self._computed(st, disp, off, role, state, approx, prev, f"{disp} has no literal value in {doc.name}")
        lit = self._literal(doc, ref, disp, f"{doc.name}:{disp}", ent.type, where)
        if lit is None:
            return self._computed(st, disp, off, role, state, approx, prev, f"{disp} is not a literal aggregate")
        why = "relative motion" if rel else None
        if why is None and where != "dat":
            why = f"declared in {doc.name} (global data is not rewritten)"
        if why is None:
            why = self._mod_reason(up, key_idx)
        return self.use(lit, st, role, state, approx, prev, why)

    def _src_literal(self, up, disp, key_idx, st):
        mods = self._mods_of(up)
        if not mods:
            return f"{disp} is never assigned a literal value"
        if len(mods) != 1:
            return mods[-1].what if len(mods) else f"{disp} assigned at run time"
        m = mods[0]
        if (m.members or m.value is None or m.depth != 0 or m.routine != self.routine_name
                or m.line >= st.line or (m.idx or None) != key_idx):
            return m.what
        line = self.src.original_line(m.value.li)
        if line[m.value.start:m.value.start + 1] != "{" or len(_split_top(line[m.value.start:m.value.end], ":")) > 1:
            return m.what
        self.consumed_aggs.add((m.value.li, m.value.start))
        lit = self._literal(self.src, m.value, disp, f"{self.src.name}:{disp}", self.src.data[up].type, "src")
        return lit if lit is not None else m.what

    def use(self, lit: _Lit, st, role, state: _State, approx, prev, why) -> int:
        agg = lit.agg
        fields = agg.texts
        kind = lit.kind
        reason = why
        if reason is None:
            if kind is None:
                reason = "not a position aggregate"
            elif agg.all_decimal and fields.keys() >= (_POS_SET if kind in _CART else _AXIS_SET):
                pass    # every field there and a number: nothing to report
            else:
                missing, bad, ints = [], [], []
                edited = _XYZ_FIELDS if kind in _CART else _AXIS_SET    # the fields compensation rewrites
                for k in (POS_FIELDS if kind in _CART else AXIS_FIELDS):
                    t = fields.get(k)
                    if t is None:
                        missing.append(k)
                    elif t[0] == "'":
                        if k in edited:
                            ints.append(k)
                    elif t[0] not in _NUMSTART:
                        bad.append(k)
                if bad:
                    reason = f"{', '.join(bad)} not written as literal numbers"
                elif missing:
                    reason = f"partial aggregate (no {', '.join(missing)})"
                elif ints:
                    reason = f"{', '.join(ints)} written as binary/hex integers (a REAL cannot be written back so)"
        if reason is None and state.ipo[0] != "#BASE":
            reason = state.ipo[1] or f"$IPO_MODE {state.ipo[0]} (external TCP)"
        if reason is None:
            if not state.tool.known:
                reason = state.tool.reason or f"tool {state.tool.label} unknown"
            elif kind in _CART and not state.base.known:
                reason = state.base.reason or f"base {state.base.label} unknown"
        if agg.all_decimal:
            s, t = fields.get("S"), fields.get("T")
            s = None if s is None else int(float(s))
            t = None if t is None else int(float(t))
        else:
            s, t = agg.number("S"), agg.number("T")
            s = None if s is None else int(s)
            t = None if t is None else int(t)
        self.used.add((id(lit.doc), lit.li, agg.start))
        idx = len(self.targets)
        tool, base = state.tool, state.base
        self.targets.append(Target(    # positional, in the field order of Target (the hot path)
            idx, lit.name, lit.doc.name, lit.li + 1, agg.start + 1, role, self.src.name, st.line, kind, None, s, t,
            tool.label, base.label, tool.matrix, base.matrix, self.robroot, reason is None, reason, prev, lit.key,
            approx, self.routine_name, lit.doc, agg, lit.li))
        return idx

    # ------------------------------------------------------------------- main
    def resolve(self) -> list[Target]:
        if not self.src.routines:
            raise KrlSyntaxError(self.src.name, 1, 1, "expected a DEF in the program")
        start = _State(_unknown("no tool set before this motion"), _unknown("no base set before this motion"),
                       (None, None), ("#BASE", None))
        main = self.src.routines[0]
        self.routine_name = main.name.upper()
        self.run(main.body, start, True)
        for r in self.src.routines[1:]:
            name = r.name.upper()
            self.routine_name = name
            self.prev = None
            self.loopvars = {}
            states = self.call_states.get(name)
            if not states:
                reason = f"{r.name} is not called from {main.name}"
                entry = _State(_unknown(reason), _unknown(reason), (None, reason), (None, reason))
            else:
                entry = _merge(states, f"the calls of {r.name}")
            self.active = [name]
            self.run(r.body, entry, True)
            self.active = []
        self._check_shared()
        self._unused()
        self._stray_aggregates()
        return self.targets

    def _check_shared(self):
        groups: dict[str, list[Target]] = {}
        for t in self.targets:
            if t.decl is not None:
                groups.setdefault(t.decl, []).append(t)
        for key, uses in groups.items():
            if len(uses) < 2:
                continue
            bad = next((u for u in uses if not u.compensable), None)
            frames = {(u.tool, u.base) for u in uses}
            if bad is not None:
                for u in uses:
                    if u.compensable:
                        u.compensable = False
                        u.reason = (f"{u.name} is also reached by {bad.motion} at line {bad.motion_line}, "
                                    f"which is not compensable ({bad.reason})")
            elif len(frames) > 1:
                lines = ", ".join(str(u.motion_line) for u in uses)
                for u in uses:
                    u.compensable = False
                    u.reason = f"{u.name} is reached with different tools/bases (motions at lines {lines})"

    def _unused(self):
        if self.dat is None:
            return
        for key, ent in self.dat.data.items():
            t = (ent.type or "").upper()
            if t not in POSITION_TYPES:
                continue
            items = []
            if ent.value is not None:
                items.append((None, ent.value))
            items.extend(ent.elements.items())
            for idx, ref in items:
                if (id(self.dat), ref.li, ref.start) in self.used:
                    continue
                disp = ent.name if idx is None else f"{ent.name}[{idx}]"
                lit = self._literal(self.dat, ref, disp, f"{self.dat.name}:{disp}", t, "dat")
                if lit is None:
                    continue
                if key in self.frame_uses:
                    reason = f"used as a frame in $TOOL/$BASE (line {self.frame_uses[key]}), not a motion target"
                elif key in self.dyn_index:
                    reason = f"used only with an index not known statically (line {self.dyn_index[key]})"
                else:
                    reason = f"not used by any motion in {self.src.name}"
                self._unused_target(lit, reason)

    def _unused_target(self, lit: _Lit, reason: str):
        agg = lit.agg
        s, t = agg.number("S"), agg.number("T")
        self.routine_name = None
        self._new(name=lit.name, file=lit.doc.name, line=lit.li + 1, col=agg.start + 1, motion=None,
                  motion_file=None, motion_line=None, kind=lit.kind, _values=None, _agg=agg, _li=lit.li,
                  status=None if s is None else int(s), turn=None if t is None else int(t), tool=None, base=None,
                  tool_matrix=None, base_matrix=None, robroot_matrix=self.robroot, compensable=False,
                  reason=reason, decl=lit.key, doc=lit.doc)

    def _stray_aggregates(self):
        """Position aggregates in .src statements that are not motions: listed, not compensable."""
        for st in self.src.statements:
            if "{" not in st.code or st.kind == "motion":
                continue
            if st.kind == "assign" and st.kw in ("$TOOL", "$BASE") and not st.extra[2]:
                continue
            code = st.code
            depth, i = 0, 0
            while i < len(code):
                ch = code[i]
                if ch == '"':
                    j = code.find('"', i + 1)
                    i = len(code) if j < 0 else j
                elif ch == "{":
                    if depth == 0 and (st.li, i) not in self.consumed_aggs:
                        agg = parse_aggregate(self.src.original_line(st.li), i, self.src.name, st.li + 1)
                        kind = agg.position_kind()
                        if kind is not None:
                            lit = _Lit(self.src, f"inline@{st.line}:{i + 1}", f"{self.src.name}:inline@{st.line}:{i + 1}",
                                       kind, agg, st.li, "src")
                            self._unused_target(lit, f"position aggregate outside a motion (line {st.line})")
                    depth += 1
                elif ch == "}":
                    depth -= 1
                i += 1


def frames_of(targets) -> np.ndarray:
    """``[X, Y, Z, A, B, C]`` (mm, deg) of many Cartesian targets, (N, 6): ``Target.frame`` of each."""
    rows = [[(t._agg.texts if t._values is None and t._edited is None else t.values)[k] for k in POS_FIELDS]
            for t in targets]
    try:
        return np.array(rows, dtype=float).reshape(len(rows), 6)
    except ValueError:      # a 'B..'/'H..' spelling: the per-target path reads it
        return np.array([t.frame() for t in targets], dtype=float).reshape(len(rows), 6)


def set_xyz_many(targets, xyz_mm: np.ndarray) -> None:
    """Rewrite X, Y, Z of many Cartesian targets (N, 3) with one rebuild per edited line."""
    rows = np.asarray(xyz_mm, dtype=float).reshape(-1, 3)
    if len(rows) != len(targets):
        raise ValueError(f"{len(targets)} targets but {len(rows)} rows of X, Y, Z")
    with paused_gc():    # three token references and a few strings per target, no cycles
        _set_xyz_many(targets, rows)


def _set_xyz_many(targets, rows: np.ndarray) -> None:
    bulk: dict = {}      # doc id -> (doc, [(li, spans)], [row index]): lines not edited yet
    staged: dict = {}    # doc id -> (doc, [TokenRef], [value]): lines edited before, or with two targets
    seen: set = set()
    xyz_match = _XYZ.match
    values = rows.tolist()
    for j, t in enumerate(targets):
        doc = t.doc
        if doc is None:
            raise ValueError(f"{t.name}: not a literal target")
        li = t._li
        line = doc.original_line(li)
        # the controller's order, X, Y, Z first: one match gives the three spans
        m = xyz_match(line, t._agg.start) if t._agg is not None else None
        key = (id(doc), li)
        if m is not None and li not in doc._edits and key not in seen:
            seen.add(key)
            entry = bulk.get(id(doc))
            if entry is None:
                entry = bulk[id(doc)] = (doc, [], [])
            entry[1].append((li, m.regs[1:4]))
            entry[2].append(j)
            continue
        if m is not None:
            refs = [TokenRef(li, s, e, line[s:e]) for s, e in m.regs[1:4]]
        else:
            refs = [t._ref(k) for k in "XYZ"]
            if any(r is None for r in refs):
                raise ValueError(f"{t.name}: X, Y and Z must be written as numbers")
        entry = staged.setdefault(id(doc), (doc, [], []))
        entry[1].extend(refs)
        entry[2].extend(values[j])
    for doc, items, idx in bulk.values():
        doc.set_numbers_of_lines(items, rows[idx].ravel())
    for doc, refs, vals in staged.values():
        doc.set_numbers(refs, vals)
    for t, (x, y, z) in zip(targets, values):
        t._written({"X": x, "Y": y, "Z": z})


def resolve_targets(src: Document, dat: Document | None = None, config: Document | None = None,
                    machine: Document | None = None) -> list[Target]:
    """Every target of the program ``src`` (+ its ``dat``), with tool and base, in motion order.

    Parameters
    ----------
    src, dat : Document
        The program and its data list (``dat`` may be ``None``: then only inline targets resolve).
    config : Document, optional
        ``$config.dat`` (TOOL_DATA, BASE_DATA, TOOL_TYPE/BASE_TYPE, FHOME, XHOME...).
    machine : Document, optional
        ``$machine.dat`` (``$ROBROOT``).

    Returns
    -------
    list of Target
        Motion uses in execution order (main routine, then the other routines in file order),
        then declared literals no motion uses, then position aggregates found in other
        statements.
    """
    if src.kind != "src":
        raise KrlSyntaxError(src.name, 1, 1, "expected a .src program (DEF ... END)")
    with paused_gc():   # many small objects, no cycles: the collector only costs time here
        return _Resolver(src, dat, config, machine).resolve()
