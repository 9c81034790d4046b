//! glTF assets as scenes, end to end through the `staa` binary: `staa render
//! scene.glb`, a TOML scene with `[include]`, an object with a glTF `shape`; each
//! image equals, bit for bit, the image of the same scene written in TOML (generated
//! here, both of them); bad glTF is exit 2 with no output file.

use serde_json::json;
use staa::output::read_exr;
use staa::scene::gltf::build::Builder;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn staa() -> Command {
    Command::new(env!("CARGO_BIN_EXE_staa"))
}

/// A quad of `shapes::quad(2, 2)`'s vertices, triangles and uvs (glTF's `v` down).
fn quad(b: &mut Builder, material: usize) -> usize {
    let m = b.triangles(
        &[[-1.0, -1.0, 0.0], [1.0, -1.0, 0.0], [1.0, 1.0, 0.0], [-1.0, 1.0, 0.0]],
        None,
        &[0, 1, 2, 0, 2, 3],
        Some(material),
    );
    let uv = b.floats("VEC2", &[0.0, 1.0, 1.0, 1.0, 1.0, 0.0, 0.0, 0.0]);
    b.json["meshes"][m]["primitives"][0]["attributes"]["TEXCOORD_0"] = json!(uv);
    m
}

/// The scene both ways: a camera, a static floor with a specular lobe, a quad
/// sliding in x (glTF seconds 0 → 1 = scene frames 0 → 32 at 32 fps), a point
/// light and a sun. Values are chosen so that both formats give the same numbers
/// (dyadic times, axis-aligned frames).
fn scene_glb() -> Builder {
    let mut b = Builder::new();
    b.uses_extension("KHR_lights_punctual", false);
    b.uses_extension("KHR_materials_specular", false);
    let red = b.push(
        "materials",
        json!({ "name": "red", "pbrMetallicRoughness": { "baseColorFactor": [0.8, 0.3, 0.2, 1.0], "metallicFactor": 0.0 },
                "extensions": { "KHR_materials_specular": { "specularFactor": 0.0 } } }),
    );
    let shiny = b.push(
        "materials",
        json!({ "name": "shiny", "pbrMetallicRoughness": { "baseColorFactor": [0.5, 0.5, 0.75, 1.0], "metallicFactor": 0.0, "roughnessFactor": 0.5 } }),
    );
    let floor_mesh = quad(&mut b, shiny);
    let mover_mesh = quad(&mut b, red);
    b.push("cameras", json!({ "type": "perspective", "perspective": { "yfov": 0.75, "znear": 0.1 } }));
    b.json.insert(
        "extensions".into(),
        json!({ "KHR_lights_punctual": { "lights": [
            { "type": "point", "intensity": 10.0, "color": [1.0, 0.875, 0.75] },
            { "type": "directional", "intensity": 0.5 }
        ] } }),
    );
    let cam = b.push("nodes", json!({ "name": "Cam", "camera": 0, "translation": [0.0, 0.5, 4.0] }));
    let floor = b.push("nodes", json!({ "name": "Floor", "mesh": floor_mesh, "translation": [0.0, 0.0, -2.0], "scale": [2.0, 2.0, 1.0] }));
    let mover = b.push("nodes", json!({ "name": "Mover", "mesh": mover_mesh, "translation": [-1.0, 0.0, -1.0], "scale": [0.5, 0.5, 1.0] }));
    let bulb = b.push("nodes", json!({ "name": "Bulb", "translation": [1.0, 2.0, 1.0], "extensions": { "KHR_lights_punctual": { "light": 0 } } }));
    let sun = b.push("nodes", json!({ "name": "Sun", "extensions": { "KHR_lights_punctual": { "light": 1 } } }));
    b.animation("slide", &[(mover, "translation", "LINEAR", &[0.0, 1.0], &[-1.0, 0.0, -1.0, 1.0, 0.0, -1.0])]);
    b.scene(&[cam, floor, mover, bulb, sun]);
    b
}

