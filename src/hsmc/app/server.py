"""Serving the tuning page: ``hsmc app`` (loopback only by default) and its screenshot."""

from __future__ import annotations

import time

LOOPBACK = "127.0.0.1"


def warm() -> float:
    """Compile the closed-loop kernel of the page's first design (so the first page shows
    at once); returns the seconds it took."""
    from . import fields, results

    start = time.perf_counter()
    results.evaluate(fields.build(fields.defaults()))
    return time.perf_counter() - start


def free_port(host: str = LOOPBACK) -> int:
    """A TCP port free on ``host`` now (the OS picks it)."""
    import socket

    with socket.socket() as s:
        s.bind((host, 0))
        return s.getsockname()[1]


def make_server(port: int = 0, host: str = LOOPBACK):
    """A Bokeh server (not started) of the page at ``http://HOST:PORT/``.

    Parameters
    ----------
    port : int
        TCP port (see :func:`free_port`).
    host : str
        Address to listen on; the loopback address by default.
    """
    import panel as pn

    from .page import page

    if not port:
        port = free_port(host)
    # the page's websocket accepts only pages served from this address
    origins = [f"{host}:{port}", f"localhost:{port}"]
    server = pn.serve(
        {"/": page},
        port=port,
        address=host,
        websocket_origin=origins,
        show=False,
        start=False,
        title="hsmc: tune a design",
        verbose=False,
    )
    return server


def screenshot(path, width: int = 1500, height: int = 1250, requests: bool = True) -> None:
    """Serve the page on a free loopback port, load it in headless Chromium, compute the
    ROA map and the quick benchmark (``requests``), and write a PNG screenshot of the whole
    page to ``path``."""
    import threading

    from .browser import chromium

    warm()
    server = make_server(free_port())
    ready = threading.Event()

    def run():
        server.io_loop.add_callback(ready.set)
        server.io_loop.start()

    server.start()
    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    ready.wait(30)
    url = f"http://{LOOPBACK}:{server.port}/"
    try:
        with chromium() as browser:
            page = browser.new_page(viewport={"width": width, "height": height})
            # the first view, then the cards that follow it (a busy machine: generous limits)
            page.goto(url, timeout=120_000, wait_until="commit")
            page.wait_for_selector(".status [data-run]", timeout=120_000)
            if requests:
                page.locator(".roa-button button").click()
                page.wait_for_selector(".roa-done", timeout=300_000)
                page.locator(".bench-button button").click()
                page.wait_for_selector(".bench-done", timeout=300_000)
            page.wait_for_timeout(500)
            page.screenshot(path=str(path), full_page=True)
    finally:
        server.io_loop.add_callback(server.stop)
        server.io_loop.add_callback(server.io_loop.stop)
        thread.join(10)
