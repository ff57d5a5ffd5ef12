"""numba's on-disk cache, stamped with the shared sources that hetswarm's compiled functions take in.

numba stamps a cached function with the hash of its own source file only. Every numba function of
hetswarm that calls `hetswarm.fmath` or `hetswarm.simd` compiles their code into itself, so an
edit of those two files would leave, say, the reservoir's `act` loaded from the cache with the old
tanh. For a function whose source lies in this package, the stamp here is its own file's and those
two files' together; functions outside the package keep numba's stamp. (The kernel's cache has a
stamp of its own over all it compiles in: `hetswarm.sim.kernel`.) Importing this module installs
the stamp; `hetswarm/__init__.py` imports it first.
"""

from __future__ import annotations

from pathlib import Path

from numba.core import caching

PACKAGE = Path(__file__).resolve().parent
SHARED = (PACKAGE / "fmath.py", PACKAGE / "simd.py")


def _stamp(path: Path):
    st = path.stat()
    return caching._hash_source_file(str(path), st.st_mtime, st.st_size)


def _with_shared_sources(locator: type) -> type:
    def get_source_stamp(self):
        own = locator.get_source_stamp(self)
        source = getattr(self, "_py_file", None)
        if source is None or PACKAGE not in Path(source).resolve().parents:
            return own
        return (own, *(_stamp(path) for path in SHARED))

    return type(locator.__name__, (locator,), {"get_source_stamp": get_source_stamp, "_hetswarm": True})


def install() -> None:
    """Stamp hetswarm's cached functions with the shared sources too (once per process)."""
    classes = caching.CompileResultCacheImpl._locator_classes
    if not any(getattr(c, "_hetswarm", False) for c in classes):
        caching.CompileResultCacheImpl._locator_classes = [_with_shared_sources(c) for c in classes]


install()
