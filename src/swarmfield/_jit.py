"""How swarmfield compiles its physics with numba, in one place.

- :func:`scalar` compiles a per-robot or per-pair function of the paper (eq. 1–27). LLVM
  inlines it into whatever calls it (so that loops over robots or pairs vectorise); it is
  never an entry point of its own, and has no Python entry point (:class:`CompiledOnly`).
- :func:`stage` compiles a part of a driver with loops of its own (called, not inlined;
  compiled-only as well).
- :func:`inline` is :func:`scalar` inlined at numba's IR level (per-robot functions that
  take arrays: no reference counting per call).
- :func:`driver` compiles an entry point called from Python (an array driver or the fused
  step), cached on disk (``cache=True``) and releasing the GIL (``nogil=True``).

numba keys a cached entry point on its own source file only: editing a scalar function in
another file would otherwise load stale machine code. :class:`PackageLocator` (installed on
import, before any entry point is decorated) adds to each cache stamp a hash of every source
file of the compiled packages (:data:`COMPILED_PACKAGES`), so any edit there recompiles.

With ``NUMBA_DISABLE_JIT=1`` everything runs as plain Python (slow, but traced by coverage).
"""

from __future__ import annotations

import hashlib
from functools import lru_cache
from pathlib import Path

import numba
import numpy as np

ROOT = Path(__file__).resolve().parent
#: Packages (and modules) whose source is compiled into the entry points.
COMPILED_PACKAGES = (
    "fields", "vehicles", "neighbors", "sensing", "compiled", "_jit.py", "_math.py", "_scratch.py",
    "_atomic.py",
)  # fmt: skip

#: ``NUMBA_DISABLE_JIT=1``: every function below is plain Python.
DISABLED = bool(numba.config.DISABLE_JIT)


@lru_cache(maxsize=1)
def package_stamp() -> str:
    """sha256 of every source file compiled into the entry points (cached per process)."""
    h = hashlib.sha256()
    for name in COMPILED_PACKAGES:
        p = ROOT / name
        files = sorted(p.rglob("*.py")) if p.is_dir() else [p]
        for f in files:
            h.update(str(f.relative_to(ROOT)).encode())
            h.update(f.read_bytes())
    return h.hexdigest()


def _install_locator() -> None:
    """Put :class:`PackageLocator` first among numba's cache locators (idempotent)."""
    try:
        from numba.core import caching
    except ImportError:  # pragma: no cover - numba without the caching module
        return

    class PackageLocator(caching._CacheLocator):
        """numba's own locator for a swarmfield file, with :func:`package_stamp` added."""

        def __init__(self, inner: caching._CacheLocator) -> None:
            self._inner = inner
            self._py_file = getattr(inner, "_py_file", "")

        def ensure_cache_path(self) -> None:
            self._inner.ensure_cache_path()

        def get_cache_path(self) -> str:
            return self._inner.get_cache_path()

        def get_source_stamp(self):
            return (self._inner.get_source_stamp(), package_stamp())

        def get_disambiguator(self) -> str:
            return self._inner.get_disambiguator()

        @classmethod
        def from_function(cls, py_func, py_file):
            try:
                inside = Path(py_file).resolve().is_relative_to(ROOT)
            except (OSError, ValueError):
                return None
            if not inside:
                return None
            for base in (
                caching.UserProvidedCacheLocator,
                caching.InTreeCacheLocator,
                caching.UserWideCacheLocator,
            ):
                inner = base.from_function(py_func, py_file)
                if inner is not None:
                    return cls(inner)
            return None

    classes = caching.CacheImpl._locator_classes
    if not any(getattr(c, "__name__", "") == "PackageLocator" for c in classes):
        classes.insert(0, PackageLocator)


_install_locator()


