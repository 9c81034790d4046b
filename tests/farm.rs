//! Render-farm use of the `staa` binary, end to end: determinism over threads and
//! tile sizes, crops and `staa merge` bit for bit (all channels, AOVs included),
//! frame sequences with scene time per frame, `--skip-existing`, progress lines,
//! bad input, SIGINT/SIGTERM, the Slurm script, and the OpenJD job template run
//! through the Open Job Description reference CLI.
//!
//! Needs (installed by `.ci/install-deps.sh`): `exrheader` and `exrmaketiled`
//! (Debian `openexr`, the OpenEXR reference tools) and `openjd` (PyPI
//! `openjd-cli`, pinned there). A missing tool fails the test that needs it, with a
//! message saying what to install; nothing is skipped silently.

use std::collections::BTreeSet;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

use staa::output::{read_exr, Image, Window};

const ALL_AOVS: &str = r#"output.aovs=["Z", "motion", "id", "coverage", "samples"]"#;

fn staa() -> Command {
    Command::new(env!("CARGO_BIN_EXE_staa"))
}

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn scene(name: &str) -> PathBuf {
    root().join("scenes").join(name)
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Runs `staa ARGS`, asserts success, returns the output.
fn ok(args: &[&str]) -> Output {
    let o = staa().args(args).output().expect("run staa");
    assert!(o.status.success(), "staa {args:?} failed: {}", stderr(&o));
    o
}

/// Runs `staa ARGS` in `dir` (an otherwise empty folder), asserts exit 2 and that
/// no file appeared; returns stderr.
fn fails_2(dir: &Path, args: &[&str]) -> String {
    let before = listing(dir);
    let o = staa().args(args).current_dir(dir).output().expect("run staa");
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "staa {args:?}: {err}");
    assert!(err.contains("staa: error:") && !err.contains("panicked"), "{args:?}: {err}");
    assert_eq!(listing(dir), before, "staa {args:?} left files behind");
    err
}

/// Every file below `dir`, relative, hidden (temporary) files included.
fn listing(dir: &Path) -> BTreeSet<String> {
    fn walk(base: &Path, dir: &Path, out: &mut BTreeSet<String>) {
        for e in std::fs::read_dir(dir).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                walk(base, &p, out);
            } else {
                out.insert(p.strip_prefix(base).unwrap().to_string_lossy().into_owned());
            }
        }
    }
    let mut out = BTreeSet::new();
    walk(dir, dir, &mut out);
    out
}

fn p(path: &Path) -> &str {
    path.to_str().expect("utf-8 temp path")
}

/// Renders `scene` at `res` with `extra` flags to `out` (quietly).
fn render(scene: &Path, out: &Path, res: &str, extra: &[&str]) {
    let mut args = vec!["render", p(scene), "--res", res, "--quiet", "-o", p(out)];
    args.extend_from_slice(extra);
    ok(&args);
}

/// Same size, same window, same channel names, same bits in every channel.
fn assert_same_pixels(a: &Image, b: &Image, what: &str) {
    assert_eq!((a.width, a.height), (b.width, b.height), "{what}: size");
    let mut an: Vec<&str> = a.channel_names().collect();
    let mut bn: Vec<&str> = b.channel_names().collect();
    an.sort_unstable();
    bn.sort_unstable();
    assert_eq!(an, bn, "{what}: channels");
    for c in &a.channels {
        let other = b.channel(&c.name).unwrap();
        if let Some(i) = c.data.iter().zip(other).position(|(x, y)| x.to_bits() != y.to_bits()) {
            panic!(
                "{what}: channel {} differs at pixel ({}, {}): {} vs {}",
                c.name,
                i % a.width,
                i / a.width,
                c.data[i],
                other[i]
            );
        }
    }
}

/// The pixels `x0..x1, y0..y1` of a full frame.
fn sub_image(full: &Image, x0: usize, y0: usize, x1: usize, y1: usize) -> Image {
    let mut im = Image::new(x1 - x0, y1 - y0);
    for c in &full.channels {
        let mut data = Vec::with_capacity((x1 - x0) * (y1 - y0));
        for y in y0..y1 {
            data.extend_from_slice(&c.data[y * full.width + x0..y * full.width + x1]);
        }
        im.set_channel(c.name.clone(), data).unwrap();
    }
    im
}

