"""The studio's compute side: one worker thread that turns parameter changes into previews.

A change is a :class:`Request` (the preset and the values of the form). :meth:`Engine.submit`
checks it field by field with the package's own validation (the same one-line messages as the
command line, keyed by the field they name), queues it, and asks the job that is running to stop:
only the newest request is ever worked on. A job stops at its next check point (every
``growth.check_interval`` steps of the growth, between stages, between the render passes) by
raising :class:`Cancelled` inside the worker, so the server never waits on it.

What a preview job does, and what it reuses:

1. the initial mesh and its growth, cached by the fields that decide them (seed and ``mesh``;
   and ``growth``, ``grain``): a change of the crista, sulcus, colour or map fields skips the
   simulation, a change of the growth keeps the initial mesh; the crease network likewise (and
   ``crease.scale``);
2. the maps at the preview size (:func:`leather_warp.generate.generate` and
   :func:`~leather_warp.generate.write_outputs` into a folder of the variant's own), and the cell
   statistics; when the growth is simulated, first a *draft* (variant ``-job``, at half the
   preview's size) from the mesh as
   the damped phase leaves it (``growth.settle_after`` steps: the cells' sizes are set, the last
   local rearrangements are not), then the settled one (variant ``job``), which replaces it;
3. a Mitsuba close-up of the material on the instrument panel, first at few samples, then
   refined; each pass is published as soon as it is done.

Exports run the command line itself (``leather-warp generate --config … --out …``) in a child
process, so the folder is made exactly as the command shown to the user makes it, as one
consistent set (:mod:`leather_warp.outdir`), and cancelling it is an interrupt that leaves the
previous folder intact.
"""

from __future__ import annotations

import dataclasses
import io as _io
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections import OrderedDict
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..params import LeatherParams, ParamError, describe_fields, load_preset, preset_names, with_absolute_field

__all__ = ["Cancelled", "Request", "Variant", "Engine", "check_export_name", "validate", "PREVIEW_SIZES"]

PREVIEW_SIZES = (256, 512, 1024)
"""Preview map sizes the studio offers [pixels]."""

PREVIEW_FILES = ("preview.png", "height.png", "normal.png", "basecolor.png", "roughness.png", "ao.png")
"""Maps of a variant the studio serves."""


def texel_note(preview: LeatherParams, render_size: int) -> str:
    """A line for the close-up's caption where the ``render_size``-pixel close-up of maps made
    with ``preview`` shows each texel over more than a pixel (the grooves' edges then come out as
    steps, as ``leather-warp render`` warns): by how much, and which preview size (or, past the
    largest, which export size) renders it smooth; ``""`` where it does not.

    >>> texel_note(load_preset("default").replace({"maps.size": 512}), 360)
    'each texel of the 512² preview covers 1.5 pixels of this close-up, so the grooves show steps; the 1024² preview renders them smooth'
    >>> texel_note(load_preset("default").replace({"maps.size": 1024}), 360)
    ''
    """
    from ..render.scene import smooth_map_size, texel_magnification

    rows, cols = preview.map_shape
    magnified = texel_magnification("closeup", render_size, cols, preview.maps.tile_cm)
    if magnified <= 1.0:
        return ""
    need_rows, need = smooth_map_size((rows, cols), magnified)
    size = f"{cols}²" if rows == cols else f"{cols}×{rows}"
    if need in PREVIEW_SIZES:  # the studio's size is the map's width
        fix = f"the {need}² preview renders them smooth" if rows == cols else f"the {need}-wide preview renders them smooth"
    else:
        fix = f"an export at {need}{'' if rows == cols else f'x{need_rows}'} or more renders them smooth"
    return (f"each texel of the {size} preview covers {magnified:.1f} pixels of this close-up, so the grooves show "
            f"steps; {fix}")


class Cancelled(Exception):
    """A newer request (or the cancel button) stopped the job."""


@dataclass(frozen=True)
class Request:
    """What the form says: a preset and the values of its controls (dotted names)."""

    preset: str = "default"
    values: dict[str, Any] = field(default_factory=dict)
    preview_size: int = 512


