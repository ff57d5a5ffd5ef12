"""Atomic, pickle-free file writes and checked reads (.npz, .json, text)."""

from __future__ import annotations

import json
import os
import tempfile
import zipfile
from pathlib import Path

import numpy as np

from hetswarm import limits
from hetswarm.errors import UserError


def default_mode() -> int:
    """Permissions a plain `open(path, "w")` would give (mkstemp makes files private)."""
    umask = os.umask(0o022)
    os.umask(umask)
    return 0o666 & ~umask


def _os_reason(exc: OSError) -> str:
    """'No space left on device', 'Permission denied', …: the part of an OSError a person needs."""
    return exc.strerror or exc.__class__.__name__


def writable_dir(path) -> Path:
    """Check, leaving nothing behind, that `path` is or can be made a directory; UserError otherwise.

    The nearest existing ancestor must be a directory where a folder can be made (so `mkdir -p`
    would work there): probed by making and removing an empty one.
    """
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise UserError(f"cannot use {str(path)!r} as a directory: it is a file")
    probe = path
    while not probe.exists():
        if probe.parent == probe:
            break
        probe = probe.parent
    if probe.exists() and not probe.is_dir():
        raise UserError(f"cannot create directory {str(path)!r}: {str(probe)!r} is a file")
    try:  # the real test, as root too (os.access says yes to root even on /proc or a read-only mount)
        os.rmdir(tempfile.mkdtemp(dir=probe, prefix=".hetswarm-probe-"))
    except OSError as exc:
        raise UserError(f"cannot write to {str(path)!r}: directory {str(probe)!r}: {_os_reason(exc)}") from None
    return path


def ensure_dir(path) -> Path:
    """`mkdir -p path`, with a one-line UserError for a file in the way or a read-only place."""
    path = Path(path)
    if path.is_dir():
        return path
    writable_dir(path)
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UserError(f"cannot create directory {str(path)!r}: {_os_reason(exc)}") from None
    return path


def _atomic(path: Path, write) -> None:
    path = Path(path)
    if path.is_dir():
        raise UserError(f"cannot write {str(path)!r}: it is a directory")
    ensure_dir(path.parent)  # default and explicit output folders are created, parents too
    try:
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    except OSError as exc:
        raise UserError(f"cannot write {str(path)!r}: {_os_reason(exc)}") from None
    try:
        with os.fdopen(fd, "wb") as handle:
            write(handle)
            handle.flush()
            os.fsync(handle.fileno())
        os.chmod(tmp, default_mode())
        os.replace(tmp, path)
    except OSError as exc:  # disk full, quota, a file system that refuses: the old file is untouched
        Path(tmp).unlink(missing_ok=True)
        raise UserError(
            f"cannot write {str(path)!r}: {_os_reason(exc)}; the previous version, if any, is kept"
        ) from None
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_bytes(path, data: bytes) -> None:
    """Write `data` to `path` atomically (temp file + os.replace)."""
    _atomic(Path(path), lambda h: h.write(data))


def write_text(path, text: str) -> None:
    write_bytes(path, text.encode("utf-8"))


def json_bytes(obj) -> bytes:
    """The exact bytes `write_json` writes for `obj` (so they can be hashed before writing)."""
    return (json.dumps(obj, indent=2, allow_nan=True) + "\n").encode("utf-8")


def write_json(path, obj) -> None:
    write_bytes(path, json_bytes(obj))


def npz_bytes(compressed: bool = True, **arrays) -> bytes:
    """The bytes of an .npz archive of `arrays`, built in memory; object arrays are refused (no pickle)."""
    import io as _io

    for name, value in arrays.items():
        if np.asarray(value).dtype == object:
            raise TypeError(f"array {name!r} has dtype object; only plain arrays are saved")
    buf = _io.BytesIO()
    (np.savez_compressed if compressed else np.savez)(buf, **arrays)
    return buf.getvalue()


def save_npz(path, compressed: bool = True, **arrays) -> None:
    """Save arrays to `path` (.npz) atomically; object arrays are refused (no pickle)."""
    for name, value in arrays.items():
        if np.asarray(value).dtype == object:
            raise TypeError(f"array {name!r} has dtype object; only plain arrays are saved")
    saver = np.savez_compressed if compressed else np.savez
    _atomic(Path(path), lambda h: saver(h, **arrays))


def load_npz(path, required: tuple[str, ...] = ()) -> dict[str, np.ndarray]:
    """All arrays of an .npz file, checking that `required` ones are there."""
    path = Path(path)
    if not path.is_file():
        raise UserError(f"file {str(path)!r} does not exist")
    try:
        with zipfile.ZipFile(path) as archive:  # sizes before inflating: a small file may unpack to terabytes
            unpacked = sum(info.file_size for info in archive.infolist())
    except Exception as exc:  # zipfile's own too: NotImplementedError (a version or method), RuntimeError, EOFError
        raise UserError(f"cannot read {str(path)!r} as .npz: {exc}") from None
    limits.check_memory(f"reading {str(path)!r}", unpacked)
    try:
        with np.load(path, allow_pickle=False) as data:
            if not hasattr(data, "files"):
                raise UserError(f"{str(path)!r} is not an .npz archive")
            arrays = {name: data[name] for name in data.files}
    except UserError:
        raise
    except Exception as exc:
        raise UserError(f"cannot read {str(path)!r} as .npz: {exc}") from None
    missing = [name for name in required if name not in arrays]
    if missing:
        raise UserError(f"{str(path)!r} lacks required arrays: {', '.join(missing)}")
    return arrays


def read_text(path) -> str:
    """A text file hetswarm wrote, or one UserError line if it is unreadable, not UTF-8 or binary."""
    path = Path(path)
    try:
        text = path.read_bytes().decode("utf-8")
    except UnicodeDecodeError as exc:
        raise UserError(f"{str(path)!r} is damaged: not UTF-8 text ({exc.reason} at byte {exc.start})") from None
    except OSError as exc:
        raise UserError(f"cannot read {str(path)!r}: {exc.strerror or exc}") from None
    if "\0" in text:
        raise UserError(f"{str(path)!r} is damaged: it holds binary data")
    return text


def read_json(path) -> object:
    path = Path(path)
    if not path.is_file():
        raise UserError(f"file {str(path)!r} does not exist")
    try:
        return json.loads(path.read_text(encoding="utf-8-sig"))  # a BOM is not an error
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise UserError(f"cannot read {str(path)!r} as JSON: {exc}") from None
    except (ValueError, RecursionError):  # a number of > 4 300 digits, brackets nested too deep
        raise UserError(f"cannot read {str(path)!r} as JSON: a number too long or nesting too deep") from None
