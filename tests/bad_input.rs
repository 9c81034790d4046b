//! The bad-input corpus, end to end through the `staa` binary.
//!
//! Every malformed input (`tests/fixtures/bad/`, or a bad command line) must exit
//! with code 2, print one clear `staa: error:` message that names the scene file and
//! the line marked `# ERROR` in the fixture (and, for an OBJ problem, the OBJ file and
//! its marked line), never panic, and leave nothing in the output folder: no EXR,
//! preview, stats or temporary file.
//!
//! Degenerate but valid input (`tests/fixtures/valid/`) must render, and render
//! correctly: values derived from the scene, not from a previous run.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn bad(name: &str) -> PathBuf {
    root().join("tests/fixtures/bad").join(name)
}

fn valid(name: &str) -> PathBuf {
    root().join("tests/fixtures/valid").join(name)
}

/// The 1-based line of the one `# ERROR` marker in `path` (read as lossy UTF-8, so
/// that a fixture that is not UTF-8 can carry one too).
fn marked_line(path: &Path) -> usize {
    let text = String::from_utf8_lossy(&std::fs::read(path).unwrap()).into_owned();
    let lines: Vec<usize> =
        text.lines().enumerate().filter(|(_, l)| l.contains("# ERROR")).map(|(i, _)| i + 1).collect();
    assert_eq!(lines.len(), 1, "{} needs exactly one `# ERROR` marker", path.display());
    lines[0]
}

