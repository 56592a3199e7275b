//! criterion benchmarks of dfid-core live in `benches/kernels.rs`.
