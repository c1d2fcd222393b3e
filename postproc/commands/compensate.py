"""``postproc compensate``: rewrite a KRL program with compensated target coordinates."""

from __future__ import annotations

import csv
import io
import json
import os
from pathlib import Path

import click

from postproc.errormodel import ErrorModel
from postproc.errors import InputError
from postproc.fileio import atomic_write_many
from postproc.krl import load_program
from postproc.krl.gcpause import paused_gc
from postproc.krl.program import find_dat
from postproc.manifest import refuse_compensated, with_manifest
from postproc.progress import Progress
from postproc.program_compensation import check_model_robot, compensate_program, summary, summary_lines
from postproc.target_reports import report_numbers

from ._common import PAYLOAD_KG, echo_json, get_robot, json_option, program_options

REPORT_COLUMNS = [
    "name", "file", "line", "kind", "uses", "tool", "base", "compensated",
    "orig_1", "orig_2", "orig_3", "orig_4", "orig_5", "orig_6",
    "comp_1", "comp_2", "comp_3", "comp_4", "comp_5", "comp_6",
    "correction_mm", "pred_ex_mm", "pred_ey_mm", "pred_ez_mm", "pred_mse_mm2", "warnings",
]


def report_csv(reports) -> bytes:
    """Per-target report, UTF-8: orig_/comp_ 1..3 are X, Y, Z (mm) or 1..6 are A1..A6 (deg) for axis targets."""
    raw = io.BytesIO()      # encoded as it is written: no text copy of the whole report
    buf = io.TextIOWrapper(raw, encoding="utf-8", newline="")
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(REPORT_COLUMNS)
    for r, original, result, correction_mm, error_mm, mse_mm2 in report_numbers(reports):
        orig = (original or []) + [""] * (6 - len(original or []))
        comp = (result or []) + [""] * (6 - len(result or []))
        pe = error_mm or ["", "", ""]
        w.writerow([
            r.name, r.file, r.line, r.kind or "", " ".join(r.uses), r.tool or "", r.base or "", int(r.compensated),
            *orig, *comp, "" if correction_mm is None else f"{correction_mm:.5f}",
            *pe, "" if mse_mm2 is None else f"{mse_mm2:.3g}", "; ".join(r.warnings),
        ])
    buf.flush()
    buf.detach()
    return raw.getvalue()


@click.command("compensate")
@click.argument("program", metavar="PROGRAM.src", type=click.Path(dir_okay=False))
@program_options
@click.option("--model", "model_path", required=True, type=click.Path(dir_okay=False), help="Error model from 'postproc fit'.")
@click.option("--config", type=click.Path(dir_okay=False), help="$config.dat with TOOL_DATA/BASE_DATA.")
@click.option("--machine", type=click.Path(dir_okay=False), help="$machine.dat with $ROBROOT.")
@click.option("--robot", default=None, help="Check the model against this robot description (default: the one in the model).")
@click.option("-o", "--output", "--outdir", "outdir", type=click.Path(file_okay=False), metavar="OUTDIR",
              help="Folder for the compensated .src/.dat and the manifest (not the input folder).")
@click.option("--in-place", is_flag=True, help="Overwrite the input program, keeping .bak copies of the originals "
              "(refused when a .bak exists: the program may already be compensated).")
@click.option("--report", type=click.Path(dir_okay=False), help="Per-target report, CSV (or JSON if it ends in .json).")
@click.option("--allow-skip", is_flag=True, help="Write the program even if targets are unreachable (left unchanged, reported).")
@click.option("--payload", "payload_kg", type=PAYLOAD_KG, default=None, metavar="KG",
              help="Payload the program runs with; refused when the model was measured with another "
              "(default: the model's).")
@click.option("--force", is_flag=True, help="Compensate a program that an earlier compensate wrote (its manifest lists "
              "it: the correction is applied twice), or whose $machine.dat names another robot than the model's. "
              "Never lifts the limit on corrections.")
