"""Rider parameters: the report's preset, TOML files, validation."""
from __future__ import annotations

import dataclasses

import pytest

from pacing import PRESETS, InputError, Rider, get_preset, load_rider


def test_ecmi2009_preset_is_the_reports_rider():
    # report, section 2: m = 80 kg, c_r = 0.003, rho = 1.2 kg/m^3, c_wA = 0.39 m^2,
    # g = 9.81 m/s^2; section 4: Pm = 1234 W, P0 = 435 W, A = 1.243e4 J
    r = get_preset("ecmi2009")
    assert (r.mass_kg, r.crr, r.rho_kg_m3, r.cda_m2, r.g_ms2) == (80.0, 0.003, 1.2, 0.39, 9.81)
    assert (r.pmax_w, r.cp_w, r.awc_j) == (1234.0, 435.0, 12430.0)
    assert r.name == "ecmi2009"
    assert r.drag_k == pytest.approx(1.2 * 0.39)  # the report's K = c_w rho A
    assert PRESETS["ecmi2009"] is r
    assert load_rider(None) is r and load_rider("ecmi2009") is r and load_rider(r) is r


def test_rider_is_frozen_and_replace_validates():
    r = get_preset("ecmi2009")
    with pytest.raises(dataclasses.FrozenInstanceError):
        r.mass_kg = 70.0
    assert r.replace(mass_kg=70.0).mass_kg == 70.0
    with pytest.raises(InputError, match=r"mass_kg must be in \[10, 300\] kg"):
        r.replace(mass_kg=-1.0)
    assert Rider(**{k: v for k, v in r.to_dict().items()}) == r


def test_unknown_preset():
    with pytest.raises(InputError, match=r"^unknown rider preset 'pro'; expected one of amateur-75kg-cp250, "
                                         r"calibrated-stuttgart, ecmi2009$"):
        get_preset("pro")
    with pytest.raises(InputError, match="unknown rider preset 'pro'"):
        load_rider("pro")


@pytest.mark.parametrize("changes, msg", [
    ({"cp_w": 1234.0}, r"critical power cp_w=1234 W must be below maximum power pmax_w=1234 W"),
    ({"cp_w": 1300.0}, r"critical power cp_w=1300 W must be below"),
    ({"mass_kg": -80.0}, r"mass_kg must be in \[10, 300\] kg, got -80.0"),
    ({"mass_kg": 0}, r"mass_kg must be in \[10, 300\] kg"),
    ({"mass_kg": 8000}, r"mass_kg must be in \[10, 300\] kg, got 8000"),
    ({"cda_m2": 0.0}, r"cda_m2 must be in \[0.05, 2\] m\^2"),
    ({"awc_j": -1.0}, r"awc_j must be in \[100, 200000\] J"),
    ({"crr": -0.001}, r"crr must be in \[0, 0.1\], got -0.001"),
    ({"rho_kg_m3": float("nan")}, r"rho_kg_m3 must be a finite number, got nan"),
    ({"rho_kg_m3": 1e-300}, r"rho_kg_m3 must be in \[0.3, 2\] kg/m\^3"),
    ({"g_ms2": 1e-300}, r"g_ms2 must be in \[1, 30\] m/s\^2"),
    ({"pmax_w": float("inf")}, r"pmax_w must be a finite number"),
    ({"mass_kg": "80"}, r"mass_kg must be a number, got '80'"),
    ({"mass_kg": True}, r"mass_kg must be a number, got True"),
])
def test_validation(changes, msg):
    with pytest.raises(InputError, match=msg):
        Rider(**changes)


def _toml(tmp_path, text, name="me.toml"):
    f = tmp_path / name
    f.write_text(text)
    return f


def test_toml_overrides_the_preset_base(tmp_path):
    f = _toml(tmp_path, 'preset = "ecmi2009"\nmass_kg = 72.5\ncp_w = 400\n')
    r = load_rider(str(f))
    assert r.mass_kg == 72.5 and r.cp_w == 400.0
    assert (r.crr, r.pmax_w, r.awc_j) == (0.003, 1234.0, 12430.0)  # the rest from the preset
    assert r.name == "me"  # the file's stem unless given
    assert Rider.from_toml(f) == r


def test_toml_without_preset_starts_from_ecmi2009(tmp_path):
    r = Rider.from_toml(_toml(tmp_path, 'name = "light"\nmass_kg = 60\n'))
    assert r == get_preset("ecmi2009").replace(mass_kg=60.0, name="light")


@pytest.mark.parametrize("text, msg", [
    ("mass = 70\n", r"me.toml: unknown rider field 'mass'; expected one of mass_kg, crr, cda_m2"),
    ("cp_w = 1234\n", r"me.toml: rider 'me': critical power cp_w=1234 W must be below maximum power"),
    ("pmax_w = 400\n", r"me.toml: rider 'me': critical power cp_w=435 W must be below maximum power pmax_w=400 W"),
    ("mass_kg = -80\n", r"me.toml: rider 'me': mass_kg must be in \[10, 300\] kg, got -80"),
    ("mass_kg = nan\n", r"me.toml: rider 'me': mass_kg must be a finite number, got nan"),
    ('mass_kg = "80"\n', r"me.toml: rider 'me': mass_kg must be a number"),
    ('preset = "pro"\n', r"me.toml: unknown rider preset 'pro'; expected one of amateur-75kg-cp250, "
                         r"calibrated-stuttgart, ecmi2009"),
    ("name = 3\n", r"me.toml: rider 3: name must be a string, got 3"),
    ("mass_kg = \n", r"me.toml: not a valid TOML rider file"),
    ("[rider]\nmass_kg = 70\n", r"me.toml: unknown rider field 'rider'"),
])
def test_toml_errors_name_the_file(tmp_path, text, msg):
    f = _toml(tmp_path, text)
    with pytest.raises(InputError, match=msg) as info:
        load_rider(str(f))
    assert str(f) in str(info.value) and "\n" not in str(info.value)


def test_toml_not_found_folder_and_binary(tmp_path):
    with pytest.raises(InputError, match=r"nope.toml: rider file not found$"):
        load_rider(str(tmp_path / "nope.toml"))
    (tmp_path / "dir.toml").mkdir()
    with pytest.raises(InputError, match=r"dir.toml: is a folder, not a rider file$"):
        load_rider(str(tmp_path / "dir.toml"))
    (tmp_path / "bin.toml").write_bytes(b"\xff\xfe\x00garbage")
    with pytest.raises(InputError, match=r"bin.toml: not a valid TOML rider file"):
        load_rider(str(tmp_path / "bin.toml"))
