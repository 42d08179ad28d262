//! The musculotendon unit of the paper's eq. 4: forward (force and its derivatives from
//! activation and length) and inverse (activation from force and length).

use crate::curves::{active_force_length, optimal_fiber_length_at, passive_force_length};
use crate::MuscleConstants;

/// One muscle's parameters. No `Default`: every number comes from a model with a source.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MuscleParams {
    /// Maximum isometric force F_max [N].
    pub f_max: f64,
    /// Optimal fibre length at full activation, l0 [m].
    pub optimal_fiber_length: f64,
    /// Tendon slack length [m]; the tendon is rigid (paper, section 4).
    pub tendon_slack_length: f64,
    /// Pennation angle at optimal fibre length alpha0 [rad] (0 in the paper).
    pub pennation: f64,
    /// Walter (1999) force-length constant, 0 < ia <= 1.
    pub ia: f64,
}

/// The muscle at one activation and length, with analytic derivatives.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MuscleState {
    /// Tendon force F [N].
    pub force: f64,
    /// dF/da at fixed musculotendon length (through f, and through eps via l0(a)) [N].
    pub d_force_d_activation: f64,
    /// dF/dL_MT at fixed activation [N/m].
    pub d_force_d_length: f64,
    /// dF/da at fixed strain [N] (= F_max f(eps) cos(alpha)).
    pub d_force_d_activation_at_strain: f64,
    /// dF/deps at fixed activation [N].
    pub d_force_d_strain: f64,
    /// Fibre strain eps = (l - l0(a)) / l0(a).
    pub strain: f64,
    /// Fibre length l [m].
    pub fiber_length: f64,
    /// cos(alpha): the projection of fibre force onto the tendon (1 without pennation).
    pub cos_pennation: f64,
    /// Active part F_max a f(eps) cos(alpha) [N].
    pub active_force: f64,
    /// Passive part F_max f_p(eps) cos(alpha) [N].
    pub passive_force: f64,
}

impl MuscleParams {
    /// Fibre length and cos(alpha) at musculotendon length `l_mt` [m], and d l / d L_MT.
    ///
    /// Rigid tendon: the fibres span `l_mt - tendon_slack_length` along the tendon. With a
    /// pennation angle, the standard constant-thickness projection (Zajac 1989) keeps the
    /// muscle's height h = l0 sin(alpha0) fixed, so l = sqrt(h^2 + (L_MT - L_ts)^2) and
    /// cos(alpha) = (L_MT - L_ts) / l. Without pennation l = L_MT - L_ts exactly (the paper).
    /// A slack or inverted tendon (L_MT <= L_ts) gives l = 0 (no force).
    pub fn fiber_geometry(&self, l_mt: f64) -> (f64, f64, f64) {
        let along = l_mt - self.tendon_slack_length;
        if along <= 0.0 {
            return (0.0, 1.0, 0.0);
        }
        if self.pennation == 0.0 {
            return (along, 1.0, 1.0);
        }
        let h = self.optimal_fiber_length * self.pennation.sin();
        let l = along.hypot(h);
        (l, along / l, along / l)
    }

    /// The tendon slack length [m] that puts the fibre at `strain` at musculotendon length
    /// `l_mt` [m] at full activation (where the optimal fibre length is l0): the inverse of
    /// [`MuscleParams::fiber_geometry`], used to tension a transferred tendon. `None` when no
    /// positive tendon does it: the fibre would not fit in `l_mt`, or (with pennation) it would
    /// be shorter than the muscle's height l0 sin(alpha0).
    pub fn tendon_slack_for_strain(&self, l_mt: f64, strain: f64) -> Option<f64> {
        let l = self.optimal_fiber_length * (1.0 + strain);
        let along = if self.pennation == 0.0 {
            l
        } else {
            let h = self.optimal_fiber_length * self.pennation.sin();
            if l <= h {
                return None;
            }
            (l * l - h * h).sqrt()
        };
        let lts = l_mt - along;
        (lts > 0.0 && lts.is_finite()).then_some(lts)
    }

