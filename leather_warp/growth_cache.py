"""A disk cache of grown meshes, so a mesh is simulated once for all the maps made from it.

The growth depends only on the seed and the ``mesh``, ``growth`` and ``grain`` parameters (and on
the code and the device), while an artist mostly changes the rest: the crista profile, the
sulci, the dents, the colour, the map size. :func:`leather_warp.generate.grow_mesh` and
:func:`leather_warp.generate.crease_network` therefore keep each result, the initial and the
grown mesh and how the growth ended, in a file named by a hash of everything that decides it:

* the resolved ``seed``, ``mesh``, ``growth`` and ``grain`` sections, and which mesh it is (the
  fine one or the crease network's coarse one, with its side); with a ``grain.field`` image in
  use, the image's bytes too (a changed image under the same name is another growth);
* the device kind (``cpu``, or the CUDA device's name: GPU and CPU results differ in the last
  bits, which the growth, an instability, amplifies);
* a fingerprint of the code that builds and grows the mesh (the source of those modules and
  kernels) and of the versions of Warp, NumPy and SciPy (whose Delaunay builds the random mesh).

A cached result is the result: the maps made from it are byte for byte those of a run that
simulates (tested). ``leather-warp generate`` says which it was (``growth: from the cache``).

Where: ``$LEATHER_WARP_CACHE_DIR``, else ``$XDG_CACHE_HOME/leather_warp/growth``, else
``~/.cache/leather_warp/growth``. ``LEATHER_WARP_CACHE=off`` (or ``0``, ``false``, ``no``)
turns it off. A file is about 66 bytes a vertex (the initial and the grown positions, the
triangles and edges: 175 KB at the default side 48, about 17 MB for a 720×300 panel). The folder
is kept under ``$LEATHER_WARP_CACHE_MAX`` (default 2 GiB; a number of bytes, with ``K``, ``M`` or
``G``, or ``unlimited``): after each write the files used longest ago go first (a read counts as a
use), never the one just written (one that cannot be removed is skipped), and a killed writer's
temporary file goes once it is a day old. Deleting the folder is always safe. A file that cannot
be read or does not fit (damaged, from a crash) counts as absent and is replaced; a folder that
cannot be written is skipped: the cache never stops a run.

The same folder keeps arrays derived from a grown mesh that cost more to recompute than to read
(:func:`cached_arrays`): the Delaunay graph of the cristae's sites that the material's labels
walk (:func:`leather_warp.pbr.cell_sites`), named ``delaunay-<hash>.npz`` by a hash of the
sites, the period, the code and the versions, so a run whose growth comes from the cache does
not import ``scipy.spatial`` to triangulate the same sites again (the bench row ``leather-warp
generate --size 2048, growth cached``: 2.77 → 2.14 s on a 2-core VM); and the initial random
meshes (:func:`cached_mesh`, ``initial-<hash>.npz``, by a hash of the seed, the ``mesh``
parameters, the code and the versions), whose Lloyd relaxation (a periodic Delaunay
triangulation a step) a growth with other growth parameters would otherwise repeat (on a 512-side
mesh, ``scripts/generate_profile.py``'s growth stage 68.3 s with the mesh built, 6.1 s with it
read back, on a 2-core VM).
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import json
import os
import tempfile
import time
from pathlib import Path
from typing import Callable

import numpy as np

from .mesh import Mesh
from .params import LeatherParams

__all__ = ["cache_dir", "cache_limit", "code_fingerprint", "field_digest", "growth_key", "load", "store",
           "cached_growth", "cached_arrays", "cached_mesh"]

_OFF = {"off", "0", "false", "no"}
_ON = {"", "on", "1", "true", "yes"}

MAX_ENV = "LEATHER_WARP_CACHE_MAX"
"""Environment variable: the most bytes the cache folder may hold (see the module text)."""

DEFAULT_MAX_BYTES = 2 * 2**30
"""The cache folder's size limit when :data:`MAX_ENV` is not set [bytes]."""

