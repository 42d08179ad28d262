//! Why a frame needs reserve torques, with a proof.
//!
//! The torques the muscles can make form a convex polytope S = {R F : lower <= F <= upper}.
//! When tau is outside S, its nearest point p in S gives the direction w = tau - p, and w
//! separates tau from S: for every s in S, w . s <= w . p, so w . tau - max_S w . s = |w|^2 > 0.
//! Any vector w with a positive margin
//!
//!   m(w) = w . tau - sum_i max(upper_i (R^T w)_i, lower_i (R^T w)_i)
//!
//! is a certificate (Farkas): if R F + r = tau with F within its bounds, then
//! w . r = w . tau - w . R F >= m(w), so |r|_2 >= m(w) / |w|_2 for every reserve torque r
//! whatever the solver. The margin is computed here by arithmetic from w alone, so the bound
//! holds however accurately the projection was solved.
//!
//! Two causes are told apart by projecting twice: onto S, and onto the cone
//! C = {R F : F >= lower} (no upper bounds: muscles of unlimited strength). A torque outside C
//! has a direction no muscle path can produce; more force would not help. A torque inside C but
//! outside S is beyond the muscles' capacity. The cone's direction is certified the same way,
//! with the upper bounds multiplied by [`STRONGER`].
//!
//! The projections are solved by clarabel (built per call: this is a diagnosis for the frames
//! that need reserves, not the per-frame path).

use crate::StaticProblem;
use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use nalgebra::{DMatrix, DVector};

/// How far a frame's torques are from what its muscles can make.
#[derive(Debug, Clone, PartialEq)]
pub struct Reach {
    /// |tau - p|_2 for p the nearest torque the muscles can make within their bounds [N m]: the
    /// smallest reserve torque (2-norm) that closes the gap. It is computed from forces within
    /// the bounds, so it is never below the true distance; with `certified_bound` it brackets
    /// it, whatever the solver's accuracy.
    pub distance: f64,
    /// The same distance to the muscles' cone without upper bounds [N m]: the part that no
    /// amount of muscle force removes, because the torque's direction is outside what the
    /// moment arms span with F >= lower.
    pub distance_unbounded: f64,
    /// Unit direction of the gap to the cone: no muscle pulls along it (w . r_i <= 0 for every
    /// muscle, to the solver's accuracy) while tau has a positive component along it (zero when
    /// tau is in the cone).
    pub direction_unbounded: DVector<f64>,
    /// m(w) / |w| for w = `direction_unbounded` with every upper bound multiplied by
    /// [`STRONGER`]: a lower bound on |r|_2 of any reserve torque even with muscles that much
    /// stronger, verified by arithmetic [N m]. (The cone's projection is harder for the solver
    /// than the bounded one, where nearly opposed muscles cancel with large forces;
    /// `distance_unbounded` can then overstate the gap, this bound cannot.)
    pub certified_bound_unbounded: f64,
    /// Unit direction (n_dof) of tau - p: the combination of DoF torques the muscles fall short
    /// in (zero when the frame is reachable).
    pub direction: DVector<f64>,
    /// m(w) / |w| for w = `direction`: a lower bound on |r|_2 of any reserve torque r with
    /// R F + r = tau and F within the bounds, verified by arithmetic [N m] (<= 0: no proof).
    pub certified_bound: f64,
}

/// What keeps a frame from being solved by the muscles alone.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ReachCause {
    /// The torques are within the muscles' reach.
    Reachable,
    /// Outside the moment arms' cone: muscles a thousand times stronger would still leave at
    /// least half the gap (proven).
    Geometry,
    /// Inside the cone but beyond the muscles' force bounds.
    Capacity,
}

impl ReachCause {
    /// The cause's name in tables and JSON ("geometry").
    pub fn name(self) -> &'static str {
        match self {
            ReachCause::Reachable => "reachable",
            ReachCause::Geometry => "geometry",
            ReachCause::Capacity => "capacity",
        }
    }
}

impl Reach {
    /// The cause, with `tolerance` [N m] for "reachable" (e.g. [`crate::RESERVE_THRESHOLD`]).
    /// Geometry when at least half the gap is proven to remain with muscles [`STRONGER`] times
    /// stronger (`certified_bound_unbounded`), capacity otherwise.
    pub fn cause(&self, tolerance: f64) -> ReachCause {
        if self.distance <= tolerance {
            ReachCause::Reachable
        } else if self.certified_bound_unbounded >= 0.5 * self.distance {
            ReachCause::Geometry
        } else {
            ReachCause::Capacity
        }
    }
}

/// How much stronger than their bounds the muscles are taken to be for
/// [`Reach::certified_bound_unbounded`].
pub const STRONGER: f64 = 1e3;

