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

/// The mean of `v` and the half-width of its 95 % confidence interval
/// (Student's t with n − 1 degrees of freedom; NaN half-width below two
/// samples).
pub fn mean_ci95(v: &[f64]) -> (f64, f64) {
    let n = v.len();
    if n == 0 {
        return (f64::NAN, f64::NAN);
    }
    let mean = v.iter().sum::<f64>() / n as f64;
    if n < 2 {
        return (mean, f64::NAN);
    }
    let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
    // t_{0.975} for 1..=10 degrees of freedom, then the normal's 1.96 (the
    // t value is below 2.09 from 20 on).
    const T: [f64; 10] = [
        12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228,
    ];
    let t = T
        .get(n - 2)
        .copied()
        .unwrap_or(if n <= 21 { 2.09 } else { 1.96 });
    (mean, t * (var / n as f64).sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mean_and_confidence_interval_by_hand() {
        // 1..=5: mean 3, s² = 2.5, s/√5 = 0.7071, t_4 = 2.776 → 1.963.
        let (m, h) = mean_ci95(&[1.0, 2.0, 3.0, 4.0, 5.0]);
        assert_eq!(m, 3.0);
        assert!((h - 2.776 * (0.5f64).sqrt()).abs() < 1e-12, "{h}");
        assert!(mean_ci95(&[2.0]).1.is_nan());
        assert!(mean_ci95(&[]).0.is_nan());
    }
}
