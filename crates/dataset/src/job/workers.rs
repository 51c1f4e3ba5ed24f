//! How many worker threads a run starts: what was asked, capped at the work (the rows) and at
//! what the machine runs at once, so `threads = 100000` on a hundred rows starts a few.

use std::fmt;

use crate::error::DatasetError;

/// The most workers per core of the machine ([`std::thread::available_parallelism`]): more
/// than one lets a user keep the cores busy while some workers wait on the disk, more than a
/// few only costs memory and scheduling.
pub(crate) const THREADS_PER_CORE: usize = 4;

/// The workers of a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Workers {
    /// Threads to start; `None` lets the pool choose (every core).
    pub(crate) threads: Option<usize>,
    /// What was asked, when a cap lowered it.
    pub(crate) capped: Option<Cap>,
}

/// Why fewer workers start than were asked.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Cap {
    /// The threads asked for.
    pub(crate) asked: usize,
    /// What set the cap.
    pub(crate) by: CapBy,
}

/// What caps the workers.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum CapBy {
    /// The rows to fit (counted, or estimated from the file's size).
    Rows {
        /// The rows.
        rows: u64,
        /// Whether counted.
        exact: bool,
    },
    /// The machine: [`THREADS_PER_CORE`] per core.
    Machine {
        /// The cores.
        cores: usize,
    },
}

impl Workers {
    /// The workers for `asked` threads (`None`: every core) on `rows` rows (`None` or 0 when
    /// not known), on a machine of `cores` cores.
    pub(crate) fn choose(
        asked: Option<usize>,
        rows: Option<(u64, bool)>,
        cores: usize,
    ) -> Result<Self, DatasetError> {
        let Some(asked) = asked else {
            return Ok(Self {
                threads: None,
                capped: None,
            });
        };
        if asked == 0 {
            return Err(DatasetError::NoThreads);
        }
        let mut threads = asked;
        let mut by = None;
        if let Some((rows, exact)) = rows.filter(|r| r.0 > 0)
            && rows < threads as u64
        {
            threads = rows as usize;
            by = Some(CapBy::Rows { rows, exact });
        }
        let machine = cores.max(1).saturating_mul(THREADS_PER_CORE);
        if machine < threads {
            threads = machine;
            by = Some(CapBy::Machine { cores });
        }
        Ok(Self {
            threads: Some(threads),
            capped: by.map(|by| Cap { asked, by }),
        })
    }
}

/// The cores of this machine as the standard library sees them (affinity and cgroup quotas
/// included); 1 when it cannot tell.
pub(crate) fn cores() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

impl fmt::Display for Cap {
    /// `100000 asked, capped at the input's 100 rows`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} asked, capped at ", self.asked)?;
        match self.by {
            CapBy::Rows { rows, exact: true } => write!(f, "the input's {rows} rows"),
            CapBy::Rows { rows, exact: false } => write!(f, "the input's rows (about {rows})"),
            CapBy::Machine { cores } => {
                write!(f, "{THREADS_PER_CORE} per core of this machine's {cores}")
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn workers_are_capped_at_the_rows_and_the_machine() {
        let w = |asked, rows, cores| Workers::choose(asked, rows, cores).unwrap();
        assert_eq!(w(None, Some((100, true)), 2).threads, None);
        let fine = w(Some(2), Some((100, true)), 2);
        assert_eq!((fine.threads, fine.capped), (Some(2), None));
        let rows = w(Some(100_000), Some((5, true)), 64);
        assert_eq!(rows.threads, Some(5));
        assert_eq!(
            rows.capped.unwrap().to_string(),
            "100000 asked, capped at the input's 5 rows"
        );
        let machine = w(Some(4_294_967_296), Some((100, true)), 2);
        assert_eq!(machine.threads, Some(8));
        assert_eq!(
            machine.capped.unwrap().to_string(),
            "4294967296 asked, capped at 4 per core of this machine's 2"
        );
        // Rows unknown (a pipe): only the machine caps.
        assert_eq!(w(Some(1000), Some((0, false)), 2).threads, Some(8));
        assert_eq!(w(Some(1000), None, 1).threads, Some(4));
        assert!(matches!(
            Workers::choose(Some(0), None, 2),
            Err(DatasetError::NoThreads)
        ));
    }
}