_UNITS = {"": 1, "b": 1, "k": 2**10, "kb": 2**10, "kib": 2**10, "m": 2**20, "mb": 2**20, "mib": 2**20,
          "g": 2**30, "gb": 2**30, "gib": 2**30}

_CODE = ("mesh.py", "growth.py", "grain.py", "generate.py", "kernels/mass_spring.py", "kernels/_plane.py",
         "kernels/_options.py")
"""The package's sources that decide a grown mesh (relative to the package)."""


def cache_dir() -> Path | None:
    """The cache folder (see the module text), or None when ``LEATHER_WARP_CACHE`` turns it off.
    A bad ``$LEATHER_WARP_CACHE_MAX`` is refused here, at a run's first look at the cache."""
    switch = os.environ.get("LEATHER_WARP_CACHE", "").strip().lower()
    if switch in _OFF:
        return None
    if switch not in _ON:
        from .params import ParamError

        raise ParamError(f"LEATHER_WARP_CACHE = {os.environ['LEATHER_WARP_CACHE']!r} is not on or off: allowed "
                         f"{', '.join(sorted(_OFF))} (off) or {', '.join(sorted(_ON - {''}))} (on)")
    cache_limit()
    if os.environ.get("LEATHER_WARP_CACHE_DIR"):
        return Path(os.environ["LEATHER_WARP_CACHE_DIR"])
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "leather_warp" / "growth"


def cache_limit() -> int | None:
    """The cache folder's size limit [bytes] from ``$LEATHER_WARP_CACHE_MAX`` (None: unlimited).

    Raises :class:`~leather_warp.params.ParamError` (one line) for a value that is not a size, so
    that a run stops before its growth rather than after it.
    """
    from .params import ParamError

    text = os.environ.get(MAX_ENV, "").strip().lower()
    if not text:
        return DEFAULT_MAX_BYTES
    if text in ("unlimited", "none", "inf"):
        return None
    number = text.rstrip("kmgib")
    unit = text[len(number):]
    try:
        value = float(number)
    except ValueError:
        value = -1.0
    if unit not in _UNITS or not (value >= 0.0) or value == float("inf"):
        raise ParamError(f"{MAX_ENV} = {os.environ[MAX_ENV]!r} is not a size: allowed a number of bytes with an "
                         f"optional K, M or G (e.g. 500M, 2G), or 'unlimited'")
    return int(value * _UNITS[unit])


def _evict(folder: Path, keep: Path) -> None:
    """Remove the files of ``folder`` used longest ago (modification time: written or read) until
    it holds at most :func:`cache_limit` bytes; ``keep`` (just written) stays. Files another run
    removes meanwhile are skipped."""
    limit = cache_limit()
    if limit is None:
        return
    entries = []
    stale = time.time_ns() - 24 * 3600 * 10**9
    with os.scandir(folder) as it:
        for e in it:
            if not e.name.endswith(".npz") or not e.is_file(follow_symlinks=False):
                continue
            try:
                st = e.stat(follow_symlinks=False)
            except OSError:
                continue
            if e.name.startswith("."):  # a temporary file: a killed writer's, once a day old
                if st.st_mtime_ns < stale:
                    with contextlib.suppress(OSError):
                        os.unlink(e.path)
                continue
            entries.append((st.st_mtime_ns, e.name, st.st_size))
    total = sum(size for _, _, size in entries)
    for _, name, size in sorted(entries):  # oldest first
        if total <= limit:
            break
        if name == keep.name:
            continue
        try:
            os.unlink(folder / name)
        except FileNotFoundError:
            pass
        except OSError:  # one that cannot be removed (another user's): the next one goes instead
            continue
        total -= size


