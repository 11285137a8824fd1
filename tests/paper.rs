//! The paper's experiments (`tactool bench paper`): the slipped start of
//! Table I, and single trials of its cells on the rapier2d plant.
use std::process::Command;
use tactool::daemon::{run_episode, ControllerConfig, ControllerKind, EpisodeConfig, InProcess};
use tactool::model::geometry::{add, rot_c};
use tactool::model::mpc::{reference_from_plan, solve_step, MpcStep};
use tactool::model::transcription::kinematics;
use tactool::model::{Scenario, SolveOptions, State};
use tactool::paper::{cells, run_trial, Draw, Outcome, Protocol, CONTACT_FORCE};
use tactool::robot::{Disturbances, Robot, SimRobot};
use tactool::sim::{SlipAt, Start, Truth};

/// The bench's protocol with the paper's controller (`--preset paper`).
fn protocol() -> Protocol {
    Protocol {
        control: ControllerConfig::paper(),
        ..Protocol::new(CONTACT_FORCE, 1).unwrap()
    }
}

/// Where the tool's tip and the object's vertex B are in the ground truth
/// `t`, from the scenario's geometry with A at `p_a` (not from the
/// simulator's own `slide_b`).
fn tip_and_b_in(sc: &Scenario, t: &Truth, p_a: [f64; 2]) -> ([f64; 2], [f64; 2]) {
    let tip = add(t.p_s, rot_c(t.theta_t, sc.tool.tip));
    (tip, add(p_a, rot_c(t.theta_o, sc.r_b_o())))
}

/// [`tip_and_b_in`] the robot's present ground truth, A where the scenario
/// puts it, with θ_S.
fn tip_and_b(sc: &Scenario, robot: &mut SimRobot) -> ([f64; 2], [f64; 2], f64) {
    let t = robot.read().unwrap().truth.unwrap();
    let (tip, b) = tip_and_b_in(sc, &t, sc.object.p_a);
    (tip, b, t.theta_s)
}

/// The distance between two points (m).
fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

#[test]
fn a_slip_after_contact_starts_with_the_slipped_tool_face_on_b_and_the_pads_show_it() {
    let sc = Scenario::r1().unwrap();
    let p = protocol();
    for slip_deg in [5.0, 10.0, 15.0] {
        let d = Disturbances {
            start: Start {
                slip: f64::to_radians(slip_deg),
                slip_at: SlipAt::Contact,
                ..Start::default()
            },
            ..Disturbances::default()
        };
        let mut robot = SimRobot::new(&sc, &d, 3, 30.0);
        let (tip, b, theta_s) = tip_and_b(&sc, &mut robot);
        // The face is set 0.2 mm into B, along its normal: the tip is 0.2 mm
        // from B, and the contact exists.
        let gap = dist(tip, b);
        assert!((gap - 2e-4).abs() < 1e-6, "{slip_deg}°: tip {gap} m from B");
        // θ_S is the slip, and the pads' frame gives it back through the
        // regression (fitted on another calibration run) within 0.5°.
        assert!((theta_s.to_degrees() - slip_deg).abs() < 1e-9, "{theta_s}");
        let frame = robot.read().unwrap().frame;
        let seen = p
            .tactile
            .predict(&frame, &robot.tactile_reference().unwrap());
        assert!(
            (seen.to_degrees() - slip_deg).abs() < 0.5,
            "pads say {}°",
            seen.to_degrees()
        );
        // After a step of the plant, B is touched (rapier's contact).
        robot.wait(0.05).unwrap();
        assert!(
            robot.read().unwrap().truth.unwrap().contact_b,
            "{slip_deg}°"
        );
    }
}

#[test]
fn a_slip_before_contact_leaves_the_tip_off_b_by_the_chord_of_the_slip() {
    // Turning the 18 cm tool by θ about S moves its tip along a chord of
    // 2 · 0.18 · sin(θ/2): 3.14 cm for 10°.
    let sc = Scenario::r1().unwrap();
    let d = Disturbances {
        start: Start {
            slip: 10f64.to_radians(),
            slip_at: SlipAt::Before,
            ..Start::default()
        },
        ..Disturbances::default()
    };
    let mut robot = SimRobot::new(&sc, &d, 3, 30.0);
    let (tip, b, _) = tip_and_b(&sc, &mut robot);
    let chord = 2.0 * 0.18 * 5f64.to_radians().sin();
    let gap = dist(tip, b);
    assert!((gap - chord).abs() < 3e-4, "{gap} against {chord}");
}

fn cell(id: &str) -> cells::Cell {
    cells::select(id).unwrap().remove(0)
}

