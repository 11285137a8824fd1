//! A worker process: one solve at a time (Ipopt 3.11 + MUMPS is not
//! thread-safe), so that a crash in native code costs one request and not
//! the server. It connects to the server's Unix socket, says hello, then
//! answers jobs; a reader thread turns Cancel frames into the solver's stop
//! flag. When the server goes away (EOF) the worker exits.
use super::frame::{read_sync, write_sync};
use crate::model::SolveOptions;
use crate::wire::{pb, planner, wpb};
use ipopt_ffi::LinearSolver;
use std::os::unix::net::UnixStream;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::Path;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{mpsc, Arc};
use std::time::{Duration, Instant};

/// Runs the worker loop until the server closes the socket.
pub fn serve_jobs(socket: &Path, id: u32, linear_solver: LinearSolver) -> anyhow::Result<()> {
    let stream = UnixStream::connect(socket)?;
    let mut writer = stream.try_clone()?;
    let mut reader = stream;
    write_sync(
        &mut writer,
        &wpb::Hello {
            worker: id,
            pid: std::process::id(),
        },
    )?;
    let server = rustix::process::getppid();
    let socket_dir = socket.parent().map(Path::to_path_buf);
    let cancel = Arc::new(AtomicBool::new(false));
    let current = Arc::new(AtomicU64::new(u64::MAX));
    let (tx, rx) = mpsc::channel::<Work>();
    {
        let (cancel, current) = (cancel.clone(), current.clone());
        std::thread::spawn(move || {
            while let Ok(msg) = read_sync::<wpb::ToWorker>(&mut reader) {
                match msg.msg {
                    Some(wpb::to_worker::Msg::Job(job)) => {
                        current.store(job.id, Ordering::SeqCst);
                        cancel.store(false, Ordering::SeqCst);
                        if tx.send(Work::Job(Box::new(job))).is_err() {
                            break;
                        }
                    }
                    Some(wpb::to_worker::Msg::Ping(p)) => {
                        if tx.send(Work::Ping(p.id)).is_err() {
                            break;
                        }
                    }
                    Some(wpb::to_worker::Msg::Cancel(c))
                        if current.load(Ordering::SeqCst) == c.id =>
                    {
                        cancel.store(true, Ordering::SeqCst);
                    }
                    Some(wpb::to_worker::Msg::Cancel(_)) | None => {}
                }
            }
            // The server is gone: stop the solve running, if any, so
            // that the loop below ends and cleans up.
            cancel.store(true, Ordering::SeqCst);
        });
    }
    let mut result = Ok(());
    for work in rx {
        let reply = match work {
            Work::Job(job) => execute(*job, cancel.clone(), linear_solver),
            Work::Ping(id) => wpb::Reply { id, result: None },
        };
        if let Err(e) = write_sync(&mut writer, &reply) {
            result = Err(e.into());
            break;
        }
    }
    // Killed, the server could not clean up: it left its directory (the
    // socket and the workers' TMPDIRs), and the first orphan out removes
    // it. Here, not in the reader, so that no solve still writes in it and
    // the process cannot exit half-way (a failed reply returns at once).
    // The kernel hands a dead server's children on a moment after it
    // closes their sockets.
    let orphaned = (0..200).any(|_| {
        std::thread::sleep(Duration::from_millis(10));
        rustix::process::getppid() != server
    });
    if orphaned {
        if let Some(dir) = socket_dir.as_deref() {
            super::pool::remove_tree(dir);
        }
    }
    result
}

/// What the reader thread hands the solving loop.
enum Work {
    Job(Box<wpb::Job>),
    /// A liveness check: answered at once (the server sends it only to an
    /// idle worker).
    Ping(u64),
}

fn execute(job: wpb::Job, cancel: Arc<AtomicBool>, linear_solver: LinearSolver) -> wpb::Reply {
    let opts = SolveOptions {
        linear_solver,
        deadline: Some(Instant::now() + Duration::from_millis(job.budget_ms)),
        cancel: Some(cancel),
        ..SolveOptions::default()
    };
    let id = job.id;
    let result = catch_unwind(AssertUnwindSafe(|| match job.request {
        Some(wpb::job::Request::Plan(r)) => plan(&r, opts).map(wpb::reply::Result::Plan),
        Some(wpb::job::Request::Mpc(r)) => mpc(&r, opts).map(wpb::reply::Result::Mpc),
        None => Err(tonic::Status::internal("empty job")),
    }));
    let result = match result {
        Ok(Ok(r)) => r,
        Ok(Err(status)) => wpb::reply::Result::Error(wpb::Error {
            code: status.code() as i32,
            message: status.message().to_owned(),
        }),
        Err(_) => wpb::reply::Result::Error(wpb::Error {
            code: tonic::Code::Internal as i32,
            message: "the worker panicked while solving".into(),
        }),
    };
    wpb::Reply {
        id,
        result: Some(result),
    }
}

/// Checks a plan request (the one conversion of it) and solves it.
fn plan(r: &pb::PlanRequest, base: SolveOptions) -> Result<pb::PlanResponse, tonic::Status> {
    let input = planner::plan_input(r, base)?;
    let p =
        crate::model::plan::plan(&input.scenario, &input.options).map_err(planner::model_error)?;
    Ok(planner::plan_response(&input.scenario, &p))
}

/// Checks an MPC request (the one conversion of it) and solves it.
fn mpc(r: &pb::MpcRequest, base: SolveOptions) -> Result<pb::MpcResponse, tonic::Status> {
    let input = planner::mpc_input(r, base)?;
    let rep = crate::model::mpc::solve_step(&input.step(), &input.options)
        .map_err(planner::model_error)?;
    Ok(planner::mpc_response(&input.scenario, &rep))
}
