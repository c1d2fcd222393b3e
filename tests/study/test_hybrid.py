"""The hybrid error model: ``fit --calibrate`` / ``fit --geometry CAL.toml`` (calibrated geometry +
kriging of its residual), its model file, and what validate, compensate and diagnose take from it.

The data come from the virtual cell (:mod:`kinematics.cell`): a KR 500-3 whose real geometry
differs from the nominal by D-H errors drawn at random (seeded), measured with a tool 0.6 mm
from the one the user gives, 0.02 mm repeatability and 0.01 mm tracker noise, in a wide box
where a few dozen points cannot teach kriging the geometry but do calibrate it.
"""

import json
from pathlib import Path

import numpy as np
import pytest

from kinematics import load_robot
from kinematics.cell import DRILLING_TOOL, measure, sample_poses
from kinematics.frames import frame_to_matrix, matrix_to_frame, transform_points
from kinematics.robot import DHTable
from postproc.errormodel import ErrorModel, geometry_positions
from postproc.measurements import Measurements, write_measurements

from studyutil import TOOL, assert_input_error, run, run_json

DATA = Path(__file__).resolve().parent / "data"
# noise of the cell per coordinate (repeatability 0.02, tracker 0.01 mm, independent)
SIGMA = float(np.hypot(0.02, 0.01))
# the least a perfect model leaves on held-out points: mean norm of 3-D Gaussian noise
NOISE_MEAN = SIGMA * np.sqrt(8 / np.pi)
BOX_MM = np.array([[1500.0, 2800.0], [-1200.0, 1200.0], [500.0, 2000.0]])
ORIENTATION_DEG = np.array([[-20.0, 20.0], [-15.0, 15.0], [-15.0, 15.0]])
TOOL_ERROR_MM = np.array([0.3, -0.2, 0.5])


def planted_robot(rng):
    """The KR 500-3 with a random real geometry: d and a off by 0.3-1 mm, θ and α by 0.2-0.6 mrad."""
    kr = load_robot("kr500-3")
    nom = kr.nominal.as_array()
    delta = np.zeros_like(nom)
    delta[:, 1:3] = rng.uniform(0.3, 1.0, (6, 2)) * rng.choice([-1.0, 1.0], (6, 2))
    delta[:, [0, 3]] = rng.uniform(2e-4, 6e-4, (6, 2)) * rng.choice([-1.0, 1.0], (6, 2))
    return kr.with_actual(DHTable.from_array(nom + delta))


def cell_points(robot, n, rng, placement=None):
    true_tool = DRILLING_TOOL.copy()
    true_tool[:3, 3] += TOOL_ERROR_MM
    ms = measure(robot, sample_poses(n, rng, BOX_MM, ORIENTATION_DEG), rng, tool=true_tool, table="actual")
    xyz, truth = ms.xyz_mm, ms.true_xyz_mm
    if placement is not None:
        xyz, truth = transform_points(placement, xyz), transform_points(placement, truth)
    m = Measurements(axes_rad=ms.axes_rad, xyz_mm=xyz, point=np.array([f"P{i}" for i in range(len(xyz))]))
    return m, truth


@pytest.fixture(scope="module")
def cell(tmp_path_factory):
    """80 training and 200 held-out points of one planted robot, as CSV files."""
    rng = np.random.default_rng(20240611)
    robot = planted_robot(rng)
    tmp = tmp_path_factory.mktemp("hybrid")
    train, _ = cell_points(robot, 80, rng)
    held, held_truth = cell_points(robot, 200, rng)
    write_measurements(tmp / "train.csv", train)
    write_measurements(tmp / "held.csv", held)
    return {"dir": tmp, "train": tmp / "train.csv", "held": tmp / "held.csv", "held_m": held,
            "held_truth": held_truth, "robot": robot}


@pytest.fixture(scope="module")
def fitted(cell):
    """Kriging alone and the hybrid model, the same correlation model (expg), validated."""
    out = {}
    for kind, extra in (("kriging", ()), ("hybrid", ("--calibrate",))):
        path = cell["dir"] / f"{kind}.npz"
        doc, _ = run_json("fit", cell["train"], "--robot", "kr500-3", "--tool", TOOL, "--corr", "expg", *extra,
                          "-o", path)
        val, _ = run_json("validate", path, cell["held"])
        out[kind] = {"path": path, "fit": doc, "validate": val}
    return out