/// The same scene in TOML, objects and lights in the asset's order.
fn scene_toml(render: &str) -> String {
    let fov = (0.75f32 as f64).to_degrees();
    format!(
        "{render}\n[camera]\nfov = {fov:?}\nposition = [0, 0.5, 4]\nlook_at = [0, 0.5, 3]\n\
         [[objects]]\nname = \"Floor\"\nshape = {{ quad = {{ size = [2, 2] }} }}\ntranslate = [0, 0, -2]\nscale = [2, 2, 1]\n\
         material = {{ albedo = [0.5, 0.5, 0.75], specular = {{ color = 0.04, exponent = 30 }} }}\n\
         [[objects]]\nname = \"Mover\"\nshape = {{ quad = {{ size = [2, 2] }} }}\nscale = [0.5, 0.5, 1]\n\
         material = {{ albedo = [0.8, 0.3, 0.2] }}\n\
         [[objects.keys]]\ntime = 0\ntranslate = [-1, 0, -1]\n[[objects.keys]]\ntime = 32\ntranslate = [1, 0, -1]\n\
         [[lights]]\nname = \"Bulb\"\ntype = \"point\"\nposition = [1, 2, 1]\nintensity = 10\ncolor = [1, 0.875, 0.75]\n\
         [[lights]]\nname = \"Sun\"\ntype = \"sun\"\ndirection = [0, 0, 1]\nirradiance = 0.5\n"
    )
}

fn run(cmd: &mut Command) -> Output {
    let o = cmd.output().expect("run staa");
    assert!(!String::from_utf8_lossy(&o.stderr).contains("panicked"), "{}", String::from_utf8_lossy(&o.stderr));
    o
}

/// Renders `scene` to `out` with `extra` arguments; must succeed.
fn render(scene: &Path, out: &Path, extra: &[&str]) {
    let o = run(staa().arg("render").arg(scene).arg("-o").arg(out).args(["--res", "48x32", "--quiet"]).args(extra));
    assert!(o.status.success(), "{}: {}", scene.display(), String::from_utf8_lossy(&o.stderr));
}

/// Every channel of two EXR files, bit for bit (names and order too).
fn assert_same_pixels(a: &Path, b: &Path) {
    let (ia, ib) = (read_exr(a).unwrap(), read_exr(b).unwrap());
    assert_eq!((ia.width, ia.height), (ib.width, ib.height));
    let names = |i: &staa::output::Image| i.channels.iter().map(|c| c.name.clone()).collect::<Vec<_>>();
    assert_eq!(names(&ia), names(&ib));
    for (ca, cb) in ia.channels.iter().zip(&ib.channels) {
        let bits = |c: &staa::output::Channel| c.data.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
        let differ = bits(ca).iter().zip(bits(cb)).filter(|(x, y)| **x != *y).count();
        assert_eq!(differ, 0, "channel {}: {differ} pixels differ between {} and {}", ca.name, a.display(), b.display());
    }
    // Not an empty picture: the mover and the lit floor are there.
    let r = &ia.channels.iter().find(|c| c.name == "R").unwrap().data;
    assert!(r.iter().any(|&v| v > 0.05), "the image is dark");
}

fn write(dir: &Path, name: &str, bytes: &[u8]) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, bytes).unwrap();
    p
}

const SETTINGS: &str = "[render]\nfps = 32\nframe = 8\nvisibility_samples = 2\nshading_samples = 2\n";

