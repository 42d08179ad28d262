//! Digital Butterworth filters as cascades of second-order sections, and zero-phase filtering.
//!
//! The design follows the textbook route that scipy.signal.butter takes, so the two agree to
//! rounding (the tests compare with scipy's numbers, committed in `tests/reference/`): analog
//! prototype poles on the unit circle, the low-, high- or band-pass transform at edge
//! frequencies pre-warped by 2 fs tan(pi f / fs), the bilinear transform, and the gain carried
//! through exactly (not renormalised). [`Sos::filtfilt`] is forward-backward filtering with odd
//! extension of the ends and steady-state initial conditions, as scipy.signal.sosfiltfilt does
//! by default.

use std::f64::consts::PI;

/// One second-order section, `[b0, b1, b2, a1, a2]` with a0 = 1:
/// H(z) = (b0 + b1 z^-1 + b2 z^-2) / (1 + a1 z^-1 + a2 z^-2).
pub type Section = [f64; 5];

/// A filter design that cannot be made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum DesignError {
    #[error("filter order {0} must be between 1 and 12")]
    Order(usize),
    #[error("cut-off {frequency} Hz must be inside (0, {nyquist}) Hz (the Nyquist frequency at this sample rate)")]
    Frequency { frequency: f64, nyquist: f64 },
    #[error("band-pass edges {low} and {high} Hz must satisfy low < high")]
    Band { low: f64, high: f64 },
    #[error("sample rate {0} Hz must be finite and positive")]
    SampleRate(f64),
}

/// What a filter passes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Band {
    LowPass(f64),
    HighPass(f64),
    /// Lower and upper edges [Hz].
    BandPass(f64, f64),
}