def test_fit_calibrate_recovers_the_planted_geometry(cell, fitted):
    model = ErrorModel.load(fitted["hybrid"]["path"])
    assert model.kind == "hybrid" and model.geometry.actual_calibrated
    assert fitted["hybrid"]["fit"]["kind"] == "hybrid" and fitted["kriging"]["fit"]["kind"] == "kriging"
    held = cell["held_m"]
    # the calibrated geometry (table and tool) against the noise-free truth at the held-out points:
    # least squares with p parameters on 3n coordinates predicts to about sigma sqrt(p / n) (RMS
    # of the 3-D error; measured 0.011-0.019 mm over five seeds against 0.012), 2.5x for the
    # larger leverage of points between and beyond the training points
    p = 21 + 3
    n = fitted["hybrid"]["fit"]["n_points"]
    miss = np.linalg.norm(geometry_positions(model.geometry, held.axes_rad) - cell["held_truth"], axis=1)
    assert np.sqrt(np.mean(miss ** 2)) < 2.5 * SIGMA * np.sqrt(p / n)
    # the planted error is far larger than that: without calibration the nominal misses by mm
    assert fitted["hybrid"]["validate"]["uncompensated"]["mean"] > 0.5


def test_hybrid_beats_kriging_alone_on_held_out_points(fitted):
    hyb, krig = fitted["hybrid"]["validate"], fitted["kriging"]["validate"]
    # the hybrid reaches the noise floor, inflated by its parameters' estimation error
    # (sqrt(1 + p/n) with p ~ 24 geometry + kriging parameters, n = 80: 1.14) and the
    # scatter of a 200-point mean (~0.001 mm); measured 0.036-0.039 mm over five seeds
    assert NOISE_MEAN * 0.9 < hyb["compensated"]["mean"] < NOISE_MEAN * 1.2 + 0.003
    # kriging alone must learn the geometric error from 80 points in six dimensions:
    # measured 0.07-0.15 mm over five seeds, at least 1.8x the hybrid's
    assert krig["compensated"]["mean"] > 1.5 * hyb["compensated"]["mean"]
    # the geometry alone is already near the noise floor; the kriging of its residual does no harm
    assert hyb["geometry"]["mean"] < 1.3 * NOISE_MEAN
    assert hyb["compensated"]["mean"] < hyb["geometry"]["mean"] * 1.05
    assert [r["model"] for r in hyb["table"]] == ["none", "geometry", "geom+expg"]
    assert hyb["kind"] == "hybrid" and "calibrated geometry" in hyb["description"]


def test_hybrid_wins_point_by_point(cell, fitted):
    """The hybrid is better on most held-out points: a sign test at 3 sigma, more than
    1/2 + 3 * 0.5 / sqrt(n) of them (measured 81-90 % over five seeds)."""
    held = cell["held_m"]
    err = {}
    for kind in ("kriging", "hybrid"):
        m = ErrorModel.load(fitted[kind]["path"])
        err[kind] = np.linalg.norm(m.measured_frame_residuals(held.axes_rad, held.xyz_mm, m.predict(held.axes_rad)),
                                   axis=1)
    n = len(held)
    assert np.mean(err["hybrid"] < err["kriging"]) > 0.5 + 3 * 0.5 / np.sqrt(n)
    # the file's figures are these
    assert err["hybrid"].mean() == pytest.approx(fitted["hybrid"]["validate"]["compensated"]["mean"], rel=1e-6)


