"""``postproc fit``: fit the kriging error model to tracker measurements."""

from __future__ import annotations

import tempfile
from pathlib import Path

import click
import numpy as np

from kinematics.frames import format_frame, matrix_to_frame
from kriging import CORRELATIONS, Kriging, error_stats, kfold_residuals, loo_residuals, select
from postproc.errormodel import ErrorModel, TrainingRegion, kriged_errors, nominal_errors
from postproc.errors import InputError
from postproc.fileio import atomic_write_bytes, check_outputs
from postproc.geometry import calibrate_geometry, geometry_from_description, geometry_summary, in_robot_base
from postproc.measurements import read_measurements

from postproc.plausibility import check_duplicate_rows, check_measured_errors, check_repeated_points

from ._common import (PAYLOAD_KG, echo_json, force_option, get_robot, json_option, measurement_tool, parse_number_or_word,
                      robot_option, tool_matrix, tool_option)


def parse_nugget(text: str):
    """``estimate`` (noise fitted by ML), ``dace`` (DACE's interpolating default) or a number."""
    return parse_number_or_word(text, "--nugget", {"estimate": "estimate", "dace": None})


def parse_cv(text: str):
    if text.lower() == "loo":
        return "loo"
    try:
        k = int(text)
    except ValueError:
        raise InputError(f"--cv: expected 'loo' or a number of folds, got {text!r}") from None
    if k < 2:
        raise InputError(f"--cv: need at least 2 folds, got {k}")
    return k


def fit_error_model(robot, meas, tool, *, corr: str, regr: int, nugget, cv, log=None, payload_kg=None,
                    geometry=None):
    """Fit the error model; ``corr='auto'`` ranks all seven by cross-validation.

    With ``geometry`` (a calibrated description, :mod:`postproc.geometry`) the model is the
    hybrid one: the kriging is fitted to what the calibrated geometry leaves.
    The payload the model is valid for comes from the ``payload`` column, else from
    ``payload_kg`` (else it is not recorded).

    Returns ``(ErrorModel, ranking table or None)``.
    """
    if len(meas) < 10:
        raise InputError(f"{meas.source}: {len(meas)} points; the error model needs at least 10")
    if cv != "loo" and not 2 <= cv <= len(meas):
        raise InputError(f"--cv {cv}: between 2 and {len(meas)} folds for {len(meas)} points")
    err = kriged_errors(robot, tool, geometry, meas.axes_rad, meas.xyz_mm)
    params = dict(regr=regr, nugget=nugget)
    table = None
    if corr == "auto":
        if log:
            log(f"fitting and cross-validating {len(CORRELATIONS)} correlation models on {len(meas)} points ...")
        def report(i, n, row):
            if log:
                what = (f"failed: {row['error']}" if row.get("error")
                        else f"cross-validated mean {row['mean']:.4f} mm, max {row['max']:.4f} mm ({row['fit_time']:.1f} s)")
                log(f"  [{i}/{n}] {row['corr']:<10} {what}")

        try:
            sel = select(meas.axes_rad, err, cv=cv, progress=report, **params)
        except ValueError as exc:
            raise InputError(f"{meas.source}: {exc}") from None
        table = sel.table
        krig = sel.best_model
        resid = sel.residuals[sel.best]
    else:
        if log:
            log(f"fitting {corr} on {len(meas)} points ...")
        try:
            krig = Kriging(corr=corr, **params).fit(meas.axes_rad, err)
        except (ValueError, np.linalg.LinAlgError) as exc:
            raise InputError(f"{meas.source}: cannot fit the {corr} model: {exc}") from None
        resid = loo_residuals(krig) if cv == "loo" else kfold_residuals(krig, k=cv)
    cv_stats = error_stats(resid)
    raw = error_stats(nominal_errors(robot, meas.axes_rad, meas.xyz_mm, tool))
    stats = {
        "kind": "kriging" if geometry is None else "hybrid",
        "n_points": len(meas),
        "corr": krig.corr,
        "regr": int(regr),
        "nugget": "estimate" if nugget == "estimate" else ("dace" if nugget is None else float(nugget)),
        "cv": cv,
        "uncompensated_mm": raw,
        "geometry_mm": None if geometry is None else error_stats(err),
        "cv_mm": cv_stats,
        "measurements": str(meas.source),
    }
    if meas.payload_kg is not None:
        payload = (float(np.min(meas.payload_kg)), float(np.max(meas.payload_kg)))
    elif payload_kg is not None:
        payload = (float(payload_kg), float(payload_kg))
    else:
        payload = None
    stats["payload_kg"] = None if payload is None else list(payload)
    model = ErrorModel(
        kriging=krig, robot=robot, tool=tool,
        region=TrainingRegion.of(meas.axes_rad, meas.xyz_mm), stats=stats, payload_kg=payload, geometry=geometry,
    )
    return model, table


