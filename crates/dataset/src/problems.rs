//! The details of [`crate::DatasetError`]'s variants: what was wrong with a header, a column,
//! a grouped run or an output folder's entry, each a value a caller can match.

use std::fmt;
use std::path::PathBuf;

use crate::format::InputFormat;
use crate::quote::quoted;
use crate::run_option::RunOption;

/// Why a first line is not a header ([`crate::DatasetError::HeaderNotRecognised`]).
#[derive(Debug, Clone, PartialEq, Eq)]
#[non_exhaustive]
pub enum HeaderProblem {
    /// The input has no bytes.
    Empty,
    /// The input starts with a UTF-16 byte-order mark or holds NUL bytes.
    Utf16,
    /// The first line is not UTF-8.
    NotUtf8,
    /// The first line holds nothing but white space.
    EmptyFirstLine,
    /// No line ends within the first `limit` bytes.
    NoLineBreak {
        /// Bytes looked at.
        limit: usize,
    },
    /// The fields found, which are no known header.
    Fields(FoundFields),
    /// A `csv` header without an `image` column (nor any `*_x` column).
    NoImageColumn(FoundFields),
}

/// The fields of a first line that is no known header.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FoundFields {
    /// How many fields.
    pub count: usize,
    /// Their first 120 characters, comma-joined.
    pub shown: String,
    /// The usual mistake they show, if any.
    pub hint: Option<FieldHint>,
}

/// A usual mistake in a header.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum FieldHint {
    /// One field holding tabs: a tab-separated file.
    Tabs,
    /// `IMAGE`, `Image`, …: column names are lower-case.
    UpperCase,
}

impl fmt::Display for FoundFields {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "found {} field(s): {}", self.count, quoted(&self.shown))?;
        match self.hint {
            Some(FieldHint::Tabs) => f.write_str("; the fields are separated by tabs, not commas"),
            Some(FieldHint::UpperCase) => f.write_str("; column names are lower-case"),
            None => Ok(()),
        }
    }
}

impl fmt::Display for HeaderProblem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Empty => f.write_str("the file is empty"),
            Self::Utf16 => f.write_str("the file looks like UTF-16; save it as UTF-8"),
            Self::NotUtf8 => f.write_str("the first line is not UTF-8"),
            Self::EmptyFirstLine => f.write_str("the first line is empty"),
            Self::NoLineBreak { limit } => write!(f, "no line break in the first {limit} bytes"),
            Self::Fields(found) => found.fmt(f),
            Self::NoImageColumn(found) => write!(f, "no `image` column; {found}"),
        }
    }
}

/// What is wrong with a `csv` header's columns ([`crate::DatasetError::Column`]).
#[derive(Debug, Clone, PartialEq, Eq)]
#[non_exhaustive]
pub enum ColumnProblem {
    /// Two columns of one name.
    Duplicate {
        /// The name.
        name: String,
        /// 1-based position of the second.
        column: usize,
    },
    /// A column that is not `image`, `image_height` or a landmark of the scheme.
    Unknown {
        /// The name.
        name: String,
        /// 1-based position.
        column: usize,
        /// The scheme's name.
        scheme: String,
    },
    /// A column the scheme needs is not there.
    Missing {
        /// The name.
        name: String,
        /// The scheme's name.
        scheme: String,
    },
}

impl ColumnProblem {
    /// The 1-based column the problem is at, if it is at one.
    pub(crate) fn column_mut(&mut self) -> Option<&mut usize> {
        match self {
            Self::Duplicate { column, .. } | Self::Unknown { column, .. } => Some(column),
            Self::Missing { .. } => None,
        }
    }
}

impl fmt::Display for ColumnProblem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Duplicate { name, column } => {
                write!(f, "duplicate column {} (column {column})", quoted(name))
            }
            Self::Unknown {
                name,
                column,
                scheme,
            } => write!(
                f,
                "unknown column {} (column {column}): scheme {scheme} has no such landmark",
                quoted(name)
            ),
            Self::Missing { name, scheme } => {
                write!(f, "missing column {} (scheme {scheme})", quoted(name))
            }
        }
    }
}