    /// Force, strain and derivatives at activation `a` in [0, 1] and length `l_mt` [m]
    /// (paper eq. 4, with eq. 5-7 for the curves and eq. 6 for l0(a)).
    pub fn state(&self, a: f64, l_mt: f64, c: &MuscleConstants) -> MuscleState {
        let (l, cos, dl_dlmt) = self.fiber_geometry(l_mt);
        let l0a = optimal_fiber_length_at(self.optimal_fiber_length, a, c);
        let strain = l / l0a - 1.0;
        let (f, df) = active_force_length(strain, self.ia, c);
        let (fp, dfp) = passive_force_length(strain, c);
        let fm = self.f_max;
        // d eps / d a = -l / l0(a)^2 * d l0/da, with d l0/da = -gamma l0.
        let deps_da = l * c.gamma * self.optimal_fiber_length / (l0a * l0a);
        let deps_dl = dl_dlmt / l0a;
        // d cos(alpha) / d L_MT = sin^2(alpha) / l (0 without pennation or when slack).
        let dcos_dl = if l > 0.0 { (1.0 - cos * cos) / l } else { 0.0 };
        let fiber = a * f + fp;
        let d_fiber_d_strain = a * df + dfp;
        MuscleState {
            force: fm * fiber * cos,
            d_force_d_activation: fm * cos * (f + d_fiber_d_strain * deps_da),
            d_force_d_length: fm * (d_fiber_d_strain * deps_dl * cos + fiber * dcos_dl),
            d_force_d_activation_at_strain: fm * f * cos,
            d_force_d_strain: fm * d_fiber_d_strain * cos,
            strain,
            fiber_length: l,
            cos_pennation: cos,
            active_force: fm * a * f * cos,
            passive_force: fm * fp * cos,
        }
    }

    /// Whether F(a) is non-decreasing in a at length `l_mt`: true for ia >= [`MONOTONE_IA`]
    /// while the strain at a = 1 is inside the operating range.
    fn monotone_in_activation(&self, l_mt: f64, c: &MuscleConstants) -> bool {
        self.ia >= MONOTONE_IA && self.monotone_at_full(&self.state(1.0, l_mt, c), c)
    }

    /// [`MuscleParams::monotone_in_activation`] from the state at a = 1.
    fn monotone_at_full(&self, full: &MuscleState, c: &MuscleConstants) -> bool {
        self.ia >= MONOTONE_IA && full.strain <= c.strain_max
    }

    /// Force range at length `l_mt`: (passive floor at a = 0, the largest force any activation
    /// gives) [N]. The largest is F(a = 1) wherever F is monotone in a; for narrow curves
    /// (ia < 0.5) or beyond the operating range it is found by a scan over a and a
    /// golden-section refinement.
    pub fn capacity(&self, l_mt: f64, c: &MuscleConstants) -> (f64, f64) {
        let floor = self.state(0.0, l_mt, c).force;
        let full = self.state(1.0, l_mt, c);
        if self.monotone_at_full(&full, c) {
            return (floor, full.force);
        }
        (floor, self.peak(l_mt, c).1)
    }

    /// (activation, force) of the largest force over a in [0, 1] at `l_mt`.
    fn peak(&self, l_mt: f64, c: &MuscleConstants) -> (f64, f64) {
        let force = |a: f64| self.state(a, l_mt, c).force;
        let (mut best_a, mut best_f) = (0.0, force(0.0));
        for k in 1..=SCAN_POINTS {
            let a = k as f64 / SCAN_POINTS as f64;
            let f = force(a);
            if f > best_f {
                (best_a, best_f) = (a, f);
            }
        }
        // Golden section around the best grid point (the force is unimodal at that scale).
        let step = 1.0 / SCAN_POINTS as f64;
        let (mut lo, mut hi) = ((best_a - step).max(0.0), (best_a + step).min(1.0));
        let g = 0.5 * (5f64.sqrt() - 1.0);
        for _ in 0..40 {
            let (x1, x2) = (hi - g * (hi - lo), lo + g * (hi - lo));
            if force(x1) >= force(x2) {
                hi = x2;
            } else {
                lo = x1;
            }
        }
        let a = 0.5 * (lo + hi);
        let f = force(a);
        if f > best_f {
            (a, f)
        } else {
            (best_a, best_f)
        }
    }

    /// The activation that produces tendon force `force` at length `l_mt`, or the bound that
    /// stops it. Never NaN, and a bounded number of force evaluations.
    ///
    /// Between F(0) and F(1) the root is bracketed by [0, 1]; a safeguarded Newton iteration
    /// (Newton steps with the analytic dF/da, bisection whenever a step leaves the current
    /// bracket) converges on it. Where F(a) is monotone (ia >= 0.5, strain inside the operating
    /// range) this is the only solution. Otherwise (narrow curves, ia < 0.5, where lowering a
    /// lengthens l0(a) and moves the peak; or a strain beyond the operating range at high a) a
    /// force above F(1) may still be reachable at a lower activation: a scan over a finds the
    /// first bracket, so the smallest such activation (to the scan's resolution) is returned.
    /// Where the strain crosses the end of the operating range as a changes, F jumps (the active
    /// force stops): a force inside the jump has no exact solution, and the status says so.
    pub fn activation_for(&self, force: f64, l_mt: f64, c: &MuscleConstants) -> InverseStatus {
        self.inverse(force, l_mt, c, None).0
    }

