//! cargo-fuzz target `canopen_frame`: the body and its invariants are `rtd_fuzz_targets::canopen::canopen_frame`.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| rtd_fuzz_targets::canopen::canopen_frame(data));
