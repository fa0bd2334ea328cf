"""The report pages in a real headless browser: Debian's chromium driven by playwright.  Every
image must load and no console error may appear.

Run it locally with a Chromium and playwright's Python package (no browser download):

    apt-get install chromium && python -m pip install playwright
    python -m pytest tests/test_report_browser.py   # MISSIONSIM_CHROMIUM=/path/to/chrome if elsewhere

Without them the test is skipped, except where ``MISSIONSIM_BROWSER_TEST=1`` (set by .ci/run),
where a missing browser is a failure.
"""

from __future__ import annotations

import functools
import http.server
import os
import shutil
import threading
from pathlib import Path

import pytest
from campaign_kit import TINY_SCENARIO, TWO_CASES, write_campaign

from missionsim.cli import main

REQUIRED = os.environ.get("MISSIONSIM_BROWSER_TEST") == "1"
CHROMIUM = os.environ.get("MISSIONSIM_CHROMIUM") or shutil.which("chromium") or "/usr/bin/chromium"
#: Chromium's flags for this closed network (as root, headless, no background connections).
FLAGS = ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync"]


def _browser():
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        return None, "playwright's Python package is not installed"
    if not Path(CHROMIUM).is_file():
        return None, f"no Chromium at {CHROMIUM} (set MISSIONSIM_CHROMIUM)"
    return sync_playwright, None


@pytest.fixture(scope="module")
def browser():
    sync_playwright, why = _browser()
    if sync_playwright is None:
        if REQUIRED:
            pytest.fail(f"MISSIONSIM_BROWSER_TEST=1 but {why}")
        pytest.skip(why)
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=FLAGS)
        yield b
        b.close()


def _serve(folder: Path):
    handler = functools.partial(_Quiet, directory=str(folder))
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    return server


class _Quiet(http.server.SimpleHTTPRequestHandler):
    def log_message(self, *args) -> None:  # keep pytest's output clean
        pass


def _check_page(browser, folder: Path) -> int:
    server = _serve(folder)
    try:
        page = browser.new_page()
        errors: list[str] = []
        page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
        page.on("pageerror", lambda e: errors.append(str(e)))
        page.goto(f"http://127.0.0.1:{server.server_port}/index.html")
        page.wait_for_load_state("networkidle")
        images = page.eval_on_selector_all(
            "img", "els => els.map(e => [e.getAttribute('src'), e.complete, e.naturalWidth])")
        page.close()
    finally:
        server.shutdown()
    assert images, "the page shows no figure"
    broken = [src for src, complete, width in images if not (complete and width > 0)]
    assert not broken, f"images that did not load: {broken}"
    assert not errors, f"console errors: {errors}"
    return len(images)


def test_the_mission_page_loads_in_a_browser(browser, tmp_path):
    scenario = tmp_path / "tiny.toml"
    scenario.write_text(TINY_SCENARIO)
    out = tmp_path / "mission"
    assert main(["run", str(scenario), "--out", str(out)]) == 0
    assert main(["report", str(out)]) == 0
    assert _check_page(browser, out) == 3  # the mission figure, the prognosis view, calibration


def test_the_campaign_page_loads_in_a_browser(browser, tmp_path):
    body = TWO_CASES + '[sweep]\n"vehicle.sensor_range" = [2, 3]\n[report]\nbaseline = "time"\n'
    path = write_campaign(tmp_path, body, replications=2, maps=2)
    out = tmp_path / "campaign"
    assert main(["campaign", str(path), "--out", str(out), "--workers", "1", "--quiet",
                 "--steps"]) == 0
    assert main(["report", str(out)]) == 0
    assert _check_page(browser, out) >= 10
