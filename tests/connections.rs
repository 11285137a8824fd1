//! The servers' connections are bounded: silent connections are closed, a
//! flood of them under a small descriptor limit leaves health, metrics and
//! solves answering, and accept errors do not flood the log.
mod common;
use std::io::{BufRead, BufReader, Read};
use std::net::TcpStream;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};
use tactool::service::client;

/// `tactool serve` under `ulimit -n FDS`, its stderr into `log`.
fn serve_limited(fds: u32, metrics: &str, log: &std::path::Path) -> (std::process::Child, String) {
    let exe = env!("CARGO_BIN_EXE_tactool");
    let mut child = Command::new("sh")
        .arg("-c")
        .arg(format!(
            "ulimit -n {fds} && exec \"$0\" serve --listen 127.0.0.1:0 --workers 1 --metrics {metrics}"
        ))
        .arg(exe)
        .stdout(Stdio::piped())
        .stderr(std::fs::File::create(log).unwrap())
        .spawn()
        .unwrap();
    let mut line = String::new();
    BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut line)
        .unwrap();
    let addr = line
        .trim()
        .strip_prefix("listening on ")
        .unwrap()
        .to_owned();
    (child, addr)
}

fn plan_within(url: &str, limit: Duration) -> Result<(), String> {
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .unwrap();
    rt.block_on(async {
        let call = async {
            let mut c = client::connect(url).await.map_err(|e| e.to_string())?;
            c.plan_trajectory(client::plan_request(client::r1()))
                .await
                .map(|_| ())
                .map_err(|e| e.to_string())
        };
        tokio::time::timeout(limit, call)
            .await
            .map_err(|_| format!("no answer within {limit:?}"))?
    })
}

#[test]
fn a_connection_that_stays_silent_is_closed() {
    let s = common::server::Server::start(&["--workers", "1"]);
    let mut silent = TcpStream::connect(&s.addr).unwrap();
    silent
        .set_read_timeout(Some(Duration::from_secs(15)))
        .unwrap();
    let t0 = Instant::now();
    // The server's first frames (its SETTINGS) come at once; then it closes
    // the connection (EOF, or a reset) 5 s after it opened.
    let mut buf = [0u8; 256];
    let closed = loop {
        match silent.read(&mut buf) {
            Ok(0) => break true,
            Ok(_) => continue,
            Err(e) => {
                break !matches!(
                    e.kind(),
                    std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                )
            }
        }
    };
    assert!(closed, "still open after {:?}", t0.elapsed());
    assert!(t0.elapsed() < Duration::from_secs(8), "{:?}", t0.elapsed());
}

#[test]
fn a_flood_of_silent_connections_under_256_descriptors_leaves_the_server_answering() {
    let metrics = common::server::free_addr();
    let log = std::env::temp_dir().join(format!("tactool-flood-{}.log", std::process::id()));
    let (mut child, addr) = serve_limited(256, &metrics, &log);
    let url = format!("http://{addr}");
    // More connections than the process has descriptors, all silent.
    let flood: Vec<TcpStream> = (0..300)
        .filter_map(|_| TcpStream::connect(&addr).ok())
        .collect();
    std::thread::sleep(Duration::from_secs(2));
    let body = common::http_get(&metrics, "/metrics");
    assert!(body.contains("tactool_workers_live 1"), "{body}");
    // Silent ones are closed after 5 s: a real client gets its turn.
    let r = plan_within(&url, Duration::from_secs(20));
    drop(flood);
    common::server::signal(child.id(), common::server::Signal::TERM);
    let _ = child.wait();
    let text = std::fs::read_to_string(&log).unwrap_or_default();
    let _ = std::fs::remove_file(&log);
    assert!(
        r.is_ok(),
        "{r:?}\n{}",
        &text[text.len().saturating_sub(2000)..]
    );
    assert!(text.len() < 100_000, "{} bytes of log", text.len());
    assert!(!text.contains("EMFILE") || text.matches("cannot accept").count() < 50);
}