def test_model_file_round_trip_with_geometry_base_and_tool(cell, tmp_path):
    rng = np.random.default_rng(5)
    placement = frame_to_matrix([1.5, -2.0, 0.8, 0.04, -0.03, 0.02])   # a base off by 2.6 mm, 0.05 deg
    train, _ = cell_points(cell["robot"], 60, rng, placement=placement)
    write_measurements(tmp_path / "tr.csv", train)
    out = tmp_path / "m.npz"
    doc, r = run_json("fit", tmp_path / "tr.csv", "--robot", "kr500-3", "--tool", TOOL, "--corr", "gauss",
                      "--calibrate", "--estimate-base", "-o", out)
    assert doc["geometry"]["base"] is not None
    model = ErrorModel.load(out)
    g = model.geometry
    # the base is found: the placement, turned and shifted along A1 by the planted θ1 and d1
    # errors (fixed against the base, the base takes them up)
    planted = cell["robot"].actual.as_array() - cell["robot"].nominal.as_array()
    expected = placement @ frame_to_matrix([0, 0, planted[0, 1], np.degrees(planted[0, 0]), 0, 0])
    assert np.linalg.norm(g.base[:3, 3] - expected[:3, 3]) < 0.1
    turn = np.arccos(np.clip((np.trace(g.base[:3, :3].T @ expected[:3, :3]) - 1) / 2, -1, 1))
    assert np.degrees(turn) < 0.005
    path2 = tmp_path / "m2.npz"
    model.save(path2)
    back = ErrorModel.load(path2)
    np.testing.assert_array_equal(back.geometry.actual.as_array(), g.actual.as_array())
    np.testing.assert_allclose(back.geometry.tool, g.tool, atol=1e-9)
    np.testing.assert_allclose(back.geometry.base, g.base, atol=1e-9)
    np.testing.assert_array_equal(back.tool, model.tool)
    assert back.geometry.actual_source == g.actual_source and "base" in g.actual_source
    ax = cell["held_m"].axes_rad
    np.testing.assert_allclose(back.predict(ax), model.predict(ax), atol=1e-8)
    # the tool as given stays the model's tool; the calibrated one moved by about the planted 0.6 mm
    np.testing.assert_allclose(model.tool, frame_to_matrix([float(v.split()[1]) for v in TOOL.split(",")]),
                               atol=1e-9)
    assert doc["tool_from"] == "--tool"
    # a small model predicts exactly (no local predictor to check)
    assert doc["prediction"] == {"predictor": "exact", "sites": doc["n_points"]}


def placed_and_calibrated(cell, tmp_path, seed, placement_frame, n_held):
    """80 training and ``n_held`` held-out points (tr.csv, ho.csv) in a frame placed at
    ``placement_frame`` from the robot base, and ``calibrate --estimate-base`` on them."""
    rng = np.random.default_rng(seed)
    placement = frame_to_matrix(placement_frame)
    train, _ = cell_points(cell["robot"], 80, rng, placement=placement)
    held, _ = cell_points(cell["robot"], n_held, rng, placement=placement)
    write_measurements(tmp_path / "tr.csv", train)
    write_measurements(tmp_path / "ho.csv", held)
    cal = tmp_path / "cal.toml"
    cdoc, _ = run_json("calibrate", tmp_path / "tr.csv", "--robot", "kr500-3", "--tool", TOOL, "--estimate-base",
                       "--heldout", tmp_path / "ho.csv", "-o", cal)
    return cal, cdoc


def test_calibrate_toml_taken_by_fit_geometry(cell, tmp_path):
    cal, cdoc = placed_and_calibrated(cell, tmp_path, 6, [-1.0, 0.7, 2.2, -0.03, 0.02, 0.05], n_held=100)
    desc = load_robot(cal)
    assert desc.actual_calibrated and not np.array_equal(desc.base, np.eye(4))
    np.testing.assert_allclose(matrix_to_frame(desc.base), [cdoc["base"][k] for k in "xyzabc"], atol=1e-8)
    for args in (("--robot", "kr500-3", "--tool", TOOL, "--geometry", cal), ("--robot", cal, "--tool", TOOL)):
        out = tmp_path / "m.npz"
        fdoc, r = run_json("fit", tmp_path / "tr.csv", *args, "--corr", "gauss", "-o", out)
        model = ErrorModel.load(out)
        assert model.kind == "hybrid"
        np.testing.assert_array_equal(model.geometry.actual.as_array(), desc.actual.as_array())
        np.testing.assert_allclose(model.geometry.base, desc.base, atol=1e-12)
        np.testing.assert_allclose(model.geometry.tool, desc.tool, atol=1e-12)
        # the geometry alone on the training points is calibrate's training residual
        assert fdoc["geometry_residual"]["mean"] == pytest.approx(cdoc["train"]["mean_mm"], rel=1e-6)
        vdoc, _ = run_json("validate", out, tmp_path / "ho.csv")
        # and on the held-out points calibrate's held-out residual: the same geometry, base and tool
        assert vdoc["geometry"]["mean"] == pytest.approx(cdoc["heldout"]["mean_mm"], rel=1e-6)
        assert vdoc["compensated"]["mean"] < 1.2 * NOISE_MEAN + 0.005


