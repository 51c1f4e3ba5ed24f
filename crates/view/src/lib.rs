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
//! outside the run is served (see `files`), and only GET and HEAD are accepted. A request
//! whose `Host` is not a name of the bound address is refused (403), so a page whose DNS name
//! was rebound to `127.0.0.1` cannot read the run; a viewer on `0.0.0.0` or `::` checks none.
//! The HTTP is hyper's (HTTP/1.1, kept-alive connections) on a tokio runtime of one thread;
//! requests are answered on its blocking pool.
//!
//! ```no_run
//! let viewer = cafm_view::Viewer::bind("out".as_ref(), "127.0.0.1", 0)?;
//! println!("{}", viewer.url());
//! viewer.serve()?;
//! # Ok::<(), cafm_view::ViewError>(())
//! ```

mod api;
mod assets;
mod error;
mod files;
mod generation;
mod given;
mod hosts;
mod landmarks;
mod made;
mod query;
mod routes;
mod server;
mod snapshot;
mod state;
mod table;
mod thumbs;

use std::net::{IpAddr, SocketAddr};
use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::Ordering;

pub use error::ViewError;

use hosts::Hosts;
use server::{Shared, Stop};
use state::State;

/// Threads of the blocking pool that answers requests (thumbnails are made on them).
const WORKERS: usize = 8;
/// Memory for thumbnails: about 10,000 of them.
const THUMB_BUDGET: usize = 256 << 20;

/// A server bound to its address, not yet answering.
pub struct Viewer {
    listener: std::net::TcpListener,
    shared: Arc<Shared>,
    url: String,
    public: bool,
    stop: Arc<Stop>,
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
pub struct Stopper(Arc<Stop>);

impl Stopper {
    /// Asks the server to stop: [`Viewer::serve`] stops accepting connections at once and
    /// returns when the requests in progress are answered (after at most two seconds).
    pub fn stop(&self) {
        self.0.flag.store(true, Ordering::SeqCst);
        // A permit: wakes the accept loop even if it is not waiting yet.
        self.0.wake.notify_one();
    }
}

impl Viewer {
    /// Checks that `out` holds a fitted run, reads it, and listens on `host:port` (`port` 0:
    /// a free one). Requests are answered only for the names of that address (see the
    /// crate docs on `Host`). Errors: [`ViewError::NoFolder`],
    /// [`ViewError::NoRun`], [`ViewError::Params`] (a `params.csv` that is not
    /// fit-dataset's), [`ViewError::Bind`].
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
        let listener = std::net::TcpListener::bind(SocketAddr::new(ip, port))
            .map_err(|e| bind_err(e.to_string()))?;
        let bound = listener.local_addr().map_err(|e| bind_err(e.to_string()))?;
        let shown = if ip.is_unspecified() {
            SocketAddr::new(IpAddr::from([127, 0, 0, 1]), bound.port())
        } else {
            bound
        };
        let state = State::new(out, THUMB_BUDGET);
        // Read the run now: its errors are the command's, and the first page is quick.
        api::summary_bytes(&*state.snapshot()?);
        Ok(Viewer {
            listener,
            shared: Arc::new(Shared {
                state,
                hosts: Hosts::for_bind(ip, bound.port()),
            }),
            url: format!("http://{shown}/"),
            public: !ip.is_loopback(),
            stop: Arc::new(Stop::default()),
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

    /// Answers requests until stopped. A malformed request gets its 4xx and the server goes
    /// on; a client that goes away mid-response is dropped quietly. Errors:
    /// [`ViewError::Bind`] when the server's threads cannot be started.
    pub fn serve(self) -> Result<(), ViewError> {
        let addr = self.url.clone();
        server::run(self.listener, self.shared, self.stop, WORKERS).map_err(|e| ViewError::Bind {
            addr,
            reason: format!("cannot start the server: {e}"),
        })
    }

    /// Serves on a background thread; the returned handle stops it when dropped.
    pub fn spawn(self) -> Running {
        let stopper = self.stopper();
        let url = self.url.clone();
        let thread = std::thread::spawn(move || {
            let _ = self.serve();
        });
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
