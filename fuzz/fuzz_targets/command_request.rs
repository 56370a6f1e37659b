//! cargo-fuzz target `command_request`: the body and its invariants are `rtd_fuzz_targets::command::command_request`.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| rtd_fuzz_targets::command::command_request(data));
