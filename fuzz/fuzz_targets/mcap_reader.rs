//! cargo-fuzz target `mcap_reader`: the body and its invariants are `rtd_fuzz_targets::mcap::mcap_reader`.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| rtd_fuzz_targets::mcap::mcap_reader(data));
