//! cargo-fuzz target `udp_datagram`: the body and its invariants are `rtd_fuzz_targets::udp::udp_datagram`.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| rtd_fuzz_targets::udp::udp_datagram(data));
