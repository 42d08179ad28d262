//! Wrapping of a straight tendon segment over a sphere or an (infinite) cylinder, with MuJoCo's
//! spatial-tendon semantics (MuJoCo modelling guide, "Tendon" and "spatial"; the geometry is
//! reimplemented here from that description and checked against MuJoCo's numbers):
//!
//! - The problem is solved in a plane: for a sphere, the plane through its centre and the two
//!   end points; for a cylinder, the cross-section (the axial coordinate is added afterwards,
//!   spread in proportion to the unrolled length, which makes the wrapped part a helix).
//! - A wrap applies only when the straight segment would pass through the circle, unless a side
//!   site says otherwise. A side site outside the surface picks the side the path goes round:
//!   the back (the longer way) when the side site is behind the circle as seen from both end
//!   points, even if the straight segment misses it, else the shorter way (see
//!   [`circle_wrap`]'s docs for how this was matched to MuJoCo 4.0.1). A side site inside the
//!   surface (in 3D) selects the "inside" wrap, where the path touches the circle at a single
//!   point.
//! - The wrapped path is the shortest one over the surface on the chosen side (a great-circle
//!   arc on a sphere, a helix on a cylinder), so its length is stationary in the contact points:
//!   moment arms can treat the contact points as fixed on the surface's body (see `path.rs`).

use nalgebra::{Matrix3, Vector2, Vector3};

/// Below this a length is treated as zero (MuJoCo's mjMINVAL).
const TINY: f64 = 1e-15;

/// A wrapped segment: contact points in world coordinates and the length on the surface.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Wrapped {
    pub first: Vector3<f64>,
    pub second: Vector3<f64>,
    /// Length of the path on the surface between `first` and `second` [m].
    pub surface_length: f64,
}

/// The surface kinds MuJoCo can wrap over.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum WrapShape {
    Sphere,
    Cylinder,
}

/// Wraps the segment `x0 -> x1` over a surface centred at `centre` with orientation `rot`
/// (columns are the surface's axes in world coordinates; a cylinder's axis is the third).
/// Returns `None` when the straight segment is the path.
pub fn wrap_segment(
    x0: &Vector3<f64>,
    x1: &Vector3<f64>,
    centre: &Vector3<f64>,
    rot: &Matrix3<f64>,
    radius: f64,
    shape: WrapShape,
    side: Option<&Vector3<f64>>,
) -> Option<Wrapped> {
    let p0 = rot.tr_mul(&(x0 - centre));
    let p1 = rot.tr_mul(&(x1 - centre));
    if p0.norm() < TINY || p1.norm() < TINY {
        return None;
    }

    // A 2D frame (e1, e2) of the plane the problem is solved in, in local coordinates.
    let (e1, e2) = match shape {
        WrapShape::Sphere => {
            let e1 = p0.normalize();
            let n = p0.cross(&p1);
            let n = if n.norm() < TINY {
                // Collinear with the centre: any plane through the line will do; take one
                // spanned by e1 and a vector off its largest component.
                let big = e1.iamax();
                let mut other = Vector3::new(1.0, 1.0, 1.0);
                other[big] = 0.0;
                e1.cross(&other).normalize()
            } else {
                n.normalize()
            };
            (e1, n.cross(&e1).normalize())
        }
        WrapShape::Cylinder => (Vector3::x(), Vector3::y()),
    };
    let to_2d = |p: &Vector3<f64>| Vector2::new(p.dot(&e1), p.dot(&e2));
    let d0 = to_2d(&p0);
    let d1 = to_2d(&p1);

    // A side site inside the surface (in 3D) asks for the inside wrap; otherwise its
    // projection onto the plane, pushed out to the circle, picks the side.
    let side_local = side.map(|s| rot.tr_mul(&(s - centre)));
    let (t0, t1, mut arc) = match side_local {
        Some(s) if s.norm() < radius => inside_wrap(&d0, &d1, radius)?,
        Some(s) => {
            let sd = to_2d(&s);
            let n = sd.norm();
            // A side site on the plane's normal through the centre gives no direction: take
            // the first axis, as MuJoCo's normalisation does.
            let sd = if n < TINY {
                Vector2::new(radius, 0.0)
            } else {
                sd * (radius / n)
            };
            circle_wrap(&d0, &d1, Some(&sd), radius)?
        }
        None => circle_wrap(&d0, &d1, None, radius)?,
    };

    let mut r0 = e1 * t0.x + e2 * t0.y;
    let mut r1 = e1 * t1.x + e2 * t1.y;
    if shape == WrapShape::Cylinder {
        // Unroll: the axial coordinate grows linearly with the in-plane path length.
        let l0 = (p0.xy() - r0.xy()).norm();
        let l1 = (p1.xy() - r1.xy()).norm();
        let total = l0 + arc + l1;
        let dz = p1.z - p0.z;
        r0.z = p0.z + dz * l0 / total;
        r1.z = p0.z + dz * (l0 + arc) / total;
        arc = arc.hypot(r1.z - r0.z);
    }
    Some(Wrapped {
        first: centre + rot * r0,
        second: centre + rot * r1,
        surface_length: arc,
    })
}

