//! Fuzzes the scene text stage: TOML syntax, key names, types, enum values, finite
//! numbers, `--set` overrides (`#--set KEY=VALUE` lines) and the file:line of every
//! error. No disk access. The body is `fuzz/harness.rs`, shared with
//! `tests/fuzz_regressions.rs`.
#![no_main]

#[path = "../harness.rs"]
mod harness;

libfuzzer_sys::fuzz_target!(|data: &[u8]| harness::scene_parse(data));
