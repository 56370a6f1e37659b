//! cargo-fuzz target `state_file`: the body and its invariants are `rtd_fuzz_targets::state_file::state_file`.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| rtd_fuzz_targets::state_file::state_file(data));
