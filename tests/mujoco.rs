//! The MuJoCo robot server (robots/mujoco/server.py), a robot written
//! against `tactool.robot.v1.Robot` alone: it answers every RPC as
//! `tactool mock-robot` does (the same refusals with the same codes), its
//! statics at rest are MODEL.md's (its pytest), and the paper's d1:10 runs
//! on it as on rapier: the closed loop succeeds, the open loop fails.
mod common;
use common::server::Server;
use tactool::wire::rpb;

/// `python3 robots/mujoco/server.py --listen 127.0.0.1:0 ARGS`.
fn mujoco(extra: &[&str]) -> Server {
    let mut args = vec!["robots/mujoco/server.py", "--listen", "127.0.0.1:0"];
    args.extend_from_slice(extra);
    Server::command("python3", &args)
}

type Client = rpb::robot_client::RobotClient<tonic::transport::Channel>;

fn client(rt: &tokio::runtime::Runtime, s: &Server) -> Client {
    rt.block_on(Client::connect(s.url())).expect("connect")
}

fn command(
    p_g: Option<[f64; 2]>,
    theta_g: f64,
    grip: rpb::Grip,
    duration: f64,
) -> rpb::GripperCommand {
    rpb::GripperCommand {
        p_g: p_g.map(|[x, y]| rpb::Vec2 { x, y }),
        theta_g,
        grip: grip as i32,
        duration,
    }
}

