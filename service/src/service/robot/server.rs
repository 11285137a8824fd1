//! `tactool mock-robot`: the simulator served as `tactool.robot.v1.Robot`.
//! On a real-time clock the physics follows the wall clock, as hardware
//! does; on a lockstep clock time moves only on `Advance` (reproducible runs).
use crate::robot::{Robot, RobotError, SimRobot};
use crate::wire::robot as wire;
use crate::wire::rpb;
use rpb::robot_server::{Robot as RobotService, RobotServer};
use std::net::SocketAddr;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};
use tokio::sync::watch;
use tokio_stream::StreamExt;
use tonic::{Request, Response, Status};

/// How the mock robot's time runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ClockMode {
    /// Only when the client calls Advance.
    Lockstep,
    /// With the wall clock, whether or not the client keeps up.
    Realtime,
}

/// The real-time driver's period (s).
const REALTIME_PERIOD: f64 = 0.01;
/// The longest Advance accepted (s).
const MAX_ADVANCE: f64 = 60.0;
/// Truth samples per GetTruthLog page (about 1 MB: under gRPC's 4 MiB
/// default message limit).
pub const TRUTH_PAGE: usize = 10_000;

struct Shared {
    robot: Mutex<SimRobot>,
    frames: watch::Sender<rpb::TactileFrame>,
    clock: ClockMode,
}

impl Shared {
    fn lock(&self) -> Result<MutexGuard<'_, SimRobot>, Status> {
        self.robot
            .lock()
            .map_err(|_| Status::internal("the simulator panicked; restart the mock robot"))
    }

    /// Publishes the pads' newest frame to the streams, if it is new.
    fn publish(&self, robot: &SimRobot) {
        let (t, f) = robot.frame();
        self.frames.send_if_modified(|old| {
            let new = old.t != t;
            if new {
                *old = wire::frame_msg(t, f);
            }
            new
        });
    }

    fn state(&self, robot: &mut SimRobot) -> Result<rpb::RobotState, Status> {
        let r = robot.read().map_err(status)?;
        Ok(rpb::RobotState {
            t: r.t,
            p_s: Some(wire::vec2(r.p_s)),
            theta_g: r.theta_g,
            commanded_p_g: r.commanded.map(|c| wire::vec2(c.0)),
            commanded_theta_g: r.commanded.map_or(0.0, |c| c.1),
            truth: r.truth.as_ref().map(wire::truth_msg),
            tactile_t: robot.frame().0,
            wrench: r.wrench.map(wire::vec2),
        })
    }
}

fn status(e: RobotError) -> Status {
    match e {
        RobotError::Protocol(m) => Status::invalid_argument(m),
        other => Status::internal(other.to_string()),
    }
}

struct Service(Arc<Shared>);

type FrameStream =
    std::pin::Pin<Box<dyn tokio_stream::Stream<Item = Result<rpb::TactileFrame, Status>> + Send>>;

#[tonic::async_trait]
impl RobotService for Service {
    async fn get_info(&self, _: Request<rpb::InfoRequest>) -> Result<Response<rpb::Info>, Status> {
        let mut r = self.0.lock()?;
        let reference = r.tactile_reference().map_err(status)?;
        let limits = r.speed_limits().map_err(status)?;
        Ok(Response::new(rpb::Info {
            clock: match self.0.clock {
                ClockMode::Realtime => rpb::Clock::RealTime,
                ClockMode::Lockstep => rpb::Clock::Lockstep,
            } as i32,
            tactile_hz: r.tactile_hz(),
            marker_rest: reference.rest.iter().map(|p| wire::vec2(*p)).collect(),
            reference: Some(wire::frame_msg(0.0, &reference)),
            grasp_stiffness: r.grasp_stiffness().map_err(status)?,
            has_truth: true,
            max_speed: limits.speed,
            max_turn: limits.turn,
        }))
    }

    async fn get_state(
        &self,
        _: Request<rpb::StateRequest>,
    ) -> Result<Response<rpb::RobotState>, Status> {
        let mut r = self.0.lock()?;
        Ok(Response::new(self.0.state(&mut r)?))
    }

    type StreamTactileStream = FrameStream;

    async fn stream_tactile(
        &self,
        _: Request<rpb::TactileRequest>,
    ) -> Result<Response<FrameStream>, Status> {
        let frames = tokio_stream::wrappers::WatchStream::new(self.0.frames.subscribe());
        Ok(Response::new(Box::pin(frames.map(Ok))))
    }

