//! Wrapping of a straight tendon segment over a sphere or an (infinite) cylinder, with MuJoCo's
//! spatial-tendon semantics (MuJoCo modelling guide, "Tendon" and "spatial"; the geometry is
//! reimplemented here from that description and checked against MuJoCo's numbers):
//!
//! - The problem is solved in a plane: for a sphere, the plane through its centre and the two
//!   end points; for a cylinder, the cross-section (the axial coordinate is added afterwards,
//!   spread in proportion to the unrolled length, which makes the wrapped part a helix).
//! - A wrap applies only when the straight segment would pass through the circle. A side site
//!   outside the surface picks the side the path goes round, and forces a wrap when the
//!   straight segment passes on the other side. A side site inside the surface selects the
//!   "inside" wrap, where the path touches the circle at a single point.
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

    // Side site: on the circle if outside it, the origin (meaning "inside") if inside.
    let side_2d = side.map(|s| {
        let sd = to_2d(&rot.tr_mul(&(s - centre)));
        if sd.norm() >= radius {
            sd.normalize() * radius
        } else {
            Vector2::zeros()
        }
    });

    let (t0, t1, mut arc) = match side_2d {
        Some(sd) if sd == Vector2::zeros() => inside_wrap(&d0, &d1, radius)?,
        _ => circle_wrap(&d0, &d1, side_2d.as_ref(), radius)?,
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

/// Wrap of a 2D segment d0 -> d1 round a circle of `radius` at the origin, on the side of `side`
/// (a point on the circle) or, without one, the shorter way. Returns the two tangent points and
/// the arc length between them.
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
    // Point of the segment nearest to the centre.
    let a = (-dif.dot(d0) / dd).clamp(0.0, 1.0);
    let nearest = d0 + dif * a;
    // The segment misses the circle, and no side site asks for the other side: no wrap.
    if nearest.norm_squared() > r2 && side.is_none_or(|s| s.dot(&nearest) >= 0.0) {
        return None;
    }

    // The two candidate pairs of tangent points, one on each side of the centre.
    let h0 = (q0 - r2).sqrt();
    let h1 = (q1 - r2).sqrt();
    let candidate = |sign: f64| {
        let t0 = Vector2::new(
            d0.x * r2 + sign * radius * d0.y * h0,
            d0.y * r2 - sign * radius * d0.x * h0,
        ) / q0;
        let t1 = Vector2::new(
            d1.x * r2 - sign * radius * d1.y * h1,
            d1.y * r2 + sign * radius * d1.x * h1,
        ) / q1;
        (t0, t1)
    };
    let goodness = |(t0, t1): (Vector2<f64>, Vector2<f64>)| {
        if segments_intersect(d0, &t0, d1, &t1) {
            // The two straight parts cross: not a path round the circle.
            return -1e4;
        }
        match side {
            Some(s) => (t0 + t1).normalize().dot(s),
            None => -(t0 - t1).norm_squared(),
        }
    };
    let plus = candidate(1.0);
    let minus = candidate(-1.0);
    // Ties go to the second candidate, as in MuJoCo.
    let (choice, (t0, t1)) = if goodness(plus) > goodness(minus) {
        (0, plus)
    } else {
        (1, minus)
    };
    if segments_intersect(d0, &t0, d1, &t1) {
        return None;
    }

    // Arc from t0 to t1 going round in the direction the chosen candidate implies.
    let cos = (t0.normalize().dot(&t1.normalize())).clamp(-1.0, 1.0);
    let mut angle = cos.acos();
    let cross = t0.y * t1.x - t0.x * t1.y;
    if (cross > 0.0 && choice == 1) || (cross < 0.0 && choice == 0) {
        angle = 2.0 * std::f64::consts::PI - angle;
    }
    Some((t0, t1, radius * angle))
}

/// "Inside" wrap: the side site is inside the circle, so the path from d0 to d1 bends round
/// the circle's inside of the end points, touching the circle at one point where the angles of
/// incidence are equal. Solves asin(A z) + asin(B z) - 2 asin(z) + G = 0 for z by a bounded
/// Newton iteration (A = r/|d0|, B = r/|d1|, G the angle d0-O-d1). When the iteration cannot
/// proceed, the touching point falls back to the circle point on the bisector of d0 and d1.
fn inside_wrap(
    d0: &Vector2<f64>,
    d1: &Vector2<f64>,
    radius: f64,
) -> Option<(Vector2<f64>, Vector2<f64>, f64)> {
    const MAX_ITER: usize = 20;
    const TOLERANCE: f64 = 1e-6;
    let len0 = d0.norm();
    let len1 = d1.norm();
    if len0 <= radius || len1 <= radius || radius < TINY || len0 < TINY || len1 < TINY {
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
    let mid = (d0 + d1) * 0.5;
    let fallback = if mid.norm() > 0.0 {
        mid.normalize() * radius
    } else {
        Vector2::zeros()
    };
    let touch = |p: Vector2<f64>| Some((p, p, 0.0));

    let a = radius / len0;
    let b = radius / len1;
    let cos_g = (len0 * len0 + len1 * len1 - dd) / (2.0 * len0 * len1);
    if cos_g < -1.0 + TINY {
        return None;
    }
    if cos_g > 1.0 - TINY {
        return touch(fallback);
    }
    let g = cos_g.acos();
    let f = |z: f64| (a * z).asin() + (b * z).asin() - 2.0 * z.asin() + g;
    let mut z = 1.0 - 1e-7;
    let mut fz = f(z);
    if fz > 0.0 {
        return touch(fallback);
    }
    let mut iter = 0;
    while iter < MAX_ITER && fz.abs() > TOLERANCE {
        let df = a / (1.0 - z * z * a * a).sqrt().max(TINY)
            + b / (1.0 - z * z * b * b).sqrt().max(TINY)
            - 2.0 / (1.0 - z * z).sqrt().max(TINY);
        if df > -TINY {
            return touch(fallback);
        }
        let next = z - fz / df;
        if next > z {
            return touch(fallback);
        }
        z = next;
        fz = f(z);
        if fz > TOLERANCE {
            return touch(fallback);
        }
        iter += 1;
    }
    if iter >= MAX_ITER {
        return touch(fallback);
    }
    // Rotate from the end point on the counter-clockwise side by the angle found.
    let (from, angle) = if d0.x * d1.y - d0.y * d1.x > 0.0 {
        (d0.normalize(), z.asin() - (a * z).asin())
    } else {
        (d1.normalize(), z.asin() - (b * z).asin())
    };
    let (s, c) = angle.sin_cos();
    touch(Vector2::new(c * from.x - s * from.y, s * from.x + c * from.y) * radius)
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