@functools.lru_cache(maxsize=1)
def code_fingerprint() -> str:
    """SHA-256 of the sources in :data:`_CODE` and the versions of Warp, NumPy and SciPy (SciPy's
    from its package metadata: importing it would cost 0.1 s on a run that does not need it)."""
    import importlib.metadata

    import warp

    h = hashlib.sha256()
    root = Path(__file__).resolve().parent
    for name in _CODE:
        h.update(name.encode() + b"\0" + (root / name).read_bytes() + b"\0")
    scipy_version = importlib.metadata.version("scipy")
    h.update(f"warp {warp.__version__} numpy {np.__version__} scipy {scipy_version}".encode())
    return h.hexdigest()


def field_digest(params: LeatherParams) -> str | None:
    """SHA-256 of the ``grain.field`` image the growth of ``params`` reads (None if it reads none):
    the image's content, which its name in the parameters does not pin down."""
    if not (params.grain.amount and params.grain.field):
        return None
    return _file_digest(params.grain.field)


def _file_digest(path: str) -> str:
    """SHA-256 of a file's bytes; of its name if it cannot be read (the growth then fails on it)."""
    try:
        with open(path, "rb") as f:
            return hashlib.file_digest(f, "sha256").hexdigest()  # in blocks: an EXR may be large
    except OSError:
        return f"unreadable {path}"


def growth_key(params: LeatherParams, *, mesh: str, device) -> str:
    """The file name (hex) of the growth of ``params`` for ``mesh`` (``"fine"`` or, for the
    crease network, ``"crease <side>"``) on ``device`` (a Warp device)."""
    d = params.to_dict()
    what = {"seed": d["seed"], "mesh": d["mesh"], "growth": d["growth"], "grain": d["grain"], "which": mesh,
            "device": "cpu" if device.is_cpu else f"cuda {device.name}", "code": code_fingerprint()}
    field = field_digest(params)
    if field is not None:  # the image's content, not only its name
        what["field"] = field
    return _digest(what)


def _digest(what: dict) -> str:
    """A cache file's name (hex): the hash of what decides its content."""
    return hashlib.sha256(json.dumps(what, sort_keys=True).encode()).hexdigest()[:32]


def load(key: str):
    """``(initial, GrowthResult)`` of ``key``, or None if the cache is off, the file is absent,
    or it cannot be read as one."""
    from .growth import GrowthResult

    f = _read(key)
    if f is None:
        return None
    try:
        initial = _mesh(f, f["initial"])
        if f["grown"].shape != f["initial"].shape or f["initial"].ndim != 2 or f["triangles"].shape[1:] != (3,):
            return None
        steps, fire_steps, converged, damped_steps = (int(v) for v in f["counts"])
        residual, seconds = (float(v) for v in f["times"])
    except Exception:  # noqa: BLE001 - a file that reads but does not fit (a missing array, a bad shape): absent
        return None
    return initial, GrowthResult(mesh=initial.with_points(f["grown"]), steps=steps, residual=residual,
                                 converged=bool(converged), fire_steps=fire_steps, damped_steps=damped_steps,
                                 seconds=seconds, cached=True)


def store(key: str, initial: Mesh, result) -> None:
    """Write ``(initial, result)`` under ``key``, atomically (a temporary file, then a rename);
    does nothing when the cache is off or the folder cannot be written."""
    _write(key, initial=initial.points, grown=result.mesh.points, triangles=initial.triangles, edges=initial.edges,
           fixed=initial.fixed, period=np.asarray(initial.period, np.float64),
           extent=np.asarray(initial.extent, np.float64),
           counts=np.array([result.steps, result.fire_steps, int(result.converged), result.damped_steps], np.int64),
           times=np.array([result.residual, result.seconds], np.float64))


def _mesh(f: dict[str, np.ndarray], points: np.ndarray) -> Mesh:
    """The :class:`Mesh` of ``points`` and a cache file's ``triangles``, ``edges``, ``fixed``,
    ``period`` and ``extent``."""
    return Mesh(points=points, triangles=f["triangles"], edges=f["edges"], period=tuple(map(float, f["period"])),
                extent=tuple(map(float, f["extent"])), fixed=f["fixed"])


