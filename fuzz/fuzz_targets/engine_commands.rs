//! cargo-fuzz target `engine_commands`: the body and its invariants are `rtd_fuzz_targets::engine::engine_commands`.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| rtd_fuzz_targets::engine::engine_commands(data));
