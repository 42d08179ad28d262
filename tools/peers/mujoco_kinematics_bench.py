#!/usr/bin/env python3
"""Time MuJoCo's position stage on the same models manus benchmarks (peer numbers for the
`kinematics` criterion group). Prints the median over repeated batches of calls, per call, for:
  mj_fwdPosition                      (all position-dependent work, incl. collision)
  mj_kinematics + mj_comPos + mj_tendon  (the part comparable to manus forward + muscle_paths)
Posture: every joint at the middle of its range. Requires `pip install mujoco`.
"""
import os
import sys
import time
import xml.etree.ElementTree as ET

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "fixtures"))
from myoarm_reference import REPO, expand, strip_visual  # noqa: E402


def load(name):
    import mujoco
    path = os.path.join(REPO, "fixtures", "mjcf", "myoarm", name)
    root = expand(path, os.path.dirname(path))
    strip_visual(root)
    return mujoco.MjModel.from_xml_string(ET.tostring(root, encoding="unicode"))


def median_us(fn, calls=2000, batches=25):
    times = []
    for _ in range(batches):
        t0 = time.perf_counter()
        for _ in range(calls):
            fn()
        times.append((time.perf_counter() - t0) / calls)
    return 1e6 * float(np.median(times))


def main():
    import mujoco
    for name in ("myohand_manus.xml", "myoarm_manus.xml"):
        m = load(name)
        d = mujoco.MjData(m)
        for j in range(m.njnt):
            if m.jnt_limited[j]:
                d.qpos[m.jnt_qposadr[j]] = 0.5 * (m.jnt_range[j, 0] + m.jnt_range[j, 1])
        overhead = median_us(lambda: None)

        def stage():
            mujoco.mj_kinematics(m, d)
            mujoco.mj_comPos(m, d)
            mujoco.mj_tendon(m, d)

        full = median_us(lambda: mujoco.mj_fwdPosition(m, d)) - overhead
        part = median_us(stage) - 3 * overhead
        print(f"mujoco {mujoco.__version__} {name}: nq={m.nq} ntendon={m.ntendon}: "
              f"mj_fwdPosition {full:.1f} us; kinematics+comPos+tendon {part:.1f} us "
              f"(python call overhead {overhead:.2f} us subtracted)")


if __name__ == "__main__":
    main()
