"""Row bands: how a map is split for computing and writing it in bounded memory.

The layout depends only on the map's shape and the supersampling (never on the number of
threads), so every band holds the same rows on every machine and every run; results are put
together in band order.
"""

from __future__ import annotations

import os
from collections import deque
from concurrent.futures import ThreadPoolExecutor
from typing import Callable, Iterable, Iterator, TypeVar

__all__ = ["BAND_PIXELS", "MIN_BANDS", "THREADS_ENV", "available_cores", "band_rows", "band_layout", "ordered_map", "cpu_workers"]

BAND_PIXELS = 2**21
"""Largest band of the splat layers [samples]: ``rows · supersample × cols · supersample``
(8 MiB per float32 layer, whatever the map size)."""

MIN_BANDS = 8
"""Maps are split into at least this many bands (while bands keep at least one row), so that
small maps keep a few cores busy too."""

T = TypeVar("T")
R = TypeVar("R")


def band_rows(rows: int, cols: int, supersample: int = 1) -> int:
    """Rows per band of a ``(rows, cols)`` map: at most :data:`BAND_PIXELS` samples of the
    ``supersample``-times finer splat layers, and at most ``rows / MIN_BANDS``; at least 1."""
    f = max(1, int(supersample))
    by_memory = BAND_PIXELS // (max(1, int(cols)) * f * f)
    return max(1, min(by_memory, -(-int(rows) // MIN_BANDS)))


def band_layout(rows: int, cols: int, supersample: int = 1, *, band: int | None = None) -> list[tuple[int, int]]:
    """``[(r0, r1), ...]``: consecutive half-open row ranges covering ``0 … rows``.

    ``band`` forces the rows per band (tests use small bands); default :func:`band_rows`.
    """
    b = int(band) if band is not None else band_rows(rows, cols, supersample)
    if b < 1:
        raise ValueError(f"band = {band}: allowed band >= 1")
    return [(r, min(r + b, rows)) for r in range(0, rows, b)]


THREADS_ENV = "LEATHER_WARP_THREADS"
"""Environment variable that sets :func:`cpu_workers` (``leather-warp sweep`` sets it in each
worker, so that two workers on two cores do not run four threads)."""


def cpu_workers() -> int:
    """Worker threads for CPU work (the growth's vertex ranges, the bands of the synthesis and
    the writers): ``$LEATHER_WARP_THREADS`` if set, else the cores this process may run on, up to
    4. Results never depend on it (the growth's ranges and the bands are summed in a fixed order)."""
    env = os.environ.get(THREADS_ENV, "").strip()
    if env:
        if not (env.isascii() and env.isdecimal()) or int(env) < 1:
            from .params import ParamError

            raise ParamError(f"{THREADS_ENV} = {env!r} is not a thread count: allowed a whole number of 1 or more")
        return int(env)
    return max(1, min(4, available_cores()))


def available_cores() -> int:
    """The cores this process may run on (its CPU affinity; all of the machine's where unknown)."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def ordered_map(fn: Callable[[T], R], items: Iterable[T], workers: int, *, ahead: int | None = None) -> Iterator[R]:
    """``fn`` over ``items`` on ``workers`` threads, results yielded in the order of ``items``.

    At most ``ahead`` (default ``2 · workers``) calls are in flight or finished but not yet
    consumed, so memory stays bounded by a few results. ``workers <= 1`` runs in the caller.
    """
    if workers <= 1:
        for item in items:
            yield fn(item)
        return
    limit = max(1, ahead if ahead is not None else 2 * workers)
    pending: deque = deque()
    with ThreadPoolExecutor(max_workers=workers) as pool:
        try:
            for item in items:
                pending.append(pool.submit(fn, item))
                if len(pending) >= limit:
                    yield pending.popleft().result()
            while pending:
                yield pending.popleft().result()
        finally:
            for f in pending:
                f.cancel()