fn tool(name: &str, install: &str) -> PathBuf {
    let found = std::env::var_os("PATH").and_then(|paths| {
        std::env::split_paths(&paths).map(|d| d.join(name)).find(|p| p.is_file())
    });
    found.unwrap_or_else(|| panic!("`{name}` is not on PATH: {install} (see .ci/install-deps.sh)"))
}

/// The OpenEXR reference library's view of a file's windows (`exrheader`).
fn reference_windows(path: &Path) -> (String, String) {
    let exrheader = tool("exrheader", "apt-get install openexr");
    let o = Command::new(exrheader).arg(path).output().unwrap();
    assert!(o.status.success(), "exrheader {}: {}", path.display(), stderr(&o));
    let text = String::from_utf8_lossy(&o.stdout).into_owned();
    let line = |key: &str| {
        text.lines()
            .find(|l| l.starts_with(key))
            .and_then(|l| l.split_once("): "))
            .map(|(_, v)| v.trim().to_string())
            .unwrap_or_else(|| panic!("exrheader shows no {key}: {text}"))
    };
    (line("dataWindow"), line("displayWindow"))
}

// ---------------------------------------------------------------------------
// Determinism

/// Every method, AOVs on, a filter wider than a pixel (tiles recompute an apron):
/// `--threads 1, 2, 3` and all cores, tile sizes 7, 16, 64, give the same bits.
#[test]
fn threads_and_tile_sizes_do_not_change_a_bit() {
    let dir = tempfile::tempdir().unwrap();
    // (scene, method, --threads values (None: all cores), tile sizes)
    type Case<'a> = (&'a str, &'a str, Vec<Option<&'a str>>, Vec<&'a str>);
    let cases: Vec<Case> = vec![
        ("checker_fall.toml", "analytic", vec![Some("1"), Some("2"), Some("3"), None], vec!["7", "16", "64"]),
        ("checker_fall.toml", "stochastic", vec![Some("1"), Some("2"), Some("3"), None], vec!["7", "16", "64"]),
        ("checker_fall.toml", "instantaneous", vec![Some("1"), Some("2"), Some("3"), None], vec!["7", "16", "64"]),
        // Shadows, 32 motion segments, adaptive shading.
        ("door_swing.toml", "analytic", vec![Some("1"), Some("3")], vec!["7", "64"]),
    ];
    for (name, method, threads, tiles) in cases {
        let mut reference: Option<Image> = None;
        for t in &threads {
            for ts in &tiles {
                let out = dir.path().join(format!("{name}-{method}-{t:?}-{ts}.exr"));
                let tile_set = format!("render.tile_size={ts}");
                let mut extra = vec![
                    "--method",
                    method,
                    "--set",
                    ALL_AOVS,
                    "--set",
                    "render.pixel_filter.type=mitchell",
                    "--set",
                    &tile_set,
                    "--set",
                    "render.shading_adaptive=4",
                ];
                if let Some(t) = t {
                    extra.extend(["--threads", t]);
                }
                render(&scene(name), &out, "45x31", &extra);
                let im = read_exr(&out).unwrap();
                assert!(im.channel("samples.shading").is_some() && im.channel("motion.X").is_some());
                match &reference {
                    None => reference = Some(im),
                    Some(r) => assert_same_pixels(r, &im, &format!("{name} {method} threads {t:?} tile {ts}")),
                }
            }
        }
    }
}

// ---------------------------------------------------------------------------
// Crops and merge

