//! Musculotendon lengths and analytic moment arms.
//!
//! A branch's path is a chain of straight segments between points fixed on bodies (sites, and
//! wrap contact points, which are taken as fixed on the surface's body) plus the lengths on the
//! wrap surfaces. For a straight segment from `a` (on body A) to `b` (on body B) with unit
//! direction u, dL/dq_j = u . (v_b,j - v_a,j), where v_p,j = axis_j x (p - anchor_j) when joint
//! j moves the point's body and 0 otherwise. Joints above the deepest common ancestor of A and B
//! move both ends alike and cancel, so only the joints between A and B are visited. The length
//! on a surface does not change when both contact points move with the surface, and the wrapped
//! path is the shortest one over the surface (stationary in the contact points), so by the
//! envelope theorem it contributes nothing else: this is exact, and is what MuJoCo does.

use manus_anatomy::{BodyId, Model, PathNode, Shape};
use nalgebra::{DMatrix, Vector3};

use crate::wrap::{wrap_segment, WrapShape};
use crate::{unit, KinematicsData};

/// Musculotendon lengths and the moment-arm matrix at the posture of the last
/// [`crate::forward`] call. Allocates nothing.
///
/// Degenerate geometry has a defined, finite result: a zero-length segment contributes no
/// length and no moment arm; a site at a wrap surface's centre, or coincident sites around a
/// wrap, leave the segment straight (see [`crate::wrap`]).
pub fn muscle_paths(model: &Model, data: &mut KinematicsData) {
    data.moment_arm.fill(0.0);
    data.muscle_length.fill(0.0);
    let KinematicsData {
        site_xpos,
        surface_xpos,
        surface_xrot,
        branch_length,
        muscle_length,
        moment_arm,
        path_point,
        branch_point_adr,
        branch_point_num,
        ..
    } = data;
    // Joint axes and anchors are read while the moment-arm matrix is written.
    let joints = JointFrames {
        axis: &data.joint_xaxis,
        anchor: &data.joint_xanchor,
    };

    for k in model.branch_ids() {
        let ki = k.index();
        let m = model.branch_muscle()[ki].index();
        let share = model.branch_share()[ki];
        let nodes = model.branch_path(k);
        let mut points = PointSink {
            buf: &mut path_point[branch_point_adr[ki]..],
            n: 0,
        };
        let mut seg = Segments {
            model,
            joints: &joints,
            moment_arm,
            muscle: m,
            share,
            length: 0.0,
        };

        // `compile` guarantees: the path starts and ends with a site, and every wrap has a site
        // right before and after it.
        let mut prev = match nodes[0] {
            PathNode::Site(s) => (site_xpos[s.index()], model.site_body()[s.index()]),
            PathNode::Wrap { .. } => unreachable!("compile rejects a path that starts with a wrap"),
        };
        points.push(prev.0);
        let mut i = 1;
        while i < nodes.len() {
            match nodes[i] {
                PathNode::Site(s) => {
                    let next = (site_xpos[s.index()], model.site_body()[s.index()]);
                    seg.straight(prev, next);
                    points.push(next.0);
                    prev = next;
                    i += 1;
                }
                PathNode::Wrap { surface, side } => {
                    let PathNode::Site(s) = nodes[i + 1] else {
                        unreachable!("compile rejects a wrap without a site after it")
                    };
                    let next = (site_xpos[s.index()], model.site_body()[s.index()]);
                    let w = surface.index();
                    let (radius, shape) = match model.surface_shape()[w] {
                        Shape::Sphere { radius } => (radius, WrapShape::Sphere),
                        Shape::Cylinder { radius, .. } => (radius, WrapShape::Cylinder),
                    };
                    let side = side.map(|s| site_xpos[s.index()]);
                    let wrapped = wrap_segment(
                        &prev.0,
                        &next.0,
                        &surface_xpos[w],
                        &surface_xrot[w],
                        radius,
                        shape,
                        side.as_ref(),
                    );
                    match wrapped {
                        Some(wr) => {
                            let body = model.surface_body()[w];
                            seg.straight(prev, (wr.first, body));
                            seg.length += wr.surface_length;
                            seg.straight((wr.second, body), next);
                            points.push(wr.first);
                            points.push(wr.second);
                        }
                        None => seg.straight(prev, next),
                    }
                    points.push(next.0);
                    prev = next;
                    i += 2;
                }
            }
        }
        branch_length[ki] = seg.length;
        muscle_length[m] += share * seg.length;
        branch_point_num[ki] = points.n;
    }
}

struct JointFrames<'a> {
    axis: &'a [Vector3<f64>],
    anchor: &'a [Vector3<f64>],
}

/// Writes path points into the branch's preallocated slice.
struct PointSink<'a> {
    buf: &'a mut [Vector3<f64>],
    n: usize,
}

impl PointSink<'_> {
    fn push(&mut self, p: Vector3<f64>) {
        // `KinematicsData::new` sized the slice for every site and two points per wrap.
        self.buf[self.n] = p;
        self.n += 1;
    }
}

/// Accumulates one branch's length and its share of the muscle's moment arms.
struct Segments<'a> {
    model: &'a Model,
    joints: &'a JointFrames<'a>,
    moment_arm: &'a mut DMatrix<f64>,
    muscle: usize,
    share: f64,
    length: f64,
}

impl Segments<'_> {
    fn straight(&mut self, (pa, a): (Vector3<f64>, BodyId), (pb, b): (Vector3<f64>, BodyId)) {
        let d = pb - pa;
        let Some(u) = unit(&d) else {
            return;
        };
        self.length += d.norm();
        // Walk both ends up to their deepest common ancestor; parents have smaller ids.
        let (mut a, mut b) = (a, b);
        while a != b {
            let (body, point, sign) = if a > b { (a, &pa, -1.0) } else { (b, &pb, 1.0) };
            for &j in self.model.body_joints(body) {
                let ji = j.index();
                let v = joint_motion_at(self.joints, ji, point);
                // R = -share * dL/dq.
                self.moment_arm[(ji, self.muscle)] -= self.share * sign * u.dot(&v);
            }
            let parent = self.model.body_parent()[body.index()]
                .expect("two bodies of one tree meet at the root at the latest");
            if a > b {
                a = parent;
            } else {
                b = parent;
            }
        }
    }
}

#[inline]
fn joint_motion_at(j: &JointFrames<'_>, ji: usize, p: &Vector3<f64>) -> Vector3<f64> {
    j.axis[ji].cross(&(p - j.anchor[ji]))
}
