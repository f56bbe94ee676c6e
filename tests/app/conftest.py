"""Fixtures of the tuning page's tests: ``hsmc app`` in a subprocess on a free loopback port,
and the system's headless Chromium driven by Playwright (skipped, saying why, without it).

The server's output goes to a file (a pipe nobody reads would stall it once full), and a
failed browser test shows the end of it.
"""

import os
import socket
import subprocess
import sys
import time

import pytest

from hsmc.app.browser import find_chromium

#: The running server's output file (set by ``app_url``), for failed tests' reports.
_APP_LOG = []


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _listening(port: int) -> bool:
    with socket.socket() as s:
        s.settimeout(0.5)
        return s.connect_ex(("127.0.0.1", port)) == 0


@pytest.hookimpl(wrapper=True)
def pytest_runtest_makereport(item, call):
    report = yield
    if report.failed and _APP_LOG:
        text = _APP_LOG[0].read_text(errors="replace").splitlines()[-40:]
        report.sections.append(("hsmc app's output (last 40 lines)", "\n".join(text)))
    return report


@pytest.fixture(scope="session")
def app_url(tmp_path_factory):
    """``hsmc app --port N`` running; its URL. Stopped at the end of the session."""
    port = _free_port()
    log = tmp_path_factory.mktemp("app") / "app.log"
    out = log.open("w")
    proc = subprocess.Popen(
        [sys.executable, "-c", "from hsmc.cli import main; main()", "app", "--port", str(port)],
        stdout=out,
        stderr=subprocess.STDOUT,
        env=dict(os.environ),
    )
    _APP_LOG[:] = [log]
    deadline = time.monotonic() + 240  # compiles the closed loop first (slow on a busy CI)
    while not _listening(port):
        if proc.poll() is not None:
            pytest.fail(f"hsmc app exited {proc.returncode}: {log.read_text(errors='replace')}")
        if time.monotonic() > deadline:
            proc.kill()
            pytest.fail("hsmc app did not start listening within 240 s")
        time.sleep(0.2)
    yield f"http://127.0.0.1:{port}/"
    proc.terminate()
    try:
        proc.wait(10)
    except subprocess.TimeoutExpired:
        proc.kill()
    out.close()
    _APP_LOG.clear()


@pytest.fixture(scope="session")
def browser():
    """The system's Chromium under Playwright; the test is skipped, with the reason, if
    either is missing."""
    if find_chromium() is None:
        pytest.skip("no Chromium on this machine: `apt-get install -y chromium` (as .ci/run does)")
    pytest.importorskip("playwright", reason="playwright is not installed: pip install -e .[dev]")
    from hsmc.app.browser import chromium

    with chromium() as b:
        yield b


@pytest.fixture(scope="module")
def page(browser, app_url):
    """The tuning page loaded, its first run shown."""
    p = browser.new_page(viewport={"width": 1500, "height": 1250})
    p.set_default_timeout(60_000)
    p.goto(app_url, timeout=120_000)
    p.wait_for_selector(".status [data-run]")
    yield p
    p.close()
