//! Fitting throughput.
fn main() {}
