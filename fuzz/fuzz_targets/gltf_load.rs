//! Fuzzes the glTF loader from disk: a `.glb` or `.gltf` input, its chunks, JSON,
//! buffers, accessors, animations, skins and images, then the evaluation of every
//! asset that loads. The body is `fuzz/harness.rs`, shared with
//! `tests/fuzz_regressions.rs`.
#![no_main]

#[path = "../harness.rs"]
mod harness;

use std::path::PathBuf;
use std::sync::OnceLock;

/// A private folder for the input's file, made once per process.
fn dir() -> &'static PathBuf {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let d = std::env::temp_dir().join(format!("staa-fuzz-gltf-{}", std::process::id()));
        std::fs::create_dir_all(&d).expect("create the fuzz folder");
        d
    })
}

libfuzzer_sys::fuzz_target!(|data: &[u8]| harness::gltf_load(data, dir()));
