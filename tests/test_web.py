"""The web app through FastAPI's test client: the page, solves, bad input, the 503 path.

The reference for every solve is the command line on the same file
(`pacing.cli.main`), which the page must agree with to the last digit: the
two share the solver code, so any difference is a bug in the page.
"""
from __future__ import annotations

import io
import json
import re
import socket
import threading
import time
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

pytest.importorskip("fastapi", reason="the web extra (pip install 'pacing[web]') is not installed")
pytest.importorskip("multipart", reason="python-multipart (the web extra) is not installed")
with warnings.catch_warnings():
    # starlette wants the httpx2 fork for its test client; httpx works the same here
    warnings.filterwarnings("ignore", message="Using `httpx` with `starlette.testclient` is deprecated")
    from fastapi.testclient import TestClient

from pacing.cli import main  # noqa: E402
from pacing.errors import SolveError  # noqa: E402
from pacing.web.app import create_app, display_name, safe_suffix  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
PROXY = ROOT / "tracks" / "ecmi2009-proxy.csv"


def gpx_hill(n: int = 121, step_deg: float = 4.5e-4) -> str:
    """A GPX 1.1 track about 50 m a point going north, over a 60 m hill and down again."""
    pts = []
    for i in range(n):
        lat = 46.0 + i * step_deg
        ele = 300.0 + 60.0 * np.sin(np.pi * i / (n - 1)) ** 2
        pts.append(f'<trkpt lat="{lat:.7f}" lon="14.0000000"><ele>{ele:.2f}</ele></trkpt>')
    return ('<?xml version="1.0" encoding="UTF-8"?>\n'
            '<gpx version="1.1" creator="pacing tests" xmlns="http://www.topografix.com/GPX/1/1">'
            f'<trk><name>hill</name><trkseg>{"".join(pts)}</trkseg></trk></gpx>\n')


def cli_json(capsys, *argv) -> dict:
    code = main(list(argv) + ["--json", "--quiet"])
    out = capsys.readouterr().out
    assert code == 0, out
    return json.loads(out)


@pytest.fixture(scope="module")
def client():
    with TestClient(create_app(workers=2, time_limit_s=60)) as c:
        yield c


# -- the page ------------------------------------------------------------------

def test_page_has_form_with_constraints_and_local_plotly(client):
    r = client.get("/")
    assert r.status_code == 200
    html = r.text
    # the HTML input constraints the browser checks
    # the bounds are the Rider dataclass's own (pacing.rider), derived, not written again
    assert re.search(r'<input type="number" id="mass_kg" name="mass_kg" min="10" max="300" step="any" required>', html)
    assert re.search(r'<input type="number" id="wind_speed_ms" name="wind_speed_ms" min="0" max="30" step="any"', html)
    assert re.search(r'<select id="model_preset" name="model_preset">', html)
    assert 'id="cp_w"' in html and 'id="pmax_w"' in html and 'id="awc_j"' in html
    assert 'accept=".csv,.gpx,.tcx,.fit,.gz"' in html
    assert "at most 20 MB" in html
    assert 'value="ecmi2009-proxy.csv"' in html
    for m in ("constant", "heuristic", "nlp"):
        assert f'name="method" value="{m}"' in html
    # nothing from the internet: every script and stylesheet is served here
    for src in re.findall(r'(?:src|href)="([^"]+)"', html):
        assert src.startswith("/"), src
    js = client.get("/static/app.js").text
    assert "http://" not in js and "https://" not in js
    plotly = client.get("/static/vendor/plotly.min.js")
    assert plotly.status_code == 200 and plotly.headers["content-type"].startswith("text/javascript")
    assert b"plotly.js" in plotly.content[:300] and len(plotly.content) > 1_000_000


# -- solves agree with the CLI -------------------------------------------------------

