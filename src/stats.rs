//! Summary statistics for timings and iteration counts.

/// The median of `v` (the mean of the middle two for an even length; NaN
/// when empty).
pub fn median(v: &[f64]) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    let m = s.len() / 2;
    if s.len() % 2 == 1 {
        s[m]
    } else {
        0.5 * (s[m - 1] + s[m])
    }
}

/// The nearest-rank `p`-quantile of `v` (`p` in (0, 1]; NaN when empty).
pub fn percentile(v: &[f64], p: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    s[(((s.len() as f64) * p).ceil() as usize).clamp(1, s.len()) - 1]
}
