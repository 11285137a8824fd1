//! The pool of worker processes: a bounded queue in front, one job per
//! worker, a dead worker replaced and its request failed cleanly.
//!
//! The pool keeps its size: a replacement that fails to start is retried
//! with back-off (health says NOT_SERVING while no worker is live), a worker
//! found dead while idle is replaced before work reaches it (and reaped
//! within [`REAP_EVERY`]), and a worker still busy [`GRACE`] past its budget,
//! or past a cancel, is killed and replaced.
use super::frame;
use super::wpb;
use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::Arc;
use std::time::Duration;
use tokio::net::unix::{OwnedReadHalf, OwnedWriteHalf};
use tokio::net::UnixListener;
use tokio::process::{Child, Command};
use tokio::sync::{mpsc, oneshot, watch, Mutex, Semaphore};
use tonic::Status;

/// How long a worker may go on after its budget, or after a cancel, before
/// it is taken for frozen, killed and replaced.
pub const GRACE: Duration = Duration::from_secs(2);
/// How often idle workers are checked for having died.
pub const REAP_EVERY: Duration = Duration::from_secs(1);
/// The longest an idle worker may take to answer the liveness check before
/// a job (a dead or frozen one is skipped, not given the job).
pub const LIVENESS: Duration = Duration::from_millis(250);
/// The longest a worker's start-up (connect and hello) may take.
const HANDSHAKE: Duration = Duration::from_secs(20);
/// Back-off between failed respawns: doubling from the first to the last.
const BACKOFF: (Duration, Duration) = (Duration::from_millis(100), Duration::from_secs(5));

/// How a pool is sized and bounded.
#[derive(Debug, Clone)]
pub struct PoolConfig {
    pub workers: usize,
    /// Requests that may wait for a worker; beyond: RESOURCE_EXHAUSTED.
    pub queue: usize,
    /// Longest a solve may run (a stop at the next Ipopt iteration after it).
    pub max_solve: Duration,
    /// The workers' KKT solver when a request names none.
    pub linear_solver: ipopt_ffi::LinearSolver,
}

struct Worker {
    id: u32,
    pid: u32,
    child: Child,
    rx: OwnedReadHalf,
    tx: OwnedWriteHalf,
    /// Its TMPDIR (inside the pool's directory): where its solver writes,
    /// removed when the worker is lost, killed mid-solve or not.
    tmp: PathBuf,
}

/// Worker processes behind a bounded queue.
pub struct Pool {
    config: PoolConfig,
    admission: Arc<Semaphore>,
    idle_tx: mpsc::UnboundedSender<Worker>,
    idle_rx: Mutex<mpsc::UnboundedReceiver<Worker>>,
    listener: Mutex<UnixListener>,
    socket: PathBuf,
    dir: TempDir,
    exe: PathBuf,
    next_job: AtomicU64,
    waiting: AtomicUsize,
    /// Workers running (idle or busy).
    live: AtomicUsize,
    /// Whether at least one worker is live (health follows it).
    serving: watch::Sender<bool>,
}

/// A private directory for the socket, removed on drop.
struct TempDir(PathBuf);

impl Drop for TempDir {
    fn drop(&mut self) {
        remove_tree(&self.0);
    }
}

/// Removes `dir` and what is in it, trying again for a moment when it
/// fails: a worker still solving (killed but not yet gone, or orphaned and
/// stopping) writes and removes Ipopt's files in its TMPDIR under it, and
/// `remove_dir_all` stops at the first directory that was not empty when it
/// got there (this left a pool's directory behind in `/tmp`).
pub(crate) fn remove_tree(dir: &std::path::Path) {
    for _ in 0..50 {
        match std::fs::remove_dir_all(dir) {
            Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
                std::thread::sleep(Duration::from_millis(10));
            }
            _ => return,
        }
    }
}

