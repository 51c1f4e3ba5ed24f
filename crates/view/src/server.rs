//! The HTTP side: hyper's HTTP/1.1 connections on a tokio runtime of one thread, each
//! request answered by [`crate::routes::route`] on tokio's blocking pool (thumbnails are made
//! there), and a [`Reply`] turned into a response: bytes in memory, or a file of the run
//! streamed from disk.
//!
//! An idle kept-alive connection holds no thread: a browser's six connections, opened at
//! once for a grid of thumbnails, are each served as they come. Every request is checked
//! for its `Host` first ([`Hosts`]): a page of another site that a DNS name rebound to
//! `127.0.0.1` cannot read the run.

use std::convert::Infallible;
use std::io;
use std::pin::Pin;
use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::task::{Context, Poll, ready};
use std::time::Duration;

use bytes::Bytes;
use http_body::{Frame, SizeHint};
use hyper::body::Incoming;
use hyper::header::{HeaderName, HeaderValue};
use hyper::{Request, Response, StatusCode};
use hyper_util::rt::{TokioIo, TokioTimer};
use tokio::io::{AsyncRead, ReadBuf};

use crate::hosts::Hosts;
use crate::routes::{self, Body, Reply};
use crate::state::State;

/// How long a client may take to send a request's head.
const HEAD_TIMEOUT: Duration = Duration::from_secs(30);
/// How long a stop waits for the requests in progress.
const DRAIN: Duration = Duration::from_secs(2);
/// Bytes of a file read per chunk of a response.
const CHUNK: usize = 64 << 10;

/// What every connection shares.
pub(crate) struct Shared {
    /// The run.
    pub(crate) state: State,
    /// The `Host` values answered.
    pub(crate) hosts: Hosts,
}

/// Asked to stop: a flag and a wake-up for the accept loop.
#[derive(Debug, Default)]
pub(crate) struct Stop {
    pub(crate) flag: std::sync::atomic::AtomicBool,
    pub(crate) wake: tokio::sync::Notify,
}

/// Accepts connections on `listener` until `stop`, then lets the requests in progress
/// finish (at most [`DRAIN`]).
pub(crate) fn run(
    listener: std::net::TcpListener,
    shared: Arc<Shared>,
    stop: Arc<Stop>,
    blocking: usize,
) -> io::Result<()> {
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .max_blocking_threads(blocking)
        .build()?;
    rt.block_on(async move {
        listener.set_nonblocking(true)?;
        let listener = tokio::net::TcpListener::from_std(listener)?;
        let graceful = hyper_util::server::graceful::GracefulShutdown::new();
        while !stop.flag.load(Ordering::SeqCst) {
            let accepted = tokio::select! {
                a = listener.accept() => a,
                () = stop.wake.notified() => break,
            };
            let tcp = match accepted {
                Ok((tcp, _)) => tcp,
                // Out of file descriptors, say: the connections open go on; try again soon.
                Err(_) => {
                    tokio::time::sleep(Duration::from_millis(50)).await;
                    continue;
                }
            };
            let _ = tcp.set_nodelay(true);
            let shared = Arc::clone(&shared);
            let service = hyper::service::service_fn(move |req| answer(Arc::clone(&shared), req));
            let conn = hyper::server::conn::http1::Builder::new()
                .timer(TokioTimer::new())
                .header_read_timeout(HEAD_TIMEOUT)
                .serve_connection(TokioIo::new(tcp), service);
            let conn = graceful.watch(conn);
            tokio::spawn(async move {
                // A client that leaves mid-response, or sends no valid request, is no error
                // of the server's.
                let _ = conn.await;
            });
        }
        drop(listener);
        tokio::select! {
            () = graceful.shutdown() => {}
            () = tokio::time::sleep(DRAIN) => {}
        }
        Ok(())
    })
}

/// The response to one request.
async fn answer(shared: Arc<Shared>, req: Request<Incoming>) -> Result<Response<Out>, Infallible> {
    let host = req
        .headers()
        .get(hyper::header::HOST)
        .map(|h| h.to_str().unwrap_or("\u{0}"));
    if let Err(refused) = shared.hosts.check(host) {
        return Ok(response(refused));
    }
    let method = req.method().as_str().to_string();
    let target = req
        .uri()
        .path_and_query()
        .map_or_else(String::new, |p| p.as_str().to_string());
    let reply = tokio::task::spawn_blocking(move || {
        std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            routes::route(&shared.state, &method, &target)
        }))
    })
    .await;
    let reply = match reply {
        Ok(Ok(r)) => r,
        _ => Reply::error(500, "internal error"),
    };
    Ok(response(reply))
}

