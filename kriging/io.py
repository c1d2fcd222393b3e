"""Portable model files: ``.npz`` read with ``allow_pickle=False``.

File layout (format ``"kriging-model"``, version :data:`FORMAT_VERSION`)::

    format          str   "kriging-model"
    format_version  int   2 (1: every group had C, Ft, G, gamma; readable)
    params          str   JSON: constructor parameters (corr, regr, nugget, trend *name*, ...)
    info            str   JSON: fit information (groups, y_1d, n_evals, at_bounds, fit_time,
                          kriging package version of the writer)
    metadata        str   JSON: the caller's dict (robot, tool, training region, ...)
    X_mean X_std Y_mean Y_std  (n,) (n,) (p,) (p,)  normalisation
    S Y F           (m, n) (m, p) (m, q)             normalised training data, trend matrix
    trend_scale     (q_trend,)                       only with a trend
    g{k}_theta g{k}_eta g{k}_C g{k}_Ft g{k}_G g{k}_beta g{k}_gamma g{k}_sigma2
    g{k}_logdet g{k}_objective                       GLS state of output group k; C, Ft, G
                                                     only for m <= FACTOR_STORE_MAX (else
                                                     recomputed when needed), no gamma, C,
                                                     Ft, G for method 'local'
    ml_sites        (s,)                             sites of the likelihood search
    g{k}_local_scale g{k}_local_centres g{k}_local_neighbors g{k}_local_alpha
    g{k}_local_delta                                 the local predictor, when it is used
    g{k}_local_flags  (2,) bool                      its ``denoised`` and ``single`` (absent in
                                                     older files: both False)

Nothing executable is stored.  A trend callable is stored by its registered name
(:func:`kriging.register_trend`); saving a model with an unregistered callable raises
``ValueError``, loading one whose name is not registered raises :class:`ModelFileError`.

API: ``save(model, path, metadata=None)`` (also ``model.save(path, metadata=None)``) and
``load(path) -> Kriging``; the metadata comes back as ``model.metadata_`` (a dict, ``{}``
when none was saved).
"""

from __future__ import annotations

import io as _io
import json
import os
import tempfile
import zipfile

import numpy as np

from .likelihood import GLSState
from .local import LocalPredictor
from .model import Kriging
from .regression import get_trend

__all__ = ["ModelFileError", "save", "load", "FORMAT", "FORMAT_VERSION"]

FORMAT = "kriging-model"
FORMAT_VERSION = 2
#: Largest m whose Cholesky factor is stored: beyond, the factor (m^2 numbers, 72 MB at
#: m = 3,000) is recomputed from the stored data when needed (MSE of the exact predictor,
#: cross-validation): one factorisation.
FACTOR_STORE_MAX = 3000


class ModelFileError(ValueError):
    """A model file is unreadable, corrupt, of another format or of a newer version."""


def _json(obj, what):
    try:
        return json.dumps(obj, allow_nan=False, sort_keys=True)
    except (TypeError, ValueError) as e:
        raise ValueError(f"{what} must be JSON-serialisable (finite numbers, str, list, dict): {e}") from None


def _tolist(v):
    if v is None or isinstance(v, (str, bool, int, float)):
        return v
    if isinstance(v, (tuple, list)):
        return [_tolist(x) for x in v]
    if isinstance(v, np.ndarray):
        return v.astype(float).tolist()
    return float(v)


