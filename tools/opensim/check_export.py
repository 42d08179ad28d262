#!/usr/bin/env python3
"""OpenSim 4.6 checks manus's OpenSim export (`manus model export --format osim`).

Reads DIR/hand38.osim and DIR/reference.json (both from `cargo xtask osim-reference DIR`) and
compares what OpenSim computes on the file with manus's numbers:

1. The model loads, initialises and prints back (OpenSim's own writer) with no warning.
2. Muscle parameters read back equal the exported ones (f_max split over slips by share).
3. At 30 seeded postures, every OpenSim muscle's length and moment arm about every coordinate
   (computeMomentArm) equal manus's for the same branch within 1e-6 m wherever neither manus nor
   OpenSim wraps the path; where a wrap is active in either, the differences are reported per
   muscle with the reason (the two wrapping rules differ: docs/opensim.md).
   The passive joint moments (ExpressionBasedCoordinateForce) equal manus's within 1e-9 N m.
4. Inverse dynamics on open-close (OpenSim's InverseDynamicsSolver with every force off) equals
   manus's torques within 1e-6 relative (to the largest torque of the frame, floor 1e-9 N m).

Exit status 0 when every check holds, 1 otherwise. Prints a report either way.
"""

import json
import math
import sys
from pathlib import Path

TOL_M = 1e-6
TOL_ID = 1e-6


