//! [`RunOption`]: a run's options by name, for the errors about them.

use std::fmt;

/// An option of a run, by its [`crate::RunOptions`] field. Errors about an option name it
/// so ([`crate::DatasetError::options`]); a command line shows its own flag for it instead.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum RunOption {
    /// [`crate::RunOptions::landmarks`].
    Landmarks,
    /// [`crate::RunOptions::format`].
    Format,
    /// [`crate::RunOptions::scheme`].
    Scheme,
    /// [`crate::RunOptions::out`].
    Out,
    /// The fit's method (`RunOptions::fit.method`).
    Method,
    /// The fit's loss (`RunOptions::fit.loss`).
    Loss,
    /// [`crate::RunOptions::threads`].
    Threads,
    /// [`crate::RunOptions::outputs`].
    Outputs,
    /// [`crate::RunOptions::image_height`].
    ImageHeight,
    /// [`crate::RunOptions::group_by`].
    GroupBy,
    /// [`crate::RunOptions::texture_size`].
    TextureSize,
    /// [`crate::RunOptions::auto_loss_scale`].
    AutoLossScale,
    /// [`crate::RunOptions::check_swaps`].
    CheckSwaps,
    /// [`crate::RunOptions::overlay_format`].
    OverlayFormat,
}

impl RunOption {
    /// The option's name in the library's messages: the field's name (`threads`, `out`, …).
    pub fn name(self) -> &'static str {
        match self {
            Self::Landmarks => "landmarks",
            Self::Format => "format",
            Self::Scheme => "scheme",
            Self::Out => "out",
            Self::Method => "method",
            Self::Loss => "loss",
            Self::Threads => "threads",
            Self::Outputs => "outputs",
            Self::ImageHeight => "image_height",
            Self::GroupBy => "group_by",
            Self::TextureSize => "texture_size",
            Self::AutoLossScale => "auto_loss_scale",
            Self::CheckSwaps => "check_swaps",
            Self::OverlayFormat => "overlay_format",
        }
    }
}

impl fmt::Display for RunOption {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}
