"""Writing and reading the maps: float EXR, 16-bit PNG, normal PNG, the params sidecar.

Big maps are written band by band (:class:`PngStream`, :class:`ExrStream`), so a file never
has to be in memory as a whole.

Every file is written atomically: to a temporary file in the same folder, then renamed over the
target, so an interrupted run never leaves a half-written map behind.
"""

from __future__ import annotations

import contextlib
import os
import struct
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

import isal.isal_zlib as _deflate
import numpy as np
import OpenEXR
from PIL import Image

from .bands import band_layout, cpu_workers, ordered_map

__all__ = [
    "atomic_path",
    "write_exr",
    "write_exr_rgb",
    "read_exr",
    "write_png",
    "write_height_png",
    "quantize_height",
    "height_png_text",
    "height_exr_attributes",
    "encode_png_band",
    "filter_png_rows",
    "PngBand",
    "PngStream",
    "ExrStream",
    "adler32_combine",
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


def write_exr_rgb(path: str | Path, image: np.ndarray, *, half: bool = False) -> None:
    """Write an RGB EXR (ZIP compression) from an ``(H, W, 3)`` array: float32, or with ``half``
    16-bit floats (11 bits of mantissa, a relative error of at most 2^-11)."""
    data = np.ascontiguousarray(image, dtype=np.float16 if half else np.float32)
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    channels = {name: np.ascontiguousarray(data[..., i]) for i, name in enumerate("RGB")}
    with atomic_path(path) as tmp:
        OpenEXR.File(header, channels).write(str(tmp))


def read_exr(path: str | Path, *, channel: str | None = "Y") -> np.ndarray:
    """Read one channel of an EXR (scanlines or tiles) as float32 ``(H, W)``, or several named
    by their letters (``"RGB"``: ``(H, W, 3)``, in that order); ``None``: ``Y`` where the file
    has it, else ``RGB``. ``ValueError`` if the file is not an EXR, cannot be read or lacks a
    channel.

    Read with OpenImageIO, which reports a damaged file only by its error, where the OpenEXR
    module also prints a line to stdout and another to stderr at exit, around a caller's one-line
    error (a height.exr cut short). The same values, as fast (2048²: 0.029 s against 0.032 s;
    8192², tiled: 1.6 against 1.8 s).
    """
    import OpenImageIO as oiio

    inp = oiio.ImageInput.open(str(path))
    if inp is None:
        raise ValueError(f"{path}: {oiio.geterror() or 'not a readable image'}")
    try:
        if inp.format_name() != "openexr":
            raise ValueError(f"{path}: a {inp.format_name()} file, not an EXR")
        names = list(inp.spec().channelnames)
        if channel is None:
            channel = "Y" if "Y" in names else "RGB"
        wanted = [channel] if channel in names else list(channel)
        if not channel or any(c not in names for c in wanted):
            raise ValueError(f"{path}: no channel {channel!r} (it has {', '.join(names)})")
        pixels = inp.read_image(0, 0, 0, len(names), "float")
        if pixels is None:
            raise ValueError(f"{path}: {inp.geterror() or 'its pixels cannot be read'}")
    finally:
        inp.close()
    pixels = pixels.reshape(pixels.shape[0], pixels.shape[1], len(names))[..., [names.index(c) for c in wanted]]
    return np.ascontiguousarray(pixels[..., 0] if channel in names else pixels, dtype=np.float32)


PNG_LEVEL = 1
"""Deflate level of every PNG (ISA-L's levels 0–3, :mod:`isal.isal_zlib`): as small as zlib's
level 6 within a few per cent, about ten times faster (``scripts/bench.py`` measures it)."""

_ZLIB_HEADER = b"\x78\x01"
"""zlib stream header: deflate, 32 KiB window, no dictionary, ``FLEVEL`` 0."""


@dataclass(frozen=True)
class PngBand:
    """One band of rows of a PNG, filtered and deflated on its own (:func:`encode_png_band`)."""

    data: bytes
    """Raw deflate data, ending byte-aligned (sync flush) or, for the last band, final."""
    adler: int
    """Adler-32 of the band's filtered bytes."""
    length: int
    """Number of filtered bytes."""
    rows: int
    """Image rows in the band."""
    last: bool
    """Whether the band ends the image."""


def _png_layout(img: np.ndarray) -> tuple[int, int]:
    if img.dtype not in (np.uint8, np.uint16) or img.ndim not in (2, 3) or (img.ndim == 3 and img.shape[2] != 3):
        raise ValueError(f"PNG: {img.dtype} image of shape {img.shape}: allowed uint8/uint16, (H, W) or (H, W, 3)")
    return (16 if img.dtype == np.uint16 else 8), (0 if img.ndim == 2 else 2)


def encode_png_band(band: np.ndarray, *, last: bool, level: int = PNG_LEVEL) -> PngBand:
    """Filter and deflate one band of rows of a PNG, independently of the other bands.

    The first row of the band has filter type 0 (None), every other row type 2 (Up: each byte
    minus the byte above it), so a band needs no row of the band before it; its deflate stream
    starts afresh and ends with a sync flush (``last``: a final block), so the bands' streams,
    joined in order behind a zlib header and followed by the combined Adler-32, are one valid
    zlib stream (:class:`PngStream`). Bands can therefore be encoded on parallel threads.
    """
    rows = filter_png_rows(band)
    buf = memoryview(rows).cast("B")
    comp = _deflate.compressobj(level, _deflate.DEFLATED, -15)
    data = comp.compress(buf) + comp.flush(_deflate.Z_FINISH if last else _deflate.Z_SYNC_FLUSH)
    return PngBand(data=data, adler=_deflate.adler32(buf), length=rows.size, rows=len(rows), last=last)


def filter_png_rows(band: np.ndarray) -> np.ndarray:
    """The filtered scanlines of a band, ``(rows, 1 + row bytes)`` uint8: a filter type byte
    (0 None for the first row, 2 Up for the others) before each row's big-endian samples."""
    img = np.ascontiguousarray(band)
    bits, _ = _png_layout(img)
    n = img.shape[0]
    raw = (img.astype(">u2") if bits == 16 else img).view(np.uint8).reshape(n, -1)
    rows = np.empty((n, raw.shape[1] + 1), np.uint8)
    rows[:, 0] = 2  # Up
    rows[0, 0] = 0  # None: the band's first row stands on its own
    rows[0, 1:] = raw[0]
    np.subtract(raw[1:], raw[:-1], out=rows[1:, 1:])
    return rows


def adler32_combine(adler1: int, adler2: int, length2: int) -> int:
    """Adler-32 of ``A + B`` from that of ``A``, that of ``B`` and ``len(B)`` (zlib's formula)."""
    base = 65521
    rem = length2 % base
    sum1 = adler1 & 0xFFFF
    sum2 = (rem * sum1) % base
    sum1 = (sum1 + (adler2 & 0xFFFF) + base - 1) % base
    sum2 = (sum2 + (adler1 >> 16) + (adler2 >> 16) + base - rem) % base
    return sum1 | (sum2 << 16)


def _chunk_crc(kind: bytes, parts: tuple[bytes, ...]) -> bytes:
    """The CRC-32 of a chunk's type and data (``parts`` joined), big-endian. ISA-L's CRC-32 is the
    same function as zlib's, 3-4 times faster on 1-16 MB here (and 13 times on one 16 MB buffer of
    a quiet run)."""
    crc = _deflate.crc32(kind)
    for part in parts:
        crc = _deflate.crc32(part, crc)
    return struct.pack(">I", crc)


def _chunk(kind: bytes, data: bytes) -> bytes:
    return struct.pack(">I", len(data)) + kind + data + _chunk_crc(kind, (data,))


def _write_chunk(file, kind: bytes, parts: tuple[bytes, ...]) -> None:
    """Write the chunk ``kind`` whose data is ``parts`` joined, without joining them (a band's
    IDAT is megabytes)."""
    file.write(struct.pack(">I", sum(len(part) for part in parts)) + kind)
    for part in parts:
        file.write(part)
    file.write(_chunk_crc(kind, parts))


def colour_chunks(encoding: str | None) -> bytes:
    """The PNG chunks that say how a file's values are encoded, so that readers do not guess.

    ``"srgb"`` (colour for display: base colour, previews): ``cICP`` (BT.709 primaries, the sRGB
    transfer, full range) and ``sRGB`` (perceptual intent), with the ``gAMA`` 1/2.2 and ``cHRM``
    (BT.709 primaries, D65) the PNG specification asks to go with it. ``"linear"`` (data: normals, heights, roughness, AO): ``cICP`` (BT.709 primaries, linear
    transfer, full range; PNG third edition) and ``gAMA`` 1.0. ``None``: none.
    """
    if encoding is None:
        return b""
    if encoding == "srgb":
        chrm = struct.pack(">8I", 31270, 32900, 64000, 33000, 30000, 60000, 15000, 6000)
        return (_chunk(b"cICP", bytes([1, 13, 0, 1])) + _chunk(b"sRGB", b"\x00")
                + _chunk(b"gAMA", struct.pack(">I", 45455)) + _chunk(b"cHRM", chrm))
    if encoding == "linear":
        return _chunk(b"cICP", bytes([1, 8, 0, 1])) + _chunk(b"gAMA", struct.pack(">I", 100000))
    raise ValueError(f"encoding = {encoding!r}: allowed 'srgb', 'linear' or None")


class PngStream:
    """A PNG written band by band into an open binary file: signature, ``IHDR``, the colour
    chunks (:func:`colour_chunks`) and ``tEXt`` chunks at once, then one ``IDAT`` chunk per band
    (:func:`encode_png_band`, in order), then ``IEND`` on :meth:`close`. Memory: one band.

    Args:
        file: Binary file object open for writing.
        width, height: Image size [pixels].
        bits: 8 or 16 per sample.
        channels: 1 (grey) or 3 (RGB).
        text: ``tEXt`` chunks (Latin-1 keys and values).
        encoding: ``"srgb"``, ``"linear"`` or None (:func:`colour_chunks`).
    """

    def __init__(self, file, *, width: int, height: int, bits: int, channels: int,
                 text: dict[str, str] | None = None, encoding: str | None = None) -> None:
        if bits not in (8, 16) or channels not in (1, 3):
            raise ValueError(f"PngStream: bits = {bits}, channels = {channels}: allowed 8/16 and 1/3")
        self._file = file
        self._height = height
        self._rows = 0
        self._adler = 1
        self._done = False
        color_type = 0 if channels == 1 else 2
        head = [b"\x89PNG\r\n\x1a\n", _chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, bits, color_type, 0, 0, 0)),
                colour_chunks(encoding)]
        for k, v in (text or {}).items():
            head.append(_chunk(b"tEXt", k.encode("latin-1") + b"\0" + v.encode("latin-1")))
        file.write(b"".join(head))

    def write(self, band: PngBand) -> None:
        """Append the next band (top to bottom)."""
        if self._done:
            raise ValueError("PngStream: a band after the last one")
        parts = (_ZLIB_HEADER, band.data) if self._rows == 0 else (band.data,)
        self._adler = adler32_combine(self._adler, band.adler, band.length)
        self._rows += band.rows
        if band.last:
            if self._rows != self._height:
                raise ValueError(f"PngStream: {self._rows} rows written, the image has {self._height}")
            parts += (struct.pack(">I", self._adler),)
            self._done = True
        _write_chunk(self._file, b"IDAT", parts)

    def close(self) -> None:
        """Write ``IEND``; every row must have been written."""
        if not self._done:
            raise ValueError(f"PngStream: {self._rows} of {self._height} rows written")
        self._file.write(_chunk(b"IEND", b""))