/// Four crops of unequal sizes (not aligned to tiles), rendered separately, are
/// exactly the full frame's pixels, carry their place in the EXR header as the
/// reference library reads it, and `staa merge` rebuilds the full frame bit for
/// bit in every channel, AOVs included, for every method.
#[test]
fn four_crops_merge_to_the_full_frame_bit_for_bit() {
    let dir = tempfile::tempdir().unwrap();
    let (w, h) = (45usize, 31usize);
    let crops = [(0, 0, 17, 12), (17, 0, 45, 12), (0, 12, 29, 31), (29, 12, 45, 31)];
    let cases = [
        ("checker_fall.toml", "analytic"),
        ("checker_fall.toml", "stochastic"),
        ("checker_fall.toml", "instantaneous"),
        ("door_swing.toml", "analytic"),
        ("spot_sweep.toml", "analytic"),
    ];
    for (name, method) in cases {
        let tag = format!("{name}-{method}");
        let extra = ["--method", method, "--set", ALL_AOVS, "--set", "render.pixel_filter.type=gaussian", "--set", "render.tile_size=8"];
        let full_path = dir.path().join(format!("{tag}-full.exr"));
        render(&scene(name), &full_path, "45x31", &extra);
        let full = read_exr(&full_path).unwrap();
        assert_eq!((full.origin, full.display), ((0, 0), None));

        let mut parts = Vec::new();
        for (i, &(x0, y0, x1, y1)) in crops.iter().enumerate() {
            let path = dir.path().join(format!("{tag}-crop{i}.exr"));
            let crop = format!("{x0},{y0},{x1},{y1}");
            let mut e = extra.to_vec();
            e.extend(["--crop", &crop]);
            render(&scene(name), &path, "45x31", &e);
            let im = read_exr(&path).unwrap();
            assert_eq!((im.width, im.height), (x1 - x0, y1 - y0), "{tag} crop {i}: only the crop's pixels");
            assert_eq!(im.origin, (x0 as i32, y0 as i32));
            assert_eq!(im.display, Some(Window::new(0, 0, w, h)));
            assert_same_pixels(&sub_image(&full, x0, y0, x1, y1), &im, &format!("{tag} crop {i}"));
            if i == 1 {
                let (data, display) = reference_windows(&path);
                assert_eq!(data, format!("({x0} {y0}) - ({} {})", x1 - 1, y1 - 1));
                assert_eq!(display, format!("(0 0) - ({} {})", w - 1, h - 1));
            }
            parts.push(path);
        }
        let merged_path = dir.path().join(format!("{tag}-merged.exr"));
        let mut args = vec!["merge", "--quiet", "-o", p(&merged_path)];
        // Any order of the inputs.
        args.extend(parts.iter().rev().map(|p| p.to_str().unwrap()));
        ok(&args);
        let merged = read_exr(&merged_path).unwrap();
        assert_same_pixels(&full, &merged, &format!("{tag} merged"));
        assert_eq!((merged.origin, merged.display), ((0, 0), None));
        assert_eq!(reference_windows(&merged_path), reference_windows(&full_path));
        // The render attributes survive; render seconds are the sum over the crops.
        for key in ["staa.method", "staa.spp", "staa.seed", "staa.shutter", "staa.accel", "staa.version"] {
            assert_eq!(merged.attribute(key), full.attribute(key), "{tag} {key}");
        }
        let secs = |im: &Image| match im.attribute("staa.renderSeconds") {
            Some(staa::output::AttrValue::F32(s)) => *s as f64,
            other => panic!("renderSeconds: {other:?}"),
        };
        let sum: f64 = parts.iter().map(|p| secs(&read_exr(p).unwrap())).sum();
        assert!((secs(&merged) - sum).abs() <= 1e-6 * sum.max(1.0), "{} vs {sum}", secs(&merged));
    }
    assert!(listing(dir.path()).iter().all(|f| !f.contains("staa-tmp")));
}

/// The OpenEXR reference library reads a crop's pixels at the right place: a crop
/// copied by `exrmaketiled` (OpenEXR's own reader and writer) reads back with the
/// same window and bits.
#[test]
fn reference_library_reads_crop_pixels_in_place() {
    let exrmaketiled = tool("exrmaketiled", "apt-get install openexr");
    let dir = tempfile::tempdir().unwrap();
    let crop = dir.path().join("crop.exr");
    render(&scene("checker_fall.toml"), &crop, "40x36", &["--crop", "5,19,33,36", "--set", ALL_AOVS]);
    let tiled = dir.path().join("tiled.exr");
    let o = Command::new(exrmaketiled).arg(&crop).arg(&tiled).output().unwrap();
    assert!(o.status.success(), "exrmaketiled: {}", stderr(&o));
    let a = read_exr(&crop).unwrap();
    let b = read_exr(&tiled).unwrap();
    assert_eq!((b.origin, b.display), ((5, 19), Some(Window::new(0, 0, 40, 36))));
    assert_same_pixels(&a, &b, "crop through the reference library");
}

