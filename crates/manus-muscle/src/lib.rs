//! manus-muscle: the Hill-type muscle of the paper (Chalfoun et al., section 4), as pure
//! functions of a muscle's parameters and state.
//!
//! This crate knows nothing about geometry, models or solvers: it takes numbers (strain,
//! activation, shape constants) and returns numbers. The full forward/inverse model (eq. 4 with
//! derivatives, and the inverse for activation) is issue 5; what is here are the curves it is
//! built from, each with its source.

/// Constants of the muscle model shared by all muscles, each from the cited source.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MuscleConstants {
    /// Change of optimal fibre length with activation, l0(a) = l0 (gamma (1 - a) + 1);
    /// gamma = 0.15 (Lloyd & Besier 2003, paper eq. 6).
    pub gamma: f64,
    /// Passive force scale b1 = 0.03 (paper eq. 7, after Hill 1938 via Walter 1999).
    pub passive_b1: f64,
    /// Passive force exponent b2 = 7 (paper eq. 7).
    pub passive_b2: f64,
    /// Strain below which no active force is produced: -0.5, i.e. 0.5 l0 (Garner & Pandy 2003,
    /// as cited in the paper, section 4).
    pub strain_min: f64,
    /// Strain above which no active force is produced: 0.5, i.e. 1.5 l0 (same source).
    pub strain_max: f64,
}

impl MuscleConstants {
    /// The paper's values (section 4); see each field for its source.
    pub const PAPER: MuscleConstants = MuscleConstants {
        gamma: 0.15,
        passive_b1: 0.03,
        passive_b2: 7.0,
        strain_min: -0.5,
        strain_max: 0.5,
    };
}

/// The ia = 1 coefficient of Walter's force-length curve (paper eq. 5).
const WALTER_IA1: f64 = 2.727277;
/// Exponent coefficient of the ia < 1 branch (paper eq. 5).
const WALTER_K: f64 = 0.96343;
/// Denominator coefficient of the ia < 1 branch (paper eq. 5).
const WALTER_D: f64 = 0.35327;

/// Normalised active force-length curve f(eps) of Walter (1999), paper eq. 5, with no active
/// force outside `[strain_min, strain_max]`.
///
/// For ia < 1, f = exp(-[((eps+1)^(k (1 - 1/ia)) - 1) / (d (1 - ia))]^2). Written with
/// x = ln(1 + eps) and c = k (1 - 1/ia) = -k (1 - ia)/ia, the bracket is
/// expm1(c x) / (d (1 - ia)) = [expm1(c x) / (c x)] * (-k x / (d ia)), which has no cancellation
/// as ia -> 1 and tends to -(k/d) x. The paper's ia = 1 branch uses 2.727277 for k/d
/// where k/d = 2.727177 from the rounded k and d: the coefficients differ by 3.7e-5 relative
/// (f by at most 1.5e-4 relative over the operating range), the paper's rounding, kept as
/// published.
pub fn active_force_length(strain: f64, ia: f64, c: &MuscleConstants) -> f64 {
    if !(c.strain_min..=c.strain_max).contains(&strain) {
        return 0.0;
    }
    let x = strain.ln_1p();
    let bracket = if ia >= 1.0 {
        WALTER_IA1 * x
    } else {
        let cx = -WALTER_K * (1.0 - ia) / ia * x;
        // expm1(y)/y -> 1 as y -> 0.
        let ratio = if cx.abs() < 1e-12 {
            1.0 + 0.5 * cx
        } else {
            cx.exp_m1() / cx
        };
        ratio * (-WALTER_K * x / (WALTER_D * ia))
    };
    (-bracket * bracket).exp()
}

/// Normalised passive force f_p(eps) = b1 e^(b2 eps) - b1 (paper eq. 7), clamped to zero for
/// eps < 0. The formula is negative there, and a slack fibre does not push: the clamp is a
/// deliberate deviation from the formula.
pub fn passive_force_length(strain: f64, c: &MuscleConstants) -> f64 {
    if strain <= 0.0 {
        0.0
    } else {
        c.passive_b1 * (c.passive_b2 * strain).exp_m1()
    }
}

