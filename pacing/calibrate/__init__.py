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
in proportion to the distance ridden.  `fit_cda_crr` chooses the two (and,
on request, the mass) by least squares between the virtual and the
recorded profile.

The package: `options` (`CalibrationOptions`, the one home of every
default), `steps` (the steps used and the energy columns), `fit` (the
least squares), `result` (`Calibration`).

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
  as the mass.  With ``fit_mass=True`` the mass is a third unknown: what is
  fitted is then ``m / (eta k)``, with k the power meter's scale error,
  c_r is free of both, and c_wA comes with the same factor, so that the
  fitted triple reproduces the ride's speeds from that power meter's
  watts.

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
rate), unless `rho_kg_m3` is given.  Wind is not modelled; it
shows in the residual and, on average over a ride, in c_r and c_wA.

References
----------
.. [1] R. Chung, "Estimating CdA with a power meter", 2012 (the
   virtual-elevation method, also "Chung's method" or "aerolab").
.. [2] J. C. Martin, D. L. Milliken, J. E. Cobb, K. L. McFadden and
   A. R. Coggan, "Validation of a mathematical model for road cycling
   power", J. Appl. Biomech. 14, 276-291, 1998 (drivetrain efficiency
   0.976, wheels' moment of inertia 0.14 kg m^2, tyre radius 0.311 m).
"""
from ..constants import DRIVETRAIN_EFFICIENCY as EFFICIENCY
from .fit import fit_cda_crr, virtual_elevation
from .options import CalibrationOptions
from .result import Calibration

__all__ = ["EFFICIENCY", "Calibration", "CalibrationOptions", "fit_cda_crr", "virtual_elevation"]