class CompiledOnly(numba.core.registry.CPUDispatcher):
    """A compiled function without a Python entry point (:func:`scalar`, :func:`stage`).

    numba builds each function's wrappers for calls from Python (and for ``cfunc``) even when
    only compiled code calls it; for the physics' per-robot functions, which compiled code
    always inlines, that was ≈ 1.5 s of a fresh machine's first run. Without the wrapper a
    call from Python would crash the interpreter, so it raises instead.
    """

    def __call__(self, *args, **kwargs):
        f = self.py_func
        raise TypeError(
            f"{f.__module__}.{f.__qualname__} runs only inside swarmfield's compiled code (it "
            "has no Python entry point); call the array function or driver built on it"
        )


def _compiled_only(**options):
    """``numba.njit`` of a function that only compiled code calls (:class:`CompiledOnly`)."""

    def deco(fn):
        d = numba.njit(fn, fastmath=False, cache=False, nogil=True, error_model="numpy",
                       no_cpython_wrapper=True, no_cfunc_wrapper=True, **options)  # fmt: skip
        if not DISABLED:
            d.__class__ = CompiledOnly
        return d

    return deco


def scalar(fn):
    """Compile a per-robot or per-pair function, inlined by LLVM into whatever calls it.

    Inlined always (``forceinline``): a loop over robots or pairs vectorises only when its
    body is one piece of straight-line code. Division by zero gives inf or NaN as in numpy
    (``error_model="numpy"``): the Python model's check is a branch, which stops the
    vectoriser, and the step checks every new row for finite values anyway. Called from
    compiled code only (:class:`CompiledOnly`): the array functions are its Python face.
    """
    return _compiled_only(forceinline=True)(fn)


def stage(fn):
    """Compile a part of a driver that holds loops of its own (a stage of the fused step):
    a function its callers call, not inlined into them (that would only repeat its code).
    Called from compiled code only (:class:`CompiledOnly`)."""
    return _compiled_only()(fn)


def inline(fn):
    """:func:`scalar` inlined into its callers at numba's IR level.

    For per-robot functions that take arrays: a compiled call with array arguments updates
    their reference counts (atomic operations costing more than the arithmetic); inlined, the
    counts are pruned away. And for the fused step's thin layers (the neighbour sum, the
    sweep and its phases, the vehicle dispatch, the commit, the workspace): every compiled
    function is a unit of numba's pipeline and LLVM's, each linking and optimising its callees
    again, so each layer inlined takes ≈ 0.3 s off a fresh machine's first run (six of them:
    the serial kernel's compilation went from ≈ 10.2 s to ≈ 8.5 s; speed and results the
    same).
    """
    return numba.njit(fn, fastmath=False, cache=False, nogil=True, inline="always",
                      error_model="numpy")  # fmt: skip


def driver(fn):
    """Compile an entry point called from Python: cached on disk, GIL released."""
    return numba.njit(fn, fastmath=False, cache=True, nogil=True, error_model="numpy")


def table(dtype, records=()) -> np.ndarray:
    """A structured array of ``dtype`` holding ``records`` (np.record values), as the
    compiled code reads it: a plain ndarray (a recarray costs ~4 µs more per call to
    dispatch), or a recarray when the JIT is off (so that ``rec.field`` works in Python)."""
    t = np.zeros(len(records), dtype=dtype)
    for k, r in enumerate(records):
        t[k] = r
    return t.view(np.recarray) if DISABLED else t


def record(dtype) -> np.record:
    """An empty record of ``dtype`` whose fields can be set by attribute (builders use it).

    Field names must not be attributes of :class:`numpy.record` (``shape``, ``size``, …):
    with the JIT off, ``rec.shape`` would read numpy's attribute, not the field.
    """
    clash = sorted(set(dtype.names) & set(dir(np.record)))
    if clash:
        raise ValueError(f"record fields {clash} clash with numpy.record attributes; rename them")
    return np.zeros(1, dtype=dtype).view(np.recarray)[0]


def threads() -> int:
    """Threads the threaded drivers may use (numba's setting, NUMBA_NUM_THREADS)."""
    return int(numba.get_num_threads())


__all__ = [
    "CompiledOnly",
    "DISABLED",
    "driver",
    "inline",
    "package_stamp",
    "record",
    "scalar",
    "stage",
    "table",
    "threads",
]
