#!/usr/bin/env python3
"""Write the model-extension table of docs/model.md (section `extensions`).

For the proxy (rider ecmi2009) and the bundled Slovenia ride (rider
tracks/riders/amateur-75kg-cp250.toml), the optimal time and the gain over
constant critical power under the report's model and with each extension
switched on.  Every row names the command that reproduces it.

Run from the repository root: ``python docs/make_model_table.py``.
"""
from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "model.md"

COURSES = [
    ("tracks/ecmi2009-proxy.csv", "ecmi2009"),
    ("tracks/slovenia-hilly-27km-power-hr.tcx.gz", "tracks/riders/amateur-75kg-cp250.toml"),
]
VARIANTS = [
    ("report's model", []),
    ("+ acceleration (standing start, wheel inertia 1.45 kg)", ["--inertia", "--start-speed", "0"]),
    ("+ wind 4 m/s from the west", ["--wind", "4@270"]),
    ("+ W'bal (Skiba 2015)", ["--fatigue", "wbal"]),
    ("+ drivetrain efficiency 0.976", ["--efficiency", "0.976"]),
    ("+ air density from altitude (ISA)", ["--air-density", "altitude"]),
    ("+ braking: grip 0.6, cap 70 km/h", ["--grip", "0.6", "--max-speed", "70"]),
    ("realistic preset (all but wind)", ["--preset", "realistic"]),
]


def run(args: list[str]) -> dict:
    out = subprocess.run([sys.executable, "-m", "pacing", *args, "--json", "--quiet"], cwd=ROOT,
                         capture_output=True, text=True)
    if out.returncode not in (0, 1):
        raise SystemExit(f"pacing {' '.join(args)} failed: {out.stderr.strip()}")
    return json.loads(out.stdout)


def main() -> int:
    lines = []
    for track, rider in COURSES:
        lines += [f"**{track}**, rider `{rider}`:", "",
                  "| model | constant CP | optimal | gain | IPOPT iterations | command |", "|---|---|---|---|---|---|"]
        for label, options in VARIANTS:
            rows = run(["compare", track, "--rider", rider, "--loops", "1", *options])
            const = next(r for r in rows if r["method"] == "constant")
            best = next(r for r in rows if r["method"] == "nlp")
            nlp = run(["solve", track, "--rider", rider, "--method", "nlp", *options])
            assert abs(nlp["total_time_s"] - best["total_time_s"]) < 1e-6 * best["total_time_s"]
            command = f"`pacing compare {track} --rider {rider} {' '.join(options)}`".replace("  ", " ")
            flag = "" if nlp["success"] else " (failed)"
            lines.append(f"| {label} | {const['time_hms']} | {best['time_hms']}{flag} | "
                         f"{best['gain_pct']:.2f} % | {nlp['iterations']} | {command} |")
        lines.append("")
    body = "\n".join(lines)
    block = f"<!-- begin extensions -->\n{body}\n<!-- end extensions -->"
    text = DOC.read_text() if DOC.exists() else "# Model\n"
    pattern = re.compile(r"<!-- begin extensions -->.*?<!-- end extensions -->", re.S)
    text = pattern.sub(lambda _m: block, text) if pattern.search(text) else text.rstrip() + "\n\n" + block + "\n"
    DOC.write_text(text)
    print(body)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
