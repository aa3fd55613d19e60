"""End to end in a real headless Chromium: `pacing serve`, upload a GPX file, solve with the NLP.

The time the page shows must be the time of ``pacing solve FILE --method
nlp --json`` on the same file, to the precision the page shows (0.1 s).
The server is the real command (``python -m pacing serve --port 0``) in a
subprocess, stopped at the end of the test; the browser is Debian's
``chromium`` driven by Playwright (no browser download).  Skips, saying
why, where ``/usr/bin/chromium`` or Playwright is missing.

``PACING_WEB_SCREENSHOT=docs/img/web.png`` also saves the page there.
"""
from __future__ import annotations

import json
import math
import os
import queue
import subprocess
import sys
import threading
import time
import urllib.request
from pathlib import Path

import pytest

from pacing.cli import main

pytestmark = pytest.mark.browser

ROOT = Path(__file__).resolve().parents[1]
CHROMIUM = Path("/usr/bin/chromium")
#: As the machine's notes say: without the background-networking flags Chromium keeps
#: trying to reach Google's hosts, which this closed network refuses.
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
                 "--disable-quic", "--no-first-run", "--disable-component-update", "--disable-sync"]


def gpx_two_hills(n: int = 241, step_deg: float = 4.5e-4) -> str:
    """A 12 km GPX track going north-east (about 50 m a point) over two hills of 50 and 90 m."""
    pts = []
    for i in range(n):
        u = i / (n - 1)
        ele = 250.0 + 50.0 * math.sin(math.pi * min(2 * u, 1.0)) ** 2 + 90.0 * math.sin(math.pi * max(2 * u - 1, 0)) ** 2
        lat, lon = 46.0 + i * step_deg, 14.0 + i * step_deg * 0.3
        pts.append(f'<trkpt lat="{lat:.7f}" lon="{lon:.7f}"><ele>{ele:.2f}</ele></trkpt>')
    return ('<?xml version="1.0" encoding="UTF-8"?>\n'
            '<gpx version="1.1" creator="pacing tests" xmlns="http://www.topografix.com/GPX/1/1">'
            f'<trk><name>two hills</name><trkseg>{"".join(pts)}</trkseg></trk></gpx>\n')


@pytest.fixture
def server(tmp_path):
    """`pacing serve --port 0` in a subprocess: its base URL; stopped afterwards."""
    if not CHROMIUM.exists():
        pytest.skip(f"{CHROMIUM} is not installed (apt-get install chromium; .ci/run does it)")
    pytest.importorskip("playwright.sync_api", reason="the playwright Python package is not installed")
    pytest.importorskip("fastapi", reason="the web extra (pip install 'pacing[web]') is not installed")
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")])))
    log = (tmp_path / "server.log").open("w")
    proc = subprocess.Popen([sys.executable, "-m", "pacing", "serve", "--port", "0"], cwd=ROOT, env=env,
                            stdout=subprocess.PIPE, stderr=log, text=True)
    lines: queue.Queue = queue.Queue()
    threading.Thread(target=lambda: [lines.put(x) for x in proc.stdout], daemon=True).start()
    try:
        try:
            first = lines.get(timeout=60)
        except queue.Empty:
            pytest.fail(f"pacing serve printed nothing in 60 s; log: {(tmp_path / 'server.log').read_text()}")
        assert first.startswith("pacing: serving on http://127.0.0.1:"), first
        url = first.split()[3].rstrip("/")
        deadline = time.monotonic() + 60
        while True:  # listening at once; answering once the solver pool is warm
            assert proc.poll() is None, (tmp_path / "server.log").read_text()
            try:
                with urllib.request.urlopen(url + "/", timeout=5) as r:
                    if r.status == 200:
                        break
            except OSError:
                pass
            assert time.monotonic() < deadline, "the server did not answer within 60 s"
            time.sleep(0.2)
        yield url
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
        log.close()