@click.command("fit")
@click.argument("measurements", metavar="MEASUREMENTS.csv", type=click.Path(dir_okay=False))
@robot_option(required=False)
@tool_option()
@click.option("--calibrate", "calibrate_first", is_flag=True,
              help="Hybrid model: calibrate the geometry (D-H table and tool offset) on the points first, then "
              "krige what the calibrated geometry leaves. The model file carries the geometry.")
@click.option("--estimate-base", "estimate_base", is_flag=True,
              help="With --calibrate: also estimate the robot base in the points' frame (see 'postproc calibrate "
              "--help' for when it must be estimated).")
@click.option("--fix-tool", "fix_tool", is_flag=True, help="With --calibrate: keep the tool offset as given.")
@click.option("--geometry", "geometry_path", type=click.Path(dir_okay=False), default=None, metavar="CAL.toml",
              help="Hybrid model on a calibrated geometry: the description 'postproc calibrate -o CAL.toml' wrote "
              "(its actual table, tool and base). A --robot that is such a description is used the same way.")
@click.option("--corr", default="auto", show_default=True,
              type=click.Choice(["auto", *CORRELATIONS]),
              help="Correlation model; 'auto' ranks all seven by cross-validation and keeps the best.")
@click.option("--regr", default=1, show_default=True, type=click.IntRange(0, 2),
              help="Polynomial trend: 0 constant, 1 linear (the paper's), 2 quadratic.")
@click.option("--nugget", "nugget_text", default="estimate", show_default=True,
              help="'estimate' (noise level by maximum likelihood: for measured data), "
              "'dace' (interpolating, for noise-free simulated data) or a fixed relative nugget.")
@click.option("--cv", "cv_text", default="loo", show_default=True, help="Cross-validation: 'loo' or a number of folds.")
@click.option("--payload", "payload_kg", type=PAYLOAD_KG, default=None, metavar="KG",
              help="Payload during the measurements, when the file has no 'payload' column "
              "(recorded in the model; compensate refuses another payload).")
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False), help="Model file to write (.npz).")
@force_option("Fit even when the measured error exceeds what the robot can plausibly show (its description's "
              "max_error_mm): normally a forgotten --tool, points in another frame or unit, or another robot.")
@json_option()
def command(measurements, robot, tool, calibrate_first, estimate_base, fix_tool, geometry_path, corr, regr,
            nugget_text, cv_text, payload_kg, output, force, as_json):
    """Fit the error model: kriging of measured − nominal TCP position on the axis angles.

    MEASUREMENTS.csv holds a1..a6 (deg) and x, y, z (mm, robot base frame) per point,
    measured at the TCP given by --tool. Prints the cross-validated max/mean/std of the
    residual error and writes the model file (robot, tool, training region, statistics).

    With --calibrate (or --geometry CAL.toml) the model is the hybrid one: the calibrated
    geometry predicts the position and the kriging models what it leaves (the non-geometric
    errors). compensate still solves IK on the nominal table, as the controller does.

    \b
    Example:
      postproc fit train.csv --robot kr500-3 --tool "X 0,Y 0,Z 350,A 0,B -90,C 0" --calibrate -o model.npz
    """
    log = None if as_json else (lambda msg: click.echo(msg, err=True))
    model_robot, geometry = _robots(robot, geometry_path, calibrate_first, estimate_base, fix_tool)
    meas = read_measurements(measurements, robot=model_robot)
    # --tool, else the tool the file names (an option that disagrees is an error), else the description's
    tool_used = measurement_tool(model_robot, tool, meas, default=_fit_tool(model_robot, tool, geometry))
    tool_m, tool_from = tool_used.matrix, tool_used.label
    out = Path(output)
    check_duplicate_rows(meas)
    check_outputs(out)      # before the fit: an input or a device as -o is refused now, not after it
    check_measured_errors(model_robot, in_robot_base(meas, geometry or model_robot), tool_used, force=force, log=_stderr)
    check_repeated_points(meas, parse_nugget(nugget_text))
    if log:
        log(f"tool: {format_frame(matrix_to_frame(tool_m), digits=4)} ({tool_from})")
        if geometry is not None:
            log(f"geometry: {geometry.actual_source} (from {geometry.source})")
    if calibrate_first:
        geometry = _calibrated_geometry(model_robot, meas, tool_m, estimate_base=estimate_base, fix_tool=fix_tool,
                                        log=log)
    model, table = fit_error_model(
        model_robot, meas, tool_m, corr=corr, regr=regr, nugget=parse_nugget(nugget_text), cv=parse_cv(cv_text), log=log,
        payload_kg=payload_kg, geometry=geometry,
    )
    if geometry is not None:
        model.stats["geometry"] = geometry_summary(geometry, model_robot, tool_m)
    _save_atomic(model, out)
    st = model.stats
    if as_json:
        echo_json({"model": str(out), "kind": model.kind, "corr": st["corr"], "cv": st["cv_mm"],
                   "uncompensated": st["uncompensated_mm"], "geometry_residual": st["geometry_mm"],
                   "geometry": st.get("geometry"), "tool": format_frame(matrix_to_frame(tool_m), digits=4),
                   "tool_from": tool_from, "ranking": table, "n_points": st["n_points"],
                   "prediction": model.prediction()})
        return
    if table is not None:
        click.echo(_ranking_text(table, st["cv"]))
    u, c = st["uncompensated_mm"], st["cv_mm"]
    click.echo(f"uncompensated error: max {u['max']:.4f}  mean {u['mean']:.4f}  std {u['std']:.4f} mm")
    if geometry is not None:
        g = st["geometry_mm"]
        click.echo(f"calibrated geometry alone: max {g['max']:.4f}  mean {g['mean']:.4f}  std {g['std']:.4f} mm "
                   f"({st['geometry']['source']})")
    what = "hybrid: calibrated geometry + " if geometry is not None else ""
    click.echo(f"model {what}{st['corr']} (regr {st['regr']}), cross-validated ({st['cv']}) residual: "
               f"max {c['max']:.4f}  mean {c['mean']:.4f}  std {c['std']:.4f} mm")
    click.echo(model.prediction_text())
    click.echo(f"wrote {out}")


