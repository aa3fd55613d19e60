"""Batch runs (issue 8): manifests, stable ids, executors, resuming, failing cases.

Small cases keep this fast: the proxy resampled to 1 km segments (54
segments) for most tests, the full proxy (1000 segments, ~0.3 s per NLP
solve) where a run must last long enough to be killed halfway.  The
full-size checks on benchmarks/batch-200.toml are
`benchmarks/check_batch_200.py` (run by the slow test at the end).
"""
from __future__ import annotations

import csv
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from pacing import Rider, read_course, simulate
from pacing.batch import compare_results, expand, load_manifest, make_chunks, snake, sweep_values
from pacing.cli import main
from pacing.errors import InputError

from .conftest import ROOT, TRACKS

PROXY = TRACKS / "ecmi2009-proxy.csv"


def _env():
    return dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))


@pytest.fixture(scope="module")
def coarse(tmp_path_factory) -> Path:
    """The proxy resampled to 1 km segments (54 segments), as a CSV of points."""
    folder = tmp_path_factory.mktemp("courses")
    course = read_course(PROXY).resample(1000.0)
    path = folder / "coarse.csv"
    np.savetxt(path, course.points(), delimiter=",", header="x_m,y_m,z_m", comments="", fmt="%.6f")
    return path


def write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


def small_manifest(folder: Path, course: Path, extra: str = "") -> Path:
    """12 NLP and 12 constant cases on the coarse course: a 6 x 2 sweep of CP and mass."""
    return write(folder / "small.toml", f"""
[batch]
name = "small"
chunk_size = 4

[[product]]
courses = ["{course}"]
riders = ["ecmi2009"]
methods = ["constant", "nlp"]
[product.sweep]
cp_w = {{start = 400, stop = 450, step = 10}}
mass_kg = [75, 80]
{extra}""")


def rows(path) -> list[dict]:
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def without_wall_time(path) -> list[dict]:
    return [{k: v for k, v in r.items() if k != "wall_time_s"} for r in rows(path)]


def run_cli(capsys, *argv):
    status = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return status, out, err


# ---------------------------------------------------------------------------
# sweeps and expansion
# ---------------------------------------------------------------------------
def test_sweep_values():
    assert sweep_values({"start": 300, "stop": 450, "step": 10}) == [300.0 + 10 * i for i in range(16)]
    assert sweep_values({"start": 0.1, "stop": 0.3, "step": 0.1}) == [0.1, 0.2, 0.3]  # no 0.30000000000000004
    assert sweep_values({"start": 300, "stop": 455, "step": 10})[-1] == 450.0  # stop off the grid: not passed
    assert sweep_values({"start": 70, "stop": 80, "num": 3}) == [70.0, 75.0, 80.0]
    assert sweep_values([75, 80]) == [75.0, 80.0]
    assert sweep_values(435) == [435.0]


def test_snake_visits_each_point_once_and_steps_to_a_neighbour():
    axes = [[1, 2, 3], [10, 20], [100, 200, 300]]
    order = snake(axes)
    assert sorted(order) == sorted((a, b, c) for a in axes[0] for b in axes[1] for c in axes[2])
    for p, q in zip(order, order[1:]):
        steps = [abs(ax.index(x) - ax.index(y)) for ax, x, y in zip(axes, p, q)]
        assert sorted(steps) == [0, 0, 1], (p, q)