def save(model: Kriging, path, metadata: dict | None = None) -> None:
    """Write a fitted model to ``path`` (npz, written atomically: temp file + rename).

    Parameters
    ----------
    model : fitted :class:`~kriging.Kriging`
    path : str or os.PathLike; the name is used as given (no extension is added).
    metadata : dict or None
        JSON-serialisable information stored with the model, returned by :func:`load` as
        ``model.metadata_``.

    Raises
    ------
    ValueError
        Model not fitted, metadata not JSON-serialisable, or an unregistered trend callable.
    """
    if not isinstance(model, Kriging) or not hasattr(model, "states_"):
        raise ValueError("save needs a fitted kriging.Kriging model")
    if metadata is not None and not isinstance(metadata, dict):
        raise ValueError(f"metadata must be a dict or None, got {type(metadata).__name__}")
    params = {
        "corr": model.corr, "regr": int(model.regr),
        "nugget": model.nugget if isinstance(model.nugget, (str, type(None))) else float(model.nugget),
        "trend": model.trend_name_, "theta": _tolist(model.theta), "optimize": bool(model.optimize),
        "theta_bounds": None if model.theta_bounds is None else [_tolist(b) for b in model.theta_bounds],
        "power_bounds": _tolist(model.power_bounds), "nugget_bounds": _tolist(model.nugget_bounds),
        "theta_per_output": bool(model.theta_per_output), "optimizer": model.optimizer,
        "n_starts": None if model.n_starts is None else int(model.n_starts), "n_jobs": model.n_jobs,
        "coarse": bool(model.coarse), "method": model.method,
        "subset_size": None if model.subset_size is None else int(model.subset_size),
        "predictor": model.predictor,
        "n_neighbors": None if model.n_neighbors is None else int(model.n_neighbors),
        "start": None if model.start is None else [
            [_tolist(t), float(e)] for t, e in (model.start if isinstance(model.start, list) else [model.start])],
    }
    from . import __version__
    # the predictor first: with 'auto' on a large model this runs the local check, whose
    # verdict (and neighbourhood size) is stored, so that a reader does not check again
    predictor = model.predictor_
    info = {"groups": model.groups_, "y_1d": bool(model._y_1d), "n_evals": int(model.n_evals_),
            "n_evals_coarse": int(getattr(model, "n_evals_coarse_", 0)),
            "at_bounds": list(model.at_bounds_), "fit_time": float(getattr(model, "fit_time_", 0.0)),
            "method": getattr(model, "method_", "exact"), "writer": f"kriging {__version__}",
            "local_check": getattr(model, "local_check_", None),
            "nugget_sites": int(getattr(model, "nugget_sites_", len(getattr(model, "ml_sites_", model.S_))))}
    arrays = {
        "format": np.array(FORMAT), "format_version": np.array(FORMAT_VERSION),
        "params": np.array(_json(params, "model parameters")), "info": np.array(_json(info, "info")),
        "metadata": np.array(_json(metadata or {}, "metadata")),
        "X_mean": model.X_mean_, "X_std": model.X_std_, "Y_mean": model.Y_mean_,
        "Y_std": model.Y_std_, "S": model.S_, "Y": model.Y_, "F": model.F_,
    }
    if model.trend is not None:
        arrays["trend_scale"] = model.trend_scale_
    if hasattr(model, "ml_sites_"):
        arrays["ml_sites"] = np.asarray(model.ml_sites_, dtype=np.int64)
    m = model.S_.shape[0]
    local = None
    if predictor == "local":
        if getattr(model, "local_", None) is None:
            model._build_local()   # stored, so that a reader predicts at once
        local = model.local_
    for k, st in enumerate(model.states_):
        for name in ("theta", "beta", "gamma", "sigma2"):
            if getattr(st, name) is not None:
                arrays[f"g{k}_{name}"] = getattr(st, name)
        if st.C is not None and m <= FACTOR_STORE_MAX:
            for name in ("C", "Ft", "G"):
                arrays[f"g{k}_{name}"] = getattr(st, name)
        if local is not None:
            lp = local[k]
            for name in ("scale", "centres", "neighbors", "alpha"):
                arrays[f"g{k}_local_{name}"] = getattr(lp, name)
            arrays[f"g{k}_local_delta"] = np.array(lp.delta)
            arrays[f"g{k}_local_flags"] = np.array([lp.denoised, lp.single])
        arrays[f"g{k}_eta"] = np.array(st.eta)
        arrays[f"g{k}_logdet"] = np.array(st.logdet)
        arrays[f"g{k}_objective"] = np.array(st.objective)
    buf = _io.BytesIO()
    np.savez_compressed(buf, **arrays)
    path = os.fspath(path)
    d = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(prefix=".kriging-", suffix=".tmp", dir=d)
    try:
        umask = os.umask(0)
        os.umask(umask)
        os.fchmod(fd, 0o666 & ~umask)  # mkstemp's 0600 would hide the model from other users
        with os.fdopen(fd, "wb") as fh:
            fh.write(buf.getvalue())
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def _arr(z, key, path, shape=None, ndim=None):
    if key not in z:
        raise ModelFileError(f"{path}: not a valid kriging model file (missing {key!r})")
    try:
        a = z[key]
    except Exception as e:  # zlib / zip CRC errors surface here
        raise ModelFileError(f"{path}: corrupt model file (entry {key!r}: {e})") from None
    if a.dtype.kind in "fiu":
        a = a.astype(float)
        if not np.all(np.isfinite(a)):
            raise ModelFileError(f"{path}: corrupt model file ({key!r} has non-finite values)")
    if ndim is not None and a.ndim != ndim:
        raise ModelFileError(f"{path}: corrupt model file ({key!r} has {a.ndim} dimensions, expected {ndim})")
    if shape is not None and tuple(a.shape) != tuple(shape):
        raise ModelFileError(f"{path}: corrupt model file ({key!r} has shape {a.shape}, expected {tuple(shape)})")
    return a


def _text(z, key, path):
    a = _arr(z, key, path)
    if a.dtype.kind != "U" or a.ndim != 0:
        raise ModelFileError(f"{path}: not a valid kriging model file ({key!r} is not text)")
    return str(a)


