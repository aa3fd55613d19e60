"""The library layer (issue 13): one solve for every method and model, options as types, results as values.

The front ends (CLI, batch, web) must be thin over `pacing.run`: they may
not hold logic the library lacks, and the library may not import them.
"""
from __future__ import annotations

import ast
import dataclasses
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import pacing
from pacing import InputError, Model
from pacing.cli import get_parser, main
from pacing.cli.args import flag_of
from pacing.export import ExportOptions
from pacing.options import Options
from pacing.result import CORE_KEYS, STATUS
from pacing.solvers import METHODS, OPTIONS

from .conftest import ROOT, TRACKS

PACKAGE = ROOT / "pacing"


def _module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _target(node: ast.ImportFrom, path: Path) -> str:
    """The absolute module a ``from ... import`` names."""
    if not node.level:
        return node.module or ""
    module = _module_name(path)
    base = (module if path.name == "__init__.py" else module.rsplit(".", 1)[0]).split(".")
    base = base[:len(base) - node.level + 1]
    return ".".join(base + ([node.module] if node.module else []))


def _imports(path: Path, nodes) -> set[str]:
    """The pacing modules the import statements `nodes` of `path` import."""
    out = set()
    for node in nodes:
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names if a.name.startswith("pacing")}
        elif isinstance(node, ast.ImportFrom):
            target = _target(node, path)
            if not target.startswith("pacing"):
                continue
            folder = PACKAGE.parent / target.replace(".", "/")
            subs = {a.name for a in node.names if (folder / f"{a.name}.py").exists()
                    or (folder / a.name / "__init__.py").exists()}
            out |= {f"{target}.{name}" for name in subs}  # `from . import cli` imports pacing.cli
            if len(subs) < len(node.names):
                out.add(target)
    return out


def _top_level_imports(path: Path) -> set[str]:
    """The pacing modules `path` imports when it is imported (not inside functions)."""
    return _imports(path, ast.parse(path.read_text()).body)


def _all_imports(path: Path) -> set[str]:
    """Every pacing module `path` imports anywhere (functions included)."""
    return _imports(path, ast.walk(ast.parse(path.read_text())))


def test_no_library_module_imports_the_cli():
    offenders = []
    for path in PACKAGE.rglob("*.py"):
        if path.parts[len(PACKAGE.parts)] in ("cli", "__main__.py"):
            continue
        if any(name == "pacing.cli" or name.startswith("pacing.cli.") for name in _all_imports(path)):
            offenders.append(str(path.relative_to(ROOT)))
    assert offenders == []


def test_the_package_has_no_import_cycle():
    graph = {_module_name(p): _top_level_imports(p) for p in PACKAGE.rglob("*.py")}
    state: dict[str, int] = {}

    def visit(node, stack):
        state[node] = 1
        for nxt in sorted(graph.get(node, ())):
            if nxt == node or nxt not in graph:
                continue
            if state.get(nxt) == 1:
                raise AssertionError("import cycle: " + " -> ".join(stack[stack.index(nxt):] + [nxt]))
            if nxt not in state:
                visit(nxt, stack + [nxt])
        state[node] = 2

    for name in sorted(graph):
        if name not in state:
            visit(name, [name])


@pytest.mark.slow
def test_every_module_imports_on_its_own():
    """Each module imported first in a fresh interpreter (a cycle shows up as an ImportError)."""
    names = sorted(_module_name(p) for p in PACKAGE.rglob("*.py") if p.name != "__main__.py")
    code = "import importlib, sys\nfor n in sys.argv[1:]:\n    importlib.import_module(n)\n"
    for name in names:
        subprocess.run([sys.executable, "-c", code, name], check=True, cwd=ROOT)


# -- the exports and a notebook's path -------------------------------------------
def test_exports_solve_compare_model_plan_figures():
    for name in ("solve", "compare", "Model", "power_plan", "save_figures", "baseline", "gain", "make_model"):
        assert name in pacing.__all__ and hasattr(pacing, name)


def test_realistic_with_wind_from_python_equals_the_cli(proxy, rider, capsys):
    best = pacing.solve(proxy, rider, "nlp", model=pacing.Model.realistic(wind_speed_ms=4, wind_from_deg=270))
    assert best.success
    assert main(["solve", str(TRACKS / "ecmi2009-proxy.csv"), "--preset", "realistic", "--wind", "4@270",
                 "--json"]) == 0
    cli = json.loads(capsys.readouterr().out)
    assert cli["total_time_s"] == best.total_time_s and cli["model"] == "realistic"