def test_product_expansion_counts_ids_and_riders(tmp_path, coarse):
    m = load_manifest(small_manifest(tmp_path, coarse, """
[product.options]
nlp = [{tol = 1e-8}, {tol = 1e-6}]

[[case]]
course = "%s"
rider = {preset = "ecmi2009", mass_kg = 72, name = "anna"}
method = "heuristic"
""" % coarse))
    assert len(m.cases) == 6 * 2 * (1 + 2) + 1
    assert len({c.id for c in m.cases}) == len(m.cases)
    assert all(len(c.id) == 12 and int(c.id, 16) >= 0 for c in m.cases)
    assert all(c.error is None for c in m.cases)
    first = m.cases[0]
    assert first.rider["cp_w"] == 400.0 and first.rider["mass_kg"] == 75.0
    assert first.rider_label == "ecmi2009[cp_w=400,mass_kg=75]"
    anna = m.cases[-1]
    assert anna.rider_label == "anna" and anna.rider["mass_kg"] == 72.0 and anna.rider["cp_w"] == 435.0
    assert anna.options == {}  # the heuristic is random: HeuristicOptions fixes its seed (2009) by default
    # the same manifest gives the same ids; a changed rider changes only its own cases' ids
    again = load_manifest(m.path)
    assert [c.id for c in again.cases] == [c.id for c in m.cases]
    text = m.path.read_text().replace("mass_kg = 72", "mass_kg = 73")
    changed = load_manifest(write(tmp_path / "changed.toml", text))
    assert [c.id for c in changed.cases][:-1] == [c.id for c in m.cases][:-1]
    assert changed.cases[-1].id != m.cases[-1].id


def test_ids_follow_the_course_file_contents(tmp_path, coarse):
    course = tmp_path / "c.csv"
    course.write_bytes(coarse.read_bytes())
    manifest = small_manifest(tmp_path, course.name)
    before = [c.id for c in load_manifest(manifest).cases]
    course.write_text(coarse.read_text().replace("150.000000", "151.000000", 1))
    assert not set(before) & {c.id for c in load_manifest(manifest).cases}


def test_chunks_group_neighbours_and_do_not_depend_on_jobs(tmp_path, coarse):
    m = load_manifest(small_manifest(tmp_path, coarse))
    chunks = make_chunks(m.cases, m.chunk_size)
    assert [len(c) for c in chunks] == [4, 4, 4, 4, 4, 4]
    for chunk in chunks:
        assert len({(c.course, c.method) for c in chunk}) == 1
        for a, b in zip(chunk, chunk[1:]):  # sweep neighbours: one parameter, one step
            changed = [k for k in ("cp_w", "mass_kg") if a.rider[k] != b.rider[k]]
            assert len(changed) == 1
    assert make_chunks(m.cases, 5) and [len(c) for c in make_chunks(m.cases, 5)] == [4, 4, 4] * 2


