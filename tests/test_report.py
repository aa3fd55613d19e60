"""The report's constant-power timings (section 3) on the calibrated proxy."""
import pytest

from pacing import read_course, get_preset, simulate

from .conftest import TRACKS

REPORT = {550: 1 * 3600 + 19 * 60 + 5, 435: 1 * 3600 + 29 * 60 + 10, 300: 1 * 3600 + 49 * 60 + 50}


@pytest.mark.parametrize("power_w, time_s", REPORT.items())
def test_constant_power_timings_match_report(power_w, time_s):
    course = read_course(TRACKS / "ecmi2009-proxy.csv")
    result = simulate(course, get_preset("ecmi2009"), power_w)
    # the report gives whole seconds; the proxy is calibrated to them
    assert abs(result.total_time_s - time_s) <= 1.0


def test_proxy_shape_is_consistent_with_report():
    course = read_course(TRACKS / "ecmi2009-proxy.csv")
    assert 900 <= course.n_segments <= 1100
    assert 50_000 < course.length_m < 58_000  # 37 km/h over 1:28:05 is ~54 km
    top = simulate(course, get_preset("ecmi2009"), 435).speed_ms.max() * 3.6
    assert 85 < top < 110  # "up to 100 km/h"
