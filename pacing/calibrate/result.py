"""`Calibration`: what a fit gives, for the terminal and for JSON."""
from __future__ import annotations

import math
from dataclasses import dataclass, field


@dataclass(frozen=True)
class Calibration:
    """The drag area and rolling coefficient fitted to a ride.

    Attributes
    ----------
    cda_m2 : float
        Drag area c_wA [m^2].
    crr : float
        Rolling-resistance coefficient [-].
    rms_m : float
        RMS of virtual minus recorded elevation over the samples used,
        after each window's offset [m].
    n_samples : int
        Samples in the windows used.
    n_windows : int
        Windows used (after trimming).
    cda_se_m2, crr_se, mass_se_kg : float
        Jackknife standard errors over the windows (leave one window out)
        [m^2], [-], [kg]; NaN with fewer than 3 windows, ``mass_se_kg`` 0
        when the mass was given.  The samples of a window are strongly
        correlated, so this is the honest spread, not the least-squares one.
    mass_kg : float
        Total mass [kg]: the one given, or the fitted one (``fit_mass``).
    mass_fitted : bool
        Whether `mass_kg` was fitted.
    efficiency : float
        Drivetrain efficiency assumed [-].
    rho_kg_m3 : float
        Mean air density over the samples used [kg/m^3].
    window_m : float
        Window length asked for [m].
    notes : tuple of str
        What was filtered, trimmed or at a bound.
    """

    cda_m2: float
    crr: float
    rms_m: float
    n_samples: int
    n_windows: int
    cda_se_m2: float
    crr_se: float
    mass_se_kg: float
    mass_kg: float
    mass_fitted: bool
    efficiency: float
    rho_kg_m3: float
    window_m: float
    notes: tuple = field(default=())

    def summary(self) -> dict:
        """Plain types, for JSON (NaN as None)."""
        def plain(v):
            if isinstance(v, tuple):
                return list(v)
            return None if isinstance(v, float) and not math.isfinite(v) else v

        return {k: plain(v) for k, v in self.__dict__.items()}

    def to_text(self, name: str = "ride") -> str:
        """A few lines for the terminal."""
        def pm(value, se, fmt):
            return f"{value:{fmt}}" + ("" if not math.isfinite(se) else f" +- {se:{fmt}}")

        mass = (f"{pm(self.mass_kg, self.mass_se_kg, '.1f')} kg (fitted: mass / power-meter scale)"
                if self.mass_fitted else f"{self.mass_kg:.1f} kg (given)")
        lines = [
            f"ride        {name}",
            f"mass        {mass}",
            f"CdA         {pm(self.cda_m2, self.cda_se_m2, '.4f')} m^2",
            f"Crr         {pm(self.crr, self.crr_se, '.5f')}",
            f"residual    {self.rms_m:.3f} m RMS (virtual - recorded elevation), {self.n_samples} samples "
            f"in {self.n_windows} windows of {self.window_m:g} m",
            f"air         {self.rho_kg_m3:.3f} kg/m^3 (mean), drivetrain efficiency {self.efficiency:g}",
        ]
        lines += [f"note        {n}" for n in self.notes]
        return "\n".join(lines)
