//! cargo-fuzz target `config`: the body and its invariants are `rtd_fuzz_targets::config::config`.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| rtd_fuzz_targets::config::config(data));
