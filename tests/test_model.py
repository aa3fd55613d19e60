"""The model extensions against independent values (pacing.model, pacing.dynamics)."""
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from pacing import Course, get_preset, simulate
from pacing.fatigue import wbal_exertion
from pacing.model import Model, air_density, turn_radius_m, wind_components
from pacing.solvers.nlp import solve as nlp


@pytest.fixture
def rider():
    return get_preset("ecmi2009")


def flat(length_m=2000.0, n=200, z=0.0):
    x = np.linspace(0, length_m, n + 1)
    return Course.from_profile(x, np.full_like(x, z), name="flat")


def test_report_model_is_the_default(proxy, rider):
    a = simulate(proxy, rider, 435.0)
    b = simulate(proxy, rider, 435.0, model=Model())
    assert a.total_time_s == b.total_time_s
    assert Model().is_report and not Model.realistic().is_report


def test_air_density_matches_the_standard_atmosphere_table():
    # ISO 2533 / US Standard Atmosphere 1976 densities [kg/m^3]; table values to 4 digits
    for z, rho in ((0, 1.2250), (1000, 1.1117), (2000, 1.0066), (3000, 0.9093)):
        assert air_density(z) == pytest.approx(rho, abs=6e-4)
    # ideal gas at the reference: p / (R T)
    assert air_density(500, temperature_c=20, pressure_pa=95000, reference_m=500) == pytest.approx(
        95000 / (287.05287 * 293.15), rel=1e-12)


def test_efficiency_is_power_times_eta(proxy, rider):
    a = simulate(proxy, rider, 400.0, model=Model(efficiency=0.9))
    b = simulate(proxy, rider, 360.0)
    np.testing.assert_allclose(a.speed_ms, b.speed_ms, rtol=1e-12)


def test_headwind_speed_solves_the_airspeed_cubic(rider):
    # no crosswind: P = m g c_r v + 1/2 rho cda (v + w)^2 v, an independent cubic
    course = flat()
    w, power = 5.0, 300.0
    model = Model(wind_speed_ms=w, wind_from_deg=90.0)  # the course runs east: wind from the east is a headwind
    v = simulate(course, rider, power, model=model).speed_ms[0]
    k = 0.5 * rider.rho_kg_m3 * rider.cda_m2
    roots = np.roots([k, 2 * k * w, k * w * w + rider.mass_kg * rider.g_ms2 * rider.crr, -power])
    expected = max(r.real for r in roots if abs(r.imag) < 1e-9)
    assert v == pytest.approx(expected, rel=1e-6)  # the air speed floor of 1e-3 m/s moves it by < 1e-8


def test_crosswind_adds_drag_through_the_air_speed(rider):
    head, cross = wind_components(np.deg2rad([0.0]), 4.0, 90.0)
    assert head[0] == pytest.approx(0.0, abs=1e-12) and cross[0] == pytest.approx(4.0)
    course = flat()
    calm = simulate(course, rider, 300.0).speed_ms[0]
    side = simulate(course, rider, 300.0, model=Model(wind_speed_ms=4.0, wind_from_deg=0.0)).speed_ms[0]
    assert side < calm  # the course runs east, the wind blows from the north


def test_turn_radius_of_a_circle():
    r = 40.0
    a = np.linspace(0, np.pi, 200)
    course = Course(r * np.cos(a), r * np.sin(a), np.zeros_like(a), name="arc")
    chord = 2 * r * np.sin(a[1] / 2)
    radius = turn_radius_m(course, window_m=8 * chord)
    # with the window a whole number of chords the three points lie on the circle: exact
    np.testing.assert_allclose(radius[8:-8], r, rtol=1e-9)
    # between vertices the points lie on chords, up to a sagitta chord^2 / (8 r) inside the circle,
    # against a triangle height of about w^2 / (2 r): a relative error below chord^2 / (2 w^2)
    w = 5.0
    assert np.allclose(turn_radius_m(course, window_m=w)[10:-10], r, rtol=chord**2 / (2 * w**2))


def test_inertia_converges_to_the_ode(rider):
    # standing start on the flat at constant power: m v dv/dx = P / v - F(v)
    course = flat(1000.0, 2000)
    model = Model(inertia=True, start_speed_ms=0.0)
    result = simulate(course, rider, 400.0, model=model)
    k = 0.5 * rider.rho_kg_m3 * rider.cda_m2
    crr = rider.mass_kg * rider.g_ms2 * rider.crr

    def rhs(t, y):  # y = (x, v) in time
        v = max(y[1], 1e-9)
        return [v, (400.0 / v - crr - k * v * v) / rider.mass_kg]

    # the first instants at v ~ 0 are singular in P / v; start from the exact energy solution at tiny v
    v0 = 0.05
    t0 = rider.mass_kg * v0**2 / (2 * 400.0)
    hit = lambda t, y: y[0] - 1000.0  # noqa: E731
    hit.terminal = True
    sol = solve_ivp(rhs, (t0, 500.0), [rider.mass_kg * v0**3 / (3 * 400.0), v0], events=hit, rtol=1e-10, atol=1e-10)
    t_ode = sol.t_events[0][0]
    # mean-speed scheme on 0.5 m segments: second order in the segment length
    assert result.total_time_s == pytest.approx(t_ode, rel=2e-3)


