//! What the server keeps between requests: the folder, the snapshot of the generation last
//! seen, and the thumbnails.

use std::path::PathBuf;
use std::sync::{Arc, Mutex};

use crate::error::ViewError;
use crate::generation;
use crate::given::Given;
use crate::landmarks::Index;
use crate::made::Maker;
use crate::snapshot::Snapshot;
use crate::thumbs::Thumbs;

/// How many times a request re-resolves `current` when the generation it named vanished
/// before it was read (a newer run committed twice meanwhile).
const RETRIES: usize = 3;

/// Memory for meshes made on request (a demo mesh is 30 kB, a release one about 0.5 MB).
const MADE_BUDGET: usize = 64 << 20;

/// The server's state, shared by its worker threads.
#[derive(Debug)]
pub(crate) struct State {
    /// The run folder `OUT`.
    pub(crate) out: PathBuf,
    /// The snapshot of the generation last resolved.
    current: Mutex<Option<Arc<Snapshot>>>,
    /// Held while a snapshot is read, so a flip is read once, not by every thread.
    loading: Mutex<()>,
    /// Thumbnails.
    pub(crate) thumbs: Thumbs,
    /// Meshes made on request for a run without meshes.
    pub(crate) made: Thumbs,
}

impl State {
    /// The state for `out`, holding at most `thumb_budget` bytes of thumbnails.
    pub(crate) fn new(out: PathBuf, thumb_budget: usize) -> State {
        State {
            out,
            current: Mutex::new(None),
            loading: Mutex::new(()),
            thumbs: Thumbs::new(thumb_budget),
            made: Thumbs::new(MADE_BUDGET),
        }
    }

    fn cached(&self) -> Option<Arc<Snapshot>> {
        self.current
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .clone()
    }

    /// The snapshot of the generation `current` names now (resolved once, here).
    pub(crate) fn snapshot(&self) -> Result<Arc<Snapshot>, ViewError> {
        let mut last = None;
        for _ in 0..RETRIES {
            let generation = generation::resolve(&self.out)?;
            if let Some(s) = self.cached().filter(|s| s.generation == generation) {
                return Ok(s);
            }
            let _loading = self.loading.lock().unwrap_or_else(|p| p.into_inner());
            if let Some(s) = self.cached().filter(|s| s.generation == generation) {
                return Ok(s);
            }
            match Snapshot::load(&self.out, generation) {
                Ok(s) => {
                    let s = Arc::new(s);
                    *self.current.lock().unwrap_or_else(|p| p.into_inner()) = Some(Arc::clone(&s));
                    return Ok(s);
                }
                Err(e) => last = Some(e),
            }
        }
        Err(last.expect("at least one attempt"))
    }

    /// The landmarks the snapshot's run was fitted to (read on first use), or why not.
    pub(crate) fn given(&self, snap: &Snapshot) -> Result<Arc<Given>, String> {
        snap.given
            .get_or_init(|| Given::load(&snap.summary, &snap.table).map(Arc::new))
            .clone()
    }

    /// The model that makes the snapshot's meshes (read on first use), or why there is none.
    pub(crate) fn maker(&self, snap: &Snapshot) -> Result<Arc<Maker>, String> {
        snap.maker
            .get_or_init(|| Maker::load(&snap.summary, &snap.table).map(Arc::new))
            .clone()
    }

    /// The snapshot's `fitted_landmarks.csv` index (built on first use).
    pub(crate) fn landmark_index(&self, snap: &Snapshot) -> Option<Arc<Index>> {
        let mut slot = snap
            .landmark_index
            .lock()
            .unwrap_or_else(|p| p.into_inner());
        if slot.is_none() {
            *slot = Index::build(&snap.generation.dir).map(Arc::new);
        }
        slot.clone()
    }
}
