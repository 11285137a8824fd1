//! A robot served over gRPC (`tactool.robot.v1.Robot`) by another process.
use crate::robot::{GripperCommand, Reading, Robot, RobotError, SpeedLimits};
use crate::sim::Truth;
use crate::tactile::TactileFrame;
use crate::wire::robot as wire;
use crate::wire::rpb;
use rpb::robot_client::RobotClient;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use tonic::transport::Channel;

/// How long a call waits by default (`RemoteRobot::timeout`).
const TIMEOUT: Duration = Duration::from_secs(1);

/// The newest frame from the stream (robot time, message).
type Newest = Arc<Mutex<Option<rpb::TactileFrame>>>;

pub struct RemoteRobot {
    rt: tokio::runtime::Runtime,
    client: RobotClient<Channel>,
    info: rpb::Info,
    rest: Vec<[f64; 2]>,
    newest: Newest,
    /// Real time: when the last wait ended (the next one is counted from it,
    /// so that the loop keeps its rate whatever the time spent in between).
    deadline: Option<Instant>,
    /// The longest a call may take (a read also waits this long for the
    /// tactile frame the robot says it has): past it the robot is lost.
    pub timeout: Duration,
}

impl RemoteRobot {
    /// Connects (e.g. `http://127.0.0.1:50061`) and subscribes to the pads.
    pub fn connect(url: &str) -> Result<Self, RobotError> {
        // Two threads: the tactile stream is read while the caller waits.
        let rt = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(1)
            .enable_all()
            .build()?;
        let endpoint = Channel::from_shared(url.to_string())
            .map_err(|e| RobotError::Protocol(format!("robot address {url:?}: {e}")))?
            .tcp_nodelay(true)
            .connect_timeout(Duration::from_secs(5));
        // A truth log holds 100 samples a second of the episode.
        let mut client = rt
            .block_on(RobotClient::connect(endpoint))
            .map_err(|e| RobotError::Unreachable(format!("{url}: {e}")))?
            .max_decoding_message_size(64 << 20);
        let within = |what: &str| {
            let what = what.to_owned();
            move |_| RobotError::Protocol(format!("{what}: no answer within {TIMEOUT:?}"))
        };
        let info = rt
            .block_on(async {
                tokio::time::timeout(TIMEOUT, client.get_info(rpb::InfoRequest {})).await
            })
            .map_err(within("GetInfo"))?
            .map_err(status)?
            .into_inner();
        let rest = info.marker_rest.iter().map(|v| [v.x, v.y]).collect();
        let newest: Newest = Arc::default();
        let mut stream = rt
            .block_on(async {
                tokio::time::timeout(TIMEOUT, client.stream_tactile(rpb::TactileRequest {})).await
            })
            .map_err(within("StreamTactile"))?
            .map_err(status)?
            .into_inner();
        let sink = newest.clone();
        rt.spawn(async move {
            while let Ok(Some(f)) = stream.message().await {
                if let Ok(mut n) = sink.lock() {
                    *n = Some(f);
                }
            }
        });
        Ok(Self {
            rt,
            client,
            info,
            rest,
            newest,
            deadline: None,
            timeout: TIMEOUT,
        })
    }

    /// Runs the call `f` within [`Self::timeout`] (a frozen robot answers
    /// nothing: without a limit the loop would wait for ever).
    fn call<T, F>(&mut self, what: &str, f: F) -> Result<T, RobotError>
    where
        F: std::future::Future<Output = Result<tonic::Response<T>, tonic::Status>>,
    {
        let t = self.timeout;
        // The timer is made inside the runtime (it needs its clock).
        match self.rt.block_on(async { tokio::time::timeout(t, f).await }) {
            Ok(r) => Ok(r.map_err(status)?.into_inner()),
            Err(_) => Err(RobotError::Protocol(format!(
                "{what}: no answer from the robot within {t:?}"
            ))),
        }
    }

    fn lockstep(&self) -> bool {
        self.info.clock == rpb::Clock::Lockstep as i32
    }

