//! `tactool calibrate`: record calibration data from the simulated pads
//! (or read another plant's, `--data`), fit the stiffness regression, save
//! it, print the fit quality.
use crate::tactile::{calibration_run, Calibration, GelModel, RecordedRun, SlipRegression};
use std::path::PathBuf;

#[derive(Debug, clap::Args)]
pub struct CalibrateArgs {
    /// Where to save the fitted model (JSON).
    #[arg(long, default_value = "tactile-model.json")]
    pub out: PathBuf,
    /// Calibration frames.
    #[arg(long, default_value_t = 300, value_parser = super::ranges::samples)]
    pub samples: usize,
    /// Range of the tool rotation θ_S swept, ± degrees.
    #[arg(long, default_value_t = 15.0, value_parser = super::ranges::range_deg)]
    pub range_deg: f64,
    /// Highest polynomial degree tried (cross-validation picks).
    #[arg(long, default_value_t = 5, value_parser = super::ranges::max_degree)]
    pub max_degree: usize,
    /// Seed of the pads' noise (a second seed checks the fit).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Fit another plant's calibration run instead (JSON: `samples` as
    /// [flow norm (m), θ_S (rad)] pairs, `noise_floor` (m), and `check`,
    /// a second run's samples), e.g. `robots/mujoco/server.py calibrate`'s.
    #[arg(long, value_name = "FILE", conflicts_with_all = ["samples", "range_deg", "seed"])]
    pub data: Option<PathBuf>,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
}

/// The run to fit and the check's samples.
fn runs(a: &CalibrateArgs) -> anyhow::Result<(Calibration, Vec<(f64, f64)>)> {
    if let Some(path) = &a.data {
        let text = super::read_limited(path, "--data")?;
        let f: RecordedRun = serde_json::from_str(&text).map_err(|e| {
            super::InvalidArg(format!(
                "--data {}: not a calibration run: {e}",
                path.display()
            ))
        })?;
        return Ok(f.into_parts());
    }
    let gel = GelModel::default();
    let range = a.range_deg.to_radians();
    let check = calibration_run(&gel, a.seed.wrapping_add(1000), a.samples, range).samples;
    Ok((calibration_run(&gel, a.seed, a.samples, range), check))
}

pub fn run(a: &CalibrateArgs) -> anyhow::Result<i32> {
    let (data, check) = runs(a)?;
    let (model, fit) = SlipRegression::fit(&data, a.max_degree, 5)?;
    let check = model.evaluate(&check);
    model.save(&a.out)?;
    if a.json {
        println!(
            "{}",
            serde_json::json!({
                "fit": fit,
                "check": check,
                "noise_floor": model.noise_floor,
                "model": a.out
            })
        );
    } else {
        println!(
            "fit: degree {} (5-fold CV), R² {:.5}, rms {:.3}°, max {:.3}°, CV rms {:.3}°",
            fit.degree, fit.r2, fit.rms_deg, fit.max_deg, fit.cv_rms_deg
        );
        println!(
            "noise floor (the pads at rest, taken off the flow norm): {:.1} µm",
            model.noise_floor * 1e6
        );
        println!(
            "check on another run: R² {:.5}, rms {:.3}°, max {:.3}°",
            check.r2, check.rms_deg, check.max_deg
        );
        println!("saved {}", a.out.display());
    }
    Ok(0)
}
