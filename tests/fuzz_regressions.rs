//! Replays every committed fuzz input through the code the fuzz targets run
//! (`fuzz/harness.rs`, included here): the seed and minimised corpora in
//! `fuzz/corpus/<target>/` and the crash reproducers in `fuzz/regressions/<target>/`.
//! Loading may fail (most inputs are malformed); it must not panic, every error must
//! say where it comes from, and every scene that loads must satisfy the render-space
//! invariants. See `fuzz/README.md` for running the fuzzers themselves.

#[path = "../fuzz/harness.rs"]
mod harness;

use std::path::{Path, PathBuf};

fn inputs(target: &str) -> Vec<PathBuf> {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("fuzz");
    let mut files = Vec::new();
    for dir in [root.join("corpus").join(target), root.join("regressions").join(target)] {
        let Ok(entries) = std::fs::read_dir(&dir) else { continue };
        for e in entries {
            let p = e.unwrap().path();
            if p.is_file() && p.file_name().is_some_and(|n| n != "README.md") {
                files.push(p);
            }
        }
    }
    files.sort();
    files
}

/// Runs `f` on every input, reporting all failures (with the file) at once.
fn replay(files: &[PathBuf], f: impl Fn(&Path, &[u8])) {
    let failures: Vec<String> = files
        .iter()
        .filter_map(|p| {
            let data = std::fs::read(p).unwrap();
            std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| f(p, &data))).err().map(|e| {
                let msg = e
                    .downcast_ref::<String>()
                    .cloned()
                    .or_else(|| e.downcast_ref::<&str>().map(|s| s.to_string()))
                    .unwrap_or_default();
                format!("{}: {msg}", p.display())
            })
        })
        .collect();
    assert!(failures.is_empty(), "{} of {} inputs failed:\n{}", failures.len(), files.len(), failures.join("\n"));
}

#[test]
fn scene_parse_corpus_replays() {
    let files = inputs("scene_parse");
    assert!(files.len() >= 20, "the scene_parse corpus is missing ({} files)", files.len());
    replay(&files, |_, data| harness::scene_parse(data));
}

#[test]
fn scene_load_corpus_replays() {
    let files = inputs("scene_load");
    assert!(files.len() >= 10, "the scene_load corpus is missing ({} files)", files.len());
    let dir = tempfile::tempdir().unwrap();
    replay(&files, |_, data| harness::scene_load(data, dir.path()));
}

#[test]
fn gltf_load_corpus_replays() {
    let files = inputs("gltf_load");
    assert!(files.len() >= 10, "the gltf_load corpus is missing ({} files)", files.len());
    let dir = tempfile::tempdir().unwrap();
    replay(&files, |_, data| harness::gltf_load(data, dir.path()));
}

#[test]
fn gltf_inputs_that_name_outside_files_are_skipped() {
    let dir = tempfile::tempdir().unwrap();
    for uri in ["/etc/passwd", "../x.bin", "a\\\\b", "%2Fetc%2Fpasswd", "file:x"] {
        let text = format!("{{\"asset\":{{\"version\":\"2.0\"}},\"buffers\":[{{\"byteLength\":1,\"uri\":\"{uri}\"}}]}}");
        harness::gltf_load(text.as_bytes(), dir.path());
        assert!(!dir.path().join("asset.gltf").exists(), "{uri} was loaded");
    }
    harness::gltf_load(b"{\"asset\":{\"version\":\"2.0\"},\"buffers\":[{\"byteLength\":1,\"uri\":\"x.bin\"}]}", dir.path());
    assert!(dir.path().join("asset.gltf").exists());
}

/// The parser's corpus is also a set of scenes (without files) for the loader.
#[test]
fn scene_parse_corpus_loads() {
    let dir = tempfile::tempdir().unwrap();
    replay(&inputs("scene_parse"), |_, data| harness::scene_load(data, dir.path()));
}

#[test]
fn load_input_splits_into_scene_obj_and_png() {
    let data = b"[render]\nspp = 1\n#--- obj\nv 0 0 0\n#--- obj\nf 1 1 1\n#--- png\n\x89PNG\n#--- obj\n";
    let input = harness::split_load_input(data);
    assert_eq!(input.scene, b"[render]\nspp = 1\n");
    assert_eq!(input.objs, vec![&b"v 0 0 0\n"[..], &b"f 1 1 1\n"[..]]);
    assert_eq!(input.png, Some(&b"\x89PNG\n#--- obj\n"[..]));
    let plain = harness::split_load_input(b"background = 1\n");
    assert_eq!(plain.scene, b"background = 1\n");
    assert!(plain.objs.is_empty() && plain.png.is_none());
    assert_eq!(
        harness::overrides_of("#--set render.spp=4\n#--set =x\nspp = 1\n#--set a.b = [1, 2]"),
        vec![("render.spp".to_string(), "4".to_string()), ("a.b".to_string(), "[1, 2]".to_string())]
    );
}
