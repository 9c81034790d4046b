//! What the fuzz targets run, shared with `tests/fuzz_regressions.rs` (which includes
//! this file with `#[path]`), so a committed corpus or crash file replays through
//! exactly the code the fuzzer ran.
//!
//! Both functions panic only when staa breaks a promise: a panic inside the loader,
//! an error that does not name the scene file (and a line inside it, when it gives
//! one) or the `--set` override, or a loaded scene that violates the render-space
//! invariants the renderer relies on. Errors themselves are fine.
//!
//! Input formats (seeds in `fuzz/corpus/<target>/`):
//!
//! * `scene_parse`: a scene text. Lines `#--set KEY=VALUE` (TOML comments, so the
//!   text stays valid) are also passed as `--set` overrides.
//! * `scene_load`: the same, then optional sections, each starting with a line
//!   `#--- obj` (written as `m0.obj`, `m1.obj`, ..., at most 4) or `#--- png`
//!   (written as `t.png`, raw bytes). The scene is written as `scene.toml` next to
//!   them and loaded from disk with `load_scene`, so file reading, UTF-8 checks,
//!   OBJ parsing, deformation topology checks and PNG decoding all run. Inputs that
//!   reference a file outside that folder (a name containing `/` or `\`) are
//!   skipped: the fuzzer must not read the machine's files.
//! * `gltf_load`: a `.glb` file (input starting with `glTF`) or a `.gltf` text,
//!   written as `asset.glb` / `asset.gltf` into the folder and loaded with
//!   `staa::scene::gltf::Asset::load`; an asset that loads is evaluated (pose,
//!   primitives, camera, lights, motion keys at a few times), then loaded as
//!   `staa render asset.glb` loads it and baked at two frames. Inputs whose buffer or
//!   image URIs name a file outside the folder (a `/`, `\`, `%` or `:` in a URI that
//!   is not a `data:` URI) are skipped.

#![allow(dead_code)]

use staa::error::Location;
use staa::scene::material::{AlbedoSpec, MaterialRef, MaterialSpec};
use staa::scene::gltf::{Asset, KeyRule, LoadOptions};
use staa::scene::object::ShapeSpec;
use staa::scene::parse::{read_document, SceneFile};
use staa::scene::settings::{MAX_PIXELS, MAX_RESOLUTION};
use staa::geometry::MAX_TIME_STEPS;
use staa::scene::{load_scene, LightKind, Overrides, Scene, SceneDescription};
use staa::Error;
use std::path::Path;

/// The `#--set KEY=VALUE` lines of `text`, as `load_scene` takes them.
pub fn overrides_of(text: &str) -> Vec<(String, String)> {
    text.lines()
        .filter_map(|l| l.strip_prefix("#--set "))
        .filter_map(|kv| kv.split_once('='))
        .map(|(k, v)| (k.trim().to_string(), v.trim().to_string()))
        .filter(|(k, _)| !k.is_empty())
        .take(8)
        .collect()
}

/// Checks that an error from loading `file` says where it comes from.
fn check_error(file: &Path, text: &str, e: &Error) {
    match e {
        Error::Invalid { at, message } => {
            assert!(!message.trim().is_empty(), "empty message");
            match at {
                Some(Location { file: f, line }) => {
                    assert_eq!(f, file, "error names another file: {e}");
                    if let Some(l) = line {
                        // `lines()` drops a trailing newline; an error at the very end
                        // may name the (empty) line after the last one.
                        let lines = text.lines().count().max(1);
                        assert!(*l >= 1 && *l <= lines + 1, "line {l} of a {lines}-line file: {e}");
                    }
                }
                None => assert!(message.contains("--set"), "no location and no override named: {e}"),
            }
        }
        other => panic!("unexpected error kind for input from a file: {other:?}"),
    }
}

/// Fuzz target `scene_parse`: syntax, types, `--set` overrides, error locations.
pub fn scene_parse(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else { return };
    let file = Path::new("/fuzz/scene.toml");
    let overrides = overrides_of(text);
    if let Err(e) = read_document(file, text, &overrides) {
        check_error(file, text, &e);
    }
}

/// The parts of a `scene_load` input.
pub struct LoadInput<'a> {
    pub scene: &'a [u8],
    pub objs: Vec<&'a [u8]>,
    pub png: Option<&'a [u8]>,
}

