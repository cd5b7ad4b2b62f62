"""Size against time of the output files' compression settings, on the default preset's maps.

    python3 scripts/compression_trade.py               # 4096², a few minutes on 2 cores
    python3 scripts/compression_trade.py --size 1024   # quicker

The maps are those ``leather-warp generate --size N`` writes, filtered as its PNG writer filters
them (bands of :func:`leather_warp.bands.band_rows` rows, Up filter), then deflated per band by
each codec on one thread; the height EXR is written whole by the ``OpenEXR`` binding with each
compression, and band by band by OpenImageIO (what ``generate`` uses). Prints a markdown table:
size, time and throughput per file and setting, and the totals against the old setting (zlib 6
for the PNGs, scanline ZIP for the EXR). Times are process CPU seconds of one thread.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
import zlib
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))


def maps(size: int):
    """``(heights, {png name: uint array})`` of the default preset at ``size``."""
    import warp as wp

    wp.config.log_level = wp.LOG_ERROR
    from leather_warp import io, load_preset
    from leather_warp.generate import grow_mesh
    from leather_warp.maps import encode_cavity, relief_band, texel_size
    from leather_warp.synthesis import HeightSynthesizer

    p = load_preset("default").replace({"maps.size": size})
    initial, grown = grow_mesh(p, device="cpu")
    synth = HeightSynthesizer(initial, grown.mesh, p, device="cpu")
    padded = synth.rows_wrapped(-1, size + 1)
    h = np.ascontiguousarray(padded[1:-1])
    normal, preview = relief_band(padded, texel=texel_size(initial.extent, h.shape), device="cpu")
    lo, hi = float(h.min()), float(h.max())
    return h, {"height.png": io.quantize_height(h, lo, hi), "normal.png": normal,
               "cavity.png": encode_cavity(h, h_min=lo, h_max=hi), "preview.png": preview}


def codecs():
    import isal.isal_zlib as iz

    out = {f"zlib {lv}": (lambda lv: lambda b, last: _zlib(b, lv, last))(lv) for lv in (1, 3, 6)}
    for lv in (0, 1, 2, 3):
        out[f"ISA-L {lv}"] = (lambda lv: lambda b, last: _isal(iz, b, lv, last))(lv)
    return out


def _zlib(buf, level, last):
    c = zlib.compressobj(level, zlib.DEFLATED, -15)
    return c.compress(buf) + c.flush(zlib.Z_FINISH if last else zlib.Z_SYNC_FLUSH)


def _isal(iz, buf, level, last):
    c = iz.compressobj(level, iz.DEFLATED, -15)
    return c.compress(buf) + c.flush(iz.Z_FINISH if last else iz.Z_SYNC_FLUSH)


def png_rows(images: dict[str, np.ndarray]):
    """``(rows of the table)``: per PNG file and codec, bytes and CPU seconds."""
    from leather_warp import io
    from leather_warp.bands import band_layout

    rows = []
    for name, img in images.items():
        layout = band_layout(img.shape[0], img.shape[1])
        bands = [io.filter_png_rows(img[r0:r1]) for r0, r1 in layout]
        raw = sum(b.nbytes for b in bands)
        for codec, fn in codecs().items():
            t = time.process_time()
            n = sum(len(fn(memoryview(b).cast("B"), k == len(bands) - 1)) for k, b in enumerate(bands))
            rows.append((name, codec, raw, n, time.process_time() - t))
    return rows


def exr_rows(h: np.ndarray, folder: Path):
    import OpenEXR
    import OpenImageIO as oiio

    from leather_warp import io

    oiio.attribute("exr_threads", 1)
    OpenEXR.set_global_thread_count(0)  # one thread, like the other rows
    rows = []
    path = folder / "h.exr"
    for label, comp in (("scanline ZIP (OpenEXR, before)", "ZIP_COMPRESSION"), ("scanline none", "NO_COMPRESSION"),
                        ("scanline ZIPS", "ZIPS_COMPRESSION"), ("scanline PIZ", "PIZ_COMPRESSION"),
                        ("scanline RLE", "RLE_COMPRESSION"),
                        ("scanline ZSTD (recent OpenEXR only)", "ZSTD_COMPRESSION")):
        if not hasattr(OpenEXR, comp):
            continue
        t = time.process_time()
        OpenEXR.File({"compression": getattr(OpenEXR, comp), "type": OpenEXR.scanlineimage}, {"Y": h}).write(str(path))
        rows.append(("height.exr", label, h.nbytes, path.stat().st_size, time.process_time() - t))
    for comp in ("none", "zip"):
        t = time.process_time()
        old = io.EXR_COMPRESSION
        io.EXR_COMPRESSION = comp
        try:
            exr = io.ExrStream(path, width=h.shape[1], height=h.shape[0], tiled=True)
            for r0 in range(0, h.shape[0], 256):
                exr.write(h[r0:r0 + 256])
            exr.close()
        finally:
            io.EXR_COMPRESSION = old
        rows.append(("height.exr", f"tiled {io.EXR_TILE}² {comp} (OpenImageIO, streamed)", h.nbytes,
                     path.stat().st_size, time.process_time() - t))
    return rows


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", type=int, default=4096)
    args = ap.parse_args()
    h, images = maps(args.size)
    with tempfile.TemporaryDirectory() as tmp:
        rows = png_rows(images) + exr_rows(h, Path(tmp))
    print(f"default preset, {args.size}², one thread (CPU seconds)\n")
    print("| file | setting | raw MB | MB | ratio | CPU s | MB/s (raw) |\n|---|---|---|---|---|---|---|")
    for name, codec, raw, n, t in rows:
        print(f"| {name} | {codec} | {raw / 1e6:.1f} | {n / 1e6:.2f} | {n / raw:.3f} | {t:.2f} | {raw / 1e6 / max(t, 1e-9):.0f} |")
    print("\n| PNGs together | MB | CPU s | size vs zlib 6 | speed vs zlib 6 |\n|---|---|---|---|---|")
    png = [r for r in rows if r[0] != "height.exr"]
    total = {c: (sum(r[3] for r in png if r[1] == c), sum(r[4] for r in png if r[1] == c)) for c in codecs()}
    ref = total["zlib 6"]
    for c, (n, t) in total.items():
        print(f"| {c} | {n / 1e6:.1f} | {t:.2f} | {100 * (n / ref[0] - 1):+.1f} % | {ref[1] / max(t, 1e-9):.1f}× |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