BAD_MANIFESTS = [
    ("[[product]\ncourses = 1", "not a valid TOML manifest"),
    ("[[products]]\ncourses = ['c.csv']", "unknown key(s) products"),
    ("[[product]]\ncourses = ['c.csv']\nriders = ['ecmi2009']", "product 1: missing methods"),
    ("[[product]]\ncourses = ['c.csv']\nriders = ['ecmi2009']\nmethods = ['ipopt']", "unknown method 'ipopt'"),
    ("[[product]]\ncourses = ['c.csv']\nriders = ['ecmi2009']\nmethods = []", "methods: must be a non-empty list"),
    ("[[product]]\ncourses = ['c.csv']\nriders = ['ecmi2009']\nmethods = ['nlp']\n"
     "sweep = {cp_w = {start = 300, stop = 450, step = 0}}", "sweep: cp_w: step must be positive"),
    ("[[product]]\ncourses = ['c.csv']\nriders = ['ecmi2009']\nmethods = ['nlp']\n"
     "sweep = {cp_w = {start = 450, stop = 300, step = 10}}", "stop 300 is below start 450"),
    ("[[product]]\ncourses = ['c.csv']\nriders = ['ecmi2009']\nmethods = ['nlp']\n"
     "sweep = {cp_w = {start = 300, stop = 450}}", "a range needs start, stop and either step or num"),
    ("[[product]]\ncourses = ['c.csv']\nriders = ['ecmi2009']\nmethods = ['nlp']\n"
     "sweep = {power = [1, 2]}", "'power' is not a rider field"),
    ("[[product]]\ncourses = ['c.csv']\nriders = ['ecmi2009']\nmethods = ['nlp']\n"
     "sweep = {cp_w = ['a']}", "must be a finite number"),
    ("[[product]]\ncourses = ['c.csv']\nriders = ['ecmi2009']\nmethods = ['nlp']\n"
     "options = {nlp = {tolerance = 1e-6}}", "unknown nlp option 'tolerance'"),
    ("[[product]]\ncourses = ['c.csv']\nriders = ['ecmi2009']\nmethods = ['nlp']\n"
     "options = {tol = 1e-6}", "'tol' is not a method"),
    ("[[product]]\ncourses = ['c.csv']\nriders = ['ecmi2009']\nmethods = ['nlp']\n"
     "options = {heuristic = {loops = 2}}", "options for 'heuristic'"),
    ("[[product]]\ncourses = ['c.csv']\nriders = ['ecmi2009']\nmethods = ['heuristic']\n"
     "options = {heuristic = {loops = 2.5}}", "loops must be an integer"),
    ("[[product]]\ncourses = ['c.csv']\nriders = ['ecmi2009']\nmethods = ['nlp']\n"
     "options = {nlp = {warm_start = 'random'}}", "warm_start must be 'constant', 'heuristic', 'exact' or a Result"),
    ("[[product]]\ncourses = ['c.csv']\nriders = ['ecmi2008']\nmethods = ['nlp']", "unknown rider preset 'ecmi2008'"),
    ("[[product]]\ncourses = ['c.csv']\nriders = [{cp = 400}]\nmethods = ['nlp']", "unknown rider field 'cp'"),
    ("[[product]]\ncourses = ['c.csv']\nriders = [{cp_w = '400'}]\nmethods = ['nlp']", "cp_w: must be a finite number"),
    ("[[product]]\ncourses = [{file = 'c.csv'}]\nriders = ['ecmi2009']\nmethods = ['nlp']", "unknown key(s) file"),
    ("[batch]\nchunk_size = 0\n[[case]]\ncourse = 'c.csv'\nrider = 'ecmi2009'\nmethod = 'nlp'", "chunk_size"),
    ("[[case]]\ncourse = 'c.csv'\nmethod = 'nlp'", "case 1: missing rider"),
    ("[[case]]\ncourse = 'c.csv'\nrider = 'ecmi2009'\nmethod = 'nlp'\n"
     "[[case]]\ncourse = 'c.csv'\nrider = 'ecmi2009'\nmethod = 'nlp'", "case 2: the same case as"),
    ("[batch]\nname = 'empty'", "no cases"),
]


@pytest.mark.parametrize("text, needle", BAD_MANIFESTS, ids=[n for _, n in BAD_MANIFESTS])
def test_bad_manifest_is_one_line_and_exit_2(tmp_path, capsys, coarse, text, needle):
    (tmp_path / "c.csv").write_bytes(coarse.read_bytes())
    manifest = write(tmp_path / "bad.toml", text)
    status, out, err = run_cli(capsys, "batch", manifest, "--out", tmp_path / "out", "--quiet")
    assert status == 2, err
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("pacing: error: "), err
    assert str(manifest) in lines[0] and needle in lines[0], lines[0]
    assert "Traceback" not in err and out == ""
    assert not (tmp_path / "out").exists()  # nothing written for a manifest that does not parse


def test_missing_manifest_and_bad_jobs(tmp_path, capsys, coarse):
    status, _, err = run_cli(capsys, "batch", tmp_path / "nope.toml", "--out", tmp_path / "out")
    assert status == 2 and "nope.toml: manifest not found" in err
    manifest = small_manifest(tmp_path, coarse)
    status, _, err = run_cli(capsys, "batch", manifest, "--out", tmp_path / "out", "--jobs", "0")
    assert status == 2 and err.strip() == "pacing: error: --jobs must be in [1, 256], got 0"
    status, _, err = run_cli(capsys, "batch", manifest, "--out", tmp_path / "out", "--jobs", "100000")
    assert status == 2 and err.strip() == "pacing: error: --jobs must be in [1, 256], got 100000"


