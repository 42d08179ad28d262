//! OpenSim's wrapping, so that an imported .osim model's wrapped paths are the ones OpenSim
//! computes (OpenSim 4.6: `GeometryPath::applyWrapObjects` and the `wrapLine` of `WrapSphere`,
//! `WrapCylinder` and `WrapEllipsoid`). Written here from reading that source; the check is
//! OpenSim itself (`tools/peers/check_export.py` compares lengths and moment arms of arm26,
//! whose paths wrap over cylinders and ellipsoids, and of exported hand38).
//!
//! These are not MuJoCo's rules ([`crate::wrap`]), and not shortest paths:
//! - A path's wrap objects apply to the whole path (or a range of its points). For each object,
//!   every segment in range is tried; a "mandatory" wrap (the segment crosses the object) is
//!   taken at once, else the wrap that lengthens the path least. With two or more objects this
//!   repeats, each object seeing the others' contact points, until the length changes by less
//!   than 0.5 mm (at most 8 passes); after the first pass, if the first object did not wrap and
//!   the second had a point inside it, the two swap order.
//! - A quadrant restricts wrapping to one half of the object: a segment with an end on that side
//!   wraps only if it crosses the object, or (cylinder, sphere) if its ends are on opposite
//!   sides of the axis and its closest point to the axis is on the other half.
//! - Cylinder: finite (no wrap when both contact points lie beyond its ends); the contact points
//!   are the 2D tangent points slid along the generator to the plane through the two ends and
//!   an apex point, and the path on the surface is a helix. With more than one wrap object on
//!   the path, the contact points are then moved until the straight parts meet the helix within
//!   0.1 degree (up to 100 steps); with one, they are not.
//! - Sphere: the great circle in the plane through the ends and the centre.
//! - Ellipsoid: a wrapping plane from the "Frans", fan or midpoint technique (the path's
//!   `method`), tangent points found in that plane by a damped Newton iteration, and the length
//!   on the surface summed over chords of about 1 mm (at most 499).
//!
//! Where OpenSim 4.6 is wrong, this follows its algorithm but not its defect
//! (`tools/peers/check_export.py` shows each on OpenSim itself):
//! - Where a quadrant sends a path the long way round a sphere, OpenSim gives the arc a negative
//!   length (`angle = -(2 pi - angle)` in `WrapSphere::wrapLine`; `far_side_sphere.osim`'s
//!   muscle has length -0.016 m): here the long way's arc, positive.
//! - OpenSim's lengths and segment directions take a wrap point's ground position from a cache
//!   (`Point::getLocationInGround`) that `PathWrapPoint::setLocation` does not clear, so after
//!   the first pass they use the point where it was. The passes here decide as OpenSim's do
//!   (their stopping test and choice of segment use those cached positions, `seen_at`), so
//!   they end with OpenSim's path; its length and moment arms are then computed from where its
//!   points are.
//! - An ellipsoid arc whose rays miss the surface is NaN in OpenSim; here it is finite (see
//!   `surface_arc`), and a sphere wrap of a segment through the centre (where OpenSim reuses
//!   the previous call's points) is no wrap.
//!
//! Every function works in the wrap object's own frame (its centre at the origin; a cylinder's
//! axis along z). Where OpenSim would read uninitialised values (lines parallel to a
//! cylinder's axis, a closest-point iteration that does not converge) this code keeps a defined
//! result, named at each place.

use manus_anatomy::{Quadrant, Shape, WrapMethod};
use nalgebra::{Matrix3, Matrix4, Vector3, Vector4};

type V3 = Vector3<f64>;

/// OpenSim's `ROUNDOFF_ERROR` (SimmMacros.h), used by `EQUAL_WITHIN_ERROR`.
const ROUNDOFF: f64 = 2e-13;
/// OpenSim's `LINE_EPSILON` (WrapMath.cpp).
const LINE_EPSILON: f64 = 1e-5;
/// The path length change below which OpenSim stops iterating over a path's wrap objects [m].
const PASS_TOLERANCE: f64 = 0.0005;
/// Cylinder: tangency threshold of the contact-point adjustment (0.1 degree), and its steps.
const TANGENCY_THRESHOLD: f64 = 0.1 * std::f64::consts::PI / 180.0;
const MAX_TANGENCY_STEPS: usize = 100;
/// Ellipsoid constants (WrapEllipsoid.cpp).
const MU_BLEND_MIN: f64 = 0.7073;
const MU_BLEND_MAX: f64 = 0.9;
const NUM_FAN_SAMPLES: usize = 300;
const SV_BOUNDARY_BLEND: f64 = 0.3;
const ELLIPSOID_TINY: f64 = 1e-8;

/// What wrapping one segment over one object gave (OpenSim's `WrapAction`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WrapAction {
    /// The segment does not wrap.
    NoWrap,
    /// An end of the segment is inside the object.
    InsideRadius,
    /// It wraps, but another segment may wrap with a smaller change in length.
    Wrapped,
    /// It wraps and must be taken.
    Mandatory,
}

/// A wrapped segment in the object's frame: the contact points and the length between them
/// on the surface.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OsimWrapped {
    pub r1: V3,
    pub r2: V3,
    pub length: f64,
}

/// Wraps the segment `p1 -> p2` (in the object's frame) over `shape`. `single` is true when
/// the path has this one wrap object (OpenSim then skips the cylinder's tangency adjustment).
/// The result is `Some` exactly when the action is `Wrapped` or `Mandatory`.
pub fn wrap_line(
    shape: &Shape,
    p1: &V3,
    p2: &V3,
    quadrant: Quadrant,
    method: WrapMethod,
    single: bool,
) -> (WrapAction, Option<OsimWrapped>) {
    match *shape {
        Shape::Sphere { radius } => sphere(radius, p1, p2, quadrant),
        Shape::Cylinder {
            radius,
            half_length,
        } => cylinder(radius, 2.0 * half_length, p1, p2, quadrant, single),
        Shape::Ellipsoid { radii } => ellipsoid(V3::from(radii), p1, p2, quadrant, method),
    }
}

/// One point of a path while its wraps are computed: world position, body, and which wrap
/// object put it there (`None`: a site).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PathPoint {
    pub x: V3,
    pub body: manus_anatomy::BodyId,
    /// The path node of a site; for a contact point, 0 (the first) or 1 (the second).
    pub index: usize,
    pub wrap: Option<usize>,
}

/// One wrap object of a path in world terms.
#[derive(Debug, Clone, Copy)]
pub struct WrapObject {
    pub shape: Shape,
    pub centre: V3,
    /// Columns: the object's axes in world coordinates.
    pub rot: Matrix3<f64>,
    pub body: manus_anatomy::BodyId,
    pub quadrant: Quadrant,
    pub method: WrapMethod,
    /// First and last path node (inclusive) whose segments may wrap.
    pub range: [usize; 2],
}

/// Scratch space for [`apply_wraps`], sized once so that a path computation allocates nothing.
#[derive(Debug, Clone, Default)]
pub struct WrapScratch {
    /// The path's wrap objects, in its order.
    pub objects: Vec<WrapObject>,
    pub path: Vec<PathPoint>,
    /// Per wrap object: the length on its surface when it wraps.
    pub length: Vec<f64>,
    order: Vec<usize>,
    action: Vec<WrapAction>,
    /// Per wrap object, its two contact points' positions as OpenSim's cache has them.
    seen: Vec<[Option<V3>; 2]>,
}

