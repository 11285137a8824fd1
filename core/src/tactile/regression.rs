//! The stiffness regression: |θ_S| as a polynomial of the flow norm n,
//! θ_S = sign(curl) Σ_{j=1..d} c_j (ñ/n_s)^j (no constant: no flow, no
//! rotation), fitted by least squares on calibration data with ground truth,
//! the degree d chosen by k-fold cross-validation.
//!
//! ñ = √(max(n² − n_0², 0)) is the norm less its noise floor n_0 (the norm
//! of the pads held still): the mean norm of noisy marker flows is not 0 at
//! rest (a Rayleigh mean, 35 µm on the default pads) and read as
//! |θ_S| ≈ 0.45°, with a random sign. Signal and noise add about in
//! quadrature, so the floor comes off that way.
use super::gel::{Calibration, TactileFrame};
use serde::{Deserialize, Serialize};

/// A fitted regression, saved as JSON.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SlipRegression {
    /// c_1..c_d.
    pub coefficients: Vec<f64>,
    /// n_s: the scale of the flow norm (m), for conditioning.
    pub scale: f64,
    /// n_0: the flow norm at rest (m; 0 in models saved before it was kept).
    #[serde(default)]
    pub noise_floor: f64,
}

/// How well a fit explains data.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct FitReport {
    pub degree: usize,
    pub r2: f64,
    pub rms_deg: f64,
    pub max_deg: f64,
    /// Cross-validated RMS error (degrees) of the chosen degree.
    pub cv_rms_deg: f64,
}