def test_bundled_course_nlp_equals_cli(client, capsys, tmp_path):
    r = client.post("/api/solve", data={"track": "ecmi2009-proxy.csv", "method": "nlp", "preset": "ecmi2009"})
    assert r.status_code == 200, r.text
    data = r.json()
    ref = cli_json(capsys, "solve", str(PROXY), "--method", "nlp", "--out", str(tmp_path))
    assert data["summary"]["total_time_s"] == ref["total_time_s"]
    assert data["summary"]["final_exertion"] == ref["final_exertion"]
    constant = cli_json(capsys, "solve", str(PROXY), "--method", "constant")
    assert data["baseline"]["total_time_s"] == constant["total_time_s"]
    assert data["gain_s"] == pytest.approx(constant["total_time_s"] - ref["total_time_s"], rel=1e-12)
    assert data["gain_s"] > 100  # the proxy gains about 3 %
    # the downloads are the CLI's --out files
    for name in ("segments.csv", "plan.csv"):
        got = client.get(data["downloads"][name])
        assert got.status_code == 200
        assert got.headers["content-disposition"] == f'attachment; filename="{name}"'
        assert got.text == (tmp_path / name).read_text(encoding="utf-8"), name
    summary = client.get(data["downloads"]["summary.json"]).json()
    assert summary["total_time_s"] == ref["total_time_s"] and summary["course"] == "ecmi2009-proxy.csv"
    # the plan (per climb, descent and flat by default) covers the course, as the CLI's
    plan = data["plan"]
    assert plan[0]["start_km"] == 0 and len(plan) == len(pd.read_csv(tmp_path / "plan.csv"))
    assert data["targets"]["kept_pct"] > 80 and len(data["gain_kept"]) >= 5
    assert sum(row["distance_m"] for row in plan) == pytest.approx(ref["distance_m"], rel=1e-9)
    prof = data["profile"]
    assert len(prof["power_w"]) == ref["segments"] == len(prof["distance_km"]) - 1


def test_head_unit_downloads_agree_with_the_cli(client, capsys, tmp_path):
    from pacing import get_preset, read_course

    from .test_export import check_course_fit, check_workout_fit, fit_frames

    r = client.post("/api/solve", data={"track": "ecmi2009-proxy.csv", "method": "nlp", "plan": "climb",
                                        "ftp_w": "400", "band_pct": "3"})
    assert r.status_code == 200, r.text
    data = r.json()
    assert data["plan_by"] == "climb" and data["export"]["ftp_w"] == 400
    assert len(data["export"]["notes"]) == 1 and "nominal origin" in data["export"]["notes"][0]
    cli_json(capsys, "solve", str(PROXY), "--method", "nlp", "--plan", "climb", "--out", str(tmp_path),
             "--export", "fit,zwo,erg,mrc", "--ftp", "400", "--power-band", "3")
    got = {}
    for name, media in (("workout.fit", "application/vnd.ant.fit"), ("course.fit", "application/vnd.ant.fit"),
                        ("workout.zwo", "application/xml"), ("workout.erg", "text/plain"),
                        ("workout.mrc", "text/plain"), ("plan.csv", "text/csv")):
        g = client.get(data["downloads"][name])
        assert g.status_code == 200 and g.headers["content-type"].startswith(media), name
        assert g.headers["content-disposition"] == f'attachment; filename="{name}"'
        got[name] = g.content
    # the text files are the CLI's to the byte; the FIT files differ only in their creation time
    for name in ("workout.zwo", "workout.erg", "workout.mrc", "plan.csv"):
        assert got[name] == (tmp_path / name).read_bytes(), name
    plan = pd.read_csv(io.BytesIO(got["plan.csv"]))
    check_workout_fit(got["workout.fit"], plan, band_pct=3.0)
    check_course_fit(got["course.fit"], plan, read_course(PROXY), (0.0, 0.0))
    for name in ("workout.fit", "course.fit"):
        ours = [(f.name, [(x.name, x.value) for x in f.fields if x.name not in ("timestamp", "time_created",
                                                                              "start_time")])
                for f in fit_frames(got[name])]
        cli = [(f.name, [(x.name, x.value) for x in f.fields if x.name not in ("timestamp", "time_created",
                                                                             "start_time")])
               for f in fit_frames((tmp_path / name).read_bytes())]
        assert ours == cli, name
    assert get_preset("ecmi2009").cp_w != 400  # the FTP given, not the rider's CP