impl WrapScratch {
    /// Room for a path of `nodes` sites and `wraps` wrap objects.
    pub fn with_capacity(nodes: usize, wraps: usize) -> WrapScratch {
        WrapScratch {
            objects: Vec::with_capacity(wraps),
            path: Vec::with_capacity(nodes + 2 * wraps),
            length: vec![0.0; wraps],
            order: Vec::with_capacity(wraps),
            action: Vec::with_capacity(wraps),
            seen: Vec::with_capacity(wraps),
        }
    }
}

/// Inserts the contact points of `s.objects` into `s.path` (which holds the path's active
/// sites, in order, with `index` their node) by OpenSim's `applyWrapObjects`; `s.length[w]` is
/// then object w's length on its surface where it wraps. Returns the path length.
pub fn apply_wraps(s: &mut WrapScratch) -> f64 {
    let WrapScratch {
        objects,
        path,
        length,
        order,
        action,
        seen,
    } = s;
    let n = objects.len();
    seen.clear();
    seen.resize(n, [None; 2]);
    let single = n == 1;
    order.clear();
    order.extend(0..n);
    action.clear();
    action.resize(n, WrapAction::NoWrap);
    let passes = if n < 2 { 1 } else { 8 };
    let mut last_length = f64::INFINITY;
    for pass in 0..passes {
        for i in 0..n {
            action[i] = WrapAction::NoWrap;
            let w = order[i];
            let o = &objects[w];
            remove_contacts(path, w);
            // The first and last active sites within the range, and where they are in the
            // path now (OpenSim stops all wrapping if the range has no active point).
            let in_range =
                |p: &PathPoint| p.wrap.is_none() && p.index >= o.range[0] && p.index <= o.range[1];
            let (Some(start), Some(end)) = (
                path.iter().position(in_range),
                path.iter().rposition(in_range),
            ) else {
                return path_length(path, length);
            };
            let to_local = |x: &V3| o.rot.tr_mul(&(x - o.centre));
            let mut best: Option<(usize, OsimWrapped)> = None;
            let mut least_change = f64::INFINITY;
            for k in start..end {
                let (a, b) = (path[k], path[k + 1]);
                if a.wrap.is_some() && a.wrap == b.wrap {
                    continue;
                }
                let (act, wrapped) = wrap_line(
                    &o.shape,
                    &to_local(&a.x),
                    &to_local(&b.x),
                    o.quadrant,
                    o.method,
                    single,
                );
                action[i] = act;
                let Some(wr) = wrapped else { continue };
                if act == WrapAction::Mandatory {
                    best = Some((k, wr));
                    break;
                }
                // OpenSim's `calcPathLengthChange`, from the ends' ground positions as it has
                // them cached.
                let (ax, bx) = (seen_at(seen, &a), seen_at(seen, &b));
                let r1 = o.centre + o.rot * wr.r1;
                let r2 = o.centre + o.rot * wr.r2;
                let change = (ax - r1).norm() + wr.length + (bx - r2).norm() - (ax - bx).norm();
                if change < least_change {
                    best = Some((k, wr));
                    least_change = change;
                }
            }
            if let Some((k, wr)) = best {
                let contact = |r: &V3, second: usize| PathPoint {
                    x: o.centre + o.rot * r,
                    body: o.body,
                    index: second,
                    wrap: Some(w),
                };
                path.insert(k + 1, contact(&wr.r1, 0));
                path.insert(k + 2, contact(&wr.r2, 1));
                length[w] = wr.length;
            }
        }
        // The pass's length as OpenSim has it (`calcLengthAfterPathComputation`), from cached
        // ground positions.
        let total: f64 = path
            .windows(2)
            .map(|p| match (p[0].wrap, p[1].wrap) {
                (Some(a), Some(b)) if a == b => length[a],
                _ => (seen_at(seen, &p[1]) - seen_at(seen, &p[0])).norm(),
            })
            .sum();
        if (total - last_length).abs() < PASS_TOLERANCE {
            break;
        }
        last_length = total;
        if pass == 0
            && n > 1
            && action[0] == WrapAction::NoWrap
            && action[1] == WrapAction::InsideRadius
        {
            order.swap(0, 1);
            remove_contacts(path, 0);
        }
    }
    path_length(path, length)
}

/// Where OpenSim takes point `p` to be in ground: a site where it is; a contact point where it
/// was the first time its position in ground was asked for in this computation.
/// (`Point::getLocationInGround` caches the position per state, and `PathWrapPoint::
/// setLocation` does not clear that cache: so after the first query, OpenSim's lengths and
/// segment directions keep a wrap point's first position while it moves on. Its wrap
/// computations use the current one.)
fn seen_at(seen: &mut [[Option<V3>; 2]], p: &PathPoint) -> V3 {
    match p.wrap {
        None => p.x,
        Some(w) => *seen[w][p.index].get_or_insert(p.x),
    }
}

fn remove_contacts(path: &mut Vec<PathPoint>, w: usize) {
    if let Some(j) = path.iter().position(|p| p.wrap == Some(w)) {
        path.drain(j..j + 2);
    }
}

/// Straight segments plus the length on each wrap object between its two contact points.
pub fn path_length(path: &[PathPoint], wrap_length: &[f64]) -> f64 {
    path.windows(2)
        .map(|p| match (p[0].wrap, p[1].wrap) {
            (Some(a), Some(b)) if a == b => wrap_length[a],
            _ => (p[1].x - p[0].x).norm(),
        })
        .sum()
}

// --- OpenSim's small geometry helpers (WrapMath), with its conventions ----------------------

/// `DSIGN`: 1 for a >= 0 (and -1 for NaN, as the C comparison gives).
fn dsign(a: f64) -> f64 {
    if a >= 0.0 {
        1.0
    } else {
        -1.0
    }
}

/// `NormalizeOrZero`: the unit vector (zero below machine epsilon) and the norm.
fn unit_or_zero(v: &V3) -> (V3, f64) {
    let mag = v.norm();
    if mag >= f64::EPSILON {
        (v / mag, mag)
    } else {
        (V3::zeros(), mag)
    }
}

fn unit0(v: &V3) -> V3 {
    unit_or_zero(v).0
}

/// `GetClosestPointOnLineToPoint`: the point of the line `line_pt + t line` closest to `pt`,
/// and t in units of `line`'s length.
fn closest_on_line(pt: &V3, line_pt: &V3, line: &V3) -> (V3, f64) {
    let (v1, mag) = unit_or_zero(&(pt - line_pt));
    let (v2, mag2) = unit_or_zero(line);
    let t = v1.dot(&v2) * mag;
    (line_pt + v2 * t, t / mag2)
}

/// `IntersectLines`: the closest points of the lines p1-p2 and p3-p4 and their parameters
/// (in units of each segment's length); `None` for parallel lines.
fn intersect_lines(p1: &V3, p2: &V3, p3: &V3, p4: &V3) -> Option<(V3, f64, V3, f64)> {
    let (vec1, mag1) = unit_or_zero(&(p2 - p1));
    let (vec2, mag2) = unit_or_zero(&(p4 - p3));
    let cross = vec1.cross(&vec2);
    let denom = cross.norm_squared();
    if denom.abs() <= ROUNDOFF {
        return None;
    }
    let d = p3 - p1;
    let t = d.dot(&vec1.cross(&cross)) / denom;
    let s = d.dot(&vec2.cross(&cross)) / denom;
    Some((p1 + vec1 * s, s / mag1, p3 + vec2 * t, t / mag2))
}