def test_fit_says_which_tool_it_took(cell, tmp_path):
    cal = tmp_path / "cal.toml"
    r = run("calibrate", cell["train"], "--robot", "kr500-3", "--tool", TOOL, "-o", cal)
    assert r.exit_code == 0, r.output
    r = run("fit", cell["train"], "--robot", cal, "--corr", "gauss", "-o", tmp_path / "m.npz")
    assert r.exit_code == 0, r.output
    assert f"the [tool] of {cal} (a calibrated tool)" in r.stderr
    assert "geometry: postproc calibrate train.csv" in r.stderr
    assert "calibrated geometry alone" in r.stdout


def test_fit_option_errors(cell, tmp_path):
    out = tmp_path / "m.npz"
    r = run("fit", cell["train"], "--robot", "kr500-3", "--estimate-base", "-o", out)
    assert_input_error(r, "--estimate-base needs --calibrate")
    r = run("fit", cell["train"], "--robot", "kr500-3", "--calibrate", "--geometry", "kr500-3", "-o", out)
    assert_input_error(r, "--geometry and --calibrate exclude each other")
    r = run("fit", cell["train"], "--robot", "kr500-3", "--geometry", "ur10", "-o", out)
    assert_input_error(r, "no [actual] D-H table")
    r = run("fit", cell["train"], "-o", out)
    assert_input_error(r, "give --robot")
    assert not out.exists()


def test_format_1_model_still_loads():
    """A model file written before the hybrid model (format 1, by the code of commit 9a1e327)."""
    path = DATA / "model_format1.npz"
    model = ErrorModel.load(path)
    assert model.kind == "kriging" and model.geometry is None and model.kriging.corr == "gauss"
    assert np.array_equal(model.base, np.eye(4))
    ax = np.radians([[10.0, -60.0, 90.0, 5.0, 30.0, 0.0]])
    assert np.all(np.isfinite(model.predict(ax)))
    np.testing.assert_array_equal(model.geometric_error(ax), 0.0)
    assert "kriging (gauss)" in model.describe()


def test_validate_table3_only_for_the_kr500(tmp_path):
    """The paper's Table 3 is the KR 500-3's: a UR10 model's validation does not print it."""
    ur = Path(__file__).resolve().parents[2] / "samples" / "measurements" / "ur10"
    from postproc.measurements import read_measurements

    m = read_measurements(ur / "seriesC_random_train.csv")
    write_measurements(tmp_path / "tr.csv", m.subset(np.arange(0, len(m), 20)))
    out = tmp_path / "ur.npz"
    r = run("fit", tmp_path / "tr.csv", "--robot", "ur10", "--tool", "X 0.196,Y -0.316,Z 93.159,A 0,B 0,C 0",
            "--corr", "gauss", "--calibrate", "-o", out)
    assert r.exit_code == 0, r.output
    r = run("validate", out, ur / "seriesC_random_heldout.csv")
    assert r.exit_code == 0, r.output
    assert "Table 3" not in r.stdout and "paper" not in r.stdout
    doc = json.loads(run("validate", out, ur / "seriesC_random_heldout.csv", "--json").stdout)
    assert doc["paper_table3"] is None
    # the real robot: calibration more than halves the error, and the kriging of what it leaves
    # (111 points) takes off more still (full Series C: 1.127 -> 0.50 -> 0.10 mm)
    assert doc["geometry"]["mean"] < 0.5 * doc["uncompensated"]["mean"]
    assert doc["compensated"]["mean"] < doc["geometry"]["mean"]


def test_calibrate_help_says_when_the_base_must_be_estimated():
    r = run("calibrate", "--help")
    assert r.exit_code == 0
    text = " ".join(r.stdout.split())
    assert "When the base must be estimated" in text
    assert "tracker coordinates" in text and "hand-eye" in text


