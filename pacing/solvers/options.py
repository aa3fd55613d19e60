"""The options of each solver: one frozen dataclass per method (scipy's ``options=``).

`pacing.solve` takes ``options=`` as an instance or a mapping, or the
fields as keywords; an unknown key is an `InputError` naming it.  The CLI
flags, the batch manifest's option tables and the web form are derived
from these fields (`pacing.options`).
"""
from __future__ import annotations

import contextlib
import functools
import io
import os
import sys
import tempfile
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..limits import MAX_POWER_W, MIN_DELTA_P_W
from ..options import Options, option
from ..validate import check_array, check_number

#: IPOPT options a user may not set: they read or write files (nothing is written outside --out).
FORBIDDEN_IPOPT_OPTIONS = ("output_file", "option_file_name", "print_options_documentation")


def _flush_c_stdio() -> None:
    """fflush(NULL): the C library's buffered output written out (a no-op where there is no libc)."""
    try:
        import ctypes

        ctypes.CDLL(None).fflush(None)
    except (OSError, AttributeError):
        pass


@contextmanager
def _c_stdout():
    """What C code prints on file descriptor 1 meanwhile, in a file (IPOPT prints option errors there)."""
    sys.stdout.flush()
    saved = os.dup(1)
    with tempfile.TemporaryFile() as captured:
        os.dup2(captured.fileno(), 1)
        try:
            yield captured
        finally:
            _flush_c_stdio()  # what C buffered goes to the file, not to the terminal once fd 1 is back
            os.dup2(saved, 1)
            os.close(saved)


@functools.lru_cache(maxsize=256)
def _ipopt_error(key: str, value) -> str | None:
    """Why IPOPT refuses option `key` = `value` (its own words, one line), or None."""
    import casadi as ca

    x = ca.MX.sym("x")
    python_side = io.StringIO()  # CasADi's Python bindings send IPOPT's journal to sys.stdout
    with _c_stdout() as printed, contextlib.redirect_stdout(python_side):
        try:
            ca.nlpsol("pacing_option_check", "ipopt", {"x": x, "f": x * x},
                      {"print_time": False, "ipopt": {"print_level": 0, "sb": "yes", key: value}})
        except RuntimeError as exc:
            error = str(exc)
        else:
            return None
        printed.seek(0)
        said = printed.read().decode("utf-8", "replace") + "\n" + python_side.getvalue()
    for line in said.splitlines():  # "Setting: "99" is not a valid setting for Option: print_level. ..."
        if line.strip().startswith(("Setting:", "Tried to set")):
            return " ".join(line.split())
    last = [ln for ln in error.splitlines() if ln.strip()][-1]
    return " ".join(last.split(":", 2)[-1].split()) if "ipopt_interface.cpp" in last else " ".join(last.split())


def check_ipopt_options(options) -> None:
    """`InputError` naming the first IPOPT option that IPOPT itself would refuse (unknown name, bad value).

    Each option is tried on a one-variable problem (a few milliseconds,
    once per option and value in a process), so a bad option is an error
    when the options are given (a manifest at load, a flag), not a failed
    solve later; what IPOPT prints about it is caught, not shown.
    """
    for key, value in options.items():
        if key in FORBIDDEN_IPOPT_OPTIONS:
            raise InputError(f"nlp option ipopt_options: {key!r} is not allowed (it reads or writes files)")
        if isinstance(value, bool) or not isinstance(value, (str, int, float)):
            raise InputError(f"nlp option ipopt_options: {key} must be a string or a number, got {value!r}")
        if isinstance(value, float):
            check_number(value, f"nlp option ipopt_options: {key}")
        reason = _ipopt_error(key, value)
        if reason is not None:
            raise InputError(f"nlp option ipopt_options: {key} = {value!r}: {reason}")


@dataclass(frozen=True)
class ConstantOptions(Options):
    """Ride at one power throughout (`pacing.solvers.constant`)."""

    label = "constant option"

    power_w: float | None = option(None, "the power (default: the rider's critical power)", kind="float",
                                   unit="W", low=0, low_open=True, high=MAX_POWER_W, flag="--power")
    best: bool = option(False, "instead, the highest constant power that never exhausts the rider",
                        flag="--best-constant")


@dataclass(frozen=True)
class HeuristicOptions(Options):
    """The report's greedy heuristic (`pacing.solvers.heuristic`)."""

    label = "heuristic option"

    loops: int = option(20, "independent greedy runs, the fastest is kept", low=1, high=10_000)
    rng: object = option(2009, "random seed (an int >= 0; from Python also a numpy Generator, or None)",
                         kind="any", nullable=True, flag="--seed", cli_kind="int")
    delta_p_w: float = option(10.0, "power step deltaP", unit="W", low=MIN_DELTA_P_W, high=500.0, flag="--delta-p")
    p_down_w: float | None = option(None, "initial power on descents Pd (default 0: freewheel)", kind="float",
                                    unit="W", low=0, high=MAX_POWER_W, flag="--p-down")
    p_init_w: object = option(None, "initial power elsewhere, one value or one per segment (default: CP)",
                              kind="any", unit="W", flag="--p-init", cli_kind="float")
    progress: bool = option(False, "a progress bar over the loops on stderr", flag="")

    def _check(self):
        rng = self.rng
        if rng is not None and not isinstance(rng, np.random.Generator):
            check_number(rng, "heuristic option rng (--seed)", low=0, high=2**63 - 1, integer=True)
            object.__setattr__(self, "rng", int(rng))
        if self.p_init_w is not None:
            if np.ndim(self.p_init_w) == 0:
                value = check_number(self.p_init_w, "heuristic option p_init_w", low=0, high=MAX_POWER_W, unit="W")
            else:
                value = tuple(check_array(self.p_init_w, "p_init_w", low=0, high=MAX_POWER_W))
            object.__setattr__(self, "p_init_w", value)