# ---------------------------------------------------------------------------
# running
# ---------------------------------------------------------------------------
@pytest.fixture(scope="module")
def reference(tmp_path_factory, coarse):
    """The small batch run once with --jobs 2: the results every other way of running must give."""
    folder = tmp_path_factory.mktemp("reference")
    manifest = small_manifest(folder, coarse)
    assert main(["batch", str(manifest), "--out", str(folder / "out"), "--jobs", "2", "--quiet"]) == 0
    return manifest, folder / "out"


def test_results_table(reference, coarse):
    manifest, out = reference
    table = rows(out / "results.csv")
    assert len(table) == 24 and [r["id"] for r in table] == sorted(r["id"] for r in table)
    assert {r["status"] for r in table} == {"ok"}
    assert len(list((out / "cases").glob("*.json"))) == 24
    course = read_course(coarse)
    for r in table:
        rider = Rider(mass_kg=float(r["mass_kg"]), cp_w=float(r["cp_w"]))
        # the gain is over constant critical power, simulated independently here (same model, so 1e-12)
        constant = simulate(course, rider, rider.cp_w).total_time_s
        assert math.isclose(float(r["constant_time_s"]), constant, rel_tol=1e-12)
        assert math.isclose(float(r["gain_s"]), constant - float(r["total_time_s"]), rel_tol=1e-9, abs_tol=1e-9)
        if r["method"] == "constant":
            assert float(r["gain_s"]) == 0.0
        else:
            assert float(r["gain_s"]) > 0.0 and float(r["max_exertion"]) <= 1 + 1e-6
            assert float(r["wall_time_s"]) > 0
    # warm starts: the first NLP case of each chunk from constant power, the others from their neighbour
    nlp = [c for c in make_chunks(load_manifest(manifest).cases, 4) if c[0].method == "nlp"]
    by_id = {r["id"]: r for r in table}
    for chunk in nlp:
        assert by_id[chunk[0].id]["warm_start"] == "constant"
        assert [by_id[c.id]["warm_start"] for c in chunk[1:]] == [c.id for c in chunk[:-1]]
    record = json.loads((out / "cases" / f"{nlp[0][0].id}.json").read_text())
    assert len(record["power_w"]) == course.n_segments and record["certified_global"] is True


def test_jobs_1_and_dask_local_give_the_same_table(reference, tmp_path, capsys):
    manifest, out = reference
    assert main(["batch", str(manifest), "--out", str(tmp_path / "one"), "--jobs", "1", "--quiet"]) == 0
    status, stdout, err = run_cli(capsys, "batch", manifest, "--out", tmp_path / "dask", "--dask", "local",
                                  "--jobs", "2", "--quiet")
    assert status == 0, err
    assert "Dask LocalCluster, 2 worker processes" in stdout
    for other in ("one", "dask"):
        assert compare_results(out / "results.csv", tmp_path / other / "results.csv", rtol=1e-6) == []
        # the chunks depend on the manifest only: the same solves, so the same numbers to the last bit
        assert without_wall_time(out / "results.csv") == without_wall_time(tmp_path / other / "results.csv")


def test_rerun_skips_finished_cases(reference, tmp_path, capsys):
    manifest, out = reference
    before = (out / "results.csv").read_text()
    status, stdout, _ = run_cli(capsys, "batch", manifest, "--out", out, "--jobs", "2", "--quiet")
    assert status == 0 and "(0 run now, 24 already done)" in stdout
    assert (out / "results.csv").read_text() == before  # rebuilt from the same case files


