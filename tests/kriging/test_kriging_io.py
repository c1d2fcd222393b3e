"""Model files: round trip with metadata, clear errors for corrupt/foreign/newer files."""

import json
import zipfile

import numpy as np
import pytest

import kriging
from kriging import Kriging, ModelFileError, load, register_trend, save


def _fitted(**kw):
    rng = np.random.default_rng(0)
    X = rng.uniform(-1, 1, (40, 3))
    Y = np.column_stack([np.sin(2 * X[:, 0]), X[:, 1] * X[:, 2]])
    return Kriging(**kw).fit(X, Y), X


@pytest.mark.parametrize("kw", [dict(corr="gauss"), dict(corr="expg", nugget="estimate"),
                                dict(corr="spline", theta_per_output=True)])
def test_round_trip_predicts_identically(tmp_path, kw):
    k, X = _fitted(**kw)
    meta = {"robot": "KR 500-3", "tool": {"x_mm": 0.0, "z_mm": 310.5}, "region": [[-1, 1]] * 3}
    path = tmp_path / "model.krig"          # any name: no extension is appended
    k.save(path, metadata=meta)
    assert path.exists() and not list(tmp_path.glob(".kriging-*"))
    k2 = load(path)
    assert k2.metadata_ == meta
    Xp = X + 0.05
    y1, s1 = k.predict(Xp, return_mse=True)
    y2, s2 = k2.predict(Xp, return_mse=True)
    np.testing.assert_array_equal(y1, y2)
    np.testing.assert_array_equal(s1, s2)
    np.testing.assert_array_equal(k.theta_, k2.theta_)
    assert k2.corr == k.corr and k2.nugget == k.nugget


def test_metadata_must_be_json(tmp_path):
    k, _ = _fitted()
    with pytest.raises(ValueError, match="JSON"):
        save(k, tmp_path / "m.npz", metadata={"a": object()})
    with pytest.raises(ValueError, match="JSON"):
        save(k, tmp_path / "m.npz", metadata={"a": float("nan")})
    assert not (tmp_path / "m.npz").exists()
    assert load(_saved(tmp_path, k)).metadata_ == {}


def _saved(tmp_path, k, name="m.npz"):
    p = tmp_path / name
    save(k, p)
    return p


def test_corrupt_and_foreign_files_raise_model_file_error(tmp_path):
    k, _ = _fitted()
    good = _saved(tmp_path, k)
    raw = good.read_bytes()
    (tmp_path / "trunc.npz").write_bytes(raw[: len(raw) // 2])
    (tmp_path / "text.npz").write_text("robot,x,y\n1,2,3\n")
    np.savez(tmp_path / "foreign.npz", a=np.arange(3))
    np.save(tmp_path / "bare.npy", np.arange(3))
    for name in ("trunc.npz", "text.npz", "foreign.npz", "bare.npy", "missing.npz"):
        with pytest.raises(ModelFileError, match=name):
            load(tmp_path / name)
    # a text file (say a measurement CSV) is named as such, not by numpy's pickle guess
    with pytest.raises(ModelFileError, match=r"expected an \.npz archive, the file starts with b'robo'"):
        load(tmp_path / "text.npz")
    # flip bytes inside the archive: CRC / zlib errors become ModelFileError too
    bad = bytearray(raw)
    mid = len(bad) // 2
    bad[mid:mid + 64] = bytes(64)
    (tmp_path / "flipped.npz").write_bytes(bytes(bad))
    with pytest.raises(ModelFileError):
        load(tmp_path / "flipped.npz")
    assert issubclass(ModelFileError, ValueError)


def _rewrite(src, dst, **changes):
    with np.load(src, allow_pickle=False) as z:
        d = {k: z[k] for k in z.files}
    d.update(changes)
    np.savez(dst, **d)


def test_newer_version_wrong_shapes_and_bad_json(tmp_path):
    k, _ = _fitted()
    good = _saved(tmp_path, k)
    _rewrite(good, tmp_path / "v9.npz", format_version=np.array(9))
    with pytest.raises(ModelFileError, match="newer"):
        load(tmp_path / "v9.npz")
    _rewrite(good, tmp_path / "shape.npz", g0_C=np.eye(3))
    with pytest.raises(ModelFileError, match="g0_C"):
        load(tmp_path / "shape.npz")
    _rewrite(good, tmp_path / "json.npz", params=np.array("{not json"))
    with pytest.raises(ModelFileError, match="JSON"):
        load(tmp_path / "json.npz")
    _rewrite(good, tmp_path / "fmt.npz", format=np.array("other-model"))
    with pytest.raises(ModelFileError, match="format"):
        load(tmp_path / "fmt.npz")
    p = json.loads(str(np.load(good)["params"]))
    p["corr"] = "matern"
    _rewrite(good, tmp_path / "corr.npz", params=np.array(json.dumps(p)))
    with pytest.raises(ModelFileError, match="matern"):
        load(tmp_path / "corr.npz")
    with zipfile.ZipFile(good) as zf:   # no pickled objects anywhere
        assert all(n.endswith(".npy") for n in zf.namelist())


def test_trend_is_stored_by_registered_name(tmp_path):
    def lift(A):
        return np.column_stack([np.sin(A[:, 0])])

    k, X = _fitted(trend=lift)
    with pytest.raises(ValueError, match="register"):
        save(k, tmp_path / "t.npz")
    register_trend("test-lift", lift)
    try:
        save(k, tmp_path / "t.npz")
        k2 = load(tmp_path / "t.npz")
        np.testing.assert_array_equal(k2.predict(X[:5]), k.predict(X[:5]))
        assert k2.trend == "test-lift"
    finally:
        kriging.regression._REGISTRY.pop("test-lift")
    with pytest.raises(ModelFileError, match="not registered"):
        load(tmp_path / "t.npz")


def test_save_unfitted_is_an_error(tmp_path):
    with pytest.raises(ValueError, match="fitted"):
        save(Kriging(), tmp_path / "u.npz")
