//! The whole loop in three processes, as on a robot PC: the Planner service,
//! the simulated robot served over gRPC, and the control daemon, all on
//! loopback. The robot runs a lockstep clock, so that the outcome does not
//! depend on this machine's load.
mod common;
use common::server::{daemon, grpcurl, Server};
use std::process::Command;
use tactool::robot::RobotError;

#[test]
fn after_a_10_degree_slip_closed_loop_succeeds_and_open_loop_fails() {
    // R1 with the tool turned 10° in the grasp at t = 0 (its tip 3 cm off
    // B), as in the paper's Table I.
    let planner = Server::start(&["--workers", "1"]);
    let robot_args = ["--clock", "lockstep", "--slip-deg", "10"];
    let closed = daemon(&planner, &Server::mock_robot(&robot_args), "closed");
    assert_eq!(closed["success"], true, "{closed}");
    let goal = 20f64.to_radians();
    let final_o = closed["final_theta_o"].as_f64().unwrap_or(f64::NAN);
    assert!((final_o - goal).abs() < 2f64.to_radians(), "{closed}");
    assert!(closed["mpc_median_ms"].as_f64().unwrap_or(0.0) > 0.0);

    let open = daemon(&planner, &Server::mock_robot(&robot_args), "open");
    assert_eq!(open["success"], false, "{open}");
    let failure = open["failure"].as_str().unwrap_or_default();
    assert!(failure.contains("contact B"), "{open}");
    let final_o = open["final_theta_o"].as_f64().unwrap_or(f64::NAN);
    assert!((final_o - goal).abs() > 2f64.to_radians(), "{open}");
}