def test_lost_case_files_are_solved_again_from_the_same_warm_starts(reference, tmp_path, capsys):
    manifest, out = reference
    copy = tmp_path / "out"
    (copy / "cases").mkdir(parents=True)
    files = sorted((out / "cases").glob("*.json"))
    for f in files[::3]:  # keep every third case: the others are lost mid-chunk and at chunk starts
        (copy / "cases" / f.name).write_bytes(f.read_bytes())
    status, stdout, _ = run_cli(capsys, "batch", manifest, "--out", copy, "--jobs", "2", "--quiet")
    assert status == 0 and "(16 run now, 8 already done)" in stdout
    assert without_wall_time(out / "results.csv") == without_wall_time(copy / "results.csv")


def test_failing_cases_are_error_rows_and_the_batch_goes_on(tmp_path, capsys, coarse):
    manifest = small_manifest(tmp_path, coarse, """
[[case]]
course = "missing.csv"
rider = "ecmi2009"
method = "nlp"

[[case]]
course = "%s"
rider = {preset = "ecmi2009", cp_w = 1300}
method = "nlp"

[[case]]
course = "%s"
rider = "no-such-rider.toml"
method = "constant"

[[case]]
course = "%s"
rider = "ecmi2009"
method = "constant"
options = {power_w = 1200}
""" % (coarse, coarse, coarse))
    status, stdout, err = run_cli(capsys, "batch", manifest, "--out", tmp_path / "out", "--jobs", "2", "--quiet")
    assert status == 1, err
    assert "24 ok, 1 failed, 3 errors" in stdout
    table = {(r["course"], r["rider"], r["method"]): r for r in rows(tmp_path / "out" / "results.csv")}
    assert len(table) == 28
    missing = table[("missing.csv", "ecmi2009", "nlp")]
    assert missing["status"] == "error" and "missing.csv: file not found" in missing["message"]
    impossible = table[(str(coarse), "ecmi2009[cp_w=1300]", "nlp")]
    assert impossible["status"] == "error" and "must be below maximum power" in impossible["message"]
    no_file = table[(str(coarse), "no-such-rider.toml", "constant")]
    assert no_file["status"] == "error" and "rider file not found" in no_file["message"]
    exhausted = table[(str(coarse), "ecmi2009", "constant")]
    assert exhausted["status"] == "failed" and "exhausts the rider" in exhausted["message"]
    assert exhausted["total_time_s"] == ""  # no time for a plan the solver does not vouch for
    # the missing course appears: a rerun solves it (a new id: the file is part of the inputs)
    (tmp_path / "missing.csv").write_bytes(coarse.read_bytes())
    status, stdout, _ = run_cli(capsys, "batch", manifest, "--out", tmp_path / "out", "--jobs", "1", "--quiet")
    assert "(1 run now, 25 already done)" in stdout
    assert {r["status"] for r in rows(tmp_path / "out" / "results.csv") if r["course"] == "missing.csv"} == {"ok"}


def test_heuristic_cases_are_reproducible(tmp_path, capsys, coarse):
    manifest = write(tmp_path / "h.toml", f"""
[[product]]
courses = ["{coarse}"]
riders = ["ecmi2009"]
methods = ["heuristic"]
sweep = {{cp_w = [420, 435]}}
options = {{heuristic = {{loops = 2}}}}
""")
    for name in ("a", "b"):
        assert main(["batch", str(manifest), "--out", str(tmp_path / name), "--jobs", "1", "--quiet"]) == 0
    assert without_wall_time(tmp_path / "a" / "results.csv") == without_wall_time(tmp_path / "b" / "results.csv")
    assert {r["options"] for r in rows(tmp_path / "a" / "results.csv")} == {'{"loops":2}'}


# ---------------------------------------------------------------------------
# interrupts: the CLI in a subprocess, killed halfway
# ---------------------------------------------------------------------------
def kill_manifest(folder: Path) -> Path:
    """12 NLP cases on the full proxy (about 0.3 s each): long enough to stop halfway."""
    return write(folder / "kill.toml", f"""
[batch]
chunk_size = 4
[[product]]
courses = ["{PROXY}"]
riders = ["ecmi2009"]
methods = ["nlp"]
sweep = {{cp_w = {{start = 410, stop = 440, step = 10}}, mass_kg = [75, 80, 85]}}
""")