@dataclass(frozen=True)
class NLPOptions(Options):
    """The NLP solved by IPOPT through CasADi (`pacing.solvers.nlp`)."""

    label = "nlp option"

    warm_start: object = option("constant", "initial guess: the best constant power, a run of the "
                                "heuristic, or the exact solver's plan of the report's model (from Python also a "
                                "Result)", kind="any", choices=("constant", "heuristic", "exact"), cli_kind="choice")
    tol: float = option(1e-8, "IPOPT's convergence tolerance", unit="-", low=1e-12, high=1e-2)
    max_iter: int = option(3000, "IPOPT's iteration limit; a solve that hits it fails", low=0, high=100_000)
    p_min_w: float = option(0.0, "lowest power of the plan", unit="W", low=0, high=MAX_POWER_W, flag="--p-min")
    p_max_w: float | None = option(None, "highest power of the plan (default 0.95 Pm, the report's cap)",
                                   kind="float", unit="W", low=0, low_open=True, high=MAX_POWER_W, flag="--p-max")
    sensitivities: bool = option(True, "seconds gained per unit of CP, W', mass and drag area", flag="")
    reuse: bool = option(True, "reuse the built NLP of this segment count and structure", flag="")
    ipopt_options: object = option(None, "IPOPT options that override the defaults", kind="mapping", flag="")
    sections_m: object = option(None, "hold one power per section: the sections' starts along the course",
                                kind="any", unit="m", flag="")
    formulation: str = option("auto", "the NLP's variables: (P, v, E) for steady models and (t, W, q, E) with "
                              "inertia (auto), or (t, W, E) for steady models too (work-time)",
                              choices=("auto", "work-time"))
    refine_rounds: int = option(8, "with inertia: rounds of cutting segments where the plan is not tight or not "
                                "the ride (0: none)", low=0, high=50)
    slack_rtol: float = option(1e-4, "with inertia: kinematic slack, as a fraction of a segment's time, above "
                               "which the segment is cut", unit="-", low=1e-9, high=0.5)
    replay_rtol: float = option(1e-3, "with inertia: largest difference between the NLP's finish time and "
                                "simulate's ride of the plan, relative (also the exertion's excess over 1)",
                                unit="-", low=1e-6, high=0.1)
    gap_rtol: float = option(1e-4, "with inertia: largest gap between the plan and the relaxed optimum (a lower "
                             "bound) for certified_global, relative", unit="-", low=1e-9, high=0.1)
    refine_min_m: float = option(0.5, "with inertia: segments shorter than twice this are not cut", unit="m",
                                 low=0.01, high=1000.0)
    wbal_cp3_start: bool = option(True, "W'bal: also solve from the convex CP3 optimum and keep the faster plan")
    heuristic_options: object = option(None, "options of the heuristic run a warm start 'heuristic' makes "
                                       "(default: one loop)", kind="any", flag="")

    def _check(self):
        from ..result import Result

        if not (isinstance(self.warm_start, Result) or self.warm_start in ("constant", "heuristic", "exact")):
            raise InputError(f"nlp option warm_start must be 'constant', 'heuristic', 'exact' or a Result, "
                             f"got {self.warm_start!r}")
        check_ipopt_options(self.ipopt_options or {})
        if self.sections_m is not None:
            starts = check_array(np.ravel(self.sections_m), "nlp option sections_m", low=0, item="section")
            if starts.size == 0 or np.any(np.diff(starts) <= 0):
                raise InputError("nlp option sections_m: section starts [m] must increase")
            object.__setattr__(self, "sections_m", tuple(float(x) for x in starts))
        heuristic = self.heuristic_options
        if not isinstance(heuristic, HeuristicOptions):
            base = HeuristicOptions(loops=1)
            heuristic = HeuristicOptions.from_mapping(heuristic or {}, "nlp option heuristic_options", base=base)
        object.__setattr__(self, "heuristic_options", heuristic)
        if self.p_max_w is not None and not self.p_min_w < self.p_max_w:
            raise InputError(f"nlp options: p_min_w {self.p_min_w:g} W must be below p_max_w {self.p_max_w:g} W")

    def to_dict(self) -> dict:
        out = super().to_dict()
        out["heuristic_options"] = self.heuristic_options.to_dict()
        if not isinstance(out["warm_start"], str):
            out["warm_start"] = f"Result({self.warm_start.method})"
        return out


@dataclass(frozen=True)
class ExactOptions(Options):
    """The exact dual dynamic programme of the report's model (`pacing.solvers.exact`)."""

    label = "exact option"

    tol: float = option(1e-13, "largest error of the exertion at the end of an arc", unit="-", low=1e-15,
                        high=1e-6, flag="--exact-tol")
    max_iter: int = option(200, "Newton iterations per arc price; a solve that hits it fails", low=5,
                           high=100_000, flag="--exact-max-iter")
    p_min_w: float = option(0.0, "lowest power of the plan (below the critical power)", unit="W", low=0,
                            high=5000, flag="")
    p_max_w: float | None = option(None, "highest power of the plan (default 0.95 Pm, the report's cap)",
                                   kind="float", unit="W", low=0, low_open=True, high=5000, flag="")

    def _check(self):
        if self.p_max_w is not None and not self.p_min_w < self.p_max_w:
            raise InputError(f"exact options: p_min_w {self.p_min_w:g} W must be below p_max_w {self.p_max_w:g} W")
