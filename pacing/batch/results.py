"""The results table: one row per case, made from the case files, and a comparison of two tables."""
from __future__ import annotations

import csv
import io
import json
import math
from pathlib import Path

from ..output import write_text_atomic
from ..result import hms
from .manifest import RIDER_FIELDS, Case, canonical

#: Columns of results.csv.  Inputs first, then the outcome; `wall_time_s` is
#: the only column that differs between two runs of the same manifest.
COLUMNS = (
    "id", "course", "segments", "distance_m", "rider", *RIDER_FIELDS, "model", "method", "options",
    "status", "total_time_s", "time_hms", "constant_time_s", "gain_s", "gain_pct", "avg_power_w", "final_exertion",
    "max_exertion", "iterations", "warm_start", "message", "wall_time_s",
)
#: Outcome columns shown only for a plan the solver vouches for.
PLAN_COLUMNS = ("total_time_s", "time_hms", "gain_s", "gain_pct", "avg_power_w", "final_exertion", "max_exertion")
#: Columns a comparison of two runs ignores.
VOLATILE = ("wall_time_s",)
STATUSES = ("ok", "failed", "error", "pending")


def case_record(case: Case, course, output: dict | None) -> dict:
    """The case file's contents: the case's inputs and its output (None: not yet run)."""
    record = {"id": case.id, "source": case.source, "course": case.course.label,
              "course_options": dict(case.course.options), "rider": case.rider_label,
              "rider_fields": case.rider, "model": case.model, "method": case.method, "options": case.options}
    if course is not None and not isinstance(course, str):
        record["segments"] = course.n_segments
        record["distance_m"] = course.length_m
    if output is None:
        record.update(status="pending", message="")
    else:
        record.update({k: v for k, v in output.items() if k != "id"})
    return record


def row(case: Case, record: dict | None, course=None) -> dict:
    """One row of results.csv from a case file's record (None: pending)."""
    out = dict.fromkeys(COLUMNS, "")
    record = record or case_record(case, course, None)
    out.update(id=case.id, course=case.course.label, rider=case.rider_label, method=case.method,
               options=canonical(case.options) if case.options else "",
               model=canonical(case.model) if case.model else "")
    for key in ("segments", "distance_m"):
        out[key] = record.get(key, "")
    for key in RIDER_FIELDS:
        out[key] = (case.rider or {}).get(key, "")
    for key in ("status", "constant_time_s", "iterations", "warm_start", "message", "wall_time_s"):
        out[key] = record.get(key, "")
    if record.get("status") == "ok":
        for key in PLAN_COLUMNS:
            out[key] = record.get(key, "")
        out["time_hms"] = hms(record["total_time_s"])
    elif record.get("status") in ("failed", "error"):
        out["iterations"] = record.get("iterations", "")
    out["message"] = " ".join(str(out["message"]).split())  # one line per row
    return out


def format_csv(rows: list[dict]) -> str:
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=COLUMNS, lineterminator="\n")
    writer.writeheader()
    for r in rows:
        writer.writerow({k: _cell(v) for k, v in r.items()})
    return buf.getvalue()


def _cell(v) -> str:
    if v is None:
        return ""
    if isinstance(v, float):
        return "" if math.isnan(v) else repr(v)  # repr: the shortest text that reads back to the same float
    return str(v)


def write_results(path: str | Path, rows: list[dict]) -> Path:
    """Write results.csv atomically, sorted by case id so that two runs compare line by line."""
    rows = sorted(rows, key=lambda r: r["id"])
    return write_text_atomic(path, format_csv(rows))


def read_results(path: str | Path) -> list[dict]:
    with open(path, newline="", encoding="utf-8") as fh:
        return list(csv.DictReader(fh))


def compare_results(a: str | Path, b: str | Path, rtol: float = 1e-6) -> list[str]:
    """Differences between two results.csv files (empty: the same results).

    Numbers agree to `rtol` relative; text must be equal; `wall_time_s` is
    ignored.
    """
    ra, rb = read_results(a), read_results(b)
    diffs = []
    if [r["id"] for r in ra] != [r["id"] for r in rb]:
        only_a = sorted({r["id"] for r in ra} - {r["id"] for r in rb})
        only_b = sorted({r["id"] for r in rb} - {r["id"] for r in ra})
        return [f"different cases: {len(only_a)} only in {a}, {len(only_b)} only in {b}"]
    for x, y in zip(ra, rb):
        for key in COLUMNS:
            if key in VOLATILE:
                continue
            u, v = x.get(key, ""), y.get(key, "")
            if u == v:
                continue
            try:
                fu, fv = float(u), float(v)
            except ValueError:
                diffs.append(f"case {x['id']}: {key}: {u!r} != {v!r}")
                continue
            if not math.isclose(fu, fv, rel_tol=rtol, abs_tol=1e-12):
                diffs.append(f"case {x['id']}: {key}: {u} != {v} (relative {abs(fu - fv) / max(abs(fu), abs(fv)):.1e})")
    return diffs


def load_record(path: Path) -> dict | None:
    """A case file's record, or None if it is missing or unreadable."""
    try:
        with open(path, encoding="utf-8") as fh:
            record = json.load(fh)
    except (OSError, ValueError):
        return None
    return record if isinstance(record, dict) and record.get("status") in STATUSES else None
