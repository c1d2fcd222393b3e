"""Atomic output files: written to a temporary sibling, then renamed into place."""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path

import numpy as np


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def file_mode_for(path: Path) -> int:
    """Mode a new output gets: the replaced file's, else what ``open()`` would give (0666 & ~umask).

    ``mkstemp`` creates 0600 files; without this, outputs would be unreadable to the
    rest of the cell's accounts.
    """
    try:
        return os.stat(path).st_mode & 0o7777
    except FileNotFoundError:
        return 0o666 & ~_umask()


# Inputs of the running command: no output may replace one (see :func:`protect_input`).
_INPUTS: set[str] = set()


def protect_input(path: str | os.PathLike) -> None:
    """Register a file the running command reads: writing over it is then refused."""
    _INPUTS.add(os.path.realpath(path))


def read_input_bytes(path: str | os.PathLike) -> bytes:
    """Bytes of an input file, registered as an input (:func:`protect_input`).

    Raises
    ------
    InputError
        Missing or unreadable file (named), or UTF-16 text (every format here is
        ISO-8859-1 or UTF-8).
    """
    from .errors import InputError

    try:
        data = Path(path).read_bytes()
    except FileNotFoundError:
        raise InputError(f"{path}: no such file") from None
    except OSError as exc:
        raise InputError(f"{path}: cannot read: {exc.strerror or exc}") from None
    protect_input(path)
    if data[:2] in (b"\xff\xfe", b"\xfe\xff"):
        raise InputError(f"{path}: is UTF-16 text; save it as UTF-8 or ISO-8859-1")
    return data


def clear_protected_inputs() -> None:
    """Forget the registered inputs (the CLI calls this at the start of every command)."""
    _INPUTS.clear()


def check_outputs(*paths) -> None:
    """Refuse, before any work is done, output paths (``None`` skipped) that are inputs read so far."""
    for p in paths:
        if p is not None:
            _check_destination(Path(p), frozenset())


def _check_destination(path: Path, allowed: frozenset) -> None:
    from .errors import InputError

    real = os.path.realpath(path)
    if real in _INPUTS and real not in allowed:
        raise InputError(f"{path}: is an input of this command; refusing to overwrite it")


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> None:
    """Write ``data`` to ``path`` so that readers see the old file or the whole new one."""
    atomic_write_many({path: data})


def atomic_write_text(path: str | os.PathLike, text: str, encoding: str = "utf-8") -> None:
    """Text version of :func:`atomic_write_bytes`."""
    atomic_write_bytes(path, text.encode(encoding))


def _unlink_quietly(path) -> None:
    try:
        os.unlink(path)
    except FileNotFoundError:
        pass


def atomic_write_many(files: dict, *, may_replace_inputs=()) -> None:
    """Write several files so that all of them change or none does.

    Every file is first written to a temporary sibling. Then the files it replaces are
    hard-linked aside, so that if any rename fails (a read-only or immutable destination)
    the ones already renamed are put back. A destination never exists half-written.

    Parameters
    ----------
    files : dict
        Destination path → bytes.
    may_replace_inputs : iterable of paths
        Inputs of the running command that these files may replace (``--in-place``);
        every other input is protected.

    Raises
    ------
    InputError
        A destination that is a protected input or is given twice, or one that cannot be
        written (the message names the destination, not a temp file, and says which files,
        if any, could not be put back).
    """
    from .errors import InputError

    allowed = frozenset(os.path.realpath(p) for p in may_replace_inputs)
    dests = [Path(p) for p in files]
    seen: dict = {}
    for d in dests:
        _check_destination(d, allowed)
        real = os.path.realpath(d)
        if real in seen:
            raise InputError(f"{d}: given twice as an output (also as {seen[real]})")
        seen[real] = d
    temps: list[tuple[str, Path]] = []
    saved: list[tuple[Path, str | None, bool]] = []   # (destination, link to its old content, existed)
    done: list[int] = []
    rolled_back = False
    try:
        for path, data in zip(dests, files.values()):
            try:
                path.parent.mkdir(parents=True, exist_ok=True)
                mode = file_mode_for(path)
                fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
            except OSError as exc:
                raise InputError(f"{path}: cannot write: {exc.strerror or exc}") from None
            temps.append((tmp, path))
            os.fchmod(fd, mode)
            with os.fdopen(fd, "wb") as fh:
                fh.write(data)
                fh.flush()
                os.fsync(fh.fileno())
        for tmp, path in temps:
            old, existed = None, os.path.lexists(path)
            if existed:
                old = f"{tmp}.old"
                try:
                    os.link(path, old, follow_symlinks=False)
                except OSError:
                    old = None  # no hard links here: this one cannot be put back on failure
            saved.append((path, old, existed))
        for k, (tmp, path) in enumerate(temps):
            try:
                os.replace(tmp, path)
            except OSError as exc:
                lost = _roll_back(saved, done)
                rolled_back = True
                tail = "nothing was changed" if not lost else f"could not restore {', '.join(map(str, lost))}"
                raise InputError(f"{path}: cannot write: {exc.strerror or exc}; {tail}") from None
            done.append(k)
    except BaseException:
        if not rolled_back:
            _roll_back(saved, done)
        for tmp, _ in temps:
            _unlink_quietly(tmp)
        raise
    for _, old, _ in saved:
        if old is not None:
            _unlink_quietly(old)


def _roll_back(saved, done) -> list:
    """Put back the destinations already replaced; returns those that could not be."""
    lost = []
    for k in reversed(done):
        path, old, existed = saved[k]
        try:
            if old is not None:
                os.replace(old, path)
            elif not existed:
                _unlink_quietly(path)
            else:
                lost.append(path)
        except OSError:
            lost.append(path)  # its old content stays in the .old link, which is kept
            continue
    for path, old, _ in saved:
        if old is not None and path not in lost:
            _unlink_quietly(old)
    return lost


def json_default(o):
    """``json.dumps`` fallback for numpy scalars and arrays."""
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def to_json(obj, indent: int | None = 2) -> str:
    """JSON text of results holding numpy values."""
    return json.dumps(obj, indent=indent, default=json_default)
