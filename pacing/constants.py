"""Published constants, each with its source: the one home for them.

References
----------
.. [1] J. C. Martin, D. L. Milliken, J. E. Cobb, K. L. McFadden, A. R.
   Coggan, "Validation of a mathematical model for road cycling power",
   J. Appl. Biomech. 14, 276-291, 1998.
.. [2] ISO 2533:1975, Standard Atmosphere.
"""
from __future__ import annotations

# -- Martin et al. 1998 [1] --------------------------------------------------
#: Drivetrain efficiency of a clean chain drive, power at the wheel over power at the crank [-].
DRIVETRAIN_EFFICIENCY = 0.976
#: Moment of inertia of both wheels together [kg m^2].
WHEEL_INERTIA_KG_M2 = 0.14
#: Tyre radius of a 700c road wheel [m].
WHEEL_RADIUS_M = 0.311
#: The wheels' moment of inertia as an equivalent mass, I / r^2 [kg] (1.45 kg).
WHEEL_MASS_EQUIVALENT_KG = WHEEL_INERTIA_KG_M2 / WHEEL_RADIUS_M**2

# -- International Standard Atmosphere, troposphere [2] -----------------------
R_DRY_AIR = 287.05287     #: specific gas constant of dry air [J/(kg K)]
LAPSE_RATE_K_M = 0.0065   #: temperature lapse rate [K/m]
ISA_T0_K = 288.15         #: sea-level temperature [K]
ISA_P0_PA = 101325.0      #: sea-level pressure [Pa]
G0_MS2 = 9.80665          #: standard gravity [m/s^2]
MOLAR_MASS_AIR = 0.0289644  #: molar mass of dry air [kg/mol]
R_UNIVERSAL = 8.31446     #: universal gas constant [J/(mol K)]
