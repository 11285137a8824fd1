//! Child processes of this binary, a few at a time: Ipopt solves one
//! problem at a time per process (README, "Solver notes"), so a bench's
//! independent items run in parallel as processes. Each child's progress
//! lines (its [`Progress`] on a pipe writes one per item) drive the
//! parent's bar.
use crate::progress::Progress;
use std::collections::VecDeque;
use std::io::{BufRead, BufReader, Read};
use std::process::{Command, ExitStatus, Stdio};
use std::sync::{mpsc, Mutex};

/// What a child said: its stdout whole, its exit status, and the lines of
/// its stderr that were not progress.
pub struct Answer {
    pub stdout: String,
    pub status: ExitStatus,
    pub stderr: Vec<String>,
}

enum Msg {
    Step(String),
    Done(usize, std::io::Result<Answer>),
}

/// Runs `commands`, at most `jobs` at once, calling `progress` with each
/// item a child reports; the answers in the commands' order.
pub fn run(
    jobs: usize,
    commands: Vec<Command>,
    progress: &mut dyn FnMut(&str),
) -> Vec<std::io::Result<Answer>> {
    let n = commands.len();
    let queue = Mutex::new(commands.into_iter().enumerate().collect::<VecDeque<_>>());
    let mut answers: Vec<Option<std::io::Result<Answer>>> = (0..n).map(|_| None).collect();
    std::thread::scope(|s| {
        let (tx, rx) = mpsc::channel();
        for _ in 0..jobs.clamp(1, n.max(1)) {
            let (tx, queue) = (tx.clone(), &queue);
            s.spawn(move || loop {
                let next = queue.lock().ok().and_then(|mut q| q.pop_front());
                let Some((i, cmd)) = next else { break };
                let answer = one(cmd, &tx);
                if tx.send(Msg::Done(i, answer)).is_err() {
                    break;
                }
            });
        }
        drop(tx);
        for m in rx {
            match m {
                Msg::Step(what) => progress(&what),
                Msg::Done(i, a) => answers[i] = Some(a),
            }
        }
    });
    answers
        .into_iter()
        .map(|a| a.unwrap_or_else(|| Err(std::io::Error::other("the child was not run"))))
        .collect()
}

/// One child: its stdout read whole beside its stderr, line by line.
fn one(mut cmd: Command, tx: &mpsc::Sender<Msg>) -> std::io::Result<Answer> {
    let mut child = cmd
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()?;
    let (Some(mut stdout), Some(stderr)) = (child.stdout.take(), child.stderr.take()) else {
        return Err(std::io::Error::other("the child's pipes are missing"));
    };
    let mut other = Vec::new();
    let text = std::thread::scope(|s| {
        let reader = s.spawn(move || {
            let mut t = String::new();
            stdout.read_to_string(&mut t).map(|_| t)
        });
        for line in BufReader::new(stderr).lines() {
            let Ok(line) = line else { break };
            match Progress::item(&line) {
                Some(what) => {
                    let _ = tx.send(Msg::Step(what.to_owned()));
                }
                None => other.push(line),
            }
        }
        reader.join()
    });
    let status = child.wait()?;
    let stdout =
        text.map_err(|_| std::io::Error::other("the child's stdout reader panicked"))??;
    Ok(Answer {
        stdout,
        status,
        stderr: other,
    })
}