/// Splits a `scene_load` input at its `#--- obj` / `#--- png` lines.
pub fn split_load_input(data: &[u8]) -> LoadInput<'_> {
    const OBJ: &[u8] = b"\n#--- obj\n";
    const PNG: &[u8] = b"\n#--- png\n";
    let find = |from: usize| -> Option<(usize, bool)> {
        let hay = &data[from..];
        let o = hay.windows(OBJ.len()).position(|w| w == OBJ);
        let p = hay.windows(PNG.len()).position(|w| w == PNG);
        match (o, p) {
            (Some(o), Some(p)) => Some(if o < p { (from + o, true) } else { (from + p, false) }),
            (Some(o), None) => Some((from + o, true)),
            (None, Some(p)) => Some((from + p, false)),
            (None, None) => None,
        }
    };
    let mut input = LoadInput { scene: data, objs: Vec::new(), png: None };
    let Some((mut at, mut is_obj)) = find(0) else { return input };
    input.scene = &data[..at + 1];
    loop {
        let start = at + OBJ.len();
        let next = if is_obj { find(start) } else { None };
        let end = next.map_or(data.len(), |(n, _)| n + 1);
        let part = &data[start..end.max(start)];
        if is_obj {
            if input.objs.len() < 4 {
                input.objs.push(part);
            }
        } else {
            // The PNG is binary: it runs to the end of the input.
            input.png = Some(&data[start..]);
            break;
        }
        match next {
            Some((n, o)) => (at, is_obj) = (n, o),
            None => break,
        }
    }
    input
}

/// Every file name a scene document reads (meshes, textures).
fn referenced_files(doc: &SceneFile) -> Vec<String> {
    let mut out = Vec::new();
    let material = |m: &MaterialSpec, out: &mut Vec<String>| {
        if let Some(AlbedoSpec::Texture(t, _)) = &m.albedo {
            out.push(t.clone());
        }
    };
    for m in doc.materials.values() {
        material(m, &mut out);
    }
    for o in &doc.objects {
        if let Some(ShapeSpec::Mesh(m)) = &o.shape {
            out.push(m.clone());
        }
        for d in o.deform.iter().flatten() {
            out.push(d.mesh.clone());
        }
        if let Some(MaterialRef::Inline(m)) = &o.material {
            material(m, &mut out);
        }
    }
    out
}

/// Fuzz target `scene_load`: the whole loader with OBJ and PNG files, in `dir`
/// (an empty folder the caller owns; its files are overwritten).
pub fn scene_load(data: &[u8], dir: &Path) {
    let input = split_load_input(data);
    let text = String::from_utf8_lossy(input.scene);
    let overrides = overrides_of(&text);
    let scene_path = dir.join("scene.toml");

    // Stay inside `dir`.
    if let Ok((doc, _)) = read_document(&scene_path, &text, &overrides) {
        if referenced_files(&doc).iter().any(|f| f.contains('/') || f.contains('\\')) {
            return;
        }
    }

    // The OBJ reader alone, on every OBJ part.
    for obj in &input.objs {
        check_obj(&String::from_utf8_lossy(obj));
    }

    let write = |name: &str, bytes: &[u8]| std::fs::write(dir.join(name), bytes).expect("write fuzz file");
    write("scene.toml", input.scene);
    for i in 0..4 {
        let name = format!("m{i}.obj");
        match input.objs.get(i) {
            Some(b) => write(&name, b),
            None => {
                let _ = std::fs::remove_file(dir.join(&name));
            }
        }
    }
    match input.png {
        Some(b) => write("t.png", b),
        None => {
            let _ = std::fs::remove_file(dir.join("t.png"));
        }
    }

    match load_scene(&scene_path, &overrides) {
        Ok(scene) => check_scene(&scene),
        Err(e) => check_error(&scene_path, &String::from_utf8_lossy(input.scene), &e),
    }
}

/// What the renderer relies on in an OBJ mesh.
pub fn check_obj(text: &str) {
    match staa::scene::obj::parse_obj(text) {
        Ok(m) => {
            let n = m.positions.len();
            assert!(!m.triangles.is_empty(), "a mesh without triangles");
            assert!(m.triangles.iter().flatten().all(|&i| (i as usize) < n), "index out of range");
            assert!(m.positions.iter().all(|p| p.is_finite()), "non-finite position");
            if let Some(uv) = &m.uvs {
                assert_eq!(uv.len(), n);
            }
            if let Some(nr) = &m.normals {
                assert_eq!(nr.len(), n);
                assert!(nr.iter().all(|v| v.is_finite()), "non-finite normal");
            }
        }
        Err(e) => {
            assert!(!e.message.is_empty());
            if let Some(l) = e.line {
                assert!(l >= 1 && l <= text.lines().count().max(1), "OBJ line {l} out of range");
            }
        }
    }
}