def write_png(path: str | Path, image: np.ndarray, *, text: dict[str, str] | None = None,
              band: int | None = None, encoding: str | None = None) -> None:
    """Write an 8-bit (uint8) or 16-bit (uint16) grey or RGB PNG, with optional text chunks.

    A small encoder of its own (Pillow cannot save 16-bit RGB, and its adaptive filtering is
    slow): the PNG "Up" filter, computed in NumPy, then ISA-L's deflate at :data:`PNG_LEVEL`,
    band by band (:class:`PngStream`; ``band`` rows each, default
    :func:`leather_warp.bands.band_rows`), on parallel threads.
    """
    img = np.ascontiguousarray(image)
    bits, color_type = _png_layout(img)
    h, w = img.shape[:2]
    layout = band_layout(h, w, band=band)
    with atomic_path(path) as tmp, open(tmp, "wb") as f:
        png = PngStream(f, width=w, height=h, bits=bits, channels=1 if color_type == 0 else 3, text=text,
                        encoding=encoding)
        for b in ordered_map(lambda rr: encode_png_band(img[rr[0]:rr[1]], last=rr[1] == h), layout, cpu_workers()):
            png.write(b)
        png.close()


def height_png_text(lo: float, hi: float) -> dict[str, str]:
    """The text chunks of ``height.png``: its range [a] and unit."""
    return {"height_min": repr(lo), "height_max": repr(hi), "height_unit": "lattice spacing"}


