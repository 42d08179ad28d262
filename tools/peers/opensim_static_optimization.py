#!/usr/bin/env python3
"""OpenSim 4.6's StaticOptimization beside `manus simulate` on OpenSim's own wrist model.

    python tools/peers/opensim_static_optimization.py OUT_DIR [MANUS_BINARY [WITH_MASS]]

1. Writes OUT_DIR/wrist_gentle.mot: a gentle 30-frame movement of fixtures/opensim/wrist.osim
   (1 s; wrist flexion 0 -> 30 deg -> 0, deviation 0 -> 10 -> 0, the index flexing 20-30 deg,
   the thumb 10 deg, elbow at 90 deg, forearm neutral), every coordinate in the file, the three
   coupled ones from their CoordinateCouplerConstraint functions (so the motion is consistent).
2. Runs OpenSim's AnalyzeTool with a StaticOptimization analysis on it, with a reserve
   CoordinateActuator (optimal force 1 N m) on every coordinate, and counts the frames whose
   optimisation failed (OpenSim logs "OPTIMIZATION FAILED" for them) and the time per frame.
3. With MANUS_BINARY (e.g. target/release/manus): runs
   `manus simulate --osim fixtures/opensim/wrist.osim --motion OUT_DIR/wrist_gentle.mot` and
   reads its summary.json: frames solved by the muscles alone, frames needing reserves (each with
   its proof in reserves_explained.csv), time per frame.
4. With WITH_MASS (`cargo xtask osim-reference DIR` writes DIR/wrist_with_mass.osim: the same
   model with assumed body masses, wrist.osim's own bodies being all massless): OpenSim's
   StaticOptimization on it, the same way, to show what its failures come from.
Prints both side by side. Needs the `opensim` package (tools/peers/requirements.txt).
"""

import json
import math
import re
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
WRIST = REPO / "fixtures" / "opensim" / "wrist.osim"
FRAMES = 30


def independent_motion(t):
    """Degrees of each independent coordinate at time t in [0, 1] s."""
    s = math.sin(math.pi * t)  # 0 -> 1 -> 0
    return {
        "elbow_flexion": 90.0,
        "pro_sup": 0.0,
        "flexion": 30.0 * s,
        "deviation": 10.0 * s,
        "MCP2_lateral": 0.0,
        "MCP2_flex": 20.0 * s,
        "PIP_flex": 30.0 * s,
        "DIP_flex": 20.0 * s,
        "thumb_abd": 0.0,
        "thumb_flex": 10.0 * s,
    }


def write_motion(osim, path):
    model = osim.Model(str(WRIST))
    model.initSystem()
    cs = model.getConstraintSet()
    couplers = []
    for i in range(cs.getSize()):
        c = osim.CoordinateCouplerConstraint.safeDownCast(cs.get(i))
        if c is not None:
            couplers.append((c.getDependentCoordinateName(),
                             c.getIndependentCoordinateNames().get(0), c.getFunction()))
    names = list(independent_motion(0.0)) + [d for d, _, _ in couplers]
    rows = []
    for k in range(FRAMES):
        t = k / (FRAMES - 1)
        q = independent_motion(t)
        for dep, ind, fn in couplers:
            q[dep] = math.degrees(fn.calcValue(osim.Vector(1, math.radians(q[ind]))))
        rows.append([t] + [q[n] for n in names])
    with open(path, "w") as f:
        f.write(f"wrist_gentle\nversion=1\nnRows={FRAMES}\nnColumns={len(names) + 1}\n"
                "inDegrees=yes\nendheader\n")
        f.write("time\t" + "\t".join(names) + "\n")
        for r in rows:
            f.write("\t".join(f"{v:.10g}" for v in r) + "\n")


