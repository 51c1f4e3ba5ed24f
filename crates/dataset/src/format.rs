//! [`InputFormat`]: the layout of a landmark input, by name.

use std::fmt;

/// The layout of a landmark input.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum InputFormat {
    /// The released CAFM dataset's CSV: a header, then `image,x1,y1,…,x15,y15` in pixels
    /// (y down); a landmark given as `0,0` is missing. The last m pairs are fitted with an
    /// m-landmark scheme (by default the last 13 with `cafm13`, as the reference does).
    Cafm15,
    /// A folder (searched recursively) of CAT dataset `NAME.jpg.cat` files, one line
    /// `9 x1 y1 … x9 y9`, fitted with `cat9`.
    Cat9,
    /// The project's CSV: `image,<name>_x,<name>_y,…` for the scheme's landmark names in any
    /// order, an optional `image_height` column; an empty cell is a missing landmark.
    Csv,
}

impl InputFormat {
    /// Every format, in the order of [`InputFormat::NAMES`].
    pub const ALL: [InputFormat; 3] = [Self::Cafm15, Self::Cat9, Self::Csv];
    /// The names of [`InputFormat::ALL`] (`--format`, Python's `format=`).
    pub const NAMES: [&'static str; 3] = [Self::Cafm15.name(), Self::Cat9.name(), Self::Csv.name()];

    /// `cafm15`, `cat9` or `csv`.
    pub const fn name(self) -> &'static str {
        match self {
            Self::Cafm15 => "cafm15",
            Self::Cat9 => "cat9",
            Self::Csv => "csv",
        }
    }

    /// The scheme this format is fitted with unless the user chooses one (`None` for `csv`,
    /// whose scheme is the one its header names).
    pub fn default_scheme(self) -> Option<&'static str> {
        match self {
            Self::Cafm15 => Some("cafm13"),
            Self::Cat9 => Some("cat9"),
            Self::Csv => None,
        }
    }
}

impl fmt::Display for InputFormat {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}
