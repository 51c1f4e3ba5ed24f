//! `cargo xtask view OUT`: a fitted run served to the browser.
//!
//! [`Viewer::bind`] checks that `OUT` holds a run and listens (on `127.0.0.1` and a free port
//! by default); [`Viewer::serve`] answers until [`Stopper::stop`]. The pages: `/` (a grid of
//! every row with thumbnails, sorting, filters, search, headline figures and histograms,
//! virtually scrolled over paged JSON) and `/row/IMAGE` (the overlay, the mesh in 3D with
//! three.js, the camera, the fitted landmarks, the row's files, the previous and next row of
//! the current order). The JSON they are built on is the API for scripts too:
//! `/api/summary`, `/api/rows?offset=&limit=&sort=&filter=&q=` (`{"rows": [...], "total":
//! N}`), `/api/row?image=KEY`; the run's files are served read-only under `/files/…`, and
//! thumbnails of the overlays (made on first request, kept in memory) under `/thumb/ROW`.
//!
//! Every response is read from the generation `OUT/current` named when the request arrived,
//! so the viewer keeps answering while a new `fit-dataset` replaces the run and never mixes
//! two runs in one response; `X-Cafm-Run` names the run each response came from. Nothing
//! outside the run is served (see `files`), and only GET and HEAD are accepted.
//!
//! ```no_run
//! let viewer = cafm_view::Viewer::bind("out".as_ref(), "127.0.0.1", 0)?;
//! println!("{}", viewer.url());
//! viewer.serve();
//! # Ok::<(), cafm_view::ViewError>(())
//! ```

mod api;
mod assets;
mod error;
mod files;
mod generation;
mod landmarks;
mod query;
mod routes;
mod snapshot;
mod state;
mod table;
mod thumbs;

use std::net::{IpAddr, SocketAddr};
use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

pub use error::ViewError;

use routes::{Body, Reply};
use state::State;

/// Worker threads answering requests (thumbnails are made on them).
const WORKERS: usize = 8;
/// Memory for thumbnails: about 10,000 of them.
const THUMB_BUDGET: usize = 256 << 20;
/// How often a waiting worker checks whether it was asked to stop.
const POLL: Duration = Duration::from_millis(100);

/// A server bound to its address, not yet answering.
pub struct Viewer {
    server: Arc<tiny_http::Server>,
    state: Arc<State>,
    url: String,
    public: bool,
    stop: Arc<AtomicBool>,
}

impl std::fmt::Debug for Viewer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Viewer")
            .field("url", &self.url)
            .finish_non_exhaustive()
    }
}

/// Stops a serving [`Viewer`] from another thread (a Ctrl-C handler, a test).
#[derive(Debug, Clone)]
pub struct Stopper(Arc<AtomicBool>);

impl Stopper {
    /// Asks the server to stop: [`Viewer::serve`] returns within a tenth of a second, after
    /// the requests in progress are answered.
    pub fn stop(&self) {
        self.0.store(true, Ordering::SeqCst);
    }
}

impl Viewer {
    /// Checks that `out` holds a fitted run, reads it, and listens on `host:port` (`port` 0:
    /// a free one). Errors: [`ViewError::NoFolder`], [`ViewError::NoRun`],
    /// [`ViewError::Params`] (a `params.csv` that is not fit-dataset's), [`ViewError::Bind`].
    pub fn bind(out: &Path, host: &str, port: u16) -> Result<Viewer, ViewError> {
        generation::check_out(out)?;
        let out = std::path::absolute(out).map_err(|e| ViewError::io(out, e))?;
        let addr_text = format!("{host}:{port}");
        let bind_err = |reason: String| ViewError::Bind {
            addr: addr_text.clone(),
            reason,
        };
        let ip: IpAddr = host
            .parse()
            .map_err(|_| bind_err("not an IP address (e.g. 127.0.0.1, ::1, 0.0.0.0)".into()))?;
        let server = tiny_http::Server::http(SocketAddr::new(ip, port))
            .map_err(|e| bind_err(e.to_string()))?;
        let bound = server
            .server_addr()
            .to_ip()
            .ok_or_else(|| bind_err("not an IP socket".into()))?;
        let shown = if ip.is_unspecified() {
            SocketAddr::new(IpAddr::from([127, 0, 0, 1]), bound.port())
        } else {
            bound
        };
        let state = State::new(out, THUMB_BUDGET);
        // Read the run now: its errors are the command's, and the first page is quick.
        api::summary_bytes(&*state.snapshot()?);
        Ok(Viewer {
            server: Arc::new(server),
            state: Arc::new(state),
            url: format!("http://{shown}/"),
            public: !ip.is_loopback(),
            stop: Arc::new(AtomicBool::new(false)),
        })
    }

