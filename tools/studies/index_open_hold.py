#!/usr/bin/env python3
"""Why hand38's index co-contracts (EIP, PI1 against FDP2) while the open hand is held still.

The first open-close frame (every finger joint at 0 deg, elbow at 90 deg) is solved again here,
independently of manus's solvers: the static problem min sum (F/Fmax)^2 subject to
R F = tau - tau_passive and 0 <= F <= Fmax (`--bounds fmax`, the paper's eq. 2, so that every
bound is known from the model table) is strictly convex, and its dual, maximised with scipy's
BFGS, gives the forces F = clip(Fmax^2 R^T lambda / 2, 0, Fmax). The script prints the index's
torque demand and the answer, then the same problem with the index's DIP equation changed:
- left out (the DIP free to take whatever torque the muscles leave);
- its demand set to the PIP demand times the DIP/PIP moment-arm ratio of EIP, PI1 and of An et
  al. 1983's EIP (1.9 / 2.6 mm);
- with rigid extension stops (a one-sided reaction, flexion only, of no cost) at the DIPs, then
  the PIPs and DIPs, of fingers 2-5, which sit at their range's lower limit (0 deg) in the open
  hand: what the palmar plate carries when the joints rest against their stops. hand38 has had
  these stops since 2026-12-22 (`JointSpec::stop`, at the PIPs and DIPs of fingers 2-5).
What it shows (fixtures/models/README.md, "The index at the open hold"): the cost and EIP's force
hinge on the index DIP equation alone. The demand the passive moments make there has a DIP/PIP
ratio that no index extensor of hand38 has, so the optimum buys it with a co-contraction.

It also checks that its answers agree with manus's own forces for the frame: without stops with
`manus simulate --bounds fmax --no-stops`, with the stops at the PIPs and DIPs with `manus
simulate --bounds fmax` (hand38's stops; manus prices a stop 1e4 below the strongest muscle at
its joint instead of at nothing, which moves the forces by less than 0.01 N); a frame manus
solved with reserves shows the reserves' effect in that gap.
Run from the repository root after `cargo build --release -p manus`; needs numpy and scipy. Not
used by the tests.
"""
import os
import sys
import tempfile

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from reserve_lp import f_max, first_row, manus, moment_arms, qp_forces  # noqa: E402

SHOWN = ["EIP", "EDC", "PI1", "DI1", "FDP2", "FCU", "APL"]


def solve(r, demand, upper):
    """Forces of min sum (F/Fmax)^2, R F = demand, 0 <= F <= Fmax, and |R F - tau|."""
    f, gap = qp_forces(r, demand, upper)
    return f, np.linalg.norm(gap)


def report(label, f, residual, names, upper):
    shown = " ".join(f"{n} {f[names.index(n)]:5.1f}" for n in SHOWN)
    print(f"{label:34s} cost {np.sum((f / upper) ** 2):.3f}  |R F - tau| {residual:.1e}  {shown} N")


def main():
    dofs, names, r = moment_arms()
    upper = f_max(names)
    theirs = {}
    for stops in (False, True):
        with tempfile.TemporaryDirectory() as out:
            flags = [] if stops else ["--no-stops"]
            manus("simulate", "--motion", "open-close", "--bounds", "fmax", *flags, "--out", out)
            tau = first_row(dofs, out, "torques.sto")
            passive = first_row(dofs, out, "passive_torques.sto")
            lines = open(os.path.join(out, "forces.sto")).read().splitlines()
            header = lines.index("endheader")
            columns = lines[header + 1].split("\t")[1:]
            row = [float(x) for x in lines[header + 2].split("\t")[1:]]
            theirs[stops] = np.array([row[columns.index(n)] for n in names])
    demand = tau - passive
    pip, dip = dofs.index("pm2_flexion"), dofs.index("md2_flexion")
    print(f"index demand on the muscles: PIP {demand[pip] * 1e3:+.2f}, DIP {demand[dip] * 1e3:+.2f} mN m")
    for m in ("EIP", "EDC", "PI1", "FDP2", "FDS2"):
        k = names.index(m)
        print(f"  {m:5s} moment arms PIP {r[pip, k] * 1e3:+.2f}, DIP {r[dip, k] * 1e3:+.2f} mm")
    f, residual = solve(r, demand, upper)
    report("as is", f, residual, names, upper)
    print(f"  largest |F - manus's F| (--no-stops): {np.max(np.abs(f - theirs[False])):.2f} N")
    keep = [j for j in range(len(dofs)) if j != dip]
    f, residual = solve(r[keep], demand[keep], upper)
    report("index DIP equation left out", f, residual, names, upper)
    ratios = {
        "EIP": r[dip, names.index("EIP")] / r[pip, names.index("EIP")],
        "PI1": r[dip, names.index("PI1")] / r[pip, names.index("PI1")],
        "An 1983 EIP": 1.9 / 2.6,
    }
    for who, ratio in ratios.items():
        changed = demand.copy()
        changed[dip] = demand[pip] * ratio
        f, residual = solve(r, changed, upper)
        report(f"DIP demand = PIP x {ratio:.2f} ({who})", f, residual, names, upper)
    for joints in (("md",), ("pm", "md")):
        # One column per stop: a unit flexion moment at its DoF, bounded 0..1000 N m (so that
        # its cost, (F / 1000)^2, is nil).
        stopped = [dofs.index(f"{j}{n}_flexion") for n in range(2, 6) for j in joints]
        columns = np.zeros((len(dofs), len(stopped)))
        for c, j in enumerate(stopped):
            columns[j, c] = 1.0
        f, residual = solve(np.hstack([r, columns]), demand, np.r_[upper, np.full(len(stopped), 1e3)])
        label = "extension stops at the " + (" and ".join({"pm": "PIPs", "md": "DIPs"}[j] for j in joints))
        report(label, f[: len(names)], residual, names, upper)
        carried = ", ".join(
            f"{dofs[j]} {f[len(names) + c] * 1e3:.1f}" for c, j in enumerate(stopped) if f[len(names) + c] > 1e-6
        )
        print(f"  the stops carry (mN m): {carried}")
        if joints == ("pm", "md"):
            gap = np.max(np.abs(f[: len(names)] - theirs[True]))
            print(f"  largest |F - manus's F| (hand38's stops): {gap:.2f} N")


if __name__ == "__main__":
    main()