/// What a server answers to each of the interface's calls and refusals:
/// a line per call, its status code (and for the answers, what must hold
/// of them on any robot of the interface).
fn conformance(rt: &tokio::runtime::Runtime, lockstep: &Server, realtime: &Server) -> Vec<String> {
    let mut c = client(rt, lockstep);
    let mut out = Vec::new();
    let info = rt
        .block_on(c.get_info(rpb::InfoRequest {}))
        .expect("GetInfo")
        .into_inner();
    let markers = info.marker_rest.len();
    let reference = info.reference.clone().unwrap_or_default();
    out.push(format!(
        "GetInfo: lockstep {}, truth {}, K > 0 {}, reference of every marker on both pads {}, at most {} m/s and {:.4} rad/s",
        info.clock == rpb::Clock::Lockstep as i32,
        info.has_truth,
        info.grasp_stiffness > 0.0,
        reference.displacement.len() == 2 * markers && markers > 0,
        info.max_speed,
        info.max_turn
    ));
    let s0 = rt
        .block_on(c.get_state(rpb::StateRequest {}))
        .expect("GetState")
        .into_inner();
    out.push(format!(
        "GetState at t = {}: truth {}, wrench {}",
        s0.t,
        s0.truth.is_some(),
        s0.wrench.is_some()
    ));
    // A command to hold where it is, then 0.5 s: 50 ticks of 10 ms, with
    // the truth log at 100 Hz (51 samples with t = 0) and frames streamed.
    let p_s = s0.p_s.unwrap_or_default();
    let hold = command(Some([p_s.x, p_s.y]), s0.theta_g, rpb::Grip::Firm, 0.2);
    out.push(format!(
        "Command hold: {:?}",
        rt.block_on(c.command(hold))
            .map(|_| ())
            .map_err(|e| e.code())
    ));
    let mut frames = rt
        .block_on(c.stream_tactile(rpb::TactileRequest {}))
        .expect("StreamTactile")
        .into_inner();
    let s1 = rt
        .block_on(c.advance(rpb::AdvanceRequest { seconds: 0.5 }))
        .expect("Advance")
        .into_inner();
    out.push(format!("Advance 0.5 s: t = {:.3}", s1.t));
    let newest = rt.block_on(async {
        let mut last = None;
        while let Ok(Ok(Some(f))) =
            tokio::time::timeout(std::time::Duration::from_secs(2), frames.message()).await
        {
            let done = f.t >= s1.tactile_t;
            last = Some(f);
            if done {
                break;
            }
        }
        last
    });
    out.push(format!(
        "StreamTactile: the frame of tactile_t ({:.3} s) arrives with every marker {}",
        s1.tactile_t,
        newest.is_some_and(|f| f.t >= s1.tactile_t && f.displacement.len() == 2 * markers)
    ));
    let page = rt
        .block_on(c.get_truth_log(rpb::TruthLogRequest {
            offset: 40,
            limit: 20,
        }))
        .expect("GetTruthLog")
        .into_inner();
    out.push(format!(
        "GetTruthLog from 40, 20: total {}, offset {}, {} samples",
        page.total,
        page.offset,
        page.samples.len()
    ));
    // The refusals, by code.
    let refused = |c: &mut Client, m: rpb::GripperCommand| {
        rt.block_on(c.command(m)).map(|_| ()).map_err(|e| e.code())
    };
    let here = Some([p_s.x, p_s.y]);
    for (what, m) in [
        (
            "no grip",
            command(here, s0.theta_g, rpb::Grip::Unspecified, 0.1),
        ),
        ("no p_g", command(None, s0.theta_g, rpb::Grip::Firm, 0.1)),
        (
            "outside the workspace",
            command(Some([1e308, 0.2]), s0.theta_g, rpb::Grip::Firm, 0.1),
        ),
        ("θ_G beyond 2π", command(here, 1e308, rpb::Grip::Firm, 0.1)),
        (
            "a duration beyond 60 s",
            command(here, s0.theta_g, rpb::Grip::Firm, 1e308),
        ),
        (
            "0.8 m in 0.1 s",
            command(Some([p_s.x - 0.8, p_s.y]), s0.theta_g, rpb::Grip::Firm, 0.1),
        ),
        (
            "a NaN",
            command(Some([f64::NAN, 0.2]), s0.theta_g, rpb::Grip::Firm, 0.1),
        ),
    ] {
        out.push(format!("Command {what}: {:?}", refused(&mut c, m)));
    }
    for s in [-1.0, 61.0, f64::NAN] {
        let r = rt.block_on(c.advance(rpb::AdvanceRequest { seconds: s }));
        out.push(format!(
            "Advance {s} s: {:?}",
            r.map(|_| ()).map_err(|e| e.code())
        ));
    }
    // The same robot through the daemon's own client.
    {
        use tactool::robot::{GripperCommand, Robot};
        use tactool::service::robot::RemoteRobot;
        let mut r = RemoteRobot::connect(&lockstep.url()).expect("RemoteRobot");
        let before = r.truth_log().map(|t| t.len()).unwrap_or(0);
        let read = r.read().expect("read");
        out.push(format!(
            "RemoteRobot: read at t = {:.2}, wrench {}, truth {}, every marker {}, commanded where it holds {}, {:?}",
            read.t,
            read.wrench.is_some(),
            read.truth.is_some(),
            read.frame.displacement.len() == 2 * markers,
            read.commanded.is_some_and(|(p, th)| (p[0] - p_s.x).hypot(p[1] - p_s.y) < 1e-9
                && (th - s0.theta_g).abs() < 1e-9),
            r.speed_limits().map(|l| (l.speed, l.turn)).ok()
        ));
        let far = GripperCommand {
            p_g: [2.0, 0.0],
            theta_g: read.theta_g,
            grip: tactool::sim::Grip::Pivot,
            duration: 1.0,
        };
        let refused = match r.command(&far) {
            Err(tactool::robot::RobotError::Refused(m)) => m.starts_with("InvalidArgument"),
            _ => false,
        };
        out.push(format!(
            "RemoteRobot: a command outside the workspace is refused as invalid {refused}"
        ));
        r.wait(0.3).expect("wait");
        let after = r.truth_log().map(|t| t.len()).unwrap_or(0);
        out.push(format!(
            "RemoteRobot: 0.3 s adds {} truth samples",
            after - before
        ));
    }
    let mut rc = client(rt, realtime);
    let r = rt.block_on(rc.advance(rpb::AdvanceRequest { seconds: 0.1 }));
    out.push(format!(
        "Advance on a real-time clock: {:?}",
        r.map(|_| ()).map_err(|e| e.code())
    ));
    out
}

