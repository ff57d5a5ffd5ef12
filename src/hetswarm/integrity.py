"""Checksums of what hetswarm wrote (docs/reliability.md): one manifest per directory, crash-safe updates, verification.

DIR/checksums.json lists the files hetswarm wrote in DIR by path relative to DIR:

    {"format": "hetswarm-checksums", "version": 1,
     "files": {"config.toml": {"size": 812, "sha256": "9f…"}, …}}

An update is two-phase, so that a kill at any instant never looks like damage: first the new
bytes' size and hash are recorded as `"pending"` beside the previous ones, then the file is
written atomically (temp file + os.replace, hetswarm.io), then the pending values become the
entry. Verification accepts the entry or the pending values. Bytes are hashed in memory before
they are written, so nothing is read back. Files made by code that does not hand its bytes over
(figures, the video, the trace, the replay) get `"pending": "unknown"` while they are written and
are hashed from disk right after; a kill in that window leaves the file unverifiable until the next
command that writes the directory records it again (`settle`).
"""

from __future__ import annotations

import hashlib
import json
import threading
from contextlib import contextmanager
from pathlib import Path

from hetswarm.errors import UserError
from hetswarm.io import write_bytes, write_json

FILE = "checksums.json"
FORMAT, VERSION = "hetswarm-checksums", 1
UNKNOWN = "unknown"
_CHUNK = 1 << 20

_guard = threading.Lock()
_locks: dict[str, threading.RLock] = {}  # one per directory: runs under Dask checkpoint from threads


def _lock(root: Path) -> threading.RLock:
    key = str(Path(root).resolve())
    with _guard:
        return _locks.setdefault(key, threading.RLock())


def digest(data: bytes) -> dict:
    return {"size": len(data), "sha256": hashlib.sha256(data).hexdigest()}


def file_digest(path: Path) -> dict:
    h, size = hashlib.sha256(), 0
    with open(path, "rb") as handle:
        while chunk := handle.read(_CHUNK):
            h.update(chunk)
            size += len(chunk)
    return {"size": size, "sha256": h.hexdigest()}


def _valid_digest(d) -> bool:
    return isinstance(d, dict) and isinstance(d.get("size"), int) and isinstance(d.get("sha256"), str)