#[test]
fn a_glb_renders_as_the_same_scene_in_toml_bit_for_bit() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let glb = write(d, "scene.glb", &scene_glb().to_glb());
    let toml = write(d, "scene.toml", scene_toml(SETTINGS).as_bytes());
    let set = ["--set", "render.fps=32", "--set", "render.frame=8", "--set", "render.visibility_samples=2", "--set", "render.shading_samples=2"];
    render(&toml, &d.join("toml.exr"), &[]);
    render(&glb, &d.join("glb.exr"), &set);
    assert_same_pixels(&d.join("toml.exr"), &d.join("glb.exr"));

    // An embedded .gltf, included by a TOML scene that keeps the render settings.
    write(d, "scene.gltf", scene_glb().to_gltf_embedded().as_bytes());
    let inc = write(d, "inc.toml", format!("{SETTINGS}[include]\nfile = \"scene.gltf\"\n").as_bytes());
    render(&inc, &d.join("inc.exr"), &[]);
    assert_same_pixels(&d.join("toml.exr"), &d.join("inc.exr"));

    // --frames and the shutter through --set, on the .glb and on the TOML alike.
    let frames = ["--frames", "4,20", "--set", "shutter.open=-0.5", "--set", "shutter.close=0.5"];
    render(&toml, &d.join("t.####.exr"), &frames);
    render(&glb, &d.join("g.####.exr"), &[&set[..], &frames[..]].concat());
    for f in ["0004", "0020"] {
        assert_same_pixels(&d.join(format!("t.{f}.exr")), &d.join(format!("g.{f}.exr")));
    }
    // The slide moved between the frames: the images differ.
    let r = |p: &str| read_exr(&d.join(p)).unwrap().channels.into_iter().find(|c| c.name == "R").unwrap().data;
    assert_ne!(r("g.0004.exr"), r("g.0020.exr"));
}

#[test]
fn objects_take_one_node_of_an_asset() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    write(d, "scene.glb", &scene_glb().to_glb());
    // The TOML scene with its mover taken from the asset (material included).
    let full = scene_toml(SETTINGS);
    let start = full.find("[[objects]]\nname = \"Mover\"").unwrap();
    let end = full.find("[[lights]]").unwrap();
    let with_node = format!(
        "{}[[objects]]\nname = \"Mover\"\nshape = {{ gltf = \"scene.glb\", node = \"Mover\" }}\n{}",
        &full[..start],
        &full[end..]
    );
    let a = write(d, "a.toml", full.as_bytes());
    let b = write(d, "b.toml", with_node.as_bytes());
    render(&a, &d.join("a.exr"), &[]);
    render(&b, &d.join("b.exr"), &[]);
    assert_same_pixels(&d.join("a.exr"), &d.join("b.exr"));

    // A node that is not there, and an asset with several mesh nodes without a name.
    let bad = with_node.replace("node = \"Mover\"", "node = \"Nope\"");
    let e = fails(&write(d, "c.toml", bad.as_bytes()), d);
    assert!(e.contains("c.toml:") && e.contains("no mesh node called `Nope`") && e.contains("`Mover`"), "{e}");
    let bad = with_node.replace(", node = \"Mover\"", "");
    let e = fails(&write(d, "e.toml", bad.as_bytes()), d);
    assert!(e.contains("several mesh nodes"), "{e}");
}

/// Runs `staa render scene` into an empty folder: exit 2, no file left, stderr.
fn fails(scene: &Path, d: &Path) -> String {
    let out = tempfile::tempdir_in(d).unwrap();
    let o = run(staa().arg("render").arg(scene).arg("-o").arg(out.path().join("o.exr")).args(["--res", "8x8", "--quiet"]));
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert_eq!(std::fs::read_dir(out.path()).unwrap().count(), 0, "output left behind");
    err
}