/// `IntersectLineSegPlane`: where the segment pt1-pt2 (slightly extended) meets the plane
/// `n . x + d = 0`.
fn intersect_segment_plane(pt1: &V3, pt2: &V3, n: &V3, d: f64) -> Option<V3> {
    let v = pt2 - pt1;
    let dot = v.dot(n);
    if dot.abs() < LINE_EPSILON {
        return None;
    }
    let t = (-d - n.dot(pt1)) / dot;
    if !(-LINE_EPSILON..=1.0 + LINE_EPSILON).contains(&t) {
        return None;
    }
    Some(pt1 + v * t)
}

/// The angle between two vectors by `acos` of the cosine, as OpenSim computes it (NaN when
/// rounding takes the cosine past 1, as in C).
fn acos_between(a: &V3, b: &V3) -> f64 {
    (a.dot(b) / (a.norm() * b.norm())).acos()
}

// --- Cylinder --------------------------------------------------------------------------------

fn cylinder(
    radius: f64,
    length: f64,
    p1: &V3,
    p2: &V3,
    quadrant: Quadrant,
    single: bool,
) -> (WrapAction, Option<OsimWrapped>) {
    let none = |a| (a, None);
    let axis_pt = V3::new(0.0, 0.0, -1.0);
    let dn = V3::z();
    let r2 = radius * radius;
    let dist2_to_axis = |p: &V3| {
        let d = axis_pt - p;
        (d - dn * d.dot(&dn)).norm_squared()
    };
    if dist2_to_axis(p1) < r2 || dist2_to_axis(p2) < r2 {
        return none(WrapAction::InsideRadius);
    }
    // The segment's closest approach to the cylinder's axis (OpenSim leaves these
    // uninitialised for a segment parallel to the axis; NaN makes every test below false).
    let (near12, t12, near00) = match intersect_lines(
        p1,
        p2,
        &V3::new(0.0, 0.0, -0.5 * length),
        &V3::new(0.0, 0.0, 0.5 * length),
    ) {
        Some((a, s, b, _)) => (a, s, b),
        None => (V3::repeat(f64::NAN), f64::NAN, V3::repeat(f64::NAN)),
    };
    let crosses = (near12 - near00).norm_squared() < r2 && t12 > 0.0 && t12 < 1.0;
    let constrained = quadrant.axis();
    let mut action = WrapAction::Wrapped;
    if constrained.is_none() {
        if crosses {
            action = WrapAction::Mandatory;
        } else {
            return none(WrapAction::NoWrap);
        }
    }

    // Preliminary tangent points: two candidates from each end, in the plane normal to the
    // axis through that end.
    let tangents = |p: &V3| {
        let (foot, _) = closest_on_line(p, &axis_pt, &dn);
        let (vv, dist) = unit_or_zero(&(p - foot));
        let sin_theta = radius / dist;
        let along = radius * sin_theta;
        let pp = foot + vv * along;
        let across = (r2 - along * along).sqrt();
        let uu = dn.cross(&vv);
        (foot, dist, pp + uu * across, pp - uu * across)
    };
    let (p11, p11_dist, r1a, r1b) = tangents(p1);
    let (p22, p22_dist, r2a, r2b) = tangents(p2);

    let mut far_side = false;
    let mut long_wrap = false;
    let (mut r1, mut r2) = if let Some((ax, sign)) = constrained {
        let on = |v: &V3| dsign(v[ax]) == sign;
        if on(p1) || on(p2) {
            if crosses {
                action = WrapAction::Mandatory;
            } else if dsign(p1[ax]) != dsign(p2[ax]) && !on(&near12) {
                action = WrapAction::Wrapped;
            } else {
                return none(WrapAction::NoWrap);
            }
        }
        let alpha = acos_between(&(r1a - p11), &(r2b - p22));
        let beta = acos_between(&(r1b - p11), &(r2a - p22));
        // OpenSim's `alpha > beta` and its else branch (true for NaN too).
        let wider = alpha > beta;
        let not_wider = !wider;
        // Which pair lies on the active half; if the first end's two are both on or both off
        // it, the second end's decide.
        let (pick_a, far) = match (on(&r1a), on(&r1b)) {
            (true, false) => (true, wider),
            (false, true) => (false, not_wider),
            (true, true) => {
                if on(&r2a) {
                    (false, not_wider)
                } else {
                    (true, wider)
                }
            }
            (false, false) => {
                if on(&r2a) {
                    (false, not_wider)
                } else if on(&r2b) {
                    (true, wider)
                } else {
                    // None of the four is on the active half.
                    (wider, true)
                }
            }
        };
        far_side = far;
        let (r1, r2) = if pick_a { (r1a, r2b) } else { (r1b, r2a) };
        let sum_musc = (r1 - p1) + (r2 - p2);
        let sum_r = (r1 - p11) + (r2 - p22);
        long_wrap = sum_r.dot(&sum_musc) < 0.0;
        (r1, r2)
    } else {
        let (a1, b1, a2, b2) = (
            unit0(&(r1a - p11)),
            unit0(&(r1b - p11)),
            unit0(&(r2a - p22)),
            unit0(&(r2b - p22)),
        );
        let (d1, d2, d3, d4) = (a1.dot(&a2), a1.dot(&b2), b1.dot(&a2), b1.dot(&b2));
        if d1 > d2 && d1 > d3 && d1 > d4 {
            (r1a, r2a)
        } else if d2 > d3 && d2 > d4 {
            (r1a, r2b)
        } else if d3 > d4 {
            (r1b, r2a)
        } else {
            (r1b, r2b)
        }
    };

    // The apex: where the plane through both ends and the axis point under the segment's
    // "middle" (split in proportion to the ends' distances from the axis) meets the surface,
    // on the near or far side.
    let t = p11_dist / (p11_dist + p22_dist);
    let mpt = p1 + (p2 - p1) * t;
    let (axispt, _) = closest_on_line(&mpt, &axis_pt, &dn);
    let normal = unit0(&unit0(&(p1 - axispt)).cross(&unit0(&(p2 - axispt)))).normalize();
    let apex1 = axispt + unit0(&dn.cross(&normal)) * radius;
    let apex2 = axispt + unit0(&normal.cross(&dn)) * radius;
    let nearer1 = (mpt - apex1).norm_squared() < (mpt - apex2).norm_squared();
    let apex = if nearer1 != far_side { apex1 } else { apex2 };

    // Slide the tangent points along their generators to the plane through p1, p2 and apex.
    let plane = unit0(&(p1 - apex)).cross(&unit0(&(p2 - apex))).normalize();
    let d = -p1.dot(&plane);
    let slide = |r: &V3| intersect_segment_plane(&(r - dn * 10.0), &(r + dn * 10.0), &plane, d);
    let (s1, s2) = (slide(&r1), slide(&r2));
    // OpenSim measures along the line through p11 with direction p22 (sic).
    if let Some(s) = s1 {
        let (c, _) = closest_on_line(&s, &p11, &p22);
        if (c - p22).norm_squared() < (p11 - p22).norm_squared() {
            r1 = s;
        }
    }
    if let Some(s) = s2 {
        let (c, _) = closest_on_line(&s, &p11, &p22);
        if (c - p11).norm_squared() < (p22 - p11).norm_squared() {
            r2 = s;
        }
    }

    // Both contact points beyond the cylinder's ends: no wrap.
    let h = 0.5 * length;
    let beyond = |r: &V3| r.z < -h || r.z > h;
    if beyond(&r1) && beyond(&r2) {
        return none(WrapAction::NoWrap);
    }
    let length = spiral(radius, p1, p2, long_wrap, single, &mut r1, &mut r2);
    (action, Some(OsimWrapped { r1, r2, length }))
}