def run_opensim(osim, out, motion, file=WRIST):
    out.mkdir(parents=True, exist_ok=True)
    model = osim.Model(str(file))
    coords = model.getCoordinateSet()
    for i in range(coords.getSize()):
        a = osim.CoordinateActuator(coords.get(i).getName())
        a.setName(f"reserve_{coords.get(i).getName()}")
        a.setOptimalForce(1.0)
        a.setMinControl(-math.inf)
        a.setMaxControl(math.inf)
        model.addForce(a)
    model.finalizeConnections()
    with_reserves = out / "wrist_reserves.osim"
    model.printToXML(str(with_reserves))
    tool = osim.AnalyzeTool()
    tool.setName("wrist_so")
    tool.setModelFilename(str(with_reserves))
    tool.setCoordinatesFileName(str(motion))
    tool.setLowpassCutoffFrequency(-1)
    tool.setInitialTime(0.0)
    tool.setFinalTime(1.0)
    tool.setResultsDir(str(out / "opensim_so"))
    so = osim.StaticOptimization()
    so.setStartTime(0.0)
    so.setEndTime(1.0)
    so.setUseModelForceSet(True)
    tool.getAnalysisSet().cloneAndAppend(so)
    setup = out / "wrist_so_setup.xml"
    tool.printToXML(str(setup))
    tool = osim.AnalyzeTool(str(setup))
    log = out / "opensim_so.log"
    log.unlink(missing_ok=True)  # the file sink appends
    osim.Logger.removeFileSink()
    osim.Logger.addFileSink(str(log))
    start = time.perf_counter()
    tool.run()
    elapsed = time.perf_counter() - start
    osim.Logger.removeFileSink()
    text = log.read_text()
    failed = len(set(re.findall(r"could not find a solution at time = ([0-9.e+-]+)", text)))
    return failed, elapsed


def run_manus(binary, out, motion):
    dest = out / "manus"
    start = time.perf_counter()
    subprocess.run([binary, "simulate", "--osim", str(WRIST), "--motion", str(motion),
                    "--out", str(dest)], check=True, stdout=subprocess.DEVNULL)
    elapsed = time.perf_counter() - start
    summary = json.loads((dest / "summary.json").read_text())
    return summary, elapsed


def main():
    if len(sys.argv) not in (2, 3, 4):
        print(__doc__)
        return 2
    import opensim as osim

    out = Path(sys.argv[1]).resolve()
    out.mkdir(parents=True, exist_ok=True)
    motion = out / "wrist_gentle.mot"
    write_motion(osim, motion)
    failed, t_osim = run_opensim(osim, out, motion)
    print(f"OpenSim 4.6 StaticOptimization, wrist.osim, {FRAMES} frames, reserves on all 13 "
          f"coordinates: {failed} of {FRAMES} frames 'OPTIMIZATION FAILED', {1e3 * t_osim / FRAMES:.1f} ms a frame "
          f"(the whole AnalyzeTool run)")
    if len(sys.argv) == 4:
        failed, t_mass = run_opensim(osim, out / "with_mass", motion, Path(sys.argv[3]).resolve())
        print(f"OpenSim 4.6 StaticOptimization on the same model with assumed body masses: {failed} "
              f"of {FRAMES} frames failed, {1e3 * t_mass / FRAMES:.1f} ms a frame")
    if len(sys.argv) >= 3:
        summary, t_manus = run_manus(sys.argv[2], out, motion)
        statuses = summary["statuses"]
        causes = summary["reserve_causes"]
        largest = summary["largest_reserve_torque_nm"]
        print(f"manus simulate, the same file and motion: statuses {statuses}; "
              f"{summary['frames_with_reserves']} frames with reserves, each proven "
              f"({causes['frames_with_certified_gap']} certified, causes {causes['frames']}), "
              f"largest certified gap {1e3 * causes['largest_gap_nm']:.2f} mN m, largest reserve "
              + ", ".join(f"{k} {1e3 * v:+.2f}" for k, v in sorted(largest.items())) + " mN m")
        print(f"manus: {summary['latency']['frame']['median_us']:.1f} us a frame (median), "
              f"{1e3 * t_manus / FRAMES:.2f} ms a frame for the whole run (import, files, plots)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