def test_inertia_at_steady_speed_is_the_report(rider):
    course = flat(5000.0, 100)
    v = simulate(course, rider, 300.0).speed_ms[0]
    rolling = simulate(course, rider, 300.0, model=Model(inertia=True, start_speed_ms=v))
    np.testing.assert_allclose(rolling.speed_ms, v, rtol=1e-10)


def test_wbal_matches_fine_integration_of_the_differential_model(rider):
    rng = np.random.default_rng(3)
    power = rng.uniform(250, 600, 40)
    time_s = rng.uniform(5, 60, 40)
    exact = wbal_exertion(power, time_s, cp_w=rider.cp_w, awc_j=rider.awc_j)
    # explicit Euler of dE/dt = (P-CP)/W' above CP, -(CP-P) E / W' below, 1 ms steps
    e, out = 0.0, []
    for p, t in zip(power, time_s):
        steps = int(round(t / 1e-3))
        dt = t / steps
        for _ in range(steps):
            e += dt * ((p - rider.cp_w) / rider.awc_j if p > rider.cp_w else -(rider.cp_w - p) * e / rider.awc_j)
        out.append(e)
    np.testing.assert_allclose(exact, out, atol=1e-5)


@pytest.mark.parametrize("model", [Model(fatigue="wbal"), Model(inertia=True), Model(grip=0.6, max_speed_ms=15.0),
                                   Model(wind_speed_ms=4.0, wind_from_deg=200.0), Model.realistic()],
                         ids=["wbal", "inertia", "braking", "wind", "realistic"])
def test_nlp_with_extensions_is_feasible_and_beats_constant(proxy, rider, model):
    result = nlp(proxy, rider, model=model)
    assert result.success, result.message
    assert result.max_exertion <= 1 + 1e-6
    # certified: the report's model, and without wind and W'bal the convex (t, W, q, E) program (docs/model.md)
    convex = model.inertia and not model.has_wind and model.fatigue == "cp3"
    assert result.extras["certified_global"] is convex
    constant = simulate(proxy, rider, rider.cp_w, model=model)
    assert result.total_time_s < constant.total_time_s
    if model.has_speed_limit:
        limit = result.series["speed_limit_ms"]
        assert np.all(result.speed_ms <= limit * (1 + 1e-6))


def test_wbal_relaxation_is_exact_on_the_plan(proxy, rider):
    # the NLP's relaxed exertion bounds the true W'bal exertion of its plan, and the plan uses it all
    result = nlp(proxy, rider, model=Model(fatigue="wbal"))
    true = wbal_exertion(result.power_w, result.time_s, cp_w=rider.cp_w, awc_j=rider.awc_j)
    assert true.max() <= 1 + 1e-6
    assert true.max() > 0.999  # an optimal plan empties W'


def test_bad_model_options_fail_loudly():
    from pacing.errors import InputError

    with pytest.raises(InputError, match="fatigue"):
        Model(fatigue="nope")
    with pytest.raises(InputError, match="efficiency"):
        Model(efficiency=1.5)
    with pytest.raises(InputError, match="grip"):
        Model(grip=-1)


@pytest.mark.parametrize("track", sorted(p.name for p in __import__("pathlib").Path(__file__).resolve().parents[1]
                                         .joinpath("tracks").iterdir()
                                         if p.suffix in (".csv", ".gpx", ".tcx", ".fit", ".gz")))
def test_realistic_preset_solves_every_bundled_course(track, capsys):
    from pacing.cli import main

    from .conftest import TRACKS

    rider = "ecmi2009" if track.startswith("ecmi2009") else str(TRACKS / "riders" / "amateur-75kg-cp250.toml")
    assert main(["solve", str(TRACKS / track), "--preset", "realistic", "--rider", rider, "--json"]) == 0
    import json

    summary = json.loads(capsys.readouterr().out)
    assert summary["success"] and summary["max_exertion"] <= 1 + 1e-6 and summary["model"] == "realistic"


def test_a_preset_with_its_own_values_keeps_its_name():
    """The web form sends every model field: at the preset's values the summary still says "report"."""
    from pacing.model import make_model

    assert make_model("report", fatigue="cp3", inertia=False, wind_speed_ms=0.0).name == "report"
    assert make_model("report", inertia=True).name == "custom"
    assert make_model("realistic", fatigue="cp3").name == "realistic"
    assert make_model("report", inertia=True, name="mine").name == "mine"
