//! cargo-fuzz target `udp_sequence`: the body and its invariants are `rtd_fuzz_targets::udp::udp_sequence`.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| rtd_fuzz_targets::udp::udp_sequence(data));