#[test]
fn one_trial_of_a_ten_degree_slip_the_closed_loop_recovers_the_open_loop_loses_b_after_touching_it()
{
    let (sc, p) = (Scenario::r1().unwrap(), protocol());
    let c = cell("d1:10");
    let mut planner = InProcess::default();
    let closed = run_trial(&c, 0, ControllerKind::Closed, &sc, &p, &mut planner);
    assert!(closed.success, "{:?}", closed.failure);
    let open = run_trial(&c, 0, ControllerKind::Open, &sc, &p, &mut planner);
    let f = open.failure.expect("the open loop fails");
    // B was touched from the start and lost later: not "never made".
    assert_eq!((f.kind, f.contact), ("b_lost", Some("B")), "{}", f.why);
    assert!(f.t.unwrap() > 0.5, "{f:?}");
}

/// At the paper's pace (`--knot-seconds 1`: 160 s plans) a contact at knot
/// 150 drawn late still falls inside the episode, and it breaks the open
/// loop's hold as at R1's 0.1 s. The latest of the first five draws comes
/// after 161 s, past the plan's end and a 1 s hold.
#[test]
fn at_one_second_knots_a_late_contact_at_knot_150_is_inside_the_episode() {
    let (sc, p) = (Scenario::r1().unwrap().with_dt(1.0).unwrap(), protocol());
    let (i, d) = (0..5)
        .map(|i| (i, Draw::new(p.seed + i as u64)))
        .max_by(|a, b| a.1.timing.total_cmp(&b.1.timing))
        .unwrap();
    let (start, end) = (150.0 * d.timing, 150.0 * d.timing + 0.3);
    assert!(start > 161.0, "{d:?}");
    let open = run_trial(
        &cell("d2:150"),
        i,
        ControllerKind::Open,
        &sc,
        &p,
        &mut InProcess::default(),
    );
    let truth = &open.episode.as_ref().unwrap().truth;
    assert!(
        truth.last().unwrap().t >= end,
        "the episode ends before the contact does"
    );
    let f = open
        .failure
        .expect("the contact breaks the open loop's hold");
    assert!(f.contact.is_some() && f.t.unwrap() >= start, "{f:?}");
}

/// The off-paper closed loop of `bench/PAPER.md`'s "Off the paper" table: the MPC's grasp
/// term and, when x̂ does not hold, a step from the nearest state that does.
fn ours() -> Protocol {
    let mut p = protocol();
    p.control.mpc.grasp_weight = 0.01;
    p.control.mpc.nearest = true;
    p
}

/// A 15° slip after contact: x̂ does not hold, and the nearest state that
/// does needs about 4 N (F_max at A). Commanding that force with the lead
/// knot's state throws the object (B lost within 0.3 s); the lead knot's
/// own force, the MPC's plan for where the gripper is sent, does not.
#[test]
fn one_trial_of_a_fifteen_degree_slip_recovers_with_the_lead_knots_force() {
    let sc = Scenario::r1().unwrap();
    let mut planner = InProcess::default();
    let c = cell("d1:15");
    let thrown = run_trial(&c, 0, ControllerKind::Closed, &sc, &ours(), &mut planner);
    let f = thrown.failure.expect("knot 0's force throws the object");
    assert_eq!((f.kind, f.contact), ("b_lost", Some("B")), "{}", f.why);
    assert!(f.t.unwrap() < 1.0, "{f:?}");
    let mut lead = ours();
    lead.control.command.lead_force = true;
    let r = run_trial(&c, 0, ControllerKind::Closed, &sc, &lead, &mut planner);
    assert!(r.success, "{:?}", r.failure);
}

/// A 20° slip puts x̂ outside what the model can hold: every MPC step from
/// it is infeasible (tests/mpc.rs has 15°), and the loop that holds after a
/// failed step loses B; stepping from the nearest holdable state recovers.
/// So it does with integral action: the answers from the nearest state start
/// off x̂ by that state's gap, and counting it as B's shortfall walked the
/// gripper back until B was lost.
#[test]
fn one_trial_of_a_twenty_degree_slip_recovers_only_from_the_nearest_holdable_state() {
    let sc = Scenario::r1().unwrap();
    let mut planner = InProcess::default();
    let c = cell("x:slip20");
    let both = ours();
    let mut held = both.clone();
    held.control.mpc.nearest = false;
    let failed = run_trial(&c, 0, ControllerKind::Closed, &sc, &held, &mut planner);
    assert!(!failed.success);
    let nearest = run_trial(&c, 0, ControllerKind::Closed, &sc, &both, &mut planner);
    assert!(nearest.success, "{:?}", nearest.failure);
    let mut integral = both;
    integral.control.command.integral = 0.25;
    let r = run_trial(&c, 0, ControllerKind::Closed, &sc, &integral, &mut planner);
    assert!(r.success, "{:?}", r.failure);
}

