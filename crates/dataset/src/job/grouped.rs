//! The grouped run ([`crate::RunOptions::group_by`]): every group fitted on the pool with one
//! α, then the rows formatted and written in input order.

use std::sync::Arc;

use cafm_fit::{FitError, FitResult, GroupFailure, Landmarks};
use rayon::prelude::*;

use super::stream::Sink;
use crate::error::DatasetError;
use crate::grouping::GroupedInput;
use crate::input::InputRow;
use crate::options::{Progress, RunOptions};
use crate::output::push_field;
use crate::problems::GroupProblem;
use crate::row::{RowContext, RowOutput, extend_line};

/// Fits every group of a grouped input on the pool (one α per group), then formats and
/// writes the rows in input order, `chunk_rows` at a time; each `params.csv` line gains the
/// row's group cell.
pub(super) fn grouped_rows(
    pool: &rayon::ThreadPool,
    input: &GroupedInput,
    ctx: &RowContext<'_>,
    chunk_rows: usize,
    sink: &mut Sink<'_, '_>,
) -> Result<(), DatasetError> {
    let rows = &input.rows;
    let fitted: Vec<Vec<(usize, Result<FitResult, FitError>)>> = pool.install(|| {
        input
            .groups
            .par_iter()
            .map(|members| fit_members(ctx, rows, members))
            .collect()
    });
    let mut fits: Vec<Option<Result<FitResult, FitError>>> =
        (0..rows.len()).map(|_| None).collect();
    for (i, fit) in fitted.into_iter().flatten() {
        fits[i] = Some(fit);
    }
    let total_rows = Some(rows.len() as u64);
    let mut start = 0;
    while start < rows.len() {
        let end = (start + chunk_rows).min(rows.len());
        let names: Vec<Option<String>> = (start..end)
            .map(|i| {
                sink.namer
                    .as_mut()
                    .map(|nm| nm.name(&rows[i].image, i as u64))
            })
            .collect();
        let outputs: Vec<Result<RowOutput, DatasetError>> = pool.install(|| {
            (start..end)
                .into_par_iter()
                .zip(names.par_iter())
                .map(|(i, name)| {
                    let missing = FitError::GroupFailed {
                        reason: GroupFailure::NotFitted,
                    };
                    let fit = match &fits[i] {
                        Some(Ok(r)) => Ok(r),
                        Some(Err(e)) => Err(e),
                        None => Err(&missing),
                    };
                    let mut out = ctx.output(&rows[i], name.as_deref(), fit)?;
                    let mut cell = String::from(",");
                    push_field(&mut cell, &input.keys[i]);
                    extend_line(&mut out.params, &cell);
                    Ok(out)
                })
                .collect()
        });
        for (i, out) in (start..end).zip(outputs) {
            sink.add(&rows[i], out?)?;
            fits[i] = None;
        }
        (sink.progress)(&Progress {
            rows: sink.tally.rows,
            total_rows,
            bytes: None,
            total_bytes: None,
        });
        start = end;
    }
    Ok(())
}

/// One group's fits, by row index. Rows whose points did not parse are left to
/// [`RowContext::output`] (which writes their failure); a row whose own fit fails (too few
/// landmarks, a degenerate camera) fails with that reason and the group is fitted without it.
fn fit_members(
    ctx: &RowContext<'_>,
    rows: &[InputRow],
    members: &[usize],
) -> Vec<(usize, Result<FitResult, FitError>)> {
    let mut out = Vec::with_capacity(members.len());
    let mut active: Vec<(usize, Landmarks)> = Vec::with_capacity(members.len());
    for &i in members {
        match ctx.observed(&rows[i]) {
            Some(l) => active.push((i, l)),
            None => out.push((
                i,
                Err(FitError::GroupFailed {
                    reason: GroupFailure::Unreadable,
                }),
            )),
        }
    }
    while !active.is_empty() {
        let sets: Vec<Landmarks> = active.iter().map(|(_, l)| l.clone()).collect();
        match ctx.fitter.fit_group(&sets) {
            Ok(group) => {
                out.extend(
                    active
                        .iter()
                        .map(|(i, _)| *i)
                        .zip(group.images.into_iter().map(Ok)),
                );
                break;
            }
            Err(FitError::GroupImage { image, source }) => {
                let (i, _) = active.remove(image);
                out.push((i, Err(*source)));
            }
            Err(e) => {
                let shared = Arc::new(e);
                out.extend(active.drain(..).map(|(i, _)| {
                    let reason = GroupFailure::Fit(Arc::clone(&shared));
                    (i, Err(FitError::GroupFailed { reason }))
                }));
            }
        }
    }
    out
}

/// Refuses options a grouped run cannot honour.
pub(super) fn check_group_options(options: &RunOptions) -> Result<(), DatasetError> {
    let refuse = |problem| {
        Err(DatasetError::Group {
            path: options.landmarks.clone(),
            problem,
        })
    };
    if options.fit.method != cafm_fit::Method::Exact {
        return refuse(GroupProblem::NeedsExact);
    }
    if !options.fit.loss.is_squared() {
        return refuse(GroupProblem::NeedsSquaredLoss);
    }
    if options.outputs.uncertainty {
        return refuse(GroupProblem::NoUncertainty);
    }
    Ok(())
}
