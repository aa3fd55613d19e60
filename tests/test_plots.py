"""Figures (pacing.plots) and the files `solve --out` and `demo` write.

What is checked: the files exist and are real PNG/SVG (magic bytes, a size
no blank figure has), axes carry units, nothing is left half-written, and
`import pacing` does not load matplotlib.  Whether a figure *reads* well is
checked by looking at it (docs/cli.md says how to make them), not here.
"""
from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

from pacing import get_preset, read_course, simulate
from pacing.cli import main

from .conftest import TRACKS

PROXY = str(TRACKS / "ecmi2009-proxy.csv")
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
#: a 1500 x 900 figure with axes, ticks and 1,000 steps is > 50 kB; an empty one ~ 5 kB
MIN_PNG_BYTES = 20_000


def assert_png(path):
    data = path.read_bytes()
    assert data[:8] == PNG_MAGIC, path
    assert len(data) > MIN_PNG_BYTES, (path, len(data))


def assert_svg(path):
    head = path.read_bytes()[:400]
    assert head.startswith(b"<?xml") and b"<svg" in head, path
    assert path.stat().st_size > MIN_PNG_BYTES


@pytest.fixture(scope="module")
def results():
    from pacing import solve

    course, rider = read_course(PROXY), get_preset("ecmi2009")
    return {"constant": solve(course, rider, "constant"),
            "heuristic": solve(course, rider, "heuristic", loops=1, rng=1),
            "nlp": solve(course, rider, "nlp")}


def test_import_pacing_does_not_load_matplotlib():
    code = "import sys, pacing, pacing.plan, pacing.cli; print('matplotlib' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_every_figure_has_units_on_its_axes(results):
    from pacing import plots

    figs = [plots.plot_constant_speeds([simulate(results["nlp"].course, results["nlp"].rider, p) for p in (550, 300)]),
            plots.plot_power_speed(results["nlp"]), plots.plot_exertion(results["heuristic"]),
            plots.plot_side_by_side({"heuristic": results["heuristic"], "nlp": results["nlp"]}),
            plots.plot_elevation_power(results["nlp"])]
    for fig in figs:
        axes = fig.get_axes()
        assert axes
        for ax in axes:
            label = ax.get_ylabel()
            if label:
                assert "[" in label and "]" in label, label
            if ax.get_xlabel():
                assert ax.get_xlabel() == "distance [km]" or "[" in ax.get_xlabel()
        # the bottom panel of every column has the distance axis labelled
        assert any(ax.get_xlabel() == "distance [km]" for ax in axes)
    colourbar = figs[-1].get_axes()[-1]
    assert "power [W]" in colourbar.get_ylabel()


def test_constant_powers_are_the_reports_for_its_rider():
    from pacing.plots import constant_powers_w

    assert constant_powers_w(get_preset("ecmi2009")) == [550.0, 435.0, 300.0]


def test_save_figures_names_and_pngs(results, tmp_path):
    from pacing.plots import save_figures

    written = save_figures({"heuristic": results["heuristic"], "nlp": results["nlp"]}, tmp_path)
    names = sorted(p.name for p in written)
    stems = ["fig2_speed_constant_power", "heuristic_vs_nlp"] + [
        f"{fig}_{m}" for m in ("heuristic", "nlp") for fig in ("fig3_power_speed", "fig4_exertion", "elevation_power")]
    assert names == sorted(f"{s}.png" for s in stems)
    for p in written:
        assert_png(p)
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temporary files left


def test_save_figure_svg(results, tmp_path):
    from pacing.plots import plot_elevation_power, save_figure

    written = save_figure(plot_elevation_power(results["nlp"]), tmp_path / "profile", svg=True)
    assert [p.name for p in written] == ["profile.png", "profile.svg"]
    assert_png(written[0])
    assert_svg(written[1])


def test_save_figures_without_svg_and_without_a_pair(results, tmp_path):
    from pacing.plots import save_figures

    written = save_figures({"constant": results["constant"]}, tmp_path)
    assert {p.suffix for p in written} == {".png"}
    assert not (tmp_path / "heuristic_vs_nlp.png").exists()
    with pytest.raises(ValueError):
        save_figures({}, tmp_path)


def run(capsys, *argv):
    status = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return status, out, err


