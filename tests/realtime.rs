//! The loop against a robot whose clock runs on its own (`mock-robot --clock
//! realtime`), in three processes. Alone in its test binary: cargo runs the
//! binaries one after another, so no other episode of the suite competes
//! for this machine's two cores while the loop must keep its rate (beside
//! tests/robot.rs's lockstep episode it fell behind: 119 of 171 steps, MPC
//! steps 86 ms against 35 ms alone).
mod common;
use common::server::{daemon_with, Server};

#[test]
fn on_a_real_time_robot_the_loop_keeps_its_rate_and_the_episode_ends() {
    // The robot's clock runs on its own. With the MPC off the loop
    // (`--mpc-async on`) the loop must keep commanding at its rate (one step
    // per knot, 0.1 s) whatever the machine's load; the blocking loop (the
    // default) waits for each step, up to its budget, so under load it may
    // fall behind (measured here beside other work: 120 of 171 steps), but
    // it must end the episode. No timing figure and no verdict are
    // asserted: on a loaded CI machine the control may suffer.
    if !common::ldl_or_skip("real time") {
        // Without our LDLᵀ (LSL_setMA27 in Ipopt 3.11, or the tactool-hsl
        // library for 3.14's hsllib) the MPC runs on MUMPS: 116–190 ms a
        // step with 3.11's; with 3.14's (48 ms then) this test failed in
        // Debian 13's image, the loop falling behind its rate.
        return;
    }
    let planner = Server::start(&["--workers", "1"]);
    // The asynchronous loop refuses integral action (the default preset's).
    let asynchronous = &["--mpc-async", "on", "--mpc-integral", "0"][..];
    for (extra, keeps_rate) in [(asynchronous, true), (&[][..], false)] {
        let robot = Server::mock_robot(&["--clock", "realtime"]);
        let t0 = std::time::Instant::now();
        let r = daemon_with(&planner, &robot, "closed", extra);
        let wall = t0.elapsed().as_secs_f64();
        let steps = r["steps"].as_u64().unwrap_or(0) as f64;
        // R1 lasts 16 s of plan and 1 s of hold: 171 steps at 10 Hz, then
        // the episode goes on until θ̂_O settles at the goal, at most the
        // recovery's limit past the plan's end. A loop that falls behind
        // takes fewer; a quarter fewer than 171 is already a stalled one.
        let most = 161.0 + tactool::daemon::Recovery::default().limit_knots + 1.0;
        assert!(steps <= most, "{extra:?}: {r}");
        if keeps_rate {
            assert!(steps >= 0.75 * 171.0, "{extra:?}: {r}");
            assert!(r["mpc_latency_p50_ms"].as_f64().is_some(), "{r}");
        }
        assert!(
            wall < 60.0,
            "{extra:?}: the episode took {wall:.1} s of wall time"
        );
        assert!(r["final_theta_o"].as_f64().is_some(), "{extra:?}: {r}");
    }
}
