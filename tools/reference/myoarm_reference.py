#!/usr/bin/env python3
"""Regenerate MuJoCo's musculotendon lengths and moment arms for MyoArm.

Writes, under fixtures/reference/ (or --out):
  myoarm_neutral.csv          muscle,length_m,<24 DoF moment arms r = -dL/dq [m]>
  myoarm_sweeps.csv           joint,angle_rad,muscle,length_m,moment_arm_m (9 points per DoF)
  myoarm_random_postures.csv  posture,<24 DoF angles [rad]> (50 seeded postures within range)
  myoarm_random.csv           posture,muscle,length_m,<24 DoF moment arms [m]>

The model is fixtures/mjcf/myoarm/myoarm_manus.xml (MyoArm's assets and body without the scene
file). Mesh files are not shipped, so mesh assets and mesh geoms are removed first: they are
visual and do not change tendon geometry. All other joints stay at qpos = 0 clipped into range.

Requires `pip install mujoco` (written against mujoco 4.0.1). Not used by the tests, which read
the committed CSV files.
"""
import argparse
import os
import sys
import xml.etree.ElementTree as ET

import numpy as np

DOFS = ["elbow_flexion", "pro_sup", "deviation", "flexion", "cmc_abduction", "cmc_flexion",
        "mp_flexion", "ip_flexion"]
for n in range(2, 6):
    DOFS += [f"mcp{n}_flexion", f"mcp{n}_abduction", f"pm{n}_flexion", f"md{n}_flexion"]

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.normpath(os.path.join(HERE, "..", ".."))
MODEL = os.path.join(REPO, "fixtures", "mjcf", "myoarm", "myoarm_manus.xml")
SEED = 20261213
N_RANDOM = 50
N_SWEEP = 9


def expand(path, main_dir):
    """Parse an MJCF file with its <include> elements spliced in."""
    text = open(path, encoding="utf-8-sig").read()
    root = ET.fromstring(text)

    def splice(el):
        out = []
        for child in list(el):
            if child.tag == "include":
                inc = expand(os.path.join(main_dir, child.get("file")), main_dir)
                out.extend(list(inc))
            else:
                splice(child)
                out.append(child)
        for child in list(el):
            el.remove(child)
        el.extend(out)

    splice(root)
    return root


def strip_visual(root):
    """Remove mesh and texture assets and mesh geoms (files not shipped)."""
    for parent in root.iter():
        for child in list(parent):
            if child.tag in ("mesh", "texture", "material") and parent.tag == "asset":
                parent.remove(child)
            elif child.tag == "geom" and (child.get("type") == "mesh" or child.get("mesh")):
                parent.remove(child)
            elif child.get("material") is not None:
                del child.attrib["material"]
    for el in root.iter("compiler"):
        for key in ("meshdir", "texturedir"):
            el.attrib.pop(key, None)


def tendon_jacobian_row(m, d, t):
    """Row t of the tendon Jacobian dL/dqdot, dense (MuJoCo stores it sparse)."""
    row = np.zeros(m.nv)
    if hasattr(m, "ten_J_rownnz"):
        # mujoco >= 4: sparse rows, structure in the model
        adr, nnz = m.ten_J_rowadr[t], m.ten_J_rownnz[t]
        row[m.ten_J_colind[adr:adr + nnz]] = np.asarray(d.ten_J)[adr:adr + nnz]
    else:
        row[:] = np.asarray(d.ten_J).reshape(m.ntendon, m.nv)[t]
    return row


def main():
    import mujoco

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default=os.path.join(REPO, "fixtures", "reference"))
    args = ap.parse_args()

    root = expand(MODEL, os.path.dirname(MODEL))
    strip_visual(root)
    m = mujoco.MjModel.from_xml_string(ET.tostring(root, encoding="unicode"))
    d = mujoco.MjData(m)

    dof_qpos = [m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n)] for n in DOFS]
    dof_v = [m.jnt_dofadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n)] for n in DOFS]
    ranges = [m.jnt_range[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n)] for n in DOFS]

    # Muscles: tendon actuators with a moment arm on any of the 24 DoF at neutral or in a sweep.
    actuators = []
    for a in range(m.nu):
        if m.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_TENDON:
            actuators.append((mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_ACTUATOR, a), m.actuator_trnid[a, 0]))

    def neutral():
        q = np.zeros(m.nq)
        for j in range(m.njnt):
            if m.jnt_limited[j]:
                adr = m.jnt_qposadr[j]
                q[adr] = np.clip(0.0, m.jnt_range[j, 0], m.jnt_range[j, 1])
        return q

    def evaluate(q):
        d.qpos[:] = q
        mujoco.mj_fwdPosition(m, d)
        rows = {}
        for name, t in actuators:
            jac = tendon_jacobian_row(m, d, t)
            rows[name] = (d.ten_length[t], [-jac[v] for v in dof_v])
        return rows

    q0 = neutral()
    base = evaluate(q0)
    spans = {name for name, (_, r) in base.items() if any(abs(x) > 1e-9 for x in r)}
    sweeps = []
    for k, name in enumerate(DOFS):
        lo, hi = ranges[k]
        for angle in np.linspace(lo, hi, N_SWEEP):
            q = q0.copy()
            q[dof_qpos[k]] = angle
            rows = evaluate(q)
            spans |= {n for n, (_, r) in rows.items() if abs(r[k]) > 1e-9}
            sweeps.append((name, angle, rows))
    muscles = [n for n, _ in actuators if n in spans]

    os.makedirs(args.out, exist_ok=True)
    header = "muscle,length_m," + ",".join(DOFS)
    with open(os.path.join(args.out, "myoarm_neutral.csv"), "w") as f:
        f.write(header + "\n")
        for n in muscles:
            length, r = base[n]
            f.write(f"{n},{length:.9f}," + ",".join(f"{x:.9f}" for x in r) + "\n")
    with open(os.path.join(args.out, "myoarm_sweeps.csv"), "w") as f:
        f.write("joint,angle_rad,muscle,length_m,moment_arm_m\n")
        for name, angle, rows in sweeps:
            k = DOFS.index(name)
            for n in muscles:
                length, r = rows[n]
                f.write(f"{name},{angle:.9f},{n},{length:.9f},{r[k]:.9f}\n")
    rng = np.random.default_rng(SEED)
    with open(os.path.join(args.out, "myoarm_random_postures.csv"), "w") as fp, \
            open(os.path.join(args.out, "myoarm_random.csv"), "w") as fr:
        fp.write("posture," + ",".join(DOFS) + "\n")
        fr.write("posture,muscle,length_m," + ",".join(DOFS) + "\n")
        for p in range(N_RANDOM):
            q = q0.copy()
            angles = [rng.uniform(lo, hi) for lo, hi in ranges]
            for k, a in enumerate(angles):
                q[dof_qpos[k]] = a
            fp.write(f"{p}," + ",".join(f"{a:.12f}" for a in angles) + "\n")
            rows = evaluate(q)
            for n in muscles:
                length, r = rows[n]
                fr.write(f"{p},{n},{length:.9f}," + ",".join(f"{x:.9f}" for x in r) + "\n")
    print(f"mujoco {mujoco.__version__}: {len(muscles)} muscles, wrote {args.out}", file=sys.stderr)


if __name__ == "__main__":
    main()