#[test]
fn the_mujoco_server_answers_every_rpc_as_the_mock_robot_does() {
    let rt = tokio::runtime::Runtime::new().unwrap();
    let theirs = conformance(
        &rt,
        &Server::mock_robot(&[]),
        &Server::mock_robot(&["--clock", "realtime"]),
    );
    let ours = conformance(&rt, &mujoco(&[]), &mujoco(&["--clock", "realtime"]));
    assert_eq!(ours, theirs);
    // And what the mock robot answers is what the interface says.
    let expect = [
        "GetInfo: lockstep true, truth true, K > 0 true, reference of every marker on both pads true, at most 1 m/s and 6.2832 rad/s",
        "GetState at t = 0: truth true, wrench true",
        "Command hold: Ok(())",
        "Advance 0.5 s: t = 0.500",
        "GetTruthLog from 40, 20: total 51, offset 40, 11 samples",
        "Command no grip: Err(InvalidArgument)",
        "Command no p_g: Err(InvalidArgument)",
        "Command 0.8 m in 0.1 s: Err(InvalidArgument)",
        "Advance -1 s: Err(InvalidArgument)",
        "Advance on a real-time clock: Err(FailedPrecondition)",
        "RemoteRobot: read at t = 0.50, wrench true, truth true, every marker true, commanded where it holds true, Some((1.0, 6.283185307179586))",
        "RemoteRobot: a command outside the workspace is refused as invalid true",
        "RemoteRobot: 0.3 s adds 30 truth samples",
    ];
    for e in expect {
        assert!(theirs.iter().any(|l| l == e), "{e:?} not in {theirs:#?}");
    }
}

#[test]
fn the_mujoco_servers_statics_at_rest_are_model_md_s() {
    let out = std::process::Command::new("python3")
        .args([
            "-m",
            "pytest",
            "-q",
            "-p",
            "no:cacheprovider",
            "robots/mujoco/tests",
        ])
        .output()
        .expect("python3 -m pytest");
    let text =
        String::from_utf8_lossy(&out.stdout).to_string() + &String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{text}");
    assert!(text.contains("2 passed"), "{text}");
}

#[test]
fn on_mujoco_a_10_degree_slip_at_contact_breaks_the_open_loop_and_not_the_closed() {
    use tactool::daemon::{ControllerKind, InProcess};
    use tactool::model::Scenario;
    use tactool::paper::{cells, run_trial, Plant, Protocol, CONTACT_FORCE};
    let r1 = Scenario::r1().unwrap();
    let p = Protocol::on(Plant::Mujoco, CONTACT_FORCE, 1).unwrap();
    let cell = cells::select("d1:10").unwrap().remove(0);
    let mut planner = InProcess::default();
    let open = run_trial(&cell, 0, ControllerKind::Open, &r1, &p, &mut planner);
    let closed = run_trial(&cell, 0, ControllerKind::Closed, &r1, &p, &mut planner);
    assert!(!open.success, "{:?}", open.failure);
    let why = open.failure.map(|f| f.why).unwrap_or_default();
    assert!(why.contains("contact B"), "{why}");
    assert!(closed.success, "{:?}", closed.failure);
    assert!(
        (closed.final_theta_o_deg - 20.0).abs() < 2.0,
        "{}",
        closed.final_theta_o_deg
    );
    // The mass the closed loop estimated from MuJoCo's wrench: R1's 100 g.
    assert!(
        (closed.mass_estimate_kg - 0.1).abs() < 0.015,
        "{}",
        closed.mass_estimate_kg
    );
}