/// OpenSim's `_make_spiral_path`: the helix from r1 to r2 (the long way round if `far`), its
/// length, and (unless the path has a single wrap object) the contact points moved until the
/// straight parts are tangent to it.
fn spiral(radius: f64, p1: &V3, p2: &V3, far: bool, single: bool, r1: &mut V3, r2: &mut V3) -> f64 {
    let dn = V3::z();
    let sense = if far { -1.0 } else { 1.0 };
    let mut steps = 0;
    loop {
        let (r1a, r2a) = (V3::new(0.0, 0.0, r1.z), V3::new(0.0, 0.0, r2.z));
        let axial = r2.z - r1.z;
        let (uu, vv) = (*r1 - r1a, *r2 - r2a);
        let mut theta = uu.cross(&vv).dot(&dn).atan2(uu.dot(&vv));
        if far {
            theta = 2.0 * std::f64::consts::PI - theta;
        }
        let (x, y) = (radius * theta, axial);
        let length = (x * x + y * y).sqrt();
        if single {
            return length;
        }
        let segments = ((length / 0.002) as i64).max(1);
        if segments < 2 || steps >= MAX_TANGENCY_STEPS {
            return length;
        }
        // The helix point at parameter u, from the current r1 (OpenSim's lambda reads r1
        // after it may have moved).
        let at = |r1: &V3, u: f64| {
            let (s, c) = (sense * u * theta).sin_cos();
            V3::new(c * r1.x - s * r1.y, s * r1.x + c * r1.y, r1.z) + dn * (u * axial)
        };
        let u = 1.0 / segments as f64;
        let w1 = at(r1, u);
        let moved1 = adjust_tangent(p1, &dn, r1, &w1);
        let w2 = at(r1, 1.0 - u);
        let moved2 = adjust_tangent(p2, &dn, r2, &w2);
        if !(moved1 || moved2) {
            return length;
        }
        steps += 1;
    }
}

/// OpenSim's `_adjust_tangent_point`: if the line pt1 -> r1 and the helix r1 -> w1 meet at more
/// than the threshold angle to the axis, move r1 along its generator (1.5 times the way to
/// where the line pt1 -> w1 crosses it). A generator parallel to pt1 -> w1 leaves r1 (OpenSim
/// would read uninitialised values).
fn adjust_tangent(pt1: &V3, dn: &V3, r1: &mut V3, w1: &V3) -> bool {
    let pr = unit0(&(*r1 - pt1));
    let rw = unit0(&(w1 - *r1));
    let alpha = pr.dot(dn).acos();
    let omega = rw.dot(dn).acos();
    if (alpha - omega).abs() > TANGENCY_THRESHOLD {
        let (p1a, _) = closest_on_line(pt1, r1, dn);
        let (w1a, _) = closest_on_line(w1, r1, dn);
        if let Some((_, _, on_generator, _)) = intersect_lines(pt1, w1, &p1a, &w1a) {
            *r1 += (on_generator - *r1) * 1.5;
            return true;
        }
    }
    false
}

// --- Sphere ----------------------------------------------------------------------------------

fn sphere(radius: f64, p1: &V3, p2: &V3, quadrant: Quadrant) -> (WrapAction, Option<OsimWrapped>) {
    let none = |a| (a, None);
    if p1.norm() < radius || p2.norm() < radius {
        return none(WrapAction::InsideRadius);
    }
    // Where the line p2 + l (p1 - p2) meets the sphere; both crossings within the segment.
    let ri = p1 - p2;
    let mp = -p2;
    let a = ri.dot(&ri);
    let b = -2.0 * mp.dot(&ri);
    let c = mp.dot(&mp) - radius * radius;
    let disc = b * b - 4.0 * a * c;
    if disc < 0.0 {
        return none(WrapAction::NoWrap);
    }
    let l1 = (-b + disc.sqrt()) / (2.0 * a);
    let l2 = (-b - disc.sqrt()) / (2.0 * a);
    let inside = |l: f64| 0.0 < l && l < 1.0;
    if !inside(l1) || !inside(l2) || l1 < l2 {
        return none(WrapAction::NoWrap);
    }
    let mut action = WrapAction::Wrapped;
    let p1p2 = unit0(&ri);
    let np2 = unit0(p2);
    let hp2 = p1p2.cross(&np2);
    if hp2.norm() < 1e-5 {
        // The segment passes through the centre: OpenSim reuses the previous call's contact
        // points, which a function of the posture cannot; no wrap.
        return none(WrapAction::NoWrap);
    }
    let n = unit0(&hp2);
    // The two tangent points from an end: rotate the direction to the centre by +-asin(R/d)
    // about the plane normal, at the tangent length d cos.
    let tangents = |p: &V3| {
        let y = unit0(&-p);
        let z = n.cross(&y);
        let d = p.norm();
        let angle = (radius / d).asin();
        let (s, c) = angle.sin_cos();
        (p + (y * c - z * s) * (d * c), p + (y * c + z * s) * (d * c))
    };
    let (r1a, r1b) = tangents(p1);
    let (r2a, r2b) = tangents(p2);
    let (r1am, r1bm, r2am, r2bm) = (unit0(&r1a), unit0(&r1b), unit0(&r2a), unit0(&r2b));
    let (j1, j2, j3, j4) = (
        r1am.dot(&r2am),
        r1am.dot(&r2bm),
        r1bm.dot(&r2am),
        r1bm.dot(&r2bm),
    );
    // The pair of closest contact points.
    let (mut r1, mut r2) = if j1 > j2 && j1 > j3 && j1 > j4 {
        (r1a, r2a)
    } else if j2 > j3 && j2 > j4 {
        (r1a, r2b)
    } else if j3 > j4 {
        (r1b, r2a)
    } else {
        (r1b, r2b)
    };
    let mut far_side = false;
    if let Some((ax, sign)) = quadrant.axis() {
        let on = |v: &V3| dsign(v[ax]) == sign;
        if on(p1) || on(p2) {
            let (mm, tt) = closest_on_line(&V3::zeros(), p1, &p1p2);
            // OpenSim's parameter here is a distance along the unit direction, compared with 1.
            let tt = -tt;
            if mm.norm_squared() < radius * radius && tt > 0.0 && tt < 1.0 {
                action = WrapAction::Mandatory;
            } else if dsign(p1[ax]) != dsign(p2[ax]) && !on(&mm) {
                action = WrapAction::Wrapped;
            } else {
                return none(WrapAction::NoWrap);
            }
        }
        if !on(p1) || !on(p2) {
            let mut axis = V3::zeros();
            axis[ax] = sign;
            // Each end's contact point towards the centre, or the other one of that end.
            let toward = unit0(&(-p1 - p2));
            let (mut r11, mut r22);
            (r1, r11) = if r1am.dot(&toward) > r1bm.dot(&toward) {
                (r1a, r1b)
            } else {
                (r1b, r1a)
            };
            (r2, r22) = if r2am.dot(&toward) > r2bm.dot(&toward) {
                (r2a, r2b)
            } else {
                (r2b, r2a)
            };
            if unit0(&((r1 - p1) + (r2 - p2))).dot(&axis) < 0.0 {
                std::mem::swap(&mut r1, &mut r11);
                std::mem::swap(&mut r2, &mut r22);
            }
            let sum_musc = (r1 - p1) + (r2 - p2);
            let sum_r = r1 + r2;
            far_side = sum_r.dot(&sum_musc) < 0.0;
        }
    }
    let mut angle = unit0(&r1).dot(&unit0(&r2)).clamp(-1.0, 1.0).acos();
    if far_side {
        // The long way round. (OpenSim 4.6 writes -(2 pi - angle) here, which makes the arc,
        // and often the whole path, negative: see the module docs.)
        angle = 2.0 * std::f64::consts::PI - angle;
    }
    (
        action,
        Some(OsimWrapped {
            r1,
            r2,
            length: radius * angle,
        }),
    )
}

