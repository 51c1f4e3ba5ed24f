//! The commit's fault hook for the kill tests (cargo feature `failpoints`, which only the
//! tests turn on): with `CAFM_FAILPOINT_RENAME=N` the process exits with [`FAILPOINT_EXIT`]
//! just before the Nth rename, link or removal of the commit (counted from 1), as a kill
//! would. Without the feature, [`Failpoint`] is an empty type whose steps do nothing.

use std::path::Path;

/// The variable naming the step to stop before.
#[cfg(feature = "failpoints")]
pub const FAILPOINT_VAR: &str = "CAFM_FAILPOINT_RENAME";
/// The exit code of a process stopped by [`FAILPOINT_VAR`].
#[cfg(feature = "failpoints")]
pub const FAILPOINT_EXIT: i32 = 86;

/// Counts the commit's steps and stops the process at the one [`FAILPOINT_VAR`] names.
#[derive(Debug, Default)]
pub(crate) struct Failpoint {
    #[cfg(feature = "failpoints")]
    at: Option<u64>,
    #[cfg(feature = "failpoints")]
    step: u64,
}

impl Failpoint {
    /// Reads [`FAILPOINT_VAR`] (with the feature); honoured only by the commit code.
    pub(crate) fn from_env() -> Self {
        #[cfg(feature = "failpoints")]
        {
            Self {
                at: std::env::var(FAILPOINT_VAR)
                    .ok()
                    .and_then(|v| v.trim().parse().ok()),
                step: 0,
            }
        }
        #[cfg(not(feature = "failpoints"))]
        {
            Self::default()
        }
    }

    /// Called before each step; exits like a kill (no destructors, no cleanup) at the chosen
    /// one.
    #[cfg_attr(not(feature = "failpoints"), inline(always))]
    pub(crate) fn step(&mut self, what: &Path) {
        #[cfg(feature = "failpoints")]
        {
            use std::io::Write as _;
            self.step += 1;
            if self.at == Some(self.step) {
                let _ = writeln!(
                    std::io::stderr().lock(),
                    "{FAILPOINT_VAR}={}: stopping before {}",
                    self.step,
                    what.display()
                );
                std::process::exit(FAILPOINT_EXIT);
            }
        }
        #[cfg(not(feature = "failpoints"))]
        let _ = what;
    }
}
