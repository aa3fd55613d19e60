"""Rider calibration: drag area and rolling coefficient from a ride with power.

Robert Chung's virtual-elevation method [1]_.  Over a time step the energy
balance of rider and bicycle (Martin et al. [2]_; the package's
``P = m g (c_r + s) v + 1/2 rho c_wA v^3`` plus kinetic energy) is::

    eta P dt = m g dh + d(1/2 m_eff v^2) + 1/2 rho c_wA v^3 dt + c_r m g v dt

so the rise ``dh`` that balances the measured power at each step is::

    dh = [eta P dt - d(1/2 m_eff v^2) - 1/2 rho c_wA v^3 dt] / (m g) - c_r v dt

Summed from a start it is the *virtual elevation*: the road profile the
ride would have had if the guessed c_wA and c_r were the rider's.  With the
right values it lies on the recorded elevation; with too large a c_wA it
falls away wherever the rider is fast, with too large a c_r it falls away
in proportion to the distance ridden.  `fit_cda_crr` chooses them, with the
mass / power scale and the wind, by least squares between the virtual and
the recorded profile, in two stages (`pacing.calibrate.fit`): the ride
alone, whose jackknife says what the ride determines and what it
confounds; then the ride with what is known before (priors), which is the
answer.  Every fit carries its warnings (`pacing.calibrate.checks`) and,
for a ride with positions, a held-out check: each half fitted alone, the
other half replayed from its recorded power (`pacing.replay`).

The package: `options` (`CalibrationOptions`, the one home of every
default), `steps` (the steps used and the energy columns), `problem` (the
unknowns, residual and Jacobian), `fit` (the two stages), `checks`
(warnings, held-out check), `result` (`Calibration`), `calibration`
(`fit_cda_crr`), `text` (the terminal's view).

What is fitted, and why so
--------------------------
* **Windows, each with its own offset.**  Chung's protocol rides laps of a
  loop and pins every lap to the same height.  The rides we have are road
  rides, one lap each, with barometric drift (weather moves a barometer by
  metres per hour) and winds that change with every turn of the road, so
  the profile is cut into windows of about `window_m` (default 1 km) and
  each window's virtual profile gets a free offset: an error of the energy
  balance (a gust, a brake the filters missed) then stops at the window's
  end instead of shifting everything after it.  Only an offset, no linear
  trend: a trend in distance is exactly what c_r does, so detrending would
  leave c_r undetermined; for the same reason a drift of the altimeter of
  D m/h biases c_r by about ``D / (3600 v)`` (0.0002 for 5 m/h at 7 m/s),
  whatever the window.  Longer windows hold more speed variation, which is
  what tells c_wA (``v^3``) from c_r (``v``), but fewer of them survive the
  filters whole; `docs/model.md` shows the fits at 1, 2 and 4 km.
* **Least squares, then trimmed.**  ``dh`` is linear in c_wA and c_r (and
  in 1/m), the offsets are eliminated by centring each window, and
  `scipy.optimize.least_squares` solves the small problem inside bounds.
  Windows whose residual RMS is more than `trim` times the median are then
  dropped and the fit repeated (a few rounds): these are the windows with
  braking, drafting or a gust, which least squares would otherwise let
  bend both values.
* **Kinetic energy as a difference of squares**, not ``m a v dt`` from a
  differentiated speed: it telescopes, so within a window only its end
  speeds count and speed noise is not amplified.
* **The mass.**  Only ``eta P / m``, ``c_wA / m`` and c_r enter the
  balance.  On a climb a mass too small by 10 % raises c_r by about 10 %
  of the grade (0.006 on 6 %), so the c_r of a hilly ride is only as good
  as the mass.  The mass is therefore an unknown with a prior: what is
  fitted is ``m / (eta k)``, with k the power meter's scale error, about
  the given mass with the uncertainties of the mass (`mass_sd_kg`) and of
  the meter (`power_scale_sd`) added in quadrature, since a ride can never
  tell the two apart.  c_r is free of both, and c_wA comes with the same
  factor, so that the fitted triple reproduces the ride's speeds from that
  power meter's watts.  ``fit_mass=True`` drops the prior; a mass and a
  meter known exactly (both spreads 0) leave the mass out.
* **The wind** (`wind`): none, a constant wind (its east and north
  components, prior spread `wind_sd_ms` about calm), or that plus a
  headwind per heading sector (shelter, a wind that turns; prior spread
  `sector_sd_ms` about the constant wind).  The drag of each step then
  uses the air speed along and across the direction of travel, taken from
  the positions over 20 m (`pacing.calibrate.steps.HEADING_BASE_M`).  A
  constant wind is what turns the Austin ride from a c_wA at its lower
  bound into a rider; it is determined only where the ride turns (laps,
  out-and-back), and the warnings say when it is not.
* **Crr's prior** from the tyre (`tyre`: race, training, gravel) and the
  surface (`surface`: smooth, road, rough, gravel): the tyre's casing
  losses times the surface's factor, with a relative spread of 35 %
  (`pacing.calibrate.options.TYRE_CRR`, `SURFACE_FACTOR`).  Where the ride
  fixes Crr, the prior hardly moves it; where the ride confounds it with
  c_wA or the mass, the prior decides, and the warning says so.
* **The cornering grip** (`ride_grip`, on by default) is not part of the
  energy balance: it is read off the ride's turns (`pacing.cornering`:
  the 90th percentile of v^2 / (g r) over the turns, where the rider
  slowed for at least five) and is what `Calibration.model` replays with,
  so that a rider who takes junctions at 0.3 g is not replayed at the
  tyres' 0.6.  Each half of the held-out check reads its own.

Steps left out
--------------
A step (from one sample to the next) is used only when both its samples
have a time, distance, elevation, speed and power, and (the defaults are
those of `CalibrationOptions`)

* it is no longer than `max_dt_s` (default: 4 times the ride's median
  step, at least 5 s): a longer one is a pause or a lost signal;
* its mean speed is at least `min_speed_ms` (default 2.5 m/s): slower the
  power meter's noise and the wobble dominate, and zero speed is a stop;
* power is at most `max_power_w` (default 2000 W) at both ends (spikes);
* power is at least `min_power_w` (default 20 W) at both ends: a coasting
  rider is mostly descending and often braking, energy the model cannot
  see (it is one-sided: braking only ever lifts the virtual profile), and
  a power meter's "no pedalling" value is often held stale for minutes;
* the acceleration is within +-`max_accel_ms2` (default 2 m/s^2): harder
  braking than that, or a speed spike;
* the elevation changes by at most `max_grade` (default 0.3) of the step's
  length plus 0.5 m (the altimeter's jitter): more is an altimeter spike.

A left-out step ends a run of steps; a window never spans one, and runs
shorter than a quarter window are not used.

Speed: the device's speed where the ride has one, scaled so that it covers
the device's distance over the steps used (on the Slovenia ride the speed
channel is 4.5 % short of the distance, which agrees with the geodesic
length of the path within 0.2 %); otherwise the central difference of the
distance over about `speed_window_s` (default 4 s), because 1 Hz distance
steps are noisy and ``v^3`` of a noisy speed is biased upwards.  Power is
the mean of the step's two samples.  Air density is the package's
`pacing.model.air_density` at the recorded elevation (the standard
atmosphere, or `temperature_c` at the ride's start with the standard lapse
rate), unless `rho_kg_m3` is given.

The protocol that gives good numbers (Chung 2012; GoldenCheetah's Aerolab
guide): a calm day; laps of a short loop, or an out-and-back ridden
several times, so that every wind is met from both sides and every lap
can be pinned to the same height; a range of speeds (some laps easy, some
hard), since only speed variation tells c_wA (``v^3``) from c_r (``v``);
no braking, no drafting, the same position throughout; the mass weighed
with the bicycle and kit; a power meter zeroed before the ride.  A road
ride with stops and traffic gives what this package's warnings say it
gives: often the drag at one speed, and a mass / power scale.

References
----------
.. [1] R. Chung, "Estimating CdA with a power meter", 2012 (the
   virtual-elevation method, also "Chung's method" or "aerolab").
.. [2] J. C. Martin, D. L. Milliken, J. E. Cobb, K. L. McFadden and
   A. R. Coggan, "Validation of a mathematical model for road cycling
   power", J. Appl. Biomech. 14, 276-291, 1998 (drivetrain efficiency
   0.976, wheels' moment of inertia 0.14 kg m^2, tyre radius 0.311 m).
.. [3] J. C. Martin, A. S. Gardner, M. Barras and D. T. Martin,
   "Aerodynamic drag area of cyclists determined with field-based
   measures", Sportscience 10, 68-69, 2006.
.. [4] GoldenCheetah, "Aerolab" (testing protocols: loops, out-and-backs,
   half-pipes), https://github.com/GoldenCheetah/GoldenCheetah/wiki.
.. [5] P. Debraux, F. Grappe, A. V. Manolova and W. Bertucci,
   "Aerodynamic drag in cycling: methods of assessment", Sports
   Biomechanics 10, 197-218, 2011.
"""
from ..constants import DRIVETRAIN_EFFICIENCY as EFFICIENCY
from .calibration import fit_cda_crr, virtual_elevation
from .options import CalibrationOptions
from .result import Calibration

__all__ = ["EFFICIENCY", "Calibration", "CalibrationOptions", "fit_cda_crr", "virtual_elevation"]