def test_uploaded_gpx_course_fit_is_at_its_own_position(client):
    from .test_export import SEMICIRCLE_DEG, fit_frames

    r = client.post("/api/solve", data={"method": "constant"},
                    files={"course_file": ("My Hill.gpx", gpx_hill().encode(), "application/gpx+xml")})
    assert r.status_code == 200, r.text
    data = r.json()
    assert data["export"]["notes"] == [] and data["export"]["origin"] == [46.0, 14.0]
    frames = fit_frames(client.get(data["downloads"]["course.fit"]).content)
    (course,) = [f for f in frames if f.name == "course"]
    assert course.get_value("name") == "My Hill"  # the user's file name, not the server's copy
    first = next(f for f in frames if f.name == "record")
    assert first.get_value("position_lat") * SEMICIRCLE_DEG == pytest.approx(46.0, abs=1e-7)
    assert first.get_value("position_long") * SEMICIRCLE_DEG == pytest.approx(14.0, abs=1e-7)
    # an origin is only for a course without one
    r = client.post("/api/solve", data={"method": "constant", "origin_lat_deg": "1", "origin_lon_deg": "2"},
                    files={"course_file": ("My Hill.gpx", gpx_hill().encode(), "application/gpx+xml")})
    assert_clean_error(r, 422, "My Hill.gpx", "own position")


def test_uploaded_gpx_equals_cli_and_is_removed(client, capsys, tmp_path):
    path = tmp_path / "hill.gpx"
    path.write_text(gpx_hill(), encoding="utf-8")
    for method in ("constant", "heuristic", "nlp"):
        r = client.post("/api/solve", data={"method": method},
                        files={"course_file": ("My Hill.gpx", path.read_bytes(), "application/gpx+xml")})
        assert r.status_code == 200, r.text
        data = r.json()
        ref = cli_json(capsys, "solve", str(path), "--method", method)
        assert data["summary"]["total_time_s"] == ref["total_time_s"], method
        assert data["summary"]["course"] == "My Hill.gpx"
        assert data["course"]["cleaned"] is True
    assert data["gain_s"] > 0
    uploads = [p for p in Path(client.app.state.upload_dir).iterdir()]
    assert uploads == [], "uploads are removed once solved"


def test_the_page_shows_the_cleaning_line_and_its_warnings(client, capsys, tmp_path):
    """Two tracks 55 km apart: the page carries the CLI's cleaning line and the warning, by the file's own name."""
    from pacing import read_course
    from pacing.cleaning import report_line

    hill = gpx_hill()
    far = hill.replace('lat="46.', 'lat="46.5').replace("<name>hill</name>", "")  # the same hill 0.5 deg north
    body = far[far.index("<trk>"):far.index("</gpx>")]
    doc = hill.replace("</gpx>", body + "</gpx>")
    path = tmp_path / "two rides.gpx"
    path.write_text(doc, encoding="utf-8")
    r = client.post("/api/solve", data={"method": "constant"},
                    files={"course_file": ("Two Rides.gpx", doc.encode(), "application/gpx+xml")})
    assert r.status_code == 200, r.text
    course = r.json()["course"]
    report = read_course(path).meta["cleaning"]
    assert course["cleaning_line"] == f"Cleaning: {report_line(report)}."
    assert len(course["warnings"]) == 1 and "km apart" in course["warnings"][0]
    assert course["warnings"][0].startswith("Two Rides.gpx") and "/" not in course["warnings"][0]
    capsys.readouterr()


def test_rider_fields_change_the_solve(client, capsys, tmp_path):
    fields = {"mass_kg": "75", "cp_w": "250", "pmax_w": "900", "awc_j": "18000", "cda_m2": "0.32",
              "crr": "0.004", "rho_kg_m3": "1.2"}
    r = client.post("/api/solve", data={"track": "ecmi2009-proxy.csv", "method": "nlp", **fields})
    assert r.status_code == 200, r.text
    toml = tmp_path / "r.toml"
    toml.write_text("\n".join(f"{k} = {v}" for k, v in fields.items()) + "\n", encoding="utf-8")
    ref = cli_json(capsys, "solve", str(PROXY), "--method", "nlp", "--rider", str(toml))
    assert r.json()["summary"]["total_time_s"] == ref["total_time_s"]
    assert r.json()["rider"]["cp_w"] == 250


def test_every_preset_fits_the_page_bounds():
    """A preset the page offers must pass the page's own checks, or the browser blocks it."""
    from pacing.web.app import RIDER_FIELDS, rider_presets

    for name, rider in rider_presets().items():
        for f in RIDER_FIELDS:
            assert f.min <= getattr(rider, f.name) <= f.max, (name, f.name)


def test_bundled_tcx_course(client, capsys):
    tracks = client.app.state.tracks
    name = next((t for t in tracks if ".tcx" in t), None)
    if name is None:
        pytest.skip("no bundled TCX course in tracks/")
    r = client.post("/api/solve", data={"track": name, "method": "nlp"})
    assert r.status_code == 200, r.text
    assert r.json()["summary"]["total_time_s"] == cli_json(capsys, "solve", str(tracks[name]), "--method", "nlp")["total_time_s"]