/// Overlaps, gaps, mismatched channel sets and crops of different renders are
/// errors (exit 2) naming the files; nothing is written.
#[test]
fn merge_refuses_crops_that_do_not_fit() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let s = scene("checker_fall.toml");
    let part = |name: &str, crop: &str, extra: &[&str]| {
        let path = d.join(name);
        let mut e = vec!["--crop", crop];
        e.extend_from_slice(extra);
        render(&s, &path, "32x20", &e);
        path
    };
    let top = part("top.exr", "0,0,32,10", &[]);
    let bottom = part("bottom.exr", "0,10,32,20", &[]);
    let overlap = part("overlap.exr", "0,8,32,20", &[]);
    let short = part("short.exr", "0,10,30,20", &[]);
    let aovs = part("aovs.exr", "0,10,32,20", &["--set", ALL_AOVS]);
    let seed = part("seed.exr", "0,10,32,20", &["--seed", "7"]);
    // Another scene with the same settings: only the fingerprint tells them apart.
    let other_scene = d.join("other_scene.exr");
    render(&scene("spot_sweep.toml"), &other_scene, "32x20", &["--crop", "0,10,32,20"]);
    let other_res = d.join("other.exr");
    render(&s, &other_res, "32x21", &["--crop", "0,10,32,21"]);
    let sub = tempfile::tempdir().unwrap();
    let out = sub.path().join("full.exr");
    let merge = |inputs: &[&Path]| {
        let mut args = vec!["merge".to_string(), "-o".into(), p(&out).into()];
        args.extend(inputs.iter().map(|i| p(i).to_string()));
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        fails_2(sub.path(), &args)
    };
    let e = merge(&[&top, &overlap]);
    assert!(e.contains("top.exr") && e.contains("overlap.exr") && e.contains("overlap"), "{e}");
    let e = merge(&[&top, &short]);
    assert!(e.contains("missing") && e.contains("x 30..32, y 10..20") && e.contains("short.exr"), "{e}");
    let e = merge(&[&top]);
    assert!(e.contains("missing") && e.contains("top.exr"), "{e}");
    let e = merge(&[&top, &aovs]);
    assert!(e.contains("aovs.exr") && e.contains("channels"), "{e}");
    let e = merge(&[&top, &seed]);
    assert!(e.contains("seed.exr") && e.contains("staa.seed"), "{e}");
    assert!(e.contains("= \"7\"") && !e.contains("Text("), "no debug text: {e}");
    let e = merge(&[&top, &other_scene]);
    assert!(e.contains("other_scene.exr") && e.contains("staa.fingerprint") && e.contains("different scenes or settings"), "{e}");
    let e = merge(&[&top, &other_res]);
    assert!(e.contains("other.exr") && e.contains("32x21"), "{e}");
    let e = merge(&[&top, &d.join("nope.exr")]);
    assert!(e.contains("nope.exr"), "{e}");
    let e = merge(&[&top, &top]);
    assert!(e.contains("overlap"), "{e}");
    // The two halves are fine.
    ok(&["merge", "-o", p(&out), p(&top), p(&bottom)]);
    assert!(out.exists());
    // The output may not be an input.
    let e = fails_2(d, &["merge", "-o", p(&top), p(&top), p(&bottom)]);
    assert!(e.contains("would overwrite an input"), "{e}");
}

// ---------------------------------------------------------------------------
// Frames

/// A square that moves from x = -1 at frame 1 to x = 1 at frame 3, with a shutter
/// half a frame long (keys in frames, shutter relative to the frame).
const SEQUENCE: &str = r#"
[render]
width = 32
height = 24
[shutter]
open = 0
close = 0.5
[camera]
position = [0, 0, 4]
[[objects]]
shape = { quad = { size = [1, 1] } }
[[objects.keys]]
time = 1
translate = [-1, 0, 0]
[[objects.keys]]
time = 3
translate = [1, 0, 0]
[[lights]]
type = "sun"
direction = [0, 0, 1]
"#;

/// Every line of `err` that is a progress line, as numbers; checks the format.
fn progress_values(err: &str) -> Vec<u32> {
    err.lines()
        .filter(|l| l.starts_with("PROGRESS:"))
        .map(|l| {
            let v = l.strip_prefix("PROGRESS: ").and_then(|v| v.strip_suffix('%')).unwrap_or_else(|| panic!("bad line {l:?}"));
            v.parse().unwrap_or_else(|_| panic!("bad line {l:?}"))
        })
        .collect()
}