def main(directory):
    import opensim as osim

    d = Path(directory)
    ref = json.loads((d / "reference.json").read_text())
    failures = []

    # 1. Load, initialise, print back.
    log = d / "opensim.log"
    osim.Logger.removeFileSink()
    osim.Logger.addFileSink(str(log))
    model = osim.Model(str(d / "hand38.osim"))
    state = model.initSystem()
    model.printToXML(str(d / "hand38.printed.osim"))
    osim.Logger.removeFileSink()
    warnings = [line for line in log.read_text().splitlines() if "[warning]" in line or "[error]" in line]
    print(f"load: {model.getNumBodies()} bodies, {model.getNumCoordinates()} coordinates, "
          f"{model.getMuscles().getSize()} muscles; {len(warnings)} warnings")
    for w in warnings:
        print("  ", w)
    if warnings:
        failures.append(f"{len(warnings)} warnings on load/print")

    coords = model.getCoordinateSet()
    names = [coords.get(i).getName() for i in range(coords.getSize())]
    if sorted(names) != sorted(ref["dofs"]):
        failures.append(f"coordinates {names} are not manus's DoF {ref['dofs']}")
    coord = {n: coords.get(n) for n in names}

    # 2. Parameters.
    muscles = model.getMuscles()
    worst_param = 0.0
    for m in ref["muscles"]:
        mu = muscles.get(m["osim"])
        for got, want in [
            (mu.getMaxIsometricForce(), m["f_max"]),
            (mu.getOptimalFiberLength(), m["optimal_fiber_length"]),
            (mu.getTendonSlackLength(), m["tendon_slack_length"]),
            (mu.getPennationAngleAtOptimalFiberLength(), m["pennation"]),
        ]:
            worst_param = max(worst_param, abs(got - want) / max(abs(want), 1e-12))
    print(f"parameters: {len(ref['muscles'])} muscles read back, largest relative difference {worst_param:.1e}")
    if worst_param > 1e-12:
        failures.append(f"parameters differ by {worst_param:.1e} (relative)")

    # 3. Lengths and moment arms.
    branches = ref["branches"]
    worst = {"length": 0.0, "arm": 0.0}
    compared = 0
    wrapped = {}  # muscle -> [postures, largest length difference, reason]
    for p in ref["postures"]:
        for j, n in enumerate(ref["dofs"]):
            coord[n].setValue(state, p["q"][j], False)
        model.assemble(state)
        model.realizePosition(state)
        for k, name in enumerate(branches):
            mu = muscles.get(name)
            path = mu.getGeometryPath()
            osim_wraps = path.getCurrentPath(state).getSize() > path.getPathPointSet().getSize()
            manus_wraps = p["wrapping"][k]
            dl = abs(mu.getLength(state) - p["length"][k])
            arms = [abs(mu.computeMomentArm(state, coord[n]) - p["arm"][j][k]) for j, n in enumerate(ref["dofs"])]
            if manus_wraps or osim_wraps:
                reason = ("both wrap" if manus_wraps and osim_wraps
                          else "only manus wraps" if manus_wraps else "only OpenSim wraps")
                entry = wrapped.setdefault(name, [0, 0.0, 0.0, set()])
                entry[0] += 1
                entry[1] = max(entry[1], dl)
                entry[2] = max(entry[2], max(arms))
                entry[3].add(reason)
                continue
            compared += 1
            worst["length"] = max(worst["length"], dl)
            worst["arm"] = max(worst["arm"], max(arms))
            if dl > TOL_M or max(arms) > TOL_M:
                failures.append(f"{name} at a posture with no wrap: length differs by {dl:.2e} m, "
                                f"moment arm by {max(arms):.2e} m")
    # 3b. Passive joint moments (ExpressionBasedCoordinateForce) at the same postures.
    forces = model.getForceSet()
    passive = [osim.ExpressionBasedCoordinateForce.safeDownCast(forces.get(i)) for i in range(forces.getSize())]
    passive = [f for f in passive if f is not None]
    worst_passive = 0.0
    for p in ref["postures"]:
        for j, n in enumerate(ref["dofs"]):
            coord[n].setValue(state, p["q"][j], False)
            coord[n].setSpeedValue(state, p["qd"][j])
        model.realizeVelocity(state)
        for f in passive:
            j = ref["dofs"].index(f.get_coordinate())
            worst_passive = max(worst_passive, abs(f.calcExpressionForce(state) - p["passive"][j]))
    print(f"passive moments: {len(passive)} ExpressionBasedCoordinateForces at {len(ref['postures'])} "
          f"postures, largest difference {worst_passive:.2e} N m")
    if not passive or worst_passive > 1e-9:
        failures.append(f"passive moments differ by {worst_passive:.2e} N m")

    print(f"paths: {compared} muscle-postures with no wrap active in either: largest difference "
          f"length {worst['length']:.2e} m, moment arm {worst['arm']:.2e} m (tolerance {TOL_M:g} m)")
    print(f"paths with a wrap active in manus or OpenSim ({sum(v[0] for v in wrapped.values())} "
          f"muscle-postures), reported, not checked:")
    # Why they can differ: the surfaces over which manus (MuJoCo's rule) wraps "inside" (a side
    # site inside the surface), which OpenSim does not have, else OpenSim's own wrap algorithm.
    inside = {n.split(":")[0] for n in ref["notes"] if "inside the surface" in n}
    print("  muscle                           postures  length diff [m]  arm diff [m]  active in         surfaces")
    for name in sorted(wrapped):
        n, dl, da, why = wrapped[name]
        wraps = muscles.get(name).getGeometryPath().getWrapSet()
        surfaces = []
        for i in range(wraps.getSize()):
            obj = wraps.get(i).getWrapObject()
            label = f"{obj.getName()} ({obj.getConcreteClassName()[4:].lower()}"
            label += ", MuJoCo inside wrap)" if obj.getName() in inside else ")"
            surfaces.append(label)
        print(f"  {name:32s} {n:8d}  {dl:15.2e}  {da:12.2e}  {'; '.join(sorted(why)):16s}  {', '.join(surfaces)}")

    # 4. Inverse dynamics, every force off (manus's torques are the net joint torques).
    worst_id, idd = inverse_dynamics_gap(osim, model, ref)
    print(f"inverse dynamics: {len(idd['q'])} frames of open-close, largest difference "
          f"{worst_id:.2e} of the frame's largest torque (tolerance {TOL_ID:g})")
    if worst_id > TOL_ID:
        failures.append(f"inverse dynamics differs by {worst_id:.2e} (relative)")

    # 5. Import: OpenSim's arm26 read by manus (`--osim`), against OpenSim on the same file.
    if (d / "arm26.json").exists():
        check_import(osim, d, failures)

    if failures:
        print("FAILED:")
        for f in failures[:40]:
            print("  ", f)
        return 1
    print("all checks hold")
    return 0