#[test]
fn bad_gltf_is_exit_2_with_a_clear_message() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let glb = scene_glb().to_glb();
    // Truncated binary chunk.
    let e = fails(&write(d, "cut.glb", &glb[..glb.len() - 7]), d);
    assert!(e.contains("cut.glb"), "{e}");
    // An unknown required extension, named.
    let mut b = scene_glb();
    b.uses_extension("EXT_meshopt_compression", true);
    let e = fails(&write(d, "ext.glb", &b.to_glb()), d);
    assert!(e.contains("EXT_meshopt_compression"), "{e}");
    // A NaN keyframe.
    let mut b = scene_glb();
    let n = b.json["nodes"].as_array().unwrap().len();
    b.animation("bad", &[(n - 1, "translation", "LINEAR", &[0.0, f32::NAN], &[0.0; 6])]);
    let e = fails(&write(d, "nan.glb", &b.to_glb()), d);
    assert!(e.contains("nan.glb"), "{e}");
    // Cyclic nodes.
    let mut b = scene_glb();
    b.json["nodes"][1]["children"] = json!([2]);
    b.json["nodes"][2]["children"] = json!([1]);
    let e = fails(&write(d, "cycle.glb", &b.to_glb()), d);
    assert!(e.contains("cycle.glb"), "{e}");
    // A TOML [camera] next to the included camera; a bad render.fps.
    write(d, "scene.glb", &glb);
    let e = fails(&write(d, "cam.toml", b"[include]\nfile = \"scene.glb\"\n[camera]\nfov = 30\n"), d);
    assert!(e.contains("cam.toml:4:") && e.contains("use_camera = false"), "{e}");
    let e = fails(&write(d, "fps.toml", b"[render]\nfps = 0\n[include]\nfile = \"scene.glb\"\n"), d);
    assert!(e.contains("fps.toml:2:") && e.contains("render.fps"), "{e}");
    // A missing asset names the scene line and the file.
    let e = fails(&write(d, "gone.toml", b"[include]\nfile = \"gone.glb\"\n"), d);
    assert!(e.contains("gone.toml:2:") && e.contains("gone.glb"), "{e}");
}