#[test]
fn frames_render_scene_time_per_frame_into_a_pattern() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let sc = d.join("seq.toml");
    std::fs::write(&sc, SEQUENCE).unwrap();
    let pattern = d.join("out.####.exr");

    // Not quiet, stderr a pipe: progress lines over the whole job, and a line per frame.
    let o = ok(&["render", p(&sc), "--frames", "1-3", "-o", p(&pattern), "--set", "render.tile_size=8"]);
    let err = stderr(&o);
    let values = progress_values(&err);
    assert_eq!(values.first(), Some(&0), "{err}");
    assert_eq!(values.last(), Some(&100), "{err}");
    assert!(values.windows(2).all(|w| w[0] < w[1]), "each value once, increasing: {values:?}");
    // 3 frames of 12 tiles: a value for (nearly) every tile, not one per frame.
    assert!(values.len() >= 30, "{values:?}");
    for f in 1..=3 {
        assert!(err.contains(&format!("frame {f}: wrote {}", d.join(format!("out.000{f}.exr")).display())), "{err}");
    }

    let frames: Vec<Image> = (1..=3).map(|f| read_exr(&d.join(format!("out.000{f}.exr"))).unwrap()).collect();
    for (i, im) in frames.iter().enumerate() {
        assert_eq!(im.attribute("staa.frame"), Some(&staa::output::AttrValue::I32(i as i32 + 1)));
        // Frame f is the scene with the shutter at [f, f + 0.5] in scene time.
        let single = d.join(format!("single{i}.exr"));
        let f = i as f64 + 1.0;
        let open = format!("shutter.open={f}");
        let close = format!("shutter.close={}", f + 0.5);
        render(&sc, &single, "32x24", &["--set", &open, "--set", &close, "--set", "render.tile_size=8"]);
        assert_same_pixels(&read_exr(&single).unwrap(), im, &format!("frame {} vs shutter at the frame", i + 1));
    }
    // The square moves between frames, and blurs within one (coverage 0 < A < 1).
    assert_ne!(frames[0].channel("A"), frames[1].channel("A"));
    assert_ne!(frames[1].channel("A"), frames[2].channel("A"));
    assert!(frames[1].channel("A").unwrap().iter().any(|&a| a > 0.0 && a < 1.0));

    // A step, a list, and a single frame with a plain name.
    let step = d.join("step");
    std::fs::create_dir(&step).unwrap();
    ok(&["render", p(&sc), "--frames", "1-3x2", "-o", p(&step.join("s.##.exr")), "--quiet"]);
    assert_eq!(listing(&step), ["s.01.exr", "s.03.exr"].iter().map(|s| s.to_string()).collect());
    assert_same_pixels(&read_exr(&step.join("s.03.exr")).unwrap(), &frames[2], "3 of 1-3x2");
    ok(&["render", p(&sc), "--frames", "2", "-o", p(&step.join("two.exr")), "--quiet"]);
    assert_same_pixels(&read_exr(&step.join("two.exr")).unwrap(), &frames[1], "--frames 2 with a plain name");

    // --skip-existing: a present file is kept as it is (even a junk one), and said so.
    let skip = d.join("skip");
    std::fs::create_dir(&skip).unwrap();
    std::fs::write(skip.join("k.0002.exr"), b"junk").unwrap();
    let o = ok(&["render", p(&sc), "--frames", "1-3", "--skip-existing", "-o", p(&skip.join("k.####.exr"))]);
    let err = stderr(&o);
    assert!(err.contains("skipping frame 2") && err.contains("k.0002.exr exists"), "{err}");
    assert_eq!(std::fs::read(skip.join("k.0002.exr")).unwrap(), b"junk");
    assert_same_pixels(&read_exr(&skip.join("k.0003.exr")).unwrap(), &frames[2], "frame 3 after a skip");
    assert_eq!(progress_values(&err).last(), Some(&100));
    // Everything present: nothing to do, success.
    let o = ok(&["render", p(&sc), "--frames", "1-3", "--skip-existing", "-o", p(&skip.join("k.####.exr"))]);
    assert_eq!(stderr(&o).matches("skipping").count(), 3, "{}", stderr(&o));

    // Crops of frames merge into the frames (what a farm does).
    let tiles = d.join("tiles");
    std::fs::create_dir(&tiles).unwrap();
    for (i, crop) in ["0,0,32,9", "0,9,32,24"].iter().enumerate() {
        let out = tiles.join(format!("t{i}.####.exr"));
        ok(&["render", p(&sc), "--frames", "2,3", "--crop", crop, "-o", p(&out), "--quiet", "--set", "render.tile_size=8"]);
    }
    for f in [2usize, 3] {
        let merged = tiles.join(format!("m{f}.exr"));
        ok(&["merge", "-q", "-o", p(&merged), p(&tiles.join(format!("t0.000{f}.exr"))), p(&tiles.join(format!("t1.000{f}.exr")))]);
        assert_same_pixels(&read_exr(&merged).unwrap(), &frames[f - 1], &format!("merged frame {f}"));
    }
}