#[test]
fn the_mock_robot_speaks_grpc_with_reflection_and_checks_its_input() {
    let robot = Server::mock_robot(&["--clock", "realtime"]);
    let lockstep = Server::mock_robot(&[]);
    let run = |args: &[&str]| {
        let out = Command::new(grpcurl())
            .arg("-plaintext")
            .args(args)
            .output()
            .expect("grpcurl");
        (
            out.status.success(),
            String::from_utf8_lossy(&out.stdout).to_string()
                + &String::from_utf8_lossy(&out.stderr),
        )
    };
    let (ok, list) = run(&[&robot.addr, "list"]);
    assert!(ok && list.contains("tactool.robot.v1.Robot"), "{list}");
    // Each server's reflection lists its own service only.
    assert!(!list.contains("tactool.v1.Planner"), "{list}");
    let (ok, state) = run(&[&robot.addr, "tactool.robot.v1.Robot/GetState"]);
    assert!(
        ok && state.contains("pS") && state.contains("truth"),
        "{state}"
    );
    // A real-time robot refuses Advance; a command needs a grip.
    let (ok, msg) = run(&[
        "-d",
        r#"{"seconds": 1}"#,
        &robot.addr,
        "tactool.robot.v1.Robot/Advance",
    ]);
    assert!(!ok && msg.contains("FailedPrecondition"), "{msg}");
    // The default lockstep clock moves by what Advance asks: 0.5 s is 50
    // ticks of 10 ms.
    let (ok, state) = run(&[
        "-d",
        r#"{"seconds": 0.5}"#,
        &lockstep.addr,
        "tactool.robot.v1.Robot/Advance",
    ]);
    let t: serde_json::Value = serde_json::from_str(&state).unwrap_or_default();
    let t = t["t"].as_f64().unwrap_or(f64::NAN);
    assert!(ok && (t - 0.5).abs() < 1e-9, "{state}");
    // At rest, the wrench it reports is the stiffness controller's spring,
    // Hooke's law on the state's own fields: K (commanded p_G − p_S), within
    // the stated noise (0.02 N an axis: 4σ).
    let (ok, state) = run(&[&lockstep.addr, "tactool.robot.v1.Robot/GetState"]);
    let (_, info) = run(&[&lockstep.addr, "tactool.robot.v1.Robot/GetInfo"]);
    let v: serde_json::Value = serde_json::from_str(&state).unwrap_or_default();
    let k = serde_json::from_str::<serde_json::Value>(&info).unwrap_or_default()["graspStiffness"]
        .as_f64()
        .unwrap_or(f64::NAN);
    for axis in ["x", "y"] {
        let f = v["wrench"][axis].as_f64().unwrap_or(f64::NAN);
        let hooke = k
            * (v["commandedPG"][axis].as_f64().unwrap_or(f64::NAN)
                - v["pS"][axis].as_f64().unwrap_or(f64::NAN));
        assert!(
            ok && (f - hooke).abs() < 0.08,
            "{axis}: {f} N, K Δp {hooke} N: {state}"
        );
    }
    let (ok, msg) = run(&[
        "-d",
        r#"{"p_g": {"x": 0.1, "y": 0.2}, "theta_g": 2.3}"#,
        &robot.addr,
        "tactool.robot.v1.Robot/Command",
    ]);
    assert!(
        !ok && msg.contains("InvalidArgument") && msg.contains("grip"),
        "{msg}"
    );
    // Commands outside the workspace and limits are refused, shortly.
    for (cmd, words) in [
        (
            r#"{"p_g": {"x": 1e308, "y": 0.2}, "theta_g": 2.3, "grip": "FIRM", "duration": 0.1}"#,
            ["p_g = [1e308, 0.2]", "workspace"],
        ),
        (
            r#"{"p_g": {"x": 0.1, "y": 0.2}, "theta_g": 1e308, "grip": "FIRM", "duration": 0.1}"#,
            ["theta_g = 1e308", "2π"],
        ),
        (
            r#"{"p_g": {"x": 0.1, "y": 0.2}, "theta_g": 2.3, "grip": "FIRM", "duration": 1e308}"#,
            ["duration = 1e308", "[0, 60] s"],
        ),
    ] {
        let (ok, msg) = run(&["-d", cmd, &lockstep.addr, "tactool.robot.v1.Robot/Command"]);
        assert!(!ok && msg.contains("InvalidArgument"), "{msg}");
        for w in words {
            assert!(msg.contains(w), "{w:?} not in {msg}");
        }
        assert!(msg.len() < 500, "{msg}");
    }
    // The truth log comes in pages: 0.5 s at 100 Hz is 51 samples (t = 0
    // included); a page of 20 from 40 holds the last 11.
    let (ok, page) = run(&[
        "-d",
        r#"{"offset": 40, "limit": 20}"#,
        &lockstep.addr,
        "tactool.robot.v1.Robot/GetTruthLog",
    ]);
    let page: serde_json::Value = serde_json::from_str(&page).unwrap_or_default();
    assert!(ok, "{page}");
    assert_eq!(page["total"].as_str(), Some("51"), "{page}");
    assert_eq!(page["offset"].as_str(), Some("40"), "{page}");
    assert_eq!(page["samples"].as_array().map(Vec::len), Some(11), "{page}");
}

/// A command faster than the robot's speed limit is refused, whatever its
/// duration: the mock robot let the gripper jump 0.8 m in no time.
#[test]
fn a_command_faster_than_the_speed_limit_is_refused() {
    use tactool::model::Scenario;
    use tactool::robot::{Disturbances, GripperCommand, Robot, SimRobot};
    use tactool::sim::Grip;
    let sc = Scenario::r1().unwrap();
    let mut robot = SimRobot::new(&sc, &Disturbances::default(), 1, 30.0);
    let at = robot.read().unwrap();
    let to = |dx: f64, dtheta: f64, duration: f64| GripperCommand {
        p_g: [at.p_s[0] - dx, at.p_s[1]],
        theta_g: at.theta_g + dtheta,
        grip: Grip::Firm,
        duration,
    };
    // 0.8 m (towards the origin, inside the workspace) in no time (a
    // tick, 10 ms: 80 m/s), or in 0.5 s (1.6 m/s); 1 rad in 50 ms.
    for c in [to(0.8, 0.0, 0.0), to(0.8, 0.0, 0.5), to(0.0, 1.0, 0.05)] {
        let e = robot.command(&c).expect_err("faster than the limit");
        assert!(e.to_string().contains("faster than"), "{e}");
    }
    // 5 mm and 1° in 0.1 s (5 cm/s), as the closed loop moves: accepted.
    assert!(robot.command(&to(0.005, 1f64.to_radians(), 0.1)).is_ok());
    // Holding where the last command was taking it, at once: accepted.
    assert!(robot.command(&to(0.005, 1f64.to_radians(), 0.0)).is_ok());
}