// --- Ellipsoid -------------------------------------------------------------------------------

fn ellipsoid(
    dims: V3,
    point1: &V3,
    point2: &V3,
    quadrant: Quadrant,
    method: WrapMethod,
) -> (WrapAction, Option<OsimWrapped>) {
    let none = |a| (a, None);
    // OpenSim scales everything so that the radii are near 1.
    let factor = 3.0 / dims.sum();
    let p1 = point1 * factor;
    let p2 = point2 * factor;
    let a = dims * factor;
    let level = |p: &V3| -1.0 + p.component_div(&a).norm_squared();
    let (p1e, p2e) = (level(&p1), level(&p2));
    if p1e < -0.0001 || p2e < -0.0001 {
        return none(WrapAction::InsideRadius);
    }
    let p1p2 = p1 - p2;
    if (unit0(&p1).dot(&unit0(&p2)) - 1.0).abs() < 0.0001 {
        return none(WrapAction::NoWrap);
    }
    // The chord: where the segment enters and leaves the ellipsoid, both within it.
    let f1 = p1p2.component_div(&a);
    let f2 = p2.component_div(&a);
    let (aa, bb, cc) = (f1.dot(&f1), 2.0 * f1.dot(&f2), f2.dot(&f2) - 1.0);
    let disc = bb * bb - 4.0 * aa * cc;
    if disc < 0.0 {
        return none(WrapAction::NoWrap);
    }
    let l1 = (-bb + disc.sqrt()) / (2.0 * aa);
    let l2 = (-bb - disc.sqrt()) / (2.0 * aa);
    if !(0.0 < l1 && l1 < 1.0 && 0.0 < l2 && l2 < 1.0) {
        return none(WrapAction::NoWrap);
    }
    let e1 = p2 + p1p2 * l1;
    let e2 = p2 + p1p2 * l2;
    let r1r2 = e2 - e1;

    // --- The wrapping plane: a point sv on the chord and a surface point c1.
    let mut mu = unit0(&p1p2).abs();
    let mut t = V3::zeros();
    let mut t_sv = [V3::zeros(); 3];
    let mut t_c1 = [V3::zeros(); 3];
    for i in 0..3 {
        t[i] = -e1[i] / r1r2[i];
        t_sv[i] = e1 + r1r2 * t[i];
        t_c1[i] = closest_point(&a, &t_sv[i], Some(i));
    }
    let mut best = 0;
    for i in 1..3 {
        if mu[i] > mu[best] {
            best = i;
        }
    }
    // (OpenSim also keeps the chord point sv of the plane; it does not enter the result.)
    let mut c1 = V3::zeros();
    let mut fan_weight = f64::NEG_INFINITY;
    match method {
        WrapMethod::Hybrid | WrapMethod::Axial => {
            if method == WrapMethod::Hybrid && mu[best] > MU_BLEND_MIN {
                // Fade the axial ("Frans") result out where its sv nears the chord's ends.
                let tb = t[best];
                #[allow(clippy::manual_range_contains)] // as OpenSim tests it, NaN included
                let s = if tb < 0.0 || tb > 1.0 {
                    0.0
                } else if tb < SV_BOUNDARY_BLEND {
                    tb / SV_BOUNDARY_BLEND
                } else if tb > 1.0 - SV_BOUNDARY_BLEND {
                    (1.0 - tb) / SV_BOUNDARY_BLEND
                } else {
                    1.0
                };
                if s < 1.0 {
                    mu[best] = MU_BLEND_MIN + s * (mu[best] - MU_BLEND_MIN);
                }
            }
            if method == WrapMethod::Axial || mu[best] > MU_BLEND_MIN {
                c1 = t_c1[best];
            }
            if method == WrapMethod::Hybrid && mu[best] < MU_BLEND_MAX {
                // The fan: the mean direction from chord points to their closest surface
                // points.
                let mid = e1 + r1r2 * 0.5;
                let mut sum = V3::zeros();
                for i in 1..NUM_FAN_SAMPLES - 1 {
                    let u = i as f64 / NUM_FAN_SAMPLES as f64;
                    let s = e1 + r1r2 * u;
                    sum += unit0(&(closest_point(&a, &s, None) - s));
                }
                let fan = mid + unit0(&sum);
                if mu[best] <= MU_BLEND_MIN {
                    c1 = closest_point(&a, &fan, None);
                    fan_weight = 1.0;
                } else {
                    let tt = (mu[best] - MU_BLEND_MIN) / (MU_BLEND_MAX - MU_BLEND_MIN);
                    let fan_c1 = closest_point(&a, &fan, None);
                    let blend = c1 * tt + fan_c1 * (1.0 - tt);
                    c1 = closest_point(&a, &blend, None);
                    fan_weight = 1.0 - tt;
                }
            }
        }
        WrapMethod::Midpoint => {
            c1 = closest_point(&a, &(e1 + r1r2 * 0.5), None);
        }
    }
    // The tangent-point search starts from c1 (the axial method only when its sv is within
    // the chord), else from the chord's ends.
    let from_c1 = method != WrapMethod::Axial || (t[best] > 0.0 && t[best] < 1.0);
    let (mut r1, mut r2) = if from_c1 { (c1, c1) } else { (e1, e2) };
    if let Some((ax, sign)) = quadrant.axis() {
        if dsign(c1[ax]) != sign {
            // Flip c1 to the active half (and halfway back towards the plane by the fan's
            // weight). OpenSim's test for an unset weight never holds (it compares with
            // -infinity by a difference), so the axial result is flipped without it.
            let original = c1;
            c1[ax] = -c1[ax];
            r1 = c1;
            r2 = c1;
            let weight = fan_weight.min(1.0);
            if weight > 0.0 {
                let bisection = 0.5 * (original[ax] + c1[ax]);
                c1[ax] += weight * (bisection - c1[ax]);
                c1 = closest_point(&a, &c1, None);
            }
        }
    }
    let vs = unit0(&p1p2.cross(&(p1 - c1)));
    let vs4 = -vs.dot(&c1);
    tangent_point(p1e, &mut r1, &p1, &a, &vs, vs4);
    tangent_point(p2e, &mut r2, &p2, &a, &vs, vs4);

    let mut far = false;
    let length = loop {
        let arc = surface_arc(&r1, &r2, &a, &vs, vs4, far, factor);
        if quadrant.axis().is_some() && arc.points > 2 && !far {
            // A wrong-way wrap: the first or last surface step doubles back on the straight
            // part. Go round the far side instead.
            let back1 = unit0(&(p1 - r1)).dot(&unit0(&(arc.second - r1))) > 0.0;
            let back2 = unit0(&(p2 - r2)).dot(&unit0(&(arc.second_last - r2))) > 0.0;
            if back1 || back2 {
                far = true;
                continue;
            }
        }
        break arc.length;
    };
    (
        WrapAction::Mandatory,
        Some(OsimWrapped {
            r1: r1 / factor,
            r2: r2 / factor,
            length: length / factor,
        }),
    )
}