/// How far the object's vertex B is from the tool's tip (m) at `t` s into
/// trial `i`'s episode, from the ground truth and the scenario's geometry
/// (A where the trial's draw put it), not from the simulator's `slide_b`;
/// with it the gripper's angle θ_G, and the estimate's error (rad) and
/// validity at the control step nearest `t`.
fn at_time(sc: &Scenario, p: &Protocol, i: usize, r: &Outcome, t: f64) -> (f64, f64, f64, bool) {
    let e = r.episode.as_ref().expect("the episode ran");
    let near = |a: f64, b: f64| (a - t).abs().total_cmp(&(b - t).abs());
    let truth = e.truth.iter().min_by(|a, b| near(a.t, b.t)).unwrap();
    let step = e.log.iter().min_by(|a, b| near(a.t, b.t)).unwrap();
    let a = add(sc.object.p_a, [Draw::new(p.seed + i as u64).shift_m, 0.0]);
    let (tip, b) = tip_and_b_in(sc, truth, a);
    let off = dist(b, tip);
    let err = step.theta_o_est - step.theta_o_true;
    (off, truth.theta_g, err, step.estimator_valid)
}

/// What the paper's tables say of the closed loop, which the off-paper loop
/// does in these cells (`bench/PAPER.md`, "Where ours differ"). Believing 200 g,
/// its gripper stays near 122° and B near the tool's tip (see the next test).
#[test]
fn with_the_grasp_term_one_trial_of_the_contact_at_knot_40_and_of_a_believed_200_g_succeeds() {
    let sc = Scenario::r1().unwrap();
    let mut planner = InProcess::default();
    for id in ["d2:40", "mass:0.2"] {
        let closed = run_trial(
            &cell(id),
            0,
            ControllerKind::Closed,
            &sc,
            &ours(),
            &mut planner,
        );
        assert!(closed.success, "{id}: {:?}", closed.failure);
        if id == "mass:0.2" {
            let (off, theta_g, _, _) = at_time(&sc, &ours(), 0, &closed, 3.0);
            assert!(
                off < 1.5e-3 && theta_g > 115f64.to_radians(),
                "{off} m, θ_G {theta_g} rad"
            );
        }
    }
}

/// Believing 200 g (Table II), the paper's MPC turns the gripper from 135°
/// to about 106° within 3 s (MODEL.md's cost leaves θ_G free) and pushes
/// with a 200 g object's forces on the plant's 100 g one: B slides about
/// 4 mm along the tool's face. The estimator, which takes B at the tool's
/// tip, then fits a circle through points a few mm from B (its r_O and p_A
/// fitted, with weak priors at the model's values): valid, and about 1° low. Later B slides past the judge's
/// 5 mm and is lost.
#[test]
fn believing_200_g_the_papers_mpc_lets_b_slide_along_the_tools_face_and_the_estimate_reads_low() {
    let (sc, p) = (Scenario::r1().unwrap(), protocol());
    let mut planner = InProcess::default();
    let r = run_trial(
        &cell("mass:0.2"),
        0,
        ControllerKind::Closed,
        &sc,
        &p,
        &mut planner,
    );
    let (off, theta_g, err, valid) = at_time(&sc, &p, 0, &r, 3.0);
    assert!(off > 2.5e-3, "B {off} m from the tip");
    assert!(theta_g < 110f64.to_radians(), "θ_G {theta_g} rad");
    assert!(
        valid && err < -0.8f64.to_radians(),
        "valid {valid}, error {err} rad"
    );
    let f = r.failure.expect("the paper's MPC loses this trial");
    assert_eq!((f.kind, f.contact), ("b_lost", Some("B")), "{}", f.why);
}

