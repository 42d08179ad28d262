#!/usr/bin/env python3
"""manus's whole frame against MuJoCo's mj_inverse alone, on the same model, movement and machine.

Both run imported MyoArm's 24 DoF from the elbow down (fixtures/mjcf/myoarm/myoarm_manus.xml):
- manus: `manus bench --mjcf ... --dofs hand24 --motion open-close` (kinematics, moment arms,
  inverse dynamics, static optimisation, activations and strains; median of a whole frame over
  the passes, one core);
- MuJoCo: mj_inverse (positions, tendons, inertia, velocities, RNE: torques only) on the mesh-free
  copy myoarm_inverse.py's load_model makes (springs and constraints off), at the same postures (manus's kinematics.sto of the same movement), with qd
  and qdd by central differences. Per frame: the median over repetitions of the whole movement
  of (loop with mj_inverse - the same loop without it) / frames, so the Python loop and the
  array writes are not counted against MuJoCo.
Prints both and the ratio. Requires `pip install mujoco` (written against mujoco 4.0.1) and a
release build of manus (`cargo build --release -p manus`).

    python3 tools/peers/mujoco_inverse_bench.py [--bin target/release/manus] [--passes 20]
"""
import argparse
import os
import re
import subprocess
import sys
import tempfile
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "fixtures"))
from myoarm_inverse import load_model  # noqa: E402
from myoarm_reference import DOFS, MODEL, REPO  # noqa: E402

MOTION = "open-close"


def manus_postures(binary, out):
    """q [rad] per frame and the DoF names, from manus's kinematics.sto of the movement."""
    subprocess.run([binary, "simulate", "--mjcf", MODEL, "--dofs", "hand24", "--motion", MOTION,
                    "--out", out], check=True, capture_output=True)
    with open(os.path.join(out, "kinematics.sto")) as f:
        lines = f.read().splitlines()
    start = lines.index("endheader") + 1
    names = lines[start].split("\t")
    rows = np.array([[float(x) for x in line.split("\t")] for line in lines[start + 1:]])
    return rows[:, 0], names[1:], rows[:, 1:]


def manus_frame_us(binary, passes):
    run = subprocess.run([binary, "bench", "--mjcf", MODEL, "--dofs", "hand24", "--motion",
                          MOTION, "--passes", str(passes), "--no-clarabel"],
                         check=True, capture_output=True, text=True).stdout
    stages = {}
    for line in run.splitlines():
        m = re.match(r"(\S.*?)\s{2,}([\d.]+)\s+([\d.]+)$", line)
        if m:
            stages[m.group(1)] = (float(m.group(2)), float(m.group(3)))
    return run.splitlines()[0], stages


def mujoco_inverse_us(time_s, names, q, repetitions):
    import mujoco

    m = load_model()
    d = mujoco.MjData(m)
    missing = [n for n in names if mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n) < 0]
    if missing:
        sys.exit(f"joints of manus's motion not in {MODEL}: {missing}")
    ids = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n) for n in names]
    qadr = np.array([m.jnt_qposadr[j] for j in ids])
    vadr = np.array([m.jnt_dofadr[j] for j in ids])
    # The joints outside the 24 at 0 clipped into range, as manus's import locks them.
    for j in range(m.njnt):
        if m.jnt_limited[j]:
            d.qpos[m.jnt_qposadr[j]] = np.clip(0.0, m.jnt_range[j, 0], m.jnt_range[j, 1])
    qd = np.gradient(q, time_s, axis=0)
    qdd = np.gradient(qd, time_s, axis=0)
    frames = len(time_s)

    def movement(with_inverse):
        t0 = time.perf_counter()
        for k in range(frames):
            d.qpos[qadr] = q[k]
            d.qvel[vadr] = qd[k]
            d.qacc[vadr] = qdd[k]
            if with_inverse:
                mujoco.mj_inverse(m, d)
        return time.perf_counter() - t0

    movement(True)
    per_frame = []
    for _ in range(repetitions):
        full, bare = movement(True), movement(False)
        per_frame.append((full - bare) / frames)
    return mujoco.__version__, m.nu, 1e6 * float(np.median(per_frame))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bin", default=os.path.join(REPO, "target", "release", "manus"))
    ap.add_argument("--passes", type=int, default=20, help="manus bench passes")
    ap.add_argument("--repetitions", type=int, default=50, help="MuJoCo's passes")
    args = ap.parse_args()
    if not os.path.exists(args.bin):
        sys.exit(f"{args.bin} not found: build it with `cargo build --release -p manus`")
    try:
        import mujoco  # noqa: F401
    except ImportError:
        sys.exit("mujoco is not installed: pip install mujoco==4.0.1")
    with tempfile.TemporaryDirectory() as tmp:
        time_s, names, q = manus_postures(args.bin, tmp)
    assert sorted(names) == sorted(DOFS), names
    version, nu, inverse = mujoco_inverse_us(time_s, names, q, args.repetitions)
    header, stages = manus_frame_us(args.bin, args.passes)
    frame, p99 = stages["whole frame"]
    print(header)
    for name, (median, p) in stages.items():
        print(f"  manus {name:<22} median {median:8.2f} us   p99 {p:8.2f} us")
    print(f"  mujoco {version} mj_inverse ({nu} actuators, {len(time_s)} frames) "
          f"{inverse:8.2f} us per frame (torques only)")
    print(f"ratio mj_inverse / manus whole frame (median): {inverse / frame:.2f}")


if __name__ == "__main__":
    main()
