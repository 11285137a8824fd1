//! The plant a trial runs on: the rapier2d simulator in this process
//! (`core/src/sim`), or MuJoCo behind the robot interface
//! (`robots/mujoco/server.py`, a process per trial, lockstep), as a lab
//! connects its own arm.
use crate::daemon::CALIBRATION;
use crate::model::Scenario;
use crate::robot::{Disturbances, Robot, SimRobot};
use crate::service::robot::RemoteRobot;
use crate::sim::SlipAt;
use crate::tactile::{RecordedRun, SlipRegression};
use std::path::PathBuf;

/// Which plant.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Plant {
    #[default]
    Rapier,
    Mujoco,
}

impl Plant {
    pub const ALL: [Plant; 2] = [Plant::Rapier, Plant::Mujoco];

    pub fn name(self) -> &'static str {
        match self {
            Plant::Rapier => "rapier",
            Plant::Mujoco => "mujoco",
        }
    }

    /// The θ_S regression fitted on this plant's pads, as a lab fits its
    /// own (the rapier plant's from its gel model, MuJoCo's from the
    /// server's calibration run).
    pub fn regression(self, seed: u64) -> anyhow::Result<SlipRegression> {
        match self {
            Plant::Rapier => crate::daemon::calibrated_regression(seed),
            Plant::Mujoco => mujoco_regression(seed),
        }
    }

    /// A robot for one trial: the plant `sc` with `d`, its pads seeded `seed`.
    pub fn robot(
        self,
        sc: &Scenario,
        d: &Disturbances,
        seed: u64,
    ) -> anyhow::Result<Box<dyn Robot>> {
        Ok(match self {
            Plant::Rapier => Box::new(SimRobot::new(sc, d, seed, TACTILE_HZ)),
            Plant::Mujoco => Box::new(MujocoRobot::start(sc, d, seed)?),
        })
    }
}

impl std::str::FromStr for Plant {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        Self::ALL
            .into_iter()
            .find(|p| p.name() == s)
            .ok_or_else(|| format!("{s:?}: the plant is rapier or mujoco"))
    }
}

impl std::fmt::Display for Plant {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// The pads' frame rate of every trial.
const TACTILE_HZ: f64 = 30.0;

/// `robots/mujoco/server.py`: `TACTOOL_MUJOCO_SERVER`, or the checkout's.
pub fn mujoco_server() -> PathBuf {
    std::env::var_os("TACTOOL_MUJOCO_SERVER").map_or_else(
        || {
            PathBuf::from(concat!(
                env!("CARGO_MANIFEST_DIR"),
                "/../robots/mujoco/server.py"
            ))
        },
        PathBuf::from,
    )
}

/// A file in the temporary directory, removed on drop.
pub struct TempFile(PathBuf);

impl TempFile {
    pub fn path(&self) -> &std::path::Path {
        &self.0
    }

    fn new(what: &str) -> Self {
        use std::sync::atomic::{AtomicU64, Ordering};
        static N: AtomicU64 = AtomicU64::new(0);
        let n = N.fetch_add(1, Ordering::Relaxed);
        Self(std::env::temp_dir().join(format!("tactool-mujoco-{}-{n}-{what}", std::process::id())))
    }
}

impl Drop for TempFile {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.0);
    }
}

/// `python3 server.py ARGS`, its stderr to `log`.
fn python(args: &[String], log: &TempFile) -> anyhow::Result<std::process::Command> {
    let mut cmd = std::process::Command::new("python3");
    cmd.arg(mujoco_server())
        .args(args)
        .stderr(std::fs::File::create(&log.0)?);
    Ok(cmd)
}

/// What a failed server said.
fn said(log: &TempFile) -> String {
    std::fs::read_to_string(&log.0)
        .unwrap_or_default()
        .lines()
        .last()
        .unwrap_or("(nothing; is `pip install -r robots/mujoco/requirements.txt` done?)")
        .to_owned()
}

/// Starts the MuJoCo server with `args` (`--listen 127.0.0.1:0` among
/// them); its address. What it said on stderr when it did not start.
pub fn start_mujoco(args: &[String]) -> anyhow::Result<(crate::tools::Child, String)> {
    let log = TempFile::new("log");
    crate::tools::listening(python(args, &log)?)
        .map_err(|e| anyhow::anyhow!("the MuJoCo server: {e}: {}", said(&log)))
}

/// [`Plant::regression`] saved for `daemon --tactile-model`: the file,
/// removed on drop.
pub fn saved_regression(plant: Plant, seed: u64) -> anyhow::Result<TempFile> {
    let file = TempFile::new("model.json");
    plant.regression(seed)?.save(&file.0)?;
    Ok(file)
}