def start_batch(manifest, out, *extra, new_session=False):
    return subprocess.Popen([sys.executable, "-m", "pacing", "batch", str(manifest), "--out", str(out), *extra],
                            env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=new_session)


def wait_for_cases(out: Path, n: int, proc, timeout: float = 120.0) -> None:
    t0 = time.monotonic()
    while len(list((out / "cases").glob("*.json"))) < n:
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() - t0 < timeout
        time.sleep(0.01)


def assert_consistent(out: Path, n_cases: int) -> list[dict]:
    """Whole files only: every case file parses, no temporary files, results.csv has every case."""
    assert not [p for p in out.rglob("*") if p.name.endswith(".tmp")]
    for f in (out / "cases").glob("*.json"):
        json.loads(f.read_text())
    table = rows(out / "results.csv")
    assert len(table) == n_cases
    done = {f.stem for f in (out / "cases").glob("*.json")}
    assert {r["id"] for r in table if r["status"] != "pending"} == done
    return table


@pytest.mark.parametrize("how", ["SIGTERM", pytest.param("Ctrl-C", marks=pytest.mark.slow)])
def test_killed_halfway_then_rerun_gives_the_uninterrupted_table(tmp_path, how):
    manifest = kill_manifest(tmp_path)
    full = start_batch(manifest, tmp_path / "full", "--jobs", "2")
    part = start_batch(manifest, tmp_path / "part", "--jobs", "2", new_session=True)
    wait_for_cases(tmp_path / "part", 3, part)
    if how == "SIGTERM":
        part.send_signal(signal.SIGTERM)  # the driver only
    else:
        os.killpg(part.pid, signal.SIGINT)  # the terminal's Ctrl-C: the whole process group
    _, err = part.communicate(timeout=60)
    assert part.returncode == (143 if how == "SIGTERM" else 130), err
    assert "batch interrupted" in err and "Traceback" not in err
    table = assert_consistent(tmp_path / "part", 12)
    assert 3 <= sum(r["status"] == "ok" for r in table) < 12
    assert {r["status"] for r in table} <= {"ok", "pending"}
    rerun = start_batch(manifest, tmp_path / "part", "--jobs", "2")
    assert rerun.wait(timeout=120) == 0 and full.wait(timeout=120) == 0
    assert compare_results(tmp_path / "full" / "results.csv", tmp_path / "part" / "results.csv") == []
    assert without_wall_time(tmp_path / "full" / "results.csv") == without_wall_time(tmp_path / "part" / "results.csv")
    assert not full.stderr.read()  # no progress bar without a terminal


def _children(pid: int) -> list[int]:
    path = Path(f"/proc/{pid}/task/{pid}/children")
    return [int(x) for x in path.read_text().split()] if path.exists() else []


@pytest.mark.slow
@pytest.mark.skipif(not Path("/proc/self/task").exists(), reason="needs /proc to find the worker processes")
def test_a_worker_that_dies_costs_one_case(tmp_path):
    manifest = kill_manifest(tmp_path)
    proc = start_batch(manifest, tmp_path / "out", "--jobs", "2")
    wait_for_cases(tmp_path / "out", 2, proc)
    workers = [p for p in _children(proc.pid)
               if "spawn_main" in Path(f"/proc/{p}/cmdline").read_bytes().decode(errors="replace")]
    assert workers
    os.kill(workers[0], signal.SIGKILL)
    stdout, _ = proc.communicate(timeout=120)
    assert proc.returncode == 1
    table = assert_consistent(tmp_path / "out", 12)
    errors = [r for r in table if r["status"] == "error"]
    assert len(errors) <= 1 and all("worker process died" in r["message"] for r in errors)
    assert sum(r["status"] == "ok" for r in table) >= 11
    rerun = start_batch(manifest, tmp_path / "out", "--jobs", "2")
    assert rerun.wait(timeout=120) == 0
    assert {r["status"] for r in rows(tmp_path / "out" / "results.csv")} == {"ok"}


