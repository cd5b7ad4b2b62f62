"""Variant sweeps on Dask: ``leather-warp sweep`` and :func:`sweep`.

The variants are the product of a grid (``--grid crista.alpha=1.3,2,2.7``), the rows of a file
(TOML ``[[variant]]`` tables of ``--set``-style keys, or a CSV with one column per key) and the
seeds (``--seeds 0-3``), each on top of a preset or config. Each variant is one ``generate``
(and with ``render``, one close-up or overview render) into ``OUT/<id>/``, where ``id`` is a
short hash of the variant's fully resolved parameters: the same variant always lands in the same
folder, whatever else the sweep holds.

The tasks run on a Dask ``distributed`` cluster: by default a ``LocalCluster`` of worker
processes on this machine (one thread each; the package's own CPU threads per worker are the
cores divided among the workers, :data:`leather_warp.bands.THREADS_ENV`), or any running
cluster given by its scheduler address (its workers need this package installed and must see
``OUT`` at the same path). Each worker loads the Warp kernels once, when it starts.

It behaves like a batch system: a variant that fails (a combination of values no field allows
alone, a map too large for the memory) is recorded in the index with its one-line error and the
others go on; a rerun skips every variant whose folder is already the whole set its parameters
make (``params.toml`` identical, every file there: folders change as one set, see
:mod:`leather_warp.outdir`), so a killed sweep resumes where it was; Ctrl-C stops the cluster.
At the end: ``OUT/index.csv`` and ``OUT/contact_sheet.png``.
"""

from __future__ import annotations

import csv
import hashlib
import io as _io
import itertools
import json
import math
import os
import re
import signal
import sys
import textwrap
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np
from distributed.diagnostics.plugin import WorkerPlugin

from .bands import available_cores
from .params import (LeatherParams, ParamError, describe_fields, field_path, parse_assignment, read_toml_text,
                     resolve, short_repr, with_absolute_field)

__all__ = ["SweepVariant", "parse_grid", "parse_seeds", "read_variants", "expand", "variant_id", "sweep",
           "run_variant", "is_whole_set", "contact_sheet", "MAX_VARIANTS", "RENDERS"]

MAX_VARIANTS = 1000
"""Default limit on the variants of one sweep (``--max-variants``)."""

RENDERS = {"closeup": (360, 360), "overview": (480, 270)}
"""Renders a sweep can make per variant, and their size [pixels]."""

RECORD = "sweep-record.json"
"""What a finished variant's folder keeps of its run (steps, wall time), for a resumed index."""


def _keys() -> set[str]:
    return {f.name for f in describe_fields()}


def _check_key(key: str, where: str) -> str:
    if key not in _keys():
        raise ParamError(f"{where} {key!r} is not a parameter: allowed section.name, e.g. crista.alpha "
                         "(every parameter: docs/development.md)")
    return key


def _value(key: str, text: str) -> Any:
    return parse_assignment(f"{key}={text}")[1]


def parse_grid(items: Sequence[str]) -> list[tuple[str, list[Any]]]:
    """``["crista.alpha=1.3,2", "seed=1,2"]`` → ``[("crista.alpha", [1.3, 2]), ("seed", [1, 2])]``.

    Each item is ``section.name=v1,v2,…`` (values read as ``--set`` reads them); a key twice, an
    unknown key, no ``=`` or an empty value is a one-line :class:`ParamError`."""
    grid: list[tuple[str, list[Any]]] = []
    for item in items:
        key, sep, raw = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise ParamError(f"--grid {item!r} is not of the form section.name=v1,v2,...")
        _check_key(key, "--grid")
        values = [v.strip() for v in raw.split(",")]
        if not raw.strip() or any(v == "" for v in values):
            raise ParamError(f"--grid {item!r} has an empty value: allowed section.name=v1,v2,... with no empty item")
        if key in (k for k, _ in grid):
            raise ParamError(f"--grid {key} is given twice: put all its values in one --grid")
        grid.append((key, [_value(key, v) for v in values]))
    return grid