    async fn command(
        &self,
        req: Request<rpb::GripperCommand>,
    ) -> Result<Response<rpb::CommandReply>, Status> {
        let c = wire::command(req.get_ref()).map_err(status)?;
        self.0.lock()?.command(&c).map_err(status)?;
        Ok(Response::new(rpb::CommandReply {}))
    }

    async fn advance(
        &self,
        req: Request<rpb::AdvanceRequest>,
    ) -> Result<Response<rpb::RobotState>, Status> {
        if self.0.clock != ClockMode::Lockstep {
            return Err(Status::failed_precondition(
                "this robot runs in real time; Advance needs --clock lockstep",
            ));
        }
        let s = req.get_ref().seconds;
        if !(s.is_finite() && (0.0..=MAX_ADVANCE).contains(&s)) {
            return Err(Status::invalid_argument(format!(
                "seconds = {s}: must be within [0, {MAX_ADVANCE}]"
            )));
        }
        let shared = self.0.clone();
        let state = tokio::task::spawn_blocking(move || {
            let mut r = shared.lock()?;
            r.wait(s).map_err(status)?;
            shared.publish(&r);
            shared.state(&mut r)
        })
        .await
        .map_err(|e| Status::internal(e.to_string()))??;
        Ok(Response::new(state))
    }

    async fn get_truth_log(
        &self,
        req: Request<rpb::TruthLogRequest>,
    ) -> Result<Response<rpb::TruthLog>, Status> {
        let r = req.get_ref();
        let limit = match r.limit as usize {
            0 => TRUTH_PAGE,
            n => n.min(TRUTH_PAGE),
        };
        let (page, total, offset) = self.0.lock()?.truth_page(r.offset, limit);
        Ok(Response::new(rpb::TruthLog {
            samples: page.iter().map(wire::truth_msg).collect(),
            total,
            offset,
        }))
    }
}

/// Steps the physics with the wall clock until `stop`.
fn run_realtime(shared: Arc<Shared>, stop: Arc<AtomicBool>) {
    let tick = Duration::from_secs_f64(REALTIME_PERIOD);
    let mut next = Instant::now();
    while !stop.load(Ordering::Relaxed) {
        next += tick;
        match shared.robot.lock() {
            Ok(mut r) => {
                // A SimRobot's wait cannot fail.
                let _ = r.wait(REALTIME_PERIOD);
                shared.publish(&r);
            }
            Err(_) => return,
        }
        let now = Instant::now();
        if next > now {
            std::thread::sleep(next - now);
        } else if now - next > Duration::from_secs(1) {
            // Far behind (a suspended process): do not race to catch up.
            next = now;
        }
    }
}

/// Serves `robot` on `listen` until SIGTERM or SIGINT.
pub async fn serve(robot: SimRobot, listen: SocketAddr, clock: ClockMode) -> anyhow::Result<()> {
    let mut signal = crate::service::ShutdownSignal::listen()?;
    let (t, f) = robot.frame();
    let (frames, _) = watch::channel(wire::frame_msg(t, f));
    let shared = Arc::new(Shared {
        robot: Mutex::new(robot),
        frames,
        clock,
    });
    let stop = Arc::new(AtomicBool::new(false));
    let driver = (clock == ClockMode::Realtime).then(|| {
        let (shared, stop) = (shared.clone(), stop.clone());
        std::thread::spawn(move || run_realtime(shared, stop))
    });
    let (health_reporter, health) = tonic_health::server::health_reporter();
    health_reporter.set_serving::<RobotServer<Service>>().await;
    let reflection = tonic_reflection::server::Builder::configure()
        .register_encoded_file_descriptor_set(crate::wire::ROBOT_DESCRIPTOR_SET)
        .build_v1()?;
    let listener = tokio::net::TcpListener::bind(listen).await?;
    let local = listener.local_addr()?;
    let incoming = crate::service::incoming::bounded(
        listener,
        crate::service::incoming::ConnLimits::default().within_fd_limit(),
    );
    tracing::info!(%local, ?clock, "serving tactool.robot.v1.Robot (simulator)");
    println!("listening on {local}");
    crate::service::incoming::server()
        .add_service(health)
        .add_service(reflection)
        .add_service(RobotServer::new(Service(shared)))
        .serve_with_incoming_shutdown(incoming, async move {
            let s = signal.recv().await;
            tracing::info!("{s}: stopping");
        })
        .await?;
    stop.store(true, Ordering::Relaxed);
    if let Some(d) = driver {
        let _ = d.join();
    }
    Ok(())
}