def test_compare_is_a_frame_with_the_gain(proxy, rider):
    results = {}
    table = pacing.compare(proxy, rider, options={"heuristic": {"loops": 1}}, results=results)
    assert isinstance(table, pd.DataFrame) and list(table["method"]) == list(METHODS)
    base = results["constant"].total_time_s
    for row in table.itertuples():
        assert row.gain_s == pytest.approx(base - results[row.method].total_time_s, abs=1e-9)
    assert table.attrs["required"]


def test_heuristic_under_another_model_is_resimulated_not_mutated(proxy, rider):
    model = Model(efficiency=0.976)
    plain = pacing.solve(proxy, rider, "heuristic", loops=1)
    there = pacing.solve(proxy, rider, "heuristic", model=model, loops=1)
    np.testing.assert_array_equal(plain.power_w, there.power_w)
    assert there.model is model and there.total_time_s > plain.total_time_s  # losses cost time
    assert plain.model is None and "re-simulated" not in plain.message


# -- options as types ---------------------------------------------------------------
@pytest.mark.parametrize("method, typo", [("nlp", "wam_start"), ("heuristic", "loop"), ("constant", "power")])
def test_unknown_option_is_refused_naming_it(proxy, rider, method, typo):
    with pytest.raises(InputError, match=rf"unknown {method} option '{typo}'; expected one of"):
        pacing.solve(proxy, rider, method, **{typo: 1})
    with pytest.raises(InputError, match=rf"'{typo}'"):
        pacing.solve(proxy, rider, method, options={typo: 1})


def test_unknown_model_field_is_refused():
    with pytest.raises(InputError, match="unknown model field 'wind'"):
        pacing.make_model("realistic", wind=4)
    with pytest.raises(InputError, match="unknown model field 'inertial'"):
        Model.realistic(inertial=False)


@pytest.mark.parametrize("cls", [*OPTIONS.values(), Model, pacing.Rider, ExportOptions])
def test_options_validate_themselves_and_round_trip(cls):
    default = cls()
    assert cls.from_mapping(default.to_dict()) == default
    for name, spec in cls.specs().items():
        if spec.kind in ("float", "int") and spec.high is not None:
            with pytest.raises(InputError, match=name):
                dataclasses.replace(default, **{name: spec.high * 10 + 1})


def test_every_cli_flag_is_a_field_with_its_unit():
    """The solve command's flags come from the dataclasses, and each says its unit."""
    parser = get_parser()
    solve = parser._subparsers._group_actions[0].choices["solve"]
    help_text = solve.format_help()
    for cls in (*OPTIONS.values(), Model, pacing.cleaning.CourseOptions, ExportOptions):
        for name, spec in cls.specs().items():
            flag = flag_of(name, spec)
            if not flag:
                continue
            assert flag in help_text, flag
            unit = spec.cli_unit or spec.unit
            if unit and unit != "-":
                action = next(a for a in solve._actions if flag in a.option_strings)
                assert f"[{unit}]" in action.help.replace("%%", "%"), (flag, action.help)


def test_cli_option_errors_name_the_flag(capsys):
    for argv, needle in ((["--tol", "0"], "--tol must be in [1e-12, 0.01]"),
                         (["--tol", "nan"], "--tol must be a finite number"),
                         (["--seed", "-1"], "--seed"),
                         (["--max-speed-kmh", "1e-300"], "--max-speed-kmh must be in [3.6, 144] km/h")):
        assert main(["solve", str(TRACKS / "ecmi2009-proxy.csv"), *argv]) == 2
        err = capsys.readouterr().err
        assert err.startswith("pacing: error: ") and needle in err and len(err.splitlines()) == 1, err


# -- results are values ------------------------------------------------------------
def test_result_is_frozen_with_read_only_arrays(proxy, rider):
    r = pacing.simulate(proxy, rider, 435.0)
    with pytest.raises(dataclasses.FrozenInstanceError):
        r.success = False
    with pytest.raises(ValueError):
        r.power_w[0] = 1.0
    with pytest.raises(TypeError):
        r.extras["x"] = 1
    again = r.replace(method="constant", extras={"note": 1})
    assert again.method == "constant" and r.method == "simulate" and again.extras["note"] == 1
    import pickle

    assert pickle.loads(pickle.dumps(again)).extras == again.extras