/// Activation-dependent optimal fibre length l0(a) = l0 (gamma (1 - a) + 1) (paper eq. 6,
/// Lloyd & Besier 2003): 15% longer at rest than at full activation.
pub fn optimal_fiber_length_at(l0: f64, activation: f64, c: &MuscleConstants) -> f64 {
    l0 * (c.gamma * (1.0 - activation) + 1.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    const C: MuscleConstants = MuscleConstants::PAPER;

    #[test]
    fn active_curve_peaks_at_optimal_length() {
        for ia in [0.3, 0.6, 0.9, 1.0] {
            assert_eq!(active_force_length(0.0, ia, &C), 1.0);
            assert!(active_force_length(0.2, ia, &C) < 1.0);
            assert!(active_force_length(-0.2, ia, &C) < 1.0);
        }
    }

    #[test]
    fn no_active_force_outside_the_operating_range() {
        assert_eq!(active_force_length(0.5001, 0.6, &C), 0.0);
        assert_eq!(active_force_length(-0.5001, 1.0, &C), 0.0);
        assert!(active_force_length(0.5, 0.6, &C) > 0.0);
    }

    #[test]
    fn ia_below_one_tends_to_the_ia_one_branch() {
        // As ia -> 1 the ia < 1 branch tends to exp(-[(k/d) ln(1+eps)]^2); the paper's ia = 1
        // constant differs from k/d by its rounding (4e-5 relative), which bounds the gap.
        for eps in [-0.4, -0.1, 0.15, 0.45] {
            let x: f64 = f64::ln_1p(eps);
            let limit = (-(WALTER_K / WALTER_D * x).powi(2)).exp();
            let near = active_force_length(eps, 1.0 - 1e-13, &C);
            assert!((near - limit).abs() < 1e-9, "eps {eps}: {near} vs {limit}");
            // The ia = 1 branch differs only by its coefficient: ln(limit / f1) is exactly
            // x^2 (2.727277^2 - (k/d)^2).
            let one = active_force_length(eps, 1.0, &C);
            let gap = x * x * (WALTER_IA1.powi(2) - (WALTER_K / WALTER_D).powi(2));
            assert!(((limit / one).ln() - gap).abs() < 1e-12, "eps {eps}");
        }
    }

    #[test]
    fn ia_one_branch_matches_the_paper_formula() {
        let eps: f64 = 0.3;
        let expected = (-(2.727277 * eps.ln_1p()).powi(2)).exp();
        assert_eq!(active_force_length(eps, 1.0, &C), expected);
    }

    #[test]
    fn ia_below_one_matches_the_paper_formula_directly() {
        // Away from ia = 1 there is no cancellation, so the formula as written is a reference.
        let (eps, ia): (f64, f64) = (0.2, 0.5);
        let b = ((eps + 1.0).powf(0.96343 * (1.0 - 1.0 / ia)) - 1.0) / (0.35327 * (1.0 - ia));
        let expected = (-b * b).exp();
        assert!((active_force_length(eps, ia, &C) - expected).abs() < 1e-14);
    }

    #[test]
    fn passive_force_is_the_paper_exponential_and_zero_when_slack() {
        assert_eq!(passive_force_length(-0.3, &C), 0.0);
        assert_eq!(passive_force_length(0.0, &C), 0.0);
        let eps: f64 = 0.2;
        let expected = 0.03 * (7.0 * eps).exp() - 0.03;
        assert!((passive_force_length(eps, &C) - expected).abs() < 1e-15);
    }

    #[test]
    fn optimal_length_shortens_with_activation() {
        assert!((optimal_fiber_length_at(0.1, 0.0, &C) - 0.115).abs() < 1e-15);
        assert_eq!(optimal_fiber_length_at(0.1, 1.0, &C), 0.1);
    }
}