def parse_seeds(text: str | None) -> list[int] | None:
    """``"0-3"`` → ``[0, 1, 2, 3]``; ``"0,5,7"``; ``"4"``; ``None`` → ``None`` (the base's seed)."""
    if text is None:
        return None
    seeds: list[int] = []
    for part in text.split(","):
        m = re.fullmatch(r"\s*([0-9]+)\s*(?:-\s*([0-9]+)\s*)?", part)
        if not m:
            raise ParamError(f"--seeds = {_shown(text)!r} is not of the form A-B or A,B,C: allowed e.g. 0-3 or 0,5,7")
        if any(g and len(g) > 18 for g in m.groups()):
            raise ParamError(f"--seeds = {_shown(text)!r}: {_shown(part.strip())} is out of range: allowed seeds "
                             "below 4294967296")
        a, b = int(m.group(1)), int(m.group(2) or m.group(1))
        if b < a or b >= 2**32:
            raise ParamError(f"--seeds = {text!r}: {part.strip()} is not a rising range of seeds below 4294967296")
        if b - a >= 100_000:
            raise ParamError(f"--seeds = {text!r}: {part.strip()} holds more than 100000 seeds")
        seeds.extend(range(a, b + 1))
    return list(dict.fromkeys(seeds))


def _flatten(table: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in table.items():
        key = f"{prefix}{k}"
        if isinstance(v, Mapping):
            out.update(_flatten(v, key + "."))
        else:
            out[key] = v
    return out


def read_variants(path: str | Path) -> list[dict[str, Any]]:
    """The variants of a file: a ``.toml`` of ``[[variant]]`` tables (``"crista.alpha" = 1.3`` or
    ``crista.alpha = 1.3``), or a ``.csv`` whose header names the keys and each row a variant; the
    name's ending says which (any other: a :class:`ParamError`)."""
    path = Path(path)
    if path.suffix.lower() not in (".csv", ".toml"):
        raise ParamError(f"--variants = {str(path)!r} is neither a .csv nor a .toml file: allowed a name ending "
                         f"in .csv (a header of keys, a row per variant) or .toml ([[variant]] tables)")
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ParamError(f"--variants = {str(path)!r} cannot be read: {getattr(exc, 'strerror', None) or exc}") from None
    rows: list[dict[str, Any]] = []
    if path.suffix.lower() == ".csv":
        table = list(csv.reader(_io.StringIO(text.lstrip("\ufeff"))))  # Excel's "CSV UTF-8" starts with a BOM
        header = [k.strip() for k in (table[0] if table else [])]
        for key in header:
            _check_key(key, f"--variants {path.name}: column")
        if len(set(header)) != len(header):
            raise ParamError(f"--variants {path.name}: a column is named twice in the header {','.join(header)}")
        for n, cells in enumerate(table[1:], start=2):
            if not any(c.strip() for c in cells):
                continue  # a blank line
            if len(cells) != len(header):
                raise ParamError(f"--variants {path.name}: line {n} has {len(cells)} cell{'s' * (len(cells) != 1)} for {len(header)} "
                                 f"columns: allowed one value in every column")
            empty = [k for k, c in zip(header, cells) if not c.strip()]
            if empty:
                raise ParamError(f"--variants {path.name}: line {n} leaves {', '.join(empty)} empty: allowed one "
                                 f"value in every column")
            rows.append({k: _value(k, c.strip()) for k, c in zip(header, cells)})
    else:
        data = read_toml_text(text, f"--variants = {str(path)!r}")
        tables = data.get("variant")
        if not isinstance(tables, list) or set(data) - {"variant"}:
            raise ParamError(f"--variants = {str(path)!r}: allowed a list of [[variant]] tables and nothing else")
        for table in tables:
            flat = _flatten(table)
            for key in flat:
                _check_key(key, f"--variants {path.name}: key")
            rows.append(flat)
    if not rows:
        raise ParamError(f"--variants = {str(path)!r} holds no variant")
    return rows


_OWN_FIELD = re.compile(r"is out of range|is not allowed: one of|is not an? (number|integer|boolean|string|integer pair)"
                        r"|is not finite|is not of the form|is not one number or two")


def _shown(value: Any) -> str:
    """A grid value for a message: huge integers by their digit count, long text cut at 40."""
    if isinstance(value, int) and not isinstance(value, bool):
        return short_repr(value) if abs(value) >= 10**15 else str(value)
    text = str(value)
    return text if len(text) <= 40 else f"{text[:40]}…"


def _check_value(base: LeatherParams, key: str, value: Any, where: str) -> None:
    """Raise if ``value`` is one that ``key``'s own field refuses (its type, range or choices);
    a value refused only together with other values (an aspect, a border with a mesh kind) is
    left to its variants, which record it."""
    try:
        base.replace({key: value})
    except ParamError as exc:
        if str(exc).startswith(f"{key} = ") and _OWN_FIELD.search(str(exc)):
            raise ParamError(f"{where}: {exc}") from None


@dataclass(frozen=True)
class SweepVariant:
    """One variant: its swept values, and its parameters (or why it has none)."""

    values: dict[str, Any]
    """The values this variant sets (swept keys, file columns, ``seed``)."""
    params: LeatherParams | None
    error: str = ""
    """The one-line error when the values make no valid parameters (a combination)."""

    @property
    def id(self) -> str:
        if self.params is not None:
            return variant_id(self.params)
        return "invalid-" + hashlib.sha256(json.dumps(self.values, sort_keys=True, default=str).encode()).hexdigest()[:8]


def variant_id(params: LeatherParams) -> str:
    """A short stable id of the fully resolved parameters: 12 hex digits of the SHA-256 of their TOML."""
    return hashlib.sha256(params.to_toml().encode()).hexdigest()[:12]


def expand(base: LeatherParams, grid: Sequence[tuple[str, Sequence[Any]]] = (),
           rows: Sequence[Mapping[str, Any]] | None = None, seeds: Sequence[int] | None = None,
           *, max_variants: int = MAX_VARIANTS, rows_folder: str | Path | None = None) -> list[SweepVariant]:
    """Every combination of the file's ``rows`` (or one empty row), the ``grid`` and the
    ``seeds``, in that order of nesting (the last seed varies fastest). Refuses (one line) an
    empty sweep or one of more than ``max_variants`` before building any of it. A relative
    ``grain.field`` is made absolute: in a row, against ``rows_folder`` (the variants file's
    folder), in the grid against the current one."""
    rows = list(rows) if rows else [{}]
    if rows_folder is not None:
        rows = [{**r, "grain.field": str(field_path(r["grain.field"], rows_folder))}
                if isinstance(r.get("grain.field"), str) and r["grain.field"] else r for r in rows]
    sizes = [len(v) for _, v in grid]
    count = len(rows) * (len(seeds) if seeds else 1)
    for n in sizes:
        count *= n
    if count == 0:
        raise ParamError("the sweep is empty: give --grid key=v1,v2, a --variants file or --seeds")
    if count > max_variants:
        raise ParamError(f"the sweep has {count} variants, more than --max-variants = {max_variants}: "
                         "allowed a smaller grid, or raise --max-variants")
    for key, values in grid:  # a value its own field refuses is bad input, not a failed variant
        for value in values:
            _check_value(base, key, value, f"--grid {key}={_shown(value)}")
    for n, row in enumerate(rows, start=1):
        for key, value in row.items():
            _check_value(base, key, value, f"--variants row {n}")
    out = []
    keys = [k for k, _ in grid]
    for row in rows:
        for combo in itertools.product(*[v for _, v in grid]):
            for seed in (seeds or [None]):
                values = {**row, **dict(zip(keys, combo))}
                if seed is not None:
                    values["seed"] = seed
                try:
                    params = with_absolute_field(base.replace(values))
                    out.append(SweepVariant(values=values, params=params))
                except ParamError as exc:
                    out.append(SweepVariant(values=values, params=None, error=str(exc)))
    return out


def is_whole_set(folder: Path, params: LeatherParams, render: str | None = None, spp: int | None = None) -> bool:
    """``folder`` holds every file ``generate`` makes for ``params`` (and the ``render``, made at
    ``spp`` samples when given, as its record says), made by exactly these parameters (and, with a
    ``grain.field`` image, from the image as it is now: its digest is in the record)."""
    from .generate import output_files
    from .growth_cache import field_digest

    try:
        if (folder / "params.toml").read_text(encoding="utf-8") != params.to_toml():
            return False
    except (OSError, UnicodeDecodeError):
        return False
    names = list(output_files(params)) + ([f"render_{render}.png"] if render else [])
    record = _read_record(folder)
    if render and spp is not None and record.get("renders", {}).get(render) != spp:
        return False
    if field_digest(params) not in (None, record.get("field")):  # the image changed under its name
        return False
    return all((folder / n).is_file() for n in names)


def run_variant(params_toml: str, folder: str, render: str | None = None, spp: int = 32) -> dict[str, Any]:
    """One variant, as a Dask task: ``generate`` into ``folder`` (and the render), or nothing if
    it is already a whole set. Returns ``{status, steps, seconds, files, error}``; never raises
    for a failure of the variant itself (its one line is in ``error``)."""
    from .generate import check_memory, generate_outputs

    t0 = time.perf_counter()
    out = Path(folder)
    try:
        params = LeatherParams.from_dict(read_toml_text(params_toml, "variant"))
        record = _read_record(out)
        if is_whole_set(out, params, render, spp):
            return {"status": "skipped", "steps": record.get("steps", ""), "seconds": record.get("seconds", ""),
                    "files": _files(out), "error": ""}
        steps, renders = record.get("steps", ""), record.get("renders", {})
        if not is_whole_set(out, params):
            renders = {}
            check_memory(params)
            growth, _ = generate_outputs(params, out, progress=False)
            steps = int(growth.steps)
        if render:
            _render(out, render, spp)
            renders[render] = spp
        seconds = round(time.perf_counter() - t0, 3)
        from . import io

        from .growth_cache import field_digest

        kept = {"steps": steps, "seconds": seconds, "renders": renders}
        digest = field_digest(params)
        if digest is not None:
            kept["field"] = digest
        io.write_text(out / RECORD, json.dumps(kept))
        return {"status": "done", "steps": steps, "seconds": seconds, "files": _files(out), "error": ""}
    except (ParamError, OSError, MemoryError, RuntimeError, ValueError) as exc:
        line = (str(exc).strip().splitlines() or [type(exc).__name__])[-1 if isinstance(exc, RuntimeError) else 0]
        return {"status": "failed", "steps": "", "seconds": round(time.perf_counter() - t0, 3), "files": "",
                "error": line if isinstance(exc, ParamError) else f"{type(exc).__name__}: {line}"}


def _read_record(folder: Path) -> dict[str, Any]:
    try:
        return json.loads((folder / RECORD).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}


def _take_folder(rec: dict[str, Any], folder: Path, status: str) -> None:
    """Fill ``rec`` from a variant folder that is already its whole set: ``status``, and the steps,
    time and files its record and contents say."""
    record = _read_record(folder)
    rec.update(status=status, steps=record.get("steps", ""), seconds=record.get("seconds", ""), files=_files(folder))


def _files(folder: Path) -> str:
    return " ".join(sorted(p.name for p in folder.iterdir() if p.is_file() and p.name != RECORD))


def _render(folder: Path, camera: str, spp: int) -> None:
    from . import io
    from .outdir import folder_lock
    from .render import render, tonemap

    image = render(folder, camera=camera, spp=spp, size=RENDERS[camera])
    with folder_lock(folder, optional=True):
        io.write_png(folder / f"render_{camera}.png", tonemap(image))


class _WarmUp(WorkerPlugin):
    """Dask worker plugin: Warp quietly initialised and the kernels loaded once per worker, the
    package's CPU threads set to this worker's share of the cores."""

    name = "leather-warp-warm-up"

    def __init__(self, threads: int):
        self.threads = threads

    def setup(self, worker=None):
        from .bands import THREADS_ENV

        os.environ[THREADS_ENV] = str(self.threads)
        from .cli import init_warp

        init_warp()
        import warp as wp

        from .kernels import fields, mass_spring, splat, texture

        for module in (mass_spring, splat, fields, texture):
            wp.load_module(module, device="cpu")


def _progress(total: int, bar: bool):
    if bar:
        from tqdm import tqdm

        return tqdm(total=total, unit="variant", desc="sweep", file=sys.stderr, dynamic_ncols=True)
    return None


def contact_sheet(records: Sequence[Mapping[str, Any]], out_dir: Path, keys: Sequence[str], path: Path,
                  *, thumb: int = 192, flat: bool = False) -> Path:
    """A labelled grid of the variants' renders (or previews), each fitted into its cell with its
    aspect kept: rows follow the first swept key, columns the combinations of the others (the
    second key slowest); with ``flat`` (variants from a file: no grid to follow), the variants in
    order, ⌈√n⌉ to a row, each labelled with its values. A failed variant is a red cell with its
    error."""
    from PIL import Image, ImageDraw, ImageFont

    def label(rec, ks):
        return ", ".join(f"{k}={rec[k]}" for k in ks) or "variant"

    if flat:
        per_row = max(1, math.ceil(math.sqrt(len(records))))
        place = {r["id"]: (n // per_row, n % per_row) for n, r in enumerate(records)}
        row_key, rows, cols = None, list(range(-(-len(records) // per_row))), [""] * min(per_row, len(records))
    else:
        row_key = keys[0] if keys else None
        col_keys = list(keys[1:])
        rows = list(dict.fromkeys(str(r.get(row_key, "")) for r in records)) if row_key else [""]
        cols = list(dict.fromkeys(label(r, col_keys) for r in records))
        place = {r["id"]: (rows.index(str(r.get(row_key, ""))) if row_key else 0, cols.index(label(r, col_keys)))
                 for r in records}
    font = ImageFont.load_default(size=13)
    left, top, pad = 150 if row_key else 8, 40, 6
    w = left + len(cols) * (thumb + pad) + pad
    row_h = thumb + pad + (52 if flat else 18)  # a flat sheet labels every cell above it
    h = top + len(rows) * row_h + pad
    sheet = Image.new("RGB", (w, h), (32, 30, 29))
    draw = ImageDraw.Draw(sheet)
    for j, c in enumerate(cols):
        draw.text((left + j * (thumb + pad), 8), c[:28], fill=(230, 225, 220), font=font)
        if len(c) > 28:
            draw.text((left + j * (thumb + pad), 22), c[28:56], fill=(230, 225, 220), font=font)
    for i, r in enumerate(rows):
        if row_key:
            draw.text((8, top + i * row_h + thumb // 2), f"{row_key}={r}"[:22],
                      fill=(230, 225, 220), font=font)
    for rec in records:
        i, j = place[rec["id"]]
        x, y = left + j * (thumb + pad), top + i * row_h
        folder = out_dir / rec["id"]
        image = next(iter(sorted(folder.glob("render_*.png"))), folder / "preview.png")  # glob gives whole paths
        if flat:
            for n, line in enumerate(textwrap.wrap(label(rec, keys), 28)[:2]):
                draw.text((x, y - 32 + 15 * n), line, fill=(230, 225, 220), font=font)
        if rec["status"] != "failed" and image.is_file():
            with Image.open(image) as im:
                im = im.convert("RGB")
                f = thumb / max(im.size)  # the whole picture, its aspect kept
                im = im.resize((max(1, round(im.width * f)), max(1, round(im.height * f))), Image.LANCZOS)
                sheet.paste(im, (x + (thumb - im.width) // 2, y + (thumb - im.height) // 2))
            draw.text((x, y + thumb + 2), rec["id"], fill=(165, 157, 149), font=font)
        else:
            draw.rectangle((x, y, x + thumb - 1, y + thumb - 1), fill=(70, 40, 38))
            for n, line in enumerate(textwrap.wrap(rec.get("error") or rec["status"], 24)[:10]):
                draw.text((x + 6, y + 6 + n * 16), line, fill=(255, 150, 140), font=font)
            draw.text((x, y + thumb + 2), "failed", fill=(255, 123, 107), font=font)
    from . import io

    io.write_png(path, np.asarray(sheet), encoding="srgb")
    return path


def _index(records: Sequence[Mapping[str, Any]], keys: Sequence[str], path: Path) -> Path:
    from . import io

    buf = _io.StringIO()
    columns = ["id", *[k for k in keys if k != "seed"], "seed", "status", "steps", "wall_s", "files", "error"]
    writer = csv.DictWriter(buf, fieldnames=columns, extrasaction="ignore", lineterminator="\n")
    writer.writeheader()
    for rec in records:
        writer.writerow({**rec, "wall_s": rec.get("seconds", "")})
    io.write_text(path, buf.getvalue())
    return path


def sweep(
    *,
    grid: Sequence[str] | Sequence[tuple[str, Sequence[Any]]] = (),
    seeds: str | Sequence[int] | None = None,
    variants: str | Path | None = None,
    preset: str | None = "default",
    config: str | Path | None = None,
    overrides: Mapping[str, Any] | None = None,
    out: str | Path = "sweep",
    workers: int | None = None,
    scheduler: str | None = None,
    render: str | None = None,
    spp: int = 32,
    max_variants: int = MAX_VARIANTS,
    progress: bool | None = None,
    log=None,
) -> list[dict[str, Any]]:
    """Run a sweep (see the module's text) and return the index as a list of records.

    Args:
        grid: ``["crista.alpha=1.3,2", …]`` or ``[("crista.alpha", [1.3, 2]), …]``.
        seeds: ``"0-3"``, ``"0,5"`` or a list of seeds.
        variants: A TOML or CSV file of variants (:func:`read_variants`).
        preset, config, overrides: The base, as ``generate`` resolves it.
        out: The sweep's folder: ``OUT/<id>/``, ``OUT/index.csv``, ``OUT/contact_sheet.png``.
        workers: Worker processes of the embedded ``LocalCluster`` (default: the cores, at most 4).
        scheduler: Address of a running Dask scheduler (``tcp://host:8786``) instead.
        render: ``"closeup"`` or ``"overview"``: one render per variant.
        spp: Samples per pixel of the renders.
        max_variants: Refuse larger sweeps before anything runs.
        progress: A bar on a terminal, lines every few seconds otherwise (default: a bar on a
            terminal, silent otherwise); ``False``: silent.
        log: Where the lines go (default: stderr).

    Returns:
        One dict per variant: ``id``, the swept values, ``seed``, ``status`` (``done``,
        ``skipped``, ``failed``), ``steps``, ``seconds``, ``files``, ``error``.
    """
    log = log or sys.stderr
    if render is not None and render not in RENDERS:
        raise ParamError(f"--render = {render!r} is not allowed: one of {', '.join(RENDERS)}")
    if workers is not None and not 1 <= workers <= 64:
        raise ParamError(f"--workers = {workers!r} is out of range: allowed 1 <= workers <= 64")
    if not isinstance(max_variants, int) or max_variants < 1:
        raise ParamError(f"--max-variants = {max_variants!r} is out of range: allowed an integer >= 1")
    parsed = parse_grid(grid) if grid and isinstance(next(iter(grid)), str) else [(k, list(v)) for k, v in grid]
    seed_list = parse_seeds(seeds) if isinstance(seeds, str) or seeds is None else list(seeds)
    rows = read_variants(variants) if variants is not None else None
    base = resolve(preset=preset, config=config, overrides=overrides)  # a bad base is named before an empty sweep
    if not parsed and rows is None and not seed_list:
        raise ParamError("the sweep is empty: give --grid key=v1,v2, a --variants file or --seeds")
    if seed_list and ("seed" in (k for k, _ in parsed) or any("seed" in r for r in rows or [])):
        raise ParamError("seed is given twice, by --seeds and by --grid/--variants: allowed one of them")
    todo = expand(base, parsed, rows, seed_list, max_variants=max_variants,
                  rows_folder=None if variants is None else Path(variants).absolute().parent)
    keys = list(dict.fromkeys([*(k for r in rows or [] for k in r), *(k for k, _ in parsed)]))
    if seed_list:
        keys.append("seed")
    if scheduler:
        _check_scheduler(scheduler)  # before anything is made
    out_dir = Path(out)
    made = [d for d in (out_dir, *out_dir.parents) if not d.exists()]  # the folders this run creates
    out_dir.mkdir(parents=True, exist_ok=True)
    try:
        return _sweep_into(out_dir, todo, keys, rows, parsed, render=render, spp=spp, workers=workers,
                           scheduler=scheduler, progress=progress, log=log)
    except ParamError:  # refused before anything was made (an unreachable scheduler): no empty folder left
        for d in made:
            try:
                d.rmdir()
            except OSError:  # not empty after all, or already gone
                break
        raise


def _sweep_into(out_dir: Path, todo, keys, rows, parsed, *, render, spp, workers, scheduler, progress, log
                ) -> list[dict[str, Any]]:
    """:func:`sweep` once its variants are planned and ``out_dir`` exists."""
    records, runnable = _plan(todo, keys, out_dir, render, spp)
    show = progress if progress is not None else sys.stderr.isatty()
    if not runnable:
        if show is not False:
            print(f"sweep: all {_count(len(records))} are already in {out_dir}", file=log, flush=True)
    else:
        try:
            _run_on_dask(runnable, records, out_dir, render=render, spp=spp, workers=workers, scheduler=scheduler,
                         show=show, log=log)
        except (KeyboardInterrupt, ClusterLost) as stop:  # say in the index what is done, then stop
            params_of = {v.id: v.params for v in runnable}
            for rec in records.values():
                if rec["status"] != "pending":
                    continue
                if is_whole_set(out_dir / rec["id"], params_of[rec["id"]], render, spp):  # finished, not yet collected
                    _take_folder(rec, out_dir / rec["id"], "done")
                else:
                    rec["status"] = "interrupted"
            done = sum(rec["status"] in ("done", "skipped") for rec in records.values())
            _index(list(records.values()), keys, out_dir / "index.csv")
            # said even with progress off: it is the run's result, as the last line of a finished one is
            how = "interrupted" if isinstance(stop, KeyboardInterrupt) else "stopped, the scheduler went away"
            print(f"sweep: {how}; {out_dir / 'index.csv'} lists {done} of {_count(len(records))} done; "
                  "the same command again makes the rest", file=log, flush=True)
            raise
    result = list(records.values())
    _index(result, keys, out_dir / "index.csv")
    contact_sheet(result, out_dir, keys, out_dir / "contact_sheet.png", flat=rows is not None and not parsed)
    return result


def _plan(todo: Sequence[SweepVariant], keys: Sequence[str], out_dir: Path, render: str | None, spp: int
          ) -> tuple[dict[str, dict[str, Any]], list[SweepVariant]]:
    """``(records by id in sweep order, variants to run)``: invalid variants are recorded as
    failed, those whose folder is already their whole set as skipped; two variants that resolve to
    the same parameters are one record and one run."""
    records: dict[str, dict[str, Any]] = {}
    runnable = []
    for v in todo:
        if v.id in records:
            continue
        records[v.id] = rec = {"id": v.id, **{k: v.values.get(k, "") for k in keys},
                               "seed": v.params.seed if v.params else v.values.get("seed", ""),
                               "status": "pending", "steps": "", "seconds": "", "files": "", "error": v.error}
        if v.params is None:
            rec["status"] = "failed"
        elif is_whole_set(out_dir / v.id, v.params, render, spp):  # made by an earlier run: nothing to do
            _take_folder(rec, out_dir / v.id, "skipped")
        else:
            runnable.append(v)
    return records, runnable


def _check_scheduler(scheduler: str) -> None:
    """One line (:class:`ParamError`) unless ``scheduler`` is a scheduler address, ``tcp://HOST:PORT``
    or ``tls://HOST:PORT``."""
    if not re.fullmatch(r"(tcp|tls)://[^\s:/]+:\d{1,5}", scheduler):
        raise ParamError(f"--scheduler = {scheduler!r} is not a scheduler address: allowed tcp://HOST:PORT, "
                         "e.g. tcp://scheduler:8786")


PROBE_SECONDS = 5.0
"""How long the scheduler probe waits for the connection and for the scheduler's first bytes [s]."""


def _probe_scheduler(scheduler: str) -> None:
    """A one-line :class:`ParamError` unless a ``tcp://`` address answers as a Dask scheduler does:
    it accepts the connection and speaks first (its handshake), within :data:`PROBE_SECONDS`. So a
    refused port says so at once (Dask's client retries for its whole timeout), and a port of
    another service (the dashboard's HTTP port, a proxy) is named as such instead of a hang or an
    error from deep inside Dask. ``tls://`` is left to Dask."""
    import socket

    if not scheduler.startswith("tcp://"):
        return
    host, _, port = scheduler.removeprefix("tcp://").rpartition(":")
    try:
        with socket.create_connection((host.strip("[]"), int(port)), timeout=PROBE_SECONDS) as probe:
            probe.settimeout(PROBE_SECONDS)
            first = probe.recv(8)
    except socket.timeout:
        raise ParamError(f"--scheduler = {scheduler!r} is not a Dask scheduler: it accepted the connection but sent "
                         f"nothing in {PROBE_SECONDS:g} s (a Dask scheduler speaks first; the dashboard's HTTP port, "
                         "8787 by default, does not): allowed the scheduler's own port, 8786 by default") from None
    except OSError as exc:
        raise ParamError(f"--scheduler = {scheduler!r} cannot be reached: {exc.strerror or exc}") from None
    if not first or first.startswith(b"HTTP") or first[:1] == b"<":
        what = "an HTTP server" if first else "a service that closed the connection"
        raise ParamError(f"--scheduler = {scheduler!r} is not a Dask scheduler: {what} answers there: allowed the "
                         "scheduler's own port, 8786 by default")


class ClusterLost(RuntimeError):
    """The scheduler of ``--scheduler`` went away during a sweep (one line; the index says what
    was done)."""


def _workers_of(client) -> int:
    """Workers the scheduler knows of, 0 where it no longer answers."""
    try:
        return len(client.scheduler_info().get("workers", {}))
    except Exception:  # noqa: BLE001 - the scheduler is gone: none
        return 0


def _start_client(workers: int | None, scheduler: str | None):
    """``(client, cluster or None, package threads per worker)``: a running cluster's, or a new
    LocalCluster of ``workers`` processes (default: the cores, up to 4)."""
    import logging

    from distributed import Client, LocalCluster

    if scheduler:  # an address sweep() has checked
        _probe_scheduler(scheduler)
        # a scheduler that goes away makes the client log a traceback for each reconnect it tries;
        # the sweep says so itself in one line (ClusterLost) and writes its index
        logging.getLogger("distributed.client").setLevel(logging.CRITICAL)
        try:
            return Client(scheduler, timeout="20s"), None, 1
        except (OSError, TimeoutError) as exc:
            raise ParamError(f"--scheduler = {scheduler!r} cannot be reached: {str(exc).splitlines()[0]}") from None
        except Exception as exc:  # noqa: BLE001 - e.g. tls:// without a security configuration
            first = str(exc).splitlines()[0] if str(exc) else ""
            raise ParamError(f"--scheduler = {scheduler!r} cannot be used: {type(exc).__name__}: {first}") from None
    cores = available_cores()
    n = workers or max(1, min(4, cores))
    # the workers start with SIGINT ignored (an ignored signal stays ignored in a child): a Ctrl-C,
    # which the terminal sends to every process of the group, stops this process, which then
    # closes the cluster, instead of each worker dying with a traceback
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN) if _main_thread() else None
    try:
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, silence_logs=logging.ERROR,
                               dashboard_address=":0")
    finally:
        if previous is not None:
            signal.signal(signal.SIGINT, previous)
    return Client(cluster), cluster, max(1, cores // n)


class _Report:
    """Progress over variants: a tqdm bar on a terminal, else a line every 5 s (done, failed,
    running, ETA)."""

    def __init__(self, total: int, show, log):
        self.total, self.show, self.log = total, show, log
        self.done = self.failed = 0
        self.started = self.last = time.monotonic()
        self.bar = _progress(total, bool(show) and sys.stderr.isatty())

    def update(self, status: str, running: int) -> None:
        self.done += 1
        self.failed += status == "failed"
        if self.bar is not None:
            self.bar.update(1)
            self.bar.set_postfix(failed=self.failed, running=running, refresh=False)
        elif self.show and (time.monotonic() - self.last >= 5.0 or self.done == self.total):
            self.last = time.monotonic()
            eta = (time.monotonic() - self.started) / self.done * (self.total - self.done)
            print(f"sweep: {self.done}/{self.total} done, {self.failed} failed, {running} running, "
                  f"ETA {eta:.0f} s", file=self.log, flush=True)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def _run_on_dask(runnable: Sequence[SweepVariant], records: dict[str, dict[str, Any]], out_dir: Path, *,
                 render: str | None, spp: int, workers: int | None, scheduler: str | None, show, log) -> None:
    """Run ``runnable`` as Dask tasks, updating ``records`` as each finishes; the cluster is
    closed on the way out, Ctrl-C included."""
    from distributed import as_completed

    client = cluster = report = None
    try:
        client, cluster, threads = _start_client(workers, scheduler)
        client.register_plugin(_WarmUp(threads), name=_WarmUp.name)
        link = getattr(client, "dashboard_link", None) if (scheduler or _has_bokeh()) else None
        if show is not False:
            where = (f"scheduler {scheduler}" if scheduler
                     else f"a LocalCluster of {len(client.scheduler_info()['workers'])} workers")
            print(f"sweep: {_count(len(records))} ({len(runnable)} to run) on {where}"
                  + (f"; dashboard {link}" if link else ""), file=log, flush=True)
        futures = {client.submit(run_variant, v.params.to_toml(), str((out_dir / v.id).resolve()), render, spp,
                                 key=f"leather-warp-{v.id}", pure=False): v.id for v in runnable}
        report = _Report(len(futures), show, log)
        for fut in as_completed(futures):
            try:
                result = fut.result()
            except Exception as exc:  # the worker died (memory), or the cluster went away
                if scheduler and client.status != "running":
                    raise ClusterLost(f"--scheduler = {scheduler!r} went away during the sweep") from None
                first = str(exc).splitlines()[0] if str(exc) else ""
                result = {"status": "failed", "error": f"{type(exc).__name__}: {first}"}
            records[futures[fut]].update(result)
            report.update(result["status"], min(len(futures) - report.done - 1, _workers_of(client)))
        if scheduler and client.status != "running" and any(r["status"] == "pending" for r in records.values()):
            raise ClusterLost(f"--scheduler = {scheduler!r} went away during the sweep")
    finally:
        if report is not None:
            report.close()
        if cluster is not None:  # our own LocalCluster
            _close_quietly(client, cluster)
        elif client is not None:  # a running cluster's: its workers are left as they are
            try:
                client.close()
            except Exception:  # noqa: BLE001 - already gone: nothing to close
                pass


def _silence_distributed() -> None:
    import logging

    logging.getLogger("distributed").setLevel(logging.CRITICAL)


def _close_quietly(client, cluster) -> None:
    """Close our LocalCluster with its workers and scheduler logging nothing below CRITICAL.
    Closing races with the workers' heartbeats, and a worker whose scheduler went first logs an
    ERROR with a traceback (seen after a Ctrl-C on a busy machine); the sweep has already put every
    variant's own failure in its index. The scheduler runs in this process: its logger's level is
    put back afterwards."""
    import logging

    logger = logging.getLogger("distributed")
    level = logger.level
    logger.setLevel(logging.CRITICAL)
    try:
        try:
            if client is not None and client.status == "running":
                client.run(_silence_distributed)  # the workers, before the client goes
        except Exception:  # noqa: BLE001 - the cluster is going away anyway: nothing to report
            pass
        finally:
            try:
                if client is not None:
                    client.close()
            except Exception:  # noqa: BLE001
                pass
    finally:
        try:
            cluster.close()  # even after a second Ctrl-C
        finally:
            logger.setLevel(level)


def _count(n: int) -> str:
    return f"{n} variant" if n == 1 else f"{n} variants"


def _main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


def _has_bokeh() -> bool:
    try:
        import bokeh  # noqa: F401
    except ImportError:
        return False
    return True