def test_extras_cannot_overwrite_the_summary(proxy, rider):
    r = pacing.simulate(proxy, rider, 435.0)
    with pytest.raises(ValueError, match="total_time_s"):
        r.replace(extras={"total_time_s": 1.0})
    s = r.summary()
    assert s["total_time_s"] == r.total_time_s and set(CORE_KEYS) - {"course_cleaning"} <= set(s)


@pytest.mark.parametrize("method", METHODS)
def test_status_is_in_the_methods_table(proxy, rider, method):
    r = pacing.solve(proxy, rider, method, **({"loops": 1} if method == "heuristic" else {}))
    assert r.success and r.status == 0 and 0 in STATUS[method]
    bad = pacing.solve(proxy, rider, method, **{"constant": {"power_w": 600.0},
                                               "heuristic": {"loops": 1, "p_init_w": 1100.0},
                                               "nlp": {"max_iter": 1}, "exact": {"max_iter": 5}}[method])
    assert not bad.success and bad.status in STATUS[method] and bad.status != 0


# -- the model everywhere ----------------------------------------------------------
def test_manifest_model_table_equals_the_cli(tmp_path, capsys):
    course = TRACKS / "ecmi2009-proxy.csv"
    manifest = tmp_path / "m.toml"
    manifest.write_text(f'[model]\npreset = "realistic"\n\n[[case]]\ncourse = "{course}"\nrider = "ecmi2009"\n'
                        f'method = "nlp"\n\n[[case]]\ncourse = "{course}"\nrider = "ecmi2009"\nmethod = "nlp"\n'
                        f'model = {{preset = "report"}}\n')
    assert main(["batch", str(manifest), "--out", str(tmp_path / "out"), "--jobs", "1", "--quiet"]) == 0
    capsys.readouterr()
    rows = pd.read_csv(tmp_path / "out" / "results.csv").set_index("model", drop=False)
    assert main(["solve", str(course), "--preset", "realistic", "--json"]) == 0
    cli = json.loads(capsys.readouterr().out)
    realistic = rows[rows["model"].fillna("").str.contains("realistic")]
    assert len(realistic) == 1
    assert float(realistic["total_time_s"].iloc[0]) == pytest.approx(cli["total_time_s"], rel=1e-9)


def test_manifest_checks_options_and_model_at_load(tmp_path):
    from pacing.batch import load_manifest

    course = TRACKS / "ecmi2009-proxy.csv"
    for extra, needle in (("options = {ipopt_options = {output_file = 'x.txt'}}", "output_file"),
                          ("options = {heuristic_options = {loopz = 2}}", "loopz"),
                          ("options = {tol = 0}", "tol"),
                          ("model = {preset = 'realistic', grip = -1}", "grip"),
                          ("model = {preset = 'fast'}", "unknown model preset 'fast'")):
        m = tmp_path / "m.toml"
        m.write_text(f'[[case]]\ncourse = "{course}"\nrider = "ecmi2009"\nmethod = "nlp"\n{extra}\n')
        with pytest.raises(InputError, match=needle):
            load_manifest(m)


# -- the demo course is package data --------------------------------------------------
def test_demo_course_is_package_data():
    from pacing.report import proxy_course

    course = proxy_course()
    assert course.n_segments == 1000 and (TRACKS / "ecmi2009-proxy.csv").resolve().is_file()