# -- bad input: a 4xx and one line, never a traceback ------------------------------------

def assert_clean_error(r, status: int, *words: str) -> str:
    assert r.status_code == status, r.text
    message = r.json()["error"]
    assert "Traceback" not in message and "\n" not in message
    assert "/tmp" not in message and "upload-" not in message, "the server's own file names stay hidden"
    for w in words:
        assert w in message, (w, message)
    return message


@pytest.mark.parametrize("name, content, words", [
    ("broken.gpx", b"<gpx><trk><trkseg><trkpt lat=", ("broken.gpx", "GPX")),
    ("no-points.gpx", b'<?xml version="1.0"?><gpx version="1.1"></gpx>', ("no-points.gpx",)),
    ("garbage.fit", bytes(range(256)) * 4, ("garbage.fit",)),
    ("empty.csv", b"", ("empty.csv", "empty")),
    ("header.csv", b"a,b,c\n1,2,3\n", ("header.csv", "row 1")),
    ("nan.csv", b"x_m,y_m,z_m\n0,0,0\n10,0,nan\n", ("nan.csv", "row 3")),
    ("wall.csv", b"x_m,y_m,z_m\n0,0,0\n0,0,50\n", ("wall.csv", "vertical")),  # an infeasible course
    ("bomb.csv.gz", b"\x1f\x8b\x08\x00garbage", ("bomb.csv.gz", "gzip")),
])
def test_malformed_upload_is_422_naming_the_file(client, name, content, words):
    r = client.post("/api/solve", data={"method": "nlp"}, files={"course_file": (name, content)})
    assert_clean_error(r, 422, *words)


def test_oversized_upload_is_413_with_the_limit():
    with TestClient(create_app(workers=1, max_upload_bytes=4096)) as c:
        # over the limit but within the form's slack: caught while copying
        r = c.post("/api/solve", data={"method": "nlp"}, files={"course_file": ("big.gpx", b"x" * 5000)})
        assert_clean_error(r, 413, "big.gpx", "limit of 4096 bytes")
        # far over: refused from Content-Length before the body is read
        r = c.post("/api/solve", data={"method": "nlp"}, files={"course_file": ("huge.gpx", b"x" * 200_000)})
        assert_clean_error(r, 413, "the upload is 0.2 MB, more than the limit of 4096 bytes")
        assert list(Path(c.app.state.upload_dir).iterdir()) == []


def test_upload_without_content_length_is_413_at_the_limit():
    """A chunked upload (no Content-Length) is counted as it arrives, not stored whole first (issue 16, item 3)."""
    with TestClient(create_app(workers=1, max_upload_bytes=4096)) as c:
        boundary = "pacing-test-boundary"

        def body():  # a generator: httpx sends it chunked, without Content-Length
            yield (f"--{boundary}\r\nContent-Disposition: form-data; name=\"course_file\"; filename=\"big.csv\"\r\n"
                   "Content-Type: text/csv\r\n\r\n").encode()
            for _ in range(200):
                yield b"0,0,0\n" * 1000
            yield f"\r\n--{boundary}--\r\n".encode()

        r = c.post("/api/solve", content=body(), headers={"Content-Type": f"multipart/form-data; boundary={boundary}"})
        assert "content-length" not in {k.lower() for k in r.request.headers}
        assert_clean_error(r, 413, "more than the limit of 4096 bytes")
        assert list(Path(c.app.state.upload_dir).iterdir()) == []