/// Believing 15 g, trial 4 of the paper's closed loop never tips the object:
/// every step is solved from a valid estimate, and the gripper comes to rest.
/// Each step plans θ_O up at its rate limit, but the command is the model's
/// p_S of the lead state (plus the force over K), and the model's p_S at x̂
/// lies about 1 mm off the plant's (x̂ reads θ_O low, and B sits on the
/// tool's face, not at its tip): about what the lead moves S, so the command
/// is where the gripper already is. With a lead of 8 knots it is not.
#[test]
fn believing_15_g_the_papers_closed_loop_stalls_where_the_model_puts_s_off_the_plants() {
    let sc = Scenario::r1().unwrap();
    let (c, mut planner) = (cell("mass:0.015"), InProcess::default());
    let mut trial_4 = |p: &Protocol| run_trial(&c, 3, ControllerKind::Closed, &sc, p, &mut planner);
    let r = trial_4(&protocol());
    let f = r
        .failure
        .as_ref()
        .expect("the paper's MPC loses this trial");
    assert_eq!(f.kind, "goal", "{}", f.why);
    let e = r.episode.as_ref().expect("the episode ran");
    assert!(e.log.iter().all(|l| l.misses == 0 && l.estimator_valid));
    let most = e.truth.iter().map(|t| t.theta_o).fold(f64::MIN, f64::max);
    assert!(most < 0.5f64.to_radians(), "θ_O reached {most} rad");
    // At rest but for the estimate's jitter: over the last 10 s of the plan
    // and its 1 s hold the gripper stays within 1.5 mm of where it is then
    // (the episode goes on after them, the object off the goal: "After the
    // plan's end", docs/CONTROLLER.md).
    // The last step of the plan and its hold is at t_end; the plant is
    // where that step's command took it a control step later.
    let t_end = sc.horizon as f64 * sc.dt + 1.0;
    let end = e
        .truth
        .iter()
        .rfind(|t| t.t <= t_end + sc.dt + 1e-9)
        .unwrap();
    let moved = e
        .truth
        .iter()
        .filter(|t| t.t > end.t - 10.0 && t.t <= end.t)
        .map(|t| dist(t.p_g, end.p_g))
        .fold(0.0, f64::max);
    assert!(moved < 1.5e-3, "the gripper moved {moved} m");

    // The last step again, through the model alone: from the last x̂
    // (θ_T = θ_G + θ̂_S: R1's grasp starts unturned), tracking the plan's
    // plateau, with the planner's believed 15 g.
    let believed = tactool::paper::trial::believed_mass(&sc, 0.015).unwrap();
    let opts = SolveOptions::default();
    let plan = tactool::model::plan::plan(&believed, &opts).unwrap().report;
    let l = e.log.iter().rfind(|l| l.t <= t_end + 1e-9).unwrap();
    let x_hat = State::new(l.theta_o_est, l.theta_g_cmd + l.theta_s_est, l.theta_g_cmd);
    let reference =
        reference_from_plan(&plan.trajectory.theta_o, believed.horizon, believed.horizon);
    let step = MpcStep {
        scenario: &believed,
        x_hat,
        reference: &reference,
        warm: None,
        grasp_weight: 0.0,
    };
    let t = solve_step(&step, &opts).unwrap().trajectory;
    // It plans θ_O up at the rate limit, 1° over the lead's 4 knots.
    assert!((t.theta_o[4] - x_hat.theta_o - 1f64.to_radians()).abs() < 0.05f64.to_radians());
    let s_of = |x| kinematics(&believed, x).p_s;
    // The model's p_S at x̂ is 0.5–1.5 mm off the plant's S, and the lead
    // moves it by about as much.
    let (s_hat, s_lead) = (s_of(x_hat), s_of(t.state(4)));
    let off = dist(s_hat, end.p_s);
    let advance = dist(s_hat, s_lead);
    assert!((5e-4..1.5e-3).contains(&off), "p_S {off} m off the plant's");
    assert!(
        (off / advance - 1.0).abs() < 0.3,
        "off {off} m, advance {advance} m"
    );
    // Along the push: the lead's p_S is nearer the plant's S than half the
    // lead's advance, so that the command, that p_S plus the force over K,
    // asks the plant's S for less than half the planned advance.
    let near = dist(s_lead, end.p_s);
    eprintln!(
        "last step: x̂ θ_O {:.2}° (plant {:.2}°), B {:.2} mm along the face; p_S {:.2} mm off \
         the plant's S, the lead moves it {:.2} mm, the lead's p_S {:.2} mm from the plant's S",
        x_hat.theta_o.to_degrees(),
        end.theta_o.to_degrees(),
        end.slide_b * 1e3,
        off * 1e3,
        advance * 1e3,
        near * 1e3
    );
    assert!(
        near < 0.5 * advance,
        "p_S(x_4) {near} m from the plant's, advance {advance} m"
    );
    // A lead of 8 knots asks twice that advance, past the offset: the same
    // trial tips the object and succeeds.
    let mut longer = protocol();
    longer.control.command.lead_knots = 8;
    let r = trial_4(&longer);
    assert!(r.success, "{:?}", r.failure);
    // Integral action with the paper's lead (`--mpc-integral 0.5`) adds B's
    // shortfall to the command: the object tips, past 10°.
    let r = trial_4(&integral(0.5));
    let e = r.episode.as_ref().expect("the episode ran");
    let most = e.truth.iter().map(|t| t.theta_o).fold(f64::MIN, f64::max);
    assert!(most > 10f64.to_radians(), "θ_O reached {most} rad");
}

/// The paper's MPC with integral action of gain `l` (`--mpc-integral`).
fn integral(l: f64) -> Protocol {
    let mut p = protocol();
    p.control.command.integral = l;
    p
}