/// A robot that refuses commands faster than `limit` m/s (from where its
/// command is), and states it or not; it records the fastest it was sent.
struct SpeedLimited {
    inner: tactool::robot::SimRobot,
    limit: f64,
    states_it: bool,
    fastest: f64,
}

impl tactool::robot::Robot for SpeedLimited {
    fn real_time(&self) -> bool {
        false
    }
    fn tactile_reference(&mut self) -> Result<tactool::tactile::TactileFrame, RobotError> {
        self.inner.tactile_reference()
    }
    fn grasp_stiffness(&mut self) -> Result<f64, RobotError> {
        self.inner.grasp_stiffness()
    }
    fn speed_limits(&mut self) -> Result<tactool::robot::SpeedLimits, RobotError> {
        Ok(if self.states_it {
            tactool::robot::SpeedLimits::stated(self.limit, 0.0)
        } else {
            tactool::robot::SpeedLimits::NONE
        })
    }
    fn read(&mut self) -> Result<tactool::robot::Reading, RobotError> {
        self.inner.read()
    }
    fn command(&mut self, c: &tactool::robot::GripperCommand) -> Result<(), RobotError> {
        let from = self.inner.read()?.commanded.map_or(c.p_g, |(p, _)| p);
        let speed = (c.p_g[0] - from[0]).hypot(c.p_g[1] - from[1]) / c.duration.max(0.01);
        if speed > self.limit {
            return Err(RobotError::Refused(format!("{speed} m/s")));
        }
        self.fastest = self.fastest.max(speed);
        self.inner.command(c)
    }
    fn wait(&mut self, seconds: f64) -> Result<(), RobotError> {
        self.inner.wait(seconds)
    }
    fn truth_log(&mut self) -> Result<Vec<tactool::sim::Truth>, RobotError> {
        self.inner.truth_log()
    }
}

/// The daemon slows a command the robot would refuse as too fast, where the
/// robot states its limit: with half the speed the loop asks at its
/// fastest, a robot that does not state it refuses a command and the loop
/// stops; one that states it is sent nothing over it, and the loop runs on.
#[test]
fn a_command_over_the_robots_stated_speed_is_sent_slower_not_refused() {
    use tactool::daemon::{run_episode, ControllerKind, EpisodeConfig, InProcess};
    use tactool::model::Scenario;
    use tactool::robot::{Disturbances, SimRobot};
    let sc = Scenario::r1().unwrap();
    let cfg = EpisodeConfig {
        controller: ControllerKind::Open,
        ..EpisodeConfig::default()
    };
    let episode = |limit: f64, states_it: bool| {
        let mut robot = SpeedLimited {
            inner: SimRobot::new(&sc, &Disturbances::default(), 1, 30.0),
            limit,
            states_it,
            fastest: 0.0,
        };
        let r = run_episode(&sc, &cfg, &mut InProcess::default(), &mut robot).unwrap();
        (r.summary, robot.fastest)
    };
    let (free, asked) = episode(f64::INFINITY, false);
    assert!(
        free.stopped.is_none() && free.slowed_commands == 0,
        "{free:?}"
    );
    assert!(asked > 0.0);
    let (unstated, _) = episode(asked / 2.0, false);
    let why = unstated.stopped.unwrap_or_default();
    assert!(why.contains("m/s"), "the robot refused nothing: {why:?}");
    let (stated, fastest) = episode(asked / 2.0, true);
    assert!(stated.stopped.is_none(), "{:?}", stated.stopped);
    assert!(stated.slowed_commands > 0, "{stated:?}");
    assert!(fastest <= asked / 2.0, "{fastest} against {}", asked / 2.0);
}
