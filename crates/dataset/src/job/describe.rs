//! [`Job::describe`]: what a prepared run will use, as lines for the user.

use super::{Input, Job};
use crate::input::{CAFM15_PAIRS, InputFormat};
use crate::options::SchemeChoice;
use crate::quote::quoted;

impl Job<'_> {
    /// Human-readable lines saying what the run uses: input, format, scheme, y-flip, fit, outputs.
    pub fn describe(&self) -> Vec<String> {
        let o = &self.options;
        let mut lines = vec![format!(
            "landmarks: {} (format {}{})",
            o.landmarks.display(),
            self.format,
            if o.format.is_none() { ", detected" } else { "" }
        )];
        lines.push(match &self.input {
            Input::Stream(reader) => reader.header_description(),
            Input::Grouped { column, input, .. } => format!(
                "first line: a header; grouped by column {}: {} rows in {} groups, one shape \
                 per group (read whole before fitting)",
                quoted(column),
                input.rows.len(),
                input.groups.len()
            ),
        });
        let scheme_from = match (&self.scheme_file, &o.scheme) {
            (Some(f), _) => format!("from {}", f.display()),
            (None, SchemeChoice::Named(_)) => "chosen".to_string(),
            _ if self.format == InputFormat::Csv => "the one the header names".to_string(),
            _ => "the format's default".to_string(),
        };
        let mut scheme_line = format!(
            "scheme: {} ({} landmarks, {scheme_from})",
            self.scheme.name,
            self.scheme.len()
        );
        if self.format == InputFormat::Cafm15 {
            scheme_line.push_str(&format!(
                "; fitting the last {} of the {} pairs per row",
                self.scheme.len(),
                CAFM15_PAIRS
            ));
        }
        lines.push(scheme_line);
        let fallback = match o.image_height {
            Some(h) => format!("y flipped as H − y with --image-height H = {h}"),
            None => "y flipped about 0 (no --image-height)".to_string(),
        };
        lines.push(match self.format {
            InputFormat::Cafm15 => format!("image height: {fallback}"),
            InputFormat::Cat9 => format!(
                "image height: from the JPEG beside each .cat file when present, else {fallback}"
            ),
            InputFormat::Csv => {
                format!("image height: from the image_height column when given, else {fallback}")
            }
        });
        let iterations = match o.fit.method {
            cafm_fit::Method::Paper => format!("{} Algorithm 1 iterations", o.fit.iterations),
            _ => format!(
                "Newton steps from {} Algorithm 1 iteration{}",
                o.fit.start_iterations,
                if o.fit.start_iterations == 1 { "" } else { "s" }
            ),
        };
        let capped = self
            .workers
            .capped
            .map_or_else(String::new, |cap| format!(" ({cap})"));
        lines.push(format!(
            "fit: method {}, λ = {}, {iterations}, {} threads{capped}",
            o.fit.method,
            self.fitter.lambda(&o.fit),
            self.threads()
        ));
        lines.push(format!("outputs: {} in {}", o.outputs, o.out.display()));
        lines
    }
}
