//! The asynchronous loop's tracking: MPC steps posted to a solver thread
//! while the loop goes on from the newest answer (a real-time robot).
use super::tracker::{expected, x_hat, Taken, Tracker};
use super::{Action, RealTimeLog, Setup, Tick};
use crate::daemon::planner::from_nearest;
use crate::daemon::realtime::{arrived, index_in, interpolate, predict, Answer, Job};
use crate::daemon::ControllerConfig;
use crate::model::holding::{holding, Holding};
use crate::model::mpc::reference_from_plan;
use crate::model::Trajectory;
use std::time::Instant;

/// The closed loop's end of the solver thread.
pub struct AsyncMpc {
    pub jobs: std::sync::mpsc::Sender<(Job, Instant)>,
    pub answers: std::sync::mpsc::Receiver<Answer>,
    pub config: ControllerConfig,
    in_flight: bool,
    /// The newest answer applied: its knot and trajectory.
    newest: Option<(usize, Trajectory)>,
    consecutive_misses: usize,
    /// When the last step was posted (s since tracking began).
    posted_at: Option<f64>,
}

impl AsyncMpc {
    pub fn new(
        jobs: std::sync::mpsc::Sender<(Job, Instant)>,
        answers: std::sync::mpsc::Receiver<Answer>,
        config: ControllerConfig,
    ) -> Self {
        Self {
            jobs,
            answers,
            config,
            in_flight: false,
            newest: None,
            consecutive_misses: 0,
            posted_at: None,
        }
    }
}

impl AsyncMpc {
    /// The real-time step: take what arrived, post the next step if none is
    /// being solved, command from the newest answer at the present knot.
    pub(super) fn track(&mut self, t: &mut Tracker, s: &Setup, tick: &Tick, since: f64) -> Action {
        let link = self;
        let mut rt = RealTimeLog::default();
        let gone = link.take_answers(t, s, &mut rt);
        let elapsed = tick.t - since;
        let k_now = s.knot(elapsed);
        let due = link.posted_at.is_none_or(|t0| s.mpc_due(elapsed - t0));
        let asked = if !link.in_flight && !gone && due {
            Some(link.post(t, s, tick, elapsed))
        } else {
            None
        };
        let kf = elapsed / s.sc.dt;
        let applied = link
            .newest
            .as_ref()
            .filter(|_| link.consecutive_misses < link.config.safety.max_misses)
            .and_then(|(k0, traj)| {
                let j = index_in(*k0, kf, s.lead_knots(), link.config.safety.max_age_knots)?;
                let age = (kf - *k0 as f64).max(0.0);
                Some((
                    interpolate(traj, j).0,
                    interpolate(traj, s.force_knot(age, j)).1,
                    age,
                ))
            });
        let command = match applied {
            Some((x, w, age)) => {
                rt.age_knots = age;
                t.held_force = w;
                Action::toward(s, x, w, k_now)
            }
            // Nothing young enough yet (the first answer is on its way):
            // keep the gripper where it is commanded.
            None if link.newest.is_none() && t.stats.misses == 0 => {
                Action::pivot(tick.command.0, tick.command.1, [0.0; 2], k_now)
            }
            None => {
                rt.holding = true;
                t.hold(s, tick, k_now)
            }
        };
        Action {
            asked,
            rt: t.stats.counted(rt),
            ..command
        }
    }

    /// Takes the answers that arrived: an applied one becomes the newest
    /// ([`Tracker::take`]), a miss is counted in a row. Whether the solver
    /// thread is gone.
    fn take_answers(&mut self, t: &mut Tracker, s: &Setup, rt: &mut RealTimeLog) -> bool {
        let (answers, gone) = arrived(&self.answers);
        for a in answers {
            self.in_flight = false;
            let ms = a.latency.as_secs_f64() * 1e3;
            t.stats.latency_ms.push(ms);
            rt.latency_ms = ms;
            match t.take(s, a.result, a.latency, a.knot, a.mass) {
                Taken::Applied { trajectory, .. } => {
                    self.newest = Some((a.knot, trajectory));
                    self.consecutive_misses = 0;
                }
                Taken::Missed { unreachable, .. } => {
                    rt.planner_failed |= unreachable;
                    self.consecutive_misses += 1;
                }
            }
        }
        gone
    }

    /// Posts a step for the knot its answer is expected at, from the state
    /// predicted for then; how that state sits against what the model holds.
    fn post(&mut self, t: &mut Tracker, s: &Setup, tick: &Tick, elapsed: f64) -> Holding {
        let link = self;
        link.posted_at = Some(elapsed);
        let latency =
            expected(&t.stats.latency_ms).map_or(link.config.mpc.assumed_latency_ms, |ms| ms) / 1e3;
        let (k_at, k_then) = (s.knot_at(elapsed), s.knot_at(elapsed + latency));
        let x0 = x_hat(tick);
        let x_pred = match &link.newest {
            Some((k0, traj)) => predict(x0, traj, *k0, k_at, k_then),
            None => predict(x0, s.plan, 0, k_at, k_then),
        };
        t.move_warm_to(s, k_then);
        let segment = t.adapt.scenario(s, tick.segment, x_pred.theta_o);
        let from = holding(segment.as_ref().unwrap_or(s.sc), x_pred);
        let job = Job {
            x_hat: x_pred,
            reference: reference_from_plan(&s.plan.theta_o, k_then, s.last()),
            warm: t.warm.clone(),
            knot: k_then,
            budget: s.budget,
            segment,
            grasp_weight: s.control.mpc.grasp_weight,
            nearest: from_nearest(&from, s.control.mpc.nearest),
        };
        t.stats.since.get_or_insert_with(Instant::now);
        link.in_flight = link.jobs.send((job, Instant::now())).is_ok();
        from
    }
}
