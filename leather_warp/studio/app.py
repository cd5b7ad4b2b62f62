"""The studio's HTTP side: a FastAPI app over one :class:`~leather_warp.studio.engine.Engine`.

Routes (all JSON but the page, its assets and the images):

* ``GET /``, ``GET /static/…``: the page, its script and style (all served from the package).
* ``GET /api/fields``: every parameter's declaration (:func:`leather_warp.params.describe_fields`),
  the presets with their descriptions, the preview sizes, and the newest form that became a
  preview (``current``: a reloaded page starts from it).
* ``GET /api/preset/{name}``: the preset's values, dotted names.
* ``POST /api/preview`` ``{preset, values, preview_size}``: queue a preview; 422 with
  ``{"errors": {field: message}}`` for a bad value.
* ``GET /api/status``: the running job and the newest variant.
* ``GET /api/variant/{id}/{file}``: a map of a variant (``preview.png``, ``height.png`` …),
  ``render.png`` (the newest pass), ``stats`` (JSON), ``params.toml``.
* ``POST /api/pin/{id}``, ``POST /api/cancel``.
* ``POST /api/export`` ``{preset, values, name, replace}``: write the whole output set into ``--root/name``
  (a folder that holds files only with ``replace: true``).
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path
from typing import Any

from ..params import describe_fields, load_preset, preset_descriptions
from .engine import PREVIEW_FILES, PREVIEW_SIZES, Engine, Request, form_values

__all__ = ["create_app"]


def create_app(engine: Engine, *, start=None, start_name: str | None = None):
    """The ASGI app of the studio, serving ``engine``; ``start`` (parameters, named ``start_name``)
    is the form's first state instead of the default preset."""
    from fastapi import FastAPI
    from fastapi.staticfiles import StaticFiles

    static = Path(str(resources.files("leather_warp.studio") / "static"))
    app = FastAPI(title="leather-warp studio", docs_url=None, redoc_url=None, openapi_url=None)
    app.mount("/static", StaticFiles(directory=static), name="static")

    from fastapi.exceptions import RequestValidationError
    from fastapi.responses import JSONResponse

    @app.exception_handler(BadRequest)
    def bad_request(request, exc: BadRequest):
        return JSONResponse({"errors": exc.errors}, status_code=422)

    from fastapi.exception_handlers import request_validation_exception_handler

    @app.exception_handler(RequestValidationError)
    async def unreadable(request, exc: RequestValidationError):  # a body that is not JSON: the studio's shape
        first = exc.errors()[0] if exc.errors() else {}
        if tuple(first.get("loc", ()))[:1] != ("body",):  # a path parameter (/api/pin/x): FastAPI's answer
            return await request_validation_exception_handler(request, exc)
        return JSONResponse({"errors": {"": f"the request body cannot be read: {first.get('msg', 'not JSON')}: "
                                            "allowed a JSON object"}}, status_code=422)
    _page_routes(app, engine, static, start, start_name)
    _job_routes(app, engine)
    _variant_routes(app, engine)
    return app


class BadRequest(Exception):
    """A request body the studio cannot take: answered 422 with ``{"errors": {key: message}}``."""

    def __init__(self, errors: dict[str, str]):
        super().__init__(errors)
        self.errors = errors


def _request_of(body: Any, keys: tuple[str, ...] = ("preset", "values", "preview_size")) -> Request:
    """The :class:`Request` of a JSON body; :class:`BadRequest` for a body that is not an object,
    a key that is not one of ``keys``, or a value of the wrong type."""
    if not isinstance(body, dict):
        raise BadRequest({"": f"the body is {type(body).__name__}: allowed a JSON object with {', '.join(keys)}"})
    errors = {k: f"{k} is not a field of this request: allowed {', '.join(keys)}" for k in body if k not in keys}
    values = body.get("values", {})
    values = {} if values is None else values
    if not isinstance(values, dict):
        errors["values"] = f"values = {values!r} is not an object: allowed an object of dotted names"
    size = body.get("preview_size", 512)
    if not isinstance(size, int) or isinstance(size, bool):
        errors["preview_size"] = (f"preview size = {size!r} is not allowed: one of "
                                  f"{', '.join(map(str, PREVIEW_SIZES))}")
    preset = body.get("preset", "default")
    if not isinstance(preset, str):
        errors["preset"] = f"preset = {preset!r} is not a name: allowed {', '.join(preset_descriptions())}"
    for key in ("name", "replace"):
        if key in keys and key in body:
            value, kind = body[key], (str if key == "name" else bool)
            if not isinstance(value, kind):
                errors[key] = f"{key} = {value!r} is not {'text' if kind is str else 'true or false'}"
    if errors:
        raise BadRequest(errors)
    return Request(preset=preset, values=values, preview_size=size)


