from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
TRACKS = ROOT / "tracks"
#: real course files of the steering repo; absent on a user's fresh clone
SHARED_REAL = ROOT.parent / "shared" / "tracks" / "real"


@pytest.fixture
def proxy():
    from pacing import read_course

    return read_course(TRACKS / "ecmi2009-proxy.csv")


@pytest.fixture
def rider():
    from pacing import get_preset

    return get_preset("ecmi2009")


def shared_real(name: str) -> Path:
    """A file of ../shared/tracks/real, or skip the test with the reason."""
    path = SHARED_REAL / name
    if not path.exists():
        pytest.skip(f"{path} is not present (only the project's CI and developers have ../shared)")
    return path
