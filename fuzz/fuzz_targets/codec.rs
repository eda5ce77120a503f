//! cargo-fuzz target `codec`: see [`harness::codec`] (crane-testkit, shared with tests/fuzz_replay.rs).
#![no_main]

use crane_testkit::fuzz as harness;

libfuzzer_sys::fuzz_target!(|data: &[u8]| harness::codec(data));
