//! The pool of worker processes: a bounded queue in front, one job per
//! worker, a dead worker replaced and its request failed cleanly.
use super::frame;
use super::wpb;
use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::Arc;
use std::time::Duration;
use tokio::net::unix::{OwnedReadHalf, OwnedWriteHalf};
use tokio::net::UnixListener;
use tokio::process::{Child, Command};
use tokio::sync::{mpsc, oneshot, Mutex, Semaphore};
use tonic::Status;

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
}

/// Worker processes behind a bounded queue.
pub struct Pool {
    config: PoolConfig,
    admission: Arc<Semaphore>,
    idle_tx: mpsc::UnboundedSender<Worker>,
    idle_rx: Mutex<mpsc::UnboundedReceiver<Worker>>,
    listener: Mutex<UnixListener>,
    socket: PathBuf,
    _dir: TempDir,
    exe: PathBuf,
    next_job: AtomicU64,
    waiting: AtomicUsize,
}

/// A private directory for the socket, removed on drop.
struct TempDir(PathBuf);

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

impl Pool {
    /// Starts `config.workers` worker processes (`tactool worker`).
    pub async fn start(config: PoolConfig) -> anyhow::Result<Arc<Self>> {
        anyhow::ensure!(config.workers >= 1, "--workers must be at least 1");
        let dir =
            std::env::temp_dir().join(format!("tactool-{}-{}", std::process::id(), rand_suffix()));
        std::fs::create_dir_all(&dir)?;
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
            _dir: TempDir(dir),
            exe: std::env::current_exe()?,
            next_job: AtomicU64::new(1),
            waiting: AtomicUsize::new(0),
        });
        for id in 0..pool.config.workers as u32 {
            let w = pool.spawn(id).await?;
            pool.release(w);
        }
        Ok(pool)
    }

    async fn spawn(&self, id: u32) -> anyhow::Result<Worker> {
        let listener = self.listener.lock().await;
        let child = Command::new(&self.exe)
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
        let (stream, _) = tokio::time::timeout(Duration::from_secs(20), listener.accept())
            .await
            .map_err(|_| anyhow::anyhow!("worker {id} did not connect within 20 s"))??;
        let (mut rx, tx) = stream.into_split();
        let hello: wpb::Hello = frame::read(&mut rx).await?;
        anyhow::ensure!(
            hello.worker == id,
            "worker {} answered for {id}",
            hello.worker
        );
        tracing::info!(worker = id, pid = hello.pid, "worker started");
        Ok(Worker {
            id,
            pid: hello.pid,
            child,
            rx,
            tx,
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
        let id = job.id;
        let sent = frame::write(
            &mut w.tx,
            &wpb::ToWorker {
                msg: Some(wpb::to_worker::Msg::Job(job)),
            },
        )
        .await;
        // A worker that does not answer long after its budget is stuck.
        let hard_limit = tokio::time::sleep(budget + Duration::from_secs(10));
        tokio::pin!(hard_limit);
        let mut cancelled = false;
        let outcome = if sent.is_err() {
            Err("the worker's socket is closed".to_owned())
        } else {
            loop {
                tokio::select! {
                    reply = frame::read::<wpb::Reply>(&mut w.rx) => break reply.map_err(|e| e.to_string()),
                    _ = done.closed(), if !cancelled => {
                        cancelled = true;
                        let cancel = wpb::ToWorker { msg: Some(wpb::to_worker::Msg::Cancel(wpb::Cancel { id })) };
                        if frame::write(&mut w.tx, &cancel).await.is_err() {
                            break Err("the worker's socket is closed".to_owned());
                        }
                    }
                    _ = &mut hard_limit => break Err("the worker did not answer in time and was killed".to_owned()),
                }
            }
        };
        match outcome {
            Ok(reply) if reply.id == id => {
                let _ = done.send(Ok(reply));
                self.release(w);
            }
            other => {
                let why = match other {
                    Ok(r) => format!("answered job {} for {id}", r.id),
                    Err(e) => e,
                };
                let _ = w.child.start_kill();
                let status = w
                    .child
                    .wait()
                    .await
                    .map(|s| s.to_string())
                    .unwrap_or_else(|e| e.to_string());
                tracing::error!(worker = w.id, pid = w.pid, %status, "worker lost: {why}");
                let _ = done.send(Err(Status::unavailable(format!(
                    "the solver process (worker {}, pid {}) died during this request ({status}); retry",
                    w.id, w.pid
                ))));
                metrics::counter!("tactool_worker_restarts_total").increment(1);
                let replacement = self.spawn(w.id).await?;
                self.release(replacement);
            }
        }
        Ok(())
    }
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
