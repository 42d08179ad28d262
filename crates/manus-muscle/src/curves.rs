//! The normalised curves of the paper's muscle (section 4), with their derivatives.

use crate::MuscleConstants;

/// The ia = 1 coefficient of Walter's force-length curve (paper eq. 5).
pub(crate) const WALTER_IA1: f64 = 2.727277;
/// Exponent coefficient of the ia < 1 branch (paper eq. 5).
pub(crate) const WALTER_K: f64 = 0.96343;
/// Denominator coefficient of the ia < 1 branch (paper eq. 5).
pub(crate) const WALTER_D: f64 = 0.35327;

/// The bracket B of f = exp(-B^2) and dB/deps, for eps > -1.
///
/// For ia < 1, B = ((eps+1)^(k (1 - 1/ia)) - 1) / (d (1 - ia)). Written with x = ln(1 + eps) and
/// c = k (1 - 1/ia) = -k (1 - ia)/ia, B = expm1(c x) / (d (1 - ia)) = [expm1(c x) / (c x)] *
/// (-k x / (d ia)), which has no cancellation as ia -> 1 and tends to -(k/d) x; and
/// dB/deps = c e^(c x) / (d (1 - ia) (1 + eps)) = -k e^(c x) / (d ia (1 + eps)).
fn walter_bracket(strain: f64, ia: f64) -> (f64, f64) {
    let x = strain.ln_1p();
    if ia >= 1.0 {
        return (WALTER_IA1 * x, WALTER_IA1 / (1.0 + strain));
    }
    let cx = -WALTER_K * (1.0 - ia) / ia * x;
    // expm1(y)/y -> 1 + y/2 as y -> 0.
    let ratio = if cx.abs() < 1e-12 {
        1.0 + 0.5 * cx
    } else {
        cx.exp_m1() / cx
    };
    let bracket = ratio * (-WALTER_K * x / (WALTER_D * ia));
    let slope = -WALTER_K * cx.exp() / (WALTER_D * ia * (1.0 + strain));
    (bracket, slope)
}

/// Normalised active force-length curve f(eps) of Walter (1999), paper eq. 5, and df/deps;
/// no active force outside `[strain_min, strain_max]` (Garner & Pandy 2003).
///
/// The paper's ia = 1 branch uses 2.727277 for k/d, where k/d = 2.727177 from the rounded k and
/// d: the coefficients differ by 3.7e-5 relative (f by at most 1.5e-4 relative over the
/// operating range), the paper's rounding, kept as published. f is discontinuous at the ends
/// of the operating range (f(+-0.5) is about 0.3), as the paper's model is.
pub fn active_force_length(strain: f64, ia: f64, c: &MuscleConstants) -> (f64, f64) {
    if !(c.strain_min..=c.strain_max).contains(&strain) {
        return (0.0, 0.0);
    }
    let (b, db) = walter_bracket(strain, ia);
    let f = (-b * b).exp();
    (f, -2.0 * b * db * f)
}

/// Normalised passive force f_p(eps) = b1 e^(b2 eps) - b1 (paper eq. 7) and its derivative,
/// clamped to zero for eps <= 0: the formula is negative there, and a slack fibre does not
/// push. The clamp is a deliberate deviation from the formula; it leaves a kink at eps = 0,
/// where the derivative returned is the left one (0).
pub fn passive_force_length(strain: f64, c: &MuscleConstants) -> (f64, f64) {
    if strain <= 0.0 {
        (0.0, 0.0)
    } else {
        let e = (c.passive_b2 * strain).exp();
        (c.passive_b1 * (e - 1.0), c.passive_b1 * c.passive_b2 * e)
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
    fn active_curve_is_one_at_optimal_length_and_within_zero_one() {
        for ia in [0.1, 0.3, 0.6, 0.9, 0.999, 1.0] {
            assert_eq!(active_force_length(0.0, ia, &C).0, 1.0);
            for k in -50..=50 {
                let f = active_force_length(k as f64 / 100.0, ia, &C).0;
                assert!((0.0..=1.0).contains(&f), "ia {ia} eps {k}: {f}");
            }
        }
    }

    #[test]
    fn no_active_force_outside_the_operating_range() {
        assert_eq!(active_force_length(0.5001, 0.6, &C), (0.0, 0.0));
        assert_eq!(active_force_length(-0.5001, 1.0, &C), (0.0, 0.0));
        assert!(active_force_length(0.5, 0.6, &C).0 > 0.0);
    }

    #[test]
    fn ia_below_one_tends_to_the_ia_one_branch() {
        // As ia -> 1 the ia < 1 branch tends to exp(-[(k/d) ln(1+eps)]^2) linearly in 1 - ia,
        // with no cancellation down to 1 - ia = 1e-12.
        for eps in [-0.4, -0.1, 0.15, 0.45] {
            let x: f64 = f64::ln_1p(eps);
            let limit = (-(WALTER_K / WALTER_D * x).powi(2)).exp();
            for k in 3..=12 {
                let gap = 10f64.powi(-k);
                let near = active_force_length(eps, 1.0 - gap, &C).0;
                // |df/dia| = 2 |B| f |dB/dia| <= 0.86 * 2.5 on the operating range (2|B|e^(-B^2)
                // <= 0.86; |dB/dia| <= (k/d)|x|(1 + k|x|/2) <= 2.5 for |x| <= ln 2).
                assert!(
                    (near - limit).abs() <= 5.0 * gap + 1e-15,
                    "eps {eps} gap {gap}"
                );
            }
            // The ia = 1 branch differs only by its coefficient: ln(limit / f1) is exactly
            // x^2 (2.727277^2 - (k/d)^2).
            let one = active_force_length(eps, 1.0, &C).0;
            let gap = x * x * (WALTER_IA1.powi(2) - (WALTER_K / WALTER_D).powi(2));
            assert!(((limit / one).ln() - gap).abs() < 1e-12, "eps {eps}");
        }
    }

    #[test]
    fn both_branches_match_the_paper_formula_as_written() {
        let eps: f64 = 0.3;
        let expected = (-(2.727277 * eps.ln_1p()).powi(2)).exp();
        assert_eq!(active_force_length(eps, 1.0, &C).0, expected);
        // Away from ia = 1 there is no cancellation, so the formula as written is a reference.
        let (eps, ia): (f64, f64) = (0.2, 0.5);
        let b = ((eps + 1.0).powf(0.96343 * (1.0 - 1.0 / ia)) - 1.0) / (0.35327 * (1.0 - ia));
        assert!((active_force_length(eps, ia, &C).0 - (-b * b).exp()).abs() < 1e-14);
    }

    #[test]
    fn passive_force_is_the_paper_exponential_zero_when_slack_and_increasing() {
        assert_eq!(passive_force_length(-0.3, &C), (0.0, 0.0));
        assert_eq!(passive_force_length(0.0, &C).0, 0.0);
        let eps: f64 = 0.2;
        let expected = 0.03 * (7.0 * eps).exp() - 0.03;
        assert!((passive_force_length(eps, &C).0 - expected).abs() < 1e-15);
        let mut last = 0.0;
        for k in 1..=60 {
            let fp = passive_force_length(k as f64 / 100.0, &C).0;
            assert!(fp > last);
            last = fp;
        }
    }

    #[test]
    fn optimal_length_shortens_with_activation() {
        assert!((optimal_fiber_length_at(0.1, 0.0, &C) - 0.115).abs() < 1e-15);
        assert_eq!(optimal_fiber_length_at(0.1, 1.0, &C), 0.1);
    }
}