/// A cascade of second-order sections.
#[derive(Debug, Clone, PartialEq)]
pub struct Sos {
    pub sections: Vec<Section>,
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct C {
    re: f64,
    im: f64,
}

impl C {
    fn new(re: f64, im: f64) -> C {
        C { re, im }
    }
    fn add(self, o: C) -> C {
        C::new(self.re + o.re, self.im + o.im)
    }
    fn sub(self, o: C) -> C {
        C::new(self.re - o.re, self.im - o.im)
    }
    fn mul(self, o: C) -> C {
        C::new(
            self.re * o.re - self.im * o.im,
            self.re * o.im + self.im * o.re,
        )
    }
    fn scale(self, k: f64) -> C {
        C::new(self.re * k, self.im * k)
    }
    fn div(self, o: C) -> C {
        let d = o.re * o.re + o.im * o.im;
        C::new(
            (self.re * o.re + self.im * o.im) / d,
            (self.im * o.re - self.re * o.im) / d,
        )
    }
    fn sqrt(self) -> C {
        let r = self.re.hypot(self.im);
        let re = ((r + self.re) / 2.0).max(0.0).sqrt();
        let im = ((r - self.re) / 2.0).max(0.0).sqrt();
        C::new(re, if self.im < 0.0 { -im } else { im })
    }
}

/// An order-`order` Butterworth filter for signals sampled at `fs` Hz (a band-pass of order n
/// has 2n poles, as in scipy).
pub fn butterworth(order: usize, band: Band, fs: f64) -> Result<Sos, DesignError> {
    if !(1..=12).contains(&order) {
        return Err(DesignError::Order(order));
    }
    if !(fs.is_finite() && fs > 0.0) {
        return Err(DesignError::SampleRate(fs));
    }
    let nyquist = fs / 2.0;
    let check = |f: f64| {
        if f.is_finite() && f > 0.0 && f < nyquist {
            Ok(f)
        } else {
            Err(DesignError::Frequency {
                frequency: f,
                nyquist,
            })
        }
    };
    let warp = |f: f64| 2.0 * fs * (PI * f / fs).tan();
    // Analog prototype: poles exp(i pi (2k + n + 1) / (2n)), no zeros, gain 1.
    let n = order as f64;
    let proto: Vec<C> = (0..order)
        .map(|k| {
            let theta = PI * (2.0 * k as f64 + n + 1.0) / (2.0 * n);
            C::new(theta.cos(), theta.sin())
        })
        .collect();
    // Analog zeros (None: at infinity), poles and gain after the band transform.
    let (zeros, poles, gain): (Vec<Option<C>>, Vec<C>, f64) = match band {
        Band::LowPass(f) => {
            let w = warp(check(f)?);
            (
                vec![None; order],
                proto.iter().map(|p| p.scale(w)).collect(),
                w.powi(order as i32),
            )
        }
        Band::HighPass(f) => {
            let w = warp(check(f)?);
            // s -> w / s: poles w / p, zeros at 0, gain real(prod(-z)/prod(-p)) = 1/prod(-p).
            let poles: Vec<C> = proto.iter().map(|p| C::new(w, 0.0).div(*p)).collect();
            let prod = proto
                .iter()
                .fold(C::new(1.0, 0.0), |acc, p| acc.mul(p.scale(-1.0)));
            (
                vec![Some(C::new(0.0, 0.0)); order],
                poles,
                C::new(1.0, 0.0).div(prod).re,
            )
        }
        Band::BandPass(lo, hi) => {
            let (lo, hi) = (check(lo)?, check(hi)?);
            if lo >= hi {
                return Err(DesignError::Band { low: lo, high: hi });
            }
            let (wl, wh) = (warp(lo), warp(hi));
            let bw = wh - wl;
            let w0 = (wl * wh).sqrt();
            // s -> (s^2 + w0^2) / (s bw): each prototype pole p gives the roots of
            // s^2 - p bw s + w0^2; n zeros at 0 (and n at infinity); gain bw^n.
            let mut poles = Vec::with_capacity(2 * order);
            for p in &proto {
                let half = p.scale(bw / 2.0);
                let disc = half.mul(half).sub(C::new(w0 * w0, 0.0)).sqrt();
                poles.push(half.add(disc));
                poles.push(half.sub(disc));
            }
            let mut zeros = vec![Some(C::new(0.0, 0.0)); order];
            zeros.extend(vec![None; order]);
            (zeros, poles, bw.powi(order as i32))
        }
    };
    // Bilinear transform z = (2 fs + s) / (2 fs - s); zeros at infinity go to z = -1.
    let fs2 = C::new(2.0 * fs, 0.0);
    let mut num = C::new(1.0, 0.0);
    let mut den = C::new(1.0, 0.0);
    let zd: Vec<C> = zeros
        .iter()
        .map(|z| match z {
            Some(z) => {
                num = num.mul(fs2.sub(*z));
                fs2.add(*z).div(fs2.sub(*z))
            }
            None => C::new(-1.0, 0.0),
        })
        .collect();
    let pd: Vec<C> = poles
        .iter()
        .map(|p| {
            den = den.mul(fs2.sub(*p));
            fs2.add(*p).div(fs2.sub(*p))
        })
        .collect();
    let k = gain * num.div(den).re;
    Ok(Sos {
        sections: pair_sections(&zd, &pd, k),
    })
}

/// Pairs complex-conjugate poles (upper half plane, and any real ones two by two) into
/// sections, each with two of the zeros (all real here: z = +-1), and the gain on the first.
fn pair_sections(zeros: &[C], poles: &[C], gain: f64) -> Vec<Section> {
    let mut upper: Vec<C> = poles.iter().copied().filter(|p| p.im > 1e-12).collect();
    let mut real: Vec<f64> = poles
        .iter()
        .filter(|p| p.im.abs() <= 1e-12)
        .map(|p| p.re)
        .collect();
    upper.sort_by(|a, b| a.re.total_cmp(&b.re));
    real.sort_by(f64::total_cmp);
    let mut dens: Vec<[f64; 2]> = upper
        .iter()
        .map(|p| [-2.0 * p.re, p.re * p.re + p.im * p.im])
        .collect();
    for pair in real.chunks(2) {
        dens.push(match pair {
            [a, b] => [-(a + b), a * b],
            [a] => [-a, 0.0],
            _ => unreachable!("chunks of two"),
        });
    }
    let mut zs: Vec<f64> = zeros.iter().map(|z| z.re).collect();
    zs.sort_by(f64::total_cmp);
    let n_sections = dens.len();
    let mut sections = Vec::with_capacity(n_sections);
    for (i, d) in dens.iter().enumerate() {
        // Two zeros per section where there are two, one (and b2 = 0) where only one is left.
        let take: Vec<f64> = zs
            .iter()
            .skip(2 * i)
            .take(if d[1] == 0.0 { 1 } else { 2 })
            .copied()
            .collect();
        let (b1, b2) = match take.as_slice() {
            [a, b] => (-(a + b), a * b),
            [a] => (-a, 0.0),
            _ => (0.0, 0.0),
        };
        let g = if i == 0 { gain } else { 1.0 };
        sections.push([g, g * b1, g * b2, d[0], d[1]]);
    }
    sections
}

impl Sos {
    /// The transfer function as polynomials in z^-1 (b, a), the product of the sections.
    pub fn to_ba(&self) -> (Vec<f64>, Vec<f64>) {
        let mut b = vec![1.0];
        let mut a = vec![1.0];
        for s in &self.sections {
            // A first-order section (b2 = a2 = 0) contributes degree 1.
            let first_order = s[2] == 0.0 && s[4] == 0.0;
            let k = if first_order { 2 } else { 3 };
            b = poly_mul(&b, &[s[0], s[1], s[2]][..k]);
            a = poly_mul(&a, &[1.0, s[3], s[4]][..k]);
        }
        (b, a)
    }

