//! The `staa` binary end to end: exit codes, messages, and that a failed run
//! leaves no output file behind.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn staa() -> Command {
    Command::new(env!("CARGO_BIN_EXE_staa"))
}

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn bad(name: &str) -> PathBuf {
    root().join("tests/fixtures/bad").join(name)
}

fn run(cmd: &mut Command) -> Output {
    cmd.output().expect("run staa")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Runs `staa render SCENE -o DIR/out.exr --preview DIR/out.png --stats DIR/s.json
/// EXTRA...` and checks it fails with exit 2, without panicking, without writing
/// any file; returns stderr.
fn render_fails(scene: &Path, extra: &[&str]) -> String {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out.exr");
    let o = run(staa()
        .arg("render")
        .arg(scene)
        .arg("-o")
        .arg(&out)
        .arg("--preview")
        .arg(dir.path().join("out.png"))
        .arg("--stats")
        .arg(dir.path().join("s.json"))
        .arg("--quiet")
        .args(extra));
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{}: {err}", scene.display());
    assert!(!err.contains("panicked"), "{err}");
    let left: Vec<_> = std::fs::read_dir(dir.path()).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert!(left.is_empty(), "files left behind: {left:?}");
    err
}

fn marked_line(path: &Path) -> usize {
    let text = std::fs::read_to_string(path).unwrap();
    text.lines().position(|l| l.contains("# ERROR")).expect("marker") + 1
}

#[test]
fn missing_scene_file() {
    let err = render_fails(&root().join("scenes/no_such_scene.toml"), &[]);
    assert!(err.contains("no_such_scene.toml"), "{err}");
}

#[test]
fn malformed_scenes_name_file_and_line() {
    for name in ["syntax.toml", "unknown_key.toml", "missing_obj.toml", "topology_vertices.toml", "wrong_type.toml", "bad_enum.toml"] {
        let path = bad(name);
        let err = render_fails(&path, &[]);
        let line = marked_line(&path);
        assert!(err.contains(&format!("{}:{line}", path.display())), "{name}: {err}");
    }
}

#[test]
fn bad_command_lines_exit_2() {
    let scene = root().join("scenes/checker_fall.toml");
    for extra in [
        &["--res", "0x10"][..],
        &["--res", "abc"],
        &["--spp", "0"],
        &["--method", "raytrace"],
        &["--threads", "0"],
        &["--set", "render.width"],
        &["--set", "render.nosuchkey=3"],
        &["--set", "render.spp=-4"],
    ] {
        let err = render_fails(&scene, extra);
        assert!(err.starts_with("staa: error:") || err.contains("error"), "{extra:?}: {err}");
    }
    let o = run(staa().arg("render"));
    assert_eq!(o.status.code(), Some(2));
    let o = run(staa().arg("frobnicate"));
    assert_eq!(o.status.code(), Some(2));
    let o = run(staa().arg("--help"));
    assert_eq!(o.status.code(), Some(0));
}

#[test]
fn render_writes_exr_preview_and_stats_and_diff_compares() {
    let dir = tempfile::tempdir().unwrap();
    let scene = root().join("scenes/checker_fall.toml");
    let a = dir.path().join("a.exr");
    let b = dir.path().join("b.exr");
    let stats = dir.path().join("stats.json");
    for (out, seed) in [(&a, "1"), (&b, "2")] {
        let o = run(staa()
            .args(["render"])
            .arg(&scene)
            .args(["--method", "stochastic", "--spp", "4", "--res", "32x32", "--seed", seed, "--quiet", "-o"])
            .arg(out)
            .arg("--stats")
            .arg(&stats)
            .arg("--preview")
            .arg(dir.path().join("p.png")));
        assert!(o.status.success(), "{}", stderr(&o));
    }
    let json: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&stats).unwrap()).unwrap();
    for key in ["wall_seconds", "method", "width", "height", "samples_per_pixel", "phases"] {
        assert!(json.get(key).is_some(), "stats lack {key}: {json}");
    }
    assert_eq!(json["method"], "stochastic");
    assert_eq!(json["width"], 32);
    assert_eq!(json["samples_per_pixel"], 4);
    assert!(dir.path().join("p.png").exists());

    let o = run(staa().arg("diff").arg(&a).arg(&b).arg("--json"));
    assert!(o.status.success(), "{}", stderr(&o));
    let d: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let rmse = d["rmse"].as_f64().unwrap();
    assert!(rmse > 0.0 && rmse < 0.2, "{d}");
    let o = run(staa().arg("diff").arg(&a).arg(&a).arg("--json"));
    let d: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(d["rmse"].as_f64(), Some(0.0));
    let o = run(staa().arg("diff").arg(&a).arg(dir.path().join("missing.exr")));
    assert_eq!(o.status.code(), Some(2));
}

