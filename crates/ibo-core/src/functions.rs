//! Benchmark functions (filled in).
