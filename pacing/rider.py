"""Rider, bicycle and fatigue parameters.

A `Rider` is a frozen dataclass; presets are named after their source.  The
field names are the keys of a rider TOML file (``--rider FILE.toml``)::

    preset = "ecmi2009"   # optional: start from a preset
    mass_kg = 75.0
    cp_w = 400.0

References
----------
.. [1] ECMI Modelling Week 2009, group 10, "How to finish a cycling race in
   shortest possible time?", sections 2 and 4.
.. [2] S. Gordon, "Optimising distribution of power during a cycling time
   trial", Sports Engineering 8(2), 81-90, 2005.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, fields
from pathlib import Path

from .errors import InputError


@dataclass(frozen=True)
class Rider:
    """Rider and bicycle: physics and fatigue parameters.

    Parameters
    ----------
    mass_kg : float
        Total mass of rider and bicycle [kg].
    crr : float
        Rolling-resistance coefficient [-].
    cda_m2 : float
        Drag area c_w A [m^2].
    rho_kg_m3 : float
        Air density [kg/m^3].
    g_ms2 : float
        Gravitational acceleration [m/s^2].
    pmax_w : float
        Maximum power Pm of the three-parameter critical-power model [W].
    cp_w : float
        Critical power P0 [W].
    awc_j : float
        Anaerobic work capacity A (W') [J].
    name : str
        A label for tables and plots.
    """

    mass_kg: float = 80.0
    crr: float = 0.003
    cda_m2: float = 0.39
    rho_kg_m3: float = 1.2
    g_ms2: float = 9.81
    pmax_w: float = 1234.0
    cp_w: float = 435.0
    awc_j: float = 1.243e4
    name: str = "custom"

    def __post_init__(self):
        for f in fields(self):
            if f.name == "name":
                continue
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise InputError(f"rider {self.name!r}: {f.name} must be a number, got {value!r}")
            if not math.isfinite(value):
                raise InputError(f"rider {self.name!r}: {f.name} must be finite, got {value!r}")
        positive = ("mass_kg", "cda_m2", "rho_kg_m3", "g_ms2", "pmax_w", "cp_w", "awc_j")
        for key in positive:
            if getattr(self, key) <= 0:
                raise InputError(f"rider {self.name!r}: {key} must be positive, got {getattr(self, key)!r}")
        if self.crr < 0:
            raise InputError(f"rider {self.name!r}: crr must be non-negative, got {self.crr!r}")
        if self.cp_w >= self.pmax_w:
            raise InputError(
                f"rider {self.name!r}: critical power cp_w={self.cp_w:g} W must be below "
                f"maximum power pmax_w={self.pmax_w:g} W"
            )

    @property
    def drag_k(self) -> float:
        """The report's K = c_w rho A [kg/m]; aerodynamic force is K/2 v^2."""
        return self.rho_kg_m3 * self.cda_m2

    def replace(self, **changes) -> "Rider":
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict, source: str = "rider") -> "Rider":
        """Build from a mapping of field names; ``preset`` names a base preset."""
        data = dict(data)
        base = PRESETS["ecmi2009"]
        if "preset" in data:
            preset = data.pop("preset")
            if not isinstance(preset, str) or preset not in PRESETS:
                raise InputError(
                    f"{source}: unknown rider preset {preset!r}; expected one of {', '.join(sorted(PRESETS))}"
                )
            base = PRESETS[preset]
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise InputError(
                f"{source}: unknown rider field(s) {', '.join(unknown)}; expected some of {', '.join(sorted(known))}"
            )
        if "name" not in data:
            data["name"] = Path(source).stem if source != "rider" else base.name
        if not isinstance(data["name"], str):
            raise InputError(f"{source}: name must be a string, got {data['name']!r}")
        try:
            return dataclasses.replace(base, **data)
        except InputError as exc:
            if source == "rider":
                raise
            raise InputError(f"{source}: {exc}") from None

    @classmethod
    def from_toml(cls, path: str | Path) -> "Rider":
        """Read a rider TOML file whose keys are the field names."""
        from .io import read_toml

        path = Path(path)
        data = read_toml(path, "rider file")
        return cls.from_dict(data, source=str(path))


#: Presets named after their source.  ``ecmi2009`` is the report's rider [1]_:
#: m = 80 kg, c_r = 0.003, rho = 1.2 kg/m^3, c_wA = 0.39 m^2, g = 9.81 m/s^2,
#: Pm = 1234 W, P0 = 435 W, A = 1.243e4 J (the report's "advanced" rider).
PRESETS: dict[str, Rider] = {
    "ecmi2009": Rider(name="ecmi2009"),
}


def get_preset(name: str) -> Rider:
    """Return the preset rider called `name`."""
    try:
        return PRESETS[name]
    except KeyError:
        raise InputError(f"unknown rider preset {name!r}; expected one of {', '.join(sorted(PRESETS))}") from None


def load_rider(spec: str | Path | Rider | None) -> Rider:
    """A rider from a preset name, a TOML path, or a Rider (None: ``ecmi2009``)."""
    if spec is None:
        return PRESETS["ecmi2009"]
    if isinstance(spec, Rider):
        return spec
    text = str(spec)
    if text in PRESETS:
        return PRESETS[text]
    if text.endswith(".toml") or Path(text).exists():
        return Rider.from_toml(text)
    return get_preset(text)