    /// The streamed frame of time `t` or later.
    fn frame_since(&self, t: f64) -> Result<(f64, TactileFrame), RobotError> {
        let until = Instant::now() + self.timeout;
        loop {
            let newest = self
                .newest
                .lock()
                .map_err(|_| RobotError::Protocol("tactile stream reader panicked".into()))?
                .clone();
            match newest {
                Some(f) if f.t >= t => return Ok((f.t, wire::frame(&f, &self.rest)?)),
                _ if Instant::now() > until => {
                    return Err(RobotError::Protocol(format!(
                        "no tactile frame of t = {t:.3} s within {:?}",
                        self.timeout
                    )))
                }
                _ => std::thread::sleep(Duration::from_millis(1)),
            }
        }
    }
}

impl Robot for RemoteRobot {
    fn real_time(&self) -> bool {
        !self.lockstep()
    }

    fn tactile_reference(&mut self) -> Result<TactileFrame, RobotError> {
        let r = self
            .info
            .reference
            .as_ref()
            .ok_or_else(|| RobotError::Protocol("Info.reference is missing".into()))?;
        wire::frame(r, &self.rest)
    }

    fn grasp_stiffness(&mut self) -> Result<f64, RobotError> {
        Ok(self.info.grasp_stiffness)
    }

    fn speed_limits(&mut self) -> Result<SpeedLimits, RobotError> {
        Ok(SpeedLimits::stated(self.info.max_speed, self.info.max_turn))
    }

    fn read(&mut self) -> Result<Reading, RobotError> {
        let mut c = self.client.clone();
        let s = self.call("GetState", c.get_state(rpb::StateRequest {}))?;
        let (frame_t, frame) = self.frame_since(s.tactile_t)?;
        Ok(Reading {
            t: s.t,
            p_s: wire::arr(&s.p_s),
            theta_g: s.theta_g,
            frame,
            frame_t,
            wrench: s.wrench.as_ref().map(|w| [w.x, w.y]),
            commanded: s
                .commanded_p_g
                .as_ref()
                .map(|p| ([p.x, p.y], s.commanded_theta_g)),
            truth: s.truth.as_ref().map(wire::truth),
        })
    }

    fn command(&mut self, c: &GripperCommand) -> Result<(), RobotError> {
        let mut client = self.client.clone();
        self.call("Command", client.command(wire::command_msg(c)))?;
        Ok(())
    }

    fn wait(&mut self, seconds: f64) -> Result<(), RobotError> {
        if self.lockstep() {
            let mut c = self.client.clone();
            self.call("Advance", c.advance(rpb::AdvanceRequest { seconds }))?;
            return Ok(());
        }
        let now = Instant::now();
        let next = self.deadline.unwrap_or(now) + Duration::from_secs_f64(seconds.max(0.0));
        if next > now {
            std::thread::sleep(next - now);
        }
        self.deadline = Some(next.max(now));
        Ok(())
    }

    fn truth_log(&mut self) -> Result<Vec<Truth>, RobotError> {
        if !self.info.has_truth {
            return Ok(Vec::new());
        }
        // Page by page, from where the robot's log starts.
        let mut out = Vec::new();
        let mut offset = 0;
        loop {
            let mut c = self.client.clone();
            let page = self.call(
                "GetTruthLog",
                c.get_truth_log(rpb::TruthLogRequest { offset, limit: 0 }),
            )?;
            out.extend(page.samples.iter().map(wire::truth));
            offset = page.offset + page.samples.len() as u64;
            if page.samples.is_empty() || offset >= page.total {
                return Ok(out);
            }
        }
    }
}

/// A gRPC status as the robot interface's error: no connection (or a
/// broken one) is [`RobotError::Unreachable`], any other a refusal.
fn status(s: tonic::Status) -> RobotError {
    use tonic::Code;
    match s.code() {
        Code::Unavailable | Code::Cancelled | Code::DeadlineExceeded => {
            RobotError::Unreachable(format!("{:?}: {}", s.code(), s.message()))
        }
        _ => RobotError::Refused(format!("{:?}: {}", s.code(), s.message())),
    }
}
