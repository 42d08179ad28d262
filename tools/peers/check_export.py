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
   The passive joint moments (ExpressionBasedCoordinateForce) equal manus's within 1e-9 N m,
   and so do the passive bands' (Ligaments: tension x moment arm).
4. Inverse dynamics on open-close (OpenSim's InverseDynamicsSolver with every force off) equals
   manus's torques within 1e-6 relative (to the largest torque of the frame, floor 1e-9 N m).
5. OpenSim models imported by manus (DIR/arm26.json, DIR/arm26_moving.json (arm26 with two
   MovingPathPoints, fixtures/opensim/arm26_moving.osim), DIR/wrist_with_mass.json, and hand38.osim
   itself read back, DIR/hand38.json): lengths and moment arms within 1e-6 m at every posture,
   wrapped or not (manus wraps an imported path by OpenSim's rules); where OpenSim's own
   numbers use wrap points it has since moved (its cached ground positions), the wrapped length
   is checked against OpenSim's current path instead and the difference reported. Inverse
   dynamics within 1e-6 relative (the wrist's coupled coordinates reduced by their couplers'
   slopes).
6. The wrist model exported again by manus (DIR/wrist_exported.osim) loads in OpenSim and gives
   the original file's lengths and moment arms within 1e-6 m.
7. fixtures/opensim/far_side_sphere.osim: OpenSim 4.6 gives a path that a quadrant sends the long
   way round a sphere a negative arc (and length); manus's length must be OpenSim's straight
   parts plus the arc's magnitude.

Exit status 0 when every check holds, 1 otherwise. Prints a report either way.
"""

import json
import math
import sys
from pathlib import Path

TOL_M = 1e-6
TOL_ID = 1e-6
# A wrap point whose cached ground position is further than this from where it is [m].
STALE = 1e-10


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

    # 3c. Passive bands (Ligaments over a cylinder per joint): tension x moment arm, summed per
    # coordinate, at the same postures.
    ligaments = [osim.Ligament.safeDownCast(forces.get(i)) for i in range(forces.getSize())]
    ligaments = [f for f in ligaments if f is not None]
    worst_band = 0.0
    largest_band = 0.0
    for p in ref["postures"]:
        for j, n in enumerate(ref["dofs"]):
            coord[n].setValue(state, p["q"][j], False)
        model.realizePosition(state)
        for j, n in enumerate(ref["dofs"]):
            moment = sum(f.getTension(state) * f.computeMomentArm(state, coord[n]) for f in ligaments)
            worst_band = max(worst_band, abs(moment - p["bands"][j]))
            largest_band = max(largest_band, abs(p["bands"][j]))
    print(f"passive bands: {len(ligaments)} Ligaments at {len(ref['postures'])} postures, largest "
          f"difference {worst_band:.2e} N m (largest band moment {largest_band:.2e} N m)")
    if largest_band > 0.0 and (not ligaments or worst_band > 1e-9):
        failures.append(f"passive band moments differ by {worst_band:.2e} N m")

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

    # 5. Import: OpenSim's arm26 and wrist models read by manus (`--osim`), against OpenSim on
    # the same files.
    # (wrist_with_mass: wrist.osim with assumed body masses, its own being all zero.)
    for name in ["arm26", "arm26_moving", "wrist_with_mass", "hand38"]:
        if (d / f"{name}.json").exists():
            check_import(osim, d, name, failures)

    # 6. The wrist model exported again by manus: OpenSim loads it, and its lengths and moment
    # arms equal those of OpenSim's own file.
    if (d / "wrist_exported.osim").exists():
        check_reexport(osim, d, failures)

    # 7. OpenSim's far-side sphere arc: negative in OpenSim 4.6, the long way's in manus.
    if (d / "far_side_sphere.json").exists():
        check_far_side_sphere(osim, d, failures)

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
    worst, _ = imported_inverse_dynamics_gap(osim, model, ref, {})
    return worst, ref["id"]


def coupler_functions(osim, model):
    """Each enforced CoordinateCouplerConstraint as dependent -> (independent, function, scale)."""
    out = {}
    cs = model.getConstraintSet()
    for i in range(cs.getSize()):
        c = osim.CoordinateCouplerConstraint.safeDownCast(cs.get(i))
        if c is None or not c.get_isEnforced():
            continue
        names = c.getIndependentCoordinateNames()
        out[c.getDependentCoordinateName()] = (names.get(0), c.getFunction(),
                                              float(c.getPropertyByName("scale_factor").toString()))
    return out


def derivatives(osim, f, x):
    """f(x), f'(x), f''(x) of an OpenSim Function of one variable."""
    at = osim.Vector(1, x)
    one, two = osim.StdVectorInt(), osim.StdVectorInt()
    one.append(0)
    two.append(0)
    two.append(0)
    return f.calcValue(at), f.calcDerivative(one, at), f.calcDerivative(two, at)


def check_import(osim, d, name, failures):
    """An OpenSim model imported by manus (DIR/NAME.json, from `cargo xtask osim-reference`)
    against OpenSim on the same file: lengths and moment arms about every independent coordinate
    (computeMomentArm, which counts coupled coordinates through the constraint) where neither
    wraps, and inverse dynamics (OpenSim's per-mobility forces, those of coupled coordinates
    added to their independent coordinate's times df/dq: what manus's reduced torques are)."""
    ref = json.loads((d / f"{name}.json").read_text())
    model = osim.Model(str(d / f"{name}.osim"))
    state = model.initSystem()
    coords = model.getCoordinateSet()
    coord = {n: coords.get(n) for n in ref["dofs"]}
    couplers = coupler_functions(osim, model)
    muscles = model.getMuscles()
    worst, compared = 0.0, 0
    worst_wrapped, wrapped_compared = 0.0, 0
    stale = {}  # muscle -> [postures, staleness, length diff, arm diff]
    moving = {}  # muscle -> [postures, OpenSim's left-out term, computeMomentArm's difference]
    for p in ref["postures"]:
        # The coupled coordinates from their functions (exact; OpenSim's assemble() would move
        # every coordinate by ~1e-10 to satisfy the constraints in least squares).
        for j, n in enumerate(ref["dofs"]):
            coord[n].setValue(state, p["q"][j], False)
        for dep, (ind, fn, scale) in couplers.items():
            coords.get(dep).setValue(state, scale * derivatives(osim, fn, p["q"][ref["dofs"].index(ind)])[0], False)
        model.realizePosition(state)
        for k, mname in enumerate(ref["branches"]):
            mu = muscles.get(mname)
            length, staleness = current_path_length(osim, state, mu.getGeometryPath())
            d_len = abs(mu.getLength(state) - p["length"][k])
            missed = same_body_moving_terms(osim, state, mu.getGeometryPath())
            arms = [mu.computeMomentArm(state, coord[n]) for n in ref["dofs"]]
            d_arm = max(abs(a - p["arm"][j][k]) for j, a in enumerate(arms))
            if any(abs(v) > 1e-12 for v in missed.values()):
                # OpenSim's moment arm leaves out a moving point's motion along a segment to a
                # point on its own body: compare with it put back, and report what it left out.
                fixed = [a + missed.get(n, 0.0) for a, n in zip(arms, ref["dofs"])]
                e = moving.setdefault(mname, [0, 0.0, 0.0])
                e[0] += 1
                e[1] = max(e[1], max(abs(v) for v in missed.values()))
                e[2] = max(e[2], d_arm)
                d_arm = max(abs(a - p["arm"][j][k]) for j, a in enumerate(fixed))
            if p["wrapping"][k] or staleness > 0.0:
                # The path as OpenSim wrapped it (its wrap points where they are now): manus's
                # length must be that.
                d_fresh = abs(length - p["length"][k])
                wrapped_compared += 1
                worst_wrapped = max(worst_wrapped, d_fresh)
                if d_fresh > TOL_M:
                    failures.append(f"{name} {mname}: wrapped length differs from OpenSim's path by {d_fresh:.2e} m")
            if staleness > STALE:
                # OpenSim's own length and moment arms use wrap points' cached positions.
                e = stale.setdefault(mname, [0, 0.0, 0.0, 0.0])
                e[0] += 1
                e[1], e[2], e[3] = max(e[1], staleness), max(e[2], d_len), max(e[3], d_arm)
                continue
            compared += 1
            worst = max(worst, d_len, d_arm)
            if d_len > TOL_M or d_arm > TOL_M:
                failures.append(f"{name} {mname}: length differs by {d_len:.2e} m, moment arm by {d_arm:.2e} m")
    print(f"import of {name}: {compared} muscle-postures, lengths (getLength) and moment arms "
          f"(computeMomentArm): largest difference {worst:.2e} m (tolerance {TOL_M:g} m)")
    if wrapped_compared:
        print(f"import of {name}: {wrapped_compared} of them wrapped: length against OpenSim's current "
              f"path (its points where they are, plus its wrap lengths) to {worst_wrapped:.2e} m")
    for mname in sorted(moving):
        n, missed, da = moving[mname]
        print(f"  {mname:10s} at {n:2d} of {len(ref['postures'])} postures OpenSim's computeMomentArm leaves out a "
              f"MovingPathPoint's own motion along a segment to a point on its body (up to {missed:.2e} m; "
              f"GeometryPath::produceForces adds it only across bodies): with it put back, the moment arms are "
              f"compared above; as OpenSim gives them they differ from manus by {da:.2e} m")
    for mname in sorted(stale):
        n, st, dl, da = stale[mname]
        print(f"  {mname:10s} at {n:2d} of {len(ref['postures'])} postures OpenSim's own length and moment arms "
              f"use wrap points it has since moved (by up to {st:.2e} m; Point::getLocationInGround's cache): "
              f"they differ from manus by {dl:.2e} m (length), {da:.2e} m (moment arm)")
    worst_id, frames = imported_inverse_dynamics_gap(osim, model, ref, couplers)
    print(f"import of {name}: inverse dynamics on {frames} frames"
          f"{f' ({len(couplers)} coupled coordinates)' if couplers else ''}, largest difference "
          f"{worst_id:.2e} of the frame's largest torque (tolerance {TOL_ID:g})")
    if worst_id > TOL_ID:
        failures.append(f"{name} inverse dynamics differs by {worst_id:.2e} (relative)")


def same_body_moving_terms(osim, state, path):
    """What OpenSim's moment arm leaves out for a path's MovingPathPoints: for each segment from a
    moving point P to a neighbour N on the same body, u(P->N) . dP/dq (in ground), keyed by P's
    coordinate name. (GeometryPath::produceForces applies a moving point's generalized force only
    for segments whose two points are on different bodies; the length changes either way.)"""
    cp = path.getCurrentPath(state)
    out = {}
    for i in range(cp.getSize()):
        mp = osim.MovingPathPoint.safeDownCast(cp.get(i))
        if mp is None:
            continue
        frame = mp.getParentFrame()
        dpdq = frame.expressVectorInGround(state, mp.getdPointdQ(state))
        here = mp.getLocationInGround(state)
        for j in (i - 1, i + 1):
            if 0 <= j < cp.getSize() and cp.get(j).getParentFrame().getMobilizedBodyIndex() == frame.getMobilizedBodyIndex():
                there = cp.get(j).getLocationInGround(state)
                d = [there.get(c) - here.get(c) for c in range(3)]
                n = sum(x * x for x in d) ** 0.5
                if n > 0:
                    name = mp.getXCoordinate().getName()
                    out[name] = out.get(name, 0.0) + sum(d[c] / n * dpdq.get(c) for c in range(3))
    return out


def current_path_length(osim, state, path):
    """The length of OpenSim's current (wrapped) path from where its points are, and how far the
    positions OpenSim's own length uses (Point::getLocationInGround, cached per state) are from
    those: a PathWrapPoint's cache keeps its first position while later wrap passes move it."""
    cp = path.getCurrentPath(state)
    length, staleness, prev = 0.0, 0.0, None
    for i in range(cp.getSize()):
        pt = cp.get(i)
        now = pt.getParentFrame().findStationLocationInGround(state, pt.getLocation(state))
        cached = pt.getLocationInGround(state)
        now = [now.get(c) for c in range(3)]
        staleness = max(staleness, max(abs(now[c] - cached.get(c)) for c in range(3)))
        if prev is not None:
            wp, wq = osim.PathWrapPoint.safeDownCast(prev[0]), osim.PathWrapPoint.safeDownCast(pt)
            if wp is not None and wq is not None and wp.getWrapObject().getName() == wq.getWrapObject().getName():
                length += wq.getWrapLength(state)
            else:
                length += sum((now[c] - prev[1][c]) ** 2 for c in range(3)) ** 0.5
        prev = (pt, now)
    return length, staleness


def check_far_side_sphere(osim, d, failures):
    """fixtures/opensim/far_side_sphere.osim at q = 0: OpenSim's length, and manus's (DIR/
    far_side_sphere.json), which must be OpenSim's straight parts plus the arc's magnitude."""
    manus_length = json.loads((d / "far_side_sphere.json").read_text())["length"]
    model = osim.Model(str(Path(__file__).resolve().parents[2] / "fixtures/opensim/far_side_sphere.osim"))
    state = model.initSystem()
    model.realizePosition(state)
    path = model.getMuscles().get(0).getGeometryPath()
    cp = path.getCurrentPath(state)
    straight, arc = 0.0, 0.0
    for i in range(1, cp.getSize()):
        a, b = cp.get(i - 1), cp.get(i)
        wb = osim.PathWrapPoint.safeDownCast(b)
        if osim.PathWrapPoint.safeDownCast(a) is not None and wb is not None:
            arc = wb.getWrapLength(state)
        else:
            straight += a.calcDistanceBetween(state, b)
    print(f"far-side sphere arc (fixtures/opensim/far_side_sphere.osim): OpenSim's length {path.getLength(state):.6f} m "
          f"(its arc {arc:.6f} m), manus's {manus_length:.6f} m (the arc the long way round, positive)")
    if abs(manus_length - (straight + abs(arc))) > 1e-12:
        failures.append(f"far-side sphere: manus's length {manus_length} is not OpenSim's straight parts plus |arc| {straight + abs(arc)}")


def check_reexport(osim, d, failures):
    """OpenSim on manus's export of the imported wrist model against OpenSim on the original, at
    the postures of wrist_with_mass.json (the coupled coordinates from each file's couplers)."""
    ref = json.loads((d / "wrist_with_mass.json").read_text())
    models = [osim.Model(str(d / name)) for name in ("wrist_with_mass.osim", "wrist_exported.osim")]
    states = [m.initSystem() for m in models]
    worst, compared = 0.0, 0
    for p in ref["postures"]:
        values = []
        for m, state in zip(models, states):
            coords = m.getCoordinateSet()
            for j, n in enumerate(ref["dofs"]):
                coords.get(n).setValue(state, p["q"][j], False)
            for dep, (ind, fn, scale) in coupler_functions(osim, m).items():
                coords.get(dep).setValue(state, scale * derivatives(osim, fn, p["q"][ref["dofs"].index(ind)])[0], False)
            m.realizePosition(state)
            muscles = m.getMuscles()
            row = []
            for name in ref["branches"]:
                mu = muscles.get(name)
                row.append(mu.getLength(state))
                row.extend(mu.computeMomentArm(state, coords.get(n)) for n in ref["dofs"])
            values.append(row)
        worst = max(worst, max(abs(a - b) for a, b in zip(*values)))
        compared += 1
    print(f"wrist exported by manus, loaded by OpenSim: lengths and moment arms at {compared} postures "
          f"equal OpenSim's on the original file to {worst:.2e} m (tolerance {TOL_M:g} m)")
    if worst > TOL_M:
        failures.append(f"the re-exported wrist differs from the original in OpenSim by {worst:.2e} m")


def imported_inverse_dynamics_gap(osim, model, ref, couplers):
    """OpenSim's inverse dynamics of ref["id"] with every force off against manus's torques, the
    largest difference relative to each frame's largest torque (floor 1e-9 N m), and the frame
    count. `couplers` (dependent -> (independent, function, scale)) gives the coupled
    coordinates their values, speeds and accelerations and adds their generalized forces to
    their independent coordinates' times the slope."""
    for i in range(model.getForceSet().getSize()):
        model.getForceSet().get(i).set_appliesForce(False)
    model.setGravity(osim.Vec3(*ref["id"]["gravity"]))
    state = model.initSystem()
    coords = model.getCoordinateSet()
    names = ref["dofs"] + sorted(couplers)
    coord = {n: coords.get(n) for n in names}
    index = {}
    for n in names:
        for m in names:
            coord[m].setSpeedValue(state, 0.0)
        coord[n].setSpeedValue(state, 1.0)
        u = state.getU()
        index[n] = max(range(u.size()), key=lambda i: abs(u.get(i)))
    solver = osim.InverseDynamicsSolver(model)
    worst = 0.0
    idd = ref["id"]
    for f in range(len(idd["q"])):
        q = dict(zip(ref["dofs"], idd["q"][f]))
        qd = dict(zip(ref["dofs"], idd["qd"][f]))
        qdd = dict(zip(ref["dofs"], idd["qdd"][f]))
        slope = {}
        for dep, (ind, fn, scale) in couplers.items():
            v, d1, d2 = derivatives(osim, fn, q[ind])
            slope[dep] = scale * d1
            q[dep] = scale * v
            qd[dep] = scale * d1 * qd[ind]
            qdd[dep] = scale * (d1 * qdd[ind] + d2 * qd[ind] ** 2)
        for n in names:
            coord[n].setValue(state, q[n], False)
            coord[n].setSpeedValue(state, qd[n])
        model.realizeVelocity(state)
        udot = osim.Vector(state.getNU(), 0.0)
        for n in names:
            udot.set(index[n], qdd[n])
        tau = solver.solve(state, udot)
        reduced = {n: tau.get(index[n]) for n in ref["dofs"]}
        for dep, (ind, _, _) in couplers.items():
            reduced[ind] += slope[dep] * tau.get(index[dep])
        scale = max(max(abs(x) for x in idd["torque"][f]), 1e-9)
        for j, n in enumerate(ref["dofs"]):
            worst = max(worst, abs(reduced[n] - idd["torque"][f][j]) / scale)
    return worst, len(idd["q"])


if __name__ == "__main__":
    if len(sys.argv) != 2:
        print(__doc__)
        sys.exit(2)
    sys.exit(main(sys.argv[1]))