def inverse_dynamics_gap(osim, model, ref):
    """OpenSim's inverse dynamics of ref["id"] (every force off) against manus's torques: the
    largest difference relative to each frame's largest torque, and the trajectory."""
    for i in range(model.getForceSet().getSize()):
        model.getForceSet().get(i).set_appliesForce(False)
    model.setGravity(osim.Vec3(*ref["id"]["gravity"]))
    state = model.initSystem()
    coord = {n: model.getCoordinateSet().get(n) for n in ref["dofs"]}
    # The mobility index of each coordinate (OpenSim's generalized forces are in that order).
    index = {}
    for n in ref["dofs"]:
        for m in ref["dofs"]:
            coord[m].setSpeedValue(state, 0.0)
        coord[n].setSpeedValue(state, 1.0)
        u = state.getU()
        index[n] = max(range(u.size()), key=lambda i: abs(u.get(i)))
    solver = osim.InverseDynamicsSolver(model)
    worst = 0.0
    idd = ref["id"]
    for f in range(len(idd["q"])):
        for j, n in enumerate(ref["dofs"]):
            coord[n].setValue(state, idd["q"][f][j], False)
            coord[n].setSpeedValue(state, idd["qd"][f][j])
        model.assemble(state)
        model.realizeVelocity(state)
        udot = osim.Vector(state.getNU(), 0.0)
        for j, n in enumerate(ref["dofs"]):
            udot.set(index[n], idd["qdd"][f][j])
        tau = solver.solve(state, udot)
        scale = max(max(abs(x) for x in idd["torque"][f]), 1e-9)
        for j, n in enumerate(ref["dofs"]):
            worst = max(worst, abs(tau.get(index[n]) - idd["torque"][f][j]) / scale)
    return worst, idd


def check_import(osim, d, failures):
    """arm26 imported by manus: lengths and moment arms where neither wraps, and ID."""
    ref = json.loads((d / "arm26.json").read_text())
    model = osim.Model(str(d / "arm26.osim"))
    state = model.initSystem()
    coords = model.getCoordinateSet()
    coord = {n: coords.get(n) for n in ref["dofs"]}
    muscles = model.getMuscles()
    worst, compared, wrapped = 0.0, 0, {}
    for p in ref["postures"]:
        for j, n in enumerate(ref["dofs"]):
            coord[n].setValue(state, p["q"][j], False)
        model.realizePosition(state)
        for k, name in enumerate(ref["branches"]):
            mu = muscles.get(name)
            path = mu.getGeometryPath()
            osim_wraps = path.getCurrentPath(state).getSize() > path.getPathPointSet().getSize()
            d_len = abs(mu.getLength(state) - p["length"][k])
            d_arm = max(abs(mu.computeMomentArm(state, coord[n]) - p["arm"][j][k]) for j, n in enumerate(ref["dofs"]))
            if osim_wraps or p["wrapping"][k]:
                e = wrapped.setdefault(name, [0, 0.0, 0.0])
                e[0] += 1
                e[1] = max(e[1], d_len)
                e[2] = max(e[2], d_arm)
                continue
            compared += 1
            worst = max(worst, d_len, d_arm)
            if d_len > TOL_M or d_arm > TOL_M:
                failures.append(f"arm26 {name}: length differs by {d_len:.2e} m, moment arm by {d_arm:.2e} m with no wrap active")
    print(f"import of arm26: {compared} muscle-postures with no wrap active in either: largest "
          f"difference {worst:.2e} m (tolerance {TOL_M:g} m)")
    for name in sorted(wrapped):
        n, dl, da = wrapped[name]
        print(f"  {name:10s} wrapping at {n:2d} of {len(ref['postures'])} postures: length diff {dl:.2e} m, arm diff {da:.2e} m "
              f"(OpenSim's wrap objects and rules; manus: MuJoCo's, ellipsoids left out)")
    worst_id, idd = inverse_dynamics_gap(osim, model, ref)
    print(f"import of arm26: inverse dynamics on {len(idd['q'])} frames, largest difference "
          f"{worst_id:.2e} of the frame's largest torque (tolerance {TOL_ID:g})")
    if worst_id > TOL_ID:
        failures.append(f"arm26 inverse dynamics differs by {worst_id:.2e} (relative)")


if __name__ == "__main__":
    if len(sys.argv) != 2:
        print(__doc__)
        sys.exit(2)
    sys.exit(main(sys.argv[1]))
