//! Synthetic surface EMG with a known activation, for round-trip tests of the processing.
//!
//! Model (documented so that the test's truth is explicit):
//! 1. activation a(t) -> neural excitation u(t) by inverting eq. 3 ([`EmgToActivation::excitation`]);
//! 2. u(t) modulates the amplitude of a carrier: seeded white Gaussian noise band-limited by an
//!    order-4 Butterworth band-pass (causal), scaled to unit RMS, so the signal's RMS is u(t)
//!    (amplitude-modulated band-limited noise, the classic sEMG model: e.g. Clancy & Hogan 1999,
//!    IEEE Trans Biomed Eng 46:730-739);
//! 3. independent white Gaussian measurement noise of RMS `measurement_noise` is added.
//!
//! The random numbers are splitmix64 with Box-Muller: reproducible from the seed on every platform.

use crate::filter::{butterworth, Band, DesignError};
use crate::EmgToActivation;

/// The generator's settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Generator {
    /// Sample rate [Hz].
    pub sample_rate: f64,
    /// The carrier's band [Hz] (the sEMG power band).
    pub band: (f64, f64),
    /// RMS of the additive measurement noise, in units of the signal at u = 1.
    pub measurement_noise: f64,
    pub seed: u64,
}

impl Default for Generator {
    fn default() -> Self {
        Generator {
            sample_rate: 2000.0,
            band: (30.0, 300.0),
            measurement_noise: 0.02,
            seed: 0x656d_6721,
        }
    }
}

struct Normal {
    state: u64,
    spare: Option<f64>,
}

impl Normal {
    fn uniform(&mut self) -> f64 {
        self.state = self.state.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.state;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        // (0, 1]: never 0, so the logarithm below is finite.
        (((z ^ (z >> 31)) >> 11) as f64 + 1.0) / (1u64 << 53) as f64
    }

    fn sample(&mut self) -> f64 {
        if let Some(s) = self.spare.take() {
            return s;
        }
        let (u1, u2) = (self.uniform(), self.uniform());
        let r = (-2.0 * u1.ln()).sqrt();
        let th = 2.0 * std::f64::consts::PI * u2;
        self.spare = Some(r * th.sin());
        r * th.cos()
    }
}

impl Generator {
    /// Raw sEMG for `activation` (one value per sample, in [0, 1]) with eq. 3's shape `eq3`.
    pub fn generate(
        &self,
        activation: &[f64],
        eq3: &EmgToActivation,
    ) -> Result<Vec<f64>, DesignError> {
        let bp = butterworth(
            4,
            Band::BandPass(self.band.0, self.band.1),
            self.sample_rate,
        )?;
        let mut rng = Normal {
            state: self.seed,
            spare: None,
        };
        // Warm the filter up on 0.5 s of noise so the carrier is stationary from sample 0.
        let warm = (0.5 * self.sample_rate) as usize;
        let white: Vec<f64> = (0..warm + activation.len()).map(|_| rng.sample()).collect();
        let mut state = vec![[0.0; 2]; bp.sections.len()];
        let carrier = bp.filter_with(&white, &mut state);
        let carrier = &carrier[warm..];
        let rms = (carrier.iter().map(|c| c * c).sum::<f64>() / carrier.len().max(1) as f64).sqrt();
        Ok(activation
            .iter()
            .zip(carrier)
            .map(|(&a, c)| {
                eq3.excitation(a.clamp(0.0, 1.0)) * c / rms + self.measurement_noise * rng.sample()
            })
            .collect())
    }
}
