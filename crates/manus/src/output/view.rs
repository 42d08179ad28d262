//! `manus view` and the page `manus serve` serves: a movement in 3D, in one self-contained HTML
//! file (no network, no server: it opens from disk).
//!
//! The page draws what this module computes. Per shown frame it embeds each body's pose
//! (position and unit quaternion), each wrap's contact points and wrapped length, and the
//! frame's results (activation, force, strain per muscle; angle, torque, passive moment, stop
//! reaction, reserve per DoF). Once per model it embeds the sites', surfaces' and joints'
//! places in their bodies' frames and each tendon branch as a list of path nodes. The page
//! turns a body pose and a local place into a world point, and draws a wrapped part as the
//! great-circle arc (sphere) or helix (cylinder) between its contact points, which is the path
//! `manus-kinematics` measures: so the drawing is recomputed per frame from the kinematics, and
//! the page's own path lengths equal the model's (the browser test checks it).
//!
//! Arrays travel as base64 of gzip of little-endian `f32` (the page inflates them with the
//! browser's own `DecompressionStream`). A run longer than [`MAX_VIEW_FRAMES`] is shown every
//! s-th frame (s the smallest stride that fits; the page says so), which bounds the file
//! whatever the length of the run (sizes in docs/viewer.md).

use std::fmt::Write as _;
use std::path::Path;
use std::sync::Arc;

use base64::Engine as _;
use nalgebra::{Matrix3, Rotation3, Unit, UnitQuaternion, Vector3};
use serde::Serialize;

use crate::anatomy::{BranchId, Model, PathNode, Shape, SiteId, SurfaceId};
use crate::common_error::CommonError;
use crate::kinematics::wrap::{wrap_segment, WrapShape};
use crate::kinematics::{forward, muscle_paths, KinematicsData, PostureError};
use crate::sim::simulate::Frame;

/// The most frames a page holds; a longer run is decimated to fit (see the module docs).
pub const MAX_VIEW_FRAMES: usize = 6000;

/// The page's program and layout (written for manus; no third-party code).
const PAGE_HTML: &str = include_str!("../../assets/viewer.html");
const PAGE_JS: &str = include_str!("../../assets/viewer.js");

/// A muscle's group, for the page's toggles and the rendered figure: from its name (hand38's and
/// hand42's rosters; other names are "other").
pub fn muscle_group(name: &str) -> &'static str {
    let n = name.to_ascii_uppercase();
    let starts = |p: &[&str]| p.iter().any(|x| n.starts_with(x));
    if starts(&["FDS", "FDP", "FCR", "FCU", "PL", "FPL"]) {
        "forearm flexors"
    } else if starts(&["EDC", "EDM", "EIP", "ECR", "ECU", "EPL", "EPB", "APL"]) {
        "forearm extensors"
    } else if starts(&["BRD", "ANC", "PT", "PQ", "SUP"]) {
        "elbow and forearm rotators"
    } else if starts(&["APB", "FPB", "OPP", "ADP"]) {
        "thenar"
    } else if starts(&["ADM", "FDM", "ODM"]) {
        "hypothenar"
    } else if starts(&["DI", "PI"]) {
        "interossei"
    } else if starts(&["LU"]) {
        "lumbricals"
    } else {
        "other"
    }
}

/// One wrapped segment of a path: the sites before and after it, its surface and side site.
/// Branches that share the segment (a muscle's slips) share one entry.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct WrapUse {
    prev: SiteId,
    surface: SurfaceId,
    side: Option<SiteId>,
    next: SiteId,
}

/// A model's geometry at a posture, in the form the page draws: body poses and wraps.
#[derive(Debug, Clone)]
pub struct Geometry {
    model: Arc<Model>,
    data: KinematicsData,
    wraps: Vec<WrapUse>,
    /// Each branch's path as page nodes: `i >= 0` site i, `-(w + 1)` wrap use w.
    nodes: Vec<Vec<i32>>,
    /// The camera presets' frame, from the first posture posed (the neutral one until then).
    frame: Option<HandFrame>,
    /// Subtracted from every position (the hand's centre at the first posture posed), so that
    /// `f32` keeps micrometres and the hand is at the centre of the view.
    origin: Vector3<f64>,
    /// Per body: x, y, z, qw, qx, qy, qz.
    pub body: Vec<f32>,
    /// Per wrap use: the two contact points and the wrapped length [m] (-1: not wrapping; 0
    /// is the inside wrap's single contact point).
    pub wrap: Vec<f32>,
    /// The sites that move on their bodies (OpenSim's moving path points).
    moving: Vec<SiteId>,
    /// Per moving site: its position in its body's frame [m].
    pub site: Vec<f32>,
    /// The branches that wrap by OpenSim's rules, each with the offset of its slot in `path`
    /// and the most points the slot holds.
    free: Vec<(BranchId, usize, usize)>,
    /// Per free branch: its point count n, then n world points (sites, contact points and each
    /// wrap's arc in [`ARC_PIECES`] pieces), zero-padded to the slot's size.
    pub path: Vec<f32>,
    /// Working space for one free branch's polyline (kept, so that posing allocates nothing).
    line: Vec<Vector3<f64>>,
}

/// Pieces each wrapped part of a path that wraps by OpenSim's rules is drawn in.
pub const ARC_PIECES: usize = 24;

