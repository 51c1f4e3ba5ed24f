//! [`evaluate`]: leave-one-landmark-out over a streamed input or rows in memory.

use cafm_dataset::{DatasetError, InputRow};
use cafm_model::{LandmarkScheme, MorphableModel};

use super::engine::Engine;
use super::options::EvalOptions;
use super::report::{EvalReport, RowEval};
use super::sample::{Sample, read_samples};
use crate::error::{EvalError, OptionProblem, RowFailure};

/// Rows fitted per parallel batch while streaming an input.
const CHUNK_ROWS: usize = 1024;

pub(crate) fn with_threads<T: Send>(
    threads: Option<usize>,
    f: impl FnOnce() -> T + Send,
) -> Result<T, EvalError> {
    match threads {
        None => Ok(f()),
        Some(0) => Err(OptionProblem::NoThreads.into()),
        Some(t) => {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(t)
                .build()
                .map_err(|e| OptionProblem::Threads {
                    threads: t,
                    message: e.to_string(),
                })?;
            Ok(pool.install(f))
        }
    }
}

/// Leave-one-landmark-out over every row of `rows` (streamed: read and fitted in batches
/// of 1024 rows, each batch in parallel) and every annotated landmark.
///
/// For landmark j of a row, eq. 8 is fitted to the row's other annotated landmarks, the
/// fitted `S(α)` and camera predict j (eq. 3), and the error is the distance to j's
/// annotation divided by the row's normaliser. Rows that cannot be evaluated (malformed,
/// normaliser landmark missing, too few points for the camera without j) stay in
/// [`EvalReport::per_row`] with their reason. Errors: a normaliser the scheme cannot
/// give, an unreadable input, or a model/scheme the fitter rejects; nothing evaluated at
/// all is [`EvalError::NothingEvaluated`].
pub fn evaluate(
    model: &MorphableModel,
    scheme: &LandmarkScheme,
    rows: impl Iterator<Item = Result<InputRow, DatasetError>>,
    options: &EvalOptions,
) -> Result<EvalReport, EvalError> {
    let engine = Engine::new(model, scheme, options)?;
    let mut per_row = Vec::new();
    let mut rows = rows.peekable();
    while rows.peek().is_some() {
        let chunk = read_samples(rows.by_ref().take(CHUNK_ROWS))?;
        let done = with_threads(options.threads, || engine.rows(&chunk, false))?;
        per_row.extend(done.into_iter().map(|(r, _)| r));
    }
    finish(&engine, per_row)
}

/// [`evaluate`] on rows already in memory.
pub fn evaluate_samples(
    model: &MorphableModel,
    scheme: &LandmarkScheme,
    samples: &[Sample],
    options: &EvalOptions,
) -> Result<EvalReport, EvalError> {
    let engine = Engine::new(model, scheme, options)?;
    let done = with_threads(options.threads, || engine.rows(samples, false))?;
    finish(&engine, done.into_iter().map(|(r, _)| r).collect())
}

fn finish(engine: &Engine<'_>, per_row: Vec<RowEval>) -> Result<EvalReport, EvalError> {
    let report = engine.report(per_row);
    if report.evaluated == 0 {
        let first = report.per_row.iter().find_map(|r| {
            r.reason.clone().map(|reason| RowFailure {
                image: r.image.clone(),
                reason,
            })
        });
        return Err(EvalError::NothingEvaluated {
            rows: report.rows,
            first,
        });
    }
    Ok(report)
}