def test_gpx_upload_solved_with_nlp_shows_the_cli_time(server, tmp_path, capsys):
    """The report's model and the realistic one with wind, each against ``pacing solve --json``."""
    from playwright.sync_api import sync_playwright

    gpx = tmp_path / "two-hills.gpx"
    gpx.write_text(gpx_two_hills(), encoding="utf-8")
    assert main(["solve", str(gpx), "--method", "nlp", "--json", "--quiet"]) == 0
    ref = json.loads(capsys.readouterr().out)
    assert main(["solve", str(gpx), "--method", "nlp", "--preset", "realistic", "--wind", "4@270", "--json",
                 "--quiet"]) == 0
    realistic = json.loads(capsys.readouterr().out)

    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=str(CHROMIUM), args=CHROMIUM_ARGS, headless=True)
        try:
            page = browser.new_page(viewport={"width": 1280, "height": 900})
            page.set_default_timeout(60_000)
            requests = []
            page.on("request", lambda r: requests.append(r.url))
            page.goto(server + "/")
            page.wait_for_selector("body[data-ready='1']")
            assert page.input_value("#cp_w") == "435"  # the ecmi2009 preset filled in

            # the browser refuses an impossible rider before anything is sent
            page.fill("#pmax_w", "400")
            page.click("#solve")
            assert page.eval_on_selector("#cp_w", "e => e.validity.valid") is False
            assert not any("/api/solve" in u for u in requests)
            page.select_option("#preset", "ecmi2009")  # back to the preset

            page.set_input_files("#course-file", str(gpx))
            assert page.is_checked("#source-upload")
            page.check("input[name='method'][value='nlp']")
            page.click("#solve")
            page.wait_for_selector("#results:not([hidden])")
            page.wait_for_selector("#plot .main-svg")

            shown = page.text_content("#summary-time-s")
            assert shown == f"{ref['total_time_s']:.1f}"
            assert page.text_content("#summary-time-hms") == ref["time_hms"]
            assert page.text_content("#summary-final-exertion") == f"{ref['final_exertion']:.3f}"
            assert "two-hills.gpx" in page.text_content("#result-title")
            rows = page.locator("#plan tbody tr").count()
            assert rows == math.ceil(ref["distance_m"] / 1000)
            assert page.get_attribute("#download-segments", "href").startswith("/api/results/")
            assert page.is_hidden("#error")
            # the head-unit files beside plan.csv, fetched as the browser would (FIT: bytes with its header)
            for link in ("workout-fit", "course-fit", "workout-zwo", "workout-erg", "workout-mrc"):
                assert page.get_attribute(f"#download-{link}", "href").startswith("/api/results/"), link
            head = page.evaluate("async () => { const r = await fetch(document.querySelector('#download-workout-fit')"
                                 ".href); return Array.from(new Uint8Array(await r.arrayBuffer()).slice(0, 12)); }")
            assert head[0] == 14 and bytes(head[8:12]) == b".FIT"
            assert page.is_hidden("#export-notes")  # a GPX course is on the map: no note

            # the realistic model with wind, set on the form: the time of --preset realistic --wind 4@270
            page.select_option("#model_preset", "realistic")
            assert page.input_value("#inertia") == "true" and page.input_value("#fatigue") == "wbal"
            page.fill("#wind_speed_ms", "4")
            page.fill("#wind_from_deg", "270")
            page.click("#solve")
            page.wait_for_function("document.querySelector('#result-title').textContent.includes('model realistic')")
            assert page.text_content("#summary-time-s") == f"{realistic['total_time_s']:.1f}"
            assert realistic["total_time_s"] != ref["total_time_s"]
            page.select_option("#model_preset", "report")
            assert page.input_value("#wind_speed_ms") == "0"

            # a malformed upload: a message on the page, no results thrown away silently
            bad = tmp_path / "broken.gpx"
            bad.write_text("<gpx><trk><trkseg><trkpt lat=", encoding="utf-8")
            page.set_input_files("#course-file", str(bad))
            page.click("#solve")
            page.wait_for_selector("#error:not([hidden])")
            assert "broken.gpx" in page.text_content("#error")
            assert page.is_hidden("#results"), "the previous plan is not left on show"

            # back to the good file for the picture
            page.set_input_files("#course-file", str(gpx))
            page.click("#solve")
            page.wait_for_selector("#error", state="hidden")
            page.wait_for_function("document.querySelector('#status').textContent.startsWith('Solved')")
            # one full-page shot only: a second one catches plotly re-laying out after the first
            page.screenshot(path=os.environ.get("PACING_WEB_SCREENSHOT") or str(tmp_path / "web.png"), full_page=True)

            # nothing was fetched from anywhere but this server
            assert requests and all(u.startswith(server) for u in requests), [u for u in requests if not u.startswith(server)]
        finally:
            browser.close()