/// The margin m(w) / |w| of a candidate certificate `w` for problem `p` (see the module docs):
/// a positive value proves that every reserve torque closing `p` has 2-norm at least this.
pub fn certificate_bound(p: &StaticProblem, w: &DVector<f64>) -> f64 {
    scaled_certificate_bound(p, w, 1.0)
}

/// [`certificate_bound`] with every upper bound multiplied by `k` (>= 1).
pub fn scaled_certificate_bound(p: &StaticProblem, w: &DVector<f64>, k: f64) -> f64 {
    let norm = w.norm();
    if norm == 0.0 || !norm.is_finite() {
        return 0.0;
    }
    let rw = p.moment_arm.transpose() * w;
    let best: f64 = (0..p.n_muscles())
        .map(|i| (k * p.upper[i] * rw[i]).max(p.lower[i] * rw[i]))
        .sum();
    (w.dot(&p.torque) - best) / norm
}

/// Projects `p.torque` onto the muscles' torques (with and without upper bounds) and returns
/// the distances, the direction and its certified bound; `None` if `p` is invalid or clarabel
/// fails. `p.weight` and `p.reserve_cost` play no part.
pub fn reach(p: &StaticProblem) -> Option<Reach> {
    p.validate().ok()?;
    let (w, distance) = project(p, true)?;
    let (w_cone, distance_unbounded) = project(p, false)?;
    let unit = |w: DVector<f64>, d: f64| {
        if d > 0.0 {
            w / d
        } else {
            DVector::zeros(p.n_dof())
        }
    };
    let direction = unit(w, distance);
    let certified_bound = certificate_bound(p, &direction);
    let direction_unbounded = unit(w_cone, distance_unbounded);
    let certified_bound_unbounded = scaled_certificate_bound(p, &direction_unbounded, STRONGER);
    Some(Reach {
        distance,
        // The cone contains S, so its distance is never larger (up to solver accuracy).
        distance_unbounded: distance_unbounded.min(distance),
        direction_unbounded,
        certified_bound_unbounded,
        direction,
        certified_bound,
    })
}

/// min 1/2 |s|^2 subject to R diag(Fmax) x + s = tau, lower/Fmax <= x (<= upper/Fmax when
/// `bounded`); returns s = tau - R F and |s|.
fn project(p: &StaticProblem, bounded: bool) -> Option<(DVector<f64>, f64)> {
    let (m, n) = (p.n_dof(), p.n_muscles());
    let nvar = n + m;
    let rows_bounds = if bounded { 2 * n } else { n };
    let mut colptr = vec![0];
    let (mut rowval, mut nzval) = (Vec::new(), Vec::new());
    for i in 0..n {
        for j in 0..m {
            rowval.push(j);
            nzval.push(p.moment_arm[(j, i)] * p.force_scale[i]);
        }
        if bounded {
            rowval.push(m + i);
            nzval.push(1.0);
            rowval.push(m + n + i);
        } else {
            rowval.push(m + i);
        }
        nzval.push(-1.0);
        colptr.push(rowval.len());
    }
    for j in 0..m {
        rowval.push(j);
        nzval.push(1.0);
        colptr.push(rowval.len());
    }
    let a = CscMatrix::new(m + rows_bounds, nvar, colptr, rowval, nzval);
    let mut b: Vec<f64> = p.torque.iter().copied().collect();
    if bounded {
        b.extend((0..n).map(|i| p.upper[i] / p.force_scale[i]));
    }
    b.extend((0..n).map(|i| -p.lower[i] / p.force_scale[i]));
    // P = diag(0 (forces), 1e4 (gaps)), upper triangle: gaps in units of 10 mN m, so that a
    // hand's gaps (1-10 mN m) give clarabel an objective of order one. (With P = 1, 74 of the
    // 201 open-close frames stopped at AlmostSolved, overstating the gap by up to 0.6%.)
    let pm = CscMatrix::new(
        nvar,
        nvar,
        (0..=nvar).map(|k| k.saturating_sub(n)).collect(),
        (n..nvar).collect(),
        vec![1e4; m],
    );
    let q = vec![0.0; nvar];
    let cones = [
        SupportedConeT::ZeroConeT(m),
        SupportedConeT::NonnegativeConeT(rows_bounds),
    ];
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .tol_gap_abs(1e-14)
        .tol_gap_rel(1e-12)
        .tol_feas(1e-12)
        .max_iter(200)
        .build()
        .ok()?;
    let mut solver = DefaultSolver::new(&pm, &q, &a, &b, &cones, settings).ok()?;
    solver.solve();
    let sol = &solver.solution;
    if !matches!(
        sol.status,
        SolverStatus::Solved | SolverStatus::AlmostSolved | SolverStatus::InsufficientProgress
    ) {
        return None;
    }
    // The gap from the forces clipped into their bounds, so that it is exactly tau - R F for
    // admissible F whatever clarabel's feasibility tolerance.
    let force = DVector::from_iterator(
        n,
        (0..n).map(|i| {
            let f = sol.x[i] * p.force_scale[i];
            if bounded {
                f.clamp(p.lower[i], p.upper[i])
            } else {
                f.max(p.lower[i])
            }
        }),
    );
    let s = &p.torque - &p.moment_arm * force;
    if !s.iter().all(|v| v.is_finite()) {
        return None;
    }
    let d = s.norm();
    Some((s, d))
}

