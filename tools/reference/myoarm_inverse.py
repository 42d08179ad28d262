#!/usr/bin/env python3
"""Regenerate MuJoCo's inverse dynamics (mj_inverse) of MyoArm on a dynamic trajectory.

Writes fixtures/reference/myoarm_inverse.csv (or --out): one row per frame,
  frame, q_<dof>..., qd_<dof>..., qdd_<dof>..., tau_<dof>...   (the 24 DoF, SI units)

The model is fixtures/mjcf/myoarm/myoarm_manus.xml with mesh assets and mesh geoms removed (the
files are not shipped), as tools/reference/myoarm_reference.py does; MuJoCo then derives the
mass and inertia of the bodies without <inertial> (lunate, capitate) from their remaining geoms
(inertiafromgeom="auto", boundmass, boundinertia, balanceinertia), which manus's import must
reproduce. Joint armature (1e-4 kg m^2, MyoArm's defaults) is kept: tau includes armature x qdd.
Joint damping stays on (mj_inverse's tau includes damping x qd, as manus's inverse dynamics
does); what manus's inverse dynamics does not model is switched off: springs (mjDSBL_SPRING;
MyoArm has none) and constraints (mjDSBL_CONSTRAINT: joint limits, equalities, contacts). The joints outside the 24 are held at 0 clipped into range
with zero speed and acceleration (the import locks them there).

The trajectory: each of the 24 DoF q_j(t) = c_j + a_j sin(w_j t + p_j) within its range (a_j =
30 % of the half range, w_j from 2 to 9 rad/s, seeded phases), 40 frames over 2 s, with qd and
qdd analytic.

Requires `pip install mujoco` (written against mujoco 4.0.1). The tests read the committed CSV.
"""
import argparse
import os
import sys
import xml.etree.ElementTree as ET

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
from myoarm_reference import DOFS, MODEL, REPO, expand, strip_visual  # noqa: E402

SEED = 20261215
FRAMES = 40


def load_model():
    """MyoArm as the reference sees it: meshes removed, springs and constraints switched off
    (what manus's inverse dynamics does not model)."""
    import mujoco

    root = expand(MODEL, os.path.dirname(MODEL))
    strip_visual(root)
    m = mujoco.MjModel.from_xml_string(ET.tostring(root, encoding="unicode"))
    m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_SPRING)
    m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT)
    return m


def main():
    import mujoco

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default=os.path.join(REPO, "fixtures", "reference"))
    args = ap.parse_args()

    m = load_model()
    d = mujoco.MjData(m)

    ids = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n) for n in DOFS]
    qadr = [m.jnt_qposadr[j] for j in ids]
    vadr = [m.jnt_dofadr[j] for j in ids]
    q0 = np.zeros(m.nq)
    for j in range(m.njnt):
        if m.jnt_limited[j]:
            q0[m.jnt_qposadr[j]] = np.clip(0.0, m.jnt_range[j, 0], m.jnt_range[j, 1])

    rng = np.random.default_rng(SEED)
    lo = np.array([m.jnt_range[j, 0] for j in ids])
    hi = np.array([m.jnt_range[j, 1] for j in ids])
    c, a = 0.5 * (lo + hi), 0.3 * 0.5 * (hi - lo)
    w = rng.uniform(2.0, 9.0, len(DOFS))
    p = rng.uniform(0.0, 2 * np.pi, len(DOFS))

    rows = []
    for k in range(FRAMES):
        t = 2.0 * k / (FRAMES - 1)
        q = c + a * np.sin(w * t + p)
        qd = a * w * np.cos(w * t + p)
        qdd = -a * w * w * np.sin(w * t + p)
        d.qpos[:] = q0
        d.qvel[:] = 0.0
        d.qacc[:] = 0.0
        for i in range(len(DOFS)):
            d.qpos[qadr[i]] = q[i]
            d.qvel[vadr[i]] = qd[i]
            d.qacc[vadr[i]] = qdd[i]
        mujoco.mj_inverse(m, d)
        tau = [d.qfrc_inverse[v] for v in vadr]
        rows.append([k] + list(q) + list(qd) + list(qdd) + tau)

    os.makedirs(args.out, exist_ok=True)
    header = ["frame"] + [f"{x}_{n}" for x in ("q", "qd", "qdd", "tau") for n in DOFS]
    path = os.path.join(args.out, "myoarm_inverse.csv")
    with open(path, "w") as f:
        f.write(",".join(header) + "\n")
        for r in rows:
            f.write(",".join([str(r[0])] + [repr(float(x)) for x in r[1:]]) + "\n")
    print(f"wrote {path} ({FRAMES} frames, mujoco {mujoco.__version__})")


if __name__ == "__main__":
    main()
