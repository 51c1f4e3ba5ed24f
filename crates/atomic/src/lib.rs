//! The one way cafm writes a file.
//!
//! [`AtomicFile`] writes to a temporary file in the target's own folder (so the final rename
//! stays on one file system, where `rename(2)` is atomic), fsyncs it, and renames it over the
//! target only on [`AtomicFile::commit`]. A reader sees the old file or the complete new one,
//! never a part; an error or a drop before the commit deletes the temporary file and leaves
//! the target untouched.
//!
//! The target must be a regular file or absent. A symlink, folder, FIFO, socket or device
//! node at the target is refused with [`AtomicError::NotRegular`] before anything is written:
//! a rename would replace the node itself (as root, `--out /dev/full` would otherwise turn
//! `/dev/full` into a regular file).
//!
//! New files get the mode `File::create` gives (`0o666` less the umask, so `0o644` under the
//! usual `022`), not tempfile's private `0o600`.
//!
//! Temporary names are `.NAME.XXXXXX.cafm.partial` ([`is_temp_name`] recognises them), so a
//! later run can remove what a killed one left behind, and only that. Errors name the
//! target, never the temporary.
//!
//! [`guard`] holds the other half of writing safely: no output replaces one of its inputs
//! ([`Inputs`], [`GuardError`]).
//!
//! ```
//! use std::io::Write;
//! let dir = tempfile::tempdir()?;
//! let path = dir.path().join("hello.txt");
//! let mut f = cafm_atomic::AtomicFile::create(&path)?;
//! f.write_all(b"hello\n")?;
//! assert!(!path.exists()); // nothing is visible before the commit
//! f.commit()?;
//! assert_eq!(std::fs::read(&path)?, b"hello\n");
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

mod error;
mod file;
pub mod guard;
mod target;
mod temp;

pub use error::{AtomicError, TargetKind};
pub use file::{AtomicFile, sync_dir, write};
pub use guard::{Collision, GuardError, Inputs};
pub use target::{check_target, kind_name};
pub use temp::{TEMP_SUFFIX, is_temp_name, temp_path};