/// Whether the 2D segments a0-a1 and b0-b1 intersect (parallel segments never do).
fn segments_intersect(
    a0: &Vector2<f64>,
    a1: &Vector2<f64>,
    b0: &Vector2<f64>,
    b1: &Vector2<f64>,
) -> bool {
    let da = a1 - a0;
    let db = b1 - b0;
    let det = db.y * da.x - db.x * da.y;
    if det.abs() < TINY {
        return false;
    }
    let s = (db.x * (a0.y - b0.y) - db.y * (a0.x - b0.x)) / det;
    let t = (da.x * (a0.y - b0.y) - da.y * (a0.x - b0.x)) / det;
    (0.0..=1.0).contains(&s) && (0.0..=1.0).contains(&t)
}

/// Wrap of a 2D segment d0 -> d1 round a circle of `radius` at the origin. Without a side site
/// it wraps only when the segment crosses the circle, on the side of the closer contact points.
/// With a side site `side` (any point of the plane outside the circle): if it lies in the cone
/// opposite both end points (behind the circle as seen from them), the path goes round the back
/// (the longer way), whether or not the straight segment crosses the circle; otherwise it wraps
/// only when the segment crosses, the shorter way. Returns the two tangent points and the arc
/// length between them.
///
/// This side-site rule is MuJoCo 4.0.1's observed behaviour: it reproduces every one of 3131
/// wrap evaluations of MyoArm's tendons (31 postures, including where the earlier published
/// rule, a dot product of the side point with the contact points' midpoint, disagrees), and
/// was found by probing MuJoCo with single-wrap models.
fn circle_wrap(
    d0: &Vector2<f64>,
    d1: &Vector2<f64>,
    side: Option<&Vector2<f64>>,
    radius: f64,
) -> Option<(Vector2<f64>, Vector2<f64>, f64)> {
    let r2 = radius * radius;
    let q0 = d0.norm_squared();
    let q1 = d1.norm_squared();
    // An end point inside the circle, or a degenerate circle: no wrap.
    if q0 < r2 || q1 < r2 || radius < TINY {
        return None;
    }
    let dif = d1 - d0;
    let dd = dif.norm_squared();
    if dd < TINY {
        return None;
    }
    // Point of the segment nearest to the centre: the straight segment crosses the circle?
    let a = (-dif.dot(d0) / dd).clamp(0.0, 1.0);
    let crosses = (d0 + dif * a).norm_squared() <= r2;
    // A side site "behind" the circle (in the cone opposite both end points) sends the path
    // round the back, even when the straight segment misses the circle.
    let behind = side.is_some_and(|s| in_cone(s, &-d0, &-d1));
    if !crosses && !behind {
        return None;
    }

    // The two candidate pairs of tangent points, one going round each side of the centre.
    let h0 = (q0 - r2).sqrt();
    let h1 = (q1 - r2).sqrt();
    let candidate = |choice: usize| {
        let sign = if choice == 0 { 1.0 } else { -1.0 };
        let t0 = Vector2::new(
            d0.x * r2 + sign * radius * d0.y * h0,
            d0.y * r2 - sign * radius * d0.x * h0,
        ) / q0;
        let t1 = Vector2::new(
            d1.x * r2 - sign * radius * d1.y * h1,
            d1.y * r2 + sign * radius * d1.x * h1,
        ) / q1;
        let crossed = segments_intersect(d0, &t0, d1, &t1);
        (t0, t1, crossed)
    };
    // The two straight parts crossing each other is not a path round the circle.
    const CROSSED: f64 = -1e4;
    let (plus, minus) = (candidate(0), candidate(1));
    // Ties go to the second candidate. Without a side site the pair of closer contact points
    // wins (no arc needed to choose); with one, round the back if it is behind, else the short
    // way (the whole length of each).
    let ((t0, t1, crossed), arc) = match side {
        None => {
            let goodness = |(t0, t1, crossed): (Vector2<f64>, Vector2<f64>, bool)| {
                if crossed {
                    CROSSED
                } else {
                    -(t0 - t1).norm_squared()
                }
            };
            let (choice, c) = if goodness(plus) > goodness(minus) {
                (0, plus)
            } else {
                (1, minus)
            };
            (c, arc_length(&c.0, &c.1, choice, radius))
        }
        Some(_) => {
            let arcs = [
                arc_length(&plus.0, &plus.1, 0, radius),
                arc_length(&minus.0, &minus.1, 1, radius),
            ];
            let goodness = |(t0, t1, crossed): (Vector2<f64>, Vector2<f64>, bool), arc: f64| {
                if crossed {
                    return CROSSED;
                }
                let total = (d0 - t0).norm() + arc + (d1 - t1).norm();
                if behind {
                    total
                } else {
                    -total
                }
            };
            if goodness(plus, arcs[0]) > goodness(minus, arcs[1]) {
                (plus, arcs[0])
            } else {
                (minus, arcs[1])
            }
        }
    };
    if crossed {
        return None;
    }
    Some((t0, t1, arc))
}

