"""Byte comparisons of output files that fail with a few lines, not with the files.

pytest prints both sides of a failed ``==`` in full when it runs on CI (``$CI`` set: no
truncation), so a comparison of two map files' bytes used to fill the CI log's tail with PNG
data and hide which file differed. These helpers compare SHA-1 digests and, on a difference,
say which file, where its bytes first differ, and for an image whether the decoded pixels
differ too (and in which rows): pixels that match with bytes that do not point at the encoder,
pixels that differ at the maps.
"""

from __future__ import annotations

import hashlib
import struct
from pathlib import Path

import numpy as np


def digest(folder: str | Path, names=None) -> dict[str, str]:
    """File name → SHA-1 of ``names`` in ``folder`` (default: every file in it, hidden ones too)."""
    folder = Path(folder)
    if names is None:
        names = sorted(p.name for p in folder.iterdir() if p.is_file()) if folder.is_dir() else []
    return {n: hashlib.sha1((folder / n).read_bytes()).hexdigest() if (folder / n).is_file() else "missing"
            for n in names}


def _png_chunks(data: bytes) -> list[tuple[bytes, int, int]]:
    """``(kind, start, end)`` of each chunk of a PNG's bytes."""
    out, at = [], 8
    while at + 8 <= len(data):
        (length,) = struct.unpack(">I", data[at:at + 4])
        out.append((data[at + 4:at + 8], at, at + 12 + length))
        at += 12 + length
    return out


def _decoded(path: Path) -> np.ndarray | None:
    try:
        if path.suffix == ".png":
            from leather_warp.io import read_png

            return read_png(path)
        if path.suffix == ".exr":
            from leather_warp.io import read_exr

            return read_exr(path)
    except Exception:  # a damaged file: the byte comparison says enough
        return None
    return None


def explain(a: str | Path, b: str | Path) -> str:
    """One line on how the files ``a`` and ``b`` differ ("" if they are the same bytes)."""
    a, b = Path(a), Path(b)
    if not a.is_file() or not b.is_file():
        return f"{a.name}: {'missing' if not a.is_file() else 'present'} in {a.parent}, " \
               f"{'missing' if not b.is_file() else 'present'} in {b.parent}"
    x, y = a.read_bytes(), b.read_bytes()
    if x == y:
        return ""
    n = min(len(x), len(y))
    unequal = np.flatnonzero(np.frombuffer(x, np.uint8, n) != np.frombuffer(y, np.uint8, n))
    first = int(unequal[0]) if len(unequal) else n
    line = f"{a.name}: {len(x)} vs {len(y)} bytes, first difference at byte {first}"
    if a.suffix == ".png" and x[:8] == y[:8] == b"\x89PNG\r\n\x1a\n":
        chunks = [c for c in _png_chunks(x) if c[1] <= first < c[2]]
        if chunks:
            kind, start, _ = chunks[0]
            index = sum(1 for k, s, _ in _png_chunks(x) if k == kind and s < start)
            line += f" ({kind.decode('latin-1')} chunk {index})"
    pa, pb = _decoded(a), _decoded(b)
    if pa is not None and pb is not None:
        if pa.shape != pb.shape:
            line += f"; decoded shapes {pa.shape} vs {pb.shape}"
        elif np.array_equal(pa, pb):
            line += "; decoded pixels equal (the encoding differs)"
        else:
            diff = pa != pb
            changed = np.flatnonzero(diff.reshape(diff.shape[0], -1).any(axis=1))
            big = float(np.max(np.abs(pa.astype(np.float64) - pb.astype(np.float64))))
            line += (f"; decoded pixels differ: {len(changed)} of {pa.shape[0]} rows (rows {changed.min()}…"
                     f"{changed.max()}), {int(diff.sum())} values, largest difference {big:g}")
    return line


def differences(a: str | Path, b: str | Path, names=None) -> str:
    """``; ``-joined :func:`explain` lines of the files ``names`` (default: the union of both
    folders' files) that differ between folders ``a`` and ``b``; "" when all are the same."""
    a, b = Path(a), Path(b)
    if names is None:
        names = sorted({p.name for f in (a, b) if f.is_dir() for p in f.iterdir() if p.is_file()})
    return "; ".join(s for s in (explain(a / n, b / n) for n in names) if s)


def assert_same_files(a: str | Path, b: str | Path, names=None) -> None:
    """The files ``names`` (default: all) of folders ``a`` and ``b`` are the same bytes; the
    failure message is :func:`differences`."""
    text = differences(a, b, names)
    assert not text, text