    /// |H| at frequency `f` [Hz] for sample rate `fs`.
    pub fn gain_at(&self, f: f64, fs: f64) -> f64 {
        let w = 2.0 * PI * f / fs;
        let z1 = C::new(w.cos(), -w.sin()); // z^-1
        let z2 = z1.mul(z1);
        let mut h = C::new(1.0, 0.0);
        for s in &self.sections {
            let num = C::new(s[0], 0.0).add(z1.scale(s[1])).add(z2.scale(s[2]));
            let den = C::new(1.0, 0.0).add(z1.scale(s[3])).add(z2.scale(s[4]));
            h = h.mul(num.div(den));
        }
        h.re.hypot(h.im)
    }

    /// Causal filtering (transposed direct form II per section) from the state `zi`
    /// (two values per section), which is updated in place.
    pub fn filter_with(&self, x: &[f64], zi: &mut [[f64; 2]]) -> Vec<f64> {
        let mut y = x.to_vec();
        for (s, z) in self.sections.iter().zip(zi.iter_mut()) {
            for v in y.iter_mut() {
                let input = *v;
                let out = s[0] * input + z[0];
                z[0] = s[1] * input - s[3] * out + z[1];
                z[1] = s[2] * input - s[4] * out;
                *v = out;
            }
        }
        y
    }

    /// Steady-state section states for a unit step (scipy's sosfilt_zi): filtering a constant
    /// c from `c * zi` gives c * H(1) from the first sample.
    pub fn steady_state(&self) -> Vec<[f64; 2]> {
        let mut scale = 1.0;
        self.sections
            .iter()
            .map(|s| {
                // (I - A^T) zi = b[1..] - a[1..] b0 for the 2-state companion form.
                let (b0, b1, b2, a1, a2) = (s[0], s[1], s[2], s[3], s[4]);
                let (r0, r1) = (b1 - a1 * b0, b2 - a2 * b0);
                // [[1 + a1, -1], [a2, 1]] zi = [r0, r1]
                let det = 1.0 + a1 + a2;
                let z0 = (r0 + r1) / det;
                let z1 = r1 - a2 * z0;
                let zi = [scale * z0, scale * z1];
                scale *= (b0 + b1 + b2) / (1.0 + a1 + a2);
                zi
            })
            .collect()
    }

    /// The default extension length at each end for [`Sos::filtfilt`] (scipy's padlen:
    /// 3 (2 n_sections + 1), less the sections whose b2 and a2 are both 0).
    pub fn pad_len(&self) -> usize {
        let zero_b = self.sections.iter().filter(|s| s[2] == 0.0).count();
        let zero_a = self.sections.iter().filter(|s| s[4] == 0.0).count();
        3 * (2 * self.sections.len() + 1 - zero_b.min(zero_a))
    }

    /// Zero-phase filtering: forward, then backward, over the signal extended at both ends by
    /// odd reflection (2 x[0] - x[k]) of [`Sos::pad_len`] samples, each pass starting from the
    /// steady state of its first sample. The result has no phase lag and |H|^2 as its gain.
    /// `None` when the signal is not longer than the extension.
    pub fn filtfilt(&self, x: &[f64]) -> Option<Vec<f64>> {
        let pad = self.pad_len();
        let n = x.len();
        if n <= pad {
            return None;
        }
        let mut ext = Vec::with_capacity(n + 2 * pad);
        ext.extend((1..=pad).rev().map(|k| 2.0 * x[0] - x[k]));
        ext.extend_from_slice(x);
        ext.extend((1..=pad).map(|k| 2.0 * x[n - 1] - x[n - 1 - k]));
        let zi = self.steady_state();
        let mut state: Vec<[f64; 2]> = zi.iter().map(|z| [z[0] * ext[0], z[1] * ext[0]]).collect();
        let mut y = self.filter_with(&ext, &mut state);
        y.reverse();
        let y0 = y[0];
        let mut state: Vec<[f64; 2]> = zi.iter().map(|z| [z[0] * y0, z[1] * y0]).collect();
        let mut y = self.filter_with(&y, &mut state);
        y.reverse();
        Some(y[pad..pad + n].to_vec())
    }
}

fn poly_mul(a: &[f64], b: &[f64]) -> Vec<f64> {
    let mut out = vec![0.0; a.len() + b.len() - 1];
    for (i, x) in a.iter().enumerate() {
        for (j, y) in b.iter().enumerate() {
            out[i + j] += x * y;
        }
    }
    out
}