/// Where the message must point.
enum At {
    /// The scene file and the line of its `# ERROR` marker.
    Marked,
    /// The scene file and the marked line, and `OBJ <obj>:<marked line of the OBJ>`.
    MarkedObj(&'static str),
    /// The scene file and this line (a fixture that cannot carry a marker).
    Line(usize),
    /// The scene file, without a line (a `--set` override, an I/O error).
    File,
    /// No file: the command line itself is wrong.
    CommandLine,
}

struct Case {
    scene: PathBuf,
    args: Vec<String>,
    at: At,
    /// Words the message must contain.
    words: Vec<&'static str>,
}

fn case(name: &str, at: At, words: &[&'static str]) -> Case {
    Case { scene: bad(name), args: Vec::new(), at, words: words.to_vec() }
}

fn cli(scene: PathBuf, args: &[&str], at: At, words: &[&'static str]) -> Case {
    Case { scene, args: args.iter().map(|s| s.to_string()).collect(), at, words: words.to_vec() }
}

/// Runs `staa render SCENE -o DIR/out.exr --preview DIR/out.png --stats DIR/s.json ARGS`.
fn render(scene: &Path, dir: &Path, args: &[String]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_staa"))
        .arg("render")
        .arg(scene)
        .arg("-o")
        .arg(dir.join("out.exr"))
        .arg("--preview")
        .arg(dir.join("out.png"))
        .arg("--stats")
        .arg(dir.join("s.json"))
        .arg("--quiet")
        .args(args)
        .output()
        .expect("run staa")
}

/// Checks one case; returns what is wrong with it, if anything.
fn check(c: &Case) -> Option<String> {
    let dir = tempfile::tempdir().unwrap();
    let o = render(&c.scene, dir.path(), &c.args);
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    let what = format!("{} {:?}", c.scene.display(), c.args);
    let mut problems = Vec::new();
    if o.status.code() != Some(2) {
        problems.push(format!("exit code {:?}, expected 2", o.status.code()));
    }
    if err.contains("panicked") || err.contains("RUST_BACKTRACE") {
        problems.push("panicked".to_string());
    }
    // Our own errors start with `staa: error: `; clap's (a value that is not a
    // number, an unknown flag) with `error: ` and a usage line.
    let clap = matches!(c.at, At::CommandLine) && err.starts_with("error: ");
    if !err.starts_with("staa: error: ") && !clap {
        problems.push("stderr does not start with `staa: error: `".to_string());
    }
    let scene = c.scene.display().to_string();
    match &c.at {
        At::Marked | At::MarkedObj(_) => {
            let want = format!("staa: error: {scene}:{}: ", marked_line(&c.scene));
            if !err.starts_with(&want) {
                problems.push(format!("does not start with `{want}`"));
            }
        }
        At::Line(line) => {
            let want = format!("staa: error: {scene}:{line}: ");
            if !err.starts_with(&want) {
                problems.push(format!("does not start with `{want}`"));
            }
        }
        At::File => {
            let want = format!("staa: error: {scene}: ");
            if !err.starts_with(&want) {
                problems.push(format!("does not start with `{want}`"));
            }
        }
        At::CommandLine => {}
    }
    if let At::MarkedObj(obj) = &c.at {
        let obj = bad(obj);
        let want = format!("OBJ {}:{}: ", obj.display(), marked_line(&obj));
        if !err.contains(&want) {
            problems.push(format!("lacks `{want}`"));
        }
    }
    for w in &c.words {
        if !err.contains(w) {
            problems.push(format!("lacks `{w}`"));
        }
    }
    if !clap && err.trim_end().lines().count() > 2 {
        problems.push("more than one message".to_string());
    }
    let left: Vec<_> = std::fs::read_dir(dir.path()).unwrap().map(|e| e.unwrap().file_name()).collect();
    if !left.is_empty() {
        problems.push(format!("files left in the output folder: {left:?}"));
    }
    (!problems.is_empty()).then(|| format!("{what}: {}\n    stderr: {err}", problems.join("; ")))
}

fn run_all(cases: &[Case]) {
    let failures: Vec<String> = cases.iter().filter_map(check).collect();
    assert!(failures.is_empty(), "{} of {} cases failed:\n{}", failures.len(), cases.len(), failures.join("\n"));
}

// ---------------------------------------------------------------------------
// Malformed input: exit 2, a clear message, nothing written.

fn toml_cases() -> Vec<Case> {
    vec![
        case("syntax.toml", At::Marked, &["TOML syntax error", "width = 512 512"]),
        // Found by fuzzing: toml_edit's document builder panicked on these ("setting a
        // key should set a prefix"; the first in 0.23, the second in 0.25 too).
        case("parser_panic.toml", At::Line(1), &["TOML syntax error"]),
        case("parser_panic_2.toml", At::Line(1), &["TOML syntax error"]),
        case("unterminated_string.toml", At::Marked, &["TOML syntax error"]),
        case("duplicate_key.toml", At::Marked, &["TOML syntax error", "duplicate key"]),
        case("duplicate_table.toml", At::Marked, &["TOML syntax error"]),
        case("not_utf8.toml", At::Marked, &["not valid UTF-8"]),
        case("unknown_key.toml", At::Marked, &["unknown field `motion_segmnts`", "expected one of"]),
        case("unknown_nested_key.toml", At::Marked, &["unknown field `sides`"]),
        case("unknown_table.toml", At::Marked, &["unknown field `rendr`"]),
        case("unknown_light_key.toml", At::Marked, &["unknown field `intensty`"]),
        case("wrong_type.toml", At::Marked, &["invalid type", "\"tall\""]),
        case("float_for_count.toml", At::Marked, &["invalid type", "4.5"]),
        case("short_vector.toml", At::Marked, &["invalid length 2"]),
        case("shape_wrong_type.toml", At::Marked, &["invalid type: string \"quad\", expected a shape table"]),
        case(
            "shape_two_kinds.toml",
            At::Marked,
            &["`shape` takes a table with one key, found both `quad` and `sphere`"],
        ),
        case("shape_empty_table.toml", At::Marked, &["`shape` takes a table with one key", "found an empty table"]),
        case("albedo_two_kinds.toml", At::Marked, &["found both `checker` and `texture`"]),
        case("bad_enum.toml", At::Marked, &["unknown variant `octree`", "embree"]),
        case("bad_light_type.toml", At::Marked, &["unknown variant `area`", "spot"]),
        case("bad_method.toml", At::Marked, &["unknown variant `raytrace`", "analytic"]),
        case("bad_filter_type.toml", At::Marked, &["unknown variant `lanczos`", "mitchell"]),
        case("bad_aov.toml", At::Marked, &["unknown variant `normals`"]),
    ]
}

fn value_cases() -> Vec<Case> {
    vec![
        case("nan.toml", At::Marked, &["finite", "nan"]),
        case("inf_translate.toml", At::Marked, &["finite", "inf"]),
        case("huge_coordinates.toml", At::Marked, &["object `far`", "not finite"]),
        case("huge_scale.toml", At::Marked, &["object `giant`", "not finite"]),
        case("huge_extent.toml", At::Marked, &["object `giant_quad`", "2.5e18", "beyond ±1e18"]),
        case("far_key.toml", At::Marked, &["object `runaway`", "3e18", "beyond ±1e18"]),
        case("zero_resolution.toml", At::Marked, &["render.width", "at least 1"]),
        case("negative_resolution.toml", At::Marked, &["invalid value", "-5"]),
        case("zero_spp.toml", At::Marked, &["render.spp", "at least 1"]),
        case("close_before_open.toml", At::Marked, &["closes (0.5) before it opens (1)"]),
        case("unsorted_keys.toml", At::Marked, &["objects.0.keys.1.time", "0.25 follows 0.5"]),
        case("too_many_keys.toml", At::Marked, &["object `spinner`", "140", "129"]),
        case("segments_129.toml", At::Marked, &["129 motion segments", "at most 128", "129 time steps"]),
        case("light_too_many_keys.toml", At::Marked, &["light `swinging`", "144", "129"]),
        case("fov_180.toml", At::Marked, &["camera.fov", "(0, 180)"]),
        case("fov_rounds_to_180.toml", At::Marked, &["camera.fov", "(0, 180)"]),
        case("camera_looks_nowhere.toml", At::Marked, &["camera.look_at", "looks nowhere"]),
        case("duplicate_name.toml", At::Marked, &["object name `a` is already used"]),
        case("unknown_material.toml", At::Marked, &["unknown material `blue`", "red"]),
        case("spot_without_angle.toml", At::Marked, &["half_angle"]),
        case("curve_not_ending_at_1.toml", At::Marked, &["t = 0", "t = 1"]),
        case("shape_and_deform.toml", At::Marked, &["either `shape` or `deform`"]),
        case("object_without_shape.toml", At::Marked, &["needs a `shape`"]),
        case("topology_triangles.toml", At::Marked, &["deformation key 1", "topo_b.obj", "triangle 0"]),
        case("topology_vertices.toml", At::Marked, &["deformation key 2", "topo_c.obj", "5 vertices instead of 4"]),
        case("topology_attributes.toml", At::Marked, &["deformation key 1", "no normals, key 0 has"]),
        // Material values beyond f32 (issue 14, item 4): refused like the lights.
        case("albedo_beyond_f32.toml", At::Marked, &["materials.white_hot.albedo", "[1e308, 1e308, 1e308]", "beyond the largest f32"]),
        case("exponent_beyond_f32.toml", At::Marked, &["materials.mirror.specular.exponent", "exponent 3.5e38 is inf in f32"]),
        case("specular_colour_beyond_f32.toml", At::Marked, &["specular.color", "[0, 1e39, 0]", "beyond the largest f32"]),
        case("background_beyond_f32.toml", At::Marked, &["background", "[0, 0, 1e300]", "beyond the largest f32"]),
        case("checker_beyond_f32.toml", At::Marked, &["albedo.checker.odd", "[4e38, 4e38, 4e38]", "beyond the largest f32"]),
        case("checker_cell_underflow.toml", At::Marked, &["albedo.checker.cell", "cell size 1e-50 is 0 in f32"]),
        case("checker_offset_beyond_f32.toml", At::Marked, &["albedo.checker.offset", "[0, -1e39]", "beyond the largest f32"]),
    ]
}

fn file_cases() -> Vec<Case> {
    vec![
        cli(root().join("scenes/no_such_scene.toml"), &[], At::File, &["No such file"]),
        // A folder is not a scene (root can read anything, so this is the unreadable case).
        cli(bad(""), &[], At::File, &["Is a directory"]),
        // A device that never ends: read up to the limit, then refused.
        cli(PathBuf::from("/dev/zero"), &[], At::File, &["larger than 32 MiB", "OBJ or glTF"]),
        case("missing_obj.toml", At::Marked, &["cannot read OBJ", "does_not_exist.obj", "No such file"]),
        case("obj_directory.toml", At::Marked, &["cannot read OBJ", "directory"]),
        case("obj_device.toml", At::Marked, &["cannot read OBJ /dev/zero", "not a regular file"]),
        case("broken_indices.toml", At::MarkedObj("broken_indices.obj"), &["index 7 is out of range"]),
        case("obj_index_zero.toml", At::MarkedObj("obj_index_zero.obj"), &["index 0 is invalid"]),
        case("obj_short_face.toml", At::MarkedObj("obj_short_face.obj"), &["at least 3 vertices"]),
        case("obj_bad_number.toml", At::MarkedObj("obj_bad_number.obj"), &["`O` is not a number"]),
        case("nan_obj.toml", At::MarkedObj("nan_obj.obj"), &["`nan` is not a finite number"]),
        case("obj_no_faces.toml", At::Marked, &["obj_no_faces.obj", "no faces"]),
        case("huge_obj.toml", At::Marked, &["object `huge`", "not finite"]),
        case("missing_texture.toml", At::Marked, &["texture", "no_such_texture.png", "cannot open"]),
        case("corrupt_texture.toml", At::Marked, &["corrupt.png", "not a readable PNG"]),
        case("truncated_texture.toml", At::Marked, &["truncated_huge.png", "16384 × 16384", "the file has 69"]),
        case("texture_without_uvs.toml", At::Marked, &["object `crate` has no texture coordinates"]),
    ]
}

fn limit_cases() -> Vec<Case> {
    vec![
        case("huge_resolution.toml", At::Marked, &["900000000 pixels", "26.8 GiB", "32 bytes per pixel", "at most 268435456"]),
        case("side_too_large.toml", At::Marked, &["4294967295 pixels", "at most 32768", "128.0 GiB"]),
        case("huge_spp.toml", At::Marked, &["render.spp", "at most 65536"]),
        case("huge_adaptive.toml", At::Marked, &["render.visibility_adaptive", "at most 65536"]),
        case("huge_shading_samples.toml", At::Marked, &["render.shading_samples", "at most 65536"]),
        case("huge_tile_size.toml", At::Marked, &["render.tile_size", "at most 32768"]),
        // The frame's memory with the scene's own AOVs (issue 14, item 9): 35
        // channels of 8192² pixels, refused at `[output] aovs` before rendering.
        case(
            "frame_budget.toml",
            At::Marked,
            &["output.aovs", "8192 × 8192 pixels, 35 float channels", "152 bytes per pixel", "at most 8 GiB"],
        ),
        case("tile_memory.toml", At::Marked, &["65536 samples per pixel", "512 × 512", "640.0 GiB", "tile_size"]),
        case("huge_sphere.toml", At::Marked, &["10000200001 vertices", "GiB", "at most 4194304"]),
        case("geometry_budget.toml", At::Marked, &["object `ball`", "129 motion keys", "GiB", "at most 4 GiB"]),
    ]
}

fn command_line_cases() -> Vec<Case> {
    let scene = valid("plane.toml");
    let c = |args: &[&str], at: At, words: &[&'static str]| cli(scene.clone(), args, at, words);
    vec![
        c(&["--res", "0x10"], At::CommandLine, &["--res"]),
        c(&["--res=-4x4"], At::CommandLine, &["--res"]),
        c(&["--res", "12"], At::CommandLine, &["--res"]),
        c(&["--spp", "0"], At::CommandLine, &["--spp must be at least 1"]),
        c(&["--spp=-1"], At::CommandLine, &["--spp"]),
        // Typed flags name themselves (and the scene key they set).
        c(&["--res", "100000x100000"], At::File, &["--res 100000x100000: render.width", "at most 32768", "GiB"]),
        c(&["--res", "30000x30000"], At::File, &["--res 30000x30000: render.height", "GiB"]),
        // The frame with the command line's AOVs and side outputs (issue 14, item 9):
        // 16384² pixels fit with the default channels (8 GiB), not with `id` and
        // a preview (`render` here always asks for a preview).
        c(
            &["--res", "16384x16384", "--aov", "id"],
            At::CommandLine,
            &["16384 × 16384 pixels, 6 float channels and a preview", "10.0 GiB", "40 bytes per pixel", "at most 8 GiB"],
        ),
        c(
            &["--res", "16384x16384", "--heatmap", "/nonexistent/h.png"],
            At::CommandLine,
            &["7 float channels, a heat map and a preview", "60 bytes per pixel"],
        ),
        c(&["--spp", "4294967295"], At::File, &["--spp 4294967295: render.spp", "at most 65536"]),
        // A `--set` of the same key wins over the flag, and is the one named.
        c(&["--res", "64x64", "--set", "render.width=40000"], At::File, &["--set render.width=40000", "at most 32768"]),
        c(&["--set", "render.tile_size=0"], At::File, &["--set render.tile_size=0", "at least 1"]),
        c(&["--set", "render.visibility_adaptive=65536", "--res", "512x512"], At::File, &["GiB", "tile_size"]),
        c(&["--set", "render.shading_adaptive=-1"], At::File, &["--set render.shading_adaptive=-1"]),
        c(&["--set", "objects.9.name=x"], At::File, &["--set objects.9.name=x", "out of range"]),
        c(&["--set", "camera.fov=nan"], At::File, &["--set camera.fov=nan", "finite"]),
        c(&["--method", "raytrace"], At::CommandLine, &["--method"]),
        c(&["--threads", "0"], At::CommandLine, &["--threads must be at least 1"]),
        c(&["--threads", "100000"], At::CommandLine, &["--threads 100000: at most 1024"]),
        c(&["--threads", "18446744073709551615"], At::CommandLine, &["at most 1024"]),
    ]
}

#[test]
fn malformed_toml_is_refused_at_its_line() {
    run_all(&toml_cases());
}

#[test]
fn bad_values_are_refused_at_their_line() {
    run_all(&value_cases());
}

#[test]
fn missing_unreadable_and_broken_files_are_refused() {
    run_all(&file_cases());
}

#[test]
fn absurd_sizes_are_refused_with_the_memory_they_would_take() {
    run_all(&limit_cases());
}

#[test]
fn bad_command_lines_are_refused() {
    run_all(&command_line_cases());
}

/// A scene or OBJ without read permission (meaningful only when not run as root,
/// who reads anything: then the folder and device cases above stand in for it).
#[test]
fn files_without_read_permission_are_refused() {
    use std::os::unix::fs::PermissionsExt;
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("locked.toml");
    let obj = dir.path().join("locked.obj");
    std::fs::write(&scene, "[render]\nspp = 1\n").unwrap();
    std::fs::write(&obj, "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n").unwrap();
    let open = dir.path().join("open.toml");
    std::fs::write(&open, "[[objects]]\nshape = { mesh = \"locked.obj\" }   # ERROR\n").unwrap();
    for f in [&scene, &obj] {
        std::fs::set_permissions(f, std::fs::Permissions::from_mode(0o000)).unwrap();
    }
    if std::fs::read(&scene).is_ok() {
        eprintln!("running as root: permissions do not stop reading, nothing to test");
        return;
    }
    run_all(&[
        cli(scene, &[], At::File, &["Permission denied"]),
        cli(open, &[], At::Marked, &["cannot read OBJ", "locked.obj", "Permission denied"]),
    ]);
}

#[test]
fn the_corpus_is_large_and_covers_every_fixture() {
    let all: Vec<Case> = [toml_cases(), value_cases(), file_cases(), limit_cases(), command_line_cases()]
        .into_iter()
        .flatten()
        .collect();
    assert!(all.len() >= 30, "only {} cases", all.len());
    // Every bad scene fixture is in the corpus (valid.toml is the base for --set cases
    // in tests/scene_errors.rs).
    for e in std::fs::read_dir(bad("")).unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_some_and(|x| x == "toml") && !p.ends_with("valid.toml") {
            assert!(all.iter().any(|c| c.scene == p), "{} is not in the corpus", p.display());
        }
    }
}

/// The renderer's per-tile memory estimate quotes at least the real sample size.
#[test]
fn sample_size_estimate_is_a_lower_bound() {
    assert!(std::mem::size_of::<staa::render::film::Sample>() as u64 >= staa::scene::settings::SAMPLE_BYTES);
}

// ---------------------------------------------------------------------------
// Degenerate but valid input: renders, correctly.

/// Renders `scene` with `args` and returns the EXR's channels by name.
fn render_ok(scene: &Path, args: &[&str]) -> staa::output::Image {
    let dir = tempfile::tempdir().unwrap();
    let mut args: Vec<String> = args.iter().map(|s| s.to_string()).collect();
    if !cfg!(feature = "embree") && !args.iter().any(|a| a == "--accel") {
        args.extend(["--accel".to_string(), "brute".to_string()]);
    }
    let o = render(scene, dir.path(), &args);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{} {args:?}: {err}", scene.display());
    assert!(!err.contains("panicked"), "{err}");
    staa::output::read_exr(&dir.path().join("out.exr")).unwrap()
}

fn channel<'a>(img: &'a staa::output::Image, name: &str) -> &'a [f32] {
    &img.channels.iter().find(|c| c.name == name).unwrap_or_else(|| panic!("no channel {name}")).data
}

const METHODS: [&str; 3] = ["analytic", "stochastic", "instantaneous"];

#[test]
fn empty_scene_renders_the_background_exactly() {
    for method in METHODS {
        for extra in [&[][..], &["--res", "1x1", "--spp", "1"]] {
            let args: Vec<&str> = ["--method", method].iter().copied().chain(extra.iter().copied()).collect();
            let img = render_ok(&valid("empty.toml"), &args);
            let n = img.width * img.height;
            assert_eq!(n, if extra.is_empty() { 48 } else { 1 });
            for (name, want) in [("R", 0.25), ("G", 0.5), ("B", 0.75), ("A", 0.0), ("Z", f32::INFINITY)] {
                let c = channel(&img, name);
                assert_eq!(c.len(), n);
                assert!(c.iter().all(|&v| v == want), "{method} {extra:?} {name}: {c:?}");
            }
        }
    }
}

/// Checks that `img` is the lit plane of `plane.toml`: radiance 0.5 (albedo 0.5
/// under a sun of irradiance π), fully covered, at distance >= 4 (the plane z = 0
/// seen from z = 4). A degenerate triangle in front would lower Z below 3.
fn assert_plane(img: &staa::output::Image, what: &str) {
    for name in ["R", "G", "B"] {
        let c = channel(img, name);
        assert!(c.iter().all(|&v| (v - 0.5).abs() < 1e-6), "{what} {name}: {c:?}");
    }
    assert!(channel(img, "A").iter().all(|&a| a == 1.0), "{what} A");
    assert!(channel(img, "Z").iter().all(|&z| (4.0 - 1e-5..5.0).contains(&z)), "{what} Z: {:?}", channel(img, "Z"));
}

fn assert_same(a: &staa::output::Image, b: &staa::output::Image, what: &str) {
    assert_eq!((a.width, a.height), (b.width, b.height), "{what}");
    for (ca, cb) in a.channels.iter().zip(&b.channels) {
        assert_eq!(ca.name, cb.name);
        assert!(ca.data.iter().zip(&cb.data).all(|(x, y)| x.to_bits() == y.to_bits()), "{what}: channel {}", ca.name);
    }
}

#[test]
fn degenerate_triangles_render_as_nothing() {
    // Zero-area quads, boxes and spheres, collinear and repeated OBJ corners, moving
    // and spinning ones, and triangles both the camera and the sun see edge-on:
    // the plane behind them is exactly what it is alone, unshadowed.
    for method in METHODS {
        let accels: &[&str] = if cfg!(feature = "embree") { &["embree", "brute"] } else { &["brute"] };
        for &accel in accels {
            let args = ["--method", method, "--accel", accel];
            let alone = render_ok(&valid("plane.toml"), &args);
            assert_plane(&alone, &format!("plane {method} {accel}"));
            let with = render_ok(&valid("degenerate.toml"), &args);
            assert_plane(&with, &format!("degenerate {method} {accel}"));
            assert_same(&alone, &with, &format!("{method} {accel}"));
        }
    }
}

#[test]
fn one_pixel_and_one_sample_render() {
    for method in METHODS {
        let img = render_ok(&valid("degenerate.toml"), &["--method", method, "--res", "1x1", "--spp", "1"]);
        assert_eq!((img.width, img.height), (1, 1));
        assert_plane(&img, &format!("1x1 {method}"));
        let img = render_ok(&valid("plane.toml"), &["--method", method, "--res", "1x7", "--spp", "1"]);
        assert_eq!((img.width, img.height), (1, 7));
        assert_plane(&img, &format!("1x7 {method}"));
    }
}

#[test]
fn large_limits_render_where_memory_allows() {
    // One tile for the whole image: the same image as the default tiles.
    for method in METHODS {
        let default = render_ok(&valid("degenerate.toml"), &["--method", method]);
        let one_tile = render_ok(&valid("degenerate.toml"), &["--method", method, "--set", "render.tile_size=32768"]);
        assert_same(&default, &one_tile, &format!("tile_size 32768 {method}"));
    }
    // The largest counts are accepted on small images.
    let img = render_ok(&valid("plane.toml"), &["--method", "stochastic", "--spp", "65536", "--res", "2x2"]);
    assert_plane(&img, "spp 65536");
    let img = render_ok(
        &valid("plane.toml"),
        &["--set", "render.visibility_adaptive=65536", "--set", "render.shading_adaptive=65536", "--res", "4x4"],
    );
    assert_plane(&img, "adaptive 65536");
    let img = render_ok(&valid("plane.toml"), &["--threads", "1024", "--res", "4x4"]);
    assert_plane(&img, "1024 threads");
}

#[test]
fn textured_quad_has_the_texel_value() {
    // sRGB 188 decoded to linear, computed here independently of staa.
    let c = 188.0f64 / 255.0;
    let want = ((c + 0.055) / 1.055).powf(2.4) as f32;
    for method in METHODS {
        let img = render_ok(&valid("textured.toml"), &["--method", method]);
        for name in ["R", "G", "B"] {
            let v = channel(&img, name);
            assert!(v.iter().all(|&x| (x - want).abs() < 1e-6), "{method} {name}: {v:?} vs {want}");
        }
    }
}

// ---------------------------------------------------------------------------
// Output paths (issue 14, items 1, 2, 13, 14): checked before rendering, never
// replacing an input, a device, a FIFO or a link; a frame's outputs all or nothing.

/// A scratch folder with copies of a scene that reads an OBJ and a texture.
struct Scratch {
    dir: tempfile::TempDir,
}

impl Scratch {
    fn new() -> Scratch {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        std::fs::copy(valid("grey.png"), d.join("grey.png")).unwrap();
        std::fs::write(d.join("tri.obj"), "v -9 -9 -1\nv 9 -9 -1\nv 0 9 -1\nvt 0 0\nvt 1 0\nvt 0 1\nf 1/1 2/2 3/3\n").unwrap();
        std::fs::write(
            d.join("scene.toml"),
            "[render]\nwidth = 6\nheight = 4\n\n[camera]\nposition = [0, 0, 4]\nlook_at = [0, 0, 0]\n\n\
             [[objects]]\nshape = { mesh = \"tri.obj\" }\nmaterial = { albedo = { texture = \"grey.png\" } }\n\n\
             [[lights]]\ntype = \"sun\"\ndirection = [0, 0, 1]\nirradiance = 3.141592653589793\n",
        )
        .unwrap();
        Scratch { dir }
    }