#[derive(Debug, thiserror::Error)]
pub enum RegressionError {
    #[error("need at least {need} calibration samples, have {have}")]
    TooFew { need: usize, have: usize },
    #[error("the calibration data do not determine the polynomial (singular system)")]
    Singular,
    #[error("calibration sample {0} is not finite")]
    NotFinite(usize),
    #[error("the calibration's noise floor is {0} m: must be finite and >= 0")]
    NoiseFloor(f64),
    #[error("cannot read or write the model: {0}")]
    Io(#[from] std::io::Error),
    #[error("the model file is not valid: {0}")]
    Json(#[from] serde_json::Error),
}

/// ñ: the flow norm `n` less the noise floor `n0`, in quadrature.
fn debias(n: f64, n0: f64) -> f64 {
    (n * n - n0 * n0).max(0.0).sqrt()
}

/// Solves the normal equations (a small symmetric positive definite system)
/// by Gaussian elimination with partial pivoting.
fn solve(mut a: Vec<Vec<f64>>, mut b: Vec<f64>) -> Option<Vec<f64>> {
    let n = b.len();
    for c in 0..n {
        let p = (c..n).max_by(|&i, &j| a[i][c].abs().total_cmp(&a[j][c].abs()))?;
        if a[p][c].abs() < 1e-14 {
            return None;
        }
        a.swap(c, p);
        b.swap(c, p);
        let pivot = a[c].clone();
        for r in c + 1..n {
            let f = a[r][c] / pivot[c];
            a[r][c..]
                .iter_mut()
                .zip(&pivot[c..])
                .for_each(|(x, p)| *x -= f * p);
            b[r] -= f * b[c];
        }
    }
    let mut x = vec![0.0; n];
    for r in (0..n).rev() {
        let s: f64 = (r + 1..n).map(|k| a[r][k] * x[k]).sum();
        x[r] = (b[r] - s) / a[r][r];
    }
    Some(x)
}

impl SlipRegression {
    /// Least squares of |θ| on (ñ/n_s)^1..d.
    fn fit_degree(
        samples: &[(f64, f64)],
        degree: usize,
        scale: f64,
        noise_floor: f64,
    ) -> Option<Self> {
        let mut a = vec![vec![0.0; degree]; degree];
        let mut b = vec![0.0; degree];
        for &(n, th) in samples {
            let x = debias(n, noise_floor) / scale;
            let pw: Vec<f64> = (1..=degree as i32).map(|j| x.powi(j)).collect();
            for i in 0..degree {
                b[i] += pw[i] * th.abs();
                for j in 0..degree {
                    a[i][j] += pw[i] * pw[j];
                }
            }
        }
        solve(a, b).map(|coefficients| Self {
            coefficients,
            scale,
            noise_floor,
        })
    }

    /// |θ_S| predicted from a flow norm.
    pub fn magnitude(&self, n: f64) -> f64 {
        let x = debias(n, self.noise_floor) / self.scale;
        self.coefficients
            .iter()
            .enumerate()
            .map(|(j, c)| c * x.powi(j as i32 + 1))
            .sum()
    }

    /// θ_S for a frame, against the reference frame taken at θ_S = 0.
    pub fn predict(&self, frame: &TactileFrame, reference: &TactileFrame) -> f64 {
        frame.flow_rotation(reference) * self.magnitude(frame.flow_norm(reference))
    }

    /// Fits on a calibration run's `(flow norm, θ_S)` samples, less its
    /// noise floor; the degree (1..=`max_degree`) with the lowest
    /// `folds`-fold cross-validated error wins.
    pub fn fit(
        calibration: &Calibration,
        max_degree: usize,
        folds: usize,
    ) -> Result<(Self, FitReport), RegressionError> {
        let (samples, floor) = (&calibration.samples, calibration.noise_floor);
        let need = (max_degree + 1) * folds.max(2);
        if samples.len() < need {
            return Err(RegressionError::TooFew {
                need,
                have: samples.len(),
            });
        }
        if let Some(i) = samples
            .iter()
            .position(|(n, t)| !(n.is_finite() && t.is_finite()))
        {
            return Err(RegressionError::NotFinite(i));
        }
        if !(floor.is_finite() && floor >= 0.0) {
            return Err(RegressionError::NoiseFloor(floor));
        }
        let scale = samples
            .iter()
            .map(|s| debias(s.0, floor))
            .fold(0.0, f64::max)
            .max(1e-12);
        let mut best: Option<(usize, f64)> = None;
        for d in 1..=max_degree {
            let mut sq = 0.0;
            for f in 0..folds {
                let train: Vec<_> = samples
                    .iter()
                    .enumerate()
                    .filter(|(i, _)| i % folds != f)
                    .map(|(_, s)| *s)
                    .collect();
                let Some(m) = Self::fit_degree(&train, d, scale, floor) else {
                    continue;
                };
                sq += samples
                    .iter()
                    .enumerate()
                    .filter(|(i, _)| i % folds == f)
                    .map(|(_, &(n, t))| (m.magnitude(n) - t.abs()).powi(2))
                    .sum::<f64>();
            }
            let rms = (sq / samples.len() as f64).sqrt();
            if best.is_none_or(|(_, b)| rms < b * 0.98) {
                best = Some((d, rms));
            }
        }
        let (degree, cv) = best.ok_or(RegressionError::Singular)?;
        let model =
            Self::fit_degree(samples, degree, scale, floor).ok_or(RegressionError::Singular)?;
        let report = model.report(samples, degree, cv);
        Ok((model, report))
    }

    fn report(&self, samples: &[(f64, f64)], degree: usize, cv: f64) -> FitReport {
        let mean = samples.iter().map(|s| s.1.abs()).sum::<f64>() / samples.len() as f64;
        let (mut ss_res, mut ss_tot, mut max) = (0.0, 0.0, 0.0f64);
        for &(n, t) in samples {
            let e = self.magnitude(n) - t.abs();
            ss_res += e * e;
            ss_tot += (t.abs() - mean).powi(2);
            max = max.max(e.abs());
        }
        FitReport {
            degree,
            r2: 1.0 - ss_res / ss_tot.max(1e-300),
            rms_deg: (ss_res / samples.len() as f64).sqrt().to_degrees(),
            max_deg: max.to_degrees(),
            cv_rms_deg: cv.to_degrees(),
        }
    }

    /// Quality on other data (e.g. a second calibration run).
    pub fn evaluate(&self, samples: &[(f64, f64)]) -> FitReport {
        self.report(samples, self.coefficients.len(), f64::NAN)
    }

    pub fn save(&self, path: &std::path::Path) -> Result<(), RegressionError> {
        std::fs::write(path, serde_json::to_string_pretty(self)?)?;
        Ok(())
    }

    pub fn load(path: &std::path::Path) -> Result<Self, RegressionError> {
        Ok(serde_json::from_str(&std::fs::read_to_string(path)?)?)
    }
}
