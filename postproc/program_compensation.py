"""Compensate every literal target of a KRL program with a fitted error model.

The program's documents are edited in memory (only the X/Y/Z of Cartesian literals and
the A1..A6 of axis literals change); nothing is written here. Each literal is
compensated once, however many motions use it. Branches follow the controller:

* PTP (and SPTP) to a Cartesian target: the target's own S/T; without S the Status of
  its start point (as the controller keeps it), else the branch nearest HOME.
* LIN, CIRC (auxiliary and end point) and the Cartesian spline motions keep the Status
  of their start point (the previous motion's target); T, when written, only picks among
  ±360° equivalents.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field, replace

import numpy as np

from kinematics.frames import frame_to_matrix, inverse
from kinematics.ik import TURN_UNREACHABLE, IKGeometryError, check_ik_geometry, ik, status_turn

from .compensation import compensate_axes, compensate_cartesian, pose_warnings, reason_text
from .errors import InputError
from .krl.aggregate import AXIS_FIELDS, POS_FIELDS
from .krl.gcpause import paused_gc
from .krl.targets import frames_of, set_xyz_many
from .plausibility import check_corrections
from .target_reports import ProgramCompensation, ReportColumns, TargetReport, summary, summary_lines

__all__ = ["TargetReport", "compensate_program", "ProgramCompensation", "check_model_robot", "program_robot_name",
           "summary", "summary_lines"]

_KEEPS_START_STATUS = {"LIN", "CIRC", "CIRC-aux", "SLIN", "SCIRC", "SCIRC-aux", "SPL"}
_CARTESIAN = {"E6POS", "POS", "FRAME"}
_AXES = {"E6AXIS", "AXIS"}
#: A tool whose TCP differs from the model's by more than this (mm) is reported.
TOOL_TOLERANCE_MM = 0.5
#: A Turn bit is rewritten only when no axis moves more than this from the taught configuration.
TURN_FLIP_MAX_DEG = 1.0
HOME_RAD = np.radians([0.0, -90.0, 90.0, 0.0, 0.0, 0.0])


def program_robot_name(machine_path) -> str | None:
    """The robot a ``$machine.dat`` names (``$TRAFONAME[]="#KR500_3 C4 FLR ZH01"``); None without one."""
    from .fileio import read_input_bytes

    if machine_path is None:
        return None
    text = read_input_bytes(machine_path).decode("latin-1")
    m = re.search(r'^[ \t]*\$TRAFONAME[ \t]*\[[ \t]*\][ \t]*=[ \t]*"([^"\r\n]*)"', text, re.M | re.I)
    return m.group(1).strip() if m else None


def check_model_robot(robot, machine_path, model_path, *, force: bool = False, warn=None) -> None:
    """Refuse a model whose robot is not the program's.

    * The compensation solves the controller's closed-form IK on the model's nominal
      table: a robot without it (a UR5/UR10, no spherical wrist) cannot be the robot of a
      KRL program, so the model is for another robot (always refused).
    * ``$machine.dat`` names the robot (``$TRAFONAME``): a KUKA type designation
      (``#KR210_R2700 ...``) that is not the model's (``KR 500-3``) is refused unless
      ``force``; other names only get a warning.

    Raises
    ------
    InputError
        Naming the model's robot and the program's (``$TRAFONAME`` or "a KUKA").
    """
    theirs = program_robot_name(machine_path)
    program_robot = (f"{theirs!r} ($TRAFONAME in {machine_path})" if theirs
                     else "a KUKA (give --machine to name it from $TRAFONAME)")
    try:
        check_ik_geometry(robot)
    except IKGeometryError:
        raise InputError(
            f"{model_path}: the model was fitted for robot {robot.name!r} ({robot.source}), whose geometry the KUKA "
            f"controller's closed-form inverse kinematics does not apply to (not ortho-parallel with a spherical "
            f"wrist); the program is for {program_robot}. Use a model fitted for the program's robot "
            "('postproc fit ... --robot NAME')") from None
    if not theirs or _same_robot(robot.name, theirs):
        return
    msg = f"{machine_path} names the robot {theirs!r}, the model {model_path} was fitted for {robot.name!r}"
    designations = re.match(r"#?KR\s*\d", theirs, re.I) and re.match(r"KR\s*\d", robot.name, re.I)
    if designations and not force:
        raise InputError(f"{msg}: a model of another robot; fit one for this robot (--force if it is the same)")
    if warn is not None:
        warn(f"postproc: warning: {msg}: is it this program's robot?")


def _same_robot(name: str, trafo: str) -> bool:
    """``KR 500-3`` and ``#KR500_3 C4 FLR ZH01`` are the same robot: the trafo name starts with the name."""
    key = re.sub(r"[^0-9a-z]", "", name.lower())
    return bool(key) and re.sub(r"[^0-9a-z]", "", trafo.lower()).startswith(key)


def _frame_definition_error(reason: str | None) -> bool:
    return reason is not None and (" not defined in " in reason or "unknown: no $config.dat given" in reason)


def _branches(targets, axes_status) -> tuple[np.ndarray, np.ndarray]:
    """Status and Turn to solve each use with (−1 where the controller would choose).

    ``axes_status(t)`` gives the Status at an axis target. Uses come in execution order,
    so a start point is resolved before the motions that leave from it.
    """
    status = [-1] * len(targets)
    turn = [-1 if t.turn is None else t.turn for t in targets]
    pos = {t.index: i for i, t in enumerate(targets)}
    for i, t in enumerate(targets):
        j = pos.get(t.prev) if t.prev is not None else None
        start_status = -1
        if j is not None:
            start = targets[j]
            start_status = axes_status(start) if start.kind in _AXES and start.values else status[j]
        s = -1
        if t.motion in _KEEPS_START_STATUS:
            s = start_status
        if s < 0 and t.status is not None:
            s = t.status
        # a PTP to a POS without S keeps the Status the robot has (the start's)
        status[i] = s if s >= 0 else start_status
    return np.array(status, dtype=int), np.array(turn, dtype=int)


def compensate_program(program, model, robot, *, allow_skip: bool = False, tol_mm: float = 1e-4,
                       with_mse: bool = True, progress=None) -> ProgramCompensation:
    """Edit the program's literals in place (in memory) and report every target.

    ``progress`` (a :class:`~postproc.progress.Progress`) is advanced by the number of
    literals done, in chunks of :data:`CHUNK`.

    Raises
    ------
    InputError
        Unless ``allow_skip``: a TOOL_NO/BASE_NO that ``$config.dat`` does not define (or no
        ``$config.dat`` where one is needed), an unreachable target. Always: a correction
        beyond what the robot can be off (:func:`~postproc.plausibility.check_corrections`).
    """
    from kriging.crosscorr import blas_single_thread

    # one report per literal and many small lists, no cycles: no collector; the batches' small
    # matrix products gain nothing from BLAS threads, which spin on a shared machine
    with paused_gc(), blas_single_thread():
        return _compensate_program(program, model, robot, allow_skip, tol_mm, with_mse, progress)


#: Literals compensated per batch: bounds the work arrays and paces the progress bar.
CHUNK = 8192


@dataclass
class _Book:
    """One report per literal (decl), in order of first appearance, and what is known of its uses."""

    targets: list
    status: np.ndarray
    turn: np.ndarray
    reports: dict = field(default_factory=dict)
    first_use: dict = field(default_factory=dict)
    motions_of: dict = field(default_factory=dict)   # decl -> motions of all its uses
    uses_of: dict = field(default_factory=dict)      # decl -> its uses (Target), the first one is edited
    unreachable: list = field(default_factory=list)
    columns: ReportColumns | None = None

    def first(self, k):
        return self.targets[self.first_use[k]]

    def by_tool(self, keys) -> dict:
        groups: dict = {}
        for k in keys:
            groups.setdefault(self.first(k).tool, []).append(k)
        return groups


def _compensate_program(program, model, robot, allow_skip, tol_mm, with_mse, progress) -> ProgramCompensation:
    targets = program.targets
    # a frame number the configuration does not define stops the run (like an unreachable
    # target): with allow_skip its targets are reported not compensable
    if not allow_skip:
        for t in targets:
            if not t.compensable and _frame_definition_error(t.reason):
                raise InputError(f"{t.motion_file or t.file}:{t.motion_line or t.line}: {t.name}: {t.reason}"
                                 "; use --allow-skip to keep its targets unchanged")

    def axes_status(t) -> int:
        s, _ = status_turn(robot, np.radians(t.axes_deg())[None, :])
        return int(s[0])

    status, turn = _branches(targets, axes_status)
    book = _Book(targets, status, turn, columns=ReportColumns(len(targets)))
    split = _collect(book)
    keys = [k for k in book.reports if book.first(k).compensable and k not in split]
    cart = [k for k in keys if book.first(k).kind in _CARTESIAN]
    axis = [k for k in keys if book.first(k).kind in _AXES]
    if progress is not None:
        progress.set_total(len(cart) + len(axis), "targets")
    for tool_label, ks in book.by_tool(cart).items():
        for a in range(0, len(ks), CHUNK):
            _compensate_cartesian(book, ks[a:a + CHUNK], tool_label, model, robot, tol_mm, with_mse)
            if progress is not None:
                progress.advance(len(ks[a:a + CHUNK]))
    for ks in book.by_tool(axis).values():
        _compensate_axis_targets(book, ks, model, robot, tol_mm)
        if progress is not None:
            progress.advance(len(ks))

    check_corrections(robot, book.reports.values())   # even with allow_skip: such a model is wrong, not the program
    unreachable = book.unreachable
    if unreachable and not allow_skip:
        r = unreachable[0]
        more = f" (and {len(unreachable) - 1} more)" if len(unreachable) > 1 else ""
        raise InputError(f"{r.where}: target {r.name} {r.warnings[-1]}{more}; use --allow-skip to keep it unchanged")
    return ProgramCompensation(list(book.reports.values()), unreachable, book.columns)


def _collect(book: _Book) -> set:
    """Fill ``book`` with one report per literal; returns the literals reached on two Status branches."""
    reports, first_use, motions_of, uses_of = book.reports, book.first_use, book.motions_of, book.uses_of
    branch_of: dict = {}   # decl -> {status: motion label} of its Cartesian uses
    status_l = book.status.tolist()
    for i, t in enumerate(book.targets):
        key = t.decl or f"{t.file}:{t.name}:{t.line}:{t.col}"
        label = f"{t.motion}@{t.motion_line}" if t.motion else "unused"
        rep = reports.get(key)
        if rep is None:
            rep = reports[key] = TargetReport(t.name, t.file, t.line, t.kind, [label], t.tool, t.base,
                                              columns=book.columns, row=len(reports))
            first_use[key] = i
            motions_of[key] = [t.motion]
            uses_of[key] = [t]
        else:
            rep.uses.append(label)
            motions_of[key].append(t.motion)
            uses_of[key].append(t)
        if t.compensable:
            if t.warning and t.warning not in rep.warnings:
                rep.warn(t.warning)
            if t.kind in _CARTESIAN:
                b = branch_of.get(key)
                if b is None:
                    branch_of[key] = {status_l[i]: label}
                elif status_l[i] not in b:
                    b[status_l[i]] = label
        else:
            msg = f"not compensable: {t.reason}"
            if msg not in rep.warnings:
                rep.warn(msg)
    # a literal reached on two Status branches has two different errors: one number cannot
    # compensate both
    split = {k for k, b in branch_of.items() if len(b) > 1}
    for k in split:
        uses = ", ".join(f"{lab} (S {s_})" if s_ >= 0 else f"{lab} (S free)" for s_, lab in branch_of[k].items())
        reports[k].warn(f"not compensable: reached on different Status branches: {uses}")
    return split


def _compensate_cartesian(book: _Book, ks: list, tool_label, model, robot, tol_mm, with_mse) -> None:
    """Compensate the Cartesian literals ``ks`` (one tool), edit them and fill their reports."""
    ts = [book.first(k) for k in ks]
    tool = ts[0].tool_matrix
    root_from_base = _root_from_base(ts)
    frames = frames_of(ts)
    _refuse_non_finite(ts, frames, POS_FIELDS)
    poses = root_from_base @ frame_to_matrix(frames)
    uses = [book.first_use[k] for k in ks]
    status, turn = book.status[uses], book.turn[uses]
    # the controller reads T on PTP only; a LIN/CIRC/spline end point follows from its
    # start, so its written T is only a preference (it may cross A1/A4/A6 = 0 when compensated)
    # soft only when no use is a PTP: one PTP use makes the written T binding
    soft = np.array([all(mo in _KEEPS_START_STATUS for mo in book.motions_of[k]) for k in ks])
    res = compensate_cartesian(robot, model, poses, tool=tool, status=status, turn=turn, tol_mm=tol_mm,
                               with_mse=with_mse)
    res, new_turn = _retry_turn(res, robot, model, poses, status, turn, soft, tool, tol_mm, with_mse)
    tool_off = np.linalg.norm(tool[:3, 3] - model.tool[:3, 3]) > TOOL_TOLERANCE_MM or not np.allclose(
        tool[:3, :3], model.tool[:3, :3], atol=1e-3)
    outside = model.region.outside(np.where(np.isfinite(res.axes_rad), res.axes_rad, 0.0)).any(axis=1).tolist()
    near = pose_warnings(robot, res.axes_rad)
    new_base = inverse(root_from_base) @ res.command
    ok = res.ok.tolist()
    xyz_all = new_base[:, :3, 3]
    rows = np.array([book.reports[k]._row for k in ks])
    cols = book.columns
    cols.set_original(rows, frames[:, :3])
    good = res.ok
    cols.set_compensated(rows[good], xyz_all[good], np.linalg.norm(xyz_all[good] - frames[good, :3], axis=1),
                         res.error_mm[good], res.mse_mm2[good] if with_mse else None)
    tool_warning = f"tool {tool_label} differs from the model's tool" if tool_off else None
    edit_targets, edit_rows = [], []
    for j, (k, t) in enumerate(zip(ks, ts)):
        rep = book.reports[k]
        if not ok[j]:
            why = reason_text(res.reason[j]) if res.reason[j] != 0 else "compensation did not converge"
            rep.warn(why if why.startswith("unreachable") else f"unreachable: {why}")
            book.unreachable.append(rep)
            continue
        edit_targets.append(t)
        edit_rows.append(j)
        if new_turn[j] >= 0 and t.turn is not None and new_turn[j] != t.turn:
            t.set_status_turn(t=int(new_turn[j]))
            flipped = [f"A{i + 1}" for i in range(6) if (int(new_turn[j]) ^ int(t.turn)) >> i & 1]
            rep.warn(f"T rewritten {t.turn} -> {int(new_turn[j])}: the compensated pose moves "
                     f"{', '.join(flipped)} across 0 (the programmed Turn would hit the axis limit)")
        rep.compensated = True
        if tool_warning:
            rep.warn(tool_warning)
        if outside[j]:
            rep.warn("outside the fitted region")
        rep.warn(*near[j])
    if edit_targets:
        set_xyz_many(edit_targets, xyz_all[edit_rows])
        for j in edit_rows:
            _share_values(book.uses_of[ks[j]], ("X", "Y", "Z", "T"))


def _retry_turn(res, robot, model, poses, status, turn, soft, tool, tol_mm, with_mse):
    """Commands that cross A1/A4/A6 = 0 (taught a hair from 0) solved again next to the taught configuration.

    Such a command needs the other Turn bit: a PTP then gets that bit rewritten (the
    controller would stop at the software limit otherwise), a LIN does not need it.
    Returns the result with those rows replaced and the new Turn per row (−1: unchanged).
    """
    retry = res.reason == TURN_UNREACHABLE
    new_turn = np.full(len(poses), -1)
    if not np.any(retry):
        return res, new_turn
    taught = ik(robot, poses[retry], status=status[retry], turn=turn[retry], tool=tool)
    # the written T may itself miss by a rounding (A6 = 0.0001 written with T for A6 < 0)
    loose = ~taught.ok
    if np.any(loose):
        relaxed = ik(robot, poses[retry][loose], status=status[retry][loose], tool=tool)
        taught = replace(taught, axes_rad=_put(taught.axes_rad, loose, relaxed.axes_rad),
                         reason=_put(taught.reason, loose, relaxed.reason))
    again = compensate_cartesian(robot, model, poses[retry], tool=tool, status=status[retry],
                                 turn=None, near_rad=np.where(taught.ok[:, None], taught.axes_rad, HOME_RAD),
                                 tol_mm=tol_mm, with_mse=with_mse)
    jump = ~taught.ok | (np.nanmax(np.abs(again.axes_rad - np.nan_to_num(taught.axes_rad)), axis=1)
                         > np.radians(TURN_FLIP_MAX_DEG))
    again_reason = np.where(again.ok & jump, TURN_UNREACHABLE, again.reason)
    res = res.replace_rows(retry, replace(again, reason=again_reason))
    _, t_new = status_turn(robot, np.nan_to_num(again.axes_rad))
    new_turn[retry] = np.where(again.ok & ~jump & ~soft[retry], t_new, -1)
    return res, new_turn


def _compensate_axis_targets(book: _Book, ks: list, model, robot, tol_mm) -> None:
    """Compensate the axis literals ``ks`` (one tool), edit them and fill their reports."""
    ts = [book.first(k) for k in ks]
    tool = ts[0].tool_matrix
    axes_deg = np.stack([t.axes_deg() for t in ts])
    _refuse_non_finite(ts, axes_deg, AXIS_FIELDS)
    axes0 = np.radians(axes_deg)
    res = compensate_axes(robot, model, axes0, tool=tool, tol_mm=tol_mm)
    outside = model.region.outside(axes0).any(axis=1)
    near = pose_warnings(robot, axes0)
    cols = book.columns
    cols.set_original(np.array([book.reports[k]._row for k in ks]), np.degrees(axes0))
    for j, (k, t) in enumerate(zip(ks, ts)):
        rep = book.reports[k]
        if not res.within_limits[j]:
            taught_ok = robot.within_limits(axes0[j])[0]
            rep.warn("unreachable: compensated axes out of limits" if taught_ok
                     else "unreachable: the taught axes are out of limits")
            book.unreachable.append(rep)
            continue
        if res.residual_mm[j] > 10 * tol_mm:
            rep.warn(f"unreachable: joint-space compensation did not converge ({res.residual_mm[j]:.4f} mm left)")
            book.unreachable.append(rep)
            continue
        t.set_axes(np.degrees(res.axes_rad[j]))
        _share_values(book.uses_of[k], AXIS_FIELDS)
        rep.compensated = True
        cols.set_compensated(rep._row, t.axes_deg(), np.linalg.norm(res.error_mm[j]), res.error_mm[j],
                             res.mse_mm2[j])
        if outside[j]:
            rep.warn("outside the fitted region")
        rep.warn(*near[j])


#: The largest magnitude of a KRL REAL (IEEE single precision, as the controller stores it).
KRL_REAL_MAX = 3.4028235e38


def _refuse_non_finite(ts, values: np.ndarray, names) -> None:
    """A coordinate the controller cannot hold (``X 1E999``) is an error at its line, not an unreachable pose."""
    bad = ~(np.abs(values) <= KRL_REAL_MAX)
    if bad.any():
        j, c = np.argwhere(bad)[0]
        t = ts[j]
        raise InputError(f"{t.file}:{t.line}: target {t.name}: {names[c]} is out of range (a KRL REAL holds at "
                         "most ±3.4E+38)")


def _share_values(uses: list, names) -> None:
    """The other uses of an edited literal read its new values too (the first use was edited)."""
    if len(uses) < 2:
        return
    new = {k: v for k, v in uses[0].values.items() if k in names}
    for u in uses[1:]:
        u._written(new)


def _put(a: np.ndarray, mask: np.ndarray, values: np.ndarray) -> np.ndarray:
    out = np.array(a, copy=True)
    out[mask] = values
    return out


def _root_from_base(ts) -> np.ndarray:
    """Base frames in robot-root coordinates, ``inv($ROBROOT)·$BASE`` (N, 4, 4), mm.

    Computed once per distinct (base, robroot) pair: a program has a handful of them.
    """
    out = np.empty((len(ts), 4, 4))
    cache: dict = {}
    for i, t in enumerate(ts):
        key = (t.base, id(t.base_matrix), id(t.robroot_matrix))
        m = cache.get(key)
        if m is None:
            root = t.robroot_matrix
            root = np.eye(4) if root is None else np.asarray(getattr(root, "matrix", root), dtype=float)
            m = cache[key] = inverse(root) @ t.base_matrix
        out[i] = m
    return out
