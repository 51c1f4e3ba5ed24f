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
    // Every row's name first (in input order, as a streamed run names them), so a group's
    // texture can take its first fitted row's name.
    let all_names: Vec<Option<String>> = (0..rows.len())
        .map(|i| {
            sink.namer
                .as_mut()
                .map(|nm| nm.name(&rows[i].image, i as u64))
        })
        .collect();
    #[cfg(feature = "texture")]
    let mut shared = group_textures(pool, input, ctx, &fits, &all_names)?;
    let mut start = 0;
    while start < rows.len() {
        let end = (start + chunk_rows).min(rows.len());
        let names = &all_names[start..end];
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
                    #[cfg(feature = "texture")]
                    let texture = shared.png_of(i);
                    #[cfg(not(feature = "texture"))]
                    let texture = None;
                    let mut out = ctx.output(&rows[i], name.as_deref(), fit, texture)?;
                    let mut cell = String::from(",");
                    push_field(&mut cell, &input.keys[i]);
                    extend_line(&mut out.params, &cell);
                    Ok(out)
                })
                .collect()
        });
        for (i, out) in (start..end).zip(outputs) {
            #[allow(unused_mut, reason = "only the texture feature adds to it")]
            let mut out = out?;
            #[cfg(feature = "texture")]
            out.texture_problems.append(&mut shared.problems[i]);
            sink.add(&rows[i], out)?;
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

/// The group textures of a grouped run: per group, the PNG blended from its fitted rows'
/// photos (written as `textures/NAME.png`, NAME the group's first fitted row's), and each
/// row's photo problems.
#[cfg(feature = "texture")]
struct GroupTextures {
    /// Per row, its group's index in `png`.
    group_of: Vec<Option<usize>>,
    png: Vec<Vec<u8>>,
    problems: Vec<Vec<crate::overlay::PhotoProblem>>,
}

#[cfg(feature = "texture")]
impl GroupTextures {
    fn png_of(&self, row: usize) -> Option<&[u8]> {
        self.group_of[row].map(|g| self.png[g].as_slice())
    }
}

/// Blends every group's texture on the pool (one texture in the making per worker).
#[cfg(feature = "texture")]
fn group_textures(
    pool: &rayon::ThreadPool,
    input: &GroupedInput,
    ctx: &RowContext<'_>,
    fits: &[Option<Result<FitResult, FitError>>],
    names: &[Option<String>],
) -> Result<GroupTextures, DatasetError> {
    let n = input.rows.len();
    let mut out = GroupTextures {
        group_of: vec![None; n],
        png: Vec::new(),
        problems: (0..n).map(|_| Vec::new()).collect(),
    };
    let Some(target) = &ctx.texture else {
        return Ok(out);
    };
    type Blended = Option<(
        Vec<usize>,
        Vec<u8>,
        Vec<(usize, crate::overlay::PhotoProblem)>,
    )>;
    let blended: Vec<Result<Blended, DatasetError>> = pool.install(|| {
        input
            .groups
            .par_iter()
            .map(|members| {
                let fitted: Vec<(usize, &FitResult)> = members
                    .iter()
                    .filter_map(|&i| match &fits[i] {
                        Some(Ok(r)) => Some((i, r)),
                        _ => None,
                    })
                    .collect();
                let Some(&(first, _)) = fitted.first() else {
                    return Ok(None);
                };
                let Some(name) = &names[first] else {
                    return Ok(None);
                };
                let mut acc = cafm_texture::Accumulator::new(&target.layout);
                let mut problems = Vec::new();
                for &(i, r) in &fitted {
                    let shape = ctx.model.shape(&r.alpha)?;
                    let (photo, p) = target.photo(&input.rows[i]);
                    problems.extend(p.into_iter().map(|p| (i, p)));
                    if let Some(photo) = photo {
                        target.add(&mut acc, &shape.vertices, &r.camera, &photo)?;
                    }
                }
                let png = target.write(name, &acc)?;
                Ok(Some((
                    fitted.iter().map(|(i, _)| *i).collect(),
                    png,
                    problems,
                )))
            })
            .collect()
    });
    for b in blended {
        if let Some((rows, png, problems)) = b? {
            let g = out.png.len();
            for i in rows {
                out.group_of[i] = Some(g);
            }
            out.png.push(png);
            for (i, p) in problems {
                out.problems[i].push(p);
            }
        }
    }
    Ok(out)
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
