//! Fuzzes the whole loader from disk: the scene text, up to four OBJ files and a PNG
//! texture split out of the input (see `fuzz/harness.rs` for the format), the
//! deformation topology checks, motion baking, and the render-space invariants of
//! every scene that loads. The body is `fuzz/harness.rs`, shared with
//! `tests/fuzz_regressions.rs`.
#![no_main]

#[path = "../harness.rs"]
mod harness;

use std::path::PathBuf;
use std::sync::OnceLock;

/// A private folder for the input's files, made once per process.
fn dir() -> &'static PathBuf {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let d = std::env::temp_dir().join(format!("staa-fuzz-load-{}", std::process::id()));
        std::fs::create_dir_all(&d).expect("create the fuzz folder");
        d
    })
}

libfuzzer_sys::fuzz_target!(|data: &[u8]| harness::scene_load(data, dir()));