impl Pool {
    /// Starts `config.workers` worker processes (`tactool worker`).
    pub async fn start(config: PoolConfig) -> anyhow::Result<Arc<Self>> {
        anyhow::ensure!(config.workers >= 1, "--workers must be at least 1");
        let dir =
            std::env::temp_dir().join(format!("tactool-{}-{}", std::process::id(), rand_suffix()));
        private_dir(&dir)?;
        let socket = dir.join("workers.sock");
        let listener = UnixListener::bind(&socket)?;
        let (idle_tx, idle_rx) = mpsc::unbounded_channel();
        let pool = Arc::new(Self {
            admission: Arc::new(Semaphore::new(config.workers + config.queue)),
            config,
            idle_tx,
            idle_rx: Mutex::new(idle_rx),
            listener: Mutex::new(listener),
            socket,
            dir: TempDir(dir),
            exe: std::env::current_exe()?,
            next_job: AtomicU64::new(1),
            waiting: AtomicUsize::new(0),
            live: AtomicUsize::new(0),
            serving: watch::channel(false).0,
        });
        for id in 0..pool.config.workers as u32 {
            let w = pool.spawn(id).await?;
            pool.set_live(1);
            pool.release(w);
        }
        let reaper = Arc::downgrade(&pool);
        tokio::spawn(async move {
            loop {
                tokio::time::sleep(REAP_EVERY).await;
                let Some(pool) = reaper.upgrade() else { return };
                pool.reap_idle().await;
            }
        });
        Ok(pool)
    }

    /// Whether at least one worker is live, as it changes.
    pub fn serving(&self) -> watch::Receiver<bool> {
        self.serving.subscribe()
    }

    /// Adds `by` (±1) to the live workers, and tells health and metrics.
    fn set_live(&self, by: isize) {
        let n = if by >= 0 {
            self.live.fetch_add(by as usize, Ordering::Relaxed) + by as usize
        } else {
            self.live.fetch_sub(by.unsigned_abs(), Ordering::Relaxed) - by.unsigned_abs()
        };
        metrics::gauge!("tactool_workers_live").set(n as f64);
        self.serving.send_if_modified(|s| {
            let changed = *s != (n > 0);
            *s = n > 0;
            changed
        });
    }

    /// Starts a worker for slot `id`, retrying with back-off until one
    /// starts (or the pool is dropped), and puts it in the idle queue.
    fn replace(self: &Arc<Self>, id: u32) {
        let pool = Arc::downgrade(self);
        tokio::spawn(async move {
            let mut wait = BACKOFF.0;
            loop {
                let Some(p) = pool.upgrade() else { return };
                match p.spawn(id).await {
                    Ok(w) => {
                        metrics::counter!("tactool_worker_restarts_total").increment(1);
                        p.set_live(1);
                        p.release(w);
                        return;
                    }
                    Err(e) => {
                        metrics::counter!("tactool_worker_start_failures_total").increment(1);
                        tracing::error!(
                            worker = id,
                            "worker did not start: {e:#}; retrying in {wait:?}"
                        );
                    }
                }
                drop(p);
                tokio::time::sleep(wait).await;
                wait = (wait * 2).min(BACKOFF.1);
            }
        });
    }

    /// Takes a worker lost for `why` out of the pool and starts another.
    async fn lose(self: &Arc<Self>, mut w: Worker, why: &str) -> String {
        let _ = w.child.start_kill();
        let status = w
            .child
            .wait()
            .await
            .map(|s| s.to_string())
            .unwrap_or_else(|e| e.to_string());
        tracing::error!(worker = w.id, pid = w.pid, %status, "worker lost: {why}");
        remove_tree(&w.tmp);
        self.set_live(-1);
        self.replace(w.id);
        status
    }

    /// Replaces idle workers that died (reaping them): without it a dead
    /// worker waits, a zombie, for the request it would fail.
    async fn reap_idle(self: &Arc<Self>) {
        // A request waiting for a worker holds the queue: then none is idle.
        let Ok(mut idle) = self.idle_rx.try_lock() else {
            return;
        };
        let (mut alive, mut dead) = (Vec::new(), Vec::new());
        while let Ok(mut w) = idle.try_recv() {
            if matches!(w.child.try_wait(), Ok(None)) {
                alive.push(w);
            } else {
                dead.push(w);
            }
        }
        drop(idle);
        for w in alive {
            self.release(w);
        }
        for w in dead {
            self.lose(w, "died while idle").await;
        }
    }