@pytest.mark.slow
@pytest.mark.skipif(not Path("/proc/self/task").exists(), reason="needs /proc to find the worker processes")
def test_workers_do_not_outlive_a_driver_killed_with_sigkill(tmp_path):
    manifest = kill_manifest(tmp_path)
    proc = start_batch(manifest, tmp_path / "out", "--jobs", "2")
    wait_for_cases(tmp_path / "out", 1, proc)
    children = _children(proc.pid)
    proc.kill()
    proc.communicate()
    deadline = time.monotonic() + 30
    while any(Path(f"/proc/{p}").exists() for p in children) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not [p for p in children if Path(f"/proc/{p}").exists()]
    rerun = start_batch(manifest, tmp_path / "out", "--jobs", "2")  # the lock died with the driver
    assert rerun.wait(timeout=120) == 0
    assert_consistent(tmp_path / "out", 12)


def test_one_batch_at_a_time_per_folder(tmp_path, capsys, coarse):
    import fcntl

    manifest = small_manifest(tmp_path, coarse)
    (tmp_path / "out").mkdir()
    with open(tmp_path / "out" / ".lock", "a") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX)
        status, _, err = run_cli(capsys, "batch", manifest, "--out", tmp_path / "out", "--quiet")
    assert status == 2 and "another pacing batch is writing to this folder" in err


def test_a_missing_rider_file_in_a_sweep_is_one_error_case_per_point(tmp_path, coarse):
    m = expand({"product": [{"courses": [str(coarse)], "riders": ["gone.toml"], "methods": ["nlp"],
                             "sweep": {"cp_w": [400, 410]}}]}, tmp_path / "m.toml")
    assert [c.rider_label for c in m.cases] == ["gone.toml[cp_w=400]", "gone.toml[cp_w=410]"]
    assert all("rider file not found" in c.error for c in m.cases) and m.cases[0].id != m.cases[1].id


def test_expand_in_memory_reports_course_errors_as_cases(tmp_path):
    m = expand({"case": [{"course": "nowhere.csv", "rider": "ecmi2009", "method": "constant"}]},
               tmp_path / "m.toml")
    assert m.cases[0].error == f"{tmp_path / 'nowhere.csv'}: file not found"
    with pytest.raises(InputError, match="no cases"):
        expand({}, tmp_path / "m.toml")


@pytest.mark.slow
def test_batch_200_full_size_checks(tmp_path):
    """benchmarks/batch-200.toml: --jobs 2 == --dask local, and killed-then-rerun == uninterrupted."""
    script = ROOT / "benchmarks" / "check_batch_200.py"
    done = subprocess.run([sys.executable, str(script), "--work", str(tmp_path)], env=_env(),
                          capture_output=True, text=True, timeout=1800)
    assert done.returncode == 0, done.stdout + done.stderr


def test_a_signal_waits_for_the_case_file_being_written():
    """Inside `deferred` the handler only notes the signal, and the block's end raises it once; outside it
    raises at once, and after the first (or `hold`) signals are ignored."""
    from pacing.batch import BatchInterrupted, _Signals

    state = _Signals()
    done = []
    with pytest.raises(BatchInterrupted) as caught:
        with state.deferred():
            state.handler(signal.SIGTERM, None)
            state.handler(signal.SIGINT, None)
            done.append("written")
    assert done == ["written"] and caught.value.signum == signal.SIGTERM
    state.handler(signal.SIGINT, None)  # the first was raised: the rest are ignored
    fresh = _Signals()
    with pytest.raises(BatchInterrupted):
        fresh.handler(signal.SIGINT, None)
    held = _Signals()
    held.hold()
    with held.deferred():
        held.handler(signal.SIGTERM, None)