@pytest.mark.slow
def test_installed_wheel_runs_the_demo_outside_the_repo(tmp_path):
    """``pip install .`` then ``pacing demo`` in an empty folder: no path into the repository."""
    wheels = tmp_path / "wheels"
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps", "-w", str(wheels), str(ROOT)],
                   check=True)
    target = tmp_path / "site"
    (wheel,) = wheels.glob("pacing-*.whl")
    subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "--no-deps", "--target", str(target),
                    str(wheel)], check=True)
    empty = tmp_path / "empty"
    empty.mkdir()
    env = {"PYTHONPATH": str(target), "MPLBACKEND": "Agg", "PATH": "/usr/bin:/bin", "HOME": str(tmp_path)}
    out = subprocess.run([sys.executable, "-c", "import pacing, sys; assert 'site' in pacing.__file__, "
                          "pacing.__file__; from pacing.cli import main; sys.exit(main(['demo', '--out', 'demo-out', "
                          "'--loops', '1', '--quiet']))"], cwd=empty, env=env, capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert (empty / "demo-out" / "nlp" / "plan.csv").is_file()
    assert "1:29:10" in out.stdout


def test_the_ride_commands_options_are_fields_with_their_units():
    """calibrate, replay, profile, review (issue 17): every option a field that validates itself and round-trips,
    and every flag of theirs derived from one, saying its unit."""
    from pacing.calibrate import CalibrationOptions
    from pacing.pieces import PieceOptions
    from pacing.profile import ProfileOptions
    from pacing.review import ReviewOptions

    commands = {"calibrate": [CalibrationOptions], "replay": [PieceOptions, pacing.cleaning.CourseOptions, Model],
                "profile": [ProfileOptions], "review": [ReviewOptions]}
    sub = get_parser()._subparsers._group_actions[0].choices
    for command, classes in commands.items():
        parser = sub[command]
        for cls in classes:
            test_options_validate_themselves_and_round_trip(cls)
            for name, spec in cls.specs().items():
                flag = flag_of(name, spec)
                if not flag:
                    continue
                action = next(a for a in parser._actions if flag in a.option_strings)
                unit = spec.cli_unit or spec.unit
                if unit and unit != "-":
                    assert f"[{unit}]" in action.help.replace("%%", "%"), (command, flag, action.help)


_THREADS = """
import os
import numpy  # its OpenBLAS and threads come first: only the threads the solve adds are counted
from pacing.cli import main
before = len(os.listdir("/proc/self/task"))
main(["solve", {course!r}, "--method", "nlp", "--quiet"])
print(len(os.listdir("/proc/self/task")) - before)
"""
_BLAS_VARIABLES = ("OPENBLAS_NUM_THREADS", "GOTO_NUM_THREADS", "OMP_NUM_THREADS")


@pytest.mark.skipif(not Path("/proc/self/task").is_dir() or len(__import__("os").sched_getaffinity(0)) < 2,
                    reason="needs Linux's /proc and two cores to run on")
def test_the_cli_solves_with_one_blas_thread_unless_told_otherwise():
    """The CLI's IPOPT starts no BLAS threads of its own; OPENBLAS_NUM_THREADS given by the user wins."""
    import os

    def added(**env):
        base = {k: v for k, v in os.environ.items() if k not in _BLAS_VARIABLES}
        out = subprocess.run([sys.executable, "-c", _THREADS.format(course=str(TRACKS / "ecmi2009-proxy.csv"))],
                             env={**base, **env}, capture_output=True, text=True, timeout=120, check=True)
        return int(out.stdout.split()[-1])

    # CasADi's OpenBLAS, loaded by the first solve, starts threads of its own only when told to
    assert added() == added(OPENBLAS_NUM_THREADS="1") < added(OPENBLAS_NUM_THREADS="2")


def test_a_command_imports_only_its_own_module():
    """`get_parser(command)` registers the module of that command alone, and the table of modules and commands
    is what the modules register; a fresh interpreter running `solve` never imports calibrate's modules."""
    import subprocess
    import sys

    from pacing.cli import COMMANDS

    def names(parser):
        return list(parser._subparsers._group_actions[0].choices)

    every = [name for commands in COMMANDS.values() for name in commands]
    assert names(get_parser()) == every and names(get_parser("no such command")) == every
    for commands in COMMANDS.values():
        for name in commands:
            assert names(get_parser(name)) == list(commands)
    check = ("import sys, contextlib, io\nfrom pacing.cli import main\nwith contextlib.redirect_stdout(io.StringIO()):\n"
             "    try:\n        main(['solve', '--help'])\n    except SystemExit:\n        pass\n"
             "print(sorted(m for m in sys.modules if m.startswith(('pacing.calibrate', 'pacing.cli.calibrate'))))")
    out = subprocess.run([sys.executable, "-c", check], capture_output=True, text=True)
    assert out.returncode == 0 and out.stdout.strip() == "[]", out.stdout + out.stderr
