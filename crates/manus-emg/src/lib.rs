//! manus-emg: from surface EMG to activation.
//!
//! This crate knows nothing about models, kinematics or solvers: it maps signals to signals.
//! - [`EmgToActivation`]: the paper's EMG-to-activation model (eq. 3) and its inverse.
//! - [`filter`]: Butterworth design and zero-phase filtering (checked against scipy).
//! - [`process`]: recording checks (missing channels, NaN runs, saturation, sample rate), the
//!   processing chain (band-pass, rectification, envelope, normalisation), the
//!   electromechanical delay and resampling to frame times, from a RON [`process::ChannelMap`].
//! - [`metrics`]: Pearson r, RMSE, VAF, lag of maximum correlation, onset and offset, class
//!   means and rank agreement.
//! - [`synthetic`]: a documented sEMG generator with known activation, for round-trip tests.
//!
//! Reading files is the facade's job (`manus::emg`).

pub mod filter;
pub mod metrics;
pub mod process;
pub mod synthetic;

/// A shape factor outside the model's domain.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[error("EMG shape factor A = {0} is outside (-3, 0]; Lloyd & Besier 2003 constrain it there")]
pub struct InvalidShapeFactor(pub f64);

/// The non-linear EMG-to-activation map a = (e^(A u) - 1) / (e^A - 1) (paper eq. 3, Lloyd &
/// Besier 2003), with u the processed, normalised EMG in [0, 1].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EmgToActivation {
    shape: f64,
}

impl EmgToActivation {
    /// The paper's shape factor A = -1 (section 6.1): the mean of Lloyd & Besier's (2003) six
    /// subjects (-1.0105), rounded.
    pub const PAPER_SHAPE: f64 = -1.0;

    /// Checks -3 < A <= 0; A = 0 is the linear limit a = u.
    pub fn new(shape: f64) -> Result<Self, InvalidShapeFactor> {
        if shape > -3.0 && shape <= 0.0 {
            Ok(EmgToActivation { shape })
        } else {
            Err(InvalidShapeFactor(shape))
        }
    }

    pub fn shape(&self) -> f64 {
        self.shape
    }

    /// The excitation u that gives activation `a`: the inverse of [`EmgToActivation::activation`],
    /// u = ln(1 + a (e^A - 1)) / A, with ln_1p and expm1 so small |A| has no cancellation.
    pub fn excitation(&self, a: f64) -> f64 {
        let s = self.shape;
        if s == 0.0 {
            a
        } else {
            (a * s.exp_m1()).ln_1p() / s
        }
    }

    /// Activation for processed EMG `u`. Written with expm1, so small |A| has no cancellation
    /// and A = 0 gives exactly u.
    pub fn activation(&self, u: f64) -> f64 {
        let a = self.shape;
        if a == 0.0 {
            u
        } else {
            (a * u).exp_m1() / a.exp_m1()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_the_paper_formula_and_fixes_the_ends() {
        let m = EmgToActivation::new(EmgToActivation::PAPER_SHAPE).unwrap();
        assert_eq!(m.shape(), -1.0);
        let u: f64 = 0.3;
        let expected = ((-u).exp() - 1.0) / ((-1.0f64).exp() - 1.0);
        assert!((m.activation(u) - expected).abs() < 1e-15);
        assert_eq!(m.activation(0.0), 0.0);
        assert!((m.activation(1.0) - 1.0).abs() < 1e-15);
        // A < 0 lifts low EMG: a > u inside (0, 1).
        assert!(m.activation(0.3) > 0.3);
    }

    #[test]
    fn tends_to_linear_without_cancellation() {
        let m = EmgToActivation::new(-1e-12).unwrap();
        for u in [0.0, 0.1, 0.5, 0.9, 1.0] {
            assert!((m.activation(u) - u).abs() < 1e-12, "u {u}");
        }
        assert_eq!(EmgToActivation::new(0.0).unwrap().activation(0.37), 0.37);
    }

    #[test]
    fn rejects_shape_factors_outside_the_domain() {
        for a in [-3.0, -3.5, 0.1, f64::NAN] {
            assert!(EmgToActivation::new(a).is_err(), "A = {a}");
        }
    }
}
