"""The least-squares problem of a calibration: parameters, residual, Jacobian, priors.

Unknowns ``x``, in this order (`Problem.names`):

* ``cda_m2``, ``crr``;
* ``mass_kg``: what is fitted is ``m / (eta k)`` with k the power meter's
  scale error (package doc), present unless the mass is known exactly;
* ``wind_east_ms``, ``wind_north_ms``: the velocity the air moves with (a
  wind *from* the west has a positive east component);
* ``sector_1_ms`` ...: with ``wind="sectors"``, a headwind added on the
  steps whose heading falls in each sector (shelter, a wind that turns).

Residual of window w (samples a..b): the virtual minus the recorded
elevation, both centred on the window (its free offset), times the data
weight; then one row ``(x_k - mean_k) / sd_k`` per prior.  The rise of
step k is::

    dh_k = [q_k - c_wA D_k] / m - ke_k - c_r r_k,
    D_k  = 1/2 rho_k |v_a| (v_k + w_h) v_k dt_k / g,

with the headwind ``w_h = -(u . t) + s_sector`` and crosswind ``w_c = u x t``
of the unit direction of travel t, and ``|v_a| = sqrt((v + w_h)^2 + w_c^2)``:
the yaw-independent drag of `pacing.dynamics.drag_force`.
"""
from __future__ import annotations

import numpy as np

from ..dynamics import AIR_SPEED_FLOOR_MS
from .options import CalibrationOptions
from .steps import Steps