def load(path) -> Kriging:
    """Read a model written by :func:`save`.

    Returns
    -------
    Kriging
        Fitted model, ready for ``predict``; ``model.metadata_`` holds the saved metadata.

    Raises
    ------
    ModelFileError
        Unreadable, corrupt or foreign file, a newer format version, or a trend name that
        is not registered in this process.
    """
    path = os.fspath(path)
    try:
        with open(path, "rb") as f:
            head = f.read(4)
        z = np.load(path, allow_pickle=False)
    except FileNotFoundError:
        raise ModelFileError(f"{path}: no such model file") from None
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as e:
        if isinstance(e, ValueError) and head != b"PK\x03\x04":
            # not a zip: numpy's guess ("pickled data") says nothing to a user
            raise ModelFileError(f"{path}: not a kriging model file (expected an .npz archive, the file starts "
                                 f"with {head!r})") from None
        raise ModelFileError(f"{path}: not a kriging model file ({e})") from None
    if not isinstance(z, np.lib.npyio.NpzFile):
        raise ModelFileError(f"{path}: not a kriging model file (a bare .npy array, not an npz archive)")
    with z:
        try:
            return _load(z, path)
        except ModelFileError:
            raise
        except (KeyError, ValueError, TypeError, IndexError, zipfile.BadZipFile, OSError, EOFError) as e:
            raise ModelFileError(f"{path}: corrupt model file ({type(e).__name__}: {e})") from None


def _load(z, path) -> Kriging:
    params, info, metadata = _documents(z, path)
    model = _unfitted(params, path)
    S, Y, F = _data(z, path, model)
    m, n = S.shape
    p, q = Y.shape[1], F.shape[1]
    groups = info.get("groups")
    if (not isinstance(groups, list) or not groups or
            sorted(j for g in groups for j in g) != list(range(p))):
        raise ModelFileError(f"{path}: corrupt model file (output groups {groups!r})")
    method = info.get("method", "exact")
    if method not in ("exact", "subset", "local"):
        raise ModelFileError(f"{path}: corrupt model file (method {method!r})")
    from .correlation import n_theta
    nth = n_theta(model.corr, n)
    states, local = [], []
    for k, g in enumerate(groups):
        st = _group_state(z, path, k, len(g), m, q, nth, method)
        states.append(st)
        if f"g{k}_local_centres" in z:
            local.append(_local_predictor(z, path, k, len(g), model.corr, st, S))
    if method == "local" and len(local) != len(groups):
        raise ModelFileError(f"{path}: corrupt model file (local model without its neighbourhoods)")
    model.groups_ = groups
    model.states_ = states
    model.method_ = method
    model.local_ = local if len(local) == len(groups) else None
    model.ml_sites_ = (_arr(z, "ml_sites", path, ndim=1).astype(np.int64) if "ml_sites" in z
                       else np.arange(m))
    model.nugget_sites_ = int(info.get("nugget_sites", len(model.ml_sites_)))
    if isinstance(info.get("local_check"), dict):
        model.local_check_ = info["local_check"]
    model._y_1d = bool(info.get("y_1d", False))
    model.n_evals_ = int(info.get("n_evals", 0))
    model.n_evals_coarse_ = int(info.get("n_evals_coarse", 0))
    model.at_bounds_ = list(info.get("at_bounds", []))
    model.optim_ = []
    model.fit_time_ = float(info.get("fit_time", 0.0))
    model._collect()
    model.metadata_ = metadata
    return model


def _documents(z, path) -> tuple[dict, dict, dict]:
    """The format check and the JSON documents ``params``, ``info``, ``metadata``."""
    fmt = _text(z, "format", path) if "format" in z else None
    if fmt != FORMAT:
        raise ModelFileError(f"{path}: not a kriging model file (format {fmt!r}, expected {FORMAT!r})")
    ver = _arr(z, "format_version", path, shape=())
    if int(ver) != ver or int(ver) < 1:
        raise ModelFileError(f"{path}: invalid format version {ver!r}")
    if int(ver) > FORMAT_VERSION:
        raise ModelFileError(f"{path}: format version {int(ver)} is newer than this reader "
                             f"({FORMAT_VERSION}); upgrade the kriging package")
    try:
        params = json.loads(_text(z, "params", path))
        info = json.loads(_text(z, "info", path))
        metadata = json.loads(_text(z, "metadata", path))
    except json.JSONDecodeError as e:
        raise ModelFileError(f"{path}: corrupt model file (bad JSON: {e})") from None
    if not isinstance(params, dict) or not isinstance(info, dict) or not isinstance(metadata, dict):
        raise ModelFileError(f"{path}: corrupt model file (params/info/metadata are not objects)")
    return params, info, metadata