/// Trial 1 of the contact at knot 40: the push knocks the object back and
/// the paper's closed loop ends short of the goal (the stall of believed
/// 15 g: the offset of the model's p_S from the plant's S); with integral
/// action on B's shortfall it finishes.
#[test]
fn after_the_contact_at_knot_40_integral_action_takes_the_papers_mpc_to_the_goal() {
    let (sc, c) = (Scenario::r1().unwrap(), cell("d2:40"));
    let mut planner = InProcess::default();
    let mut trial_1 = |p: &Protocol| run_trial(&c, 0, ControllerKind::Closed, &sc, p, &mut planner);
    let f = trial_1(&protocol())
        .failure
        .expect("the paper's MPC loses this trial");
    assert_eq!(f.kind, "goal", "{}", f.why);
    let r = trial_1(&integral(0.5));
    assert!(r.success, "{:?}", r.failure);
}

/// Trial 2 of the contact at knot 40: the push knocks the object back from
/// 11° to about −2° within a step and A slides a few millimetres, so the
/// estimate turns invalid (rightly). B stays touched, so the estimator's
/// restart follows the tool's tip: valid again within 0.3 s, within 1° of
/// the truth, and the off-paper loop finishes. When the restart held the
/// last valid angle (11°) as its prior, no later fit was valid, the MPC
/// stepped from 11° with the object at −2°, and A slid past 5 mm.
#[test]
fn after_the_contact_knocks_the_object_back_the_estimate_recovers_and_the_loop_finishes() {
    let sc = Scenario::r1().unwrap();
    let mut planner = InProcess::default();
    let r = run_trial(
        &cell("d2:40"),
        1,
        ControllerKind::Closed,
        &sc,
        &ours(),
        &mut planner,
    );
    let log = &r.episode.as_ref().expect("the episode ran").log;
    let lost = log
        .iter()
        .position(|l| l.t > 3.5 && !l.estimator_valid)
        .expect("the contact makes the estimate invalid");
    let t0 = log[lost].t;
    let back = log[lost..]
        .iter()
        .find(|l| l.estimator_valid && (l.theta_o_est - l.theta_o_true).abs() < 1f64.to_radians());
    assert!(
        back.is_some_and(|l| l.t <= t0 + 0.3),
        "invalid from {t0:.2} s, back at {:?}",
        back.map(|l| l.t)
    );
    assert!(r.success, "{:?}", r.failure);
}

#[test]
fn one_trial_of_the_contact_at_knot_40_breaks_the_open_loops_contact_b_after_it_began() {
    let (sc, p) = (Scenario::r1().unwrap(), protocol());
    let c = cell("d2:40");
    let mut planner = InProcess::default();
    let open = run_trial(&c, 0, ControllerKind::Open, &sc, &p, &mut planner);
    let f = open.failure.expect("the open loop fails");
    assert_eq!((f.kind, f.contact), ("b_lost", Some("B")), "{}", f.why);
    // The contact begins at knot 40 (4 s, ±10 % in timing).
    assert!(f.t.unwrap() >= 3.6, "{f:?}");
    let closed = run_trial(&c, 0, ControllerKind::Closed, &sc, &p, &mut planner);
    if let Some(f) = closed.failure {
        // A failure report names the broken contact, or says the goal was missed.
        match f.kind {
            "b_lost" => assert_eq!(f.contact, Some("B")),
            "a_slid" | "a_lifted" => assert_eq!(f.contact, Some("A")),
            kind => assert_eq!((kind, f.contact), ("goal", None)),
        }
    }
}

/// Table I's contact at knot 40 and Table II's believed 1000 g, one trial
/// each, with the default preset. Believed 1000 g, the plan's first command
/// (5.8 N) threw the 100 g box in 0.1 s; the loop now probes the force
/// up from what the robot reports, estimates the mass from the wrench once
/// the box turns, and steps the MPC with it: the estimate at the end within
/// 15 % of the plant's 100 g.
#[test]
fn one_trial_of_the_contact_at_knot_40_and_of_a_believed_1000_g_the_default_loop_succeeds() {
    let sc = Scenario::r1().unwrap();
    let product = Protocol::new(CONTACT_FORCE, 1).unwrap();
    let mut planner = InProcess::default();
    let d2 = run_trial(
        &cell("d2:40"),
        0,
        ControllerKind::Closed,
        &sc,
        &product,
        &mut planner,
    );
    assert!(d2.success, "d2:40: {:?}", d2.failure);
    let closed = run_trial(
        &cell("mass:1.0"),
        0,
        ControllerKind::Closed,
        &sc,
        &product,
        &mut planner,
    );
    assert!(closed.success, "mass:1.0: {:?}", closed.failure);
    let kg = closed.mass_estimate_kg;
    assert!(
        (kg - 0.1).abs() <= 0.015,
        "estimated {kg} kg, the plant's is 0.1 kg"
    );
    // The paper's preset neither estimates nor gates: B is lost at once.
    let paper = run_trial(
        &cell("mass:1.0"),
        0,
        ControllerKind::Closed,
        &sc,
        &protocol(),
        &mut planner,
    );
    let f = paper
        .failure
        .expect("the paper's loop fails believed 1000 g");
    assert!(f.t.is_some_and(|t| t < 1.0), "{f:?}");
    assert!(paper.mass_estimate_kg.is_nan());
}