impl Geometry {
    pub fn new(model: Arc<Model>) -> Geometry {
        let mut wraps: Vec<WrapUse> = Vec::new();
        let mut nodes = Vec::new();
        for k in model.branch_ids() {
            let path = model.branch_path(k);
            let mut out = Vec::with_capacity(path.len());
            for (i, node) in path.iter().enumerate() {
                match *node {
                    // A conditional site is drawn at every posture (the viewer's paths are
                    // fixed lists of sites).
                    PathNode::Site(s) | PathNode::Conditional { site: s, .. } => {
                        out.push(s.index() as i32)
                    }
                    PathNode::Wrap { surface, side } => {
                        // compile guarantees a site on both sides of a wrap.
                        let (Some(PathNode::Site(prev)), Some(PathNode::Site(next))) =
                            (i.checked_sub(1).map(|p| path[p]), path.get(i + 1).copied())
                        else {
                            continue;
                        };
                        let w = WrapUse {
                            prev,
                            surface,
                            side,
                            next,
                        };
                        let index = match wraps.iter().position(|u| *u == w) {
                            Some(i) => i,
                            None => {
                                wraps.push(w);
                                wraps.len() - 1
                            }
                        };
                        out.push(-(index as i32) - 1);
                    }
                }
            }
            nodes.push(out);
        }
        let data = KinematicsData::new(&model);
        let moving: Vec<SiteId> = model
            .site_ids()
            .filter(|s| model.site_motion()[s.index()].is_some())
            .collect();
        // A free branch's slot: its sites, two contact points per wrap object and each arc's
        // inner points.
        let mut free = Vec::new();
        let mut size = 0;
        for k in model.branch_ids() {
            let n_wraps = model.branch_wraps(k).len();
            if n_wraps > 0 {
                let cap = model.branch_path(k).len() + n_wraps * (ARC_PIECES + 1);
                free.push((k, size, cap));
                size += 1 + 3 * cap;
            }
        }
        Geometry {
            body: vec![0.0; 7 * model.n_bodies()],
            wrap: vec![-1.0; 7 * wraps.len()],
            site: vec![0.0; 3 * moving.len()],
            path: vec![0.0; size],
            line: Vec::with_capacity(free.iter().map(|f| f.2).max().unwrap_or(0)),
            moving,
            free,
            model,
            data,
            wraps,
            nodes,
            frame: None,
            origin: Vector3::zeros(),
        }
    }

    pub fn model(&self) -> &Arc<Model> {
        &self.model
    }

    /// Computes the body poses and wraps at posture `q` [rad].
    pub fn pose(&mut self, q: &[f64]) -> Result<(), PostureError> {
        forward(&self.model, &mut self.data, q)?;
        if self.frame.is_none() {
            let frame = hand_frame(&self.model, &self.data);
            self.origin = frame.centre;
            self.frame = Some(frame);
        }
        for b in 0..self.model.n_bodies() {
            let p = self.data.body_xpos()[b] - self.origin;
            let r = quaternion(&self.data.body_xrot()[b]);
            let out = &mut self.body[7 * b..7 * b + 7];
            out[..3].copy_from_slice(&[p.x as f32, p.y as f32, p.z as f32]);
            out[3..].copy_from_slice(&[r.w as f32, r.i as f32, r.j as f32, r.k as f32]);
        }
        let site = self.data.site_xpos();
        for (w, u) in self.wraps.iter().enumerate() {
            let s = u.surface.index();
            let (radius, shape) = match self.model.surface_shape()[s] {
                Shape::Sphere { radius } => (radius, WrapShape::Sphere),
                Shape::Cylinder { radius, .. } => (radius, WrapShape::Cylinder),
                Shape::Ellipsoid { .. } => {
                    unreachable!("compile rejects a MuJoCo wrap over an ellipsoid")
                }
            };
            let side = u.side.map(|x| site[x.index()]);
            let wrapped = wrap_segment(
                &site[u.prev.index()],
                &site[u.next.index()],
                &self.data.surface_xpos()[s],
                &self.data.surface_xrot()[s],
                radius,
                shape,
                side.as_ref(),
            );
            let out = &mut self.wrap[7 * w..7 * w + 7];
            match wrapped {
                Some(wr) => {
                    let (a, b) = (wr.first - self.origin, wr.second - self.origin);
                    out.copy_from_slice(&[
                        a.x as f32,
                        a.y as f32,
                        a.z as f32,
                        b.x as f32,
                        b.y as f32,
                        b.z as f32,
                        wr.surface_length as f32,
                    ]);
                }
                None => {
                    out.fill(0.0);
                    out[6] = -1.0;
                }
            }
        }
        for (i, s) in self.moving.iter().enumerate() {
            if let Some(m) = &self.model.site_motion()[s.index()] {
                let (p, _) = m.at(q[m.joint.index()]);
                self.site[3 * i..3 * i + 3].copy_from_slice(&[p.x as f32, p.y as f32, p.z as f32]);
            }
        }
        if !self.free.is_empty() {
            self.free_paths();
        }
        Ok(())
    }

    /// The polylines of the branches that wrap by OpenSim's rules at the posed posture: the
    /// path's points as the kinematics left them (active sites where they are, contact points)
    /// and each wrapped part drawn on its surface with the length the kinematics measured.
    fn free_paths(&mut self) {
        muscle_paths(&self.model, &mut self.data);
        let line = &mut self.line;
        for &(k, offset, cap) in &self.free {
            line.clear();
            let points = self.data.branch_points(k);
            let (surfaces, arcs) = self.data.branch_point_wraps(k);
            for (i, p) in points.iter().enumerate() {
                line.push(*p);
                if let (Some(surface), Some(next)) = (surfaces[i], points.get(i + 1)) {
                    if arcs[i] > 0.0 {
                        let s = surface.index();
                        arc_points(
                            &self.model.surface_shape()[s],
                            &self.data.surface_xpos()[s],
                            &self.data.surface_xrot()[s],
                            p,
                            next,
                            arcs[i],
                            line,
                        );
                    }
                }
            }
            let slot = &mut self.path[offset..offset + 1 + 3 * cap];
            slot.fill(0.0);
            let n = line.len().min(cap);
            slot[0] = n as f32;
            for (j, x) in line.iter().take(n).enumerate() {
                let x = x - self.origin;
                slot[1 + 3 * j..4 + 3 * j].copy_from_slice(&[x.x as f32, x.y as f32, x.z as f32]);
            }
        }
    }

    /// Each branch's length at the last [`Geometry::pose`] [m] (the model's numbers, which the
    /// page's own drawing must reproduce).
    pub fn branch_lengths(&mut self) -> Vec<f64> {
        muscle_paths(&self.model, &mut self.data);
        self.data.branch_length().to_vec()
    }

