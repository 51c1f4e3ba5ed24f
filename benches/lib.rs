//! Shared inputs for the fitting benches.