/// The default output name with --frames is SCENE_STEM.####.exr; the stats and
/// preview names take the frame too.
#[test]
fn frames_default_name_and_side_outputs() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let sc = d.join("seq.toml");
    std::fs::write(&sc, SEQUENCE).unwrap();
    let o = staa()
        .args(["render", p(&sc), "--frames", "4,5", "--quiet", "--stats", "st.#.json", "--preview", "pv.###.png"])
        .current_dir(d)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let want: BTreeSet<String> = ["seq.toml", "seq.0004.exr", "seq.0005.exr", "st.4.json", "st.5.json", "pv.004.png", "pv.005.png"]
        .iter()
        .map(|s| s.to_string())
        .collect();
    assert_eq!(listing(d), want);
    let json: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(d.join("st.5.json")).unwrap()).unwrap();
    assert_eq!(json["frame"], 5);
    assert_eq!(json["window"], serde_json::json!([0, 0, 32, 24]));
}

/// Bad values of the new flags: exit 2, a message naming the flag, no file.
#[test]
fn bad_farm_flags_exit_2_without_output() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let sc = scene("checker_fall.toml");
    let s = p(&sc);
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (vec!["--frames", "5-1", "-o", "o.####.exr"], "--frames"),
        (vec!["--frames", "abc", "-o", "o.####.exr"], "--frames"),
        (vec!["--frames", "1-3x0", "-o", "o.####.exr"], "--frames"),
        (vec!["--frames", "", "-o", "o.####.exr"], "--frames"),
        (vec!["--frames", "-2", "-o", "o.####.exr"], "--frames"),
        (vec!["--frames=-2", "-o", "o.####.exr"], "--frames"),
        (vec!["--frames", "1,,2", "-o", "o.####.exr"], "--frames"),
        (vec!["--frames", "1-3", "-o", "o.exr"], "#"),
        (vec!["--frames", "1-3", "-o", "a##/o.####.exr"], "runs of `#`"),
        (vec!["-o", "o.####.exr"], "--frames"),
        (vec!["--frames", "1-3", "-o", "o.####.exr", "--stats", "s.json"], "--stats"),
        (vec!["--frames", "1-3", "-o", "o.####.exr", "--preview", "p.png"], "--preview"),
        (vec!["--crop", "0,0,10", "-o", "o.exr"], "--crop"),
        (vec!["--crop", "10,0,5,5", "-o", "o.exr"], "--crop"),
        (vec!["--crop", "0,0,0,5", "-o", "o.exr"], "--crop"),
        (vec!["--crop", "a,b,c,d", "-o", "o.exr"], "--crop"),
        (vec!["--crop", "-1,0,5,5", "-o", "o.exr"], "--crop"),
        (vec!["--crop", "0,0,33,8", "--res", "32x32", "-o", "o.exr"], "outside the 32x32 frame"),
        (vec!["--crop", "0,30,8,33", "--res", "32x32", "-o", "o.exr"], "outside the 32x32 frame"),
        (vec!["--set", "render.frame=x", "-o", "o.exr"], "render.frame"),
    ];
    for (extra, needle) in cases {
        let mut args = vec!["render", s, "--quiet"];
        if !extra.contains(&"--res") {
            args.extend(["--res", "16x16"]);
        }
        args.extend(extra.iter());
        let err = fails_2(d, &args);
        assert!(err.contains(needle), "{extra:?}: {err}");
    }
    // A scene that is bad for every frame fails before any frame is rendered
    // (the scene is loaded once per job): exit 2, nothing written.
    let err = fails_2(d, &["render", s, "--frames", "1-2", "-o", "o.####.exr", "--set", "render.spp=0", "--method", "stochastic"]);
    assert!(err.contains("--set render.spp=0") && !err.contains("frames written"), "{err}");
    // A scene that fails at one frame's time only (the camera looks nowhere at scene
    // time 2, where frame 1's shutter closes): names the frame, exit 2, nothing written.
    std::fs::write(
        d.join("nowhere.toml"),
        "[camera]\n[[camera.keys]]\ntime = 0\nposition = [0, 0, 4]\nlook_at = [0, 0, 0]\n\
         [[camera.keys]]\ntime = 2\nlook_at = [0, 0, 4]\n[[camera.keys]]\ntime = 3\nlook_at = [0, 0, 0]\n",
    )
    .unwrap();
    let err = fails_2(d, &["render", "nowhere.toml", "--res", "8x8", "--frames", "1-2", "-o", "o.####.exr"]);
    assert!(err.contains("frame 1 failed") && err.contains("looks nowhere"), "{err}");
    std::fs::remove_file(d.join("nowhere.toml")).unwrap();
    // merge without inputs or -o is a usage error.
    let o = staa().args(["merge", "-o", "x.exr"]).current_dir(d).output().unwrap();
    assert_eq!(o.status.code(), Some(2));
    let o = staa().args(["merge", "a.exr"]).current_dir(d).output().unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(listing(d).is_empty());
}