    /// What the page needs once: the model's places, paths, names and the camera's frame.
    fn scene(&self, label: &str) -> SceneJson {
        let m = &*self.model;
        let frame = self.frame.clone().unwrap_or_else(|| {
            let mut data = KinematicsData::new(m);
            match forward(m, &mut data, &m.neutral_posture()) {
                Ok(()) => hand_frame(m, &data),
                Err(_) => HandFrame::default(),
            }
        });
        let v = |x: &Vector3<f64>| [x.x as f32, x.y as f32, x.z as f32];
        SceneJson {
            label: label.to_string(),
            model: m.name().to_string(),
            bodies: (0..m.n_bodies())
                .map(|b| BodyJson {
                    name: m.body_name()[b].clone(),
                    parent: m.body_parent()[b].map_or(-1, |p| p.index() as i32),
                })
                .collect(),
            sites: (0..m.n_sites())
                .map(|s| (m.site_body()[s].index(), v(&m.site_pos()[s])))
                .collect(),
            surfaces: (0..m.n_surfaces())
                .map(|s| {
                    let q = m.surface_quat()[s];
                    let (kind, radius) = match m.surface_shape()[s] {
                        Shape::Sphere { radius } => ("sphere", radius),
                        Shape::Cylinder { radius, .. } => ("cylinder", radius),
                        // Only OpenSim path wraps use ellipsoids, and the page draws those
                        // paths straight (no wrap use refers to it).
                        Shape::Ellipsoid { radii } => {
                            ("ellipsoid", radii.into_iter().fold(0.0, f64::max))
                        }
                    };
                    SurfaceJson {
                        body: m.surface_body()[s].index(),
                        pos: v(&m.surface_pos()[s]),
                        quat: [q.w as f32, q.i as f32, q.j as f32, q.k as f32],
                        kind,
                        radius: radius as f32,
                    }
                })
                .collect(),
            wrap_surfaces: self.wraps.iter().map(|u| u.surface.index()).collect(),
            dofs: (0..m.n_dof())
                .map(|j| DofJson {
                    name: m.joint_name()[j].clone(),
                    body: m.joint_body()[j].index(),
                    pos: v(&m.joint_pos()[j]),
                    range: [
                        m.joint_range()[j][0].to_degrees() as f32,
                        m.joint_range()[j][1].to_degrees() as f32,
                    ],
                })
                .collect(),
            muscles: (0..m.n_muscles())
                .map(|i| MuscleJson {
                    name: m.muscle_name()[i].clone(),
                    group: muscle_group(&m.muscle_name()[i]),
                    f_max: m.muscle_f_max()[i] as f32,
                })
                .collect(),
            branches: m
                .branch_ids()
                .zip(&self.nodes)
                .map(|(k, nodes)| BranchJson {
                    muscle: m.branch_muscle()[k.index()].index(),
                    nodes: nodes.clone(),
                    free: self
                        .free
                        .iter()
                        .find(|f| f.0 == k)
                        .map(|&(_, offset, cap)| [offset, cap]),
                })
                .collect(),
            moving_sites: self.moving.iter().map(|s| s.index()).collect(),
            path_size: self.path.len(),
            up: v(&frame.long),
            right: v(&frame.across),
            palmar: v(&frame.palmar),
            size: frame.size as f32,
        }
    }
}

/// The inner points ([`ARC_PIECES`] - 1) of a wrapped part from `a` to `b` on a surface, whose
/// length on it is `length` [m], pushed onto `out`: a great-circle arc on a sphere, a helix on a
/// cylinder, and on an ellipsoid the great circle of the sphere it is a stretch of, stretched
/// back (a curve on the surface, not OpenSim's own path in its wrapping plane). Each goes the
/// way round whose length is nearer `length` (a quadrant can send a path the long way).
fn arc_points(
    shape: &Shape,
    centre: &Vector3<f64>,
    rot: &Matrix3<f64>,
    a: &Vector3<f64>,
    b: &Vector3<f64>,
    length: f64,
    out: &mut Vec<Vector3<f64>>,
) {
    // In the surface's frame, scaled to a unit sphere (or a unit cylinder about z).
    let scale = match *shape {
        Shape::Sphere { radius } => Vector3::repeat(radius),
        Shape::Cylinder { radius, .. } => Vector3::new(radius, radius, 1.0),
        Shape::Ellipsoid { radii } => Vector3::from(radii),
    };
    let local = |p: &Vector3<f64>| (rot.transpose() * (p - centre)).component_div(&scale);
    let world = |p: &Vector3<f64>| centre + rot * p.component_mul(&scale);
    let (la, lb) = (local(a), local(b));
    let cylinder = matches!(shape, Shape::Cylinder { .. });
    // Angle round the axis (z for a cylinder, the normal of a and b for the others).
    let (u, v, axis_z) = if cylinder {
        (
            Vector3::new(la.x, la.y, 0.0),
            Vector3::new(lb.x, lb.y, 0.0),
            Vector3::z(),
        )
    } else {
        (la, lb, la.cross(&lb))
    };
    let (nu, nv) = (u.norm(), v.norm());
    let Some(axis) = axis_z.try_normalize(1e-12) else {
        return;
    };
    if nu < 1e-12 || nv < 1e-12 {
        return;
    }
    let (u, v) = (u / nu, v / nv);
    let short = u.cross(&v).dot(&axis).atan2(u.dot(&v));
    let point = |angle: f64, t: f64| {
        let turned =
            nalgebra::Rotation3::from_axis_angle(&Unit::new_unchecked(axis), angle * t) * u;
        let p = if cylinder {
            turned * (nu + (nv - nu) * t) + Vector3::z() * (la.z + (lb.z - la.z) * t)
        } else {
            turned * (nu + (nv - nu) * t)
        };
        world(&p)
    };
    let drawn = |angle: f64| {
        let mut prev = *a;
        let mut total = 0.0;
        for i in 1..=ARC_PIECES {
            let p = point(angle, i as f64 / ARC_PIECES as f64);
            total += (p - prev).norm();
            prev = p;
        }
        total
    };
    let long = short - std::f64::consts::TAU.copysign(short);
    let angle = if (drawn(long) - length).abs() < (drawn(short) - length).abs() {
        long
    } else {
        short
    };
    out.extend((1..ARC_PIECES).map(|i| point(angle, i as f64 / ARC_PIECES as f64)));
}

