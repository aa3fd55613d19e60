"""The NLP's segment: its variables, constraints and bounds, in two formulations.

A segment function ``(w_prev, w, q, theta) -> (f, g)`` is what
`pacing.solvers.staged.StagedNLP` maps over the course: w the segment's
(scaled) decision variables, w_prev the previous segment's, q its
parameters (`SEGMENT_PARAMETERS`), theta the scalars (`SCALARS`).

* `PowerSpeed`, the report's (P, v, E) formulation for the steady models:
  power P_i, speed v_i, exertion E_i; the power balance
  ``F(v_i) v_i + B_i v_i = eta P_i`` is an equality (B_i >= 0 a brake
  force where a speed limit is), the time d_i / v_i.
* `WorkTime`, the (t, W, q, E) formulation for every model with inertia:
  segment time t_i, the rider's work W_i = P_i t_i, the squared speed q at
  the segment's end, exertion E_i, and::

      1/2 m_eff (q_{i+1} - q_i) + d_i (f_i + (D_i(u_i) + D_i(u_{i+1})) / 2) <= eta W_i   (energy; slack = braking)
      d_i / t_i <= (sqrt(q_i) + sqrt(q_{i+1})) / 2                               (kinematics)
      E_i >= E_{i-1} + t_i R(W_i / t_i)                 (CP3; W'bal: E_{i-1} exp(-B_i / W') + A_i / W')
      p_min t_i <= W_i <= p_max t_i

  with u = sqrt(q), f_i = m g (c_r + s_i) and D_i the drag of
  `pacing.dynamics.drag_force` (windless: k_i q, linear in q).  Without
  wind and with CP3 every constraint is convex (docs/model.md, "Realistic
  physics as a convex program").

Scales: exertion O(1); t and W per metre of segment (t = tau d / V,
W = omega P_ref d / V with V = `SPEED_SCALE_MS`), q = rho V^2; energy per
metre in units of P_ref / V.

References
----------
.. [1] ECMI Modelling Week 2009, group 10, eqs. (7)-(14).
.. [2] S. Boyd, L. Vandenberghe, Convex Optimization, 2004, sections 3.2.6
   (perspective) and 4.2.
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..dynamics import drag_force, resistive_force
from ..fatigue import cp3_rate

#: Variable scales: exertion is O(1), speed O(10), power O(100), force O(m g).
SPEED_SCALE_MS = 10.0
#: The lowest speed of a plan [m/s] (keeps d / v and sqrt(q) smooth; it never binds on a ridable course).
SPEED_MIN_MS = 0.1
#: The highest speed of a plan without a speed limit [m/s] (keeps t > 0; never reached).
SPEED_CAP_MS = 100.0
#: The scalar parameters, in the order of the parameter vector.
SCALARS = ("mass_kg", "crr", "cda_m2", "g_ms2", "pmax_w", "cp_w", "awc_j", "efficiency", "wheel_inertia_kg",
           "power_scale_w", "time_scale_s", "p_min_w", "p_max_w")
#: Per-segment parameters.
SEGMENT_PARAMETERS = ("distance_m", "grade", "rho_kg_m3", "headwind_ms", "crosswind_ms")
INF = np.inf


@dataclass(frozen=True)
class Structure:
    """What changes the shape of the NLP (the rest are parameter values).

    ``inertia`` or ``work_time`` select `WorkTime` (else `PowerSpeed`):
    with inertia the (t, W, q, E) program, without it the steady (t, W, E)
    one; ``floor`` is a power floor p_min > 0 (`WorkTime` only: at p_min =
    0 the bound W >= 0 is a simple bound); ``brake`` a brake variable
    (`PowerSpeed` only: `WorkTime` brakes through its energy inequality);
    ``held`` one power per section (`NLPOptions.sections_m`): a variable
    ``step``, the change of power from the segment before, free where a
    section starts and fixed at 0 elsewhere (its bounds), and the row
    ``held`` tying it to the powers.
    """

    inertia: bool = False
    wbal: bool = False
    brake: bool = False
    wind: bool = False
    floor: bool = False
    work_time: bool = False
    held: bool = False

    @classmethod
    def of(cls, model, p_min_w: float = 0.0, work_time: bool = False, held: bool = False) -> "Structure":
        wt = model.inertia or work_time
        return cls(inertia=model.inertia, wbal=model.fatigue == "wbal", brake=model.has_speed_limit and not wt,
                   wind=model.has_wind, floor=wt and p_min_w > 0, work_time=wt and not model.inertia, held=held)

    @property
    def formulation(self):
        return WorkTime(self) if self.inertia or self.work_time else PowerSpeed(self)

    @property
    def variables(self) -> tuple[str, ...]:
        return self.formulation.variables

    @property
    def n_constraints(self) -> int:
        return len(self.formulation.constraints)


def _unpack(theta, q):
    return {k: theta[i] for i, k in enumerate(SCALARS)}, {k: q[i] for i, k in enumerate(SEGMENT_PARAMETERS)}


class PowerSpeed:
    """The (P, v, E) formulation of the steady models (the report's, with its extensions).

    Constraints per segment: the power balance (= 0), the exertion (>= 0)
    and, with W'bal, the split of P - CP into surplus and deficit (= 0).
    """

    def __init__(self, structure: Structure):
        self.structure = structure
        names = ["power", "speed", "exertion"]
        if structure.wbal:
            names += ["surplus", "deficit"]
        if structure.brake:
            names.append("brake")
        if structure.held:
            names.append("step")
        self.variables = tuple(names)
        self.constraints = (("balance", "exertion") + (("split",) if structure.wbal else ())
                            + (("held",) if structure.held else ()))
        self.lbg = tuple(0.0 for _ in self.constraints)
        self.ubg = (0.0, INF) + ((0.0,) if structure.wbal else ()) + ((0.0,) if structure.held else ())

    def segment(self, w_prev, w, q, theta):
        st = self.structure
        index = {name: i for i, name in enumerate(self.variables)}
        par, seg = _unpack(theta, q)
        ps = par["power_scale_w"]
        mg = par["mass_kg"] * par["g_ms2"]
        power = ps * w[index["power"]]
        # ---- speed and time ------------------------------------------------
        speed = SPEED_SCALE_MS * w[index["speed"]]
        seg_time = seg["distance_m"] / speed
        # ---- dynamics: power balance --------------------------------------
        force = resistive_force(speed, seg["grade"], seg["rho_kg_m3"], seg["headwind_ms"], seg["crosswind_ms"],
                                mass_kg=par["mass_kg"], crr=par["crr"], g_ms2=par["g_ms2"], cda_m2=par["cda_m2"],
                                wind=st.wind, sqrt=ca.sqrt)
        if st.brake:
            force = force + mg * w[index["brake"]]
        constraints = [(force * speed - par["efficiency"] * power) / ps]
        # ---- path constraints: exertion ------------------------------------
        e, e_prev = w[index["exertion"]], w_prev[index["exertion"]]
        if st.wbal:
            # P - CP = a - b with a, b >= 0: the surplus above CP is spent, the deficit below recovers
            a, b = ps * w[index["surplus"]], ps * w[index["deficit"]]
            spend = a * seg_time / par["awc_j"]
            constraints.append(e - e_prev * ca.exp(-b * seg_time / par["awc_j"]) - spend)
            constraints.append((a - b - power + par["cp_w"]) / ps)
        else:
            rate = cp3_rate(power, par["pmax_w"], par["cp_w"], par["awc_j"])
            constraints.append(e - e_prev - rate * seg_time)
        if st.held:  # the power changes only by the step, free only where a section starts
            constraints.append(w[index["power"]] - w_prev[index["power"]] - w[index["step"]])
        return seg_time / par["time_scale_s"], ca.vertcat(*constraints)

    def columns(self, inputs, warm, rider, p_min_w, p_max_w):
        """Variable bounds and initial guess, column by column (scaled)."""
        n = len(inputs["distance_m"])
        ones, ps = np.ones(n), rider.cp_w
        mg = rider.mass_kg * rider.g_ms2
        speed_ub = inputs["vmax_segment_ms"]
        return {
            "power": (p_min_w / ps * ones, p_max_w / ps * ones, np.clip(warm.power_w, p_min_w, p_max_w) / ps),
            "speed": (SPEED_MIN_MS / SPEED_SCALE_MS * ones, speed_ub / SPEED_SCALE_MS,
                      np.minimum(warm.speed_ms, speed_ub) / SPEED_SCALE_MS),
            "exertion": (0 * ones, ones, np.clip(warm.exertion, 0.0, 1.0)),
            "surplus": (0 * ones, INF * ones, np.maximum(warm.power_w - rider.cp_w, 0.0) / ps),
            "deficit": (0 * ones, INF * ones, np.maximum(rider.cp_w - warm.power_w, 0.0) / ps),
            "brake": (0 * ones, INF * ones, warm.series.get("brake_n", 0 * ones) / mg),
        }

    def decode(self, x, inputs, rider, w0):
        """Per-segment power [W], time [s] and (for `WorkTime` compatibility) end speed [m/s] of a solution."""
        power = x[:, 0] * rider.cp_w
        speed = x[:, 1] * SPEED_SCALE_MS
        time_s = inputs["distance_m"] / speed
        return {"power_w": power, "time_s": time_s, "end_speed_ms": speed, "entry_speed_ms": speed,
                "exertion": x[:, 2]}


class WorkTime:
    """The (t, W, q, E) formulation of the models with inertia (see the module docstring).

    Constraints per segment: energy (<= 0), kinematics (<= 0), exertion
    (>= 0), the power cap p_max t - W (>= 0), with a floor W - p_min t
    (>= 0), and with W'bal the split W - CP t = A - B (= 0).
    """

    def __init__(self, structure: Structure):
        self.structure = structure
        self.steady = not structure.inertia
        names = ["time", "work"] + ([] if self.steady else ["speed2"]) + ["exertion"]
        if structure.wbal:
            names += ["surplus", "deficit"]
        if structure.held:
            names.append("step")
        self.variables = tuple(names)
        cons = (["energy"] + ([] if self.steady else ["kinematics"]) + ["exertion", "cap"]
                + (["floor"] if structure.floor else []))
        if structure.wbal:
            cons.append("split")
        if structure.held:
            cons.append("held")
        self.constraints = tuple(cons)
        bounds = {"energy": (-INF, 0.0), "kinematics": (-INF, 0.0), "exertion": (0.0, INF), "cap": (0.0, INF),
                  "floor": (0.0, INF), "split": (0.0, 0.0), "held": (0.0, 0.0)}
        self.lbg = tuple(bounds[c][0] for c in cons)
        self.ubg = tuple(bounds[c][1] for c in cons)

    @staticmethod
    def rate(power, par):
        """R(P) below p_max and its quadratic (Taylor) continuation above: convex, C^2, and R on the feasible set.

        The NLP may step outside p_min t <= W <= p_max t during the
        iterations, where R itself has a pole at Pm; beyond p_max R is
        replaced by its second-order Taylor polynomial at p_max (R'' > 0:
        still convex), which no feasible point sees.
        """
        pm, p0, awc, px = par["pmax_w"], par["cp_w"], par["awc_j"], par["p_max_w"]
        c = (pm - p0) ** 2 / awc
        r_x = cp3_rate(px, pm, p0, awc)
        r1, r2 = c / (pm - px) ** 2, 2 * c / (pm - px) ** 3
        dp = power - px
        return ca.if_else(power <= px, cp3_rate(power, pm, p0, awc), r_x + r1 * dp + 0.5 * r2 * dp * dp)

    def segment(self, w_prev, w, q, theta):
        st = self.structure
        index = {name: i for i, name in enumerate(self.variables)}
        par, seg = _unpack(theta, q)
        ps, d, V = par["power_scale_w"], seg["distance_m"], SPEED_SCALE_MS
        unit = ps * d / V                                   # work per unit of omega [J]
        t = w[index["time"]] * d / V
        work = w[index["work"]] * unit
        f = par["mass_kg"] * par["g_ms2"] * (par["crr"] + seg["grade"])
        if self.steady:
            # ---- steady energy: resistance over the segment at its speed d / t <= work (slack = braking) ----
            v = V / w[index["time"]]
            drag = drag_force(v, seg["rho_kg_m3"], par["cda_m2"], seg["headwind_ms"], seg["crosswind_ms"],
                              wind=st.wind, sqrt=ca.sqrt)
            cons = self._common({"energy": (d * (f + drag) - par["efficiency"] * work) / unit}, w, w_prev, index,
                                par, t, work, unit)
            return t / par["time_scale_s"], ca.vertcat(*[cons[c] for c in self.constraints])
        r0, r1 = w_prev[index["speed2"]], w[index["speed2"]]
        q0, q1 = V * V * r0, V * V * r1
        u0, u1 = V * ca.sqrt(r0), V * ca.sqrt(r1)
        m_eff = par["mass_kg"] + par["wheel_inertia_kg"]
        # ---- energy: kinetic energy gained <= work - resistance (slack = braking) ----
        if st.wind:
            drag = 0.5 * (drag_force(u0, seg["rho_kg_m3"], par["cda_m2"], seg["headwind_ms"], seg["crosswind_ms"],
                                     wind=True, sqrt=ca.sqrt)
                          + drag_force(u1, seg["rho_kg_m3"], par["cda_m2"], seg["headwind_ms"], seg["crosswind_ms"],
                                       wind=True, sqrt=ca.sqrt))
        else:
            drag = 0.25 * seg["rho_kg_m3"] * par["cda_m2"] * (q0 + q1)   # 1/2 rho c_wA (q0 + q1) / 2: linear in q
        energy = (0.5 * m_eff * (q1 - q0) + d * (f + drag) - par["efficiency"] * work) / unit
        # ---- kinematics: the mean speed d / t is at most the mean of the end speeds ----
        kinematics = 1.0 / w[index["time"]] - 0.5 * (ca.sqrt(r0) + ca.sqrt(r1))
        cons = self._common({"energy": energy, "kinematics": kinematics}, w, w_prev, index, par, t, work, unit)
        return t / par["time_scale_s"], ca.vertcat(*[cons[c] for c in self.constraints])

    def _common(self, cons, w, w_prev, index, par, t, work, unit):
        """The rows both variants share: exertion, the power cap and floor, W'bal's split."""
        st, ps = self.structure, par["power_scale_w"]
        # ---- exertion ------------------------------------------------------
        e, e_prev = w[index["exertion"]], w_prev[index["exertion"]]
        if st.wbal:
            surplus, deficit = w[index["surplus"]] * unit, w[index["deficit"]] * unit
            cons["exertion"] = e - e_prev * ca.exp(-deficit / par["awc_j"]) - surplus / par["awc_j"]
        else:
            cons["exertion"] = e - e_prev - t * self.rate(work / t, par)   # the perspective t R(W / t)
        cons["cap"] = par["p_max_w"] / ps * w[index["time"]] - w[index["work"]]
        cons["floor"] = w[index["work"]] - par["p_min_w"] / ps * w[index["time"]]
        if st.wbal:
            cons["split"] = (w[index["surplus"]] - w[index["deficit"]] - w[index["work"]]
                             + par["cp_w"] / ps * w[index["time"]])
        if st.held:  # the power W / t (scaled: omega / tau) changes only by the step (not convex: never certified)
            cons["held"] = (w[index["work"]] / w[index["time"]] - w_prev[index["work"]] / w_prev[index["time"]]
                            - w[index["step"]])
        return cons

    def columns(self, inputs, warm, rider, p_min_w, p_max_w):
        """Variable bounds and initial guess (from the `Result` `warm`; None: zeros), column by column (scaled)."""
        d = inputs["distance_m"]
        n, V, ps = len(d), SPEED_SCALE_MS, rider.cp_w
        ones = np.ones(n)
        vmax = np.minimum(inputs["vmax_point_ms"][1:], SPEED_CAP_MS)
        r_lo, r_hi = (SPEED_MIN_MS / V) ** 2, (vmax / V) ** 2
        # steady: the speed d / t is the segment's, so its limit bounds t from below and 0.1 m/s from above
        tau_lo = V / np.minimum(inputs["vmax_segment_ms"], SPEED_CAP_MS) if self.steady else V / SPEED_CAP_MS * ones
        tau_hi = V / SPEED_MIN_MS * ones if self.steady else INF * ones
        if warm is None:
            lo_hi = {"time": (tau_lo, tau_hi), "work": (0, INF), "speed2": (r_lo, r_hi), "exertion": (0, 1),
                     "surplus": (0, INF), "deficit": (0, INF)}
            return {k: (lo * ones, hi * ones, 0 * ones) for k, (lo, hi) in lo_hi.items()}
        t = np.asarray(warm.time_s, dtype=float)
        power = np.clip(warm.power_w, p_min_w, p_max_w)
        end = np.asarray(warm.series.get("end_speed_ms", warm.speed_ms), dtype=float)
        tau = np.clip(t * V / d, 1.01 * tau_lo, 0.99 * tau_hi)
        omega = power * tau / ps
        diff = (power - rider.cp_w) * tau / ps
        return {
            "time": (tau_lo, tau_hi, tau),
            "work": (0 * ones, INF * ones, omega),
            "speed2": (r_lo * ones, r_hi, np.clip((end / V) ** 2, r_lo, r_hi)),
            "exertion": (0 * ones, ones, np.clip(warm.exertion, 0.0, 1.0)),
            "surplus": (0 * ones, INF * ones, np.maximum(diff, 0.0)),
            "deficit": (0 * ones, INF * ones, np.maximum(-diff, 0.0)),
        }

    def decode(self, x, inputs, rider, w0):
        """Per-segment power [W], time [s], end and entry speeds [m/s], exertion, and the two slacks."""
        d = inputs["distance_m"]
        V = SPEED_SCALE_MS
        col = {name: j for j, name in enumerate(self.variables)}
        t = x[:, col["time"]] * d / V
        work = x[:, col["work"]] * rider.cp_w * d / V
        if self.steady:
            end = entry = d / t
            kinematic_slack = 0 * t
        else:
            end = V * np.sqrt(np.maximum(x[:, col["speed2"]], 0.0))
            entry = np.concatenate([[V * np.sqrt(max(w0[col["speed2"]], 0.0))], end[:-1]])
            kinematic_slack = t - 2.0 * d / (entry + end)
        return {"power_w": work / t, "time_s": t, "end_speed_ms": end, "entry_speed_ms": entry,
                "exertion": x[:, col["exertion"]], "work_j": work, "kinematic_slack_s": kinematic_slack}