@click.option("-v", "--verbose", is_flag=True, help="List every target (default: a summary; --report writes the list).")
@json_option()
def command(program, dat, lib, strict_frames, model_path, config, machine, robot, outdir, in_place, report, allow_skip,
            payload_kg, force, verbose, as_json):
    """Compensate every literal Cartesian (and axis) target of a KRL program.

    For each target: IK on the nominal model honouring S/T (LIN/CIRC keep the Status of
    their start point), predicted error e(θ), then the fixed point
    command = target − e(θ(command)) to 1e-4 mm. Orientation and S/T stay as programmed;
    no other byte of the program changes (one exception, reported: a PTP target whose
    command moves A1, A4 or A6 across 0, solved within 1° of the taught axes, gets that
    axis' Turn bit rewritten; LIN/CIRC/spline targets keep T). Targets computed at run
    time, relative motions and targets whose tool or base cannot be followed are reported,
    not changed.

    Tool and base are followed through the program as the controller sets them (inline
    forms, BAS, $TOOL/$BASE, spline WITH) and through called routines, whose sources are
    looked up in the program's folder tree (the whole R1 tree of a controller backup) and
    in --lib folders. A target after a call that changes $TOOL/$BASE in a way that cannot be
    followed is not compensable; after a call whose source is not found it is compensated
    with a warning (not compensable with --strict-frames).

    Always compensate the taught program: compensating an already compensated program
    applies the correction twice. A manifest PROGRAM.postproc-manifest.json beside the
    outputs records inputs, outputs and model with their hashes; a program it lists as an
    output is refused (--force to override). Corrections larger than the robot can be
    off (max_correction_mm of its description) are always refused: nothing is written.

    \b
    Example:
      postproc compensate KRC/R1/Program/Wing/drill.src --model kr500.npz \\
          --config KRC/R1/System/$config.dat -o out/ --report out/drill.csv
    """
    src = Path(program)
    _check_destination(src, dat, outdir, in_place)
    model = ErrorModel.load(model_path)
    rob = model.robot
    if robot is not None:
        rob = get_robot(robot)
        model.check_robot(rob)
    if payload_kg is not None:
        model.check_payload(payload_kg)
    check_model_robot(rob, machine, model_path, force=force, warn=_stderr)
    refuse_compensated([src, *(map(Path, dat) if dat else [find_dat(src)])], force=force, warn=_stderr)
    progress = Progress()   # on stderr after 2 s, on a terminal only
    click.get_current_context().call_on_close(progress.close)
    with progress.stage(f"reading {src.name}"), paused_gc():   # millions of small objects, no cycles
        prog = load_program(src, list(dat) or None, config, machine, lib=lib, strict_frames=strict_frames)
        prog.targets
    refuse_compensated([prog.path_of(d) for d in prog.shared_dats()], force=force, warn=_stderr)
    inputs = [p for p in (prog.paths["src"], prog.paths["dat"]) if p is not None]
    _check_loaded(src, prog, outdir, inputs)
    # the predicted MSE is only shown in the report and the JSON: skip it otherwise
    with progress.stage("compensating"):
        result = compensate_program(prog, model, rob, allow_skip=allow_skip, with_mse=bool(report or as_json),
                                    progress=progress)

    progress.begin("writing")
    files = _output_files(prog, result, outdir, in_place, inputs, report)
    files = with_manifest(files, program=prog, model_path=model_path, model=model, result=result,
                          folder=Path(prog.paths["src"]).parent if in_place else Path(outdir))
    atomic_write_many(files, may_replace_inputs=inputs if in_place else ())
    progress.close()
    for w in prog.warnings():
        click.echo(f"postproc: warning: {w}", err=True)
    _print_result(src, prog, model, result, files, payload_kg, verbose, as_json)


def _check_destination(src: Path, dat, outdir, in_place: bool) -> None:
    """Refuse a missing program, a missing or doubled destination, and an in-place run over
    backups that show the program was compensated in place already."""
    if not src.is_file():
        raise InputError(f"{src}: no such program")
    if outdir is None and not in_place:
        raise InputError("give -o OUTDIR for the compensated program (or --in-place to overwrite it with .bak copies)")
    if outdir is not None and in_place:
        raise InputError("-o and --in-place exclude each other")
    if in_place:
        for p in (src, *([Path(d) for d in dat] or [src.with_suffix(".dat")])):
            bak = Path(str(p) + ".bak")
            if bak.exists():
                raise InputError(f"{bak} exists: {p.name} was probably compensated in place already "
                                 "(compensating twice doubles the correction); restore or remove the backup first")


