//! Bad scenes give `Error::Invalid` naming the file and (where there is one) the line;
//! a missing scene file is `Error::Io`. Fixtures in `tests/fixtures/bad/` mark the
//! line the error must name with `# ERROR`.

use staa::error::Location;
use staa::scene::load_scene;
use staa::Error;
use std::path::{Path, PathBuf};

fn fixture(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/bad").join(name)
}

/// The 1-based line of the `# ERROR` marker in `path`.
fn marked_line(path: &Path) -> usize {
    let text = std::fs::read_to_string(path).unwrap();
    let lines: Vec<usize> =
        text.lines().enumerate().filter(|(_, l)| l.contains("# ERROR")).map(|(i, _)| i + 1).collect();
    assert_eq!(lines.len(), 1, "{} needs exactly one `# ERROR` marker", path.display());
    lines[0]
}

fn set(pairs: &[(&str, &str)]) -> Vec<(String, String)> {
    pairs.iter().map(|(k, v)| (k.to_string(), v.to_string())).collect()
}

/// Loads `name`, expects `Error::Invalid` at the file and `line`, with a message
/// containing every one of `words`; returns the displayed error.
fn invalid(name: &str, overrides: &[(String, String)], line: Option<usize>, words: &[&str]) -> String {
    let path = fixture(name);
    match load_scene(&path, overrides) {
        Ok(_) => panic!("{name}: loaded, expected an error"),
        Err(e @ Error::Invalid { .. }) => {
            let shown = e.to_string();
            eprintln!("{shown}");
            let Error::Invalid { at, message } = e else { unreachable!() };
            assert_eq!(at, Some(Location { file: path.clone(), line }), "{name}: {shown}");
            for w in words {
                assert!(message.contains(w), "{name}: message lacks `{w}`: {shown}");
            }
            // The displayed error starts with file:line.
            let prefix = match line {
                Some(l) => format!("{}:{l}: ", path.display()),
                None => format!("{}: ", path.display()),
            };
            assert!(shown.starts_with(&prefix), "{name}: {shown}");
            shown
        }
        Err(other) => panic!("{name}: expected Error::Invalid, got {other:?}"),
    }
}

/// Like [`invalid`], at the fixture's `# ERROR` line.
fn invalid_marked(name: &str, words: &[&str]) -> String {
    let line = marked_line(&fixture(name));
    invalid(name, &[], Some(line), words)
}

#[test]
fn missing_scene_file_is_io() {
    let path = fixture("no_such_scene.toml");
    match load_scene(&path, &[]) {
        Err(Error::Io { path: p, source }) => {
            assert_eq!(p, path);
            assert_eq!(source.kind(), std::io::ErrorKind::NotFound);
        }
        other => panic!("expected Error::Io, got {other:?}"),
    }
}

#[test]
fn toml_syntax_error() {
    let shown = invalid_marked("syntax.toml", &["TOML syntax error"]);
    // The bad line is quoted.
    assert!(shown.contains("width = 512 512"), "{shown}");
}

#[test]
fn unknown_keys_are_denied_everywhere() {
    invalid_marked("unknown_key.toml", &["unknown field `motion_segmnts`", "motion_segments"]);
    invalid_marked("unknown_nested_key.toml", &["unknown field `sides`"]);
}

#[test]
fn wrong_type() {
    invalid_marked("wrong_type.toml", &["invalid type", "\"tall\""]);
}

#[test]
fn bad_enum_values() {
    invalid_marked("bad_enum.toml", &["unknown variant `octree`", "embree"]);
    invalid_marked("bad_light_type.toml", &["unknown variant `area`", "spot"]);
}

#[test]
fn missing_obj_names_scene_line_and_obj_path() {
    let shown = invalid_marked("missing_obj.toml", &["cannot read OBJ"]);
    assert!(shown.contains(&fixture("does_not_exist.obj").display().to_string()), "{shown}");
}

#[test]
fn obj_with_broken_indices() {
    // The scene line of the reference, and the OBJ path and line of the face.
    let obj = fixture("broken_indices.obj");
    let shown = invalid_marked("broken_indices.toml", &["out of range"]);
    assert!(shown.contains(&format!("OBJ {}:6:", obj.display())), "{shown}");
}

#[test]
fn mismatched_deformation_topology() {
    invalid_marked("topology_triangles.toml", &["deformation key 1", "topo_b.obj", "triangle 0"]);
    invalid_marked("topology_vertices.toml", &["deformation key 2", "topo_c.obj", "5 vertices instead of 4"]);
}

#[test]
fn shutter_closing_before_opening() {
    invalid_marked("close_before_open.toml", &["closes (0.5) before it opens (1)"]);
}

#[test]
fn zero_and_absurd_resolution() {
    invalid_marked("zero_resolution.toml", &["render.width", "at least 1"]);
    invalid_marked("huge_resolution.toml", &["900000000 pixels", "GiB"]);
    invalid("valid.toml", &set(&[("render.width", "40000")]), None, &["--set render.width=40000", "at most 32768"]);
}

#[test]
fn nan_in_text_and_via_set() {
    invalid_marked("nan.toml", &["finite"]);
    invalid(
        "valid.toml",
        &set(&[("camera.position", "[0, nan, 4]")]),
        None,
        &["--set camera.position=[0, nan, 4]", "finite"],
    );
    invalid("valid.toml", &set(&[("objects.0.shape.quad.size", "[inf, 1]")]), None, &["--set", "finite"]);
}