/// OpenSim's `calcTangentPoint`: moves r1 (in the plane `vs . x + vs4 = 0`) until the line
/// from p1 touches the ellipsoid there, by a damped Gauss-Newton iteration on four residuals.
fn tangent_point(p1e: f64, r1: &mut V3, p1: &V3, a: &V3, vs: &V3, vs4: f64) {
    if p1e.abs() < 0.0001 {
        *r1 = *p1;
        return;
    }
    let a2 = a.component_mul(a);
    let residuals = |r1: &V3, d1: f64| {
        let nr1 = (r1 * 2.0).component_div(&a2);
        Vector4::new(
            vs.dot(r1) + vs4,
            -1.0 + r1.component_div(a).norm_squared(),
            nr1.dot(r1) + d1,
            nr1.dot(p1) + d1,
        )
    };
    let mut d1 = -(*r1 * 2.0).component_div(&a2).dot(r1);
    let mut ee = residuals(r1, d1);
    let mut ssqo = ee.norm_squared();
    let mut ssq = ssqo;
    let mut alpha = 0.01;
    let mut nit = 0;
    while ssq > ELLIPSOID_TINY && nit < 50 {
        nit += 1;
        let mut dedth = Matrix4::zeros();
        for i in 0..3 {
            dedth[(i, 0)] = vs[i];
            dedth[(i, 1)] = 2.0 * r1[i] / a2[i];
            dedth[(i, 2)] = 2.0 * 2.0 * r1[i] / a2[i];
            dedth[(i, 3)] = 2.0 * p1[i] / a2[i];
        }
        dedth[(3, 2)] = 1.0;
        dedth[(3, 3)] = 1.0;
        let pcos = unit0(&(p1 - *r1)).dot(&unit0(p1));
        let dd = if pcos > 0.1 {
            1.0 - pcos.powi(100)
        } else {
            1.0
        };
        let v = -(dedth * ee);
        let mut dedth2 = dedth * dedth.transpose();
        let diag = dedth2.diagonal();
        let mut vt = Vector4::zeros();
        let mut inner = 0;
        while ssq >= ssqo && inner < 1000 {
            for i in 0..4 {
                dedth2[(i, i)] = diag[i] * (1.0 + alpha);
            }
            let Some(inv) = dedth2.try_inverse() else {
                return;
            };
            vt = inv * v * (dd / 16.0);
            *r1 += vt.xyz();
            d1 += vt[3];
            ee = residuals(r1, d1);
            ssqo = ssq;
            ssq = ee.norm_squared();
            alpha *= 4.0;
            inner += 1;
        }
        alpha /= 8.0;
        let mut fakt = 0.5;
        inner = 0;
        while ssq <= ssqo && inner < 1000 {
            fakt *= 2.0;
            *r1 += vt.xyz() * fakt;
            d1 += vt[3] * fakt;
            ee = residuals(r1, d1);
            ssqo = ssq;
            ssq = ee.norm_squared();
            inner += 1;
        }
        *r1 -= vt.xyz() * fakt;
        d1 -= vt[3] * fakt;
        ee = residuals(r1, d1);
        ssq = ee.norm_squared();
        ssqo = ssq;
    }
}

struct Arc {
    length: f64,
    points: usize,
    /// The second and second-to-last points of the polyline (r2 and r1 when it has two).
    second: V3,
    second_last: V3,
}

/// OpenSim's `CalcDistanceOnEllipsoid`: the path from r1 to r2 over the surface in the
/// wrapping plane, as chords of about 1 mm (scaled units; `factor` converts).
fn surface_arc(r1: &V3, r2: &V3, a: &V3, vs: &V3, vs4: f64, far: bool, factor: f64) -> Arc {
    const SEGMENT: f64 = 0.001;
    let straight = (r1 - r2).norm() / factor;
    if straight < SEGMENT {
        return Arc {
            length: straight * factor,
            points: 2,
            second: *r2,
            second_last: *r1,
        };
    }
    let segments = ((straight / SEGMENT) as usize).min(499);
    // The plane's point on the axis it is most normal to, and the arc's angle about it.
    let mut imax = 0;
    for i in 1..3 {
        if vs[i].abs() > vs[imax].abs() {
            imax = i;
        }
    }
    let mut u = V3::zeros();
    u[imax] = 1.0;
    let a0 = u * ((-vs4) / vs.dot(&u));
    let ar1 = unit0(&(r1 - a0));
    let ar2 = unit0(&(r2 - a0));
    // (Clamped: rounding can take the cosine of nearly equal directions past 1.)
    let phi0 = ar1.dot(&ar2).clamp(-1.0, 1.0).acos();
    let dphi = if far {
        -(2.0 * std::f64::consts::PI - phi0) / segments as f64
    } else {
        phi0 / segments as f64
    };
    let vsz = unit0(&ar1.cross(&ar2));
    let vsy = vsz.cross(&ar1);
    let f2 = a0.component_div(a);
    let mut previous = *r1;
    let mut length = 0.0;
    let mut second = *r2;
    let mut second_last = *r1;
    for i in 0..segments - 1 {
        let phi = (i + 1) as f64 * dphi;
        let r = ar1 * phi.cos() + vsy * phi.sin();
        let f1 = r.component_div(a);
        let (aa, bb, cc) = (f1.dot(&f1), 2.0 * f1.dot(&f2), f2.dot(&f2) - 1.0);
        // Where the ray from a0 misses the ellipsoid (a0 outside it, which a quadrant's flip
        // of c1 can cause) OpenSim takes the square root of a negative number and the path
        // length is NaN; here the ray's nearest approach (the discriminant held at 0), which
        // joins the grazing ray continuously.
        let mu3 = (-bb + (bb * bb - 4.0 * aa * cc).max(0.0).sqrt()) / (2.0 * aa);
        let s = a0 + r * mu3;
        if i == 0 {
            second = s;
        }
        second_last = s;
        length += (s - previous).norm();
        previous = s;
    }
    length += (r2 - previous).norm();
    Arc {
        length,
        points: segments + 1,
        second,
        second_last,
    }
}

