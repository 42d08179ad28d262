//! Agreement between a predicted activation and an EMG-derived one, sampled at the same times.
//!
//! Conventions: `measured` is the EMG-derived signal, `predicted` the model's. Functions return
//! `None` where the metric is undefined (empty input, different lengths, a constant signal).

/// Pearson's correlation coefficient.
pub fn pearson(measured: &[f64], predicted: &[f64]) -> Option<f64> {
    same_len(measured, predicted)?;
    let (mx, my) = (mean(measured), mean(predicted));
    let (mut sxy, mut sxx, mut syy) = (0.0, 0.0, 0.0);
    for (x, y) in measured.iter().zip(predicted) {
        let (dx, dy) = (x - mx, y - my);
        sxy += dx * dy;
        sxx += dx * dx;
        syy += dy * dy;
    }
    (sxx > 0.0 && syy > 0.0).then(|| (sxy / (sxx * syy).sqrt()).clamp(-1.0, 1.0))
}

/// Root-mean-square difference.
pub fn rmse(measured: &[f64], predicted: &[f64]) -> Option<f64> {
    let n = same_len(measured, predicted)?;
    let sse: f64 = measured
        .iter()
        .zip(predicted)
        .map(|(x, y)| (x - y).powi(2))
        .sum();
    Some((sse / n as f64).sqrt())
}

/// Variance accounted for, 1 - sum (x - y)^2 / sum x^2 (the uncentred form usual in EMG-driven
/// modelling, e.g. Lloyd & Besier 2003): 1 for equal signals, negative when the prediction is
/// worse than zero.
pub fn vaf(measured: &[f64], predicted: &[f64]) -> Option<f64> {
    same_len(measured, predicted)?;
    let sxx: f64 = measured.iter().map(|x| x * x).sum();
    if sxx <= 0.0 {
        return None;
    }
    let sse: f64 = measured
        .iter()
        .zip(predicted)
        .map(|(x, y)| (x - y).powi(2))
        .sum();
    Some(1.0 - sse / sxx)
}

/// The lag k in [-max_lag, max_lag] samples that maximises the correlation of the
/// mean-removed signals, sum x[i] y[i + k]: positive when `predicted` lags `measured`.
pub fn lag_of_max_correlation(measured: &[f64], predicted: &[f64], max_lag: usize) -> Option<i64> {
    let n = same_len(measured, predicted)?;
    let (mx, my) = (mean(measured), mean(predicted));
    let max_lag = max_lag.min(n - 1) as i64;
    let mut best: Option<(i64, f64)> = None;
    for k in -max_lag..=max_lag {
        let mut s = 0.0;
        for i in 0..n as i64 {
            let j = i + k;
            if j >= 0 && j < n as i64 {
                s += (measured[i as usize] - mx) * (predicted[j as usize] - my);
            }
        }
        if best.is_none_or(|(_, b)| s > b) {
            best = Some((k, s));
        }
    }
    best.map(|(k, _)| k)
}

/// Onset and offset of activity [s]. Rule: the threshold is `fraction` of the way from the
/// signal's minimum to its maximum; the onset is the first time the signal rises to the
/// threshold and stays there for at least `min_duration` seconds, the offset the first time
/// after that it falls below and stays below for `min_duration` (the end of the signal if it
/// never does). `None` if it never rises for long enough.
pub fn onset_offset(
    time: &[f64],
    signal: &[f64],
    fraction: f64,
    min_duration: f64,
) -> Option<(f64, f64)> {
    same_len(time, signal)?;
    let lo = signal.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = signal.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    if hi.partial_cmp(&lo) != Some(std::cmp::Ordering::Greater) {
        return None;
    }
    let threshold = lo + fraction * (hi - lo);
    // Whether the signal stays on one side of the threshold for min_duration from `start`.
    let held = |start: usize, above: bool| {
        let t0 = time[start];
        time[time.len() - 1] - t0 >= min_duration
            && signal[start..]
                .iter()
                .zip(&time[start..])
                .take_while(|(_, t)| **t - t0 < min_duration)
                .all(|(v, _)| (*v >= threshold) == above)
    };
    let onset = (0..signal.len()).find(|&k| signal[k] >= threshold && held(k, true))?;
    let offset = (onset..signal.len())
        .find(|&k| signal[k] < threshold && held(k, false))
        .map_or(time[time.len() - 1], |k| time[k]);
    Some((time[onset], offset))
}

/// Mean of `values` per class label, in label order.
pub fn class_means(values: &[f64], labels: &[i64]) -> Vec<(i64, f64)> {
    let mut sums = std::collections::BTreeMap::<i64, (f64, usize)>::new();
    for (v, l) in values.iter().zip(labels) {
        let e = sums.entry(*l).or_default();
        e.0 += v;
        e.1 += 1;
    }
    sums.into_iter()
        .map(|(l, (s, n))| (l, s / n as f64))
        .collect()
}

/// Spearman's rank correlation (ties get their average rank).
pub fn spearman(a: &[f64], b: &[f64]) -> Option<f64> {
    same_len(a, b)?;
    pearson(&ranks(a), &ranks(b))
}

fn ranks(x: &[f64]) -> Vec<f64> {
    let mut idx: Vec<usize> = (0..x.len()).collect();
    idx.sort_by(|&i, &j| x[i].total_cmp(&x[j]));
    let mut r = vec![0.0; x.len()];
    let mut i = 0;
    while i < idx.len() {
        let mut j = i;
        while j + 1 < idx.len() && x[idx[j + 1]] == x[idx[i]] {
            j += 1;
        }
        let avg = (i + j) as f64 / 2.0 + 1.0;
        for &k in &idx[i..=j] {
            r[k] = avg;
        }
        i = j + 1;
    }
    r
}

fn mean(x: &[f64]) -> f64 {
    x.iter().sum::<f64>() / x.len() as f64
}

fn same_len(a: &[f64], b: &[f64]) -> Option<usize> {
    (!a.is_empty() && a.len() == b.len()).then_some(a.len())
}