#[test]
fn unsorted_keys() {
    invalid_marked("unsorted_keys.toml", &["objects.0.keys.1.time", "sorted", "0.25 follows 0.5"]);
}

#[test]
fn too_many_motion_keys_names_the_object() {
    invalid_marked("too_many_keys.toml", &["spinner", "140", "129"]);
    invalid(
        "valid.toml",
        &set(&[("objects.0.motion_segments", "200")]),
        None,
        &["--set objects.0.motion_segments=200", "at most 128"],
    );
}

#[test]
fn unknown_material() {
    invalid_marked("unknown_material.toml", &["unknown material `blue`", "red"]);
}

#[test]
fn missing_texture_names_the_file() {
    let shown = invalid_marked("missing_texture.toml", &["texture", "cannot open"]);
    assert!(shown.contains(&fixture("no_such_texture.png").display().to_string()), "{shown}");
}

#[test]
fn bad_overrides_name_the_set_key() {
    invalid("valid.toml", &set(&[("render.spp", "0")]), None, &["--set render.spp=0", "at least 1"]);
    invalid("valid.toml", &set(&[("render.spp", "lots")]), None, &["--set render.spp=lots", "invalid type"]);
    invalid("valid.toml", &set(&[("render.method", "magic")]), None, &["--set render.method=magic", "unknown variant"]);
    invalid("valid.toml", &set(&[("render.bogus", "1")]), None, &["--set render.bogus=1", "unknown field"]);
    invalid("valid.toml", &set(&[("objects.5.name", "x")]), None, &["--set objects.5.name=x", "out of range"]);
    invalid("valid.toml", &set(&[("render.spp.deeper", "1")]), None, &["--set render.spp.deeper=1", "render.spp"]);
    invalid("valid.toml", &set(&[("shutter.close", "-1")]), None, &["--set shutter.close=-1", "closes"]);
    match load_scene(&fixture("valid.toml"), &set(&[("render..spp", "1")])) {
        Err(Error::Invalid { message, .. }) => assert!(message.contains("render..spp"), "{message}"),
        other => panic!("{other:?}"),
    }
}

#[test]
fn valid_fixture_loads() {
    let s = load_scene(&fixture("valid.toml"), &[]).unwrap();
    assert_eq!(s.settings.spp, 4);
    assert_eq!(s.objects.len(), 1);
}

mod odd_values {
    //! Odd values anywhere in a real scene give `Ok` or `Err`, never a panic, and an
    //! `Err` from an override always names it.
    use super::*;
    use proptest::prelude::*;

    const PATHS: &[&str] = &[
        "background",
        "render.width",
        "render.spp",
        "render.pixel_filter.width",
        "render.pixel_filter",
        "render.temporal_filter",
        "render.instant_time",
        "shutter.open",
        "shutter.close",
        "camera.fov",
        "camera.position",
        "camera.look_at",
        "camera.up",
        "camera.motion_segments",
        "camera.keys",
        "objects.0.shape",
        "objects.0.translate",
        "objects.0.material",
        "objects.1.shape.box.min",
        "objects.1.motion_segments",
        "objects.1.keys.0.rotate.axis",
        "objects.1.keys.1.rotate.angle",
        "objects.1.keys.1.time",
        "objects.1.scale",
        "objects.1.deform",
        "lights.0.direction",
        "lights.0.type",
        "lights.1.irradiance",
        "lights.1.color",
        "materials",
        "output.aovs",
    ];

    const VALUES: &[&str] = &[
        "0",
        "-1",
        "1e308",
        "-1e308",
        "1e-308",
        "nan",
        "-inf",
        "\"x\"",
        "[]",
        "[0, 0, 0]",
        "[1e308, -1e308, 1e308]",
        "{}",
        "true",
        "4294967295",
        "128",
        "129",
        "{ quad = { size = [0, 0] } }",
        "{ sphere = { radius = 1e-300, rings = 2, sectors = 3 } }",
        "{ box = { min = [0, 0, 0], max = [0, 0, 0] } }",
        "{ mesh = \"/dev/null\" }",
        "{ curve = [[0, 0], [1, 0]] }",
        "[{ time = 0, mesh = \"../deform/pose0.obj\" }]",
        "[{ time = 0, position = [0, 0, 4] }, { time = 1, position = [0, 0, 4], look_at = [0, 0, 4] }]",
        "{ type = \"mitchell\" }",
        "{ albedo = { texture = \"missing.png\" } }",
        "[\"Z\", \"nope\"]",
    ];

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(
            std::env::var("STAA_PROPTEST_CASES").ok().and_then(|s| s.parse().ok()).unwrap_or(256)))]

        #[test]
        fn never_panics(picks in proptest::collection::vec((0..PATHS.len(), 0..VALUES.len()), 1..4)) {
            let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenes/door_swing.toml");
            let sets: Vec<(String, String)> =
                picks.iter().map(|&(p, v)| (PATHS[p].to_string(), VALUES[v].to_string())).collect();
            match load_scene(&path, &sets) {
                Ok(s) => {
                    for o in &s.objects {
                        prop_assert!(o.mesh.keys().iter().flatten().all(|p| p.is_finite()));
                        prop_assert!(o.mesh.keys().len() <= 129);
                    }
                }
                Err(Error::Invalid { at, message }) => {
                    // Either a line in the file, or the override is named.
                    let line = at.as_ref().and_then(|l| l.line);
                    prop_assert!(line.is_some() || message.contains("--set"), "{:?}: {}", at, message);
                }
                Err(other) => prop_assert!(false, "unexpected {:?}", other),
            }
        }
    }
}