def test_cli_solve_out_writes_plan_and_figures(tmp_path, capsys):
    status, out, err = run(capsys, "solve", PROXY, "--method", "heuristic", "--loops", "1", "--quiet",
                           "--out", tmp_path, "--svg", "--plan", "climb")
    assert status == 0, err
    for name in ("segments.csv", "summary.json", "plan.csv"):
        assert (tmp_path / name).exists(), name
    for stem in ("fig2_speed_constant_power", "fig3_power_speed_heuristic", "fig4_exertion_heuristic",
                 "elevation_power_heuristic"):
        assert_png(tmp_path / f"{stem}.png")
        assert_svg(tmp_path / f"{stem}.svg")
    plan = pd.read_csv(tmp_path / "plan.csv")
    summary = json.loads((tmp_path / "summary.json").read_text())
    # the plan is the held plan: its own splits add up to its own time, which summary.json gives
    assert plan["split_time_s"].sum() == pytest.approx(summary["targets"]["held_time_s"], rel=1e-9)
    assert plan["gain_s"].iloc[-1] == pytest.approx(summary["targets"]["held_gain_s"], rel=1e-9, abs=1e-9)
    assert plan["distance_m"].sum() == pytest.approx(summary["distance_m"], rel=1e-9)
    assert set(plan["kind"]) <= {"climb", "flat", "descent"}  # cut per climb, as --plan asked
    # the table is printed after the summary
    assert "Power plan per climb, descent and flat" in out and "total" in out.splitlines()[-1]


def test_cli_solve_out_default_plan_is_per_climb(tmp_path, capsys):
    status, out, err = run(capsys, "solve", PROXY, "--method", "constant", "--out", tmp_path)
    assert status == 0, err
    plan = pd.read_csv(tmp_path / "plan.csv")
    assert set(plan["kind"]) <= {"climb", "flat", "descent"} and len(plan) > 20
    assert np.allclose(plan["target_power_w"], 435.0)  # constant power holds its one target everywhere
    assert "Power plan" not in out  # printed only with --plan
    assert not list(tmp_path.glob("*.svg"))
    assert not (tmp_path / "targets.csv").exists()  # the gain-kept curve is an optimum's


def test_cli_plan_json(capsys):
    status, out, err = run(capsys, "solve", PROXY, "--method", "constant", "--plan", "km", "--json")
    assert status == 0, err
    obj = json.loads(out)
    assert len(obj["plan"]) == 55
    assert sum(row["split_time_s"] for row in obj["plan"]) == pytest.approx(obj["total_time_s"], rel=1e-9)


def test_cli_svg_needs_out(capsys):
    status, out, err = run(capsys, "solve", PROXY, "--method", "constant", "--svg")
    assert status == 2 and "--svg needs --out" in err and out == ""


@pytest.mark.slow
def test_demo_writes_its_files(tmp_path, capsys):
    status, out, err = run(capsys, "demo", "--out", tmp_path, "--loops", "1", "--quiet")
    assert status == 0, err
    for text in ("1:29:10", "report", "heuristic", "nlp", "Power plan per km"):
        assert text in out
    for method in ("constant", "heuristic", "nlp"):
        for name in ("segments.csv", "summary.json", "plan.csv"):
            assert (tmp_path / method / name).exists(), (method, name)
        for fig in ("fig3_power_speed", "fig4_exertion", "elevation_power"):
            assert_png(tmp_path / f"{fig}_{method}.png")
        plan = pd.read_csv(tmp_path / method / "plan.csv")
        summary = json.loads((tmp_path / method / "summary.json").read_text())
        assert plan["split_time_s"].sum() == pytest.approx(summary["total_time_s"], rel=1e-9)
    assert_png(tmp_path / "fig2_speed_constant_power.png")
    assert_png(tmp_path / "heuristic_vs_nlp.png")
    assert not list(tmp_path.glob("*.svg"))


def test_written_files_are_readable_like_any_other_file(tmp_path):
    """mkstemp makes 0600 files; the atomic writer gives them 0666 less the umask, as open() would."""
    import os
    import stat

    from pacing.output import write_text_atomic

    umask = os.umask(0o022)
    os.umask(umask)
    ordinary = tmp_path / "ordinary.txt"
    ordinary.write_text("x")
    ours = write_text_atomic(tmp_path / "ours.txt", "x")
    assert stat.S_IMODE(ours.stat().st_mode) == stat.S_IMODE(ordinary.stat().st_mode) == 0o666 & ~umask
