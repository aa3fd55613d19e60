"""A posteriori certificate of global optimality for the windy (t, W, q, E) program.

With wind, the energy inequality of a segment charges the drag
``D_i(u) = 1/2 rho_i c_wA |v_a| (u + w_h,i)`` at its end speeds u = sqrt(q);
as a function of q it is concave where the rider is slower than a tailwind
or rides into a headwind, so the program is not convex and no proof covers
it in advance.  After a solve, though, the Lagrangian at IPOPT's
multipliers can be checked for convexity, and where it is convex the KKT
point is a global minimum (docs/model.md, "Wind: a certificate after the
solve"):

    T(x) >= L(x; lambda) >= L(x*) + grad L(x*)'(x - x*) >= L(x*) = T(x*)

for every feasible x (the first by the signs of the multipliers, the
second by convexity, the third by the bound multipliers).

L is separable: besides terms that are convex by construction (the
perspective of the exertion rate with a non-positive multiplier, 1/tau of
the kinematics with a non-negative one, linear terms), the end speed q_j of
segment j enters through

    psi_j(q) = c_j D_j(sqrt q) + c_{j+1} D_{j+1}(sqrt q) - (mu_j + mu_{j+1}) sqrt(q) / 2 + linear,

c the energy multipliers times d / 2 (in the NLP's scaling), mu the
kinematic ones.  With ``phi_i(u) = u D_i''(u) - D_i'(u)``, psi_j'' >= 0 is
``mu_j + mu_{j+1} + 2 V (c_j phi_j(u) + c_{j+1} phi_{j+1}(u)) >= 0``, and

    phi_i(u) = -k_i (w_h a (2 a^2 + 3 sigma^2) + sigma^4) / (a^2 + sigma^2)^(3/2),   a = u + w_h,

with sigma^2 = w_c^2 + eps^2, whose derivative ``3 k_i sigma^4 u / (a^2 +
sigma^2)^(5/2)`` is non-negative: phi_i is increasing, so the condition
holds on the whole range of speeds if it holds at the lowest,
`SPEED_MIN_MS`.  One evaluation per point decides, exactly.
"""
from __future__ import annotations

import numpy as np

from ..dynamics import AIR_SPEED_FLOOR_MS
from .segments import SCALARS, SPEED_MIN_MS, SPEED_SCALE_MS

#: Allowed negative curvature, relative to the terms of the condition (IPOPT's multipliers are approximate).
RTOL = 1e-8


def phi(u, k, headwind_ms, crosswind_ms):
    """``u D''(u) - D'(u)`` of the drag ``k |v_a| (u + w_h)`` [N], in closed form."""
    a = u + headwind_ms
    sig2 = crosswind_ms * crosswind_ms + AIR_SPEED_FLOOR_MS**2
    return -k * (headwind_ms * a * (2 * a * a + 3 * sig2) + sig2 * sig2) / (a * a + sig2) ** 1.5


def lagrangian_margins(form, solution) -> np.ndarray:
    """Per end point, ``mu_j + mu_{j+1} + 2 V sum c phi(u_min)``, divided by the size of its terms (>= 0: convex).

    `form` is the `WorkTime` formulation, `solution` a `pacing.solvers.nlp.Solution` of it.
    """
    lam = solution.lam_g
    energy, kin = form.constraints.index("energy"), form.constraints.index("kinematics")
    inputs = solution.inputs
    d = inputs["distance_m"]
    ps = solution.theta[SCALARS.index("power_scale_w")]
    cda = solution.theta[SCALARS.index("cda_m2")]
    V = SPEED_SCALE_MS
    unit = ps * d / V
    c = lam[:, energy] * d / (2 * unit)               # coefficient of D_i(u) at each end of segment i
    k = 0.5 * inputs["rho_kg_m3"] * cda
    f = phi(SPEED_MIN_MS, k, inputs["headwind_ms"], inputs["crosswind_ms"])
    mu = lam[:, kin]
    # end point j of segment j: segment j (its end) and segment j + 1 (its start)
    c_next = np.append(c[1:], 0.0)
    f_next = np.append(f[1:], 0.0)
    mu_sum = mu + np.append(mu[1:], 0.0)
    drag = 2 * V * (c * f + c_next * f_next)
    size = np.abs(mu_sum) + 2 * V * (np.abs(c * f) + np.abs(c_next * f_next)) + 1e-300
    return (mu_sum + drag) / size


def windy_lagrangian_convex(problem, solution) -> tuple[bool, float]:
    """Whether the Lagrangian of this windy solve is convex (then its KKT point is global), and the worst margin."""
    form = problem.formulation
    lam = solution.lam_g
    signs_ok = True
    for name, sign in (("energy", 1.0), ("kinematics", 1.0), ("exertion", -1.0)):
        col = lam[:, form.constraints.index(name)] * sign
        signs_ok &= bool(np.all(col >= -RTOL * max(1.0, float(np.max(np.abs(col))))))
    margins = lagrangian_margins(form, solution)
    worst = float(np.min(margins))
    return bool(signs_ok and worst >= -RTOL), worst
