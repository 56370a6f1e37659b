//! rtd-bench: the latency benchmark harness (being written).
fn main() {}