def test_live_chunked_upload_stops_at_the_limit():
    """The same on a real server: the client cannot send much more than the limit before the 413."""
    import http.client

    import uvicorn

    app = create_app(workers=1, max_upload_bytes=1 << 20)
    config = uvicorn.Config(app, host="127.0.0.1", port=0, log_level="error", lifespan="on")
    server = uvicorn.Server(config)
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        port = sock.getsockname()[1]
        thread = threading.Thread(target=server.run, kwargs={"sockets": [sock]}, daemon=True)
        thread.start()
        t0 = time.monotonic()
        while not server.started and time.monotonic() - t0 < 30:
            time.sleep(0.05)
        assert server.started
        sent = 0
        total = 256 << 20  # 256 MB offered

        def body():
            nonlocal sent
            head = (b"--b\r\nContent-Disposition: form-data; name=\"course_file\"; filename=\"big.csv\"\r\n\r\n")
            sent += len(head)
            yield head
            chunk = b"0,0,0\n" * 10923  # 64 kB
            while sent < total:
                sent += len(chunk)
                yield chunk

        conn = http.client.HTTPConnection("127.0.0.1", port, timeout=30)
        try:
            try:
                conn.request("POST", "/api/solve", body=body(), encode_chunked=True,
                             headers={"Content-Type": "multipart/form-data; boundary=b"})
            except (BrokenPipeError, ConnectionResetError):
                pass  # the server answered and closed while we were still sending: what it should do
            response = conn.getresponse()
            status, text = response.status, response.read().decode()
        finally:
            conn.close()
            server.should_exit = True
            thread.join(30)
    assert status == 413 and "more than the limit of 1 MB" in text, (status, text)
    # the server stopped reading at 1 MB; what the client got out is that plus the sockets' buffers
    assert sent < 64 << 20, f"the client sent {sent / 2**20:.0f} MB before the 413"


def test_result_store_is_bounded_in_bytes():
    from pacing.web.app import ResultStore

    store = ResultStore(size=64, max_bytes=1000)
    tokens = [store.put({"segments.csv": "x" * 300}) for _ in range(10)]
    assert store.bytes <= 1000
    assert [store.get(t) is not None for t in tokens] == [False] * 7 + [True] * 3  # the oldest went first
    assert store.put({"segments.csv": "x" * 1001}) is None  # too large alone: not kept, nothing evicted for it
    assert all(store.get(t) is not None for t in tokens[-3:])
    counted = ResultStore(size=2, max_bytes=10**6)
    kept = [counted.put({"a": "1"}) for _ in range(3)]
    assert counted.get(kept[0]) is None and counted.get(kept[2]) is not None


def _hog(job):
    return {"n": len(bytearray(1 << 31))}  # 2 GB


def test_a_solve_past_its_memory_limit_is_a_clean_error():
    from pacing.web.jobs import SolvePool

    pool = SolvePool(workers=1, time_limit_s=60, target=_hog, memory_bytes=1536 << 20)
    try:
        kind, value = pool.submit({}).result(timeout=120)
    finally:
        pool.close()
    assert kind == "input" and "more memory than the 1.5 GB a solve may use" in value


@pytest.mark.parametrize("fields, status, words", [
    ({"cp_w": "500", "pmax_w": "450"}, 422, ("impossible rider", "below maximum power")),
    ({"mass_kg": "5"}, 422, ("Mass, rider and bike [kg]", "greater than or equal to 10")),
    ({"awc_j": "lots"}, 422, ("Anaerobic work capacity",)),
    ({"cda_m2": "inf"}, 422, ("Drag area",)),
    ({"preset": "pogacar"}, 422, ("unknown preset 'pogacar'", "ecmi2009")),
    ({"method": "fastest"}, 422, ("Method",)),
    ({"track": "../../etc/passwd"}, 404, ("no bundled course",)),
    ({"track": ""}, 400, ("no course",)),
    ({"plan": "hourly"}, 422, ("Targets",)),
    ({"ftp_w": "5"}, 422, ("FTP [W]", "greater than or equal to 10")),
    ({"origin_lat_deg": "45"}, 422, ("head-unit files", "give both or neither")),
])
def test_bad_rider_or_form_is_4xx(client, fields, status, words):
    data = {"track": "ecmi2009-proxy.csv", "method": "nlp", **fields}
    assert_clean_error(client.post("/api/solve", data=data), status, *words)


def test_file_and_bundled_course_together_is_400(client):
    r = client.post("/api/solve", data={"track": "ecmi2009-proxy.csv"},
                    files={"course_file": ("hill.gpx", gpx_hill().encode())})
    assert_clean_error(r, 400, "not both")


def test_unknown_result_is_404(client):
    assert_clean_error(client.get("/api/results/nosuchtoken/plan.csv"), 404, "solve again")
    assert client.get("/api/results/x/../../etc/passwd").status_code == 404
    assert_clean_error(client.get("/no/such/page"), 404, "Not Found")
    assert_clean_error(client.get("/api/solve"), 405, "Method Not Allowed")


