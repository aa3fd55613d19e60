"""Rider, bicycle and fatigue parameters.

A `Rider` is a frozen dataclass; presets are named after their source.  The
field names are the keys of a rider TOML file (``--rider FILE.toml``)::

    preset = "ecmi2009"   # optional: start from a preset
    mass_kg = 75.0
    cp_w = 400.0

`resolve_rider` is the one way from what a user writes (a preset name, a
TOML file, a table of fields, a `Rider`) to a `Rider`; the CLI, batch
manifests and the web form all go through it.

Each field has physical bounds (`Rider` refuses a value outside them):
they are wide enough for any human on any bicycle on Earth and narrow
enough that a typo (a mass of 8000 kg, an air density of 1e-300) is an
error instead of a plan.

References
----------
.. [1] ECMI Modelling Week 2009, group 10, "How to finish a cycling race in
   shortest possible time?", sections 2 and 4.
.. [2] S. Gordon, "Optimising distribution of power during a cycling time
   trial", Sports Engineering 8(2), 81-90, 2005.
"""
from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from .errors import InputError
from .limits import MAX_POWER_W
from .options import Options, option


@dataclass(frozen=True)
class Rider(Options):
    """Rider and bicycle: physics and fatigue parameters.

    Parameters
    ----------
    mass_kg : float
        Total mass of rider and bicycle [kg], 10-300.
    crr : float
        Rolling-resistance coefficient [-], 0-0.1.
    cda_m2 : float
        Drag area c_w A [m^2], 0.05-2.
    rho_kg_m3 : float
        Air density [kg/m^3], 0.3-2 (used with constant air density).
    g_ms2 : float
        Gravitational acceleration [m/s^2], 1-30.
    pmax_w : float
        Maximum power Pm of the three-parameter critical-power model [W], 50-5000.
    cp_w : float
        Critical power P0 [W], 10-3000, below `pmax_w`.
    awc_j : float
        Anaerobic work capacity A (W') [J], 100-200,000.
    name : str
        A label for tables and plots.
    """

    label = "rider field"

    mass_kg: float = option(80.0, "total mass of rider and bicycle", unit="kg", low=10, high=300,
                            label="Mass, rider and bike")
    crr: float = option(0.003, "rolling-resistance coefficient (0.003 on good tyres and tarmac)", unit="-",
                        low=0, high=0.1, label="Rolling resistance c_r")
    cda_m2: float = option(0.39, "drag area c_wA (0.25 on a time-trial bike, 0.4 upright)", unit="m^2",
                           low=0.05, high=2.0, label="Drag area c_wA")
    rho_kg_m3: float = option(1.2, "air density (1.2 at sea level, 20 C)", unit="kg/m^3", low=0.3, high=2.0,
                              label="Air density rho")
    g_ms2: float = option(9.81, "gravitational acceleration", unit="m/s^2", low=1.0, high=30.0, label="Gravity g")
    pmax_w: float = option(1234.0, "maximum power Pm of the three-parameter model (above CP)", unit="W",
                           low=50, high=MAX_POWER_W, label="Maximum power Pm")
    cp_w: float = option(435.0, "critical power P0: sustainable without fatigue", unit="W", low=10, high=3000,
                         label="Critical power P0")
    awc_j: float = option(1.243e4, "anaerobic work capacity A (W'): energy above P0 before exhaustion", unit="J",
                          low=100, high=200_000, label="Anaerobic work capacity A (W')")
    name: str = option("custom", "a label for tables and plots", flag="", label="Name")

    def _name_of(self, key: str) -> str:
        return f"rider {self.name!r}: {key}"

    def _check(self) -> None:
        if self.cp_w >= self.pmax_w:
            raise InputError(
                f"rider {self.name!r}: critical power cp_w={self.cp_w:g} W must be below "
                f"maximum power pmax_w={self.pmax_w:g} W"
            )

    @property
    def drag_k(self) -> float:
        """The report's K = c_w rho A [kg/m]; aerodynamic force is K/2 v^2."""
        return self.rho_kg_m3 * self.cda_m2

    def physics(self) -> dict:
        """The fields of `pacing.physics.speed_from_power`."""
        return {"mass_kg": self.mass_kg, "crr": self.crr, "cda_m2": self.cda_m2, "rho_kg_m3": self.rho_kg_m3,
                "g_ms2": self.g_ms2}

    @classmethod
    def from_dict(cls, data: dict, source: str = "rider", base_dir: Path | None = None) -> "Rider":
        """Build from a mapping of field names; ``preset`` or ``file`` names the rider to start from."""
        return resolve_rider(dict(data), base_dir=base_dir, where=source)

    def to_toml(self, header: str = "", comments: dict | None = None) -> str:
        """The rider as a TOML file `from_toml` reads back: every field, each with its unit and a comment.

        `header` goes first as comment lines; `comments` adds a note after
        a field's value (where it came from, its uncertainty).
        """
        comments = comments or {}
        lines = [f"# {line}".rstrip() for line in header.splitlines()] if header else []
        specs = self.specs()
        for name, spec in specs.items():
            value = getattr(self, name)
            text = json.dumps(value) if isinstance(value, str) else repr(float(value))  # a TOML basic string
            note = comments.get(name) or spec.help
            unit = f" [{spec.unit}]" if spec.unit and spec.unit != "-" else (" [-]" if spec.unit == "-" else "")
            lines.append(f"{name} = {text}".ljust(23) + f" # {note}{unit}")
        return "\n".join(lines) + "\n"

    @classmethod
    def from_toml(cls, path: str | Path) -> "Rider":
        """Read a rider TOML file whose keys are the field names (and optionally ``preset``)."""
        from .io import read_toml

        path = Path(path)
        data = read_toml(path, "rider file")
        if "file" in data:
            raise InputError(f"{path}: a rider file cannot name another file; use preset = \"NAME\"")
        data.setdefault("name", path.stem)
        return resolve_rider(data, base_dir=path.parent, where=str(path))


