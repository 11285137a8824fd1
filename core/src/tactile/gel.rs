//! Marker frames of two soft pads (a 7 x 9 grid each, as on GelSlim).
//!
//! When the tool turns by θ_S in the grasp, the gel under it shears: each
//! marker follows the rotation about the pad's centre, but the gel stiffens,
//! so the displacement grows less than linearly, |u| ∝ θ_0 tanh(θ_S/θ_0);
//! each marker reading carries Gaussian noise. The two pads face each other,
//! so the second one sees the rotation mirrored.
use serde::{Deserialize, Serialize};

/// Parameters of the simulated pads.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GelModel {
    /// Markers per pad (columns, rows).
    pub grid: (usize, usize),
    /// Marker spacing (m).
    pub pitch: f64,
    /// Stiffening angle θ_0 (rad): beyond it the gel hardly shears further.
    pub theta_0: f64,
    /// Standard deviation of each marker coordinate (m).
    pub noise: f64,
}

impl Default for GelModel {
    fn default() -> Self {
        Self {
            grid: (7, 9),
            pitch: 1.5e-3,
            theta_0: 1.0,
            noise: 2e-5,
        }
    }
}

/// One frame: marker displacements from rest, both pads.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TactileFrame {
    /// Rest positions relative to each pad's centre (m), the same for both.
    pub rest: Vec<[f64; 2]>,
    /// Displacements of pad 1's then pad 2's markers (m).
    pub displacement: Vec<[f64; 2]>,
}

/// A small deterministic generator (xorshift64*), with Gaussian samples.
#[derive(Debug, Clone)]
pub struct Noise(u64);

impl Noise {
    pub fn new(seed: u64) -> Self {
        Self(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1)
    }
    /// A uniform sample in (0, 1).
    pub fn uniform(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        ((self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }
    /// A standard normal sample (Box-Muller).
    pub fn gaussian(&mut self) -> f64 {
        let (u, v) = (self.uniform(), self.uniform());
        (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
    }
}

impl GelModel {
    pub fn rest(&self) -> Vec<[f64; 2]> {
        let (nx, ny) = self.grid;
        let (cx, cy) = ((nx as f64 - 1.0) / 2.0, (ny as f64 - 1.0) / 2.0);
        (0..ny)
            .flat_map(|j| {
                (0..nx).map(move |i| [(i as f64 - cx) * self.pitch, (j as f64 - cy) * self.pitch])
            })
            .collect()
    }

    /// The gel's effective shear angle for a tool rotation θ_S.
    pub fn shear(&self, theta_s: f64) -> f64 {
        self.theta_0 * (theta_s / self.theta_0).tanh()
    }

    /// The frame for a rotation θ_S in the grasp.
    pub fn frame(&self, theta_s: f64, noise: &mut Noise) -> TactileFrame {
        let rest = self.rest();
        let a = self.shear(theta_s);
        let (s, c) = a.sin_cos();
        let mut displacement = Vec::with_capacity(2 * rest.len());
        for mirror in [1.0, -1.0] {
            let (s, c) = (mirror * s, c);
            for r in &rest {
                let u = [c * r[0] - s * r[1] - r[0], s * r[0] + c * r[1] - r[1]];
                displacement.push([
                    u[0] + self.noise * noise.gaussian(),
                    u[1] + self.noise * noise.gaussian(),
                ]);
            }
        }
        TactileFrame { rest, displacement }
    }
}

impl TactileFrame {
    /// The mean norm of the marker flow from `reference` to this frame (m).
    pub fn flow_norm(&self, reference: &TactileFrame) -> f64 {
        let n = self.displacement.len().min(reference.displacement.len());
        if n == 0 {
            return 0.0;
        }
        let sum: f64 = self
            .displacement
            .iter()
            .zip(&reference.displacement)
            .map(|(a, b)| (a[0] - b[0]).hypot(a[1] - b[1]))
            .sum();
        sum / n as f64
    }

    /// The flow's sense of rotation on pad 1 (+1 counter-clockwise, -1
    /// clockwise): the sign of Σ r × u.
    pub fn flow_rotation(&self, reference: &TactileFrame) -> f64 {
        let curl: f64 = self
            .rest
            .iter()
            .zip(self.displacement.iter().zip(&reference.displacement))
            .map(|(r, (a, b))| r[0] * (a[1] - b[1]) - r[1] * (a[0] - b[0]))
            .sum();
        if curl >= 0.0 {
            1.0
        } else {
            -1.0
        }
    }
}

/// What a calibration run records.
#[derive(Debug, Clone, PartialEq)]
pub struct Calibration {
    /// `(flow norm, θ_S)` at known θ_S (ground truth, as the paper's
    /// AprilTags gave), against a reference frame at θ_S = 0.
    pub samples: Vec<(f64, f64)>,
    /// The flow norm of the pads held still (m): what noise alone reads.
    pub noise_floor: f64,
}

/// A calibration run recorded by another robot, as a file gives it (JSON,
/// `robots/mujoco/server.py calibrate`'s): the run to fit and a second
/// run's samples to check the fit on.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RecordedRun {
    pub samples: Vec<(f64, f64)>,
    pub noise_floor: f64,
    pub check: Vec<(f64, f64)>,
}

impl RecordedRun {
    /// The run to fit, and the check's samples.
    pub fn into_parts(self) -> (Calibration, Vec<(f64, f64)>) {
        let run = Calibration {
            samples: self.samples,
            noise_floor: self.noise_floor,
        };
        (run, self.check)
    }
}

/// Frames of the pads held still that a calibration run averages.
const REST_FRAMES: usize = 20;

/// A calibration run: the pads held still for `REST_FRAMES` (20) frames, then
/// `samples` frames spread over ±`range` rad.
pub fn calibration_run(model: &GelModel, seed: u64, samples: usize, range: f64) -> Calibration {
    let mut noise = Noise::new(seed);
    let reference = model.frame(0.0, &mut noise);
    let noise_floor = (0..REST_FRAMES)
        .map(|_| model.frame(0.0, &mut noise).flow_norm(&reference))
        .sum::<f64>()
        / REST_FRAMES as f64;
    let samples = (0..samples)
        .map(|i| {
            // A sweep with jitter, so that two seeds never sample the same angles.
            let base = -range + 2.0 * range * (i as f64 + 0.5) / samples as f64;
            let theta = base + 0.5 * range / samples as f64 * noise.gaussian();
            let f = model.frame(theta, &mut noise);
            (f.flow_norm(&reference), theta)
        })
        .collect();
    Calibration {
        samples,
        noise_floor,
    }
}