/// OpenSim's `findClosestPoint` (Eberly, Graphics Gems IV): the point of the ellipsoid with
/// semi-axes `a` closest to `p`. Points on a coordinate plane (or `axis`, forced) reduce to the
/// 2D problem in that plane. If the Newton iteration does not converge in 64 steps, OpenSim
/// leaves its output unset; this returns the last iterate.
fn closest_point(a: &V3, p: &V3, axis: Option<usize>) -> V3 {
    let axis = axis.or_else(|| {
        let mut pick = None;
        let mut least = f64::INFINITY;
        for i in 0..3 {
            if p[i].abs() <= ROUNDOFF {
                let sum: f64 = (0..3).filter(|&j| j != i).map(|j| a[j]).sum();
                if least > sum {
                    pick = Some(i);
                    least = sum;
                }
            }
        }
        pick
    });
    match axis {
        Some(0) => {
            let (y, z) = closest_point_ellipse(a[1], a[2], p[1], p[2]);
            V3::new(p[0], y, z)
        }
        Some(1) => {
            let (z, x) = closest_point_ellipse(a[2], a[0], p[2], p[0]);
            V3::new(x, p[1], z)
        }
        Some(_) => {
            let (x, y) = closest_point_ellipse(a[0], a[1], p[0], p[1]);
            V3::new(x, y, p[2])
        }
        None => {
            let a2 = a.component_mul(a);
            let a2u2 = a2.component_mul(&p.component_mul(p));
            let mut t = if p.component_div(a).norm_squared() < 1.0 {
                0.0
            } else {
                a.max() * p.norm()
            };
            let mut out = V3::zeros();
            for _ in 0..64 {
                let (pp, q, r) = (t + a2[0], t + a2[1], t + a2[2]);
                let (p2, q2, r2) = (pp * pp, q * q, r * r);
                out = V3::new(a2[0] * p[0] / pp, a2[1] * p[1] / q, a2[2] * p[2] / r);
                let f = p2 * q2 * r2 - a2u2[0] * q2 * r2 - a2u2[1] * p2 * r2 - a2u2[2] * p2 * q2;
                if f.abs() < 1e-9 {
                    return out;
                }
                let (pq, pr, qr) = (pp * q, pp * r, q * r);
                let pqr = pp * q * r;
                let fp = 2.0
                    * (pqr * (qr + pr + pq)
                        - a2u2[0] * qr * (q + r)
                        - a2u2[1] * pr * (pp + r)
                        - a2u2[2] * pq * (pp + q));
                t -= f / fp;
            }
            out
        }
    }
}

