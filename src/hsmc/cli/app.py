"""``hsmc app``: the tuning page in the browser."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from ._app import app, console, fail, require_extra
from .setup import build_loops_ahead


@app.command("app")
def app_cmd(
    port: Annotated[int, typer.Option(help="TCP port (0: a free one)")] = 5006,
    host: Annotated[
        str, typer.Option(help="address to listen on (default: loopback, this machine only)")
    ] = "127.0.0.1",
    screenshot: Annotated[
        Path | None,
        typer.Option(help="write a PNG screenshot of the page (headless Chromium) and exit"),
    ] = None,
):
    """Serve the interactive tuning page at http://HOST:PORT/ (Ctrl-C stops it).

    Exit 2: bad input (a port out of range, an unwritable screenshot path, no Chromium for
    --screenshot)."""
    if not 0 <= port <= 65535:
        fail(f"--port must be 0..65535, got {port}")
    require_extra("app", "hsmc app")
    from ..app import server

    build_loops_ahead()
    if screenshot is not None:
        if screenshot.suffix.lower() != ".png":
            fail(f"--screenshot {str(screenshot)!r} must end in .png")
        if not screenshot.parent.is_dir():
            fail(f"--screenshot: folder {str(screenshot.parent)!r} does not exist")
        if screenshot.exists():
            fail(f"--screenshot {str(screenshot)!r} exists; hsmc does not overwrite it")
        try:
            server.screenshot(screenshot)
        except RuntimeError as e:
            fail(str(e))
        console.print(f"wrote {screenshot}", highlight=False)
        return
    console.print("compiling the closed loop...", highlight=False)
    seconds = server.warm()
    try:
        srv = server.make_server(port, host)
    except OSError as e:
        fail(f"cannot listen on {host}:{port}: {e}")
    srv.start()
    console.print(
        f"hsmc app: serving http://{host}:{srv.port}/ (compiled in {seconds:.1f} s; Ctrl-C stops)",
        highlight=False,
    )
    try:
        srv.io_loop.start()
    except KeyboardInterrupt:  # pragma: no cover
        srv.stop()
