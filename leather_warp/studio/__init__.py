"""``leather-warp studio``: tune a leather in the browser and see it on the part.

A local web app (FastAPI, served by uvicorn; every asset comes from this package, nothing from a
CDN) whose controls are made from the parameter declarations themselves
(:func:`leather_warp.params.describe_fields`): ranges, units, help text and choices come from
:mod:`leather_warp.params`, so the form cannot drift from the command line. A change regenerates
the preview in a worker (:class:`~leather_warp.studio.engine.Engine`): the newest change wins,
the growth is reused when only the synthesis changed, and a Mitsuba close-up follows, few samples
first. Exports write the whole output set under ``--root`` with the command line itself.

    leather-warp studio [--port 8000] [--host 127.0.0.1] [--root DIR]
"""

from __future__ import annotations

import sys
from pathlib import Path

from .engine import Engine, Request, check_export_name, validate

__all__ = ["serve", "Engine", "Request", "check_export_name", "validate", "LOCAL_HOSTS"]

LOCAL_HOSTS = ("127.0.0.1", "localhost", "::1")
"""Hosts that only this machine can reach."""


def serve(*, host: str = "127.0.0.1", port: int = 8000, root: str | Path = "studio-exports",
          device: str | None = None, render: bool = True, start=None, start_name: str | None = None) -> None:
    """Start the studio and serve it until interrupted (Ctrl-C stops it cleanly); ``start`` (a
    :class:`~leather_warp.params.LeatherParams`, named ``start_name`` on the page) is the form's
    first state instead of the default preset."""
    import uvicorn

    from .app import create_app

    root = Path(root)
    engine = Engine(root, device=device, render=render)
    shown = f"[{host}]" if ":" in host else host
    if host not in LOCAL_HOSTS:
        bar = "!" * 78
        print(f"{bar}\nleather-warp studio: listening on {host}, NOT only on this machine: anyone who can reach "
              f"port {port}\nof this host can use the studio and write exports under {root.resolve()}\n{bar}",
              file=sys.stderr, flush=True)
    line = f"leather-warp studio: open http://{shown}:{port}/  (exports go to {root.resolve()}; Ctrl-C stops)"

    class _Server(uvicorn.Server):
        async def startup(self, sockets=None):
            await super().startup(sockets=sockets)
            if not self.should_exit:  # listening: the address printed can be opened at once
                print(line, flush=True)

    config = uvicorn.Config(create_app(engine, start=start, start_name=start_name), host=host, port=port,
                            log_level="warning")
    try:
        _Server(config).run()
    finally:
        engine.close()
