//! Parsers of option values shared by the commands: each delegates to the library's own rule
//! (λ's range, an enum's names), so that the command line accepts exactly what the library does.

use std::str::FromStr;

use cafm::dataset::quoted;
use clap::builder::{PossibleValuesParser, TypedValueParser};

/// A value of an enum given by one of its `names` (`Method::NAMES`, …), parsed by its
/// `FromStr`: clap lists the names in `--help` and in its error.
pub fn named<T>(names: &'static [&'static str]) -> impl TypedValueParser<Value = T>
where
    T: FromStr + Clone + Send + Sync + 'static,
    T::Err: std::error::Error + Send + Sync + 'static,
{
    PossibleValuesParser::new(names).try_map(|s: String| s.parse::<T>())
}

/// `--lambda`: a number in the library's range ([`cafm::fit::check_lambda`]).
pub fn lambda(s: &str) -> Result<f64, String> {
    let v: f64 = s
        .trim()
        .parse()
        .map_err(|_| format!("not a number: {}", quoted(s)))?;
    cafm::fit::check_lambda(v).map_err(|e| e.to_string())
}

/// A finite positive number (`--image-height`).
pub fn positive(s: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 => Ok(v),
        _ => Err(format!("expected a positive number, got {}", quoted(s))),
    }
}

/// A count that must be at least 1 (`--iterations`, `--threads`).
pub fn at_least_one(s: &str) -> Result<usize, String> {
    match s.trim().parse::<usize>() {
        Ok(n) if n >= 1 => Ok(n),
        _ => Err(format!(
            "expected a whole number of at least 1, got {}",
            quoted(s)
        )),
    }
}

/// The value of `--loss-scale`: a robust loss's scale in pixels, or `auto`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LossScale {
    /// This many pixels.
    Fixed(f64),
    /// Chosen from the data: 3σ̂ (5σ̂ for Geman–McClure) from a first pass of plain fits
    /// (`RunOptions::auto_loss_scale`).
    Auto,
}

/// `--loss-scale`: `auto`, or a number the library checks (a scale ≤ 0 is its error).
pub fn loss_scale(s: &str) -> Result<LossScale, String> {
    match s.trim() {
        "auto" => Ok(LossScale::Auto),
        t => t
            .parse::<f64>()
            .map(LossScale::Fixed)
            .map_err(|_| format!("expected a number of pixels or auto, got {}", quoted(s))),
    }
}