fn quaternion(r: &Matrix3<f64>) -> UnitQuaternion<f64> {
    UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(*r))
}

/// The directions the camera presets look along, at the neutral posture.
#[derive(Debug, Clone)]
struct HandFrame {
    centre: Vector3<f64>,
    /// Wrist to fingers.
    long: Vector3<f64>,
    /// Towards the radial side (the index's MCP from the little finger's).
    across: Vector3<f64>,
    /// Out of the palm.
    palmar: Vector3<f64>,
    /// Radius of the moving bodies about the centre [m].
    size: f64,
}

impl Default for HandFrame {
    fn default() -> Self {
        HandFrame {
            centre: Vector3::zeros(),
            long: Vector3::y(),
            across: Vector3::x(),
            palmar: Vector3::z(),
            size: 0.2,
        }
    }
}

/// The hand's frame: for a model with bodies lunate, proxph2 and proxph5 (hand38, MyoArm), the
/// wrist-to-MCP axis, the line across the MCP joints and the palm's normal (on the side of the
/// finger flexors' sites); otherwise the moving bodies' longest extent.
fn hand_frame(m: &Model, data: &KinematicsData) -> HandFrame {
    let pts = data.body_xpos();
    let at = |name: &str| m.body_id(name).map(|b| pts[b.index()]);
    let moving: Vec<Vector3<f64>> = pts.iter().skip(1).copied().collect();
    if moving.is_empty() {
        return HandFrame::default();
    }
    let (centre, long, across) = match (at("lunate"), at("proxph2"), at("proxph5")) {
        (Some(w), Some(m2), Some(m5)) => {
            let mcp = 0.5 * (m2 + m5);
            let long = (mcp - w).try_normalize(1e-12).unwrap_or(Vector3::y());
            let d = m2 - m5;
            (0.5 * (w + mcp), long, d - long * d.dot(&long))
        }
        _ => {
            let c = moving.iter().sum::<Vector3<f64>>() / moving.len() as f64;
            let far = moving
                .iter()
                .copied()
                .max_by(|a, b| (a - c).norm().total_cmp(&(b - c).norm()))
                .unwrap_or(c);
            let long = (far - c).try_normalize(1e-12).unwrap_or(Vector3::y());
            let side = long.cross(&Vector3::z());
            let side = if side.norm() < 1e-6 {
                long.cross(&Vector3::x())
            } else {
                side
            };
            (c, long, side)
        }
    };
    let across = across
        .try_normalize(1e-12)
        .unwrap_or_else(|| long.cross(&Vector3::x()).normalize());
    let mut palmar = long.cross(&across);
    let flexor_side: f64 = m
        .muscle_ids()
        .filter(|i| {
            let n = &m.muscle_name()[i.index()];
            n.starts_with("FDS") || n.starts_with("FDP")
        })
        .flat_map(|i| m.muscle_branches(i))
        .flat_map(|k| m.branch_path(k).iter())
        .filter_map(|n| match n {
            PathNode::Site(s) | PathNode::Conditional { site: s, .. } => {
                Some((data.site_xpos()[s.index()] - centre).dot(&palmar))
            }
            PathNode::Wrap { .. } => None,
        })
        .sum();
    if flexor_side < 0.0 {
        palmar = -palmar;
    }
    // The hand's extent (the bodies beyond the wrist, when there is one), which the camera
    // frames.
    let wrist = m.body_id("lunate");
    let size = m
        .body_ids()
        .skip(1)
        .filter(|&b| wrist.is_none_or(|w| m.is_ancestor(w, b)))
        .map(|b| (pts[b.index()] - centre).norm())
        .fold(0.0f64, f64::max)
        .max(0.02);
    HandFrame {
        centre,
        long,
        across,
        palmar,
        size,
    }
}

/// One frame's results as the page shows them.
#[derive(Debug, Clone, Copy)]
pub struct FrameValues<'a> {
    pub time: f64,
    /// [rad]
    pub q: &'a [f64],
    pub activation: &'a [f64],
    /// [N]
    pub force: &'a [f64],
    pub strain: &'a [f64],
    /// Inverse-dynamics torque, passive moment, joint stop reaction, reserve [N m].
    pub torque: &'a [f64],
    pub passive: &'a [f64],
    pub stop: &'a [f64],
    pub reserve: &'a [f64],
    /// How far each joint settled from `q` [rad] (`Frame::drift`): the page draws and lists
    /// the hand at `q + drift`, where the frame balances.
    pub drift: &'a [f64],
}

impl<'a> From<&'a Frame> for FrameValues<'a> {
    fn from(f: &'a Frame) -> Self {
        FrameValues {
            time: f.time,
            q: &f.q,
            activation: &f.activation,
            force: &f.force,
            strain: &f.strain,
            torque: &f.torque,
            passive: &f.passive_torque,
            stop: &f.stop_torque,
            reserve: &f.reserve,
            drift: &f.drift,
        }
    }
}

/// The per-frame arrays of a page, in frame order.
#[derive(Debug, Clone, Default)]
struct Tracks {
    time: Vec<f32>,
    body: Vec<f32>,
    wrap: Vec<f32>,
    site: Vec<f32>,
    path: Vec<f32>,
    activation: Vec<f32>,
    force: Vec<f32>,
    strain: Vec<f32>,
    angle: Vec<f32>,
    torque: Vec<f32>,
    passive: Vec<f32>,
    stop: Vec<f32>,
    reserve: Vec<f32>,
}

fn extend(v: &mut Vec<f32>, x: &[f64]) {
    v.extend(
        x.iter()
            .map(|&x| if x.is_finite() { x as f32 } else { 0.0 }),
    );
}

/// One hand of a page: a model and the frames of one run, kept every `stride`-th.
#[derive(Debug, Clone)]
pub struct Recorder {
    label: String,
    geometry: Geometry,
    stride: usize,
    seen: usize,
    tracks: Tracks,
    /// The posture drawn: q + drift.
    posture: Vec<f64>,
}