/// Why a `group_by` run cannot be done as asked ([`crate::DatasetError::Group`]).
#[derive(Debug, Clone, PartialEq, Eq)]
#[non_exhaustive]
pub enum GroupProblem {
    /// The input is not the project's csv, whose rows could carry a group column.
    NotCsv {
        /// The input's format.
        format: InputFormat,
    },
    /// A group fit is a joint fit: method exact only.
    NeedsExact,
    /// A robust group fit is not built.
    NeedsSquaredLoss,
    /// The group posterior is not wired in.
    NoUncertainty,
    /// The column is `image` or `image_height`, which the reader takes for itself.
    ReservedColumn {
        /// The column asked for.
        column: String,
    },
    /// The header has no such column.
    NoSuchColumn {
        /// The column asked for.
        column: String,
        /// The header's columns.
        header: Vec<String>,
    },
    /// The input is not a regular file (a grouped run reads it whole first).
    NotARegularFile {
        /// What it is (`a FIFO`, `a device`, …).
        kind: &'static str,
    },
    /// More rows than a grouped run holds in memory.
    TooManyRows {
        /// The most rows read.
        limit: usize,
    },
    /// One group has more rows than a group may.
    GroupTooLarge {
        /// 1-based line of the row that went over.
        line: u64,
        /// The group's cell.
        key: String,
        /// The most rows a group may have.
        limit: usize,
    },
}

impl GroupProblem {
    /// The options to change to get past it.
    pub fn options(&self) -> &'static [RunOption] {
        match self {
            Self::NeedsExact => &[RunOption::GroupBy, RunOption::Method],
            Self::NeedsSquaredLoss => &[RunOption::GroupBy, RunOption::Loss],
            Self::NoUncertainty => &[RunOption::GroupBy, RunOption::Outputs],
            _ => &[RunOption::GroupBy],
        }
    }
}

impl fmt::Display for GroupProblem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::NotCsv { format } => write!(
                f,
                "group_by needs the project's csv input (a column naming each row's group); \
                 this input is {format}, whose rows carry no such column"
            ),
            Self::NeedsExact => f.write_str(
                "group_by needs method exact (one shape for several images is a joint fit)",
            ),
            Self::NeedsSquaredLoss => f.write_str(
                "group_by fits with the squared loss only (a robust group fit is not built yet)",
            ),
            Self::NoUncertainty => f.write_str(
                "group_by cannot write the uncertainty output yet (the group posterior is not \
                 wired in)",
            ),
            Self::ReservedColumn { column } => write!(
                f,
                "group_by {}: that column is read as the row's {column}; name a column of its \
                 own",
                quoted(column)
            ),
            Self::NoSuchColumn { column, header } => write!(
                f,
                "group_by {}: no such column; the header has: {}",
                quoted(column),
                header.join(", ")
            ),
            Self::NotARegularFile { kind } => write!(
                f,
                "is {kind}; group_by reads the whole input first and needs a regular csv file"
            ),
            Self::TooManyRows { limit } => write!(
                f,
                "group_by holds the whole input in memory and reads at most {limit} rows; this \
                 file has more (split it so that each group's rows are in one file)"
            ),
            Self::GroupTooLarge { line, key, limit } => write!(
                f,
                "line {line}: group {} has more than {limit} rows (is the group_by column the \
                 right one?)",
                quoted(key)
            ),
        }
    }
}

/// What may sit at an output folder's entry ([`crate::DatasetError::OutputOccupied`]).
#[derive(Debug, Clone, PartialEq, Eq)]
#[non_exhaustive]
pub enum Occupant {
    /// A top-level output: absent, cafm's link through `current`, or (cafm's earlier layout)
    /// a regular file or folder.
    Output {
        /// The link cafm makes there.
        link: PathBuf,
        /// Whether the output is a folder.
        folder: bool,
    },
    /// `current`: cafm's link to a generation.
    CurrentLink,
}

impl fmt::Display for Occupant {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Output { link, folder } => write!(
                f,
                "an output cafm made (expected absent, a symlink to {} or a regular {})",
                link.display(),
                if *folder { "folder" } else { "file" }
            ),
            Self::CurrentLink => write!(
                f,
                "cafm's link to the current generation (a symlink to {}RUN)",
                crate::names::GENERATION_PREFIX
            ),
        }
    }
}
