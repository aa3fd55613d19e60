"""Exertion of the three-parameter critical-power model (the report's).

Rate of exertion, the reciprocal of the time to exhaustion (eq. 11)::

    R(P) = (Pm - P0) (P - P0) / (A (Pm - P))      [1/s]

negative below critical power (recovery).  Exertion after segment i is the
Lindley recursion ``E_i = max(0, E_{i-1} + R(P_i) t_i)`` with E_0 = 0; the
rider is exhausted when it exceeds 1.  That is the same test as the MATLAB
``isExhaustion`` (any window sum of ``R t`` above 1): the largest window sum
that ends at segment k is ``max(0, E_k)``.

References
----------
.. [1] ECMI Modelling Week 2009, group 10, eqs. (10)-(14), ``isExhaustion``.
.. [2] S. Gordon, Sports Engineering 8(2), 81-90, 2005.
.. [3] R. H. Morton, "A 3-parameter critical power model", Ergonomics 39,
   611-619, 1996.
"""
from __future__ import annotations

import numpy as np

from .errors import InputError


def cp3_rate(power_w, pmax_w, cp_w, awc_j):
    """R(P) = (Pm - P0)(P - P0) / (A (Pm - P)) [1/s], eq. (11), as plain arithmetic.

    The one formula of the rate: numpy arrays, floats and CasADi symbols
    alike (the NLP builds its constraints with it).  No check; see
    `exertion_rate`.
    """
    return (pmax_w - cp_w) * (power_w - cp_w) / (awc_j * (pmax_w - power_w))


def exertion_rate(power_w, *, pmax_w, cp_w, awc_j):
    """Rate of exertion R(P) [1/s], eq. (11); defined for P < Pm.

    Raises
    ------
    InputError
        Where power reaches the maximum power Pm (infinite rate).
    """
    p = np.asarray(power_w, dtype=float)
    if np.any(p >= pmax_w):
        i = int(np.argmax(np.ravel(p >= pmax_w)))
        raise InputError(f"segment {i + 1}: power {np.ravel(p)[i]:g} W reaches the maximum power {pmax_w:g} W")
    return cp3_rate(p, pmax_w, cp_w, awc_j)


def rider_exertion_rate(power_w, rider):
    """`exertion_rate` with the fatigue fields of a `Rider`."""
    return exertion_rate(power_w, pmax_w=rider.pmax_w, cp_w=rider.cp_w, awc_j=rider.awc_j)


def cumulative_exertion(increments):
    """Exertion after each segment, ``E_i = max(0, E_{i-1} + x_i)``, E_0 = 0.

    Vectorised closed form of the Lindley recursion:
    ``E_i = S_i - min(0, min_{j<=i} S_j)`` with ``S`` the partial sums.

    Parameters
    ----------
    increments : array_like
        ``R(P_i) t_i`` per segment [-].
    """
    x = np.asarray(increments, dtype=float)
    s = np.cumsum(x)
    floor = np.minimum(np.minimum.accumulate(s), 0.0)
    return s - floor


def exertion_recursive(increments):
    """The same as `cumulative_exertion`, as the plain loop (reference)."""
    e, out = 0.0, []
    for x in np.asarray(increments, dtype=float):
        e = max(0.0, e + x)
        out.append(e)
    return np.array(out)


def wbal_exertion(power_w, time_s, *, cp_w, awc_j):
    """Exertion ``E = 1 - W'bal / W'`` of Skiba's differential W'bal model [-].

    Above critical power W' is spent at ``P - CP``; below it recovers at
    ``(CP - P)(W' - W'bal) / W'``, i.e. the spent fraction decays with time
    constant ``W' / (CP - P)``.  With constant power over a segment the
    update is exact::

        E_i = E_{i-1} exp(-b_i t_i / W') + a_i t_i / W',
        a_i = max(P_i - CP, 0),  b_i = max(CP - P_i, 0).

    References
    ----------
    .. [1] P. F. Skiba et al., Eur. J. Appl. Physiol. 115, 703-713, 2015.
    """
    p = np.asarray(power_w, dtype=float)
    t = np.asarray(time_s, dtype=float)
    above = np.maximum(p - cp_w, 0.0) * t / awc_j
    decay = np.exp(-np.maximum(cp_w - p, 0.0) * t / awc_j)
    # E_i = decay_i E_{i-1} + above_i: a linear recursion, done in one pass
    out = np.empty_like(p)
    e = 0.0
    for i in range(p.size):
        e = decay[i] * e + above[i]
        out[i] = e
    return out
