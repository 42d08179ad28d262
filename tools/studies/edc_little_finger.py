#!/usr/bin/env python3
"""Whether EDC's closing activity in open-close comes from the little finger's flexor geometry.

The paper says EDC is active while the hand opens, above its level while it closes; hand38
has it the other way round (`cargo xtask validate`). fixtures/models/README.md ("Why EDC is
busier closing than opening") traces it to the little finger: FDS5 and FDP5, flexing its PIP,
also turn its MCP about the abduction axis (MyoArm's arms -4.0 and -2.6 mm at neutral), and
EDC's slip is what turns it back. This script re-solves open-close independently of manus's
solvers (every other frame of the closing and opening phases, `--bounds fmax` so that every
bound is 0..Fmax; frames that need reserves in that mode are left out; without hand38's joint
stops, `--no-stops`, which take load only where the fingers are straight, at the phases' ends)
with min sum (F/Fmax)^2, R F = tau - tau_passive, 0 <= F <= Fmax (the dual with scipy, as
index_open_hold.py does), and
prints EDC's mean F/Fmax while closing and while opening:
- with hand38's moment arms;
- with FDS5's and FDP5's MCP5 abduction arms scaled, at every posture, by the ratio of the
  independent MS-Human-700 model's arms to MyoArm's at neutral (-1.66 / -4.02 and
  -1.82 / -2.56 mm; MS-Human-700's own axes: another model's geometry, not a measurement);
- with those two arms at zero.
Run from the repository root after `cargo build --release -p manus`; needs numpy and scipy. Not
used by the tests.
"""
import csv
import os
import sys
import tempfile
import warnings

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from index_open_hold import solve  # noqa: E402
from reserve_lp import f_max, manus  # noqa: E402

#: MCP5 abduction arms at neutral [m]: MyoArm's (hand38's) and MS-Human-700's.
MYOARM = {"FDS5": -4.02e-3, "FDP5": -2.56e-3}
MS_HUMAN = {"FDS5": -1.66e-3, "FDP5": -1.82e-3}


def table(path):
    """An OpenSim storage file's column names (after `time`) and rows."""
    lines = open(path).read().splitlines()
    header = lines.index("endheader")
    names = lines[header + 1].split("\t")[1:]
    rows = [[float(x) for x in line.split("\t")] for line in lines[header + 2:] if line.strip()]
    return names, rows


def main():
    with tempfile.TemporaryDirectory() as out:
        results = os.path.join(out, "results")
        manus("simulate", "--motion", "open-close", "--bounds", "fmax", "--no-stops",
              "--write-moment-arms", "--out", results)
        dofs, torques = table(os.path.join(results, "torques.sto"))
        _, passive = table(os.path.join(results, "passive_torques.sto"))
        names, _ = table(os.path.join(results, "forces.sto"))
        _, reserves = table(os.path.join(results, "reserves.sto"))
        arms = {}
        for row in csv.DictReader(open(os.path.join(results, "moment_arms.csv"))):
            r = arms.setdefault(round(float(row["time"]), 4), np.zeros((len(dofs), len(names))))
            r[dofs.index(row["dof"]), names.index(row["muscle"])] = float(row["r_m"])
    upper = f_max(names)
    needs_reserves = {round(row[0], 4) for row in reserves if any(x != 0.0 for x in row[1:])}
    print(f"left out (reserves with --bounds fmax): t = {sorted(needs_reserves)} s")
    edc, abduction = names.index("EDC"), dofs.index("mcp5_abduction")
    warnings.filterwarnings("ignore", category=RuntimeWarning)
    for label, target in (("hand38", None), ("FDS5, FDP5 at MS-Human-700's ratio", MS_HUMAN),
                          ("FDS5, FDP5 MCP5 abduction arms 0", {"FDS5": 0.0, "FDP5": 0.0})):
        closing, opening = [], []
        for k, (tau, tau_p) in enumerate(zip(torques, passive)):
            t = round(tau[0], 4)
            if k % 2 or not 0.3 < t <= 1.7 or t in needs_reserves:
                continue
            r = arms[t].copy()
            for m, arm in (target or {}).items():
                r[abduction, names.index(m)] *= arm / MYOARM[m]
            f, residual = solve(r, np.array(tau[1:]) - np.array(tau_p[1:]), upper)
            if not residual < 1e-6:
                sys.exit(f"t = {t}: the dual did not converge (|R F - tau| {residual})")
            (closing if t <= 1.0 else opening).append(f[edc] / upper[edc])
        print(f"{label:36s} EDC F/Fmax closing {np.mean(closing):.3f}, opening {np.mean(opening):.3f}")


if __name__ == "__main__":
    main()
