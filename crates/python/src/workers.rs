//! Where the fits of the Python calls run: per-thread scratch memory (a single fit's
//! workspace, a batch worker's lanes and buffers), the kept rayon pools, and the chunks
//! `fit_batch` splits its rows into.

use std::cell::RefCell;
use std::sync::{Arc, Mutex};

use cafm::camera::ImageFrame;
use cafm::fit::{BatchWorkspace, FitError, FitOptions, FitResult, FitWorkspace, Fitter, Landmarks};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use rayon::prelude::*;

use crate::batch::BatchColumns;
use crate::points::fill_landmarks;

thread_local! {
    /// Scratch memory of single fits, one per thread: `Fitter::fit_with` would allocate a
    /// fresh workspace on every call.
    static WORKSPACE: RefCell<FitWorkspace> = RefCell::new(FitWorkspace::new());
}

/// `fitter.fit_with(l, options)`, with this thread's workspace (same bits).
pub fn fit_one(
    fitter: &Fitter,
    l: &Landmarks,
    options: &FitOptions,
) -> Result<FitResult, FitError> {
    let mut out = FitResult::empty();
    WORKSPACE.with(|ws| match ws.try_borrow_mut() {
        Ok(mut ws) => fitter.fit_into(l, options, &mut ws, &mut out),
        Err(_) => fitter.fit_into(l, options, &mut FitWorkspace::new(), &mut out),
    })?;
    Ok(out)
}

/// What a `fit_batch` worker reuses from chunk to chunk and call to call: the lane
/// workspace, a chunk's landmark sets and its results (whose vectors `fit_many_into`
/// refills), so that a row allocates nothing.
#[derive(Default)]
struct BatchScratch {
    ws: BatchWorkspace,
    sets: Vec<Landmarks>,
    results: Vec<Result<FitResult, FitError>>,
}

thread_local! {
    /// One [`BatchScratch`] per worker thread.
    static BATCH_SCRATCH: RefCell<BatchScratch> = RefCell::new(BatchScratch::default());
}

/// A rayon pool of `threads` workers, started on first use and kept: starting threads on
/// every `fit_batch(…, threads=t)` call would cost more than a small batch.
pub fn worker_pool(threads: usize) -> PyResult<Arc<rayon::ThreadPool>> {
    static POOLS: Mutex<Vec<(usize, Arc<rayon::ThreadPool>)>> = Mutex::new(Vec::new());
    if threads == 0 {
        return Err(PyValueError::new_err("threads must be at least 1"));
    }
    let mut pools = POOLS
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    if let Some((_, pool)) = pools.iter().find(|(t, _)| *t == threads) {
        return Ok(pool.clone());
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| PyValueError::new_err(format!("cannot start worker threads: {e}")))?;
    let pool = Arc::new(pool);
    pools.push((threads, pool.clone()));
    Ok(pool)
}

/// Rows per `fit_many_into` call of `fit_batch`: about sixteen chunks per worker, for
/// load balance (`Exact`'s rows take 4 to 40 iterations, so a few large chunks would leave
/// workers idle at the end), a multiple of the 8 SIMD lanes, at least 64 rows and at most
/// 1024 (so what a worker's [`BatchScratch`] keeps between calls stays about a megabyte).
fn batch_chunk(rows: usize, workers: usize) -> usize {
    let per = rows.div_ceil(16 * workers.max(1));
    per.div_ceil(8).clamp(8, 128) * 8
}

/// The rows of a `fit_batch` call, as numpy gave them.
pub struct BatchInput<'a> {
    /// Pixel points, `(rows, N, 2)` flattened (NaN = missing).
    pub points: &'a [f64],
    /// Weights and their dimensions: `(1, (N,))` for all rows, or `(2, (rows, N))`.
    pub weights: Option<(usize, &'a [f64])>,
    /// Each row's image height (`None`: flipped about 0).
    pub heights: &'a [Option<f64>],
    /// Landmarks per row N.
    pub n: usize,
}

/// Fits every row of `input` into `columns` on the current rayon pool, in chunks of
/// [`batch_chunk`] rows whose landmark sets, lanes and results each worker reuses.
pub fn fit_rows(
    fitter: &Fitter,
    options: &FitOptions,
    input: &BatchInput<'_>,
    columns: &mut BatchColumns,
) {
    let BatchInput {
        points,
        weights,
        heights,
        n,
    } = *input;
    let rows = heights.len();
    let chunk = batch_chunk(rows, rayon::current_num_threads());
    // Each chunk's rows of the output, written by whichever worker fits the chunk.
    let mut rest = columns.rows();
    let mut jobs = Vec::with_capacity(rows.div_ceil(chunk));
    let mut start = 0;
    while start < rows {
        let m = chunk.min(rows - start);
        jobs.push((start, rest.split_front(m)));
        start += m;
    }
    jobs.into_par_iter().for_each(|(start, mut out)| {
        let mut fill = |s: &mut BatchScratch| {
            let m = out.len();
            s.sets.resize_with(m, || Landmarks::new(Vec::new()));
            for (i, l) in s.sets.iter_mut().enumerate() {
                let r = start + i;
                let row_weights = weights.map(|(dims, w)| match dims {
                    1 => w,
                    _ => &w[r * n..(r + 1) * n],
                });
                let frame = ImageFrame { height: heights[r] };
                fill_landmarks(l, &points[r * 2 * n..(r + 1) * 2 * n], row_weights, frame);
            }
            fitter.fit_many_into(&s.sets[..m], options, &mut s.ws, &mut s.results);
            for (i, r) in s.results.iter().enumerate() {
                out.set(i, r);
            }
        };
        BATCH_SCRATCH.with(|s| match s.try_borrow_mut() {
            Ok(mut s) => fill(&mut s),
            Err(_) => fill(&mut BatchScratch::default()),
        });
    });
}