    /// `http://HOST:PORT/` (for an unspecified host such as `0.0.0.0`, the loopback URL).
    pub fn url(&self) -> &str {
        &self.url
    }

    /// Whether the address is reachable from other machines (not a loopback address).
    pub fn is_public(&self) -> bool {
        self.public
    }

    /// A handle that stops [`Viewer::serve`].
    pub fn stopper(&self) -> Stopper {
        Stopper(Arc::clone(&self.stop))
    }

    /// Answers requests on worker threads until stopped. A malformed request gets its 4xx
    /// and the server goes on; a client that goes away mid-response is dropped quietly.
    pub fn serve(self) {
        std::thread::scope(|s| {
            for _ in 0..WORKERS {
                s.spawn(|| {
                    while !self.stop.load(Ordering::SeqCst) {
                        match self.server.recv_timeout(POLL) {
                            Ok(Some(request)) => answer(&self.state, request),
                            Ok(None) => {}
                            Err(_) => std::thread::sleep(POLL),
                        }
                    }
                });
            }
        });
    }

    /// Serves on a background thread; the returned handle stops it when dropped.
    pub fn spawn(self) -> Running {
        let stopper = self.stopper();
        let url = self.url.clone();
        let thread = std::thread::spawn(move || self.serve());
        Running {
            url,
            stopper,
            thread: Some(thread),
        }
    }
}

/// A viewer serving on a background thread ([`Viewer::spawn`]); stopped when dropped.
#[derive(Debug)]
pub struct Running {
    url: String,
    stopper: Stopper,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl Running {
    /// `http://HOST:PORT/`.
    pub fn url(&self) -> &str {
        &self.url
    }

    /// Stops the server and waits for its threads.
    pub fn stop(mut self) {
        self.halt();
    }

    fn halt(&mut self) {
        self.stopper.stop();
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

impl Drop for Running {
    fn drop(&mut self) {
        self.halt();
    }
}

fn header(name: &str, value: &str) -> tiny_http::Header {
    tiny_http::Header::from_bytes(name.as_bytes(), value.as_bytes()).expect("ASCII header")
}

/// Answers one request; an I/O error writing it means the client left.
fn answer(state: &State, request: tiny_http::Request) {
    let method = request.method().as_str().to_string();
    let reply = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        routes::route(state, &method, request.url())
    }))
    .unwrap_or_else(|_| Reply::error(500, "internal error"));
    let mut headers = vec![
        header("Content-Type", reply.mime),
        header("Cache-Control", reply.cache),
        header("X-Content-Type-Options", "nosniff"),
        header("Referrer-Policy", "no-referrer"),
        header(
            "Content-Security-Policy",
            "default-src 'self'; img-src 'self' blob: data:; script-src 'self' 'unsafe-inline'; \
             style-src 'self' 'unsafe-inline'; connect-src 'self' blob: data:; frame-ancestors 'none'",
        ),
    ];
    if let Some(run) = &reply.run {
        headers.push(header("X-Cafm-Run", run));
    }
    if reply.allow {
        headers.push(header("Allow", "GET, HEAD"));
    }
    let status = tiny_http::StatusCode(reply.status);
    let _ = match reply.body {
        Body::Bytes(b) => respond(request, status, headers, &b[..]),
        Body::Shared(b) => respond(request, status, headers, &b[..]),
        Body::Static(b) => respond(request, status, headers, b),
        Body::File(f, len) => request.respond(
            tiny_http::Response::new(status, headers, f, Some(len as usize), None)
                .with_chunked_threshold(usize::MAX),
        ),
    };
}

fn respond(
    request: tiny_http::Request,
    status: tiny_http::StatusCode,
    headers: Vec<tiny_http::Header>,
    body: &[u8],
) -> std::io::Result<()> {
    // Content-Length, never chunked: the length is known, and HEAD reports it.
    request.respond(
        tiny_http::Response::new(status, headers, body, Some(body.len()), None)
            .with_chunked_threshold(usize::MAX),
    )
}