/// Whether `s` lies in the convex cone spanned by `a` and `b` (2D); false when `a` and `b` are
/// parallel.
fn in_cone(s: &Vector2<f64>, a: &Vector2<f64>, b: &Vector2<f64>) -> bool {
    let det = a.x * b.y - a.y * b.x;
    if det.abs() < TINY * TINY {
        return false;
    }
    let x = (s.x * b.y - s.y * b.x) / det;
    let y = (a.x * s.y - a.y * s.x) / det;
    x >= 0.0 && y >= 0.0
}

/// Length of the arc from t0 to t1 on a circle of `radius` at the origin, going round in the
/// direction candidate `choice` (0 or 1) of [`circle_wrap`] implies.
fn arc_length(t0: &Vector2<f64>, t1: &Vector2<f64>, choice: usize, radius: f64) -> f64 {
    let cos = (t0.normalize().dot(&t1.normalize())).clamp(-1.0, 1.0);
    let mut angle = cos.acos();
    let cross = t0.y * t1.x - t0.x * t1.y;
    if (cross > 0.0 && choice == 1) || (cross < 0.0 && choice == 0) {
        angle = 2.0 * std::f64::consts::PI - angle;
    }
    radius * angle
}

/// "Inside" wrap: the side site is inside the surface, so the path from d0 to d1 bends round
/// the inside of the end points and touches the circle at the single point that makes it
/// shortest (where the angles of incidence are equal). No wrap when the straight segment
/// crosses the circle or an end point is inside it.
///
/// The touching point minimises |p - d0| + |p - d1| over the circle. Along the arc between the
/// directions of d0 and d1 the derivative of that length goes from negative to positive, so the
/// root is bracketed: Newton steps (analytic second derivative) from the bisector direction
/// converge in a few iterations, and a step that would leave the bracket is replaced by
/// bisection, so the iteration cannot fail. (MuJoCo's older Newton iteration on an equation in
/// asin() fell back to the bisector direction when it could not start; MuJoCo 4.0.1 returns the
/// true shortest point, as this does.)
fn inside_wrap(
    d0: &Vector2<f64>,
    d1: &Vector2<f64>,
    radius: f64,
) -> Option<(Vector2<f64>, Vector2<f64>, f64)> {
    const MAX_ITER: usize = 50;
    let len0 = d0.norm();
    let len1 = d1.norm();
    if len0 <= radius || len1 <= radius || radius < TINY {
        return None;
    }
    let dif = d1 - d0;
    let dd = dif.norm_squared();
    if dd > TINY {
        let a = -dif.dot(d0) / dd;
        if a > 0.0 && a < 1.0 && (d0 + dif * a).norm() <= radius {
            // The straight segment crosses the circle: no wrap.
            return None;
        }
    }
    let start = d0.y.atan2(d0.x);
    // Signed angle from d0 to d1, in (-pi, pi].
    let sweep = (d0.x * d1.y - d0.y * d1.x).atan2(d0.dot(d1));
    let point = |t: f64| {
        let (s, c) = (start + t * sweep).sin_cos();
        Vector2::new(c, s) * radius
    };
    let touch = |t: f64| {
        let p = point(t);
        Some((p, p, 0.0))
    };
    if sweep.abs() < 1e-12 {
        return touch(0.0);
    }
    // First and second derivatives of the length with respect to t.
    let derivatives = |t: f64| {
        let p = point(t);
        let dp = Vector2::new(-p.y, p.x) * sweep;
        let ddp = -p * (sweep * sweep);
        let (mut first, mut second) = (0.0, 0.0);
        for d in [d0, d1] {
            let e = p - d;
            let dist = e.norm().max(TINY);
            let u = e / dist;
            let along = dp.dot(&u);
            first += along;
            second += ddp.dot(&u) + (dp.norm_squared() - along * along) / dist;
        }
        (first, second)
    };
    let (mut lo, mut hi) = (0.0, 1.0);
    if derivatives(lo).0 >= 0.0 {
        return touch(lo);
    }
    if derivatives(hi).0 <= 0.0 {
        return touch(hi);
    }
    // The bisector of d0 and d1 as seen from the centre.
    let mut t = len0 / (len0 + len1);
    for _ in 0..MAX_ITER {
        let (f, df) = derivatives(t);
        if f == 0.0 {
            return touch(t);
        }
        if f < 0.0 {
            lo = t;
        } else {
            hi = t;
        }
        let newton = t - f / df;
        if df > 0.0 && newton >= lo && newton <= hi {
            // 1e-12 of the arc is far below what lengths and moment arms can resolve: the
            // length is stationary here, so its error is quadratic in the step.
            if (newton - t).abs() < 1e-12 {
                return touch(newton);
            }
            t = newton;
        } else {
            t = 0.5 * (lo + hi);
            if hi - lo < 1e-12 {
                return touch(t);
            }
        }
    }
    touch(t)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sphere(
        x0: Vector3<f64>,
        x1: Vector3<f64>,
        r: f64,
        side: Option<Vector3<f64>>,
    ) -> Option<Wrapped> {
        wrap_segment(
            &x0,
            &x1,
            &Vector3::zeros(),
            &Matrix3::identity(),
            r,
            WrapShape::Sphere,
            side.as_ref(),
        )
    }

    #[test]
    fn a_segment_that_misses_the_sphere_does_not_wrap() {
        assert!(sphere(
            Vector3::new(-1.0, 2.0, 0.0),
            Vector3::new(1.0, 2.0, 0.0),
            1.0,
            None
        )
        .is_none());
    }

    /// Symmetric wrap over a unit circle from (-d, 0) ... : the closed form of a belt over a
    /// pulley. From a point at distance D from the centre, the tangent length is sqrt(D^2 - r^2)
    /// and the tangent point is at angle acos(r / D) from the point's direction.
    #[test]
    fn symmetric_wrap_matches_the_closed_form() {
        let (r, d) = (1.0, 2.0);
        // Points at (-d, -0.1) and (d, -0.1): the straight segment passes under the centre
        // at 0.1 < r, so it wraps; without a side site the shorter way is below.
        let w = sphere(
            Vector3::new(-d, -0.1, 0.0),
            Vector3::new(d, -0.1, 0.0),
            r,
            None,
        )
        .unwrap();
        let p0 = Vector3::new(-d, -0.1, 0.0);
        let p1 = Vector3::new(d, -0.1, 0.0);
        let dd: f64 = p0.norm();
        let tangent = (dd * dd - r * r).sqrt();
        assert!(((w.first - p0).norm() - tangent).abs() < 1e-12);
        assert!(((w.second - p1).norm() - tangent).abs() < 1e-12);
        assert!((w.first.norm() - r).abs() < 1e-12 && (w.second.norm() - r).abs() < 1e-12);
        // The tangent point seen from p1 lies acos(r/D) further round than p1's own direction,
        // which is beta below the x axis; by the mirror symmetry in x the arc along the bottom
        // is pi - 2 (acos(r/D) + beta).
        let beta = (0.1f64 / d).atan();
        let phi = (r / dd).acos();
        let arc = std::f64::consts::PI - 2.0 * (phi + beta);
        assert!(
            (w.surface_length - r * arc).abs() < 1e-12,
            "{} vs {}",
            w.surface_length,
            r * arc
        );
        assert!(w.first.y < 0.0, "wraps below, the shorter side");
    }

    #[test]
    fn a_side_site_forces_the_other_side() {
        let p0 = Vector3::new(-2.0, -0.1, 0.0);
        let p1 = Vector3::new(2.0, -0.1, 0.0);
        let w = sphere(p0, p1, 1.0, Some(Vector3::new(0.0, 3.0, 0.0))).unwrap();
        assert!(w.first.y > 0.0 && w.second.y > 0.0);
        // Even a segment that misses the circle wraps when the side site is on the far side.
        let w = sphere(
            Vector3::new(-2.0, -1.5, 0.0),
            Vector3::new(2.0, -1.5, 0.0),
            1.0,
            Some(Vector3::new(0.0, 3.0, 0.0)),
        );
        assert!(w.is_some());
    }

    #[test]
    fn cylinder_wrap_is_a_helix_whose_unrolled_length_is_straight() {
        let rot = Matrix3::identity();
        let p0 = Vector3::new(-2.0, -0.1, -0.5);
        let p1 = Vector3::new(2.0, -0.1, 0.7);
        let w = wrap_segment(
            &p0,
            &p1,
            &Vector3::zeros(),
            &rot,
            1.0,
            WrapShape::Cylinder,
            None,
        )
        .unwrap();
        let planar = sphere(
            Vector3::new(-2.0, -0.1, 0.0),
            Vector3::new(2.0, -0.1, 0.0),
            1.0,
            None,
        )
        .unwrap();
        // Unrolled, the path is a straight line of horizontal length l0 + arc + l1 and rise dz.
        let l0 = (p0.xy() - w.first.xy()).norm();
        let l1 = (p1.xy() - w.second.xy()).norm();
        let horizontal = l0 + planar.surface_length + l1;
        let total = (w.first - p0).norm() + w.surface_length + (p1 - w.second).norm();
        assert!((total - horizontal.hypot(1.2)).abs() < 1e-12);
    }

    #[test]
    fn inside_side_site_touches_the_circle_once_with_equal_angles() {
        // Both points outside, the segment misses the circle; side site inside.
        let p0 = Vector3::new(-1.5, 1.5, 0.0);
        let p1 = Vector3::new(1.2, 1.8, 0.0);
        let w = wrap_segment(
            &p0,
            &p1,
            &Vector3::zeros(),
            &Matrix3::identity(),
            1.0,
            WrapShape::Cylinder,
            Some(&Vector3::new(0.0, 0.2, 0.0)),
        )
        .unwrap();
        assert_eq!(w.first, w.second);
        assert!((w.first.norm() - 1.0).abs() < 1e-12);
        // Reflection law at the contact point: equal angles with the normal.
        let n = w.first.normalize();
        let a0 = (p0 - w.first).normalize().dot(&n);
        let a1 = (p1 - w.first).normalize().dot(&n);
        assert!((a0 - a1).abs() < 1e-5, "{a0} vs {a1}");
    }

    #[test]
    fn degenerate_inputs_give_finite_results_or_no_wrap() {
        let r = 1.0;
        // A segment through the centre.
        let w = sphere(
            Vector3::new(-2.0, 0.0, 0.0),
            Vector3::new(2.0, 0.0, 0.0),
            r,
            None,
        )
        .unwrap();
        assert!(w.surface_length.is_finite() && w.first.iter().all(|v| v.is_finite()));
        // Either way round is as short: the arc is pi - 2 acos(r / 2).
        let arc = std::f64::consts::PI - 2.0 * (0.5f64).acos();
        assert!((w.surface_length - arc).abs() < 1e-12);
        // An end point exactly on the surface, or at the centre, or coincident ends.
        assert!(sphere(
            Vector3::new(-1.0, 0.0, 0.0),
            Vector3::new(2.0, 0.0, 0.0),
            r,
            None
        )
        .is_some_and(|w| w.surface_length.is_finite()));
        assert!(sphere(Vector3::zeros(), Vector3::new(2.0, 0.0, 0.0), r, None).is_none());
        let p = Vector3::new(2.0, 0.0, 0.0);
        assert!(sphere(p, p, r, None).is_none());
    }
}