fn header(name: &'static str, value: &str) -> (HeaderName, HeaderValue) {
    (
        HeaderName::from_static(name),
        HeaderValue::from_str(value).unwrap_or_else(|_| HeaderValue::from_static("?")),
    )
}

/// `reply` as hyper's response, with the headers every answer carries.
fn response(reply: Reply) -> Response<Out> {
    let body = match reply.body {
        Body::Bytes(b) => Out::full(Bytes::from(b)),
        Body::Shared(b) => Out::full(Bytes::from_owner(Lent(b))),
        Body::Static(b) => Out::full(Bytes::from_static(b)),
        Body::File(f, len) => Out::File {
            file: tokio::fs::File::from_std(f),
            buf: vec![0; CHUNK.min(len as usize).max(1)].into_boxed_slice(),
            left: len,
        },
    };
    let mut r = Response::new(body);
    *r.status_mut() =
        StatusCode::from_u16(reply.status).unwrap_or(StatusCode::INTERNAL_SERVER_ERROR);
    let mut headers = vec![
        header("content-type", reply.mime),
        header("cache-control", reply.cache),
        header("x-content-type-options", "nosniff"),
        header("referrer-policy", "no-referrer"),
        header(
            "content-security-policy",
            "default-src 'self'; img-src 'self' blob: data:; script-src 'self' 'unsafe-inline'; \
             style-src 'self' 'unsafe-inline'; connect-src 'self' blob: data:; frame-ancestors 'none'",
        ),
    ];
    if let Some(run) = &reply.run {
        headers.push(header("x-cafm-run", run));
    }
    if reply.allow {
        headers.push(header("allow", "GET, HEAD"));
    }
    r.headers_mut()
        .extend(headers.into_iter().map(|(n, v)| (Some(n), v)));
    r
}

/// A cached answer, lent to a response without a copy.
struct Lent(Arc<Vec<u8>>);

impl AsRef<[u8]> for Lent {
    fn as_ref(&self) -> &[u8] {
        &self.0
    }
}

/// A response body: bytes in memory, or the rest of an open file of the run. Its exact
/// length is known, so it goes out with `Content-Length` (a HEAD reports it, no body).
pub(crate) enum Out {
    /// Bytes, until sent.
    Full(Option<Bytes>),
    /// A file: read a chunk at a time as the client takes it, `left` bytes more.
    File {
        file: tokio::fs::File,
        buf: Box<[u8]>,
        left: u64,
    },
}

impl Out {
    fn full(b: Bytes) -> Out {
        Out::Full(Some(b))
    }
}

impl http_body::Body for Out {
    type Data = Bytes;
    type Error = io::Error;

    fn poll_frame(
        self: Pin<&mut Self>,
        cx: &mut Context<'_>,
    ) -> Poll<Option<Result<Frame<Bytes>, io::Error>>> {
        match self.get_mut() {
            Out::Full(b) => Poll::Ready(b.take().map(|b| Ok(Frame::data(b)))),
            Out::File { file, buf, left } => {
                if *left == 0 {
                    return Poll::Ready(None);
                }
                let want = buf.len().min(usize::try_from(*left).unwrap_or(usize::MAX));
                let mut rb = ReadBuf::new(&mut buf[..want]);
                ready!(Pin::new(file).poll_read(cx, &mut rb))?;
                let got = rb.filled();
                if got.is_empty() {
                    // The file is shorter than it was when opened: end the response short.
                    return Poll::Ready(Some(Err(io::ErrorKind::UnexpectedEof.into())));
                }
                *left -= got.len() as u64;
                Poll::Ready(Some(Ok(Frame::data(Bytes::copy_from_slice(got)))))
            }
        }
    }

    fn is_end_stream(&self) -> bool {
        match self {
            Out::Full(b) => b.is_none(),
            Out::File { left, .. } => *left == 0,
        }
    }

    fn size_hint(&self) -> SizeHint {
        match self {
            Out::Full(b) => SizeHint::with_exact(b.as_ref().map_or(0, |b| b.len() as u64)),
            Out::File { left, .. } => SizeHint::with_exact(*left),
        }
    }
}
