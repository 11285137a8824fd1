//! The daemon never hangs: with the planner frozen or killed, or the robot
//! frozen, mid-episode, it commands a hold that does not move and exits
//! non-zero with the cause named. Three processes on loopback, the robot on
//! a lockstep clock.
mod common;
use common::server::{Server, Signal};
use std::io::Read;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};
use tactool::robot::Robot;
use tactool::service::robot::RemoteRobot;

/// The longest the test waits for the daemon after a fault. The daemon's
/// own limit is twice `safety.planner_timeout_ms` (0.75 s) or
/// `safety.robot_timeout_ms` (0.8 s, then as long for the hold it tries) after
/// the fault; the rest is this loaded machine's slack.
const EXIT_WITHIN: Duration = Duration::from_secs(8);

/// `tactool daemon --json` against `planner` and `robot`.
fn daemon(planner: &Server, robot: &Server) -> Child {
    Command::new(env!("CARGO_BIN_EXE_tactool"))
        .args(["daemon", "--server", &planner.addr, "--robot", &robot.addr])
        .args(["--json", "--quiet", "--slip-deg", "0"])
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .expect("start the daemon")
}

/// Waits for `child` to exit within `limit`: its exit code and stdout's JSON.
fn finished(child: &mut Child, limit: Duration) -> (Option<i32>, serde_json::Value) {
    let t0 = Instant::now();
    let code = loop {
        if let Ok(Some(s)) = child.try_wait() {
            break s.code();
        }
        if t0.elapsed() > limit {
            let _ = child.kill();
            panic!("the daemon did not exit within {limit:?} of the fault");
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    eprintln!("the daemon exited {:?} after the fault", t0.elapsed());
    let mut out = String::new();
    if let Some(mut s) = child.stdout.take() {
        let _ = s.read_to_string(&mut out);
    }
    let v = serde_json::from_str(out.trim()).unwrap_or(serde_json::Value::Null);
    (code, v)
}

/// Waits until the robot's clock reaches `at` (s) while `daemon` runs: the
/// fault then falls into tracking whatever this machine's speed (in lockstep
/// the daemon alone moves the robot's time; the episode settles at about
/// 7 s of it).
fn run_until(robot: &Server, daemon: &mut Child, at: f64) {
    let t0 = Instant::now();
    let mut watch = loop {
        match RemoteRobot::connect(&robot.url()) {
            Ok(r) => break r,
            Err(e) if t0.elapsed() > Duration::from_secs(10) => panic!("the robot: {e}"),
            Err(_) => std::thread::sleep(Duration::from_millis(50)),
        }
    };
    loop {
        assert!(
            matches!(daemon.try_wait(), Ok(None)),
            "the episode ended before the fault (robot time {at} s)"
        );
        let t = watch.read().expect("the robot answers").t;
        if t >= at {
            return;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(120),
            "robot time {t} s after {:?}: the episode does not advance",
            t0.elapsed()
        );
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// Starts an episode, lets it run into tracking, applies `fault`; the
/// daemon's exit code and summary.
fn episode_with_fault(
    planner: &Server,
    robot: &Server,
    fault: impl FnOnce(),
) -> (Option<i32>, serde_json::Value) {
    let mut d = daemon(planner, robot);
    // The plan, the approach and 2 s of tracking.
    run_until(robot, &mut d, 2.0);
    fault();
    finished(&mut d, EXIT_WITHIN)
}

/// The robot, stepped on after the daemon left: its commanded gripper
/// position stands still (the daemon's last command was a hold).
fn assert_holds(robot: &Server) {
    let mut r = RemoteRobot::connect(&robot.url()).expect("the robot answers");
    r.wait(0.3).expect("advance");
    let truth = r.truth_log().expect("truth");
    let last: Vec<_> = truth.iter().rev().take(20).collect();
    assert!(last.len() == 20, "{} samples", truth.len());
    for s in &last {
        assert_eq!(s.p_g, last[0].p_g, "the gripper is still sent somewhere");
    }
    // It was moving before: the hold is the daemon's, not the episode's end.
    let earlier = &truth[truth.len().saturating_sub(400)];
    assert_ne!(earlier.p_g, last[0].p_g, "the gripper never moved");
}

fn assert_stopped(code: Option<i32>, v: &serde_json::Value, kind: &str) {
    assert_eq!(code, Some(1), "{v}");
    assert_eq!(v["cause"]["kind"], kind, "{v}");
    assert_eq!(v["success"], false, "{v}");
    assert!(v["stopped"].is_string(), "{v}");
}

#[test]
fn a_frozen_planner_stops_the_daemon_with_a_hold_and_planner_lost() {
    let planner = Server::start(&["--workers", "1"]);
    let robot = Server::mock_robot(&["--clock", "lockstep"]);
    let (code, v) = episode_with_fault(&planner, &robot, || planner.signal(Signal::STOP));
    assert_stopped(code, &v, "planner_lost");
    assert!(
        v["stopped"].as_str().unwrap_or("").contains("planner"),
        "{v}"
    );
    assert_holds(&robot);
    planner.signal(Signal::CONT);
}

#[test]
fn a_killed_planner_stops_the_daemon_with_a_hold_and_planner_lost() {
    let planner = Server::start(&["--workers", "1"]);
    let robot = Server::mock_robot(&["--clock", "lockstep"]);
    let (code, v) = episode_with_fault(&planner, &robot, || planner.signal(Signal::KILL));
    assert_stopped(code, &v, "planner_lost");
    assert_holds(&robot);
}

#[test]
fn a_frozen_robot_stops_the_daemon_with_robot_lost() {
    let planner = Server::start(&["--workers", "1"]);
    let robot = Server::mock_robot(&["--clock", "lockstep"]);
    let (code, v) = episode_with_fault(&planner, &robot, || robot.signal(Signal::STOP));
    robot.signal(Signal::CONT);
    assert_stopped(code, &v, "robot_lost");
    assert!(v["stopped"].as_str().unwrap_or("").contains("robot"), "{v}");
}

/// `tactool ARGS` with stdout to `out`: exit code and stderr.
fn run_to(args: &[&str], out: Stdio) -> (Option<i32>, String) {
    let o = Command::new(env!("CARGO_BIN_EXE_tactool"))
        .args(args)
        .stdout(out)
        .stderr(Stdio::piped())
        .output()
        .expect("tactool runs");
    (
        o.status.code(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

#[test]
fn a_scenario_or_config_that_is_no_regular_file_or_too_large_is_refused_at_once() {
    let dir = std::env::temp_dir().join(format!("tactool-files-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let fifo = dir.join("fifo");
    let made = Command::new("mkfifo").arg(&fifo).status().unwrap();
    assert!(made.success());
    let big = dir.join("big.toml");
    std::fs::write(&big, vec![b'#'; (1 << 20) + 1]).unwrap();
    let (fifo, big) = (fifo.to_str().unwrap(), big.to_str().unwrap());
    for (args, says) in [
        (
            vec!["plan", "--scenario", "/dev/zero"],
            "not a regular file",
        ),
        (vec!["plan", "--scenario", fifo], "not a regular file"),
        (vec!["plan", "--scenario", big], "larger than 1048576 bytes"),
        (
            vec!["config", "show", "--config", "/dev/zero"],
            "not a regular file",
        ),
        (
            vec!["config", "show", "--config", big],
            "larger than 1048576 bytes",
        ),
    ] {
        let t0 = Instant::now();
        let (code, err) = run_to(&args, Stdio::null());
        assert_eq!(code, Some(3), "{args:?}: {err}");
        assert!(err.contains(says), "{args:?}: {err}");
        assert!(
            t0.elapsed() < Duration::from_secs(5),
            "{args:?} took {:?}",
            t0.elapsed()
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_closed_or_full_stdout_ends_with_a_message_not_a_panic() {
    // `tactool library | head -1`: the reader has left (here before the
    // first line, so that every write meets the closed pipe).
    let mut child = Command::new(env!("CARGO_BIN_EXE_tactool"))
        .arg("library")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains("cannot write to stdout") && !err.contains("panicked"),
        "{err}"
    );
    // A full disk.
    let full = std::fs::OpenOptions::new()
        .write(true)
        .open("/dev/full")
        .unwrap();
    let (code, err) = run_to(&["plan", "--json"], Stdio::from(full));
    assert_eq!(code, Some(1), "{err}");
    assert!(
        err.contains("cannot write to stdout") && !err.contains("panicked"),
        "{err}"
    );
}

/// What the chaos test does to which process.
#[derive(Debug, Clone, Copy)]
enum Fault {
    FreezePlanner,
    KillPlanner,
    FreezeRobot,
    KillRobot,
}

/// Entries of the temporary directory that processes `pids` leave: the
/// pool's directory (`tactool-PID-*`) and the solver's (`ipopt-ffi-PID-*`).
fn leftovers(pids: &[u32]) -> Vec<String> {
    std::fs::read_dir(std::env::temp_dir())
        .into_iter()
        .flatten()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| {
            pids.iter().any(|p| {
                n.starts_with(&format!("tactool-{p}-")) || n.starts_with(&format!("ipopt-ffi-{p}-"))
            })
        })
        .collect()
}

/// Chaos: short episodes, each with the planner or the robot frozen or
/// killed at a random instant of tracking (seeded: the instants are
/// printed). Every one ends within the limit with its cause named, a
/// planner fault with the robot holding, and the processes it started
/// leave nothing in the temporary directory.
#[test]
fn chaos_every_fault_at_a_random_instant_ends_with_a_named_cause() {
    let mut state: u64 = 0x5EED_CA05;
    let mut uniform = || {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    let faults = [
        Fault::FreezePlanner,
        Fault::KillRobot,
        Fault::KillPlanner,
        Fault::FreezeRobot,
    ];
    let mut pids = Vec::new();
    for fault in faults {
        // An instant of tracking, in the robot's time (s).
        let at = 1.0 + 4.0 * uniform();
        eprintln!("chaos: {fault:?} at robot time {at:.3} s");
        let planner = Server::start(&["--workers", "1"]);
        let robot = Server::mock_robot(&["--clock", "lockstep"]);
        pids.push(planner.pid());
        pids.extend(planner.workers());
        let mut d = daemon(&planner, &robot);
        run_until(&robot, &mut d, at);
        match fault {
            Fault::FreezePlanner => planner.signal(Signal::STOP),
            Fault::KillPlanner => planner.signal(Signal::KILL),
            Fault::FreezeRobot => robot.signal(Signal::STOP),
            Fault::KillRobot => robot.signal(Signal::KILL),
        }
        let (code, v) = finished(&mut d, EXIT_WITHIN);
        match fault {
            Fault::FreezePlanner | Fault::KillPlanner => {
                assert_stopped(code, &v, "planner_lost");
                assert_holds(&robot);
            }
            Fault::FreezeRobot | Fault::KillRobot => assert_stopped(code, &v, "robot_lost"),
        }
        for s in [&planner, &robot] {
            s.signal(Signal::CONT);
        }
        // The worker of a killed planner outlives it briefly, then cleans up.
        let mut workers = planner.workers();
        drop((planner, robot));
        pids.append(&mut workers);
    }
    let t0 = Instant::now();
    while !leftovers(&pids).is_empty() && t0.elapsed() < Duration::from_secs(3) {
        std::thread::sleep(Duration::from_millis(50));
    }
    assert!(
        leftovers(&pids).is_empty(),
        "left behind: {:?}",
        leftovers(&pids)
    );
}