def _page_routes(app, engine: Engine, static: Path, start=None, start_name: str | None = None) -> None:
    """The page and what its form is built from."""
    from fastapi import HTTPException
    from fastapi.responses import HTMLResponse

    @app.get("/", response_class=HTMLResponse)
    def index():
        return HTMLResponse((static / "index.html").read_text(encoding="utf-8"))

    @app.get("/api/fields")
    def fields():
        rows = []
        for f in describe_fields():
            row = {k: getattr(f, k) for k in ("name", "section", "kind", "default", "lo", "hi", "lo_open",
                                               "hi_open", "choices", "unit", "help", "allowed")}
            rows.append(row)
        return {"fields": rows, "presets": preset_descriptions(), "preview_sizes": list(PREVIEW_SIZES),
                "root": str(engine.root), "render": engine.do_render,
                "start": None if start is None else {"name": str(start_name), "values": form_values(start)},
                "current": None if engine.last_form is None else {
                    "preset": engine.last_form.preset, "values": engine.last_form.values,
                    "preview_size": engine.last_form.preview_size}}

    @app.get("/api/preset/{name}")
    def preset(name: str):
        if name not in preset_descriptions():
            raise HTTPException(404, f"preset {name!r} is not known")
        return form_values(load_preset(name))


def _job_routes(app, engine: Engine) -> None:
    """Previews, exports, cancelling, pinning, the status."""
    from fastapi import Body, HTTPException
    from fastapi.responses import JSONResponse

    @app.post("/api/preview")
    def preview(body: Any = Body(...)):
        job, errors = engine.submit(_request_of(body))
        if errors:
            return JSONResponse({"errors": errors}, status_code=422)
        return {"job": job}

    @app.post("/api/export")
    def export(body: Any = Body(...)):
        request = _request_of(body, ("preset", "values", "preview_size", "name", "replace"))
        job, errors = engine.export(request, body.get("name", ""), replace=body.get("replace", False))
        if errors:
            return JSONResponse({"errors": errors}, status_code=422)
        return {"job": job}

    @app.post("/api/cancel")
    def cancel():
        engine.cancel()
        return {"ok": True}

    @app.post("/api/pin/{variant_id}")
    def pin(variant_id: int):
        if not engine.pin(variant_id):
            raise HTTPException(409, f"variant {variant_id} is a draft or gone: pin it once it has settled")
        return {"pinned": variant_id}

    @app.get("/api/status")
    def status():
        return engine.status()


def _variant_routes(app, engine: Engine) -> None:
    """A variant's maps, render, statistics and parameters."""
    from fastapi import HTTPException
    from fastapi.responses import FileResponse, JSONResponse, PlainTextResponse, Response

    @app.get("/api/variant/{variant_id}/{name}")
    def variant_file(variant_id: int, name: str):
        v = engine.variant(variant_id)
        if v is None:
            raise HTTPException(404, f"variant {variant_id} is gone")
        headers = {"Cache-Control": "no-store"}
        if name == "stats":
            return JSONResponse({**v.stats, "seconds": v.seconds, "render_spp": v.render_spp}, headers=headers)
        if name == "params.toml":
            return PlainTextResponse(v.params.to_toml(), headers=headers)
        if name == "render.png":
            if v.render is None:
                raise HTTPException(404, "not rendered yet" if engine.do_render else
                                    "the studio runs with --no-render: nothing is rendered")
            return Response(v.render, media_type="image/png", headers=headers)
        if name not in PREVIEW_FILES:
            raise HTTPException(404, f"{name} is not a map of the studio")
        return FileResponse(v.folder / name, media_type="image/png", headers={"Cache-Control": "max-age=3600"})