impl Recorder {
    /// A recorder for a run of `n_frames` frames of `model`, shown as `label`.
    pub fn new(model: Arc<Model>, label: &str, n_frames: usize) -> Recorder {
        Recorder {
            label: label.to_string(),
            geometry: Geometry::new(model),
            stride: n_frames.div_ceil(MAX_VIEW_FRAMES).max(1),
            seen: 0,
            tracks: Tracks::default(),
            posture: Vec::new(),
        }
    }

    /// Every `stride()`-th frame is kept.
    pub fn stride(&self) -> usize {
        self.stride
    }

    /// Frames kept so far.
    pub fn len(&self) -> usize {
        self.tracks.time.len()
    }

    pub fn is_empty(&self) -> bool {
        self.tracks.time.is_empty()
    }

    /// Adds a frame (kept if it falls on the stride).
    pub fn push(&mut self, v: FrameValues<'_>) -> Result<(), PostureError> {
        let keep = self.seen % self.stride == 0;
        self.seen += 1;
        if !keep {
            return Ok(());
        }
        self.posture.clear();
        self.posture.extend(
            v.q.iter()
                .enumerate()
                .map(|(j, q)| q + v.drift.get(j).copied().unwrap_or(0.0)),
        );
        self.geometry.pose(&self.posture)?;
        let t = &mut self.tracks;
        t.time.push(v.time as f32);
        t.body.extend_from_slice(&self.geometry.body);
        t.wrap.extend_from_slice(&self.geometry.wrap);
        t.site.extend_from_slice(&self.geometry.site);
        t.path.extend_from_slice(&self.geometry.path);
        extend(&mut t.activation, v.activation);
        extend(&mut t.force, v.force);
        extend(&mut t.strain, v.strain);
        t.angle
            .extend(self.posture.iter().map(|x| x.to_degrees() as f32));
        extend(&mut t.torque, v.torque);
        extend(&mut t.passive, v.passive);
        extend(&mut t.stop, v.stop);
        extend(&mut t.reserve, v.reserve);
        Ok(())
    }

    fn json(&self) -> HandJson {
        let b64 = |v: &[f32]| {
            use std::io::Write as _;
            let mut gz = flate2::write::GzEncoder::new(
                Vec::with_capacity(2 * v.len()),
                flate2::Compression::default(),
            );
            for x in v {
                // Writing into memory cannot fail.
                let _ = gz.write_all(&x.to_le_bytes());
            }
            let bytes = gz.finish().unwrap_or_default();
            base64::engine::general_purpose::STANDARD.encode(bytes)
        };
        let t = &self.tracks;
        HandJson {
            scene: self.geometry.scene(&self.label),
            frames: t.time.len(),
            frames_in_run: self.seen,
            stride: self.stride,
            time: b64(&t.time),
            body: b64(&t.body),
            wrap: b64(&t.wrap),
            site: b64(&t.site),
            path: b64(&t.path),
            activation: b64(&t.activation),
            force: b64(&t.force),
            strain: b64(&t.strain),
            angle: b64(&t.angle),
            torque: b64(&t.torque),
            passive: b64(&t.passive),
            stop: b64(&t.stop),
            reserve: b64(&t.reserve),
        }
    }
}

#[derive(Debug, Serialize)]
struct BodyJson {
    name: String,
    parent: i32,
}

#[derive(Debug, Serialize)]
struct SurfaceJson {
    body: usize,
    pos: [f32; 3],
    quat: [f32; 4],
    kind: &'static str,
    radius: f32,
}

#[derive(Debug, Serialize)]
struct DofJson {
    name: String,
    body: usize,
    pos: [f32; 3],
    range: [f32; 2],
}

#[derive(Debug, Serialize)]
struct MuscleJson {
    name: String,
    group: &'static str,
    f_max: f32,
}

#[derive(Debug, Serialize)]
struct BranchJson {
    muscle: usize,
    nodes: Vec<i32>,
    /// A branch that wraps by OpenSim's rules: the offset of its slot in the `path` arrays and
    /// the most points it holds (the page draws it from there, not from `nodes`).
    #[serde(skip_serializing_if = "Option::is_none")]
    free: Option<[usize; 2]>,
}

#[derive(Debug, Serialize)]
struct SceneJson {
    label: String,
    model: String,
    bodies: Vec<BodyJson>,
    /// (body, position in the body's frame [m])
    sites: Vec<(usize, [f32; 3])>,
    surfaces: Vec<SurfaceJson>,
    /// The surface of each wrap use (the `wrap` arrays' entries).
    wrap_surfaces: Vec<usize>,
    dofs: Vec<DofJson>,
    muscles: Vec<MuscleJson>,
    branches: Vec<BranchJson>,
    /// The sites whose body-frame place each frame's `site` array gives (three numbers each).
    moving_sites: Vec<usize>,
    /// Numbers per frame in the `path` arrays.
    path_size: usize,
    up: [f32; 3],
    right: [f32; 3],
    palmar: [f32; 3],
    size: f32,
}

#[derive(Debug, Serialize)]
struct HandJson {
    scene: SceneJson,
    frames: usize,
    frames_in_run: usize,
    stride: usize,
    time: String,
    body: String,
    wrap: String,
    site: String,
    path: String,
    activation: String,
    force: String,
    strain: String,
    angle: String,
    torque: String,
    passive: String,
    stop: String,
    reserve: String,
}

#[derive(Debug, Serialize)]
struct PageJson {
    title: String,
    live: bool,
    hands: Vec<HandJson>,
}

/// Serialises `value` for a `<script type="application/json">` element: JSON whose `</` is
/// written `<\/` (the same string to a JSON reader), so that no name can end the element.
fn script_json(value: &impl Serialize) -> String {
    serde_json::to_string(value)
        .unwrap_or_else(|_| "null".into())
        .replace("</", "<\\/")
}

