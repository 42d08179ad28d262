#!/usr/bin/env python3
"""An independent check of hand38's reserve torques on the first (static) open-close frame.

Solves, with scipy's HiGHS LP, min sum_j |s_j| subject to R F + s = tau - tau_passive and
0 <= F <= f_max, on manus's own moment arms (`manus moment-arms --q elbow_flexion=90 --format
csv`, the frame's posture), torques and passive moments (`manus simulate`'s torques.sto and
passive_torques.sto, first row). A positive minimum means no muscle forces make the torques
(manus proves the same per frame with a certificate: reserves_explained.csv). (The LP's bounds
are 0..f_max; `manus simulate` uses the muscle model's, which add the passive floors.) It then
repeats the LP with hypothetical changes, to see what the reserves hinge on:
- the passive joint moments left out;
- the four MCP abduction torques set to zero (no gravity across the ab/adduction axes);
- FDP3's DIP moment arm at MyoArm's value instead of Lee et al. 2015's (hand38 replaced it,
  fixtures/models/README.md), from ../shared/data/myoarm/moment_arms_neutral.csv (skipped
  without it);
- MyoArm's lumped intrinsics (RI, LU_RB, UI_UB of each finger) added as extra free muscles
  (50 N each), from the same file.

Figures of 2026-12-15 (fixtures/models/README.md, "Reserve torques"): 0.0, 0.0, 0.0, 3.1 and
0.0 mN m. Run from the repository root after `cargo build --release -p manus`; needs numpy and
scipy. Not used by the tests.
"""
import csv
import io
import os
import re
import subprocess
import sys
import tempfile

import numpy as np
from scipy.optimize import linprog, minimize

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..")
MANUS = os.path.join(ROOT, "target", "release", "manus")
MYOARM = os.path.join(ROOT, "..", "shared", "data", "myoarm", "moment_arms_neutral.csv")


def manus(*args):
    return subprocess.run([MANUS, *args], check=True, capture_output=True, text=True).stdout


def moment_arms():
    rows = list(csv.reader(io.StringIO(manus("moment-arms", "--q", "elbow_flexion=90", "--format", "csv"))))
    dofs = rows[0][2:]
    names = [r[0] for r in rows[1:]]
    r = np.array([[float(x) for x in row[2:]] for row in rows[1:]]).T  # dof x muscle
    return dofs, names, r


def first_row(dofs, out, name):
    lines = open(os.path.join(out, name)).read().splitlines()
    header = lines.index("endheader")
    columns = lines[header + 1].split("\t")[1:]
    assert columns == dofs, f"{name} and moment-arms disagree on the DoF order"
    return np.array([float(x) for x in lines[header + 2].split("\t")[1:]])


def first_torques(dofs):
    """The first frame's inverse-dynamics torques and passive moments."""
    with tempfile.TemporaryDirectory() as out:
        manus("simulate", "--motion", "open-close", "--out", out)
        return first_row(dofs, out, "torques.sto"), first_row(dofs, out, "passive_torques.sto")


def f_max(names):
    """Each muscle's f_max from the generated muscle table of fixtures/models/README.md."""
    table = {}
    for line in open(os.path.join(ROOT, "fixtures", "models", "README.md")):
        m = re.match(r"\| (\w+) \| [^|]+\| [^|]+\| ([\d.]+) \|", line)
        if m and m.group(1) not in table:
            table[m.group(1)] = float(m.group(2))
    return np.array([table[n] for n in names])


def qp_forces(r, demand, upper, lower=None, gtol=1e-13):
    """Forces of min sum (F/upper)^2 subject to R F = demand and lower <= F <= upper (lower 0 by
    default), from the strictly convex problem's dual maximised with BFGS; and |R F - demand|."""
    lower = np.zeros_like(upper) if lower is None else lower

    def forces(lam):
        return np.clip(upper**2 * (r.T @ lam) / 2.0, lower, upper)

    def negative_dual(lam):
        f = forces(lam)
        gap = r @ f - demand
        return -(np.sum((f / upper) ** 2) - lam @ gap), gap

    res = minimize(negative_dual, np.zeros(r.shape[0]), jac=True, method="BFGS",
                   options={"gtol": gtol, "maxiter": 100000})
    f = forces(res.x)
    return f, r @ f - demand


def lp_minimum(r, tau, upper):
    n_dof, n = r.shape
    c = np.r_[np.zeros(n), np.ones(2 * n_dof)]
    a_eq = np.c_[r, np.eye(n_dof), -np.eye(n_dof)]
    bounds = [(0.0, u) for u in upper] + [(0.0, None)] * (2 * n_dof)
    res = linprog(c, A_eq=a_eq, b_eq=tau, bounds=bounds, method="highs")
    if res.status != 0:
        sys.exit(f"linprog failed: {res.message}")
    return res.fun


def main():
    dofs, names, r = moment_arms()
    tau, passive = first_torques(dofs)
    upper = f_max(names)
    demand = tau - passive
    print(f"first open-close frame, min sum |residual|: {lp_minimum(r, demand, upper) * 1e3:.1f} mN m")
    print(f"  without the passive moments: {lp_minimum(r, tau, upper) * 1e3:.1f} mN m")
    no_abduction = demand.copy()
    for j, d in enumerate(dofs):
        if d.endswith("_abduction") and d.startswith("mcp"):
            no_abduction[j] = 0.0
    print(f"  MCP abduction torques zeroed: {lp_minimum(r, no_abduction, upper) * 1e3:.1f} mN m")
    if not os.path.isfile(MYOARM):
        print(f"  skipped the MyoArm variants: {MYOARM} not found (it is in ../shared/data)")
        return
    ref = list(csv.reader(open(MYOARM)))
    assert ref[0][2:] == dofs, "MyoArm's reference and hand38 disagree on the DoF order"
    col = {row[0]: np.array([float(x) for x in row[2:]]) for row in ref[1:]}
    # FDP3's DIP arm as MyoArm has it (the fingers are at 0 in this frame, as in the reference).
    r_myo = r.copy()
    r_myo[dofs.index("md3_flexion"), names.index("FDP3")] = col["FDP3"][dofs.index("md3_flexion")]
    print(f"  FDP3's DIP arm at MyoArm's: {lp_minimum(r_myo, demand, upper) * 1e3:.1f} mN m")
    extra = [col[m + k] for k in "2345" for m in ("RI", "LU_RB", "UI_UB")]
    r_more = np.c_[r, np.array(extra).T]
    u_more = np.r_[upper, [50.0] * len(extra)]
    print(f"  with MyoArm's RI, LU_RB, UI_UB added: {lp_minimum(r_more, demand, u_more) * 1e3:.1f} mN m")


if __name__ == "__main__":
    main()