#[test]
fn output_is_identical_for_any_thread_count() {
    let dir = tempfile::tempdir().unwrap();
    let scene = root().join("scenes/door_swing.toml");
    let mut files = Vec::new();
    for threads in ["1", "2", "3"] {
        for method in ["stochastic", "analytic"] {
            let out = dir.path().join(format!("{method}_{threads}.exr"));
            let o = run(staa()
                .arg("render")
                .arg(&scene)
                .args(["--method", method, "--spp", "2", "--res", "40x40", "--quiet", "--threads", threads, "-o"])
                .arg(&out)
                .args(["--set", "render.tile_size=7"]));
            assert!(o.status.success(), "{}", stderr(&o));
            files.push((method, out));
        }
    }
    for method in ["stochastic", "analytic"] {
        let images: Vec<_> = files
            .iter()
            .filter(|f| f.0 == method)
            .map(|f| staa::output::read_exr(&f.1).unwrap())
            .collect();
        for img in &images[1..] {
            for (c0, c1) in images[0].channels.iter().zip(&img.channels) {
                assert_eq!(c0.name, c1.name);
                assert!(c0.data.iter().zip(&c1.data).all(|(a, b)| a.to_bits() == b.to_bits()), "{method} {}", c0.name);
            }
        }
    }
}

/// `staa bench ARGS` writing into `dir` (its reference cache there too): the rows of
/// `bench/rows.json`, after asserting that it succeeded.
fn bench_rows(dir: &tempfile::TempDir, args: &[&str]) -> Vec<serde_json::Value> {
    let o = run(staa().current_dir(root()).arg("bench").args(args).arg("--out").arg(dir.path()).arg("--cache").arg(dir.path().join("cache")));
    assert!(o.status.success(), "{}", stderr(&o));
    serde_json::from_str(&std::fs::read_to_string(dir.path().join("bench/rows.json")).unwrap()).unwrap()
}

/// `staa bench --suites shortcuts` runs end to end on a paper scene, its own check
/// that the shortcuts leave the image as it is included (compared in target-error
/// mode, door_swing's images at 96² differed by 2e-3 and the suite failed), and
/// writes the rows of the scene where nothing moves.
#[test]
fn bench_shortcuts_suite_runs_on_the_default_scenes() {
    let dir = tempfile::tempdir().unwrap();
    let rows = bench_rows(&dir, &["scenes/door_swing.toml", "--quick", "--suites", "shortcuts", "--res", "96x96", "--repeats", "1", "--threads", "2"]);
    for label in ["shortcuts on", "shortcuts off", "all AOVs"] {
        assert!(rows.iter().any(|r| r["scene"] == "door_swing" && r["label"] == label), "{label}: {rows:?}");
    }
    assert!(rows.iter().any(|r| r["scene"] == "static_sphere"), "{rows:?}");
}

/// `staa bench --suites heavy` (quick: small versions of the heavy scenes, the
/// stress scene generated by its script) runs end to end, and its
/// candidate-efficiency rows are consistent: the ideal count is at most the
/// candidates (every covering entry is a candidate) and positive where something
/// covers the samples; the heavy scenes' rows carry the clamped RMSE, and the
/// report compares the analytic default with stochastic sampling on it.
#[test]
fn bench_heavy_suite_reports_candidate_efficiency() {
    let dir = tempfile::tempdir().unwrap();
    let rows = bench_rows(&dir, &["scenes/checker_fall.toml", "--quick", "--suites", "heavy", "--res", "24x16", "--reference-spp", "4", "--repeats", "1", "--threads", "2"]);
    let eff: Vec<_> = rows.iter().filter(|r| r["suite"] == "efficiency").collect();
    let scenes: Vec<&str> = eff.iter().map(|r| r["scene"].as_str().unwrap()).collect();
    assert_eq!(scenes, ["checker_fall", "moving_sphere_4k", "rotating_knot_2k", "stress"]);
    for r in &eff {
        let (ideal, cands) = (r["ideal_per_visibility_sample"].as_f64().unwrap(), r["candidates_per_visibility_sample"].as_f64().unwrap());
        assert!(ideal > 0.0 && ideal <= cands, "{r}");
    }
    assert!(rows.iter().any(|r| r["suite"] == "error" && r["scene"] == "rotating_knot_2k" && r["rmse"].is_number()));
    for scene in ["moving_sphere_4k", "rotating_knot_2k", "stress"] {
        let clamped: Vec<f64> = rows.iter().filter(|r| r["suite"] == "error" && r["scene"] == scene).filter_map(|r| r["rmse_clamped"].as_f64()).collect();
        assert!(!clamped.is_empty() && clamped.iter().all(|e| e.is_finite() && *e >= 0.0), "{scene}: {rows:?}");
    }
    let md = std::fs::read_to_string(dir.path().join("BENCHMARKS.md")).unwrap();
    assert!(md.contains("## Candidate efficiency"), "{md}");
    let heavy = md.split("## The analytic default against stochastic sampling (clamped RMSE)").nth(1).expect("the clamped-RMSE comparison");
    for scene in ["moving_sphere_4k", "rotating_knot_2k", "stress"] {
        assert!(heavy.lines().any(|l| l.starts_with(&format!("| {scene} | stochastic 4 spp |"))), "{scene}: {heavy}");
    }
}