fn assemble(data: &PageJson) -> String {
    let mut html = String::with_capacity(PAGE_HTML.len() + PAGE_JS.len() + (1 << 20));
    let (head, rest) = PAGE_HTML
        .split_once("<!--DATA-->")
        .unwrap_or((PAGE_HTML, ""));
    let (middle, tail) = rest.split_once("<!--PROGRAM-->").unwrap_or((rest, ""));
    html.push_str(head);
    let _ = write!(
        html,
        "<script id=\"manus-data\" type=\"application/json\">{}</script>",
        script_json(data)
    );
    html.push_str(middle);
    let _ = write!(html, "<script>\n{PAGE_JS}\n</script>");
    html.push_str(tail);
    html
}

/// The page of one or more hands shown side by side in step (`manus view`; three for a
/// transfer: original, lesioned, transferred).
pub fn page(title: &str, hands: &[Recorder]) -> String {
    assemble(&PageJson {
        title: title.to_string(),
        live: false,
        hands: hands.iter().map(Recorder::json).collect(),
    })
}

/// The page `manus serve` serves: the model, no frames; the page takes them from `/events`.
pub fn live_page(title: &str, model: Arc<Model>) -> String {
    page_live(title, &Recorder::new(model, "live", 1))
}

fn page_live(title: &str, r: &Recorder) -> String {
    assemble(&PageJson {
        title: title.to_string(),
        live: true,
        hands: vec![r.json()],
    })
}

/// One live frame as the JSON `manus serve` sends: frame number, time, status, largest reserve
/// [N m], when its input line was read (`read_at_ms`, ms since the Unix epoch: the page measures
/// its latency against it), body poses and wraps, and the results (forces and activations with
/// six decimals, as `manus stream` writes them).
pub fn frame_json(
    geometry: &mut Geometry,
    number: usize,
    status: &str,
    read_at_ms: f64,
    f: &Frame,
) -> String {
    let posture: Vec<f64> = f.q.iter().zip(&f.drift).map(|(q, d)| q + d).collect();
    if geometry.pose(&posture).is_err() {
        geometry.body.fill(0.0);
        geometry.wrap.fill(-1.0);
        geometry.site.fill(0.0);
        geometry.path.fill(0.0);
    }
    let mut s = String::with_capacity(16 * 1024);
    let max_reserve = f.reserve.iter().fold(0.0f64, |a, r| a.max(r.abs()));
    let _ = write!(
        s,
        "{{\"frame\":{number},\"time\":{:.6},\"status\":\"{status}\",\"max_reserve\":{max_reserve:.6e},\"read_at_ms\":{read_at_ms:.3}",
        f.time
    );
    let list = |s: &mut String, name: &str, v: &mut dyn Iterator<Item = f64>, digits: usize| {
        let _ = write!(s, ",\"{name}\":[");
        for (i, x) in v.enumerate() {
            let x = if x.is_finite() { x } else { 0.0 };
            let _ = write!(s, "{}{x:.digits$}", if i == 0 { "" } else { "," });
        }
        s.push(']');
    };
    list(&mut s, "force", &mut f.force.iter().copied(), 6);
    list(&mut s, "activation", &mut f.activation.iter().copied(), 6);
    list(&mut s, "strain", &mut f.strain.iter().copied(), 6);
    list(
        &mut s,
        "angle",
        &mut posture.iter().map(|q| q.to_degrees()),
        4,
    );
    list(&mut s, "torque", &mut f.torque.iter().copied(), 7);
    list(&mut s, "passive", &mut f.passive_torque.iter().copied(), 7);
    list(&mut s, "stop", &mut f.stop_torque.iter().copied(), 7);
    list(&mut s, "reserve", &mut f.reserve.iter().copied(), 7);
    list(
        &mut s,
        "body",
        &mut geometry.body.iter().map(|&x| f64::from(x)),
        7,
    );
    list(
        &mut s,
        "wrap",
        &mut geometry.wrap.iter().map(|&x| f64::from(x)),
        7,
    );
    list(
        &mut s,
        "site",
        &mut geometry.site.iter().map(|&x| f64::from(x)),
        7,
    );
    list(
        &mut s,
        "path",
        &mut geometry.path.iter().map(|&x| f64::from(x)),
        7,
    );
    // The camera's frame (fixed by the first frame), for a page made before any frame.
    if let Some(h) = &geometry.frame {
        let v = |x: &Vector3<f64>| format!("[{:.6},{:.6},{:.6}]", x.x, x.y, x.z);
        let _ = write!(
            s,
            ",\"up\":{},\"right\":{},\"palmar\":{},\"size\":{:.6}",
            v(&h.long),
            v(&h.across),
            v(&h.palmar),
            h.size
        );
    }
    s.push('}');
    s
}

/// The tables of a result folder the page reads, and whether each holds a value per muscle
/// (else per DoF). `passive_torques.sto`, `stop_torques.sto` and `settle_drift.sto` are
/// optional (result sets of a model without passive moments, stops or settling joints, or from
/// before them, have none: zeros then).
const RESULT_TABLES: [(&str, bool); 9] = [
    ("kinematics.sto", false),
    ("activations.sto", true),
    ("forces.sto", true),
    ("strains.sto", true),
    ("torques.sto", false),
    ("passive_torques.sto", false),
    ("stop_torques.sto", false),
    ("reserves.sto", false),
    ("settle_drift.sto", false),
];
/// The tables of [`RESULT_TABLES`] a result set may leave out.
const OPTIONAL_TABLES: [&str; 3] = [
    "passive_torques.sto",
    "stop_torques.sto",
    "settle_drift.sto",
];

