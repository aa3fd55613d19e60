"""Trainer files of a plan for indoor rehearsal: ZWO (Zwift), ERG and MRC.

Indoors there is no terrain: a smart trainer in ERG mode holds a power for
a time.  Each section becomes a step of its **planned split time** at its
target power, so the rider rehearses the plan's sequence of efforts with the
durations the plan expects outdoors.

``workout.zwo``
    Zwift's XML workout: a ``SteadyState`` per section, ``Duration`` in
    whole seconds and ``Power`` as a fraction of FTP (4 decimals, 0.01 % of
    FTP), with a ``textevent`` naming the section.  Durations are the
    differences of the rounded elapsed times, so the total is the plan's
    time to the second and no error accumulates; a section that rounds to
    0 s (shorter than half a second) is left out.
``workout.erg``, ``workout.mrc``
    The text format of ERG and MRC files (``[COURSE HEADER]`` and
    ``[COURSE DATA]``) that trainer apps import (TrainerRoad, GoldenCheetah
    and others): two points per section, at its start and its end time,
    in minutes (4 decimals, 6 ms); ERG in whole watts (``MINUTES WATTS``,
    with an ``FTP`` line), MRC in percent of FTP (``MINUTES PERCENT``, 2
    decimals).  Line ends are CRLF, as the format's Windows-born readers
    expect.
"""
from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np

#: Decimals of the time column of ERG and MRC files [minutes].
MINUTE_DECIMALS = 4


def zwo_durations_s(sections) -> np.ndarray:
    """Whole-second durations of the ZWO steps: differences of the rounded elapsed times [s]."""
    return np.diff(np.round(sections.edge_time_s)).astype(int)


def zwo(sections, ftp_w: float, *, name: str, description: str) -> bytes:
    """``workout.zwo``: one ``SteadyState`` per section (see the module doc)."""
    root = ET.Element("workout_file")
    ET.SubElement(root, "author").text = "pacing"
    ET.SubElement(root, "name").text = name
    ET.SubElement(root, "description").text = description
    ET.SubElement(root, "sportType").text = "bike"
    tags = ET.SubElement(root, "tags")
    ET.SubElement(tags, "tag", name="PACING")
    workout = ET.SubElement(root, "workout")
    for i, seconds in enumerate(zwo_durations_s(sections)):
        if seconds <= 0:
            continue
        step = ET.SubElement(workout, "SteadyState", Duration=str(int(seconds)),
                             Power=f"{sections.power_w[i] / ftp_w:.4f}")
        grade = sections.grade_pct[i]
        where = f"km {sections.start_m[i] / 1000:.1f}-{sections.end_m[i] / 1000:.1f}"
        if np.isfinite(grade):
            where += f", {grade:+.1f} %"
        ET.SubElement(step, "textevent", timeoffset="0", message=f"{sections.name(i)} ({where})")
    ET.indent(root)
    return b'<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode").encode("utf-8") + b"\n"


def _text_file(sections, *, name: str, description: str, file_name: str, unit: str, values,
               ftp_line: str | None, value_format: str) -> bytes:
    header = ["[COURSE HEADER]", "VERSION = 2", "UNITS = METRIC", f"DESCRIPTION = {_one_line(name)}: "
              f"{_one_line(description)}", f"FILE NAME = {file_name}"]
    if ftp_line:
        header.append(ftp_line)
    header += [f"MINUTES {unit}", "[END COURSE HEADER]", "[COURSE DATA]"]
    minutes = sections.edge_time_s / 60.0
    rows = []
    for i, v in enumerate(values):
        for t in (minutes[i], minutes[i + 1]):
            rows.append(f"{t:.{MINUTE_DECIMALS}f}\t{v:{value_format}}")
    lines = header + rows + ["[END COURSE DATA]"]
    return ("\r\n".join(lines) + "\r\n").encode("utf-8")


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


def erg(sections, ftp_w: float, *, name: str, description: str) -> bytes:
    """``workout.erg``: minutes and whole watts (see the module doc)."""
    watts = [int(round(p)) for p in sections.power_w]
    return _text_file(sections, name=name, description=description, file_name="workout.erg", unit="WATTS",
                      values=watts,
                      ftp_line=f"FTP = {ftp_w:g}", value_format="d")


def mrc(sections, ftp_w: float, *, name: str, description: str) -> bytes:
    """``workout.mrc``: minutes and percent of FTP (see the module doc)."""
    percent = [100.0 * p / ftp_w for p in sections.power_w]
    return _text_file(sections, name=name, description=description, file_name="workout.mrc", unit="PERCENT",
                      values=percent,
                      ftp_line=None, value_format=".2f")
