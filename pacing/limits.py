"""The limits on what a user may give, each with its reason: the one home for them.

Every file, number and batch a user gives is bounded, so that no input,
however large or small, makes `pacing` read, compute or write without end.
A value beyond a limit is an `pacing.InputError` (one line, exit status 2)
that names the limit, raised *before* the work it would cause.  The limits
are physical where the input is physical (a course longer than any race,
a grade steeper than any road), and otherwise sized so that the largest
input allowed still runs on a laptop: the memory of reading a file at the
limits is measured in ``docs/benchmarks.md`` (``benchmarks/bench_memory.py``).
``docs/cli.md`` ("Limits") lists them for users.
"""
from __future__ import annotations

# -- files -----------------------------------------------------------------------
#: Largest course, ride, power or wind file, before and after gunzip [bytes].
MAX_FILE_BYTES = 200 * 1024 * 1024
#: Largest rider file or batch manifest [bytes]: a TOML file a person writes.
MAX_TOML_BYTES = 1024 * 1024
#: A pipe (``/dev/stdin``, a FIFO) that sends nothing for this long is given up [s].
PIPE_IDLE_TIMEOUT_S = 30.0
#: Most points a course file may hold: 58 days of a 1 Hz recording, or a
#: route of 5,000 km with a point every metre.
MAX_POINTS = 5_000_000
#: Longest line of a CSV file [bytes] (a row holds two or three numbers).
MAX_CSV_LINE_BYTES = 64 * 1024

# -- courses ---------------------------------------------------------------------
#: Most segments of a course the solvers take: 10,000 km at the GPS default
#: of 100 m.  The NLP needs about 1 GB and 20 s at this size (docs/benchmarks.md).
MAX_SEGMENTS = 100_000
#: Longest course [m]: twice the Race Across America.
MAX_LENGTH_M = 10_000_000.0
#: Largest east or north coordinate of a course [m]: half the equator.
MAX_COORDINATE_M = 20_037_508.0
#: Largest elevation, or elevation below a start at 0, of a course [m]: more
#: than any road climbs (Everest is 8,849 m) or descends (the Dead Sea shore is at -430 m).
MAX_ELEVATION_M = 10_000.0
#: Elevations of a GPS file outside this range [m] are errors, not terrain.
GPS_ELEVATION_RANGE_M = (-1000.0, 9000.0)
#: Shortest segment a user may ask the resampling for [m] (0 keeps the file's points):
#: shorter than a bicycle is not a resolution any plan can act on.
MIN_SEGMENT_LENGTH_M = 1.0

# -- riders and plans --------------------------------------------------------------
#: Most power a plan, a power file or a rider's maximum power may have [W]: twice
#: the best track sprinters' peak (about 2,500 W).
MAX_POWER_W = 5000.0

# -- solvers ---------------------------------------------------------------------
#: Smallest power step deltaP of the heuristic [W]: below the resolution of a power meter.
MIN_DELTA_P_W = 1.0
#: Most power levels the heuristic may tabulate: segments x (0.95 Pm - initial power) / deltaP.
#: Each level keeps five floats (power, time, gain, exertion, cap), so this is 400 MB.
MAX_HEURISTIC_LEVELS = 10_000_000
#: Most levels x loops of a heuristic run: each loop accepts at most one step per level.  The
#: report's proxy (1,000 segments, deltaP 10 W) has about 80,000 levels, so any loop count is allowed.
MAX_HEURISTIC_WORK = 2e9

# -- batch and the web ------------------------------------------------------------
#: Most cases of a batch manifest: a guard against a sweep with a typo (step 0.001 instead of 10).
MAX_CASES = 100_000
#: Most worker processes of a batch (``--jobs``).
MAX_JOBS = 256
