"""Paths the user gives that cannot be read or written: one line, exit status 2."""
from pacing.cli import main

from .conftest import TRACKS


def test_power_given_a_folder(tmp_path, capsys):
    assert main(["simulate", str(TRACKS / "ecmi2009-proxy.csv"), "--power", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and str(tmp_path) in err


def test_out_is_an_existing_file(tmp_path, capsys):
    target = tmp_path / "taken"
    target.write_text("keep me")
    assert main(["simulate", str(TRACKS / "ecmi2009-proxy.csv"), "--power", "300", "--out", str(target)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "taken" in err
    assert target.read_text() == "keep me"