def png_text(path: str | Path) -> dict[str, str]:
    """The ``tEXt`` chunks of a PNG before its image data (reads only the head of the file; ``{}``
    for a file that is not a PNG)."""
    out: dict[str, str] = {}
    with open(path, "rb") as f:
        if f.read(8) != b"\x89PNG\r\n\x1a\n":
            return out
        while True:
            head = f.read(8)
            if len(head) < 8:
                return out
            length, kind = struct.unpack(">I4s", head)
            if kind in (b"IDAT", b"IEND"):
                return out
            data = f.read(length)
            f.read(4)  # CRC
            if kind == b"tEXt" and b"\0" in data:
                key, _, value = data.partition(b"\0")
                out[key.decode("latin-1")] = value.decode("latin-1")


def read_height_png(path: str | Path) -> np.ndarray:
    """The heights [a] of a ``height.png`` (:func:`write_height_png`), float64: its 16-bit values
    mapped back through the range in its ``height_min`` / ``height_max`` text chunks;
    ``ValueError`` if it lacks them."""
    text = png_text(path)
    try:
        lo, hi = float(text["height_min"]), float(text["height_max"])
    except (KeyError, ValueError):
        raise ValueError(f"{path}: no height_min / height_max text chunks: not a height.png of leather-warp") from None
    values = read_png(path)
    if values.dtype != np.uint16 or values.ndim != 2:
        raise ValueError(f"{path}: a {values.dtype} image of shape {values.shape}: a height.png is 16-bit grey")
    span = hi - lo if hi > lo else 1.0
    return lo + values.astype(np.float64) / 65535.0 * span