    fn path(&self, name: &str) -> PathBuf {
        self.dir.path().join(name)
    }

    /// Runs `staa ARGS` in the folder (without `--quiet`, so that a progress line
    /// would show that rendering started).
    fn staa(&self, args: &[&str]) -> Output {
        Command::new(env!("CARGO_BIN_EXE_staa")).current_dir(self.dir.path()).args(args).output().expect("run staa")
    }

    /// Every entry of the folder with its bytes (symlinks as their target text).
    fn snapshot(&self) -> Vec<(String, Vec<u8>)> {
        let mut v: Vec<(String, Vec<u8>)> = std::fs::read_dir(self.dir.path())
            .unwrap()
            .map(|e| {
                let e = e.unwrap();
                let p = e.path();
                let ft = std::fs::symlink_metadata(&p).unwrap().file_type();
                let bytes = if ft.is_symlink() {
                    std::fs::read_link(&p).unwrap().to_string_lossy().as_bytes().to_vec()
                } else if ft.is_file() {
                    std::fs::read(&p).unwrap()
                } else {
                    Vec::new()
                };
                (e.file_name().to_string_lossy().into_owned(), bytes)
            })
            .collect();
        v.sort();
        v
    }

    /// `staa ARGS` must fail with exit 2 before rendering (no progress line), with
    /// one `staa: error:` message containing `words`, changing nothing in the folder.
    fn refused(&self, args: &[&str], words: &[&str]) -> Option<String> {
        let before = self.snapshot();
        let o = self.staa(args);
        let err = String::from_utf8_lossy(&o.stderr).into_owned();
        let mut problems = Vec::new();
        if o.status.code() != Some(2) {
            problems.push(format!("exit code {:?}, expected 2", o.status.code()));
        }
        if !err.starts_with("staa: error: ") || err.trim_end().lines().count() != 1 {
            problems.push("not one `staa: error:` line".to_string());
        }
        if err.contains("PROGRESS") {
            problems.push("rendering started before the check".to_string());
        }
        for w in words {
            if !err.contains(w) {
                problems.push(format!("lacks `{w}`"));
            }
        }
        if self.snapshot() != before {
            problems.push("the folder changed".to_string());
        }
        (!problems.is_empty()).then(|| format!("{args:?}: {}\n    stderr: {err}", problems.join("; ")))
    }
}

#[test]
fn output_paths_are_checked_before_rendering() {
    let s = Scratch::new();
    std::fs::create_dir(s.path("sub")).unwrap();
    let r = |args: &[&str], words: &[&str]| s.refused(args, words);
    let mut failures: Vec<String> = [
        // Missing folders, for every output (issue 14, item 13).
        r(&["render", "scene.toml", "-o", "missing/dir/out.exr"], &["-o missing/dir/out.exr", "the folder missing/dir does not exist"]),
        r(&["render", "scene.toml", "--stats", "missing/s.json"], &["--stats missing/s.json", "does not exist"]),
        r(&["render", "scene.toml", "--preview", "missing/p.png"], &["--preview missing/p.png", "does not exist"]),
        r(&["render", "scene.toml", "--heatmap", "missing/h.png"], &["--heatmap missing/h.png", "does not exist"]),
        r(&["render", "scene.toml", "--frames", "1-3", "-o", "missing/f.#.exr"], &["-o missing/f.1.exr", "does not exist"]),
        r(&["render", "scene.toml", "-o", "scene.toml/x.exr"], &["-o scene.toml/x.exr"]),
        // Names that can only be folders.
        r(&["render", "scene.toml", "-o", "sub/"], &["-o sub/", "ends in `/`"]),
        r(&["render", "scene.toml", "-o", "sub"], &["-o sub", "is a folder"]),
        r(&["render", "scene.toml", "-o", "."], &["-o .", "names a folder"]),
        r(&["render", "scene.toml", "-o", "sub/.."], &["-o sub/..", "names a folder"]),
        r(&["render", "scene.toml", "-o", "/"], &["-o /", "names a folder"]),
        r(&["render", "scene.toml", "--preview", "sub/."], &["--preview sub/.", "names a folder"]),
        // An output that is an input, compared as files (item 2).
        r(&["render", "scene.toml", "-o", "scene.toml"], &["-o scene.toml", "overwrite an input", "the scene file"]),
        r(&["render", "scene.toml", "--stats", "./sub/../scene.toml"], &["--stats", "overwrite an input"]),
        r(&["render", "scene.toml", "-o", "tri.obj"], &["-o tri.obj", "overwrite an input", "tri.obj"]),
        r(&["render", "scene.toml", "--preview", "grey.png"], &["--preview grey.png", "overwrite an input", "grey.png"]),
        r(&["render", "scene.toml", "--heatmap", "./tri.obj"], &["--heatmap ./tri.obj", "overwrite an input"]),
        // Two outputs that are one file.
        r(&["render", "scene.toml", "-o", "x.exr", "--preview", "x.exr"], &["--preview x.exr", "the same file as -o x.exr"]),
        r(&["render", "scene.toml", "-o", "./x.exr", "--stats", "sub/../x.exr"], &["--stats sub/../x.exr", "the same file as -o ./x.exr"]),
        // Frame 10's EXR is frame 0's stats file.
        r(&["render", "scene.toml", "--frames", "0,10", "-o", "f#.exr", "--stats", "f1#.exr"], &["the same file as", "frame 0's --stats f10.exr"]),
    ]
    .into_iter()
    .flatten()
    .collect();

    // Links: one to the scene is the scene; a loop is refused.
    std::os::unix::fs::symlink("scene.toml", s.path("link.exr")).unwrap();
    std::os::unix::fs::symlink("loop2", s.path("loop1")).unwrap();
    std::os::unix::fs::symlink("loop1", s.path("loop2")).unwrap();
    failures.extend(s.refused(&["render", "scene.toml", "-o", "link.exr"], &["-o link.exr", "overwrite an input", "the scene file"]));
    failures.extend(s.refused(&["render", "scene.toml", "-o", "loop1"], &["-o loop1"]));
    // merge: the output is checked before any input is read; crops compared as files.
    failures.extend(s.refused(&["merge", "nothing.exr", "-o", "missing/m.exr"], &["-o missing/m.exr", "does not exist"]));
    assert!(s.staa(&["render", "scene.toml", "-o", "top.exr", "--crop", "0,0,6,2", "--quiet"]).status.success());
    assert!(s.staa(&["render", "scene.toml", "-o", "bottom.exr", "--crop", "0,2,6,4", "--quiet"]).status.success());
    std::os::unix::fs::symlink("bottom.exr", s.path("to_bottom.exr")).unwrap();
    failures.extend(s.refused(&["merge", "top.exr", "bottom.exr", "-o", "./top.exr"], &["-o ./top.exr", "overwrite an input", "the crop top.exr"]));
    failures.extend(s.refused(&["merge", "top.exr", "bottom.exr", "-o", "to_bottom.exr"], &["-o to_bottom.exr", "the crop bottom.exr"]));
    assert!(failures.is_empty(), "{} cases failed:\n{}", failures.len(), failures.join("\n"));
}

/// A scene's `[output] path` that cannot take a file is refused at its line,
/// before rendering, as are the names that can only be folders.
#[test]
fn scene_output_paths_are_refused_at_their_line() {
    let s = Scratch::new();
    let scene = std::fs::read_to_string(s.path("scene.toml")).unwrap();
    let mut failures = Vec::new();
    for (value, words) in [
        ("\"\"", &["the file name is empty"][..]),
        ("\"/\"", &["names a folder"]),
        ("\".\"", &["names a folder"]),
        ("\"..\"", &["names a folder"]),
        ("\"sub/\"", &["\"", "sub/\"", "ends in `/`"]),
        ("\"missing/out.exr\"", &["missing/out.exr", "does not exist"]),
        ("\"out.toml\"", &["overwrite an input", "the scene file"]),
        ("\"tri.obj\"", &["overwrite an input", "tri.obj"]),
    ] {
        // Line 1 of the file is the key.
        std::fs::write(s.path("out.toml"), format!("output.path = {value}\n{scene}")).unwrap();
        let want = format!("staa: error: {}:1: output.path: ", s.path("out.toml").display());
        let mut words = words.to_vec();
        words.push(&want);
        failures.extend(s.refused(&["render", &s.path("out.toml").display().to_string()], &words));
        // Frames use the same name pattern: the same check, the same line.
        failures.extend(s.refused(&["render", "out.toml", "--frames", "1"], &["out.toml:1: output.path: "]));
    }
    // A --set override is named instead of a line.
    std::fs::write(s.path("out.toml"), &scene).unwrap();
    failures.extend(s.refused(&["render", "out.toml", "--set", "output.path=\"sub/\""], &["--set output.path=\"sub/\": output.path"]));
    assert!(failures.is_empty(), "{} cases failed:\n{}", failures.len(), failures.join("\n"));
}

#[test]
fn outputs_write_through_devices_fifos_and_links_without_replacing_them() {
    use std::os::unix::fs::FileTypeExt;
    let s = Scratch::new();
    let ok = |args: &[&str]| {
        let o = s.staa(args);
        assert!(o.status.success(), "{args:?}: {}", String::from_utf8_lossy(&o.stderr));
    };
    // /dev/null takes every output and stays a device.
    ok(&["render", "scene.toml", "-o", "/dev/null", "--preview", "/dev/null", "--stats", "/dev/null", "--heatmap", "/dev/null", "--quiet"]);
    assert!(std::fs::metadata("/dev/null").unwrap().file_type().is_char_device());
    // A link is followed: the file it names is written, the link stays.
    std::fs::write(s.path("old.exr"), b"old").unwrap();
    std::os::unix::fs::symlink("old.exr", s.path("link.exr")).unwrap();
    std::fs::create_dir(s.path("sub")).unwrap();
    std::os::unix::fs::symlink("sub/new.png", s.path("dangling.png")).unwrap();
    ok(&["render", "scene.toml", "-o", "link.exr", "--preview", "dangling.png", "--quiet"]);
    assert!(std::fs::symlink_metadata(s.path("link.exr")).unwrap().file_type().is_symlink());
    assert!(std::fs::symlink_metadata(s.path("dangling.png")).unwrap().file_type().is_symlink());
    let img = staa::output::read_exr(&s.path("old.exr")).unwrap();
    assert_eq!((img.width, img.height), (6, 4));
    assert!(std::fs::read(s.path("sub/new.png")).unwrap().starts_with(b"\x89PNG"));
    // A FIFO is written through: the reader gets the whole EXR, the FIFO stays.
    let fifo = s.path("pipe.exr");
    assert!(Command::new("mkfifo").arg(&fifo).status().unwrap().success());
    let reader = {
        let fifo = fifo.clone();
        std::thread::spawn(move || std::fs::read(fifo).unwrap())
    };
    ok(&["render", "scene.toml", "-o", "pipe.exr", "--quiet"]);
    let bytes = reader.join().unwrap();
    assert!(bytes.starts_with(&[0x76, 0x2f, 0x31, 0x01]), "not an EXR: {} bytes", bytes.len());
    std::fs::write(s.path("piped.exr"), &bytes).unwrap();
    assert_eq!(staa::output::read_exr(&s.path("piped.exr")).unwrap().width, 6);
    assert!(std::fs::symlink_metadata(&fifo).unwrap().file_type().is_fifo());
}

/// A frame's outputs are written all or nothing: when one fails, none is left
/// (the others' temporaries are removed, existing files keep their bytes).
#[test]
fn a_failing_output_leaves_none_of_the_frame() {
    if !Path::new("/dev/full").exists() {
        eprintln!("no /dev/full: nothing to test");
        return;
    }
    let s = Scratch::new();
    std::fs::write(s.path("keep.exr"), b"old").unwrap();
    for args in [
        &["-o", "/dev/full", "--heatmap", "h.png", "--preview", "p.png", "--stats", "s.json"][..],
        &["-o", "keep.exr", "--stats", "/dev/full"],
        &["-o", "keep.exr", "--preview", "/dev/full", "--heatmap", "h.png"],
        &["-o", "keep.exr", "--heatmap", "/dev/full", "--stats", "s.json"],
    ] {
        let before = s.snapshot();
        let o = s.staa(&[&["render", "scene.toml", "--quiet"][..], args].concat());
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{args:?}: {err}");
        assert!(err.contains("cannot write /dev/full") && err.contains("No space left"), "{args:?}: {err}");
        assert_eq!(s.snapshot(), before, "{args:?}: the folder changed");
    }
}

// ---------------------------------------------------------------------------
// Write errors on stdout and stderr (issue 14, item 10): no panic, exit 1 where
// the command's result cannot be written, exit codes unchanged otherwise.

#[test]
fn write_errors_on_stdout_and_stderr_do_not_panic() {
    use std::process::Stdio;
    let s = Scratch::new();
    assert!(s.staa(&["render", "scene.toml", "-o", "a.exr", "--quiet"]).status.success());
    let run = |args: &[&str], stdout: Stdio, stderr: Stdio| {
        Command::new(env!("CARGO_BIN_EXE_staa"))
            .current_dir(s.dir.path())
            .args(args)
            .stdout(stdout)
            .stderr(stderr)
            .output()
            .unwrap()
    };
    let full = || Stdio::from(std::fs::OpenOptions::new().write(true).open("/dev/full").unwrap());
    if Path::new("/dev/full").exists() {
        for args in [&["diff", "a.exr", "a.exr"][..], &["diff", "a.exr", "a.exr", "--json"], &["--help"], &["--version"]] {
            let o = run(args, full(), Stdio::piped());
            let err = String::from_utf8_lossy(&o.stderr);
            assert_eq!(o.status.code(), Some(1), "{args:?} > /dev/full: {err}");
            assert!(!err.contains("panicked"), "{err}");
        }
        let o = run(&["diff", "a.exr", "a.exr"], full(), Stdio::piped());
        assert!(String::from_utf8_lossy(&o.stderr).contains("cannot write standard output: No space left"));
        // Messages on a full stderr are dropped; the exit code is the command's own.
        for (args, code) in [
            (&["merge", "a.exr", "-o", "m.exr"][..], 0),
            (&["render", "scene.toml", "-o", "r.exr"], 0),
            (&["render", "scene.toml", "-o", "r.exr", "--frames", "1-2"], 2),
            (&["merge", "a.exr", "-o", "a.exr"], 2),
            (&["diff", "a.exr", "missing.exr"], 2),
            (&["render", "no_such.toml"], 2),
        ] {
            let o = run(args, Stdio::null(), full());
            assert_eq!(o.status.code(), Some(code), "{args:?} 2> /dev/full");
        }
    }
    // A closed pipe on stdout.
    let mut child = Command::new(env!("CARGO_BIN_EXE_staa"))
        .current_dir(s.dir.path())
        .args(["diff", "a.exr", "a.exr"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let o = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "diff | (closed): {err}");
    assert!(err.contains("cannot write standard output") && !err.contains("panicked"), "{err}");
}

// ---------------------------------------------------------------------------
// Crafted EXR headers (issue 14, item 7): merge and diff refuse what render could
// not have written, before allocating it.

/// Overwrites the `box2i` value of header attribute `name` in an EXR file's bytes.
fn patch_box(bytes: &mut [u8], name: &str, b: [i32; 4]) {
    let key = [name.as_bytes(), b"\0box2i\0"].concat();
    let at = bytes.windows(key.len()).position(|w| w == key.as_slice()).expect("attribute") + key.len() + 4;
    for (i, v) in b.iter().enumerate() {
        bytes[at + 4 * i..at + 4 * i + 4].copy_from_slice(&v.to_le_bytes());
    }
}

#[test]
fn merge_and_diff_refuse_headers_larger_than_render_allows() {
    let s = Scratch::new();
    assert!(s.staa(&["render", "scene.toml", "-o", "small.exr", "--quiet"]).status.success());
    let small = std::fs::read(s.path("small.exr")).unwrap();
    let mut cases = Vec::new();
    // A display window of 100000² around a 6 × 4 crop (merge would allocate 10 GB).
    let mut b = small.clone();
    patch_box(&mut b, "displayWindow", [0, 0, 99_999, 99_999]);
    cases.push(("display.exr", b, "display window is 100000 × 100000"));
    // A side over 32768 with few pixels.
    let mut b = small.clone();
    patch_box(&mut b, "displayWindow", [0, 0, 40_000, 0]);
    cases.push(("side.exr", b, "40001 × 1"));
    // A data window of 20000 × 20000 (more pixels than render writes) in a tiny file.
    let mut b = small.clone();
    patch_box(&mut b, "dataWindow", [0, 0, 19_999, 19_999]);
    patch_box(&mut b, "displayWindow", [0, 0, 19_999, 19_999]);
    cases.push(("data.exr", b, "data window is 20000 × 20000"));
    // 16384² pixels (within the pixel limit) of 9 channels: 12 GiB, over the frame
    // memory budget (issue 14, item 9).
    assert!(s.staa(&["render", "scene.toml", "-o", "aovs.exr", "--aov", "motion,id,coverage", "--quiet"]).status.success());
    let mut b = std::fs::read(s.path("aovs.exr")).unwrap();
    patch_box(&mut b, "dataWindow", [0, 0, 16_383, 16_383]);
    patch_box(&mut b, "displayWindow", [0, 0, 16_383, 16_383]);
    cases.push(("channels.exr", b, "9 channels of 16384 × 16384 pixels would take 12.0 GiB"));
    let mut failures = Vec::new();
    for (name, bytes, words) in &cases {
        std::fs::write(s.path(name), bytes).unwrap();
        for args in [vec!["merge", name, "-o", "m.exr"], vec!["diff", name, "small.exr"], vec!["diff", "small.exr", name]] {
            let o = s.staa(&args);
            let err = String::from_utf8_lossy(&o.stderr);
            let want = format!("staa: error: {name}: its ");
            if o.status.code() != Some(2) || !err.starts_with(&want) || !err.contains(words) || !err.contains("limits of staa render") {
                failures.push(format!("{args:?}: exit {:?}: {err}", o.status.code()));
            }
        }
    }
    assert!(!s.path("m.exr").exists());
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

// ---------------------------------------------------------------------------
// The frame's memory (issue 14, item 9): refused before it is allocated.

/// Runs `staa render ARGS` in `dir` with its address space limited to `kib` KiB
/// (`ulimit -v`), so that an allocation the size of the frame would fail.
fn render_limited(dir: &Path, kib: u64, args: &[&str]) -> Output {
    Command::new("sh")
        .current_dir(dir)
        .arg("-c")
        .arg(format!("ulimit -v {kib} && exec \"$0\" render \"$@\""))
        .arg(env!("CARGO_BIN_EXE_staa"))
        .args(args)
        .output()
        .expect("run sh")
}

#[test]
fn a_scene_file_over_the_size_limit_is_refused_before_it_is_parsed() {
    // 32 MiB and one byte (issue 14, item 9): refused after reading, naming the
    // limit. One comment line, so that reading it at the limit costs little.
    let s = Scratch::new();
    let limit = 32usize << 20;
    let comment = |n: usize| "#".to_string() + &"x".repeat(n - 1);
    std::fs::write(s.path("big.toml"), comment(limit + 1)).unwrap();
    assert_eq!(std::fs::metadata(s.path("big.toml")).unwrap().len(), limit as u64 + 1);
    let o = s.staa(&["render", "big.toml", "-o", "out.exr"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.starts_with("staa: error: big.toml: the scene file is larger than 32 MiB"), "{err}");
    assert!(!s.path("out.exr").exists());
    // At the limit it is read (and renders: comments are a valid scene).
    std::fs::write(s.path("big.toml"), comment(limit)).unwrap();
    let o = s.staa(&["render", "big.toml", "-o", "out.exr", "--res", "4x4", "--quiet"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

#[test]
fn a_frame_over_the_memory_budget_is_refused_before_it_is_allocated() {
    let s = Scratch::new();
    // 3 GiB of address space: enough for a small render (checked first, so that the
    // limit itself cannot be why the refusal below passes), far from the frame.
    let limit = 3 << 20;
    let ok = render_limited(s.dir.path(), limit, &["scene.toml", "-o", "small.exr", "--quiet", "--threads", "2"]);
    assert!(ok.status.success(), "{}", String::from_utf8_lossy(&ok.stderr));
    // 16384² pixels with every AOV but error and a preview: 35 channels, 156 bytes
    // per pixel, 39 GiB. Without the check the allocation would abort (exit 134).
    let args = [
        "scene.toml",
        "--res",
        "16384x16384",
        "--aov",
        "motion,id,coverage,samples,cryptomatte,cryptomatte_material",
        "-o",
        "big.exr",
        "--preview",
        "big.png",
        "--quiet",
        "--threads",
        "2",
    ];
    let o = render_limited(s.dir.path(), limit, &args);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.starts_with("staa: error: 16384 × 16384 pixels, 35 float channels and a preview: 39.0 GiB")
            && err.contains("156 bytes per pixel")
            && err.contains("at most 8 GiB"),
        "{err}"
    );
    assert!(!s.path("big.exr").exists() && !s.path("big.png").exists());
    // The budget counts what is rendered: a crop of the same frame fits, and renders
    // within the same limit.
    let crop = [&args[..10], &["--crop", "0,0,64,64"], &args[10..]].concat();
    let o = render_limited(s.dir.path(), limit, &crop);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(s.path("big.exr").exists());
}

// ---------------------------------------------------------------------------
// Pixel filters narrower than a pixel (issue 14, item 3): sharper, never holes.

#[test]
fn narrow_pixel_filters_leave_no_holes() {
    for method in ["analytic", "stochastic"] {
        for kind in ["box", "triangle", "gaussian", "mitchell"] {
            for width in ["0.5", "0.01", "1e-4"] {
                for spp in ["1", "3"] {
                    let set_kind = format!("render.pixel_filter.type=\"{kind}\"");
                    let set_width = format!("render.pixel_filter.width={width}");
                    let args = ["--method", method, "--spp", spp, "--res", "32x32", "--set", &set_kind, "--set", &set_width];
                    let img = render_ok(&valid("plane.toml"), &args);
                    assert_plane(&img, &format!("{args:?}"));
                }
            }
        }
    }
    // A position just inside a pixel's right or bottom edge rounds onto the edge in
    // f32 and leaves the half-open box of width 1: with one position per pixel
    // that pixel had no sample in its support (7 black pixels in checker_fall at
    // 512², analytic). 512² with one sample is enough for several such pixels.
    for method in ["analytic", "stochastic"] {
        let img = render_ok(&valid("plane.toml"), &["--method", method, "--spp", "1", "--res", "512x512"]);
        assert_plane(&img, &format!("{method} 512x512, 1 spp"));
    }
    // Far film coordinates: at x ~ 32767 the f32 spacing (1/256) exceeds a 0.005
    // wide support; every pixel still takes the background.
    let img = render_ok(&valid("empty.toml"), &["--res", "32768x1", "--set", "render.pixel_filter.width=0.005"]);
    assert!(channel(&img, "G").iter().all(|&v| v == 0.5), "holes at far film coordinates");
}

/// A narrow filter is a sharper image: as its width tends to 0 each pixel is the
/// scene at its centre. A static edge at x = 0.3 pixel columns off the pixel grid:
/// with width 1e-3, every pixel whose centre is clear of the edge is 0 or 0.5.
#[test]
fn a_vanishing_filter_samples_the_pixel_centres() {
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("edge.toml");
    // 16 columns over x in [-2, 2] at z = 0: a column is 0.25 wide; the quad's edge
    // at x = 0.075 lies 0.3 columns into column 8.
    std::fs::write(
        &scene,
        "[render]\nwidth = 16\nheight = 16\n[camera]\nposition = [0, 0, 4]\nlook_at = [0, 0, 0]\n\
         [[objects]]\nshape = { quad = { size = [4.075, 8] } }\ntranslate = [-1.9625, 0, 0]\nmaterial = { albedo = 0.5 }\n\
         [[lights]]\ntype = \"sun\"\ndirection = [0, 0, 1]\nirradiance = 3.141592653589793\n",
    )
    .unwrap();
    for method in ["analytic", "stochastic"] {
        let img = render_ok(&scene, &["--method", method, "--spp", "4", "--set", "render.pixel_filter.width=1e-3"]);
        let r = channel(&img, "R");
        for y in 0..16 {
            for x in 0..16 {
                // Centre x in scene units: -2 + (x + 0.5) 0.25; covered left of 0.075.
                let want = if -2.0 + (x as f64 + 0.5) * 0.25 < 0.075 { 0.5 } else { 0.0 };
                assert!((r[y * 16 + x] as f64 - want).abs() < 1e-6, "{method} ({x}, {y}): {} vs {want}", r[y * 16 + x]);
            }
        }
    }
}

// ---------------------------------------------------------------------------
// Huge coordinates (issue 14, item 6): what f32 geometry can represent renders
// right on every accelerator (beyond ±1e18 the loader refuses it, above).

#[test]
fn huge_quads_shade_right_on_every_accelerator() {
    let accels: &[&str] = if cfg!(feature = "embree") { &["embree", "bvh", "brute"] } else { &["bvh", "brute"] };
    for size in ["1e10", "1e14", "1.8e18"] {
        let set = format!("objects.0.shape.quad.size=[{size}, {size}]");
        for method in ["analytic", "stochastic"] {
            for &accel in accels {
                let img = render_ok(&valid("huge_quad.toml"), &["--method", method, "--accel", accel, "--set", &set]);
                for name in ["R", "G", "B"] {
                    let c = channel(&img, name);
                    assert!(c.iter().all(|&v| (v - 0.5).abs() < 1e-6), "{size} {method} {accel} {name}: {c:?}");
                }
                assert!(channel(&img, "A").iter().all(|&a| a == 1.0), "{size} {method} {accel}: A");
            }
        }
    }
}

#[test]
fn motion_to_1e16_covers_what_it_covers() {
    for (method, tolerance) in [("analytic", 1e-6), ("stochastic", 1.0 / 64.0)] {
        let img = render_ok(&valid("far_motion.toml"), &["--method", method, "--spp", "64"]);
        let a = channel(&img, "A");
        assert!(a.iter().all(|&v| (v as f64 - 0.5).abs() <= tolerance), "{method}: A {a:?}");
        let r = channel(&img, "R");
        assert!(r.iter().all(|&v| (v as f64 - 0.25).abs() <= tolerance), "{method}: R {r:?}");
    }
}

// ---------------------------------------------------------------------------
// No accepted scene makes a non-finite pixel (issue 14, item 4).

/// Every scene of the corpus (bad and valid fixtures) that staa accepts renders,
/// with both methods and every AOV, only finite values: no inf, no NaN in any
/// channel (`Z` may be `+inf`, the background's depth, never NaN or `-inf`).
/// `valid/extreme_materials.toml` holds the overflowing materials and lights the
/// loader accepts (an exponent and an albedo beyond f32, products of huge albedo
/// and irradiance, a point light 1e-30 from a surface, a background of 1e308).
#[test]
fn every_accepted_scene_of_the_corpus_renders_finite_pixels() {
    let mut scenes: Vec<PathBuf> = ["bad", "valid"]
        .iter()
        .flat_map(|d| std::fs::read_dir(root().join("tests/fixtures").join(d)).unwrap())
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    scenes.sort();
    let mut accepted = Vec::new();
    let mut failures = Vec::new();
    for scene in &scenes {
        for method in ["analytic", "stochastic"] {
            let dir = tempfile::tempdir().unwrap();
            let out = dir.path().join("out.exr");
            let mut cmd = Command::new(env!("CARGO_BIN_EXE_staa"));
            cmd.arg("render").arg(scene).arg("-o").arg(&out).args(["--quiet", "--method", method, "--aov", "Z,motion,id,coverage,samples"]);
            if !cfg!(feature = "embree") {
                cmd.args(["--accel", "brute"]);
            }
            let o = cmd.output().unwrap();
            let what = format!("{} ({method})", scene.display());
            match o.status.code() {
                Some(0) => {}
                Some(2) => continue,
                code => {
                    failures.push(format!("{what}: exit {code:?}: {}", String::from_utf8_lossy(&o.stderr)));
                    continue;
                }
            }
            accepted.push(what.clone());
            let img = staa::output::read_exr(&out).unwrap();
            for c in &img.channels {
                let bad = c.data.iter().position(|&v| if c.name == "Z" { v.is_nan() || v == f32::NEG_INFINITY } else { !v.is_finite() });
                if let Some(i) = bad {
                    failures.push(format!("{what}: channel {} pixel {i} is {}", c.name, c.data[i]));
                }
            }
        }
    }
    assert!(accepted.iter().any(|a| a.contains("extreme_materials")), "extreme_materials.toml was not accepted");
    assert!(accepted.len() >= 14, "only {} accepted renders: {accepted:?}", accepted.len());
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

// ---------------------------------------------------------------------------
// Seeds, huge vectors, names and long lines in messages (issue 14, item 15).

/// `plane.toml` with `edit` applied to its text, written as `name` in `dir`.
fn plane_variant(dir: &Path, name: &str, edit: impl Fn(String) -> String) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, edit(std::fs::read_to_string(valid("plane.toml")).unwrap())).unwrap();
    p
}

fn attribute(img: &staa::output::Image, name: &str) -> String {
    match img.attributes.iter().find(|(n, _)| n == name) {
        Some((_, staa::output::AttrValue::Text(t))) => t.clone(),
        other => panic!("attribute {name}: {other:?}"),
    }
}

#[test]
fn seeds_take_every_unsigned_64_bit_value() {
    let dir = tempfile::tempdir().unwrap();
    let with_seed = |name: &str, seed: &str| {
        let seed = seed.to_string();
        plane_variant(dir.path(), name, move |t| t.replace("[render]\n", &format!("[render]\nseed = {seed}\n")))
    };
    // The largest seed, as the string form TOML needs, as --seed and as a --set:
    // one image, recorded as the number.
    let stochastic = ["--method", "stochastic", "--spp", "3"];
    let from_toml = render_ok(&with_seed("max.toml", "\"18446744073709551615\""), &stochastic);
    assert_eq!(attribute(&from_toml, "staa.seed"), "18446744073709551615");
    let from_flag = render_ok(&valid("plane.toml"), &[&stochastic[..], &["--seed", "18446744073709551615"]].concat());
    assert_same(&from_toml, &from_flag, "seed 2^64 - 1: scene against --seed");
    let from_set = render_ok(&valid("plane.toml"), &[&stochastic[..], &["--set", "render.seed=\"18446744073709551615\""]].concat());
    assert_same(&from_toml, &from_set, "seed 2^64 - 1: scene against --set");
    // 2^63, the first seed beyond a TOML integer.
    let img = render_ok(&with_seed("2_63.toml", "\"9223372036854775808\""), &[]);
    assert_eq!(attribute(&img, "staa.seed"), "9223372036854775808");
    // What is not a u64 is refused at its line (line 4: `seed` follows `[render]`).
    let refused = |name: &str, seed: &str, words: &[&'static str]| Case {
        scene: with_seed(name, seed),
        args: Vec::new(),
        at: At::Line(4),
        words: words.to_vec(),
    };
    run_all(&[
        refused("int_2_63.toml", "9223372036854775808", &["signed 64-bit", "seed = \"18446744073709551615\""]),
        refused("int_2_64.toml", "18446744073709551616", &["signed 64-bit", "seed = \"18446744073709551615\""]),
        Case { args: vec!["--set".into(), "render.width=4".into()], ..refused("int_set.toml", "9223372036854775808", &["signed 64-bit"]) },
        refused("str_2_64.toml", "\"18446744073709551616\"", &["beyond the largest unsigned 64-bit integer"]),
        refused("negative.toml", "-1", &["invalid value", "-1", "unsigned 64-bit"]),
        refused("negative_str.toml", "\"-1\"", &["invalid value", "\"-1\""]),
        refused("spaces.toml", "\" 7\"", &["invalid value"]),
        refused("float.toml", "1.5", &["invalid type", "1.5"]),
    ]);
}

/// A direction is its direction whatever its length: `[1e308, 1e308, 0]` is
/// `[1, 1, 0]` (its squared length overflows), `1e-320` (subnormal) is 1.
#[test]
fn huge_and_tiny_finite_vectors_keep_their_direction() {
    let dir = tempfile::tempdir().unwrap();
    let scene = |name: &str, up: &str, axis: &str, sun: &str| {
        let (up, axis, sun) = (up.to_string(), axis.to_string(), sun.to_string());
        plane_variant(dir.path(), name, move |t| {
            t.replace("look_at = [0, 0, 0]\n", &format!("look_at = [0, 0, 0]\nup = {up}\n"))
                .replace("material =", &format!("rotate = {{ axis = {axis}, angle = 30 }}\nmaterial ="))
                .replace("direction = [0, 0, 1]", &format!("direction = {sun}"))
        })
    };
    // Every ratio of components is exact (1 or 0), so the three scenes are one.
    let unit = scene("unit.toml", "[1, 1, 0]", "[0, 1, 1]", "[0, 1, 1]");
    let huge = scene("huge.toml", "[1e308, 1e308, 0]", "[0, 1e308, 1e308]", "[0, 1e308, 1e308]");
    let tiny = scene("tiny.toml", "[1e-320, 1e-320, 0]", "[0, 1e-320, 1e-320]", "[0, 1e-300, 1e-300]");
    for method in ["analytic", "stochastic"] {
        let want = render_ok(&unit, &["--method", method]);
        assert!(channel(&want, "R").iter().all(|&r| (r - 0.5).abs() > 0.01), "the rotation and the sun must show");
        assert_same(&want, &render_ok(&huge, &["--method", method]), &format!("huge vectors, {method}"));
        assert_same(&want, &render_ok(&tiny, &["--method", method]), &format!("tiny vectors, {method}"));
    }
    // Messages write huge numbers as numbers (1e308, not 309 digits), and only the
    // zero vector has no direction.
    let case = |name: &str, edit: fn(String) -> String, line: usize, words: &[&'static str]| Case {
        scene: plane_variant(dir.path(), name, edit),
        args: Vec::new(),
        at: At::Line(line),
        words: words.to_vec(),
    };
    let failures: Vec<String> = [
        case("negative.toml", |t| t.replace("albedo = 0.5", "albedo = [-1e308, 0, 2e-300]"), 15, &["found [-1e308, 0, 2e-300]"]),
        case("zero_sun.toml", |t| t.replace("direction = [0, 0, 1]", "direction = [0, 0, 0]"), 19, &["must be a non-zero vector, found [0, 0, 0]"]),
        case("parallel.toml", |t| t.replace("look_at = [0, 0, 0]\n", "look_at = [0, 0, 0]\nup = [0, 0, 1e308]\n"), 10, &["parallel to the viewing direction"]),
    ]
    .iter()
    .filter_map(check)
    .collect();
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// Nothing from the input reaches the terminal raw: control characters in names
/// and paths are escaped (`\u{1b}`, `\n`) in every message.
#[test]
fn control_characters_in_names_and_paths_are_escaped() {
    let dir = tempfile::tempdir().unwrap();
    let no_controls = |what: &str, err: &[u8]| {
        let bad: Vec<u8> = err.iter().copied().filter(|&b| (b < 0x20 && b != b'\n') || b == 0x7f).collect();
        assert!(bad.is_empty(), "{what}: raw control bytes {bad:?} in {}", String::from_utf8_lossy(err));
        // An error: the message, and at most the quoted line of input below it.
        let lines = String::from_utf8_lossy(err).trim_end().lines().filter(|l| !l.starts_with("PROGRESS: ")).count();
        assert!(lines <= 2, "{what}: a forged line");
    };
    let run = |scene: &Path, args: &[&str]| {
        Command::new(env!("CARGO_BIN_EXE_staa")).current_dir(dir.path()).arg("render").arg(scene).args(args).output().unwrap()
    };
    // A name (an object's, a light's) in a message.
    let dup = plane_variant(dir.path(), "dup.toml", |t| {
        t.replace("name = \"plane\"", "name = \"a\\u001b[2J\\nb\"") + "\n[[objects]]\nname = \"a\\u001b[2J\\nb\"\nshape = { sphere = { radius = 1 } }\n"
    });
    let o = run(&dup, &[]);
    assert_eq!(o.status.code(), Some(2));
    no_controls("duplicate name", &o.stderr);
    assert!(String::from_utf8_lossy(&o.stderr).contains("object name `a\\u{1b}[2J\\nb` is already used"), "{}", String::from_utf8_lossy(&o.stderr));
    // A path the scene names, and the scene's own path.
    let obj = plane_variant(dir.path(), "obj.toml", |t| t.replace("quad = { size = [8, 8] }", "mesh = \"no\\u0007\\rsuch.obj\""));
    let o = run(&obj, &[]);
    assert_eq!(o.status.code(), Some(2));
    no_controls("OBJ path", &o.stderr);
    assert!(String::from_utf8_lossy(&o.stderr).contains("no\\u{7}\\rsuch.obj"), "{}", String::from_utf8_lossy(&o.stderr));
    let o = run(Path::new("e\u{1b}]0;x\u{7}.toml"), &[]);
    assert_eq!(o.status.code(), Some(2));
    no_controls("scene path", &o.stderr);
    assert!(String::from_utf8_lossy(&o.stderr).starts_with("staa: error: e\\u{1b}]0;x\\u{7}.toml: "));
    // Lines that are not errors: the written output's name.
    let o = run(&valid("plane.toml"), &["-o", "out\u{1b}[1m.exr", "--res", "2x2"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stderr).contains("out\\u{1b}[1m.exr"), "{}", String::from_utf8_lossy(&o.stderr));
    no_controls("wrote line", &o.stderr);
}

/// An error quotes a short excerpt of a long line, never the line: a 4 MB line
/// (generated TOML, an OBJ) gives a message of at most a few hundred characters.
#[test]
fn messages_quote_a_short_excerpt_of_a_long_line() {
    let dir = tempfile::tempdir().unwrap();
    let long = "x".repeat(4 << 20);
    let mut cases = Vec::new();
    let toml = |name: &str, text: String| {
        let p = dir.path().join(name);
        std::fs::write(&p, text).unwrap();
        p
    };
    // A syntax error on the long line, and a value of the wrong type quoted by serde.
    cases.push((toml("unterminated.toml", format!("[render]\nwidth = 4\nheight = \"{long}\n")), "TOML syntax error"));
    cases.push((toml("syntax.toml", format!("[render]\nwidth = 4 {long}\n")), "TOML syntax error"));
    cases.push((toml("type.toml", format!("[render]\nwidth = \"{long}\"\n")), "invalid type"));
    // An OBJ word.
    std::fs::write(dir.path().join("long.obj"), format!("v 0 0 0\nv 1 {long} 0\n")).unwrap();
    cases.push((toml("obj.toml", "[[objects]]\nshape = { mesh = \"long.obj\" }\n".into()), "is not a number"));
    std::fs::write(dir.path().join("long_face.obj"), format!("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 {long}\n")).unwrap();
    cases.push((toml("face.toml", "[[objects]]\nshape = { mesh = \"long_face.obj\" }\n".into()), "is not an integer"));
    for (scene, words) in &cases {
        let out = tempfile::tempdir().unwrap();
        let o = render(scene, out.path(), &[]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{}: {}", scene.display(), &err[..err.len().min(2000)]);
        assert!(err.len() < 1500, "{}: a message of {} bytes", scene.display(), err.len());
        assert!(err.contains(words) && err.contains("xxxx …"), "{}: {err}", scene.display());
    }
}

// ---------------------------------------------------------------------------
// A UTF-8 byte order mark (issue 14, item 11): not part of the first line of any
// text input (OBJ, scene TOML; staa reads no MTL, and textures are PNG).

#[test]
fn a_byte_order_mark_is_not_part_of_the_first_line() {
    let s = Scratch::new();
    let obj = std::fs::read_to_string(s.path("tri.obj")).unwrap();
    let scene = std::fs::read_to_string(s.path("scene.toml")).unwrap();
    let want = {
        assert!(s.staa(&["render", "scene.toml", "-o", "plain.exr", "--quiet"]).status.success());
        staa::output::read_exr(&s.path("plain.exr")).unwrap()
    };
    // The OBJ's first line is a vertex (its loss made face 1 2 3 out of range),
    // then the scene's first line is a table header (a key for TOML without it).
    std::fs::write(s.path("bom.obj"), format!("\u{feff}{obj}")).unwrap();
    std::fs::write(s.path("bom.toml"), format!("\u{feff}{}", scene.replace("tri.obj", "bom.obj"))).unwrap();
    let o = s.staa(&["render", "bom.toml", "-o", "bom.exr", "--quiet"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_same(&want, &staa::output::read_exr(&s.path("bom.exr")).unwrap(), "BOM in the OBJ and the scene");
    // The faces first, then the vertices.
    let faces_first: String = obj.lines().rev().map(|l| format!("{l}\n")).collect();
    std::fs::write(s.path("bom.obj"), format!("\u{feff}{faces_first}")).unwrap();
    let o = s.staa(&["render", "bom.toml", "-o", "bom2.exr", "--quiet"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_same(&want, &staa::output::read_exr(&s.path("bom2.exr")).unwrap(), "BOM before a face");
    // Errors on the first line keep their line numbers; a mark elsewhere is text.
    std::fs::write(s.path("bom.obj"), "\u{feff}v 0 q 0\n").unwrap();
    let o = s.staa(&["render", "bom.toml", "-o", "bom3.exr"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("bom.obj:1: ") && err.contains("`q` is not a number"), "{err}");
    std::fs::write(s.path("bom.toml"), "\u{feff}[render]\nwidth = 0\n").unwrap();
    let err = String::from_utf8_lossy(&s.staa(&["render", "bom.toml", "-o", "bom3.exr"]).stderr).into_owned();
    assert!(err.starts_with("staa: error: bom.toml:2: render.width"), "{err}");
    std::fs::write(s.path("mid.toml"), "[render]\nwidth = 4\n\u{feff}height = 4\n").unwrap();
    let o = s.staa(&["render", "mid.toml", "-o", "bom3.exr"]);
    assert_eq!(o.status.code(), Some(2), "a mark inside the text is not whitespace");
    assert!(!s.path("bom3.exr").exists());
}

// ---------------------------------------------------------------------------
// One budget for all of a scene's textures (issue 14, item 8), checked from each
// PNG's header before it is decoded.

#[test]
fn all_textures_of_a_scene_share_one_budget() {
    let dir = tempfile::tempdir().unwrap();
    // A 16384 × 16384 RGBA16 header (the most one texture may have) in a file long
    // enough for its compressed data: alone it passes the header checks and would
    // be decoded (and fail on its junk data), after a 4 × 4 texture it is refused
    // by the scene's budget before decoding.
    let mut huge = std::fs::read(bad("truncated_huge.png")).unwrap();
    huge.resize(2_200_000, 0);
    std::fs::write(dir.path().join("huge.png"), &huge).unwrap();
    std::fs::copy(valid("grey.png"), dir.path().join("grey.png")).unwrap();
    let scene = |name: &str, text: &str| {
        let p = dir.path().join(name);
        std::fs::write(&p, text).unwrap();
        p
    };
    let budget = scene(
        "budget.toml",
        "# Neither material is used: each is read all the same.\n\
         [materials.first]\nalbedo = { texture = \"grey.png\" }\n\
         [materials.second]\nalbedo = { texture = \"huge.png\" }\n",
    );
    let alone = scene("alone.toml", "[materials.large]\nalbedo = { texture = \"huge.png\" }\n");
    // The same file twice is one texture.
    let twice = scene(
        "twice.toml",
        "[materials.a]\nalbedo = { texture = \"grey.png\" }\n[materials.b]\nalbedo = { texture = \"./grey.png\" }\n",
    );
    run_all(&[
        Case {
            scene: budget,
            args: Vec::new(),
            at: At::Line(5),
            words: vec!["materials.second.albedo", "huge.png", "16384 × 16384 texels (3.00 GiB decoded)", "other textures' 16 texels", "268435456 texels (3 GiB) all textures of a scene"],
        },
        Case { scene: alone, args: Vec::new(), at: At::Line(2), words: vec!["huge.png", "not a readable PNG"] },
    ]);
    let o = render(&twice, dir.path(), &["--res".into(), "2x2".into()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}