/// Per DoF, the largest torque each way [N m] the muscles could make with forces `force` [N]
/// (one per column of `moment_arm`, n_dof x n_muscles [m]), every muscle that turns the DoF that
/// way at its force at once: (sum max(0, r) F, sum max(0, -r) F). An upper bound on a single
/// joint's isometric strength (no other joint balanced, no antagonist), the "capacity" of the
/// model reports and the transfer study.
pub fn torque_capacity(moment_arm: &DMatrix<f64>, force: &[f64]) -> Vec<(f64, f64)> {
    (0..moment_arm.nrows())
        .map(|j| {
            let (mut pos, mut neg) = (0.0, 0.0);
            for (m, f) in force.iter().enumerate() {
                pos += moment_arm[(j, m)].max(0.0) * f;
                neg += (-moment_arm[(j, m)]).max(0.0) * f;
            }
            (pos, neg)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A flexor (+1 cm, 100 N) and an extensor (-2 cm, 50 N) of the first DoF, the extensor a
    /// flexor (+1 cm) of the second, and a flexor (+0.5 cm, 40 N) of the first alone: each
    /// direction sums the muscles that turn it that way.
    #[test]
    fn capacity_sums_the_muscles_that_turn_each_way() {
        let r = DMatrix::from_row_slice(2, 3, &[0.01, -0.02, 0.005, 0.0, 0.01, 0.0]);
        let cap = torque_capacity(&r, &[100.0, 50.0, 40.0]);
        let expected = [(1.2, 1.0), (0.5, 0.0)];
        for (c, e) in cap.iter().zip(&expected) {
            assert!(
                (c.0 - e.0).abs() < 1e-15 && (c.1 - e.1).abs() < 1e-15,
                "{cap:?}"
            );
        }
    }

    fn problem(r: &[f64], rows: usize, tau: &[f64], f_max: &[f64]) -> StaticProblem {
        let n = f_max.len();
        StaticProblem::paper(
            DMatrix::from_row_slice(rows, n, r),
            DVector::from_column_slice(tau),
            DVector::from_column_slice(f_max),
        )
        .unwrap()
    }

    /// One flexor (r = 0.01 m, 100 N: 1 N m of capacity) asked for 1.5 N m: the gap is 0.5 N m,
    /// inside the cone (capacity); asked for -1 N m: the gap is 1 N m outside it (geometry).
    #[test]
    fn one_muscle_on_one_joint_has_the_closed_form_distances() {
        let over = reach(&problem(&[0.01], 1, &[1.5], &[100.0])).unwrap();
        assert!((over.distance - 0.5).abs() < 1e-9, "{over:?}");
        assert!(over.distance_unbounded < 1e-9);
        assert!((over.certified_bound - 0.5).abs() < 1e-9);
        assert_eq!(over.cause(1e-6), ReachCause::Capacity);
        let against = reach(&problem(&[0.01], 1, &[-1.0], &[100.0])).unwrap();
        assert!((against.distance - 1.0).abs() < 1e-9);
        assert!((against.distance_unbounded - 1.0).abs() < 1e-9);
        assert!((against.direction[0] + 1.0).abs() < 1e-12);
        assert_eq!(against.cause(1e-6), ReachCause::Geometry);
    }

    /// A DoF no muscle crosses: the whole torque on it is the gap, in its direction.
    #[test]
    fn a_dof_no_muscle_crosses_is_the_gap() {
        let p = problem(&[0.02, 0.01, 0.0, 0.0], 2, &[0.5, 0.3], &[100.0, 50.0]);
        let r = reach(&p).unwrap();
        assert!((r.distance - 0.3).abs() < 1e-9, "{r:?}");
        assert!((r.direction[1] - 1.0).abs() < 1e-9);
        assert!((r.certified_bound - 0.3).abs() < 1e-9);
    }

    #[test]
    fn reachable_torques_have_no_gap_and_no_proof() {
        let p = problem(&[0.02, -0.01], 1, &[0.3], &[100.0, 50.0]);
        let r = reach(&p).unwrap();
        assert!(r.distance < 1e-9, "{r:?}");
        assert_eq!(r.cause(1e-6), ReachCause::Reachable);
        assert!(r.certified_bound <= 1e-9);
    }
}