@pytest.mark.parametrize("filename, shown, suffix", [
    ("../../etc/passwd", "passwd", ""),
    ("C:\\Users\\me\\ride.GPX", "ride.GPX", ".gpx"),
    ("stage.tcx.gz", "stage.tcx.gz", ".tcx.gz"),
    ("evil.sh", "evil.sh", ""),
    ("x.fit;rm -rf", "x.fit_rm -rf", ""),
    ("", "upload", ""),
    ("...", "upload", ""),
])
def test_client_file_names_are_only_displayed(filename, shown, suffix):
    assert display_name(filename) == shown
    assert safe_suffix(filename) == suffix


# -- the pool: 503 when full, a time limit, failures ---------------------------------

def _sleepy(job):
    time.sleep(30)
    return {}


def _fails(job):
    raise SolveError("nlp on the course: Infeasible_Problem_Detected (status 2)")


def _bug(job):
    raise ZeroDivisionError("division by zero")


def test_full_pool_is_503_and_slow_solve_is_stopped():
    with TestClient(create_app(workers=1, time_limit_s=2.0, target=_sleepy)) as c:
        pool = c.app.state.pool
        first = {}
        t = threading.Thread(target=lambda: first.setdefault("r", c.post("/api/solve", data={"track": "ecmi2009-proxy.csv"})))
        t0 = time.monotonic()
        t.start()
        while pool.busy == 0 and time.monotonic() - t0 < 10:
            time.sleep(0.02)
        assert pool.busy == 1
        r = c.post("/api/solve", data={"track": "ecmi2009-proxy.csv"})
        assert_clean_error(r, 503, "busy", "1 solve slot")
        assert r.headers["retry-after"] == "30"
        t.join(20)
        assert not t.is_alive()
        assert_clean_error(first["r"], 422, "longer than the limit of 2 s")
        assert pool.busy == 0 and not pool._running, "the slow child was killed and its slot freed"


def test_failed_solve_is_422_and_a_bug_is_500_without_traceback():
    with TestClient(create_app(workers=1, target=_fails)) as c:
        r = c.post("/api/solve", data={"track": "ecmi2009-proxy.csv"})
        assert_clean_error(r, 422, "solve failed", "Infeasible_Problem_Detected")
    with TestClient(create_app(workers=1, target=_bug)) as c:
        r = c.post("/api/solve", data={"track": "ecmi2009-proxy.csv"})
        assert_clean_error(r, 500, "internal error", "ZeroDivisionError")


# -- the command ---------------------------------------------------------------------

def test_serve_parser_defaults_to_loopback():
    from pacing.cli import get_parser

    args = get_parser().parse_args(["serve"])
    assert (args.host, args.port) == ("127.0.0.1", 8000)


def test_serve_on_a_taken_port_is_one_line_exit_2(capsys):
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen(1)
        port = s.getsockname()[1]
        assert main(["serve", "--port", str(port)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"pacing: error: cannot listen on 127.0.0.1:{port}") and err.count("\n") == 1
    for argv in (["--port", "99999"], ["--host", "192.0.2.1"]):  # TEST-NET-1: not this machine, no DNS
        assert main(["serve", *argv]) == 2
        err = capsys.readouterr().err
        assert err.startswith("pacing: error: cannot listen on") and err.count("\n") == 1, err


# ---- the exact solver is the page's default for the report's model (issue 15) -----------

def test_page_checks_the_exact_method_by_default(client):
    html = client.get("/").text
    assert re.search(r'name="method" value="exact"\s+checked', html)
    assert not re.search(r'name="method" value="nlp"\s+checked', html)


def test_default_method_is_exact_for_the_report_model_and_nlp_otherwise(client, capsys):
    r = client.post("/api/solve", data={"track": "ecmi2009-proxy.csv", "preset": "ecmi2009"})
    assert r.status_code == 200, r.text
    assert r.json()["summary"]["method"] == "exact" and r.json()["summary"]["certified_global"] is True
    ref = cli_json(capsys, "solve", str(PROXY), "--method", "exact")
    assert r.json()["summary"]["total_time_s"] == ref["total_time_s"]
    r = client.post("/api/solve", data={"track": "ecmi2009-proxy.csv", "preset": "ecmi2009", "fatigue": "wbal"})
    assert r.status_code == 200, r.text
    assert r.json()["summary"]["method"] == "nlp"


def test_exact_under_another_model_is_422_naming_the_field(client):
    r = client.post("/api/solve", data={"track": "ecmi2009-proxy.csv", "method": "exact", "inertia": "true"})
    assert_clean_error(r, 422, "model field inertia", "nlp")
