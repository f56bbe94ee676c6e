"""A headless Chromium from the system's packages, driven by Playwright (screenshots, tests).

Never downloads a browser: it uses ``chromium`` on the PATH (Debian's ``apt-get install
chromium``) or ``HSMC_CHROMIUM``, and says so when there is none.
"""

from __future__ import annotations

import os
import shutil
import time
from contextlib import contextmanager

#: Flags of a quiet, sandbox-free headless run (CI containers run as root, no GPU).
ARGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
)


def find_chromium() -> str | None:
    """Path of the Chromium executable: ``$HSMC_CHROMIUM``, else ``chromium`` or
    ``chromium-browser`` on the PATH; None when there is none."""
    env = os.environ.get("HSMC_CHROMIUM")
    if env:
        return env if os.path.exists(env) else None
    for name in ("chromium", "chromium-browser"):
        path = shutil.which(name)
        if path:
            return path
    return None


@contextmanager
def chromium():
    """Yield a Playwright ``Browser`` on the system's Chromium.

    Raises
    ------
    RuntimeError
        When Chromium or the ``playwright`` package is missing (with how to install it).
    """
    path = find_chromium()
    if path is None:
        raise RuntimeError(
            "no Chromium found: install it with `apt-get install -y chromium` (Debian) or set "
            "HSMC_CHROMIUM to its executable"
        )
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        raise RuntimeError("the playwright package is missing: pip install playwright") from None
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=path, args=list(ARGS))
        try:
            yield browser
        finally:
            browser.close()


def first_view(page, url: str, timeout_ms: int) -> tuple[float, float]:
    """Open the tuning page at ``url`` in the Playwright ``page``: seconds from the request
    to its first run shown, and to that run's checks shown (what docs/app.md and
    ``benchmarks/bench_startup.py --page`` quote)."""
    start = time.perf_counter()
    page.goto(url, timeout=timeout_ms, wait_until="commit")
    page.wait_for_selector(".status [data-run]", timeout=timeout_ms)
    first = time.perf_counter() - start
    page.locator(".checks [data-run]").wait_for(timeout=timeout_ms)
    return first, time.perf_counter() - start