def read_manifest(root) -> dict[str, dict] | None:
    """The `files` of ROOT/checksums.json; None if there is none; UserError if it is damaged."""
    path = Path(root) / FILE
    if not path.exists():
        return None
    try:
        data = json.loads(path.read_bytes().decode("utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise UserError(f"{str(path)!r} is damaged: {exc}") from None
    files = data.get("files") if isinstance(data, dict) and data.get("format") == FORMAT else None
    if not isinstance(files, dict):
        raise UserError(f"{str(path)!r} is damaged: not a hetswarm checksum list")
    for rel, entry in files.items():
        ok = isinstance(entry, dict) and (_valid_digest(entry) or "sha256" not in entry)
        pending = entry.get("pending") if isinstance(entry, dict) else None
        if (
            not ok
            or (pending is not None and pending != UNKNOWN and not _valid_digest(pending))
            or ("sha256" not in entry and pending is None)
        ):
            raise UserError(f"{str(path)!r} is damaged: its entry for {rel!r} is malformed")
    return files


def _save(root: Path, files: dict) -> None:
    write_json(Path(root) / FILE, {"format": FORMAT, "version": VERSION, "files": dict(sorted(files.items()))})


def write_files(root, items: dict[str, bytes]) -> None:
    """Write each `rel → bytes` of `items` under ROOT atomically, recording it two-phase in ROOT's manifest."""
    root = Path(root)
    with _lock(root):
        files = read_manifest(root) or {}
        for rel, data in items.items():
            files.setdefault(rel, {})["pending"] = digest(data)
        _save(root, files)  # phase 1: the new hashes are acceptable before a byte of the files changes
        for rel, data in items.items():
            write_bytes(root / rel, data)
        for rel in items:
            entry = files[rel]
            entry.update(entry.pop("pending"))
        _save(root, files)  # phase 2: the new hashes are the only ones


def write_file(root, rel: str, data: bytes) -> None:
    write_files(root, {rel: data})


def _rels_under(root: Path, folder: str) -> list[str]:
    base = root / folder
    if not base.is_dir():
        return []
    return sorted(p.relative_to(root).as_posix() for p in base.rglob("*") if p.is_file() and not _is_temp(p))


@contextmanager
def writing(root, rels=(), folder: str | None = None):
    """Around a write by code that does not hand its bytes over: mark `rels` (and every file of
    `folder`) as being written, then hash what is there and record it (a file not made is dropped)."""
    root = Path(root)
    with _lock(root):
        files = read_manifest(root) or {}
        marked = list(rels) + ([r for r in files if r.startswith(folder.rstrip("/") + "/")] if folder else [])
        for rel in marked:
            files.setdefault(rel, {})["pending"] = UNKNOWN
        _save(root, files)
    try:
        yield
    finally:  # also after a failure: what was written is hetswarm's
        record(root, list(rels) + (_rels_under(root, folder) if folder else []) + marked)


def record(root, rels) -> None:
    """Hash the files `rels` as they are on disk now and make that their entry (a missing one is dropped)."""
    root = Path(root)
    with _lock(root):
        files = read_manifest(root) or {}
        for rel in dict.fromkeys(rels):
            path = root / rel
            if path.is_file():
                files[rel] = file_digest(path)
            else:
                files.pop(rel, None)
        _save(root, files)


def settle(root) -> None:
    """Record files left 'unknown' by a kill in the middle of a foreign write (either version is hetswarm's)."""
    root = Path(root)
    files = read_manifest(root) or {}
    open_ = [rel for rel, entry in files.items() if entry.get("pending") == UNKNOWN]
    if open_:
        record(root, open_)


def verify(root) -> list[str]:
    """Every problem with the files ROOT's manifest lists: changed, truncated, missing (empty: intact)."""
    root = Path(root)
    try:
        files = read_manifest(root)
    except UserError as exc:
        return [str(exc)]
    found = []
    for rel, entry in sorted((files or {}).items()):
        path = root / rel
        final = {k: entry[k] for k in ("size", "sha256")} if "sha256" in entry else None
        pending = entry.get("pending")
        if not path.is_file():
            if final is not None:  # atomic writes never leave a listed file absent
                found.append(f"{str(path)!r} is missing" if not path.exists() else f"{str(path)!r} is not a file")
            continue
        if pending == UNKNOWN:
            continue
        accepted = [d for d in (final, pending) if d is not None]
        size = path.stat().st_size
        if any(d["size"] == size for d in accepted):
            got = file_digest(path)["sha256"]
            if any(d["size"] == size and d["sha256"] == got for d in accepted):
                continue
        want = (final or pending)["size"]
        if all(size < d["size"] for d in accepted):
            found.append(
                f"{str(path)!r} is shorter than hetswarm wrote it (truncated or edited): "
                f"{size:,} of {want:,} bytes".replace(",", " ")
            )
        else:
            found.append(f"{str(path)!r} was changed after hetswarm wrote it (sha256 differs)")
    return found


NO_MANIFEST = "has no " + FILE


def problems(root, tracked=()) -> list[str]:
    """`verify(root)`, plus one problem for a directory that has no manifest but holds one of the
    `tracked` file names (made by an older hetswarm, or its checksums were removed)."""
    root = Path(root)
    if not (root / FILE).exists():
        present = [name for name in tracked if (root / name).exists()]
        if present:
            return [
                f"{str(root)!r} {NO_MANIFEST} (an older hetswarm made it, or it was removed), so "
                f"{str(root / present[0])!r} cannot be verified"
            ]
        return []
    return verify(root)


def require(scopes, top) -> None:
    """Refuse, with one line naming the first problem and how many there are, a set of directories
    [(root, tracked names), …] any of whose files differ from what hetswarm wrote."""
    found = [line for root, tracked in scopes for line in problems(root, tracked)]
    if not found:
        return
    more = f" (and {len(found) - 1} more problem{'s' if len(found) > 2 else ''})" if len(found) > 1 else ""
    if any(NO_MANIFEST in line for line in found):
        hint = f"if its files are as hetswarm wrote them, `hetswarm check {top} --accept` records them"
    else:
        hint = f"restore the file(s) or move the directory away; `hetswarm check {top}` lists every problem"
    raise UserError(f"{found[0]}{more}; nothing was written: {hint}")


def require_intact(root, tracked=(), top=None) -> None:
    """`require` for one directory."""
    require([(Path(root), tuple(tracked))], Path(root) if top is None else top)


def _is_temp(path: Path) -> bool:
    return path.name.startswith(".") and path.name.endswith(".tmp")


def sweep_temp(root, recursive: bool = False, patterns=(".*.tmp",)) -> int:
    """Remove the half-written temp files (.NAME.*.tmp, made by hetswarm.io) a killed process left."""
    root = Path(root)
    if not root.is_dir():
        return 0
    found = [
        p for pattern in patterns for p in (root.rglob(pattern) if recursive else root.glob(pattern)) if p.is_file()
    ]
    for path in found:
        path.unlink(missing_ok=True)
    return len(found)


def listed(root) -> list[str]:
    """The files ROOT's manifest lists (relative paths)."""
    return sorted(read_manifest(root) or {})


def accept(root, rels) -> int:
    """Record `rels` as they are now (`hetswarm check --accept`): the user vouches for them."""
    root = Path(root)
    present = [r for r in rels if (root / r).is_file()]
    with _lock(root):
        _save(root, {r: file_digest(root / r) for r in present})
    return len(present)


__all__ = [
    "FILE",
    "accept",
    "digest",
    "file_digest",
    "listed",
    "problems",
    "read_manifest",
    "record",
    "require",
    "require_intact",
    "settle",
    "sweep_temp",
    "verify",
    "write_file",
    "write_files",
    "writing",
]
