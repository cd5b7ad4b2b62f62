"""Writing and reading the maps: float EXR, 16-bit PNG, normal PNG, the params sidecar.

Every file is written atomically: to a temporary file in the same folder, then renamed over the
target, so an interrupted run never leaves a half-written map behind.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path
from typing import Iterator

import numpy as np
import OpenEXR
from PIL import Image

__all__ = [
    "atomic_path",
    "write_exr",
    "write_exr_rgb",
    "read_exr",
    "write_png",
    "write_height_png",
    "read_png",
    "write_text",
]


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it onto ``path`` if the block succeeds."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp" + path.suffix, dir=path.parent)
    os.close(fd)
    tmp_path = Path(tmp)
    try:
        yield tmp_path
        os.chmod(tmp_path, 0o666 & ~_umask())  # mkstemp makes 0600; give the usual mode
        os.replace(tmp_path, path)
    finally:
        if tmp_path.exists():
            tmp_path.unlink()


def write_exr(path: str | Path, image: np.ndarray, *, channel: str = "Y") -> None:
    """Write a float32 single-channel EXR (ZIP compression), row 0 at the top."""
    data = np.ascontiguousarray(image, dtype=np.float32)
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    with atomic_path(path) as tmp:
        OpenEXR.File(header, {channel: data}).write(str(tmp))


def write_exr_rgb(path: str | Path, image: np.ndarray) -> None:
    """Write a float32 RGB EXR (ZIP compression) from an ``(H, W, 3)`` array."""
    data = np.ascontiguousarray(image, dtype=np.float32)
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    channels = {name: np.ascontiguousarray(data[..., i]) for i, name in enumerate("RGB")}
    with atomic_path(path) as tmp:
        OpenEXR.File(header, channels).write(str(tmp))


def read_exr(path: str | Path, *, channel: str = "Y") -> np.ndarray:
    """Read one channel of an EXR as float32."""
    with OpenEXR.File(str(path)) as f:
        return np.array(f.channels()[channel].pixels, dtype=np.float32)


def write_png(path: str | Path, image: np.ndarray, *, text: dict[str, str] | None = None) -> None:
    """Write an 8-bit (uint8) or 16-bit (uint16) grey or RGB PNG, with optional text chunks.

    A small encoder of its own (Pillow cannot save 16-bit RGB, and its adaptive filtering
    takes 0.8 s for a 2048² RGB map): the PNG "Up" filter on every row, computed in NumPy, then
    zlib at level 6. Files are ~4 % larger than Pillow's, written in half the time.
    """
    img = np.ascontiguousarray(image)
    if img.dtype not in (np.uint8, np.uint16) or img.ndim not in (2, 3) or (img.ndim == 3 and img.shape[2] != 3):
        raise ValueError(f"write_png: {img.dtype} image of shape {img.shape}: allowed uint8/uint16, (H, W) or (H, W, 3)")
    with atomic_path(path) as tmp:
        _write_png_up(tmp, img, text or {})


def _write_png_up(path: Path, img: np.ndarray, text: dict[str, str]) -> None:
    """Minimal PNG writer: grey or RGB, 8 or 16 bits, filter type 2 (Up) on every row."""
    import struct
    import zlib

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

    height, width = img.shape[:2]
    bits = 16 if img.dtype == np.uint16 else 8
    color_type = 0 if img.ndim == 2 else 2
    raw = np.frombuffer(img.astype(">u2").tobytes() if bits == 16 else img.tobytes(), np.uint8).reshape(height, -1)
    rows = np.empty((height, raw.shape[1] + 1), np.uint8)
    rows[:, 0] = 2  # Up: each byte minus the byte above it, modulo 256
    rows[0, 1:] = raw[0]
    np.subtract(raw[1:], raw[:-1], out=rows[1:, 1:])
    out = [b"\x89PNG\r\n\x1a\n", chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, bits, color_type, 0, 0, 0))]
    for k, v in text.items():
        out.append(chunk(b"tEXt", k.encode("latin-1") + b"\0" + v.encode("latin-1")))
    out.append(chunk(b"IDAT", zlib.compress(rows.tobytes(), 6)))
    out.append(chunk(b"IEND", b""))
    path.write_bytes(b"".join(out))


def write_height_png(path: str | Path, height: np.ndarray) -> tuple[float, float]:
    """16-bit grey PNG of ``height`` normalised to its range; returns (min, max) [a].

    The range is stored in the PNG's text chunks ``height_min`` / ``height_max`` so the true
    heights can be recovered: ``h = min + (max − min) · value / 65535``.
    """
    lo, hi = float(np.min(height)), float(np.max(height))
    span = hi - lo if hi > lo else 1.0
    q = np.rint((height - lo) / span * 65535.0).astype(np.uint16)
    write_png(path, q, text={"height_min": repr(lo), "height_max": repr(hi), "height_unit": "lattice spacing"})
    return lo, hi


def read_png(path: str | Path) -> np.ndarray:
    """Read an 8-bit or 16-bit grey PNG, or an 8-bit RGB PNG, as a NumPy array."""
    with Image.open(path) as im:
        return np.array(im)


def write_text(path: str | Path, text: str) -> None:
    """Write a UTF-8 text file atomically."""
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")
