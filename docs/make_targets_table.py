#!/usr/bin/env python3
"""Write the "Holding the targets" section of docs/validation.md (markers `targets`).

What a rider keeps of the optimum's gain over constant critical power by
holding one power per section: the section means of the optimum (what
`plan.csv` held before issue 18), the targets solved for (the NLP with one
power per section, `pacing.targets`) per climb and per km, and N targets
fitted to the optimum.  Each figure is measured by simulating the held
plan, and each row names the command that reproduces it.

Run from the repository root: ``python docs/make_targets_table.py``.
"""
from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "validation.md"

CASES = [
    ("tracks/ecmi2009-proxy.csv", "ecmi2009", []),
    ("tracks/slovenia-hilly-27km-power-hr.tcx.gz", "amateur-75kg-cp250", []),
    ("tracks/slovenia-hilly-27km-power-hr.tcx.gz", "amateur-75kg-cp250", ["--model", "realistic"]),
]
PLANS = [("--plan", "climb"), ("--plan", "km"), ("--targets", "20"), ("--targets", "50"), ("--targets", "100"),
         ("--targets", "200")]


def run(args: list[str]) -> dict | str:
    """The --json output, or the one-line message of a failed solve (exit status 1)."""
    out = subprocess.run([sys.executable, "-m", "pacing", *args, "--json", "--quiet"], cwd=ROOT,
                         capture_output=True, text=True)
    if out.returncode == 1:
        return out.stderr.strip()
    if out.returncode != 0:
        raise SystemExit(f"pacing {' '.join(args)} failed: {out.stderr.strip()}")
    return json.loads(out.stdout)


def averaged(track: str, rider: str, options: list[str]) -> dict:
    """The optimum's section means per climb, ridden as they are (the pre-issue-18 plan.csv)."""
    import pacing
    from pacing.cli.args import load_model
    from pacing.cli import get_parser
    from pacing.plan import plan_power, power_plan

    args = get_parser().parse_args(["solve", track, *options])
    course = pacing.read_course(ROOT / track)
    model = load_model(args, course)
    r = pacing.resolve_rider(rider)
    optimum = pacing.solve(course, r, "nlp", model=model)
    base = pacing.baseline(course, r, model=model)
    held = pacing.simulate(course, r, plan_power(power_plan(optimum, "climb"), course), model=model)
    full = base.total_time_s - optimum.total_time_s
    return {"kept_pct": 100 * (base.total_time_s - held.total_time_s) / full, "max_exertion": held.max_exertion,
            "sections": len(power_plan(optimum, "climb"))}


def main() -> int:
    lines = ["Made by `python docs/make_targets_table.py`; each row also by the command beside it (its",
             "`targets` line and `--json` key).  \"Kept\" is the held plan's gain over constant critical power",
             "under the same model, as a share of the optimum's; both are measured by simulating the plan.", ""]
    for track, rider, options in CASES:
        model = " ".join(options) or "the report's model"
        lines += [f"**{track}**, rider `{rider}`, {model}:", "",
                  "| targets | sections | held time | kept | max exertion | command |", "|---|---|---|---|---|---|"]
        avg = averaged(track, rider, options)
        lines.append(f"| section means of the optimum per climb (the old plan.csv), not solved | "
                     f"{avg['sections']} | | {avg['kept_pct']:.1f} % | {avg['max_exertion']:.4f} | "
                     f"`python docs/make_targets_table.py` |")
        for flag, value in PLANS:
            args = ["solve", track, "--rider", rider, *options, flag, value]
            got = run(args)
            label = {"--plan": f"solved, per {value}", "--targets": f"solved, {value} fitted to the optimum"}[flag]
            if isinstance(got, str):
                lines.append(f"| {label} | | **failed** | | | `pacing {' '.join(args)}`: {got} |")
                continue
            t = got["targets"]
            lines.append(f"| {label} | {t['sections']} | {t['held_time_s']:.1f} s | {t['kept_pct']:.1f} % | "
                         f"{t['held_max_exertion']:.4f} | `pacing {' '.join(args)}` |")
        lines.append("")
    text = DOC.read_text()
    block = "\n".join(lines).rstrip() + "\n"
    new, count = re.subn(r"(<!-- begin targets -->\n).*?(<!-- end targets -->)", lambda m: m.group(1) + block +
                         m.group(2), text, flags=re.S)
    if count != 1:
        raise SystemExit(f"{DOC}: no <!-- begin targets --> ... <!-- end targets --> block")
    DOC.write_text(new)
    print(block)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