/// The render-space invariants of a loaded scene (DESIGN.md §1).
pub fn check_scene(s: &Scene) {
    let r = &s.settings;
    assert!(r.width >= 1 && r.height >= 1 && r.width <= MAX_RESOLUTION && r.height <= MAX_RESOLUTION);
    assert!(r.width as u64 * r.height as u64 <= MAX_PIXELS);
    assert!(r.spp >= 1 && r.visibility_samples >= 1 && r.shading_samples >= 1 && r.tile_size >= 1);
    assert!(r.pixel_filter.width > 0.0 && r.pixel_filter.width.is_finite());
    assert!((0.0..=1.0).contains(&r.instant_time));
    let fov = s.camera.fov_y as f64;
    let tan = (fov * 0.5).tan();
    assert!(fov > 0.0 && tan > 0.0 && tan.is_finite(), "camera fov_y {fov} gives tan(fov/2) = {tan}");
    assert!(s.shutter.close >= s.shutter.open && (s.shutter.close - s.shutter.open).is_finite());
    assert!(s.background.is_finite() && s.background.min_element() >= 0.0);
    for o in &s.objects {
        let m = &o.mesh;
        let nv = m.rest().len();
        assert!(!m.keys().is_empty() && m.keys().len() <= MAX_TIME_STEPS, "{}: {} keys", o.name, m.keys().len());
        assert!(m.keys().iter().all(|k| k.len() == nv));
        assert!(m.keys().iter().flatten().all(|p| p.is_finite()), "{}: non-finite position", o.name);
        assert!(m.rest().iter().all(|p| p.is_finite()));
        assert!(m.triangles().iter().flatten().all(|&i| (i as usize) < nv), "{}: index out of range", o.name);
        if let Some(ns) = &m.normals() {
            assert_eq!(ns.len(), m.keys().len());
            assert!(ns.iter().all(|k| k.len() == nv));
            assert!(ns.iter().flatten().all(|n| n.is_finite()), "{}: non-finite normal", o.name);
        }
        if let Some(uv) = &m.uvs() {
            assert_eq!(uv.len(), nv);
        }
    }
    for l in &s.lights {
        assert!(!l.keys.is_empty() && l.keys.len() <= MAX_TIME_STEPS, "{}: {} keys", l.name, l.keys.len());
        for k in &l.keys {
            assert!(k.position.is_finite() && k.direction.is_finite() && k.intensity.is_finite(), "{}", l.name);
            assert!(k.intensity.min_element() >= 0.0);
            if !matches!(l.kind, LightKind::Point) {
                assert!((k.direction.length() - 1.0).abs() < 1e-3, "{}: direction {}", l.name, k.direction);
            }
        }
        if let LightKind::Spot { cos_half_angle, .. } = l.kind {
            assert!((-1.0..=1.0).contains(&cos_half_angle));
        }
    }
}

// ---------------------------------------------------------------------------
// glTF

/// The JSON text of a `gltf_load` input (the JSON chunk of a `.glb`), leniently cut.
fn gltf_json(data: &[u8]) -> &[u8] {
    if data.starts_with(b"glTF") {
        let len = data.get(12..16).map_or(0, |b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as usize);
        &data[20.min(data.len())..(20usize.saturating_add(len)).min(data.len())]
    } else {
        data.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(data)
    }
}

/// Whether the asset names (or might name) a file outside its folder.
fn gltf_reaches_out(data: &[u8]) -> bool {
    let json = gltf_json(data);
    let Ok(v) = serde_json::from_slice::<serde_json::Value>(json) else {
        // Unparsable for serde_json is unparsable for the loader; to be safe, only
        // when it names no URI at all.
        return json.windows(3).any(|w| w == b"uri");
    };
    let outside = |u: &serde_json::Value| match u.as_str() {
        Some(s) => !s.starts_with("data:") && s.contains(['/', '\\', '%', ':']),
        None => false,
    };
    ["buffers", "images"].iter().any(|k| {
        v.get(k).and_then(|a| a.as_array()).is_some_and(|a| a.iter().any(|e| e.get("uri").is_some_and(outside)))
    })
}

/// An error from loading or evaluating the asset at `file` says where it comes from.
fn check_gltf_error(file: &Path, text_lines: usize, e: &Error) {
    match e {
        Error::Invalid { at: Some(Location { file: f, line }), message } => {
            assert!(!message.trim().is_empty(), "empty message");
            assert_eq!(f, file, "error names another file: {e}");
            if let Some(l) = line {
                assert!(*l >= 1 && *l <= text_lines + 1, "line {l} of a {text_lines}-line file: {e}");
            }
        }
        Error::NotSupported(m) => assert!(m.starts_with(&file.display().to_string()), "no file named: {e}"),
        other => panic!("unexpected error kind for a glTF file: {other:?}"),
    }
}