#: Presets named after their source.  ``ecmi2009`` is the report's rider [1]_:
#: m = 80 kg, c_r = 0.003, rho = 1.2 kg/m^3, c_wA = 0.39 m^2, g = 9.81 m/s^2,
#: Pm = 1234 W, P0 = 435 W, A = 1.243e4 J (the report's "advanced" rider).
#: The others are the bundled rider files (``pacing/data/riders``, linked from
#: ``tracks/riders``): ``amateur-75kg-cp250`` and ``calibrated-stuttgart``.
PRESETS: dict[str, Rider] = {"ecmi2009": Rider(name="ecmi2009")}


def get_preset(name: str) -> Rider:
    """Return the preset rider called `name`."""
    try:
        return PRESETS[name]
    except (KeyError, TypeError):
        raise InputError(f"unknown rider preset {name!r}; expected one of {', '.join(sorted(PRESETS))}") from None


def resolve_rider(spec, *, base_dir: str | Path | None = None, where: str = "rider") -> Rider:
    """The `Rider` a user means.

    Parameters
    ----------
    spec : Rider, str, Path, mapping or None
        A `Rider`; a preset name (`PRESETS`); a TOML file; or a mapping of
        field names, optionally with ``preset = NAME`` or ``file = PATH``
        to start from (default: ``ecmi2009``) and ``name``.  None:
        ``ecmi2009``.
    base_dir : path, optional
        Where a relative file name is looked up (a manifest's folder).
    where : str
        Named in error messages.

    Raises
    ------
    InputError
        One line: unknown preset, missing or bad file, unknown field, a
        value out of bounds, CP not below Pm.
    """
    if spec is None:
        return PRESETS["ecmi2009"]
    if isinstance(spec, Rider):
        return spec
    if isinstance(spec, (str, Path)):
        text = str(spec)
        if text in PRESETS:
            return PRESETS[text]
        path = Path(base_dir) / text if base_dir is not None and not Path(text).is_absolute() else Path(text)
        if text.endswith(".toml") or path.exists():
            return Rider.from_toml(path)
        raise InputError(f"{where}: unknown rider preset {text!r}; expected one of "
                         f"{', '.join(sorted(PRESETS))} or a .toml file")
    if not isinstance(spec, dict):
        raise InputError(f"{where}: a rider is a preset name, a TOML file or a table, got {spec!r}")
    data = dict(spec)
    if "preset" in data and "file" in data:
        raise InputError(f"{where}: give preset or file, not both")
    start = data.pop("preset", None) or data.pop("file", None)
    if start is not None and not isinstance(start, str):
        raise InputError(f"{where}: preset and file are strings, got {start!r}")
    if start is not None and start not in PRESETS and "preset" in spec:
        raise InputError(f"{where}: unknown rider preset {start!r}; expected one of {', '.join(sorted(PRESETS))}")
    base = resolve_rider(start, base_dir=base_dir, where=where) if start is not None else PRESETS["ecmi2009"]
    Rider.check_keys(data, where)
    if "name" not in data and data:
        changed = ",".join(f"{k}={v:.12g}" if isinstance(v, (int, float)) else f"{k}={v}" for k, v in data.items())
        data["name"] = f"{base.name}[{changed}]"
    try:
        return dataclasses.replace(base, **data)
    except InputError as exc:
        raise InputError(f"{where}: {exc}") from None


def load_rider(spec) -> Rider:
    """Alias of `resolve_rider` (kept for notebooks written against pacing 0.1)."""
    return resolve_rider(spec)


def _bundled() -> dict[str, Rider]:
    """The rider files of the package data, by file stem."""
    out = {}
    folder = resources.files("pacing") / "data" / "riders"
    for entry in sorted(folder.iterdir(), key=lambda e: e.name):
        if entry.name.endswith(".toml"):
            with resources.as_file(entry) as path:
                out[path.stem] = Rider.from_toml(path)
    return out


PRESETS.update(_bundled())