// ---------------------------------------------------------------------------
// Interruption

/// Starts a render that takes many seconds, waits until it is rendering (its first
/// progress line) plus `delay`, sends `signal` with `kill`, and returns the exit
/// status, the whole stderr and how long it took to stop.
fn interrupt(dir: &Path, signal: &str, extra: &[&str], delay: Duration) -> (Option<i32>, String, Duration) {
    let out = dir.join("big.####.exr");
    let mut child = staa()
        .args(["render", p(&scene("checker_fall.toml")), "--res", "768x768", "--method", "stochastic", "--spp", "512"])
        .args(["--threads", "1", "--set", "render.tile_size=16", "-o", p(&out), "--frames", "1"])
        .args(extra)
        .stderr(Stdio::piped())
        .stdout(Stdio::null())
        .spawn()
        .expect("start staa");
    let mut err = BufReader::new(child.stderr.take().unwrap());
    let mut text = String::new();
    loop {
        let mut line = String::new();
        let n = err.read_line(&mut line).unwrap();
        assert!(n > 0, "staa ended before rendering: {text}");
        text.push_str(&line);
        if line.starts_with("PROGRESS:") {
            break;
        }
    }
    std::thread::sleep(delay);
    let sent = Instant::now();
    let k = Command::new("kill").args([signal, &child.id().to_string()]).status().unwrap();
    assert!(k.success());
    let mut rest = String::new();
    std::io::Read::read_to_string(&mut err, &mut rest).unwrap();
    let status = child.wait().unwrap();
    text.push_str(&rest);
    (status.code(), text, sent.elapsed())
}

#[test]
fn sigint_and_sigterm_stop_cleanly_without_output() {
    for signal in ["-INT", "-TERM"] {
        let dir = tempfile::tempdir().unwrap();
        let (code, err, took) = interrupt(dir.path(), signal, &[], Duration::from_millis(500));
        assert_eq!(code, Some(1), "{signal}: {err}");
        assert!(err.contains("staa: error: aborted: interrupted after"), "{signal}: {err}");
        assert!(err.contains("of 2304 tiles of frame 1; no output written"), "{signal}: {err}");
        assert!(err.contains("(0 of 1 frames written before it)"), "{signal}: {err}");
        assert!(!err.contains("100%"), "{err}");
        assert!(listing(dir.path()).is_empty(), "{signal}: left {:?}", listing(dir.path()));
        // One 16×16 tile in flight on one thread: it stops within a fraction of a second.
        assert!(took < Duration::from_secs(10), "{signal}: took {took:?}");
    }
}

// ---------------------------------------------------------------------------
// Farm managers

/// The scene and parameters both farm tests use: 2 frames × 2 bands, small.
fn farm_scene(d: &Path) -> PathBuf {
    let sc = d.join("shot.toml");
    std::fs::write(&sc, SEQUENCE.replace("width = 32\nheight = 24", "width = 36\nheight = 26")).unwrap();
    sc
}

/// Full renders of frames 1 and 2 of `sc` (36×26), for comparison.
fn full_frames(sc: &Path, d: &Path) -> Vec<Image> {
    let out = d.join("reference.####.exr");
    ok(&["render", p(sc), "--frames", "1-2", "--res", "36x26", "-o", p(&out), "--quiet"]);
    (1..=2).map(|f| read_exr(&d.join(format!("reference.000{f}.exr"))).unwrap()).collect()
}

