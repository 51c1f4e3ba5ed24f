//! The streamed run: chunks read on the calling thread, fitted on the pool, written in input
//! order.

use std::sync::mpsc;

use cafm_fit::{BatchWorkspace, Landmarks};
use rayon::prelude::*;

use crate::error::DatasetError;
use crate::input::{InputRow, LandmarkReader};
use crate::options::Progress;
use crate::output::{MeshNamer, Writers};
use crate::row::{RowContext, RowOutput};
use crate::summary::Tally;

/// The first chunk's rows: the workers wait for it, so it is small, and each later chunk
/// doubles up to the run's chunk size (a large first chunk leaves a one-thread run's worker
/// idle while it is read).
const FIRST_CHUNK_ROWS: usize = 128;
/// Rows per lane-batched fit call (a worker's unit of work; rows with the same landmark
/// mask within it share SIMD batches of eight).
const LANE_ROWS: usize = 64;

/// Where fitted rows go, in input order: names for their meshes, the output files, the
/// summary's tally, and the caller's progress report.
pub(super) struct Sink<'a, 'p> {
    pub(super) namer: &'a mut Option<MeshNamer>,
    pub(super) writers: &'a mut Writers,
    pub(super) tally: &'a mut Tally,
    pub(super) progress: &'a mut (dyn FnMut(&Progress) + 'p),
}

impl Sink<'_, '_> {
    /// Writes one row's outputs and counts it.
    pub(super) fn add(&mut self, row: &InputRow, out: RowOutput) -> Result<(), DatasetError> {
        self.tally.add(self.writers, row, out)
    }
}

/// A fitted chunk: its rows and what each contributes.
type FittedChunk = (
    Vec<(InputRow, Option<String>)>,
    Vec<Result<RowOutput, DatasetError>>,
);

/// Streams a run's rows: reads chunks, fits each on the pool, writes them in input order.
pub(super) fn stream_rows(
    pool: &rayon::ThreadPool,
    reader: &mut LandmarkReader,
    total_bytes: Option<u64>,
    ctx: &RowContext<'_>,
    chunk_rows: usize,
    sink: &mut Sink<'_, '_>,
) -> Result<(), DatasetError> {
    let mut read: u64 = 0;
    // A two-stage pipeline: while the pool fits chunk k, this thread reads chunk k + 1 and
    // then writes chunk k, so reading and writing do not leave the workers idle. At most
    // two chunks are in flight.
    pool.in_place_scope(|scope| -> Result<(), DatasetError> {
        let mut in_flight: Option<mpsc::Receiver<FittedChunk>> = None;
        let mut size = chunk_rows.min(FIRST_CHUNK_ROWS);
        loop {
            let mut chunk: Vec<(InputRow, Option<String>)> = Vec::with_capacity(size);
            for row in reader.by_ref().take(size) {
                let row = row?;
                let name = sink.namer.as_mut().map(|nm| nm.name(&row.image, read));
                read += 1;
                chunk.push((row, name));
            }
            size = (2 * size).min(chunk_rows);
            let next = (!chunk.is_empty()).then(|| {
                let (tx, rx) = mpsc::channel();
                scope.spawn(move |_| {
                    // The receiver only goes away when the run already failed.
                    let _ = tx.send(fit_chunk(ctx, chunk));
                });
                rx
            });
            if let Some(rx) = in_flight.take() {
                let (chunk, results) = rx.recv().map_err(|_| DatasetError::WorkerStopped)?;
                for ((row, _), result) in chunk.iter().zip(results) {
                    sink.add(row, result?)?;
                }
                (sink.progress)(&Progress {
                    rows: sink.tally.rows,
                    total_rows: reader.total_rows(),
                    bytes: reader.byte_progress(),
                    total_bytes,
                });
            }
            match next {
                Some(rx) => in_flight = Some(rx),
                None => return Ok(()),
            }
        }
    })
}

/// Fits a chunk in parts of [`LANE_ROWS`] rows by the lane-batched path (results
/// bit-identical to one by one), one scratch workspace per worker, and formats each row.
fn fit_chunk(ctx: &RowContext<'_>, chunk: Vec<(InputRow, Option<String>)>) -> FittedChunk {
    let results = chunk
        .par_chunks(LANE_ROWS)
        .map_init(
            || (BatchWorkspace::new(), Vec::new(), Vec::new()),
            |(ws, observed, fits), part| {
                observed.clear();
                observed.extend(part.iter().map(|(row, _)| {
                    ctx.observed(row)
                        .unwrap_or_else(|| Landmarks::new(Vec::new()))
                }));
                let options = ctx.fitter.options();
                ctx.fitter.fit_many_into(observed, options, ws, fits);
                part.iter()
                    .zip(fits.iter())
                    .map(|((row, name), fit)| ctx.output(row, name.as_deref(), fit.as_ref(), None))
                    .collect::<Vec<_>>()
            },
        )
        .flatten_iter()
        .collect();
    (chunk, results)
}