_FIELD = re.compile(r"^([a-z_]+(?:\.[a-z_]+)?) ")


def _field_of(message: str, keys) -> str:
    """The dotted field a one-line :class:`ParamError` names first (``""`` if none of ``keys``)."""
    m = _FIELD.match(message)
    if m and m.group(1) in keys:
        return m.group(1)
    for key in keys:
        if key in message:
            return key
    return ""


PREVIEW_MAX_CELLS = 256 * 256
"""Largest domain the studio previews [cells]: its initial mesh and growth take a few seconds
(a 1024² domain takes minutes, and building its mesh cannot be interrupted); exports take any size."""


def check_preview_domain(params: LeatherParams) -> None:
    """A one-line :class:`ParamError` for a domain too large to preview interactively."""
    cu, cv = params.mesh.cells_uv
    if cu * cv > PREVIEW_MAX_CELLS:
        side = params.mesh.side if isinstance(params.mesh.side, int) else f"{cu}x{cv}"
        raise ParamError(f"mesh.side = {side} is too large to preview ({cu * cv} cells): the studio previews up to "
                         f"{PREVIEW_MAX_CELLS} cells (256x256); export makes any size")


def form_values(params: LeatherParams) -> dict[str, Any]:
    """Every field of ``params`` by its dotted name, as the form shows it (a pair as ``WxH``)."""
    d = params.to_dict()
    out: dict[str, Any] = {"seed": d.pop("seed")}
    for section, values in d.items():
        if not isinstance(values, dict):
            continue
        for k, v in values.items():
            out[f"{section}.{k}"] = "x".join(map(str, v)) if isinstance(v, list) else v
    return out


def validate(request: Request) -> tuple[LeatherParams | None, dict[str, str]]:
    """``(params, errors)``: the parameters the request makes, or ``None`` and one message per
    field (``""`` for one that belongs to no single field), each the command line's own line."""
    errors: dict[str, str] = {}
    if request.preset not in preset_names():
        return None, {"preset": f"preset = {request.preset!r} is not known: allowed {', '.join(preset_names())}"}
    if request.preview_size not in PREVIEW_SIZES:
        return None, {"preview_size": f"preview size = {request.preview_size!r} is not allowed: one of "
                                      f"{', '.join(map(str, PREVIEW_SIZES))}"}
    base = load_preset(request.preset)
    known = {f.name for f in describe_fields()}
    if set(request.values) <= known:
        try:  # the common case, all valid: one construction instead of one per field
            return with_absolute_field(base.replace(request.values)), {}
        except ParamError:
            pass
    for key, value in request.values.items():
        try:  # an unknown name too: the command line's line, with the names its section has
            base.replace({key: value})
        except ParamError as exc:
            errors[key] = str(exc)
    if errors:
        return None, errors
    try:  # a relative grain.field against the studio's folder, as a --set would be
        params = with_absolute_field(base.replace(request.values))
    except ParamError as exc:  # a combination: the aspect of a size, a border with a mesh kind
        return None, {_field_of(str(exc), request.values): str(exc)}
    return params, {}


_NAME_PART = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._-]{0,63}$")


def check_export_name(root: Path, name: str) -> Path:
    """The folder ``name`` under ``root``, or a one-line :class:`ParamError`: a relative path of
    plain names (letters, digits, ``._-``), no ``..``, no absolute path, and no symbolic link on
    the way (a link could lead out of ``root``)."""
    allowed = ("allowed a relative path under --root of up to 4 names, each of letters, digits and . _ - "
               "(starting with a letter or digit, at most 64 characters), e.g. tan/dash-a")
    if not isinstance(name, str) or not name or "\\" in name or "\0" in name:
        raise ParamError(f"export folder = {name!r} is not allowed: {allowed}")
    parts = name.split("/")  # as written: "./x" and "a//b" are refused, not normalised
    if len(parts) > 4 or not all(_NAME_PART.match(p) and p not in (".", "..") for p in parts):
        raise ParamError(f"export folder = {name!r} is not allowed: {allowed}")
    root = Path(root).resolve()
    here = root
    for part in parts:
        here = here / part
        if here.is_symlink():
            raise ParamError(f"export folder = {name!r} is not allowed: {part!r} is a symbolic link; {allowed}")
        if here.exists() and not here.is_dir():
            raise ParamError(f"export folder = {name!r} is not allowed: {part!r} is a file; {allowed}")
    if not here.resolve().is_relative_to(root):
        raise ParamError(f"export folder = {name!r} is not allowed: it leaves --root; {allowed}")
    return here