    /// [`MuscleParams::activation_for`] together with the muscle's state at the activation it
    /// returns ([`InverseStatus::closest_activation`]), without evaluating that state twice.
    pub fn activation_state_for(
        &self,
        force: f64,
        l_mt: f64,
        c: &MuscleConstants,
    ) -> (InverseStatus, MuscleState) {
        self.activation_state_near(force, l_mt, c, None)
    }

    /// [`MuscleParams::activation_state_for`] with the Newton iteration started at `guess`
    /// (e.g. the previous frame's activation) where it lies inside the bracket, instead of at
    /// the bracket's linear interpolation. The answer is the same to the inverse's tolerance
    /// (1e-12 F_max); only the number of iterations changes.
    pub fn activation_state_near(
        &self,
        force: f64,
        l_mt: f64,
        c: &MuscleConstants,
        guess: Option<f64>,
    ) -> (InverseStatus, MuscleState) {
        let (status, state) = self.inverse(force, l_mt, c, guess);
        let state = state.unwrap_or_else(|| self.state(status.closest_activation(), l_mt, c));
        (status, state)
    }

    /// The inverse, with the state at the solution when the bracketed solve found it.
    fn inverse(
        &self,
        force: f64,
        l_mt: f64,
        c: &MuscleConstants,
        guess: Option<f64>,
    ) -> (InverseStatus, Option<MuscleState>) {
        if !force.is_finite() || !l_mt.is_finite() {
            return (InverseStatus::InvalidInput, None);
        }
        // Forces within this of a target are equal (N; rounding of F_max-sized sums).
        let tol = 1e-12 * self.f_max.max(1.0);
        if let Some(found) = self.newton_from_guess(force, l_mt, c, guess, tol) {
            return found;
        }
        let at = |a: f64| self.state(a, l_mt, c).force;
        let floor = at(0.0);
        if force < floor - tol {
            return (InverseStatus::BelowPassiveFloor { floor }, None);
        }
        if force <= floor + tol {
            let status = InverseStatus::Solved {
                activation: 0.0,
                iterations: 1,
            };
            return (status, None);
        }
        let top = at(1.0);
        if force <= top + tol {
            return self.solve_bracketed(force, l_mt, c, [(0.0, floor), (1.0, top)], 2, guess);
        }
        if self.monotone_in_activation(l_mt, c) {
            return (InverseStatus::AboveMaximum { ceiling: top }, None);
        }
        // Not monotone: the first grid interval where F reaches the force brackets it.
        let mut prev = (0.0, floor);
        for k in 1..=SCAN_POINTS {
            let a = k as f64 / SCAN_POINTS as f64;
            let f = at(a);
            if f >= force {
                return self.solve_bracketed(force, l_mt, c, [prev, (a, f)], 2 + k, None);
            }
            prev = (a, f);
        }
        let (a_peak, ceiling) = self.peak(l_mt, c);
        if ceiling >= force {
            let lo = (a_peak - 1.0 / SCAN_POINTS as f64).max(0.0);
            let bracket = ((lo, at(lo)), (a_peak, ceiling));
            return self.solve_bracketed(
                force,
                l_mt,
                c,
                [bracket.0, bracket.1],
                3 + SCAN_POINTS,
                None,
            );
        }
        (InverseStatus::AboveMaximum { ceiling }, None)
    }

    /// The warm path: where F is monotone in a (so a root in [0, 1] is the only one), up to
    /// [`GUESS_NEWTON`] plain Newton steps from the caller's previous activation. `None` (the
    /// bracketed path decides) if there is no guess, F is not known to be monotone, or a step
    /// leaves [0, 1] or meets a flat F. On a smooth movement the guess is a frame away and one
    /// or two evaluations suffice, where the bracketed path also evaluates F(0) and F(1).
    fn newton_from_guess(
        &self,
        force: f64,
        l_mt: f64,
        c: &MuscleConstants,
        guess: Option<f64>,
        tol: f64,
    ) -> Option<(InverseStatus, Option<MuscleState>)> {
        let mut a = guess.filter(|g| (0.0..=1.0).contains(g))?;
        // monotone_in_activation without evaluating the curves: the strain at a = 1 is l/l0 - 1.
        let (l, _, _) = self.fiber_geometry(l_mt);
        if self.ia < MONOTONE_IA || l / self.optimal_fiber_length - 1.0 > c.strain_max {
            return None;
        }
        for k in 1..=GUESS_NEWTON {
            let s = self.state(a, l_mt, c);
            let r = s.force - force;
            if r.abs() <= tol {
                let status = InverseStatus::Solved {
                    activation: a,
                    iterations: k,
                };
                return Some((status, Some(s)));
            }
            let next = a - r / s.d_force_d_activation;
            if !(s.d_force_d_activation > 0.0 && (0.0..=1.0).contains(&next)) {
                return None;
            }
            a = next;
        }
        None
    }