def _unfitted(params: dict, path) -> Kriging:
    """The estimator with the saved constructor parameters (a trend must be registered)."""
    if params.get("trend") is not None:
        try:
            get_trend(params["trend"])
        except KeyError as e:
            raise ModelFileError(f"{path}: model uses trend {params['trend']!r}, which is not "
                                 f"registered in this process: {e.args[0]}") from None
    for key in ("theta_bounds", "power_bounds", "nugget_bounds"):
        if isinstance(params.get(key), list):
            params[key] = tuple(params[key])
    try:
        model = Kriging(**params)
        model._check_params()
    except (TypeError, ValueError) as e:
        raise ModelFileError(f"{path}: corrupt model file (parameters: {e})") from None
    return model


def _data(z, path, model: Kriging):
    """Normalised sites, outputs and regression matrix ``(S, Y, F)``, set on ``model`` with
    the normalisation."""
    S = _arr(z, "S", path, ndim=2)
    m, n = S.shape
    Y = _arr(z, "Y", path, ndim=2)
    if Y.shape[0] != m:
        raise ModelFileError(f"{path}: corrupt model file (S has {m} rows, Y {Y.shape[0]})")
    p = Y.shape[1]
    F = _arr(z, "F", path, ndim=2)
    if F.shape[0] != m:
        raise ModelFileError(f"{path}: corrupt model file (F has {F.shape[0]} rows, expected {m})")
    model.X_mean_ = _arr(z, "X_mean", path, shape=(n,))
    model.X_std_ = _arr(z, "X_std", path, shape=(n,))
    model.Y_mean_ = _arr(z, "Y_mean", path, shape=(p,))
    model.Y_std_ = _arr(z, "Y_std", path, shape=(p,))
    if np.any(model.X_std_ <= 0) or np.any(model.Y_std_ <= 0):
        raise ModelFileError(f"{path}: corrupt model file (non-positive scale)")
    model.S_, model.Y_, model.F_ = S, Y, F
    model.n_features_in_, model.n_outputs_ = n, p
    if model.trend is not None:
        model.trend_scale_ = _arr(z, "trend_scale", path, ndim=1)
    return S, Y, F


def _group_state(z, path, k: int, pg: int, m: int, q: int, nth: int, method: str) -> GLSState:
    """The GLS state of output group ``k`` (``pg`` outputs); factors are optional."""
    def opt(key, shape):
        return _arr(z, key, path, shape=shape) if key in z else None

    st = GLSState(
        theta=_arr(z, f"g{k}_theta", path, shape=(nth,)),
        eta=float(_arr(z, f"g{k}_eta", path, shape=())),
        C=opt(f"g{k}_C", (m, m)), Ft=opt(f"g{k}_Ft", (m, q)), G=opt(f"g{k}_G", (q, q)),
        beta=_arr(z, f"g{k}_beta", path, shape=(q, pg)),
        gamma=opt(f"g{k}_gamma", (m, pg)),
        sigma2=_arr(z, f"g{k}_sigma2", path, shape=(pg,)),
        logdet=float(_arr(z, f"g{k}_logdet", path, shape=())),
        objective=float(_arr(z, f"g{k}_objective", path, shape=())),
    )
    if (st.gamma is None) != (method == "local") or len({st.C is None, st.Ft is None, st.G is None}) > 1:
        raise ModelFileError(f"{path}: corrupt model file (group {k}: missing arrays)")
    if st.C is not None:
        if np.any(np.diag(st.C) <= 0):
            raise ModelFileError(f"{path}: corrupt model file (group {k} factors invalid)")
        st.C = np.asfortranarray(st.C)
    if np.any(st.sigma2 < 0):
        raise ModelFileError(f"{path}: corrupt model file (group {k} variances invalid)")
    return st


def _local_predictor(z, path, k: int, pg: int, corr: str, st: GLSState, S) -> LocalPredictor:
    """The saved local predictor of output group ``k``."""
    m, n = S.shape
    nbr = _arr(z, f"g{k}_local_neighbors", path, ndim=2)
    cen = _arr(z, f"g{k}_local_centres", path, shape=(nbr.shape[0],))
    alpha = _arr(z, f"g{k}_local_alpha", path, shape=(nbr.shape[0], nbr.shape[1], pg))
    if nbr.size and (nbr.min() < 0 or nbr.max() >= m or cen.min() < 0 or cen.max() >= m):
        raise ModelFileError(f"{path}: corrupt model file (group {k}: local indices)")
    flags = _arr(z, f"g{k}_local_flags", path, shape=(2,)) if f"g{k}_local_flags" in z else None
    denoised, single = (False, False) if flags is None else map(bool, flags)
    return LocalPredictor(corr, st.theta, st.eta, S, _arr(z, f"g{k}_local_scale", path, shape=(n,)),
                          cen.astype(np.int64), nbr.astype(np.int64), alpha,
                          float(_arr(z, f"g{k}_local_delta", path, shape=())),
                          denoised=denoised, single=single)