    async fn spawn(&self, id: u32) -> anyhow::Result<Worker> {
        let listener = self.listener.lock().await;
        let tmp = self.dir.0.join(format!(
            "w{id}-{}",
            self.next_job.fetch_add(1, Ordering::Relaxed)
        ));
        private_dir(&tmp)?;
        let mut child = Command::new(&self.exe)
            .env("TMPDIR", &tmp)
            .arg("worker")
            .arg("--socket")
            .arg(&self.socket)
            .arg("--id")
            .arg(id.to_string())
            .arg("--linear-solver")
            .arg(self.config.linear_solver.name())
            .stdin(std::process::Stdio::null())
            .kill_on_drop(true)
            .spawn()?;
        let pid = child.id().unwrap_or(0);
        // Connections that are not this worker's (another process on the
        // socket, a worker given up on before) are dropped, not taken.
        let handshake = async {
            loop {
                let (stream, _) = listener.accept().await?;
                let (mut rx, tx) = stream.into_split();
                match tokio::time::timeout(
                    Duration::from_secs(2),
                    frame::read::<wpb::Hello>(&mut rx),
                )
                .await
                {
                    Ok(Ok(h)) if h.pid == pid && h.worker == id => return anyhow::Ok((rx, tx)),
                    Ok(Ok(h)) => tracing::warn!(
                        worker = id,
                        "dropped a hello from pid {} (worker {})",
                        h.pid,
                        h.worker
                    ),
                    Ok(Err(e)) => tracing::warn!(
                        worker = id,
                        "dropped a connection to the workers' socket: {e}"
                    ),
                    Err(_) => tracing::warn!(
                        worker = id,
                        "dropped a silent connection to the workers' socket"
                    ),
                }
            }
        };
        let (rx, tx) = tokio::select! {
            r = tokio::time::timeout(HANDSHAKE, handshake) => r
                .map_err(|_| anyhow::anyhow!("worker {id} did not connect within {HANDSHAKE:?}"))??,
            exit = child.wait() => anyhow::bail!("worker {id} exited before connecting ({})", exit?),
        };
        tracing::info!(worker = id, pid, "worker started");
        Ok(Worker {
            id,
            pid,
            child,
            rx,
            tx,
            tmp,
        })
    }

    fn release(&self, w: Worker) {
        // Fails only when the pool is gone, and then so is the worker.
        let _ = self.idle_tx.send(w);
    }

    /// Requests waiting for a worker.
    pub fn queue_depth(&self) -> usize {
        self.waiting.load(Ordering::Relaxed)
    }

    /// Runs one request on a worker. `budget` bounds the solve; dropping the
    /// returned future cancels the solve (the worker stops at its next
    /// iteration and returns to the pool).
    pub async fn submit(
        self: &Arc<Self>,
        request: wpb::job::Request,
        budget: Duration,
    ) -> Result<wpb::Reply, Status> {
        let permit = self.admission.clone().try_acquire_owned().map_err(|_| {
            Status::resource_exhausted(format!(
                "server busy: {} workers and {} queued requests are all taken",
                self.config.workers, self.config.queue
            ))
        })?;
        let budget = budget.min(self.config.max_solve);
        let job = wpb::Job {
            id: self.next_job.fetch_add(1, Ordering::Relaxed),
            budget_ms: budget.as_millis() as u64,
            request: Some(request),
        };
        let (done_tx, done_rx) = oneshot::channel();
        let pool = self.clone();
        tokio::spawn(async move {
            let _permit = permit;
            let result = pool.run(job, budget, done_tx).await;
            if let Err(e) = result {
                tracing::warn!("job bookkeeping failed: {e}");
            }
        });
        match done_rx.await {
            Ok(r) => r,
            Err(_) => Err(Status::internal("the job was lost")),
        }
    }

    async fn run(
        self: Arc<Self>,
        job: wpb::Job,
        budget: Duration,
        mut done: oneshot::Sender<Result<wpb::Reply, Status>>,
    ) -> anyhow::Result<()> {
        self.waiting.fetch_add(1, Ordering::Relaxed);
        metrics::gauge!("tactool_queue_depth").set(self.queue_depth() as f64);
        let worker = tokio::select! {
            w = async { self.idle_rx.lock().await.recv().await } => w,
            _ = done.closed() => None,
        };
        self.waiting.fetch_sub(1, Ordering::Relaxed);
        metrics::gauge!("tactool_queue_depth").set(self.queue_depth() as f64);
        let Some(mut w) = worker else {
            return Ok(()); // the caller left while queued
        };
        if let Err(why) = alive(&mut w, job.id).await {
            // Dead or frozen while idle: not this request's fault. Queue
            // it again (another worker, or this one's replacement).
            self.lose(w, why).await;
            return Box::pin(self.run(job, budget, done)).await;
        }
        let id = job.id;
        let outcome = exchange(&mut w, job, budget, &mut done).await;
        match outcome {
            Ok(reply) if reply.id == id => {
                let _ = done.send(Ok(reply));
                self.release(w);
            }
            Ok(reply) => {
                let why = format!("answered job {} for {id}", reply.id);
                let status = self.lose(w, &why).await;
                let _ = done.send(Err(Status::unavailable(format!(
                    "the solver process lost track of this request ({status}); retry"
                ))));
            }
            Err(Lost::Died(why)) => {
                let (wid, pid) = (w.id, w.pid);
                let status = self.lose(w, &why).await;
                let _ = done.send(Err(Status::unavailable(format!(
                    "the solver process (worker {wid}, pid {pid}) died during this request ({status}); retry"
                ))));
            }
            Err(Lost::Frozen) => {
                let (wid, pid) = (w.id, w.pid);
                self.lose(w, "did not answer within its budget and grace")
                    .await;
                let _ = done.send(Err(Status::deadline_exceeded(format!(
                    "timeout: the solver process (worker {wid}, pid {pid}) did not stop within \
                     its budget of {budget:?} + {GRACE:?}; it was killed and replaced"
                ))));
            }
        }
        Ok(())
    }
}

