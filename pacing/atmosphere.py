"""Air density from altitude: the barometric formula of the standard atmosphere.

References
----------
.. [1] ISO 2533:1975, Standard Atmosphere (troposphere, linear lapse rate).
"""
from __future__ import annotations

import numpy as np

from .constants import G0_MS2, ISA_P0_PA, ISA_T0_K, LAPSE_RATE_K_M, MOLAR_MASS_AIR, R_DRY_AIR, R_UNIVERSAL


def air_density(elevation_m, *, temperature_c=None, pressure_pa=None, reference_m=0.0):
    """Air density [kg/m^3] at `elevation_m` [m] by the barometric formula.

    Temperature [deg C] and pressure [Pa] are given at `reference_m` [m];
    where absent, the International Standard Atmosphere's values there.
    Dry air, troposphere (linear lapse rate 6.5 K/km): 1.225 kg/m^3 at sea
    level, 1.007 at 2000 m.
    """
    exponent = G0_MS2 * MOLAR_MASS_AIR / (R_UNIVERSAL * LAPSE_RATE_K_M)
    t_ref = ISA_T0_K - LAPSE_RATE_K_M * reference_m if temperature_c is None else temperature_c + 273.15
    p_ref = (ISA_P0_PA * (1 - LAPSE_RATE_K_M * reference_m / ISA_T0_K) ** exponent if pressure_pa is None
             else pressure_pa)
    t = t_ref - LAPSE_RATE_K_M * (np.asarray(elevation_m, dtype=float) - reference_m)
    p = p_ref * (t / t_ref) ** exponent
    return p / (R_DRY_AIR * t)
