#!/usr/bin/env python3
"""How much of the paper's failing claims hangs on the finger DIPs' torque equations.

In hand38 each DIP is a DoF the movement prescribes, so its torque equation binds the muscles
like any other: where the passive moments (damping above all) ask for a DIP-to-PIP torque ratio
no hood muscle makes per newton, the optimum buys it with a co-contraction against FDP
(fixtures/models/README.md, "The release into the open hold"). A real DIP is tied to its PIP by
the dorsal apparatus and the oblique retinacular ligament; many hand models couple the two
angles instead (a coordinate coupler: DIP = k PIP). This script re-solves every frame of
open-close and pinch, independently of manus's solvers, three ways:
- as is: min sum (F/Fmax)^2 subject to R F = tau - tau_passive - tau_stops and 0 <= F <= Fmax
  (`--bounds fmax`, so every bound is known from the model table; the stops' reactions are
  manus's, held);
- coupled: each finger's DIP and PIP may also take a free reaction along (DIP +1, PIP -k),
  k = 2/3, what a rigid coupler DIP = 2/3 PIP would carry (hand38's dorsal band has that
  ratio; a study only: the movement's DIP is not 2/3 of its PIP, so the coupler is not
  kinematically exact here);
- DIP free: the four DIP equations left out (any DIP torque the muscles leave is carried),
  the limit of what a DIP mechanism could do.
For each it prints EIP's largest activation (F/Fmax) and when, EDC's mean while the hand opens
and closes (open-close), and EIP's and EDC's largest in the pinch. fixtures/models/README.md
("The release into the open hold") quotes its output. A study of the formulation, not a change
to the model.

Run from the repository root after `cargo build --release -p manus`; needs numpy and scipy. Not
used by the tests.
"""
import csv
import os
import sys
import tempfile

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from reserve_lp import f_max, manus, qp_forces  # noqa: E402

COUPLING = 2.0 / 3.0
FREE = 1e3  # bound of a reaction column [N m]: its cost (s / FREE)^2 is nil


def table(out, name):
    lines = open(os.path.join(out, name)).read().splitlines()
    header = lines.index("endheader")
    columns = lines[header + 1].split("\t")
    rows = np.array([[float(x) for x in line.split("\t")] for line in lines[header + 2:]])
    return columns[1:], rows[:, 0], rows[:, 1:]


def moment_arms(out, dofs, names):
    """Per frame, the dof x muscle moment-arm matrix from moment_arms.csv."""
    frames = {}
    with open(os.path.join(out, "moment_arms.csv")) as f:
        for row in csv.DictReader(f):
            r = frames.setdefault(row["time"], np.zeros((len(dofs), len(names))))
            r[dofs.index(row["dof"]), names.index(row["muscle"])] = float(row["r_m"])
    return [frames[k] for k in sorted(frames, key=float)]


def solve(r, demand, lower, upper):
    """Forces of min sum (F/upper)^2, R F = demand, lower <= F <= upper, and max |R F - tau|."""
    f, gap = qp_forces(r, demand, upper, lower, gtol=1e-12)
    return f, np.max(np.abs(gap))


def run(motion, out):
    manus("simulate", "--motion", motion, "--bounds", "fmax", "--write-moment-arms", "--out", out)
    dofs, time, tau = table(out, "torques.sto")
    _, _, passive = table(out, "passive_torques.sto")
    _, _, stops = table(out, "stop_torques.sto")
    names, _, theirs = table(out, "forces.sto")
    _, _, reserves = table(out, "reserves.sto")
    # Frames no forces within 0..Fmax balance (manus needed reserves there) have no answer as
    # is (the dual is unbounded); they are left out of every formulation alike.
    ok = np.all(np.abs(reserves) < 1e-4, axis=1)
    arms = [a for a, k in zip(moment_arms(out, dofs, names), ok) if k]
    return dofs, names, time[ok], (tau - passive - stops)[ok], arms, theirs[ok], int((~ok).sum())


def variants(dofs, names, demand, arms):
    """EIP and EDC activations per frame under each formulation, and the worst residual."""
    upper = f_max(names)
    n = len(names)
    pip = [dofs.index(f"pm{k}_flexion") for k in range(2, 6)]
    dip = [dofs.index(f"md{k}_flexion") for k in range(2, 6)]
    coupler = np.zeros((len(dofs), 4))
    for c, (p, d) in enumerate(zip(pip, dip)):
        coupler[d, c], coupler[p, c] = 1.0, -COUPLING
    keep = [j for j in range(len(dofs)) if j not in dip]
    out = {}
    for label in ("as is", "coupled", "DIP free"):
        act, worst = [], 0.0
        for r, tau in zip(arms, demand):
            if label == "as is":
                f, res = solve(r, tau, np.zeros(n), upper)
            elif label == "coupled":
                f, res = solve(np.hstack([r, coupler]), tau, np.r_[np.zeros(n), np.full(4, -FREE)],
                               np.r_[upper, np.full(4, FREE)])
                f = f[:n]
            else:
                f, res = solve(r[keep], tau[keep], np.zeros(n), upper)
            act.append(f / upper)
            worst = max(worst, res)
        out[label] = (np.array(act), worst)
    return out


def main():
    if not os.path.exists(os.path.join("target", "release", "manus")):
        sys.exit("target/release/manus is missing: run `cargo build --release -p manus` first")
    with tempfile.TemporaryDirectory() as work:
        oc = run("open-close", os.path.join(work, "oc"))
        pinch = run("pinch", os.path.join(work, "pinch"))
    dofs, names, time, demand, arms, theirs, left_out = oc
    eip, edc = names.index("EIP"), names.index("EDC")
    opening = (time >= 1.0 - 1e-9) & (time < 1.7 - 1e-9)
    closing = (time >= 0.3 - 1e-9) & (time < 1.0 - 1e-9)
    oc_v = variants(dofs, names, demand, arms)
    gap = np.max(np.abs(oc_v["as is"][0] * f_max(names) - theirs))
    p_dofs, p_names, p_time, p_demand, p_arms, _, p_left_out = pinch
    print(f"frames left out (reserves with --bounds fmax): open-close {left_out}, pinch {p_left_out}; "
          f"as is against manus's forces: largest gap {gap:.3f} N")
    p_v = variants(p_dofs, p_names, p_demand, p_arms)
    print("formulation  EIP max (t [s])  EDC opening  EDC closing   pinch: EIP max  EDC max  "
          "worst |R F - tau| [N m]")
    for label in ("as is", "coupled", "DIP free"):
        a, worst = oc_v[label]
        pa, pworst = p_v[label]
        k = int(np.argmax(a[:, eip]))
        print(f"{label:11s}  {a[k, eip]:7.3f} ({time[k]:.2f})  {a[opening, edc].mean():11.3f}  "
              f"{a[closing, edc].mean():11.3f}   {pa[:, eip].max():14.3f}  {pa[:, edc].max():7.3f}  "
              f"{max(worst, pworst):.1e}")


if __name__ == "__main__":
    main()