/// Fuzz target `gltf_load`: the glTF loader from disk, then evaluation of what loads.
pub fn gltf_load(data: &[u8], dir: &Path) {
    if gltf_reaches_out(data) {
        return;
    }
    let glb = data.starts_with(b"glTF");
    let path = dir.join(if glb { "asset.glb" } else { "asset.gltf" });
    std::fs::write(&path, data).expect("write fuzz file");
    let lines = if glb { 0 } else { String::from_utf8_lossy(data).lines().count().max(1) };
    match Asset::load(&path, &LoadOptions::default()) {
        Ok(a) => {
            check_asset(&a, lines);
            check_gltf_scene(&path);
        }
        Err(e) => check_gltf_error(&path, lines, &e),
    }
}

/// The asset as `staa render asset.glb` takes it (the `[include]`, then the bake of
/// two frames): anything refused is a user error (exit code 2), never a panic or an
/// internal error.
fn check_gltf_scene(path: &Path) {
    match SceneDescription::load(path, &Overrides::default()) {
        Ok(d) => {
            for frame in [0, 30] {
                match d.bake(Some(frame)) {
                    Ok(s) => check_scene(&s),
                    Err(e) => assert_eq!(e.exit_code(), 2, "frame {frame}: {e:?}"),
                }
            }
        }
        Err(e) => assert_eq!(e.exit_code(), 2, "{e:?}"),
    }
}

/// What the bake step will rely on in a loaded asset, at a few times.
pub fn check_asset(a: &Asset, lines: usize) {
    let file = a.source().to_path_buf();
    let (t0, t1) = a.time_range().unwrap_or((0.0, 0.0));
    assert!(t0.is_finite() && t1.is_finite() && t0 <= t1);
    for tau in [t0, 0.5 * (t0 + t1), t1, -1.0, 1e6] {
        let pose = a.pose(tau);
        for n in a.mesh_nodes() {
            let mesh = a.mesh(a.nodes()[n].mesh.expect("a mesh node")).expect("decoded");
            for (i, prim) in mesh.primitives.iter().enumerate() {
                let nv = prim.positions.len();
                assert!(prim.triangles.iter().flatten().all(|&v| (v as usize) < nv), "index out of range");
                match a.primitive_at(&pose, n, i) {
                    Ok(p) => {
                        assert_eq!(p.positions.len(), nv);
                        assert!(p.positions.iter().all(|x| x.is_finite()));
                        if let Some(ns) = &p.normals {
                            assert_eq!(ns.len(), nv);
                            assert!(ns.iter().all(|x| x.is_finite() && (x.length() == 0.0 || (x.length() - 1.0).abs() < 1e-6)));
                        }
                    }
                    Err(e) => check_gltf_error(&file, lines, &e),
                }
            }
        }
        match a.select_camera(None) {
            Ok(Some(n)) => match a.camera_at(&pose, n) {
                Ok(c) => {
                    assert!(c.yfov > 0.0 && c.yfov < std::f64::consts::PI);
                    let m = c.world_from_camera.matrix3;
                    assert!((m.determinant() - 1.0).abs() < 1e-6, "camera frame not a rotation: {m}");
                }
                Err(e) => check_gltf_error(&file, lines, &e),
            },
            Ok(None) => {}
            Err(e) => check_gltf_error(&file, lines, &e),
        }
        match a.lights_at(&pose) {
            Ok(ls) => {
                for l in ls {
                    assert!((l.direction.length() - 1.0).abs() < 1e-6 && l.position.is_finite());
                    assert!(l.intensity.is_finite() && l.intensity >= 0.0);
                }
            }
            Err(e) => check_gltf_error(&file, lines, &e),
        }
    }
    for n in a.scene_nodes().iter().take(4) {
        match a.motion_keys(*n, 0.0, 1.0, &KeyRule::default()) {
            Ok(k) => assert!(k.segments.is_power_of_two() && k.segments <= 128),
            Err(e) => check_gltf_error(&file, lines, &e),
        }
    }
    for m in a.materials() {
        if let Some(t) = &m.base_color_texture {
            assert_eq!(t.image.texels.len(), t.image.width as usize * t.image.height as usize);
            assert!(t.image.texels.iter().flatten().all(|x| x.is_finite()));
        }
    }
}