def quantize_height(height: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """Heights as the uint16 of ``height.png``: ``rint((h − lo) / (hi − lo) · 65535)``."""
    span = hi - lo if hi > lo else 1.0
    return np.rint((height - lo) / span * 65535.0).astype(np.uint16)


def write_height_png(path: str | Path, height: np.ndarray) -> tuple[float, float]:
    """16-bit grey PNG of ``height`` normalised to its range; returns (min, max) [a].

    The range is stored in the PNG's text chunks ``height_min`` / ``height_max`` so the true
    heights can be recovered: ``h = min + (max − min) · value / 65535``.
    """
    lo, hi = float(np.min(height)), float(np.max(height))
    write_png(path, quantize_height(height, lo, hi), text=height_png_text(lo, hi))
    return lo, hi


def height_exr_attributes(spacing_cm: float, tile_cm: tuple[float, float]) -> dict[str, str | float]:
    """The header attributes that give ``height.exr``'s values a unit, for tools that read no
    ``params.toml``: ``leather_warp:unit`` (lattice spacings), ``leather_warp:spacing_cm`` (one
    lattice spacing in cm: multiply the values by it for cm) and ``leather_warp:tile_cm``
    (the tile's width and height in cm, ``"8 x 8"``)."""
    w, h = (float(v) for v in tile_cm)
    return {"leather_warp:unit": "lattice spacing", "leather_warp:spacing_cm": float(spacing_cm),
            "leather_warp:tile_cm": f"{w:g} x {h:g}"}


EXR_TILED_FROM = 4096
"""Height EXRs with a side of this many pixels or more are tiled (:data:`EXR_TILE`² tiles), so
renderers can page them; smaller ones are scanline files."""

EXR_TILE = 64
"""Tile width and height of tiled EXRs [pixels] (the usual texture-cache tile)."""

EXR_COMPRESSION = "none"
"""Compression of the streamed height EXR. The float32 heights hardly compress (ZIP saves
about 3 %) while ZIP costs more time than all other files together; ``scripts/bench.py``
measures the trade."""


class ExrStream:
    """A float32 single-channel EXR written band by band with OpenImageIO (the ``OpenEXR``
    binding writes whole arrays only), uncompressed, tiled from :data:`EXR_TILED_FROM` pixels.

    Rows are given in order with :meth:`write`; a tiled file buffers up to one row of tiles.
    Memory: a band and one row of tiles. The file has no time stamp (same bytes every run).

    Args:
        path: File to write (its suffix must be ``.exr``).
        width, height: Image size [pixels].
        channel: Channel name.
        tiled: Force tiles on or off (default: from the size).
        attributes: Extra header attributes (str, int or float values), e.g.
            :func:`height_exr_attributes`.
    """

    def __init__(self, path: str | Path, *, width: int, height: int, channel: str = "Y",
                 tiled: bool | None = None, attributes: dict[str, str | int | float] | None = None) -> None:
        import OpenImageIO as oiio

        self._width, self._height = width, height
        self.tiled = (max(width, height) >= EXR_TILED_FROM) if tiled is None else bool(tiled)
        spec = oiio.ImageSpec(width, height, 1, "float")
        spec.channelnames = (channel,)
        spec.attribute("compression", EXR_COMPRESSION)
        spec.attribute("DateTime", "")  # else OpenImageIO stamps the current time (capDate)
        for name, value in (attributes or {}).items():
            spec.attribute(name, value)
        if self.tiled:
            spec.tile_width = spec.tile_height = EXR_TILE
        self._out = oiio.ImageOutput.create(str(path))
        if self._out is None or not self._out.open(str(path), spec):
            raise OSError(f"cannot write {path}: {oiio.geterror() if self._out is None else self._out.geterror()}")
        self._row = 0  # next row to hand to OpenImageIO
        self._pending = np.empty((0, width), np.float32)

    def write(self, rows: np.ndarray) -> None:
        """Append the next rows, ``(n, width)`` float32 (top to bottom)."""
        rows = np.asarray(rows, dtype=np.float32)
        if rows.ndim != 2 or rows.shape[1] != self._width:
            raise ValueError(f"ExrStream: rows of shape {rows.shape}, the image is {self._width} wide")
        if self.tiled:
            if len(self._pending):
                rows = np.concatenate([self._pending, rows])
            n = len(rows)
            if self._row + n < self._height:
                n -= n % EXR_TILE  # whole rows of tiles only, except at the end
            self._pending = rows[n:]
            rows = rows[:n]
        if len(rows):
            self._put(rows)

    def _put(self, rows: np.ndarray) -> None:
        y0, y1 = self._row, self._row + len(rows)
        if y1 > self._height:
            raise ValueError(f"ExrStream: {y1} rows written, the image has {self._height}")
        data = np.ascontiguousarray(rows).reshape(len(rows), self._width, 1)  # OpenImageIO wants (y, x, c)
        if self.tiled:
            ok = self._out.write_tiles(0, self._width, y0, y1, 0, 1, data)
        else:
            ok = self._out.write_scanlines(y0, y1, 0, data)
        if not ok:
            raise OSError(f"EXR write failed: {self._out.geterror()}")
        self._row = y1

    def close(self) -> None:
        """Finish the file; every row must have been written."""
        if len(self._pending):
            raise ValueError(f"ExrStream: {self._row + len(self._pending)} of {self._height} rows written")
        if self._row != self._height:
            raise ValueError(f"ExrStream: {self._row} of {self._height} rows written")
        if not self._out.close():
            raise OSError(f"EXR write failed: {self._out.geterror()}")

    def abort(self) -> None:
        """Close the file after an error (its content is then incomplete)."""
        with contextlib.suppress(Exception):
            self._out.close()


def _png_depth_and_colour(path: str | Path) -> tuple[int, int] | None:
    """``(bit depth, colour type)`` from a PNG's IHDR chunk, or None if it is not a PNG."""
    with open(path, "rb") as f:
        head = f.read(26)
    if len(head) < 26 or head[:8] != b"\x89PNG\r\n\x1a\n" or head[12:16] != b"IHDR":
        return None
    return head[24], head[25]


def _read_png_16(path: str | Path) -> np.ndarray:
    """A 16-bit colour PNG (RGB, RGBA, grey + alpha) at 16 bits, through OpenImageIO (Pillow
    reads these at 8 bits); grey + alpha loses its alpha, as in :func:`read_png`."""
    import OpenImageIO as oiio

    config = oiio.ImageSpec()
    config.attribute("oiio:UnassociatedAlpha", 1)  # the stored values, not premultiplied by alpha
    buf = oiio.ImageBuf(str(path), 0, 0, config)
    pixels = buf.get_pixels(oiio.UINT16) if not buf.has_error else None
    if pixels is None or buf.has_error:
        raise OSError(f"cannot read {str(path)!r}: {buf.geterror() or oiio.geterror()}")
    pixels = np.asarray(pixels, dtype=np.uint16)
    return pixels[..., 0].copy() if pixels.shape[-1] == 2 else pixels


def png_size(path: str | Path) -> tuple[int, int]:
    """``(width, height)`` of a PNG, its chunks' checksums verified, no pixel decoded (a few
    milliseconds where decoding a 1024² RGB map takes 30–80 ms); ``ValueError`` or ``OSError``
    if it is not a readable PNG."""
    previous, Image.MAX_IMAGE_PIXELS = Image.MAX_IMAGE_PIXELS, None
    try:
        with Image.open(path) as im:
            if im.format != "PNG":
                raise ValueError(f"{path} is {im.format}, not PNG")
            size = im.size
            im.verify()
        return size
    finally:
        Image.MAX_IMAGE_PIXELS = previous


def read_png(path: str | Path, *, max_pixels: int | None = None) -> np.ndarray:
    """Read a PNG as a NumPy array at its own bit depth: uint8 for 1- to 8-bit images, uint16
    for 16-bit ones (grey, RGB and RGBA alike); ``(H, W)`` grey, ``(H, W, 3)`` RGB or
    ``(H, W, 4)`` RGBA, the stored values untouched (no gamma or colour conversion, whatever
    the file's tags say).

    Images are read as what they show: a palette image as RGB (RGBA with transparency; grey if
    every colour of it is grey), a 1-bit
    image as 8-bit grey, grey with alpha as grey (the alpha dropped). ``max_pixels`` refuses a
    larger image before it is decoded (``ValueError``); Pillow's own decompression-bomb limit is
    not used, since real maps exceed it.
    """
    previous, Image.MAX_IMAGE_PIXELS = Image.MAX_IMAGE_PIXELS, None
    try:
        with Image.open(path) as im:
            if max_pixels is not None and im.width * im.height > max_pixels:
                raise ValueError(f"{im.width}x{im.height} pixels is more than the {max_pixels} allowed")
            layout = _png_depth_and_colour(path) if im.format == "PNG" else None
            if layout is not None and layout[0] == 16 and layout[1] in (2, 4, 6):
                return _read_png_16(path)
            if im.mode == "P":
                rgb = np.array(im.convert("RGBA" if "transparency" in im.info else "RGB"))
                grey = (rgb[..., 0] == rgb[..., 1]).all() and (rgb[..., 1] == rgb[..., 2]).all()
                return rgb[..., 0].copy() if grey and rgb.shape[-1] == 3 else rgb
            if im.mode in ("1", "LA", "La"):
                im = im.convert("L")
            elif im.mode == "PA":
                im = im.convert("RGBA")
            return np.array(im)
    finally:
        Image.MAX_IMAGE_PIXELS = previous


def write_text(path: str | Path, text: str) -> None:
    """Write a UTF-8 text file atomically."""
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")