/// The OpenJD job template: `openjd check`, then `openjd run` of 2 frames × 2
/// bands and a merge per frame on this machine; the merged frames are the full
/// renders, bit for bit.
#[test]
fn openjd_template_checks_runs_and_merges_exactly() {
    let openjd = tool("openjd", "pip install openjd-cli (the version pinned in .ci/install-deps.sh)");
    let template = root().join("docs/farm/staa-job.yaml");
    let o = Command::new(&openjd).arg("check").arg(&template).output().unwrap();
    assert!(o.status.success(), "openjd check: {}{}", String::from_utf8_lossy(&o.stdout), stderr(&o));

    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let sc = farm_scene(d);
    let out = d.join("renders");
    let o = Command::new(&openjd)
        .arg("run")
        .arg(&template)
        .args(["-p", &format!("Scene={}", p(&sc))])
        .args(["-p", &format!("OutputDir={}", p(&out))])
        .args(["-p", "Frames=1-2", "-p", "Tiles=2", "-p", "Width=36", "-p", "Height=26", "-p", "Name=shot"])
        .args(["-p", &format!("Staa={}", env!("CARGO_BIN_EXE_staa"))])
        .output()
        .unwrap();
    let log = format!("{}{}", String::from_utf8_lossy(&o.stdout), stderr(&o));
    assert!(o.status.success(), "openjd run: {log}");
    assert!(log.contains("PROGRESS: 100%"), "staa's progress lines reach the farm log: {log}");
    let want: BTreeSet<String> = [
        "shot.0001.exr",
        "shot.0002.exr",
        "tiles/shot.0001.tile1-of-2.exr",
        "tiles/shot.0001.tile2-of-2.exr",
        "tiles/shot.0002.tile1-of-2.exr",
        "tiles/shot.0002.tile2-of-2.exr",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    assert_eq!(listing(&out), want, "{log}");
    let tile = read_exr(&out.join("tiles/shot.0002.tile2-of-2.exr")).unwrap();
    assert_eq!((tile.origin, tile.width, tile.height), ((0, 13), 36, 13));

    let full = full_frames(&sc, d);
    for f in 1..=2 {
        let merged = read_exr(&out.join(format!("shot.000{f}.exr"))).unwrap();
        assert_same_pixels(&full[f - 1], &merged, &format!("OpenJD frame {f}"));
    }
}

/// The Slurm script's task arithmetic, run as Slurm would run it (the array tasks
/// with SLURM_ARRAY_TASK_ID), and its `submit` against a stand-in `sbatch`.
#[test]
fn slurm_script_splits_frames_and_bands_and_merges_exactly() {
    let script = root().join("docs/farm/staa-slurm.sh");
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let sc = farm_scene(d);
    let out = d.join("renders");
    let env = |c: &mut Command| {
        c.env("STAA_SCENE", &sc)
            .env("STAA_OUT", &out)
            .env("STAA_FIRST", "1")
            .env("STAA_LAST", "2")
            .env("STAA_TILES", "2")
            .env("STAA_WIDTH", "36")
            .env("STAA_HEIGHT", "26")
            .env("STAA_BIN", env!("CARGO_BIN_EXE_staa"))
            .env("SLURM_CPUS_PER_TASK", "2");
    };
    for (mode, tasks) in [("render", 4), ("merge", 2)] {
        for i in 0..tasks {
            let mut c = Command::new("bash");
            c.arg(&script).arg(mode).env("SLURM_ARRAY_TASK_ID", i.to_string());
            env(&mut c);
            let o = c.output().unwrap();
            assert!(o.status.success(), "{mode} task {i}: {}", stderr(&o));
        }
    }
    let full = full_frames(&sc, d);
    for f in 1..=2 {
        let merged = read_exr(&out.join(format!("frame.000{f}.exr"))).unwrap();
        assert_same_pixels(&full[f - 1], &merged, &format!("Slurm frame {f}"));
    }

    // submit: two arrays, the merge one after the render one.
    let bin = d.join("bin");
    std::fs::create_dir(&bin).unwrap();
    let log = d.join("sbatch.log");
    let fake = format!("#!/usr/bin/env bash\necho \"$*\" >> {}\necho 4242\n", p(&log));
    std::fs::write(bin.join("sbatch"), fake).unwrap();
    Command::new("chmod").arg("+x").arg(bin.join("sbatch")).status().unwrap();
    let mut c = Command::new("bash");
    c.arg(&script).arg("submit");
    env(&mut c);
    let path = format!("{}:{}", p(&bin), std::env::var("PATH").unwrap_or_default());
    let o = c.env("PATH", path).output().unwrap();
    assert!(o.status.success(), "submit: {}", stderr(&o));
    let calls = std::fs::read_to_string(&log).unwrap();
    let lines: Vec<&str> = calls.lines().collect();
    assert_eq!(lines.len(), 2, "{calls}");
    assert!(lines[0].contains("--array=0-3") && lines[0].ends_with(" render"), "{calls}");
    assert!(lines[1].contains("--dependency=afterok:4242") && lines[1].contains("--array=0-1") && lines[1].ends_with(" merge"), "{calls}");
}