/// The default loop at 50 Hz with real-time iterations, believed 1000 g:
/// each answer's command fades in over the knot to the next step. Sent at
/// once, as a 10 Hz loop sends it, each step turned the gripper up to 2°
/// within one 20 ms tick, the tool slipped in the grasp (θ_S to 9°) and B
/// was lost within 1.5 s. The grasp now stays within 3° of the pads' rest.
#[test]
fn at_50_hz_with_real_time_iterations_a_believed_1000_g_succeeds_without_slipping_the_grasp() {
    let sc = Scenario::r1().unwrap();
    let mut p = Protocol::new(CONTACT_FORCE, 1).unwrap();
    p.control.mpc.rate_hz = Some(50.0);
    p.control.mpc.scheme = tactool::model::rti::Scheme::Rti;
    let mut planner = InProcess::default();
    let o = run_trial(
        &cell("mass:1.0"),
        0,
        ControllerKind::Closed,
        &sc,
        &p,
        &mut planner,
    );
    assert!(o.success, "{:?}", o.failure);
    let e = o.episode.expect("the episode ran");
    let theta_s = e
        .log
        .iter()
        .map(|l| l.theta_s_true.abs())
        .fold(0.0, f64::max);
    assert!(
        theta_s.to_degrees() < 3.0,
        "θ_S reached {}°",
        theta_s.to_degrees()
    );
}

