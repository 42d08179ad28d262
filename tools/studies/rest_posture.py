#!/usr/bin/env python3
"""Why hand38 co-contracts in a resting hand held off its passive equilibrium, solved independently.

A resting forearm's EMG is a few per cent of its maximum. Held still at MCP 15, PIP 20, DIP 10
deg on every finger (elbow 90 deg, forearm mid-prone, wrist neutral: the UniBo "rest" gesture
of fixtures/validation/unibo_gestures.ron until 2026-12-21) hand38 made EDC, the interossei,
APL and FCU active. This script takes the held frame's torques and passive moments from `manus
simulate --bounds fmax` (so that every bound is 0..Fmax, known from the model table) and solves
min sum (F/Fmax)^2 subject to R F = tau - tau_passive, 0 <= F <= Fmax with scipy (the dual, as
index_open_hold.py does), then:
- each finger equation left out in turn (which equation buys the co-contraction);
- the little finger's flexors' MCP abduction moment arms set to zero (MyoArm's FDS5 and FDP5
  cross the little finger's MCP 4.0 and 2.6 mm from its abduction axis, FDS2 and FDP2 0.7 mm),
  and to MS-Human-700's (-1.66 and -1.82 mm about its own axis);
- the rest gesture as it is now (the posture where Kamper's curves vanish), for comparison.
What it shows (fixtures/models/README.md, "The resting hand"): the cost hangs on the little
finger's PIP and MCP-abduction equations. Flexing the little finger's PIP against its passive
extension moment takes FDS5 and FDP5, which also turn its MCP ulnarward; only PI3 (which also
extends the PIP) and EDC (one force over four fingers and the wrist) turn it back.

Run from the repository root after `cargo build --release -p manus`; needs numpy and scipy. Not
used by the tests.
"""
import csv
import io
import os
import re
import sys
import tempfile

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from index_open_hold import solve  # noqa: E402
from reserve_lp import ROOT, f_max, manus  # noqa: E402


def rest_posture():
    """The "rest" gesture's posture (degrees) from fixtures/validation/unibo_gestures.ron."""
    text = open(os.path.join(ROOT, "fixtures", "validation", "unibo_gestures.ron")).read()
    block = re.search(r'name: "rest", posture: \{(.*?)\}', text, re.S)
    if not block:
        sys.exit("no rest gesture in unibo_gestures.ron")
    return {k: float(v) for k, v in re.findall(r'"(\w+)": (-?[\d.]+)', block.group(1))}


def held_demand(posture, out):
    """The held frame's torque less passive moment, from a 0.5 s reach and 0.5 s hold."""
    body = ", ".join(f'"{k}": {v}' for k, v in posture.items())
    motion = os.path.join(out, "rest.ron")
    with open(motion, "w") as f:
        f.write(
            '(name: "rest", description: "the UniBo rest gesture, held", dt: 0.01,\n'
            ' base: {"elbow_flexion": 90.0, "pro_sup": 0.0, "deviation": 0.0, "flexion": 0.0},\n'
            f' postures: {{"rest": {{{body}}}}},\n'
            ' phases: [(name: "reach", duration: 0.5, to: "rest"),'
            ' (name: "hold", duration: 0.5, to: "rest")])\n'
        )
    results = os.path.join(out, "results")
    manus("simulate", "--motion", motion, "--out", results, "--bounds", "fmax")

    def last(name):
        lines = open(os.path.join(results, name)).read().splitlines()
        return np.array([float(x) for x in lines[-1].split("\t")[1:]])

    return last("torques.sto") - last("passive_torques.sto")


#: The rest gesture's posture until 2026-12-21 [deg].
EARLIER = {f"{j}{n}_flexion": v for n in range(2, 6) for j, v in (("mcp", 15.0), ("pm", 20.0), ("md", 10.0))}


def problem(posture):
    """Moment arms (dof x muscle), DoF and muscle names, bounds and the held frame's demand."""
    q = ",".join(["elbow_flexion=90"] + [f"{k}={v}" for k, v in posture.items()])
    rows = list(csv.reader(io.StringIO(manus("moment-arms", "--q", q, "--format", "csv"))))
    dofs, names = rows[0][2:], [r[0] for r in rows[1:]]
    r = np.array([[float(x) for x in row[2:]] for row in rows[1:]]).T  # dof x muscle
    with tempfile.TemporaryDirectory() as out:
        demand = held_demand(posture, out)
    return r, dofs, names, f_max(names), demand


def main():
    r, dofs, names, upper, demand = problem(EARLIER)

    def show(label, r, demand):
        f, residual = solve(r, demand, upper)
        top = sorted(zip(f / upper, names), reverse=True)[:6]
        shown = " ".join(f"{n} {a:.2f}" for a, n in top)
        print(f"{label:44s} cost {np.sum((f / upper) ** 2):.3f}  |R F - tau| {residual:.0e}  {shown}")

    print("Held at MCP 15, PIP 20, DIP 10 deg (F/Fmax of the most active muscles):")
    show("as built", r, demand)
    for i, d in enumerate(dofs):
        if not re.match(r"(mcp|pm|md)\d_", d):
            continue
        keep = [k for k in range(len(dofs)) if k != i]
        show(f"without {d} ({demand[i] * 1e3:+.1f} mN m)", r[keep], demand[keep])
    for muscles in (["FDS5"], ["FDP5"], ["FDS5", "FDP5"]):
        changed = r.copy()
        for m in muscles:
            changed[dofs.index("mcp5_abduction"), names.index(m)] = 0.0
        show(f"{' and '.join(muscles)} MCP5 abduction arm 0", changed, demand)
    # MS-Human-700's own FDSL and FDPL arms about its 5mcp_abduction at its neutral posture
    # (`manus moment-arms --mjcf target/xtask-ms-human/wrapper.xml --root humerus_r`, the
    # wrapper `cargo xtask build-model` writes): another model's geometry with its own axes,
    # not a measurement.
    changed = r.copy()
    for m, arm in (("FDS5", -1.66e-3), ("FDP5", -1.82e-3)):
        changed[dofs.index("mcp5_abduction"), names.index(m)] = arm
    show("FDS5, FDP5 at MS-Human-700's -1.66, -1.82 mm", changed, demand)
    now = rest_posture()
    r, dofs, names, upper, demand = problem(now)
    print("The rest gesture now, " + ", ".join(f"{k} {v:g}" for k, v in now.items() if k[-9] == "2") + " (each finger):")
    show("as built", r, demand)


if __name__ == "__main__":
    main()