/// Whether idle worker `w` is alive and answering: not exited, and its
/// answer to a ping (id `id`) within [`LIVENESS`]. A worker that died a
/// moment before dispatch, or froze while idle, would cost the request
/// (UNAVAILABLE, or its whole budget and grace) while another is idle.
async fn alive(w: &mut Worker, id: u64) -> Result<(), &'static str> {
    if !matches!(w.child.try_wait(), Ok(None)) {
        return Err("died while idle");
    }
    let ping = wpb::ToWorker {
        msg: Some(wpb::to_worker::Msg::Ping(wpb::Ping { id })),
    };
    let answer = tokio::time::timeout(LIVENESS, async {
        frame::write(&mut w.tx, &ping).await.ok()?;
        frame::read::<wpb::Reply>(&mut w.rx).await.ok()
    })
    .await;
    match answer {
        Ok(Some(r)) if r.id == id && r.result.is_none() => Ok(()),
        Ok(Some(_)) => Err("answered a ping with something else"),
        Ok(None) => Err("died while idle (its socket is closed)"),
        Err(_) => Err("did not answer a liveness check while idle (frozen)"),
    }
}

/// A directory only this user can enter (0700), made anew.
fn private_dir(dir: &std::path::Path) -> std::io::Result<()> {
    use std::os::unix::fs::DirBuilderExt;
    std::fs::DirBuilder::new().mode(0o700).create(dir)
}

/// Sends `job` to worker `w` and waits for its reply: a cancel when the
/// caller leaves, and a worker that does not answer soon after its budget
/// (or after a cancel) is frozen or stuck.
async fn exchange(
    w: &mut Worker,
    job: wpb::Job,
    budget: Duration,
    done: &mut oneshot::Sender<Result<wpb::Reply, Status>>,
) -> Result<wpb::Reply, Lost> {
    let id = job.id;
    let sent = frame::write(
        &mut w.tx,
        &wpb::ToWorker {
            msg: Some(wpb::to_worker::Msg::Job(job)),
        },
    )
    .await;
    if sent.is_err() {
        return Err(Lost::Died("the worker's socket is closed".to_owned()));
    }
    let hard_limit = tokio::time::sleep(budget.saturating_add(GRACE));
    tokio::pin!(hard_limit);
    let mut cancelled = false;
    loop {
        tokio::select! {
            reply = frame::read::<wpb::Reply>(&mut w.rx) => break reply.map_err(|e| Lost::Died(e.to_string())),
            _ = done.closed(), if !cancelled => {
                cancelled = true;
                let cancel = wpb::ToWorker { msg: Some(wpb::to_worker::Msg::Cancel(wpb::Cancel { id })) };
                if frame::write(&mut w.tx, &cancel).await.is_err() {
                    break Err(Lost::Died("the worker's socket is closed".to_owned()));
                }
                let sooner = tokio::time::Instant::now() + GRACE;
                if sooner < hard_limit.deadline() {
                    hard_limit.as_mut().reset(sooner);
                }
            }
            _ = &mut hard_limit => break Err(Lost::Frozen),
        }
    }
}

/// How a busy worker was lost.
enum Lost {
    /// Its socket closed or broke (the process died).
    Died(String),
    /// It did not answer within its budget (or a cancel) plus [`GRACE`].
    Frozen,
}

fn rand_suffix() -> u64 {
    use std::hash::{BuildHasher, Hasher};
    let mut h = std::collections::hash_map::RandomState::new().build_hasher();
    h.write_u128(
        std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_nanos())
            .unwrap_or(0),
    );
    h.finish()
}