def test_diagnose_takes_the_base_of_calibrates_toml(cell, tmp_path):
    """Points in a frame 3.9 mm and 0.25 deg from the robot base: diagnose --robot CAL.toml maps
    them with the calibrated base, so its calibrated geometry is calibrate's (same held-out
    residual); with the plain description the D-H table cannot take up the base."""
    cal, cdoc = placed_and_calibrated(cell, tmp_path, 7, [3.0, -2.0, 1.5, 0.1, -0.2, 0.15], n_held=40)
    geometric = {}
    for name, robot in (("cal", cal), ("plain", "kr500-3")):
        doc, _ = run_json("diagnose", tmp_path / "tr.csv", "--heldout", tmp_path / "ho.csv", "--robot", robot,
                          "--tool", TOOL, "--effects", "backlash", "--corr", "gauss")
        geometric[name] = doc["heldout"]["geometric"]["mean_mm"]
    # the same least-squares problem (base fixed at calibrate's, θ1/d1 free instead): the same optimum
    assert geometric["cal"] == pytest.approx(cdoc["heldout"]["mean_mm"], rel=1e-4)
    assert geometric["cal"] < 1.3 * NOISE_MEAN
    # measured 1.69 mm: the base's tilt is not a D-H error
    assert geometric["plain"] > 10 * geometric["cal"]
    r = run("diagnose", tmp_path / "tr.csv", "--heldout", tmp_path / "ho.csv", "--robot", cal, "--tool", TOOL,
            "--effects", "backlash", "--corr", "gauss")
    assert r.exit_code == 0 and f"points mapped into the robot base frame by the [base] of {cal}" in r.stderr


def test_a_description_calibrate_wrote_before_the_flag_is_a_calibration(cell, tmp_path):
    """Descriptions from earlier versions of calibrate have no 'calibrated = true', only their
    source: fit --robot takes their geometry too; another [actual] table (the KR 500-3's
    reference) stays out of a plain fit."""
    cal = tmp_path / "cal.toml"
    assert run("calibrate", cell["train"], "--robot", "kr500-3", "--tool", TOOL, "-o", cal).exit_code == 0
    old = tmp_path / "old.toml"
    old.write_text("".join(line for line in cal.read_text().splitlines(keepends=True)
                           if not line.startswith("calibrated = ")))
    assert load_robot(old).actual_calibrated and not load_robot("kr500-3").actual_calibrated
    doc, _ = run_json("fit", cell["train"], "--robot", old, "--tool", TOOL, "--corr", "gauss", "-o", tmp_path / "m.npz")
    assert doc["kind"] == "hybrid"
    doc, _ = run_json("fit", cell["train"], "--robot", "kr500-3", "--tool", TOOL, "--corr", "gauss",
                      "-o", tmp_path / "k.npz")
    assert doc["kind"] == "kriging"


def test_how_a_large_model_predicts_is_reported(monkeypatch):
    # a model "large" enough for 'auto' to check its local predictor (small sizes, so that
    # the first fails)
    import kriging.localcheck as kcheck
    import kriging.scaling as kscaling
    from kriging import Kriging
    monkeypatch.setattr(kscaling, "PREDICT_EXACT_MAX", 500)
    monkeypatch.setattr(kcheck, "NEIGHBOR_SIZES", (8, 12, 16, 24, 32))
    rng = np.random.default_rng(9)
    X = rng.uniform(-1, 1, (1500, 3))
    Y = np.column_stack([np.sin(2 * X[:, 0]) + 0.5 * X[:, 1] ** 2, np.cos(1.5 * X[:, 2]) * X[:, 0]])
    Y += 0.02 * rng.standard_normal(Y.shape)
    k = Kriging(corr="gauss", nugget="estimate", method="subset", subset_size=400).fit(X, Y)
    em = ErrorModel.__new__(ErrorModel)          # only its kriging model is asked
    em.kriging = k
    p = em.prediction()
    assert p["predictor"] == "local" and p["agrees"] and p["ratio"] <= p["tolerance"] == 0.25
    assert em.prediction_text().startswith(f"prediction: local kriging, {p['n_neighbors']} of 1,500 sites")
    k.predictor = "exact"
    assert "agreed, but the exact one was asked for" in em.prediction_text()
    k.predictor = "auto"
    monkeypatch.setattr(kcheck, "LOCAL_TOLERANCE", 1e-3)
    k.local_check_ = k.local_ = None
    assert em.prediction()["predictor"] == "exact"
    assert ", at 8 neighbours, differed by" in em.prediction_text()