def _check_loaded(src: Path, prog, outdir, inputs) -> None:
    """Refuse an output folder that holds an input, and a program whose targets need a data
    list that was not found."""
    if outdir is not None:
        if not outdir.strip():
            raise InputError("-o: an empty folder name; give the folder to write the compensated program to")
        out = Path(outdir)
        if any(out.resolve() == Path(p).resolve().parent for p in inputs):
            raise InputError(f"{outdir}: is the input program's folder; choose another -o or use --in-place")
    if prog.dat is None:
        missing = [t for t in prog.targets if t.reason and "not declared in the .dat (none given)" in t.reason]
        if missing:
            raise InputError(f"{src}: no data list {src.stem}.dat beside it, and {len(missing)} targets "
                             f"({missing[0].name}, line {missing[0].motion_line}) need one: give --dat")


def _output_files(prog, result, outdir, in_place: bool, inputs: list, report) -> dict:
    """``{path: bytes}`` of everything the run writes: the program's changed documents, the
    report, and with ``in_place`` the backups (``inputs`` grows by the shared data lists
    written)."""
    files: dict = {}
    own = [d for d in (prog.src, prog.dat) if d is not None]
    for doc in prog.documents():
        if doc not in own and not doc.modified:
            continue       # a shared data list none of whose points was rewritten
        path = prog.path_of(doc)
        target = path if in_place else Path(outdir) / path.name
        if doc not in own:
            inputs.append(path)
            if in_place and Path(str(path) + ".bak").exists():
                raise InputError(f"{path}.bak exists: {path.name} was probably compensated in place already; "
                                 "restore or remove the backup first")
            if not in_place and target.resolve() == path.resolve():
                raise InputError(f"{outdir}: is the folder of the shared data list {path.name}; choose another -o")
        if target in files:
            raise InputError(f"{path}: two files would be written as {target}; compensate with --in-place "
                             "or give the shared data list another name")
        files[target] = doc.dump()
    if report:
        rp = Path(report)
        if any(os.path.realpath(rp) == os.path.realpath(p) for p in files):
            raise InputError(f"{report}: is also the compensated program's path; choose another report file")
        files[rp] = (json.dumps([r.to_json() for r in result.reports], indent=2).encode("utf-8")
                     if rp.suffix.lower() == ".json" else report_csv(result.reports))
    if in_place:
        # the backups are part of the same all-or-nothing write
        for p in inputs:
            files[Path(str(p) + ".bak")] = Path(p).read_bytes()
    return files


def _print_result(src: Path, prog, model, result, files, payload_kg, verbose: bool, as_json: bool) -> None:
    n_not = sum(1 for r in result.reports if not r.compensated)
    if as_json:
        doc = {"program": str(src), "written": [str(p) for p in files], "compensated": result.n_compensated,
               "not_compensated": n_not, "unreachable": [r.name for r in result.unreachable],
               "warnings": prog.warnings(), "summary": summary(result)}
        if verbose:
            doc["targets"] = [r.to_json() for r in result.reports]
        echo_json(doc)
        return
    click.echo("\n".join(summary_lines(result, verbose=verbose)))
    other_tool = sum(any(w.startswith("tool ") for w in r.warnings) for r in result.reports)
    if other_tool:
        click.echo(f"postproc: warning: {other_tool} targets use another tool than the model was measured with; "
                   "their compensation is approximate (orientation errors act on another lever)", err=True)
    if payload_kg is None and model.payload_kg is not None:
        click.echo(f"payload: assumed {model.payload_kg[0]:g} kg as measured (--payload to check another)")
    click.echo("wrote " + ", ".join(str(p) for p in files))


def _stderr(msg: str) -> None:
    click.echo(msg, err=True)
