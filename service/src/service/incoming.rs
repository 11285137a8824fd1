//! The servers' connections, bounded: at most `max` open at once (the rest
//! wait in the kernel's backlog), a connection that sends nothing within
//! `handshake` or then nothing for `idle` closed (HTTP/2 keepalive pings keep
//! a live client's connection busy), and accept errors (EMFILE under a
//! descriptor limit) logged at most once a second, each followed by a pause.
//! Without these, 300 silent connections under a 256-descriptor limit made
//! 799,240 "Error accepting connection" lines in 10 s, health and metrics
//! stopped answering and the pool could not respawn a worker.
use std::future::Future;
use std::io;
use std::pin::Pin;
use std::sync::Arc;
use std::task::{Context, Poll};
use std::time::Duration;
use tokio::io::{AsyncRead, AsyncWrite, ReadBuf};
use tokio::net::{TcpListener, TcpStream};
use tokio::sync::{mpsc, OwnedSemaphorePermit, Semaphore};
use tokio::time::{Instant, Sleep};
use tokio_stream::wrappers::ReceiverStream;

/// How a server's connections are bounded.
#[derive(Debug, Clone, Copy)]
pub struct ConnLimits {
    /// Connections open at once.
    pub max: usize,
    /// The longest a new connection may stay silent.
    pub handshake: Duration,
    /// The longest an open connection may send nothing.
    pub idle: Duration,
}

impl Default for ConnLimits {
    fn default() -> Self {
        Self {
            max: 512,
            handshake: Duration::from_secs(5),
            idle: Duration::from_secs(60),
        }
    }
}

/// The HTTP/2 keepalive every server sends: a ping this often, the
/// connection closed when one is not answered in [`KEEPALIVE_TIMEOUT`].
pub const KEEPALIVE: Duration = Duration::from_secs(20);
pub const KEEPALIVE_TIMEOUT: Duration = Duration::from_secs(10);

/// A server builder with [`KEEPALIVE`] (the servers' common settings).
pub fn server() -> tonic::transport::Server {
    tonic::transport::Server::builder()
        .http2_keepalive_interval(Some(KEEPALIVE))
        .http2_keepalive_timeout(Some(KEEPALIVE_TIMEOUT))
}

/// Descriptors kept free of connections: the workers' sockets, their
/// respawns, the metrics listener, files.
const RESERVED_FDS: u64 = 64;

impl ConnLimits {
    /// `max` at most the process's descriptor limit less [`RESERVED_FDS`]
    /// (at least 8).
    pub fn within_fd_limit(self) -> Self {
        let soft = rustix::process::getrlimit(rustix::process::Resource::Nofile)
            .current
            .unwrap_or(u64::MAX);
        let room = soft.saturating_sub(RESERVED_FDS).max(8);
        Self {
            max: self.max.min(usize::try_from(room).unwrap_or(usize::MAX)),
            ..self
        }
    }
}

/// The listener's connections, bounded by `limits`, as a stream for
/// tonic's `serve_with_incoming`.
pub fn bounded(listener: TcpListener, limits: ConnLimits) -> ReceiverStream<io::Result<Bounded>> {
    let (tx, rx) = mpsc::channel(1);
    tokio::spawn(accept_loop(listener, limits, tx));
    ReceiverStream::new(rx)
}

async fn accept_loop(
    listener: TcpListener,
    limits: ConnLimits,
    tx: mpsc::Sender<io::Result<Bounded>>,
) {
    let slots = Arc::new(Semaphore::new(limits.max));
    let mut errors = ErrorLog::default();
    loop {
        let permit = tokio::select! {
            p = slots.clone().acquire_owned() => match p {
                Ok(p) => p,
                Err(_) => return,
            },
            _ = tx.closed() => return,
        };
        let accepted = tokio::select! {
            a = listener.accept() => a,
            _ = tx.closed() => return,
        };
        match accepted {
            Ok((stream, _)) => {
                // Without TCP_NODELAY a reply waits for the peer's delayed
                // ACK (~40 ms).
                let _ = stream.set_nodelay(true);
                let conn = Bounded::new(stream, limits, permit);
                if tx.send(Ok(conn)).await.is_err() {
                    return;
                }
            }
            Err(e) => {
                errors.note(&e);
                // EMFILE and its kind repeat at once: give descriptors a
                // moment to come back.
                tokio::time::sleep(Duration::from_millis(100)).await;
            }
        }
    }
}

/// Accept errors, logged the first time and then at most once a second
/// with the count since.
#[derive(Default)]
struct ErrorLog {
    last: Option<Instant>,
    since: u64,
}

impl ErrorLog {
    fn note(&mut self, e: &io::Error) {
        self.since += 1;
        let due = self
            .last
            .is_none_or(|t| t.elapsed() >= Duration::from_secs(1));
        if due {
            tracing::error!(count = self.since, "cannot accept a connection: {e}");
            self.last = Some(Instant::now());
            self.since = 0;
        }
    }
}

/// A connection that closes itself when its peer stays silent too long,
/// holding one of the server's connection slots while open.
pub struct Bounded {
    stream: TcpStream,
    deadline: Pin<Box<Sleep>>,
    idle: Duration,
    _slot: OwnedSemaphorePermit,
}

impl Bounded {
    fn new(stream: TcpStream, limits: ConnLimits, slot: OwnedSemaphorePermit) -> Self {
        Self {
            stream,
            deadline: Box::pin(tokio::time::sleep(limits.handshake)),
            idle: limits.idle,
            _slot: slot,
        }
    }
}

impl AsyncRead for Bounded {
    fn poll_read(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        buf: &mut ReadBuf<'_>,
    ) -> Poll<io::Result<()>> {
        let before = buf.filled().len();
        match Pin::new(&mut self.stream).poll_read(cx, buf) {
            Poll::Ready(r) => {
                if buf.filled().len() > before {
                    let next = Instant::now() + self.idle;
                    self.deadline.as_mut().reset(next);
                }
                Poll::Ready(r)
            }
            Poll::Pending => match self.deadline.as_mut().poll(cx) {
                Poll::Ready(()) => Poll::Ready(Err(io::Error::new(
                    io::ErrorKind::TimedOut,
                    "the peer sent nothing for too long",
                ))),
                Poll::Pending => Poll::Pending,
            },
        }
    }
}

impl AsyncWrite for Bounded {
    fn poll_write(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        buf: &[u8],
    ) -> Poll<io::Result<usize>> {
        Pin::new(&mut self.stream).poll_write(cx, buf)
    }

    fn poll_flush(mut self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<io::Result<()>> {
        Pin::new(&mut self.stream).poll_flush(cx)
    }

    fn poll_shutdown(mut self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<io::Result<()>> {
        Pin::new(&mut self.stream).poll_shutdown(cx)
    }

    fn poll_write_vectored(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        bufs: &[io::IoSlice<'_>],
    ) -> Poll<io::Result<usize>> {
        Pin::new(&mut self.stream).poll_write_vectored(cx, bufs)
    }

    fn is_write_vectored(&self) -> bool {
        self.stream.is_write_vectored()
    }
}

impl tonic::transport::server::Connected for Bounded {
    type ConnectInfo = tonic::transport::server::TcpConnectInfo;

    fn connect_info(&self) -> Self::ConnectInfo {
        self.stream.connect_info()
    }
}