/// The server's calibration run (the frames and range the rapier plant's
/// regression is fitted on, [`CALIBRATION`]), fitted as an episode fits.
fn mujoco_regression(seed: u64) -> anyhow::Result<SlipRegression> {
    let (out, log) = (TempFile::new("calibration.json"), TempFile::new("log"));
    let (samples, range_deg) = CALIBRATION;
    let args = [
        "calibrate".to_owned(),
        "--out".to_owned(),
        out.0.display().to_string(),
        "--seed".to_owned(),
        seed.to_string(),
        "--samples".to_owned(),
        samples.to_string(),
        "--range-deg".to_owned(),
        range_deg.to_string(),
    ];
    let status = python(&args, &log)?
        .stdout(std::process::Stdio::null())
        .status()?;
    anyhow::ensure!(
        status.success(),
        "the MuJoCo server's calibration failed ({status}): {}",
        said(&log)
    );
    let run: RecordedRun = serde_json::from_str(&std::fs::read_to_string(&out.0)?)?;
    crate::daemon::fitted_regression(&run.into_parts().0)
}

/// The MuJoCo server of one trial, on a lockstep clock, stopped on drop.
pub struct MujocoRobot {
    robot: RemoteRobot,
    _server: crate::tools::Child,
    _spec: TempFile,
}

impl MujocoRobot {
    /// Starts the server on the plant `sc` (its spec as JSON) with `d`.
    pub fn start(sc: &Scenario, d: &Disturbances, seed: u64) -> anyhow::Result<Self> {
        let spec = TempFile::new("spec.json");
        std::fs::write(&spec.0, serde_json::to_string(sc.spec())?)?;
        let s = &d.start;
        let mut args: Vec<String> = [
            "--listen",
            "127.0.0.1:0",
            "--clock",
            "lockstep",
            "--scenario",
        ]
        .map(str::to_owned)
        .into();
        args.push(spec.0.display().to_string());
        let mut flag = |name: &str, v: String| args.extend([name.to_owned(), v]);
        flag("--seed", seed.to_string());
        flag("--tactile-hz", TACTILE_HZ.to_string());
        flag("--slip-deg", s.slip.to_degrees().to_string());
        let at = match s.slip_at {
            SlipAt::Contact => "contact",
            SlipAt::Before => "before",
        };
        flag("--slip-at", at.to_owned());
        flag("--object-shift-m", s.object_shift.to_string());
        flag("--object-tilt-deg", s.object_tilt.to_degrees().to_string());
        if let Some(m) = d.plant_mass {
            flag("--plant-mass-kg", m.to_string());
        }
        if let Some(p) = d.pushes.first() {
            anyhow::ensure!(
                d.pushes
                    .iter()
                    .all(|q| (q.duration, q.force, q.point) == (p.duration, p.force, p.point)),
                "the MuJoCo server takes pushes of one duration, force and point"
            );
            anyhow::ensure!(p.force[1] == 0.0, "the MuJoCo server pushes along x only");
            let at: Vec<String> = d.pushes.iter().map(|q| q.at.to_string()).collect();
            flag("--push-at", at.join(","));
            flag("--push-duration", p.duration.to_string());
            flag("--push-force", p.force[0].to_string());
            if let Some(r) = p.point {
                flag("--push-point", format!("{},{}", r[0], r[1]));
            }
        }
        args.push("--friction-scale".to_owned());
        args.extend(d.friction_scale.map(|f| f.to_string()));
        let (server, addr) = start_mujoco(&args)?;
        let robot = RemoteRobot::connect(&format!("http://{addr}"))?;
        Ok(Self {
            robot,
            _server: server,
            _spec: spec,
        })
    }
}

impl Robot for MujocoRobot {
    fn real_time(&self) -> bool {
        self.robot.real_time()
    }
    fn tactile_reference(
        &mut self,
    ) -> Result<crate::tactile::TactileFrame, crate::robot::RobotError> {
        self.robot.tactile_reference()
    }
    fn grasp_stiffness(&mut self) -> Result<f64, crate::robot::RobotError> {
        self.robot.grasp_stiffness()
    }
    fn speed_limits(&mut self) -> Result<crate::robot::SpeedLimits, crate::robot::RobotError> {
        self.robot.speed_limits()
    }
    fn read(&mut self) -> Result<crate::robot::Reading, crate::robot::RobotError> {
        self.robot.read()
    }
    fn command(
        &mut self,
        c: &crate::robot::GripperCommand,
    ) -> Result<(), crate::robot::RobotError> {
        self.robot.command(c)
    }
    fn wait(&mut self, seconds: f64) -> Result<(), crate::robot::RobotError> {
        self.robot.wait(seconds)
    }
    fn truth_log(&mut self) -> Result<Vec<crate::sim::Truth>, crate::robot::RobotError> {
        self.robot.truth_log()
    }
}