/// OpenSim's `closestPointToEllipse`: the point of the ellipse (x/a)^2 + (y/b)^2 = 1 closest
/// to (u, v).
fn closest_point_ellipse(a: f64, b: f64, u: f64, v: f64) -> (f64, f64) {
    let (a2, b2) = (a * a, b * b);
    let (a2u2, b2v2) = (a2 * u * u, b2 * v * v);
    let near_x = u.abs() <= ROUNDOFF;
    let near_y = v.abs() <= ROUNDOFF;
    if near_x && near_y {
        return if a < b {
            (if u < 0.0 { -a } else { a }, v)
        } else {
            (u, if v < 0.0 { -b } else { b })
        };
    }
    if near_x {
        if a >= b || v.abs() >= b - a2 / b {
            return (u, if v >= 0.0 { b } else { -b });
        }
        let y = b2 * v / (b2 - a2);
        let ydb = y / b;
        return (a * (1.0 - ydb * ydb).abs().sqrt(), y);
    }
    if near_y {
        if b >= a || u.abs() >= a - b2 / a {
            return (if u >= 0.0 { a } else { -a }, v);
        }
        let x = a2 * u / (a2 - b2);
        let xda = x / a;
        return (x, b * (1.0 - xda * xda).abs().sqrt());
    }
    let mut t = if (u / a) * (u / a) + (v / b) * (v / b) < 1.0 {
        0.0
    } else {
        a.max(b) * (u * u + v * v).sqrt()
    };
    let (mut p, mut q) = (t + a2, t + b2);
    for _ in 0..64 {
        p = t + a2;
        q = t + b2;
        let f = p * p * q * q - a2u2 * q * q - b2v2 * p * p;
        if f.abs() < 1e-9 {
            break;
        }
        let fp = 2.0 * (p * q * (p + q) - a2u2 * q - b2v2 * p);
        t -= f / fp;
    }
    (a2 * u / p, b2 * v / q)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Rotation3, Unit};
    use std::f64::consts::PI;

    /// The shortest path from p1 to p2 (in the plane z = 0) round the circle of radius r at
    /// the origin on the side of +y (`over`) or -y: tangent lengths plus the arc.
    fn circle_path(p1: &V3, p2: &V3, r: f64, over: bool) -> f64 {
        let tangent = |p: &V3| (p.norm_squared() - r * r).sqrt();
        let phi = |p: &V3| (r / p.norm()).acos();
        let angle = |p: &V3| p.y.atan2(p.x).rem_euclid(2.0 * PI);
        // p1 on the left (angle near pi), p2 on the right (near 0 or 2 pi).
        let (a1, a2) = (angle(p1), angle(p2));
        let a2 = if a2 > PI { a2 - 2.0 * PI } else { a2 };
        let arc = if over {
            (a1 - phi(p1)) - (a2 + phi(p2))
        } else {
            (a2 + 2.0 * PI - phi(p2)) - (a1 + phi(p1))
        };
        tangent(p1) + tangent(p2) + r * arc
    }

    fn total(p1: &V3, p2: &V3, w: &OsimWrapped) -> f64 {
        (w.r1 - p1).norm() + w.length + (p2 - w.r2).norm()
    }

    #[test]
    fn an_unconstrained_sphere_wraps_the_short_way_round_as_the_closed_form_says() {
        let r = 0.02;
        let (p1, p2) = (V3::new(-0.05, 0.004, 0.0), V3::new(0.04, 0.009, 0.0));
        // Turned into a general orientation: the sphere does not care.
        let rot = Rotation3::from_axis_angle(&Unit::new_normalize(V3::new(0.3, -1.0, 0.7)), 1.1);
        let (q1, q2) = (rot * p1, rot * p2);
        let (action, w) = wrap_line(
            &Shape::Sphere { radius: r },
            &q1,
            &q2,
            Quadrant::All,
            WrapMethod::Hybrid,
            true,
        );
        assert_eq!(action, WrapAction::Wrapped);
        let w = w.unwrap();
        assert!((total(&q1, &q2, &w) - circle_path(&p1, &p2, r, true)).abs() < 1e-14);
        assert!((w.r1.norm() - r).abs() < 1e-15 && (w.r2.norm() - r).abs() < 1e-15);
        // A segment that misses the sphere, or starts inside it, does not wrap.
        let miss = wrap_line(
            &Shape::Sphere { radius: r },
            &V3::new(-0.05, 0.03, 0.0),
            &V3::new(0.05, 0.03, 0.0),
            Quadrant::All,
            WrapMethod::Hybrid,
            true,
        );
        assert_eq!(miss, (WrapAction::NoWrap, None));
        let inside = wrap_line(
            &Shape::Sphere { radius: r },
            &V3::new(0.01, 0.0, 0.0),
            &p2,
            Quadrant::All,
            WrapMethod::Hybrid,
            true,
        );
        assert_eq!(inside, (WrapAction::InsideRadius, None));
    }

    #[test]
    fn a_quadrant_sends_the_path_round_its_own_half() {
        // The segment passes below the centre; +y keeps the path on top (the long way).
        let r = 0.02;
        let (p1, p2) = (V3::new(-0.05, -0.005, 0.0), V3::new(0.05, -0.003, 0.0));
        for shape in [
            Shape::Sphere { radius: r },
            Shape::Cylinder {
                radius: r,
                half_length: 0.05,
            },
        ] {
            let (free, wf) = wrap_line(&shape, &p1, &p2, Quadrant::All, WrapMethod::Hybrid, true);
            let (_, wu) = wrap_line(&shape, &p1, &p2, Quadrant::PlusY, WrapMethod::Hybrid, true);
            let (wf, wu) = (wf.unwrap(), wu.unwrap());
            assert_ne!(free, WrapAction::NoWrap);
            assert!(wf.r1.y < 0.0 && wf.r2.y < 0.0, "{shape:?}: {wf:?}");
            assert!(wu.r1.y > 0.0 && wu.r2.y > 0.0, "{shape:?}: {wu:?}");
            assert!(
                (total(&p1, &p2, &wf) - circle_path(&p1, &p2, r, false)).abs() < 1e-12,
                "{shape:?}"
            );
            assert!(
                (total(&p1, &p2, &wu) - circle_path(&p1, &p2, r, true)).abs() < 1e-12,
                "{shape:?}"
            );
        }
    }

    #[test]
    fn a_far_side_sphere_arc_is_the_long_way_round_and_positive() {
        // Both ends below the +y half, the segment crossing the sphere: the path must go round
        // the top, more than half the great circle (OpenSim 4.6 makes this arc negative).
        let r = 0.02;
        let p1 = V3::new(
            0.02411463675077116,
            -0.03246111267058196,
            -0.017132710017880214,
        );
        let p2 = V3::new(
            -0.015923989791606887,
            -0.002898892384494713,
            -0.014410543465756742,
        );
        let (action, w) = wrap_line(
            &Shape::Sphere { radius: r },
            &p1,
            &p2,
            Quadrant::PlusY,
            WrapMethod::Hybrid,
            true,
        );
        assert_eq!(action, WrapAction::Wrapped);
        let w = w.unwrap();
        assert!(w.length > PI * r && w.length < 2.0 * PI * r, "{}", w.length);
        // Tangent at both contact points, and the arc is the rest of their great circle.
        assert!((w.r1 - p1).dot(&w.r1).abs() < 1e-15 && (w.r2 - p2).dot(&w.r2).abs() < 1e-15);
        let short = (w.r1.dot(&w.r2) / (r * r)).acos() * r;
        assert!((w.length + short - 2.0 * PI * r).abs() < 1e-15);
    }

    #[test]
    fn a_finite_cylinder_does_not_wrap_beyond_its_ends() {
        let shape = Shape::Cylinder {
            radius: 0.01,
            half_length: 0.02,
        };
        let at = |z: f64| {
            wrap_line(
                &shape,
                &V3::new(-0.04, 0.002, z),
                &V3::new(0.04, 0.003, z),
                Quadrant::All,
                WrapMethod::Hybrid,
                true,
            )
            .0
        };
        assert_eq!(at(0.0), WrapAction::Mandatory);
        assert_eq!(at(0.019), WrapAction::Mandatory);
        assert_eq!(at(0.03), WrapAction::NoWrap);
        assert_eq!(at(-0.03), WrapAction::NoWrap);
    }

    #[test]
    fn an_ellipsoid_with_equal_radii_wraps_as_the_sphere() {
        // The wrapping plane of a sphere contains its centre (by either method), so the path is
        // the great circle; OpenSim sums it over chords of about 1 mm, which shortens an arc of
        // angle t by about t^3 / (24 n^2) r: below 1e-5 m here.
        let r = 0.02;
        let rot = Rotation3::from_axis_angle(&Unit::new_normalize(V3::new(-0.2, 0.5, 1.0)), 0.7);
        let (p1, p2) = (V3::new(-0.06, 0.006, 0.0), V3::new(0.05, 0.002, 0.0));
        let (q1, q2) = (rot * p1, rot * p2);
        let exact = circle_path(&p1, &p2, r, true);
        for method in [WrapMethod::Hybrid, WrapMethod::Midpoint, WrapMethod::Axial] {
            let (action, w) = wrap_line(
                &Shape::Ellipsoid { radii: [r; 3] },
                &q1,
                &q2,
                Quadrant::All,
                method,
                true,
            );
            assert_eq!(action, WrapAction::Mandatory);
            let w = w.unwrap();
            let err = total(&q1, &q2, &w) - exact;
            assert!(err.abs() < 1e-5, "{method:?}: {err:e}");
            assert!(
                err <= 1e-12,
                "{method:?}: chords are never longer than the arc ({err:e})"
            );
            for c in [w.r1, w.r2] {
                assert!(
                    (c.norm() - r).abs() < 1e-6,
                    "{method:?}: contact point off the surface"
                );
            }
        }
    }

    #[test]
    fn a_path_over_two_objects_keeps_its_contact_points_on_their_surfaces() {
        // Two spheres in a row under a straight path: each wraps it, the second seeing the
        // first's contact points.
        let root = manus_anatomy::default_model().body_ids().next().unwrap();
        let sphere = |x: f64| WrapObject {
            shape: Shape::Sphere { radius: 0.01 },
            centre: V3::new(x, 0.0, 0.0),
            rot: Matrix3::identity(),
            body: root,
            quadrant: Quadrant::All,
            method: WrapMethod::Hybrid,
            range: [0, 1],
        };
        let site = |x: f64, index| PathPoint {
            x: V3::new(x, 0.004, 0.0),
            body: root,
            index,
            wrap: None,
        };
        let mut s = WrapScratch::with_capacity(2, 2);
        s.objects.extend([sphere(-0.02), sphere(0.02)]);
        s.path.extend([site(-0.06, 0), site(0.06, 1)]);
        let length = apply_wraps(&mut s);
        assert_eq!(s.path.len(), 6);
        for p in &s.path[1..5] {
            let c = s.objects[p.wrap.unwrap()].centre;
            assert!(((p.x - c).norm() - 0.01).abs() < 1e-15);
        }
        assert!((length - path_length(&s.path, &s.length)).abs() < 1e-15);
        assert!(length > 0.12 && length < 0.13);
    }

    #[test]
    fn random_segments_give_finite_wraps_on_every_shape_quadrant_and_method() {
        // 60,000 seeded segments, ends anywhere within 3 radii (inside, touching, crossing,
        // missing): a wrap, when there is one, has finite contact points and length.
        let mut seed = 0x0b5e_u64;
        let mut next = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        let shapes = [
            Shape::Sphere { radius: 0.02 },
            Shape::Cylinder {
                radius: 0.02,
                half_length: 0.03,
            },
            Shape::Ellipsoid {
                radii: [0.03, 0.015, 0.02],
            },
        ];
        let quadrants = [
            Quadrant::All,
            Quadrant::PlusX,
            Quadrant::MinusY,
            Quadrant::PlusZ,
        ];
        let methods = [WrapMethod::Hybrid, WrapMethod::Midpoint, WrapMethod::Axial];
        let mut wrapped = 0;
        for k in 0..60_000 {
            let p1 = V3::new(next(), next(), next()) * 0.06;
            let p2 = V3::new(next(), next(), next()) * 0.06;
            let shape = &shapes[k % 3];
            let (action, w) = wrap_line(
                shape,
                &p1,
                &p2,
                quadrants[k / 3 % 4],
                methods[k / 12 % 3],
                k % 2 == 0,
            );
            assert_eq!(
                w.is_some(),
                matches!(action, WrapAction::Wrapped | WrapAction::Mandatory)
            );
            if let Some(w) = w {
                wrapped += 1;
                assert!(
                    w.r1.iter().chain(w.r2.iter()).all(|x| x.is_finite())
                        && w.length.is_finite()
                        && w.length >= 0.0,
                    "{shape:?} {p1:?} {p2:?}: {w:?}"
                );
            }
        }
        assert!(wrapped > 10_000, "{wrapped}");
    }
}