_NAME = "cache_name"
"""The array in every cache file that holds its own name (its key), checked on reading."""


def _read(name: str) -> dict[str, np.ndarray] | None:
    """The arrays of ``<name>.npz`` in the cache folder, or None when the cache is off or the file
    is absent or cannot be read (damaged, cut short)."""
    folder = cache_dir()
    if folder is None:
        return None
    path = folder / f"{name}.npz"
    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except Exception:  # noqa: BLE001 - whatever a damaged file raises (BadZipFile, EOFError, …) means: absent
        return None
    if str(arrays.pop(_NAME, "")) != name:  # a file copied or renamed onto another key's name: not this key's
        return None
    try:
        os.utime(path)  # a use: the eviction removes the files used longest ago first
    except OSError:
        pass
    return arrays


def _write(name: str, **arrays: np.ndarray) -> None:
    """``arrays`` into ``<name>.npz`` of the cache folder, atomically (a temporary file, then a
    rename); nothing when the cache is off or the folder cannot be written."""
    folder = cache_dir()
    if folder is None:
        return
    try:
        folder.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{name}.", suffix=".npz", dir=folder)
        try:
            with os.fdopen(fd, "wb") as out:
                np.savez(out, **arrays, **{_NAME: np.array(name)})
            os.replace(tmp, folder / f"{name}.npz")
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
        _evict(folder, keep=folder / f"{name}.npz")
    except OSError:
        pass


def cached_growth(params: LeatherParams, *, mesh: str, device, compute: Callable[[], tuple]) -> tuple:
    """``(initial, GrowthResult)`` from the cache, or from ``compute()`` (then stored)."""
    key = growth_key(params, mesh=mesh, device=device)
    hit = load(key)
    if hit is not None:
        return hit
    initial, result = compute()
    store(key, initial, result)
    return initial, result


def cached_arrays(kind: str, key: str, compute: Callable[[], dict[str, np.ndarray]],
                  valid: Callable[[dict[str, np.ndarray]], bool] | None = None) -> dict[str, np.ndarray]:
    """The arrays ``compute()`` returns, from ``<kind>-<key>.npz`` in the cache folder when it
    holds them (then ``compute`` is not called), else computed and stored.

    ``key`` must name everything the arrays depend on (a hash of the inputs, the code and the
    versions). A file that cannot be read, or that ``valid`` rejects, counts as absent and is
    replaced. With the cache off this is ``compute()``.
    """
    name = f"{kind}-{key}"
    hit = _read(name)
    if hit and (valid is None or valid(hit)):
        return hit
    arrays = compute()
    _write(name, **arrays)
    return arrays


def cached_mesh(params: LeatherParams, compute: Callable[[], Mesh]) -> Mesh:
    """The initial mesh ``compute()`` builds for ``params``' seed and ``mesh`` parameters, from
    ``initial-<hash>.npz`` when the cache holds it, else built and stored: the same arrays, bit
    for bit, either way."""
    d = params.to_dict()
    key = _digest({"seed": d["seed"], "mesh": d["mesh"], "code": code_fingerprint()})

    def arrays() -> dict[str, np.ndarray]:
        m = compute()
        return dict(points=m.points, triangles=m.triangles, edges=m.edges, fixed=m.fixed,
                    period=np.asarray(m.period, np.float64), extent=np.asarray(m.extent, np.float64))

    def valid(a: dict[str, np.ndarray]) -> bool:
        names = ("points", "triangles", "edges", "fixed", "period", "extent")
        return (all(n in a for n in names) and a["points"].ndim == 2 and a["points"].shape[1:] == (2,)
                and a["triangles"].ndim == 2 and a["triangles"].shape[1:] == (3,)
                and a["fixed"].shape == a["points"].shape[:1] and a["period"].shape == a["extent"].shape == (2,))

    a = cached_arrays("initial", key, arrays, valid)
    return _mesh(a, a["points"])