    /// Safeguarded Newton for F(a) = force on [lo, hi] with F(lo) <= force <= F(hi); the
    /// bracket's ends come with their forces, (a, F(a)), which the caller has already computed.
    fn solve_bracketed(
        &self,
        force: f64,
        l_mt: f64,
        c: &MuscleConstants,
        bracket: [(f64, f64); 2],
        used: usize,
        guess: Option<f64>,
    ) -> (InverseStatus, Option<MuscleState>) {
        let [(mut lo, f_lo), (mut hi, f_hi)] = bracket;
        let tol = 1e-12 * self.f_max.max(1.0);
        let mut a = 0.5 * (lo + hi);
        if let Some(g) = guess.filter(|g| *g > lo && *g < hi) {
            // A warm start (the caller's previous answer, usually one frame away).
            a = g;
        } else if f_hi > f_lo {
            // Start from the linear interpolation between the bracket's ends.
            a = (lo + (hi - lo) * (force - f_lo) / (f_hi - f_lo)).clamp(lo, hi);
        }
        let mut r = f64::NAN;
        for k in 1..=INVERSE_MAX_ITER {
            let s = self.state(a, l_mt, c);
            r = s.force - force;
            if r.abs() <= tol {
                let status = InverseStatus::Solved {
                    activation: a,
                    iterations: used + k,
                };
                return (status, Some(s));
            }
            if r < 0.0 {
                lo = a;
            } else {
                hi = a;
            }
            if hi - lo <= 1e-15 {
                break;
            }
            let newton = a - r / s.d_force_d_activation;
            a = if s.d_force_d_activation > 0.0 && newton > lo && newton < hi {
                newton
            } else {
                0.5 * (lo + hi)
            };
        }
        let status = InverseStatus::NoExactSolution {
            activation: a,
            residual: r,
        };
        (status, None)
    }
}

/// Walter's ia at and above which F(a) is non-decreasing in a at every length whose strain at
/// a = 1 is inside the operating range. Checked on a 400 x 400 grid of (strain at a = 1 in
/// [-0.9, 0.5], a in [0, 1]): the least slope is 0 for ia >= 0.48 and negative (-0.027 F_max)
/// at ia = 0.45. The property tests check it on random muscles.
pub const MONOTONE_IA: f64 = 0.5;

/// Newton steps the warm path of the inverse takes from a previous activation before leaving
/// the answer to the bracketed solve (quadratic convergence from a frame away: 2-3 suffice).
pub const GUESS_NEWTON: usize = 4;

/// Grid points of the activation scan for muscles that are not monotone in activation.
const SCAN_POINTS: usize = 64;

/// Most iterations of the bracketed solve in [`MuscleParams::activation_for`] (bisection alone
/// halves the bracket to 1e-15 in 50); a scan adds at most 65 + 82 force evaluations.
pub const INVERSE_MAX_ITER: usize = 64;

/// Outcome of [`MuscleParams::activation_for`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum InverseStatus {
    /// F(activation) equals the force within 1e-12 F_max.
    Solved { activation: f64, iterations: usize },
    /// The force is below the passive force at a = 0 (the muscle is stretched): a = 0 is the
    /// closest, and `floor` is the least force the muscle can have at this length [N].
    BelowPassiveFloor { floor: f64 },
    /// The force is above F(a = 1) at this length [N].
    AboveMaximum { ceiling: f64 },
    /// The force lies in a jump of F(a) (the strain leaves the operating range as a changes):
    /// `activation` is at the jump, `residual` = F(activation) - force [N].
    NoExactSolution { activation: f64, residual: f64 },
    /// The force or the length is not a finite number.
    InvalidInput,
}

impl InverseStatus {
    /// The outcome's name without its numbers ("BelowPassiveFloor"), for tables and JSON.
    pub fn name(&self) -> &'static str {
        match self {
            InverseStatus::Solved { .. } => "Solved",
            InverseStatus::BelowPassiveFloor { .. } => "BelowPassiveFloor",
            InverseStatus::AboveMaximum { .. } => "AboveMaximum",
            InverseStatus::NoExactSolution { .. } => "NoExactSolution",
            InverseStatus::InvalidInput => "InvalidInput",
        }
    }

    /// The activation this outcome stands for: the solution, or the nearest end of [0, 1] when
    /// there is none (0 below the passive floor or for invalid input, 1 above the maximum).
    pub fn closest_activation(&self) -> f64 {
        match *self {
            InverseStatus::Solved { activation, .. }
            | InverseStatus::NoExactSolution { activation, .. } => activation,
            InverseStatus::BelowPassiveFloor { .. } | InverseStatus::InvalidInput => 0.0,
            InverseStatus::AboveMaximum { .. } => 1.0,
        }
    }
}