def _stderr(msg: str) -> None:
    click.echo(msg, err=True)


def _robots(robot: str | None, geometry_path: str | None, calibrate_first: bool, estimate_base: bool,
            fix_tool: bool):
    """The robot the model is for and the calibrated geometry of --geometry or of a calibrated
    --robot (None: kriging alone, or --calibrate)."""
    if geometry_path and calibrate_first:
        raise InputError("--geometry and --calibrate exclude each other: take a calibrated geometry, or calibrate now")
    if (estimate_base or fix_tool) and not calibrate_first:
        raise InputError(f"{'--estimate-base' if estimate_base else '--fix-tool'} needs --calibrate")
    if robot is None and geometry_path is None:
        raise InputError("give --robot (a robot name or description .toml)")
    desc = get_robot(geometry_path) if geometry_path else None
    model_robot = get_robot(robot) if robot is not None else desc
    if desc is None and model_robot.actual_calibrated and not calibrate_first:
        desc = model_robot      # a description calibrate wrote: its geometry is the one to use
    return model_robot, None if desc is None else geometry_from_description(desc, model_robot)


def _fit_tool(robot, tool: str | None, geometry):
    """The tool the points were measured with, and where it came from (said to the user)."""
    if tool is not None:
        return tool_matrix(robot, tool), "--tool"
    for desc in (robot, geometry):
        if desc is not None and not np.array_equal(desc.tool, np.eye(4)):
            calibrated = " (a calibrated tool)" if desc.actual_calibrated else ""
            return np.array(desc.tool), (f"the [tool] of {desc.source or desc.name}{calibrated}; give --tool with "
                                         "the controller's tool data if it differs")
    return np.eye(4), "no --tool and no [tool] in the description: the points are taken as measured at the flange"


def _calibrated_geometry(robot, meas, tool, *, estimate_base: bool, fix_tool: bool, log=None):
    """The hybrid model's geometry calibrated on the training points (--calibrate)."""
    what = "D-H table" + ("" if fix_tool else ", tool") + (", base" if estimate_base else "")
    if log:
        log(f"calibrating the geometry ({what}) on {len(meas)} points ...")
    geometry, res = calibrate_geometry(robot, meas, tool, estimate_base=estimate_base, estimate_tool=not fix_tool,
                                       how="postproc fit --calibrate")
    if log:
        log(f"  {res.rank} parameters fitted, fixed as not identifiable: {', '.join(res.fixed) or 'none'}"
            + ("" if res.success else f"; the fit did not converge ({res.message})"))
    return geometry


def _ranking_text(table, cv) -> str:
    lines = [f"cross-validation ({cv}), residual error of each correlation model, mm:",
             f"  {'model':<10}{'max':>9}{'min':>9}{'mean':>9}{'std':>9}"]
    for row in table:
        if row.get("error"):
            lines.append(f"  {row['corr']:<10} failed: {row['error']}")
        else:
            lines.append(f"  {row['corr']:<10}{row['max']:>9.4f}{row['min']:>9.4f}{row['mean']:>9.4f}{row['std']:>9.4f}")
    return "\n".join(lines)


def _save_atomic(model: ErrorModel, out: Path) -> None:
    """Save through a scratch file, then write atomically (no partial model, inputs protected)."""
    with tempfile.TemporaryDirectory() as tmp:
        scratch = Path(tmp) / "model.npz"
        model.save(scratch)
        atomic_write_bytes(out, scratch.read_bytes())