@dataclass
class Variant:
    """One published preview: the maps' folder, the statistics and the latest render pass."""

    id: int
    params: LeatherParams
    """The parameters at the export size (what ``params.toml`` of an export holds)."""
    folder: Path
    stats: dict[str, Any]
    seconds: dict[str, float]
    render: bytes | None = None
    render_spp: int = 0
    draft: bool = False
    """Made from the mesh as the damped phase left it (id ``-job``); the settled one follows."""
    render_note: str = ""
    """What the close-up shows of the maps' texels, where each covers more than a pixel
    (:func:`texel_note`); empty otherwise."""


@dataclass
class JobState:
    """What :meth:`Engine.status` reports of the job that runs (or ran last)."""

    id: int = 0
    kind: str = "idle"  # preview | export | idle
    state: str = "idle"  # running | done | failed | cancelled | idle
    stage: str = ""
    progress: float = 0.0
    message: str = ""
    started: float = 0.0
    ended: float = 0.0
    result: dict[str, Any] = field(default_factory=dict)


class _Recent(OrderedDict):
    """The last few results by key (least recently used dropped first)."""

    def __init__(self, size: int = 4):
        super().__init__()
        self.size = size

    def get(self, key, default=None):
        if key not in self:
            return default
        self.move_to_end(key)
        return self[key]

    def put(self, key, value):
        self[key] = value
        self.move_to_end(key)
        while len(self) > self.size:
            self.popitem(last=False)
        return value