/// A `.glb` loaded as a scene: each node's render-space keys are the asset
/// evaluated at the key's glTF time (`τ = scene time / fps`), rigid or deforming;
/// the key count follows the motion; lights and camera map as documented.
#[test]
fn baked_keys_follow_the_asset_at_each_key_time() {
    use staa::scene::gltf::{Asset, LoadOptions};
    use staa::scene::{LightKind, Overrides, SceneDescription};
    let mut b = Builder::new();
    b.uses_extension("KHR_lights_punctual", false);
    let spin_mesh = quad(&mut b, 0);
    b.push("materials", json!({ "name": "m" }));
    // A morphing triangle: target 0 lifts vertex 2.
    let pos = b.floats("VEC3", &[-1.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0]);
    let delta = b.floats("VEC3", &[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.5]);
    let blob_mesh = b.push("meshes", json!({ "primitives": [{ "attributes": { "POSITION": pos }, "targets": [{ "POSITION": delta }] }], "weights": [0.0] }));
    b.push("cameras", json!({ "type": "perspective", "perspective": { "yfov": 0.5, "znear": 0.1 } }));
    b.json.insert(
        "extensions".into(),
        json!({ "KHR_lights_punctual": { "lights": [
            { "type": "spot", "intensity": 4.0, "color": [1.0, 0.5, 0.25], "spot": { "innerConeAngle": 0.25, "outerConeAngle": 0.5 } },
            { "type": "directional", "intensity": 3.0 }
        ] } }),
    );
    let cam = b.push("nodes", json!({ "name": "Cam", "camera": 0, "translation": [0.0, 0.0, 5.0] }));
    let spin = b.push("nodes", json!({ "name": "Spin", "mesh": spin_mesh, "translation": [-1.5, 0.0, 0.0] }));
    let blob = b.push("nodes", json!({ "name": "Blob", "mesh": blob_mesh, "translation": [1.5, 0.0, 0.0] }));
    let s = std::f32::consts::FRAC_1_SQRT_2;
    let spot = b.push("nodes", json!({ "name": "Spot", "translation": [0.0, 3.0, 0.0], "rotation": [-s, 0.0, 0.0, s], "extensions": { "KHR_lights_punctual": { "light": 0 } } }));
    let sun = b.push("nodes", json!({ "name": "Sun", "extensions": { "KHR_lights_punctual": { "light": 1 } } }));
    b.animation("go", &[
        (spin, "rotation", "LINEAR", &[0.0, 1.0], &[0.0, 0.0, 0.0, 1.0, 0.0, 1.0, 0.0, 0.0]),
        (blob, "weights", "LINEAR", &[0.0, 1.0], &[0.0, 1.0]),
    ]);
    b.scene(&[cam, spin, blob, spot, sun]);
    let dir = tempfile::tempdir().unwrap();
    let path = write(dir.path(), "a.glb", &b.to_glb());
    let set = vec![("shutter.close".to_string(), "24".to_string())];
    let scene = SceneDescription::load(&path, &Overrides::set(&set)).unwrap().bake(None).unwrap();
    let asset = Asset::load(&path, &LoadOptions::default()).unwrap();

    assert_eq!(scene.objects.iter().map(|o| o.name.as_str()).collect::<Vec<_>>(), ["Spin", "Blob"]);
    assert_eq!(scene.camera.fov_y, 0.5);
    for (o, node) in scene.objects.iter().zip([spin, blob]) {
        let m = &o.mesh;
        let k = m.segments();
        // 180° needs several segments; the linear morph is exact with one.
        if node == spin {
            assert!(k >= 8 && k.is_power_of_two(), "spin: {k} segments");
        } else {
            assert_eq!(k, 1, "blob");
        }
        for key in 0..=k {
            let tau = key as f64 / k as f64; // scene time 24 · t at 24 fps
            let want = asset.primitive_at(&asset.pose(tau), node, 0).unwrap().positions;
            for (v, w) in want.iter().enumerate() {
                let w = (*w - glam::DVec3::new(0.0, 0.0, 5.0)).as_vec3();
                assert!((m.keys()[key as usize][v] - w).abs().max_element() < 1e-5, "{} key {key} vertex {v}", o.name);
            }
        }
    }
    // Spot: cones; intensity × colour in W/sr; axis = the node's −Z (turned to −Y).
    let l = &scene.lights[0];
    assert_eq!(l.kind, LightKind::Spot { cos_half_angle: (0.5f64).cos() as f32, cos_inner: (0.25f64).cos() as f32 });
    assert_eq!(l.keys[0].intensity, glam::Vec3::new(4.0, 2.0, 1.0));
    assert!((l.keys[0].direction - glam::Vec3::NEG_Y).length() < 1e-6);
    assert!((l.keys[0].position - glam::Vec3::new(0.0, 3.0, -5.0)).length() < 1e-6);
    // Sun: irradiance = intensity; direction towards it = the node's +Z.
    let l = &scene.lights[1];
    assert_eq!(l.kind, LightKind::Sun);
    assert_eq!((l.keys[0].intensity, l.keys[0].direction), (glam::Vec3::splat(3.0), glam::Vec3::Z));
}

/// `scenes/turntable.glb` is what `cargo run --example gltf_sample` writes, and it
/// renders (animated: frames differ; the camera's dolly included).
#[test]
fn the_shipped_sample_scene_is_the_generated_one() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let shipped = std::fs::read(root.join("scenes/turntable.glb")).unwrap();
    assert!(
        shipped == staa::scene::gltf::build::sample_scene().to_glb(),
        "scenes/turntable.glb is stale: cargo run --release --example gltf_sample -- scenes/turntable.glb"
    );
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    render(&root.join("scenes/turntable.glb"), &d.join("t.####.exr"), &["--frames", "6,30"]);
    let r = |p: &str| read_exr(&d.join(p)).unwrap().channels.into_iter().find(|c| c.name == "R").unwrap().data;
    assert_ne!(r("t.0006.exr"), r("t.0030.exr"));
}
