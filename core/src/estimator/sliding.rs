//! The estimator as a controller runs it: a sliding history of observations,
//! restarted when the estimate turns invalid.
use super::{estimate, Estimate, EstimatorConfig, Observation};

/// The estimator over a sliding window of control steps.
///
/// Each step adds one observation and refits. While the fit is valid the
/// oldest sample leaves once the window is full, and the fit's angle at the
/// new oldest sample becomes the prior θ_O,0. An invalid fit (a contact
/// slipped, or B is not yet touched) is not used: the last valid angle is
/// held and the history restarts from this observation (with the prior
/// [`Self::touching`] says), so that the fit recovers once the contacts
/// stick again.
#[derive(Debug, Clone)]
pub struct SlidingEstimator {
    config: EstimatorConfig,
    history: Vec<Observation>,
    window: usize,
    last_valid: f64,
    /// After a [`Self::switch`]: the next observation sets the prior θ_O,0.
    reseed: bool,
    /// B is touched (the controller says so): see [`Self::touching`].
    touching: bool,
}

/// One step's result.
#[derive(Debug, Clone)]
pub struct Update {
    /// The fit (`None` when it failed).
    pub estimate: Option<Estimate>,
    /// θ_O the controller uses: the fit's current angle when valid, else the
    /// last valid one.
    pub theta_o: f64,
}

impl Update {
    pub fn valid(&self) -> bool {
        self.estimate.as_ref().is_some_and(|e| e.valid)
    }
}

impl SlidingEstimator {
    /// `window` samples at most; `theta_o0` is believed before any fit.
    pub fn new(config: EstimatorConfig, window: usize, theta_o0: f64) -> Self {
        Self {
            config,
            history: Vec::new(),
            window,
            last_valid: theta_o0,
            reseed: false,
            touching: false,
        }
    }

    /// The configuration (its prior θ_O,0 moves with the window).
    pub fn config(&self) -> &EstimatorConfig {
        &self.config
    }

    /// Fits another model from now on (the object handed its pivot over):
    /// the history restarts, and the next observation's tip sets the prior
    /// θ_O,0, as the angle it has about the new pivot (whose position the
    /// hand-over fixes). Restarting from the last valid angle instead kept
    /// the old circle's error (on the peg, 1.7° short of the plant), which
    /// the prior then held: the MPC pushed the tool off B.
    pub fn switch(&mut self, config: EstimatorConfig) {
        self.config = config;
        self.history.clear();
        self.reseed = true;
    }

    /// Whether the tool touches B. After an invalid fit the history
    /// restarts; while B is sought its prior θ_O,0 is the last valid angle
    /// (a tip in the air must not set it), but while B is touched it is the
    /// angle of the tip: the object may have moved with the tool (a contact
    /// knocked it back 13° in a step and A moved 3 mm), and a prior held at
    /// the old angle pinned every later fit away from the data, invalid to
    /// the end while the MPC stepped from the stale angle. The price: were B
    /// lost while the law still believes it touched, a tip that stands
    /// still would fit again at its own angle (the residual shows only
    /// motion off the circle).
    pub fn touching(&mut self, touching: bool) {
        self.touching = touching;
    }

    /// θ_O that puts B where the robot sees the tool's tip in `obs`: the
    /// prior of a history that restarts from the tip (a hand-over, or an
    /// invalid fit while B is touched).
    fn tip_angle(&self, obs: &Observation) -> f64 {
        self.config.angle_of_tip(self.config.tip_from_robot(obs))
    }

    /// Adds `obs` and refits.
    pub fn update(&mut self, obs: Observation) -> Update {
        if std::mem::take(&mut self.reseed) {
            self.config.theta_o0 = self.tip_angle(&obs);
            self.last_valid = self.config.theta_o0;
        }
        self.history.push(obs);
        let est = estimate(&self.config, &self.history).ok();
        match &est {
            Some(e) if e.valid => {
                self.last_valid = e.current();
                if self.history.len() >= self.window && e.theta_o.len() > 1 {
                    self.history.remove(0);
                    self.config.theta_o0 = e.theta_o[1];
                }
            }
            _ => {
                self.history = vec![obs];
                self.config.theta_o0 = if self.touching {
                    self.tip_angle(&obs)
                } else {
                    self.last_valid
                };
            }
        }
        Update {
            estimate: est,
            theta_o: self.last_valid,
        }
    }
}