#[test]
fn bench_paper_json_has_the_papers_keys_and_the_cells_asked_for() {
    let episodes = std::env::temp_dir().join(format!("tactool-episodes-{}", std::process::id()));
    let out = Command::new(env!("CARGO_BIN_EXE_tactool"))
        .args([
            "bench",
            "paper",
            "--trials",
            "1",
            "--cells",
            "d1:15,mass:1.0",
            "--preset",
            "paper",
            "--json",
            "--episodes",
            episodes.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    // `--episodes` keeps each trial's log, and it tells the same outcome.
    for (dir, cell) in [
        ("d1_15", &v["disturbance1"]["15"]),
        ("mass_1.0", &v["mass"]["1.0"]),
    ] {
        for c in ["open", "closed"] {
            let trial = episodes.join(dir).join(format!("{c}-1"));
            let e: serde_json::Value =
                serde_json::from_str(&std::fs::read_to_string(trial.join("episode.json")).unwrap())
                    .unwrap();
            assert_eq!(
                e["success"].as_bool().map(u64::from),
                cell[c].as_u64(),
                "{dir} {c}"
            );
            assert!(!e["truth"].as_array().unwrap().is_empty());
            let csv = std::fs::read_to_string(trial.join("steps.csv")).unwrap();
            assert_eq!(csv.lines().count(), e["log"].as_array().unwrap().len() + 1);
        }
    }
    let _ = std::fs::remove_dir_all(&episodes);
    let cell = &v["disturbance1"]["15"];
    assert_eq!(cell["trials"], 1);
    let wins = cell["open"].as_u64().unwrap() + cell["closed"].as_u64().unwrap();
    let failures = cell["failures"].as_array().unwrap();
    assert_eq!(wins as usize + failures.len(), 2, "{cell}");
    for f in failures
        .iter()
        .chain(v["mass"]["1.0"]["failures"].as_array().unwrap())
    {
        assert!(
            f["kind"].is_string() && f["final_theta_o_deg"].is_number(),
            "{f}"
        );
    }
    assert!(v["disturbance2"].is_null() && v["figures"].as_array().unwrap().is_empty());
    // `--preset paper` is the paper's closed loop, and the JSON says so.
    let p = &v["protocol"];
    assert_eq!(
        (
            &p["preset"],
            &p["mpc_grasp_weight"],
            &p["mpc_nearest"],
            &p["lead_force"],
            &p["mpc_integral"]
        ),
        (
            &"paper".into(),
            &0.0.into(),
            &false.into(),
            &false.into(),
            &0.0.into()
        )
    );
    // The exit status says whether every closed-loop trial succeeded.
    let all_closed = [&v["disturbance1"]["15"], &v["mass"]["1.0"]]
        .iter()
        .all(|c| c["closed"] == c["trials"]);
    assert_eq!(out.status.code(), Some(if all_closed { 0 } else { 1 }));
}

#[test]
fn bench_paper_in_two_processes_gives_what_one_process_gives() {
    // Off-preset settings, so that a child that dropped one would differ
    // (with the preset's lead and seed the closed loops end elsewhere).
    let run = |jobs: &str, episodes: &std::path::Path| {
        let out = Command::new(env!("CARGO_BIN_EXE_tactool"))
            .args(["bench", "paper", "--trials", "1", "--cells", "d1:5,d1:10"])
            .args(["--preset", "paper", "--lead-knots", "1", "--seed", "2"])
            .args(["--mpc-integral", "0.25"])
            .args(["--json", "--jobs", jobs, "--episodes"])
            .arg(episodes)
            .output()
            .unwrap();
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        (
            v,
            out.status.code(),
            String::from_utf8_lossy(&out.stderr).into_owned(),
        )
    };
    let dir = std::env::temp_dir().join(format!("tactool-jobs-{}", std::process::id()));
    let (one, one_code, _) = run("1", &dir.join("one"));
    let (two, two_code, bar) = run("2", &dir.join("two"));
    assert_eq!(one, two);
    assert_eq!(one_code, two_code);
    assert_eq!(one["protocol"]["lead_knots"], 1);
    // The parent's bar counts the children's episodes, each once.
    let items: Vec<&str> = bar
        .lines()
        .filter_map(|l| l.split_once("s: "))
        .map(|(_, w)| w)
        .collect();
    assert_eq!(items.len(), 4, "{bar}");
    for want in [
        "d1:5 trial 1 Open",
        "d1:5 trial 1 Closed",
        "d1:10 trial 1 Open",
        "d1:10 trial 1 Closed",
    ] {
        assert!(items.contains(&want), "{want} not in {bar}");
    }
    assert!(bar.contains("4/4"), "{bar}");
    // The children keep each trial's log where one process does, with the
    // same ground truth (the logs' solve times differ).
    for sub in [
        "d1_5/open-1",
        "d1_5/closed-1",
        "d1_10/open-1",
        "d1_10/closed-1",
    ] {
        let [a, b] = ["one", "two"].map(|r| {
            let text = std::fs::read_to_string(dir.join(r).join(sub).join("episode.json")).unwrap();
            serde_json::from_str::<serde_json::Value>(&text).unwrap()["truth"].take()
        });
        assert!(a.as_array().is_some_and(|t| !t.is_empty()), "{sub}");
        assert_eq!(a, b, "{sub}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bench_paper_refuses_an_unknown_cell_and_out_of_range_flags_naming_them() {
    // `bench paper` with `args`: its exit status and stderr.
    let refused = |args: &[&str]| {
        let out = Command::new(env!("CARGO_BIN_EXE_tactool"))
            .args(["bench", "paper"])
            .args(args)
            .output()
            .unwrap();
        (
            out.status.code(),
            String::from_utf8_lossy(&out.stderr).into_owned(),
        )
    };
    let (code, err) = refused(&["--cells", "d1:7"]);
    assert_eq!(code, Some(3));
    assert!(
        err.contains("unknown cell \"d1:7\"") && err.contains("d2:150"),
        "{err}"
    );
    for (args, says) in [
        (&["--mpc-grasp-weight=-1"][..], "must be in [0, 1000]"),
        (
            &["--mpc-integral", "1.5"],
            "--mpc-integral = 1.5: must be in [0, 1]",
        ),
        (
            &["--knot-seconds", "0"],
            "--knot-seconds = 0: must be in [0.001, 10] s",
        ),
        (
            &["--episodes", "Cargo.toml"],
            "--episodes Cargo.toml: exists and is not a directory",
        ),
    ] {
        let (code, err) = refused(args);
        assert!(code != Some(0) && err.contains(says), "{args:?}: {err}");
    }
}

/// `--knot-seconds 1` runs the plan at the paper's pace: the open loop's
/// loss of B after a 5° slip comes later than R1's whole 17 s episode.
#[test]
fn bench_paper_runs_at_the_knot_time_asked_for() {
    let out = Command::new(env!("CARGO_BIN_EXE_tactool"))
        .args(["bench", "paper", "--trials", "1", "--cells", "d1:5"])
        .args(["--knot-seconds", "1", "--json"])
        .output()
        .unwrap();
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["protocol"]["knot_s"], 1.0);
    let open = v["disturbance1"]["5"]["failures"]
        .as_array()
        .unwrap()
        .iter()
        .find(|f| f["controller"] == "open")
        .cloned()
        .expect("the open loop loses B after a 5° slip");
    assert!(open["t"].as_f64().unwrap() > 17.0, "{open}");
}

#[test]
fn the_open_loop_commands_the_plans_gripper_angle_lead_knots_ahead() {
    let sc = Scenario::r1().unwrap();
    let plan = tactool::model::plan::plan(&sc, &tactool::model::SolveOptions::default())
        .unwrap()
        .report
        .trajectory;
    let cfg = EpisodeConfig {
        controller: ControllerKind::Open,
        ..EpisodeConfig::paper()
    };
    let mut robot = SimRobot::new(&sc, &Disturbances::default(), 1, 30.0);
    let r = run_episode(&sc, &cfg, &mut InProcess::default(), &mut robot).unwrap();
    let n = sc.horizon;
    let steps: Vec<_> = r.log.iter().filter(|s| s.knot < n).collect();
    assert!(steps.len() >= n - 1, "{} steps", steps.len());
    for s in steps {
        let want = plan.theta_g[(s.knot + cfg.control.command.lead_knots).min(n)];
        assert!(
            (s.theta_g_cmd - want).abs() < 1e-6,
            "knot {}: {} against {want}",
            s.knot,
            s.theta_g_cmd
        );
    }
}

/// `sim --lead-knots 1` reaches both loops: the open loop then commands the
/// plan's next knot (from `tactool plan --out`'s trajectory.csv, not the
/// episode's own plan), where the default commands the fourth; 0 is refused.
#[test]
fn sim_commands_the_lead_it_is_given() {
    let dir = std::env::temp_dir().join(format!("tactool-lead-{}", std::process::id()));
    let run = |args: &[&str]| {
        Command::new(env!("CARGO_BIN_EXE_tactool"))
            .args(args)
            .output()
            .unwrap()
    };
    let (plan_dir, sim_dir) = (dir.join("plan"), dir.join("sim"));
    assert!(run(&["plan", "--out", plan_dir.to_str().unwrap()])
        .status
        .success());
    let open = ["sim", "--controller", "open", "--lead-knots", "1", "--out"];
    assert!(run(&[&open[..], &[sim_dir.to_str().unwrap()]].concat())
        .status
        .success());
    // A CSV's column `name` as numbers.
    let column = |file: std::path::PathBuf, name: &str| -> Vec<f64> {
        let text = std::fs::read_to_string(file).unwrap();
        let mut lines = text.lines();
        let i = lines
            .next()
            .unwrap()
            .split(',')
            .position(|c| c == name)
            .unwrap();
        lines
            .map(|l| l.split(',').nth(i).unwrap().parse().unwrap())
            .collect()
    };
    let planned = column(plan_dir.join("trajectory.csv"), "theta_g");
    let knots = column(sim_dir.join("steps.csv"), "knot");
    let sent = column(sim_dir.join("steps.csv"), "theta_g_cmd");
    let n = planned.len() - 1;
    for (k, g) in knots.iter().zip(&sent) {
        let want = planned[(*k as usize + 1).min(n)];
        assert!((g - want).abs() < 1e-9, "knot {k}: {g} against {want}");
    }
    let refused = run(&["sim", "--lead-knots", "0"]);
    let err = String::from_utf8_lossy(&refused.stderr);
    assert!(
        !refused.status.success() && err.contains("--lead-knots"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(dir);
}

/// Table II's planner limits: R1's F_max = 5 N cannot carry a 1000 g object
/// (E_y ≥ m_O g = 9.81 N at A alone), 16 N is the least whole newton that
/// plans it; R1's μ_C = 0.8 cannot plan 15 g whatever F_max, 0.9 can; the
/// bench's choice (20 N, 1.0) plans every believed mass.
#[test]
fn table_two_needs_the_force_limit_and_pad_friction_the_bench_chooses() {
    use tactool::model::plan::plan;
    use tactool::model::{Outcome, SolveOptions};
    use tactool::paper::trial::{MASS_F_MAX, MASS_MU_C};
    let plans = |kg: f64, f_max: f64, mu_c: f64| {
        let mut spec = Scenario::r1().unwrap().spec().clone();
        (spec.object.mass, spec.f_max, spec.friction.mu_c) = (kg, f_max, mu_c);
        let sc = Scenario::try_from(spec).unwrap();
        plan(&sc, &SolveOptions::default()).unwrap().report.outcome == Outcome::Solved
    };
    assert!(!plans(1.0, 5.0, 0.8) && !plans(1.0, 15.0, 0.8) && plans(1.0, 16.0, 0.8));
    assert!(!plans(0.015, 5.0, 0.8) && !plans(0.015, MASS_F_MAX, 0.8) && plans(0.015, 5.0, 0.9));
    for kg in [0.015, 0.2, 1.0] {
        assert!(plans(kg, MASS_F_MAX, MASS_MU_C), "{kg} kg");
    }
}