def _half(size):
    """Half a map size (``N`` or ``(W, H)``)."""
    return tuple(max(1, n // 2) for n in size) if isinstance(size, tuple) else max(1, size // 2)


def _growth_key(p: LeatherParams) -> tuple:
    d = p.to_dict()
    return (p.seed, repr(d["mesh"]), repr(d["growth"]), repr(d["grain"]))


def _png(image: np.ndarray) -> bytes:
    from PIL import Image

    buf = _io.BytesIO()
    Image.fromarray(image).save(buf, format="PNG")
    return buf.getvalue()


def cell_statistics(initial, grown, params: LeatherParams, *, cells=None) -> dict[str, Any]:
    """The cell statistics the studio plots: corners per crista, the distribution of grown areas
    ``A/A0`` (per triangle) and Moran's I of those areas over neighbouring triangles (``cells``:
    the polygonal cells where they are already built)."""
    from ..cells import polygon_cells
    from ..mesh import triangle_areas
    from ..metrics import morans_i, triangle_adjacency

    ratio = (triangle_areas(grown.points, grown.triangles, grown.period)
             / triangle_areas(initial.points, initial.triangles, initial.period))
    if params.crista.cells.value == "polygons":
        if cells is None:
            cells = polygon_cells(initial, grown, merge=params.crista.merge, sulcus_width=params.sulcus.width)
        corners = cells.corner_counts
    else:
        corners = np.full(grown.triangle_count, 3)
    counts = np.bincount(np.asarray(corners, np.int64), minlength=9)
    edges = np.linspace(0.0, max(params.growth.area_cap * 1.1, float(ratio.max())), 31)
    hist, _ = np.histogram(ratio, bins=edges)
    return {
        "corners": {str(k): int(counts[k]) for k in range(3, len(counts)) if counts[k] or k <= 8},
        "area_ratio": {"edges": [round(float(e), 4) for e in edges], "counts": hist.tolist(),
                       "mean": float(ratio.mean()), "p5": float(np.percentile(ratio, 5)),
                       "p95": float(np.percentile(ratio, 95))},
        "morans_i": morans_i(ratio, triangle_adjacency(grown.triangles)),
        "cells": int(len(corners)),
    }


class Engine:
    """The studio's worker: previews of the newest request, exports, cancellation.

    Args:
        root: The folder exports go into (``--root``).
        device: Warp device of the previews (default: Warp's current device).
        render_size: Side of the close-up render [pixels].
        render_passes: Samples per pixel of the render passes, few first.
        keep: How many variants stay available (besides the pinned ones).
    """

    def __init__(self, root: str | Path, *, device: str | None = None, render_size: int = 360,
                 render_passes: tuple[int, ...] = (4, 64), keep: int = 6, render: bool = True):
        self.root = Path(root).resolve()  # made by the first export
        self.device = device
        self.render_size = render_size
        self.render_passes = render_passes
        self.do_render = render
        self.keep = keep
        self._work = Path(tempfile.mkdtemp(prefix="leather-warp-studio-"))
        self._lock = threading.Lock()
        self._wake = threading.Condition(self._lock)
        self._pending: list[tuple[str, Any, int]] = []  # previews: only the newest stays queued
        self._cancel = threading.Event()
        self._job = JobState()
        self._next_id = 0
        self._variants: OrderedDict[int, Variant] = OrderedDict()
        self._pinned: set[int] = set()
        self._growth_cache = _Recent()  # (initial mesh, growth) by the fields that decide them
        self._crease_cache = _Recent()
        self._mesh_cache = _Recent()  # initial meshes by seed and mesh section
        self._export_proc: subprocess.Popen | None = None
        self._last_export: dict[str, Any] | None = None
        self._shown: tuple | None = None  # what the newest preview request shows
        self._export_dest: Path | None = None  # the folder the running export writes
        self._last_preview = 0
        self.last_form: Request | None = None
        """The newest form that became a preview (a page loaded later starts from it)."""
        self._stop = False
        self.simulations = 0
        """Growths simulated so far (the others came from the cache)."""
        self._thread = threading.Thread(target=self._loop, name="leather-warp-studio", daemon=True)
        self._thread.start()

    # -- the server's side ------------------------------------------------------------------
    def submit(self, request: Request) -> tuple[int, dict[str, str]]:
        """Queue a preview of ``request`` (replacing any queued one, stopping the running one).
        Returns ``(job id, {})``, or ``(0, errors)`` without queuing anything."""
        params, errors = validate(request)
        if errors:
            return 0, errors
        try:
            check_preview_domain(params)
        except ParamError as exc:
            return 0, {"mesh.side": str(exc)}
        # a reloaded page takes the form up from here: every field, so a form that sent some of
        # them (the API) reloads whole, and a change the preview does not show (maps.size) stays
        form = Request(preset=request.preset, values=form_values(params), preview_size=request.preview_size)
        # maps.size is the export's size: a change of it alone changes nothing the preview shows
        shown = (params.replace({"maps.size": request.preview_size}).to_toml(), request.preview_size)
        with self._lock:
            self.last_form = form
            if shown == self._shown and self._last_preview:
                return self._last_preview, {}
        job = self._queue("preview", (params, request.preview_size))
        with self._lock:
            self._shown, self._last_preview = shown, job
        return job, {}

    def export(self, request: Request, name: str, *, replace: bool = False) -> tuple[int, dict[str, str]]:
        """Queue an export of ``request`` into ``--root/name`` (see :func:`check_export_name`); a
        folder that already holds files is refused unless ``replace`` (then the new set takes its
        place as one, as ``generate`` does)."""
        params, errors = validate(request)
        if errors:
            return 0, errors
        try:
            dest = check_export_name(self.root, name)
        except ParamError as exc:
            return 0, {"export": str(exc)}
        with self._lock:  # a second click on Export: the first is still writing that folder
            busy = any(k == "export" and payload[1] == dest for k, payload, _ in self._pending) or (
                self._job.kind == "export" and self._job.state == "running" and self._export_dest == dest)
        if busy:
            return 0, {"export": f"export folder = {name!r} is being written by the export already running: "
                                 "wait for it, or cancel it"}
        if not replace and dest.is_dir() and any(dest.iterdir()):
            return 0, {"export": f"export folder = {name!r} already holds files: allowed a new name, or tick "
                                 "'replace' to write the new set in their place"}
        return self._queue("export", (params, dest, name)), {}

    def cancel(self) -> None:
        """Stop the running job and drop the queued one."""
        with self._lock:
            self._pending = []
            self._cancel.set()
            self._shown = None  # the next change regenerates, whatever it is
            proc = self._export_proc
        if proc is not None and proc.poll() is None:
            proc.send_signal(signal.SIGINT)

    def pin(self, variant_id: int) -> bool:
        """Keep ``variant_id`` available until unpinned (for A/B). False if it is gone."""
        with self._lock:
            if variant_id not in self._variants or self._variants[variant_id].draft:
                return False  # a draft is replaced in a moment: pin the settled variant
            self._pinned = {variant_id}
            return True

    def status(self) -> dict[str, Any]:
        """The job (id, kind, state, stage, progress 0–1, message, elapsed s, result) and the
        newest variant's id and render pass."""
        with self._lock:
            job = dataclasses.asdict(self._job)
            started, ended = job.pop("started"), job.pop("ended")  # clock readings: only their difference means anything
            job["elapsed"] = ((ended or time.monotonic()) - started) if started else 0.0  # fixed once the job ends
            latest = next(reversed(self._variants.values()), None)
            job["variant"] = None if latest is None else {
                "id": latest.id, "render_spp": latest.render_spp, "seconds": latest.seconds, "draft": latest.draft,
                "render_note": latest.render_note}
            job["pinned"] = sorted(self._pinned)
            job["last_export"] = self._last_export
            return job

    def variant(self, variant_id: int) -> Variant | None:
        with self._lock:
            return self._variants.get(variant_id)

    def close(self) -> None:
        """Stop the worker and remove the variants' folders."""
        with self._lock:
            self._stop = True
            self._pending = []
            self._cancel.set()
            self._wake.notify_all()
        self.cancel()
        self._thread.join(timeout=30)
        shutil.rmtree(self._work, ignore_errors=True)

    # -- the worker -------------------------------------------------------------------------
    def _queue(self, kind: str, payload) -> int:
        with self._lock:
            self._next_id += 1
            if kind == "preview":
                self._pending = [item for item in self._pending if item[0] != "preview"]
            self._pending.append((kind, payload, self._next_id))
            # a newer change stops a preview; an export runs to its end unless cancelled
            if self._job.state == "running" and self._job.kind == "preview":
                self._cancel.set()
            self._wake.notify_all()
            return self._next_id

    def _set(self, **changes) -> None:
        with self._lock:
            for k, v in changes.items():
                setattr(self._job, k, v)
            if changes.get("state") in ("done", "failed", "cancelled") and not self._job.ended:
                self._job.ended = time.monotonic()

    def check(self) -> None:
        """Raise :class:`Cancelled` if a newer request or the cancel button asked to stop."""
        if self._cancel.is_set():
            raise Cancelled()

    def _loop(self) -> None:
        import warp as wp

        wp.init()
        while True:
            with self._lock:
                while not self._pending and not self._stop:
                    self._wake.wait()
                if self._stop:
                    return
                kind, payload, job_id = self._pending.pop(0)
                self._cancel.clear()
                self._job = JobState(id=job_id, kind=kind, state="running", started=time.monotonic())
            try:
                if kind == "preview":
                    self._preview(job_id, *payload)
                else:
                    self._export(*payload)
                self._set(state="done", stage="", progress=1.0)
            except Cancelled:
                self._set(state="cancelled", stage="", message="stopped by a newer change or the cancel button")
            except ParamError as exc:
                self._set(state="failed", message=str(exc))
            except Exception as exc:  # never crash the server: the job fails with its one line
                self._set(state="failed", message=f"{type(exc).__name__}: {exc}".splitlines()[0])
            if kind == "preview" and self._job.state != "done":  # its draft is not the newest leather
                with self._lock:
                    gone = self._variants.pop(-job_id, None)
                    if self._last_preview == job_id:  # the same form again tries again
                        self._shown = None
                if gone is not None:
                    shutil.rmtree(gone.folder, ignore_errors=True)
            if kind == "export":
                with self._lock:
                    self._last_export = {"id": job_id, "state": self._job.state, "message": self._job.message,
                                         "result": self._job.result}

    def _grow(self, params: LeatherParams, on_draft=None):
        """``(initial, growth)`` of ``params``: from the session's cache, else from the disk cache
        of grown meshes (an earlier session's or a ``generate``'s), else simulated here."""
        import warp as wp

        from ..generate import check_growth
        from ..growth_cache import cached_growth

        key = _growth_key(params)
        cached = self._growth_cache.get(key)
        if cached is None:
            cached = self._growth_cache.put(key, cached_growth(params, mesh="fine", device=wp.get_device(self.device),
                                                               compute=lambda: self._simulate(params, key, on_draft)))
        check_growth(params, *cached)  # folded cells: the job fails with generate's one line
        return cached

    def _simulate(self, params: LeatherParams, key: tuple, on_draft=None):
        """Grow ``params``' mesh with the stage and progress shown and a draft after the damped
        phase; :meth:`check` stops it between steps."""
        from ..generate import initial_mesh
        from ..grain import growth_axis
        from ..growth import GrowthSolver

        self._set(stage="initial mesh", progress=0.0)
        self.simulations += 1
        mesh_key = key[:2]  # a growth change keeps the initial mesh (the Lloyd relaxation is ~0.2 s)
        initial = self._mesh_cache.get(mesh_key) or self._mesh_cache.put(mesh_key, initial_mesh(params))
        self.check()
        limit = params.growth.max_steps
        with GrowthSolver(initial, params.growth, growth_axis=growth_axis(initial, params.grain),
                          device=self.device) as solver:
            while not solver.converged and solver.remaining > 0:
                before = solver.phase
                solver.step()
                self.check()
                if on_draft is not None and before == "dynamics" and solver.phase == "fire" and not solver.converged:
                    on_draft(initial, solver.result())  # a first look while FIRE settles it
                    self.check()
                # the residual falls by orders of magnitude: show its log progress to the tolerance
                tol = params.growth.tolerance
                frac = 0.0 if solver.residual <= 0 else min(1.0, max(0.0, np.log(1e-1 / max(solver.residual, tol))
                                                                     / np.log(1e-1 / tol)))
                self._set(stage=f"growth: {solver.steps} steps, residual {solver.residual:.1e}",
                          progress=max(frac, solver.steps / limit))
            return initial, solver.result()

    def _creases(self, params: LeatherParams):
        from ..generate import crease_network

        if params.crease.depth <= 0.0:
            return None
        key = _growth_key(params) + (params.crease.scale,)
        cached = self._crease_cache.get(key)
        if cached is None:
            self._set(stage="crease network")
            cached = self._crease_cache.put(key, crease_network(params, device=self.device))
        return cached

    def _preview(self, job_id: int, params: LeatherParams, size: int) -> None:
        t0 = time.perf_counter()
        preview = params.replace({"maps.size": size})

        def draft(initial, grown):  # the maps of the mesh as the damped phase leaves it, at half size
            from ..mesh import triangle_areas

            points = grown.mesh.points
            if not np.isfinite(points).all() or (triangle_areas(points, initial.triangles, initial.period) <= 0).any():
                return  # cells already folded over: no draft that shows folds as leather (the job fails later)
            half = preview.replace({"maps.size": max(min(PREVIEW_SIZES), _half(preview.maps.size))})
            if half.maps.supersample == 0:  # a first look, replaced in a moment: not anti-aliased (0.2 s less)
                half = half.replace({"maps.supersample": 1})
            self._maps(-job_id, params, half, initial, grown, t0, draft=True)

        initial, grown = self._grow(preview, on_draft=draft)
        variant = self._maps(job_id, params, preview, initial, grown, t0)
        if not self.do_render:
            return
        t2 = time.perf_counter()
        for spp in self.render_passes:
            self.check()
            self._set(stage=f"close-up render, {spp} spp")
            image = self._render(variant.folder, params, spp)
            with self._lock:
                variant.render, variant.render_spp = image, spp
                variant.seconds[f"render_{spp}spp"] = time.perf_counter() - t2
            t2 = time.perf_counter()

    def _maps(self, variant_id: int, params: LeatherParams, preview: LeatherParams, initial, grown, t0: float,
              *, draft: bool = False) -> Variant:
        from ..generate import generate, write_outputs
        from ..params import format_pair

        t1 = time.perf_counter()
        creases = self._creases(preview)
        self.check()
        self._set(stage="maps of the draft" if draft else "maps")
        leather = generate(preview, growth=grown, creases=creases, initial=initial, device=self.device)
        self.check()
        folder = self._work / f"v{variant_id}"
        write_outputs(leather, folder, device=self.device)
        stats = cell_statistics(initial, grown.mesh, preview, cells=leather.cells)
        stats.update(steps=int(grown.steps), residual=float(grown.residual), converged=bool(grown.converged),
                     domain=format_pair(preview.mesh.side), map_shape=list(preview.map_shape), draft=draft)
        t2 = time.perf_counter()
        variant = Variant(id=variant_id, params=params, folder=folder, stats=stats,
                          seconds={"growth": t1 - t0, "maps": t2 - t1, "total": t2 - t0}, draft=draft,
                          render_note=texel_note(preview, self.render_size) if self.do_render else "")
        self._publish(variant)
        return variant

    def _render(self, folder: Path, params: LeatherParams, spp: int) -> bytes:
        from ..render import render, tonemap

        s = self.render_size
        linear = render(folder, camera="closeup", size=(s, s), spp=spp, tile_cm=params.maps.tile_cm,
                        variant="cuda" if str(self.device or "").startswith("cuda") else None)
        return _png(tonemap(linear))

    def _publish(self, variant: Variant) -> None:
        with self._lock:
            if not variant.draft:  # the settled variant replaces its draft (a draft is never pinned)
                gone = self._variants.pop(-variant.id, None)
                if gone is not None:
                    shutil.rmtree(gone.folder, ignore_errors=True)
            self._variants[variant.id] = variant
            old = [v for v in self._variants if v not in self._pinned][:-self.keep]
            for vid in old:
                gone = self._variants.pop(vid)
                shutil.rmtree(gone.folder, ignore_errors=True)

    def _export(self, params: LeatherParams, dest: Path, name: str) -> None:
        from ..generate import output_files

        self._export_dest = dest
        self._set(stage=f"export to {name}", progress=0.0)
        self.root.mkdir(parents=True, exist_ok=True)
        dest.parent.mkdir(parents=True, exist_ok=True)
        config = self._work / f"export-{os.getpid()}-{time.monotonic_ns()}.toml"
        config.write_text(params.to_toml(), encoding="utf-8")
        # -P: not the working directory first on sys.path, where a folder named leather_warp (the
        # parent of a clone, say) would shadow the installed package
        command = [sys.executable, "-P", "-m", "leather_warp", "generate", "--config", str(config), "--out", str(dest)]
        if self.device:
            command += ["--device", str(self.device)]
        env = dict(os.environ, PYTHONUNBUFFERED="1")
        with self._lock:
            self._export_proc = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                                 text=True, env=env)
            proc = self._export_proc
        try:
            lines = []
            for line in proc.stdout:
                lines.append(line.rstrip())
                self._set(stage=f"export to {name}: {line.strip()[:120]}")
            rc = proc.wait()
        finally:
            with self._lock:
                self._export_proc = None
            config.unlink(missing_ok=True)
        if self._cancel.is_set():
            raise Cancelled()
        if rc != 0:
            raise ParamError(next((ln for ln in reversed(lines) if ln.strip()), f"generate exited with {rc}"))
        shown = f"leather-warp generate --config {dest / 'params.toml'} --out {dest}"
        self._set(result={"folder": str(dest), "name": name, "command": shown, "params_toml": params.to_toml(),
                          "files": [f for f in output_files(params) if (dest / f).is_file()]})