/// A recorder filled from a result folder written by `manus simulate` (or one arm of `manus
/// transfer`), for `model`. The folder must match the model: every muscle and DoF of the model
/// a column of its tables, every table the same frames (and `expect_frames` of them, when the
/// caller's motion says how many). A mismatch is an input error naming the table and what does
/// not match; nothing is written.
pub fn from_results(
    dir: &Path,
    model: Arc<Model>,
    label: &str,
    expect_frames: Option<usize>,
) -> Result<Recorder, CommonError> {
    use crate::input::sto::TableRows;
    let bad = |file: &str, reason: String| CommonError::InvalidFile {
        path: dir.join(file),
        reason,
    };
    let open =
        |file: &str| -> Result<Option<TableRows<std::io::BufReader<std::fs::File>>>, CommonError> {
            let path = dir.join(file);
            match std::fs::File::open(&path) {
                Ok(f) => TableRows::sto(std::io::BufReader::new(f))
                    .map(Some)
                    .map_err(|e| bad(file, format!("not a manus result table: {e}"))),
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
                Err(source) => Err(CommonError::Read { path, source }),
            }
        };
    if !dir.is_dir() {
        return Err(CommonError::invalid_value(
            "--results",
            format!(
                "{} is not a folder; give the --out folder of `manus simulate`",
                dir.display()
            ),
        ));
    }
    // Frames: kinematics.sto's rows, counted first (the page's stride depends on it).
    let n_frames = {
        let mut t = open("kinematics.sto")?.ok_or_else(|| {
            bad(
                "kinematics.sto",
                "missing: this folder is not a manus result set (run `manus simulate --out DIR` first)".into(),
            )
        })?;
        let mut n = 0;
        while let Some(row) = t.next_row() {
            row.map_err(|e| bad("kinematics.sto", e.to_string()))?;
            n += 1;
        }
        n
    };
    if let Some(expected) = expect_frames {
        if expected != n_frames {
            return Err(bad(
                "kinematics.sto",
                format!(
                    "{n_frames} frames, but the motion has {expected}: these results are of another movement"
                ),
            ));
        }
    }
    // Each table and, per model muscle or DoF, its column.
    let mut tables = Vec::new();
    for (file, per_muscle) in RESULT_TABLES {
        let Some(t) = open(file)? else {
            if OPTIONAL_TABLES.contains(&file) {
                tables.push((file, None, Vec::new()));
                continue;
            }
            return Err(bad(
                file,
                "missing: this folder is not a complete manus result set".into(),
            ));
        };
        let names = if per_muscle {
            model.muscle_name()
        } else {
            model.joint_name()
        };
        let columns = &t.header().columns;
        let missing: Vec<&str> = names
            .iter()
            .filter(|n| !columns.contains(n))
            .map(String::as_str)
            .collect();
        if !missing.is_empty() {
            let extra: Vec<&str> = columns
                .iter()
                .filter(|c| !names.contains(c))
                .map(String::as_str)
                .collect();
            return Err(bad(
                file,
                format!(
                    "does not match the model `{}`: its {} {} are not columns of the table{}",
                    model.name(),
                    if per_muscle { "muscles" } else { "DoF" },
                    missing.join(", "),
                    if extra.is_empty() {
                        String::new()
                    } else {
                        format!(" (the table has {} instead)", extra.join(", "))
                    }
                ),
            ));
        }
        let index: Vec<usize> = names
            .iter()
            .map(|n| columns.iter().position(|c| c == n).unwrap_or(0))
            .collect();
        tables.push((file, Some(t), index));
    }
    let mut rec = Recorder::new(Arc::clone(&model), label, n_frames);
    let (nd, nm) = (model.n_dof(), model.n_muscles());
    let mut values: Vec<Vec<f64>> = RESULT_TABLES
        .iter()
        .map(|(_, m)| vec![0.0; if *m { nm } else { nd }])
        .collect();
    for k in 0..n_frames {
        let mut time = 0.0;
        for (i, (file, table, index)) in tables.iter_mut().enumerate() {
            let Some(t) = table else { continue };
            let row = match t.next_row() {
                Some(r) => r.map_err(|e| bad(file, e.to_string()))?,
                None => {
                    return Err(bad(
                        file,
                        format!("{k} frames, but kinematics.sto has {n_frames}"),
                    ))
                }
            };
            if i == 0 {
                time = row.time;
                if t.header().in_degrees {
                    for (v, &c) in values[0].iter_mut().zip(index.iter()) {
                        *v = row.values.get(c).copied().unwrap_or(f64::NAN).to_radians();
                    }
                    continue;
                }
            } else if (row.time - time).abs() > 1e-6 * time.abs().max(1.0) {
                return Err(bad(
                    file,
                    format!(
                        "frame {} is at {} s, but kinematics.sto's is at {time} s",
                        k + 1,
                        row.time
                    ),
                ));
            }
            for (v, &c) in values[i].iter_mut().zip(index.iter()) {
                let x = row.values.get(c).copied().unwrap_or(f64::NAN);
                if !x.is_finite() {
                    return Err(bad(
                        file,
                        format!("frame {}: a value is not a finite number", k + 1),
                    ));
                }
                *v = x;
            }
        }
        rec.push(FrameValues {
            time,
            q: &values[0],
            activation: &values[1],
            force: &values[2],
            strain: &values[3],
            torque: &values[4],
            passive: &values[5],
            stop: &values[6],
            reserve: &values[7],
            drift: &values[8],
        })
        .map_err(|e| bad("kinematics.sto", format!("frame {}: {e}", k + 1)))?;
    }
    for (file, table, _) in tables.iter_mut() {
        if let Some(t) = table {
            if let Some(extra) = t.next_row() {
                extra.map_err(|e| bad(file, e.to_string()))?;
                return Err(bad(
                    file,
                    format!("more frames than kinematics.sto's {n_frames}"),
                ));
            }
        }
    }
    Ok(rec)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn hand38() -> Arc<Model> {
        Arc::new(crate::anatomy::default_model())
    }

    #[test]
    fn every_wrap_between_two_sites_is_found_once() {
        let model = hand38();
        let g = Geometry::new(Arc::clone(&model));
        let wraps_in_paths: usize = model
            .branch_ids()
            .map(|k| {
                model
                    .branch_path(k)
                    .iter()
                    .filter(|n| matches!(n, PathNode::Wrap { .. }))
                    .count()
            })
            .sum();
        assert!(!g.wraps.is_empty());
        assert!(g.wraps.len() <= wraps_in_paths);
        for (k, nodes) in model.branch_ids().zip(&g.nodes) {
            assert_eq!(nodes.len(), model.branch_path(k).len());
        }
    }

    #[test]
    fn wrapped_lengths_and_contact_points_are_the_kinematics() {
        // The page draws segment + arc + segment; the wrapped length it is given must make the
        // branch's length what muscle_paths says, at seeded postures.
        let model = hand38();
        let mut g = Geometry::new(Arc::clone(&model));
        let mut seed = 7u64;
        for _ in 0..5 {
            let q = model.seeded_posture(&mut seed);
            g.pose(&q).unwrap();
            let lengths = g.branch_lengths();
            let site = g.data.site_xpos().to_vec();
            for (k, nodes) in g.nodes.iter().enumerate() {
                let mut total = 0.0;
                let mut prev: Option<Vector3<f64>> = None;
                for (i, &n) in nodes.iter().enumerate() {
                    if n >= 0 {
                        let p = site[n as usize];
                        if let Some(a) = prev {
                            total += (p - a).norm();
                        }
                        prev = Some(p);
                    } else {
                        let w = &g.wrap[7 * (-n - 1) as usize..][..7];
                        if w[6] >= 0.0 {
                            let o = g.origin;
                            let a = Vector3::new(w[0], w[1], w[2]).cast::<f64>() + o;
                            let b = Vector3::new(w[3], w[4], w[5]).cast::<f64>() + o;
                            let before = site[nodes[i - 1] as usize];
                            let after = site[nodes[i + 1] as usize];
                            // The segment before the wrap was counted to `before`; replace
                            // it by before -> a, arc, b -> after (after's segment is next).
                            total += (a - before).norm() + f64::from(w[6]) + (after - b).norm();
                            total -= (after - before).norm();
                        }
                    }
                }
                assert!(
                    (total - lengths[k]).abs() < 2e-6,
                    "branch {k}: {total} vs {}",
                    lengths[k]
                );
            }
        }
    }

    /// An OpenSim model imported from one of the fixtures.
    fn osim(file: &str) -> Arc<Model> {
        let path = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../fixtures/opensim")
            .join(file);
        let import = crate::anatomy::osim::import_file(&path).unwrap();
        Arc::new(crate::anatomy::compile(&import.spec).unwrap())
    }

    /// The polyline the page draws for each branch that wraps by OpenSim's rules, and the
    /// places of its moving sites, are the kinematics': the drawn length is the branch's length
    /// to the chords' shortening of each arc, it starts and ends at the branch's end sites,
    /// and every moving site is where its motion puts it.
    #[test]
    fn opensim_wrapped_paths_and_moving_sites_are_drawn_as_the_kinematics_has_them() {
        for file in ["arm26_moving.osim", "far_side_sphere.osim"] {
            let model = osim(file);
            let mut g = Geometry::new(Arc::clone(&model));
            assert!(!g.free.is_empty(), "{file}");
            let mut seed = 11u64;
            let (mut worst, mut wrapped) = (0.0f64, 0);
            for _ in 0..20 {
                let q = model.seeded_posture(&mut seed);
                g.pose(&q).unwrap();
                let lengths = g.branch_lengths();
                for &(k, offset, cap) in &g.free {
                    let slot = &g.path[offset..offset + 1 + 3 * cap];
                    let n = slot[0] as usize;
                    assert!(n >= 2 && n <= cap, "{file}: {n} points");
                    let point = |i: usize| {
                        Vector3::new(slot[1 + 3 * i], slot[2 + 3 * i], slot[3 + 3 * i])
                            .cast::<f64>()
                            + g.origin
                    };
                    let drawn: f64 = (1..n).map(|i| (point(i) - point(i - 1)).norm()).sum();
                    let ends = g.data.branch_points(k);
                    // f32 coordinates a few metres from the origin: ~1e-7 m.
                    assert!((point(0) - ends[0]).norm() < 1e-6);
                    assert!((point(n - 1) - ends[ends.len() - 1]).norm() < 1e-6);
                    let length = lengths[k.index()];
                    // 24 chords of an arc of angle theta are shorter than it by about
                    // theta^2 / (24 * 24^2) of it: under 0.1 % for a half turn. On an ellipsoid
                    // the drawn curve is not OpenSim's (module docs of `arc_points`), and may be
                    // longer or shorter by as much.
                    let ellipsoid = model.branch_wraps(k).iter().any(|w| {
                        matches!(
                            model.surface_shape()[w.surface.index()],
                            Shape::Ellipsoid { .. }
                        )
                    });
                    let above = if ellipsoid { 1e-3 * length } else { 0.0 };
                    assert!(
                        drawn <= length + above + 1e-6 && drawn >= length * (1.0 - 1e-3) - 1e-6,
                        "{file} branch {}: drawn {drawn} vs {length}",
                        k.index()
                    );
                    worst = worst.max((drawn - length).abs() / length);
                    if g.data.branch_point_wraps(k).1.iter().any(|&a| a > 0.0) {
                        wrapped += 1;
                    }
                }
                for (i, site) in g.moving.iter().enumerate() {
                    let m = model.site_motion()[site.index()].as_ref().unwrap();
                    let (p, _) = m.at(q[m.joint.index()]);
                    let drawn = Vector3::new(g.site[3 * i], g.site[3 * i + 1], g.site[3 * i + 2]);
                    assert!((drawn.cast::<f64>() - p).norm() < 1e-7, "{file}");
                }
            }
            assert!(wrapped > 5, "{file}: {wrapped} wrapped paths");
            assert!(worst < 1e-3, "{file}: {worst}");
        }
        // arm26_moving has its two moving points.
        assert_eq!(Geometry::new(osim("arm26_moving.osim")).moving.len(), 2);
    }

    #[test]
    fn a_long_run_is_decimated_to_the_page_limit() {
        let r = Recorder::new(hand38(), "x", 10 * MAX_VIEW_FRAMES + 1);
        assert_eq!(r.stride(), 11);
        assert!((10 * MAX_VIEW_FRAMES + 1).div_ceil(r.stride()) <= MAX_VIEW_FRAMES);
    }

    #[test]
    fn no_name_can_close_the_data_element() {
        let s = script_json(&vec!["</script><b>"]);
        assert!(!s.contains("</"));
        let back: Vec<String> = serde_json::from_str(&s).unwrap();
        assert_eq!(back, ["</script><b>"]);
    }
}