class Problem:
    """The windows of a ride, the unknowns and their priors (module doc)."""

    def __init__(self, steps: Steps, windows: list, mass_kg: float, options: CalibrationOptions, wind: str):
        self.steps, self.windows, self.options, self.wind = steps, list(windows), options, wind
        self.mass_kg = float(mass_kg)
        self.g = options.g_ms2
        mass_sd = options.mass_prior_sd(mass_kg)
        self.fit_mass = mass_sd is None or mass_sd > 0
        self._names_and_priors(mass_sd)
        self._window_index()
        if wind == "sectors":
            width = 2 * np.pi / options.wind_sectors
            self.sector = np.floor(np.mod(steps.heading_rad + 0.5 * width, 2 * np.pi) / width).astype(int) \
                % options.wind_sectors

    # -- set-up ------------------------------------------------------------------------
    def _names_and_priors(self, mass_sd):
        o = self.options
        names, low, high, start, scale, mean, sd = [], [], [], [], [], [], []

        def add(name, lo, hi, x0, sc, mu=np.nan, sigma=np.inf):
            names.append(name)
            low.append(lo)
            high.append(hi)
            start.append(x0)
            scale.append(sc)
            mean.append(mu)
            sd.append(sigma)

        crr_prior = o.crr_prior_mean_sd()
        add("cda_m2", o.cda_min_m2, o.cda_max_m2, 0.3, 0.1)
        add("crr", o.crr_min, o.crr_max, 0.005 if crr_prior is None else crr_prior[0], 0.001,
            *(crr_prior or (np.nan, np.inf)))
        if self.fit_mass:
            add("mass_kg", o.mass_min_kg, o.mass_max_kg, self.mass_kg, 10.0,
                *((np.nan, np.inf) if mass_sd is None else (self.mass_kg, mass_sd)))
        if self.wind in ("constant", "sectors"):
            for axis in ("east", "north"):
                add(f"wind_{axis}_ms", -o.max_wind_ms, o.max_wind_ms, 0.0, 1.0, 0.0, o.wind_sd_ms)
        if self.wind == "sectors":
            for k in range(o.wind_sectors):
                add(f"sector_{k + 1}_ms", -o.max_wind_ms, o.max_wind_ms, 0.0, 1.0, 0.0, o.sector_sd_ms)
        self.names = names
        self.lower, self.upper = np.array(low, dtype=float), np.array(high, dtype=float)
        margin = 1e-6 * (self.upper - self.lower)  # least_squares wants a start strictly inside
        self.start = np.clip(start, self.lower + margin, self.upper - margin)
        self.scale = np.array(scale, dtype=float)
        self.prior_mean, self.prior_sd = np.array(mean, dtype=float), np.array(sd, dtype=float)
        finite = np.isfinite(self.prior_sd)
        sector = np.array([n.startswith("sector_") for n in names], dtype=bool)
        #: Which prior rows each mode adds: "all", "model" (only the sectors' spread, which is part of the
        #: model: without it a constant wind and the sectors say the same thing twice) or "none".
        self.prior_rows = {"all": finite, "model": finite & sector, "none": np.zeros(len(names), dtype=bool)}

    def _window_index(self):
        """The steps of every window, and each window's recorded elevation centred."""
        z = self.steps.elevation_m
        self.steps_of = [np.arange(a, b) for a, b in self.windows]
        self.z_centred = [z[a:b + 1] - z[a:b + 1].mean() for a, b in self.windows]

    def index(self, name: str) -> int:
        return self.names.index(name)

    def mass(self, x) -> float:
        return float(x[2]) if self.fit_mass else self.mass_kg

    def n_samples(self, keep) -> int:
        return int(sum(len(self.z_centred[i]) for i in keep))

    # -- the physics ----------------------------------------------------------------------
    def _air(self, x, idx):
        """Axial and cross air speed of steps `idx` [m/s], and the wind's part of their derivatives."""
        v = self.steps.v[idx]
        if self.wind == "none":
            return v, np.zeros_like(v), None
        k = 3 if self.fit_mass else 2
        ue, un = x[k], x[k + 1]
        h = self.steps.heading_rad[idx]
        sin, cos = np.sin(h), np.cos(h)
        head = -(ue * sin + un * cos)
        if self.wind == "sectors":
            head = head + x[k + 2 + self.sector[idx]]
        return v + head, ue * cos - un * sin, (k, sin, cos)

    def rise(self, x, idx, jacobian: bool = False):
        """The rise of steps `idx` [m] and, on request, its derivative by x (one column per unknown)."""
        s = self.steps
        cda, crr, m = x[0], x[1], self.mass(x)
        axial, cross, wind = self._air(x, idx)
        mag = np.sqrt(axial * axial + cross * cross + AIR_SPEED_FLOOR_MS ** 2)
        unit = 0.5 * s.rho[idx] * s.v[idx] * s.dt[idx] / self.g  # D = unit |v_a| v_axial
        drag = unit * mag * axial
        q = s.q[idx]
        dh = (q - cda * drag) / m - s.ke[idx] - crr * s.r[idx]
        if not jacobian:
            return dh
        cols = np.zeros((len(idx), len(self.names)))
        cols[:, 0] = -drag / m
        cols[:, 1] = -s.r[idx]
        if self.fit_mass:
            cols[:, 2] = -(q - cda * drag) / m ** 2
        if wind is not None:
            k, sin, cos = wind
            d_axial = -cda / m * unit * (mag + axial * axial / mag)  # d dh / d axial
            d_cross = -cda / m * unit * axial * cross / mag
            cols[:, k] = d_axial * -sin + d_cross * cos
            cols[:, k + 1] = d_axial * -cos + d_cross * -sin
            if self.wind == "sectors":
                cols[np.arange(len(idx)), k + 2 + self.sector[idx]] = d_axial
        return dh, cols

    # -- residual of the windows ------------------------------------------------------------
    @staticmethod
    def _centred_cumsum(values):
        c = np.concatenate([np.zeros((1,) + values.shape[1:]), np.cumsum(values, axis=0)])
        return c - c.mean(axis=0)

    def window_residual(self, x, i) -> np.ndarray:
        """Virtual minus recorded elevation over window i, offset removed [m]."""
        return self._centred_cumsum(self.rise(x, self.steps_of[i])) - self.z_centred[i]

    def window_rms(self, x, i) -> float:
        return float(np.sqrt(np.mean(self.window_residual(x, i) ** 2)))

    def residual(self, x, keep, weight: float, prior: str) -> np.ndarray:
        rows = self.prior_rows[prior]
        parts = [weight * self.window_residual(x, i) for i in keep]
        parts.append(((x - self.prior_mean) / self.prior_sd)[rows])
        return np.concatenate(parts)

    def jacobian(self, x, keep, weight: float, prior: str) -> np.ndarray:
        rows = self.prior_rows[prior]
        parts = [weight * self._centred_cumsum(self.rise(x, self.steps_of[i], jacobian=True)[1]) for i in keep]
        parts.append(np.diag(1.0 / np.where(rows, self.prior_sd, 1.0))[rows])
        return np.vstack(parts)

    def solve(self, keep, *, weight: float = 1.0, prior: str = "all", start=None) -> np.ndarray:
        """The (weighted, regularised) least-squares values over the windows `keep`."""
        from scipy.optimize import least_squares

        x0 = self.start if start is None else np.clip(start, self.lower + 1e-9 * (self.upper - self.lower),
                                                      self.upper - 1e-9 * (self.upper - self.lower))
        fit = least_squares(self.residual, x0, jac=self.jacobian, args=(keep, weight, prior),
                            bounds=(self.lower, self.upper), method="trf", x_scale=self.scale,
                            xtol=1e-10, ftol=1e-10, gtol=1e-10, max_nfev=200)
        return fit.x

    def gauss_newton_cov(self, x, keep, weight: float, prior: str) -> np.ndarray:
        """``(J^T J)^-1`` of the weighted problem at x (a pseudo-inverse where it is singular)."""
        jac = self.jacobian(x, keep, weight, prior)
        return np.linalg.pinv(jac.T @ jac)
