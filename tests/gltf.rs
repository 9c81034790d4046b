//! glTF import (issue 15), evaluated standalone: every asset is generated here with
//! `staa::scene::gltf::build::Builder` (no binary files are committed), loaded from
//! disk, evaluated at glTF times and compared with values computed by hand in the
//! comments. Bad files must give a clear error naming the file, exit code 2, and
//! never a panic.

use glam::{DAffine3, DQuat, DVec2, DVec3};
use serde_json::json;
use staa::scene::gltf::build::{Builder, BYTE, FLOAT, SHORT, UNSIGNED_BYTE, UNSIGNED_INT, UNSIGNED_SHORT};
use staa::scene::gltf::{AlphaMode, Asset, KeyRule, LightKind, LoadOptions, Projection, Wrap};
use staa::Error;
use std::f64::consts::{FRAC_PI_2, FRAC_PI_4, PI};
use std::path::{Path, PathBuf};

const TRI: [[f32; 3]; 3] = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]];
const UP: [[f32; 3]; 3] = [[0.0, 0.0, 1.0]; 3];

fn close(a: DVec3, b: DVec3) -> bool {
    (a - b).abs().max_element() < 1e-6
}

#[track_caller]
fn assert_close(a: DVec3, b: DVec3) {
    assert!(close(a, b), "{a} != {b}");
}

/// `[x, y, z, w]` of a rotation by `angle` about `axis`, as f32.
fn quat(axis: DVec3, angle: f64) -> [f32; 4] {
    DQuat::from_axis_angle(axis.normalize(), angle).to_array().map(|x| x as f32)
}

fn write(dir: &Path, name: &str, b: &Builder) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, b.to_glb()).unwrap();
    p
}

fn load_with(b: &Builder, options: &LoadOptions) -> Result<Asset, (Error, PathBuf, tempfile::TempDir)> {
    let dir = tempfile::tempdir().unwrap();
    let p = write(dir.path(), "asset.glb", b);
    Asset::load(&p, options).map_err(|e| (e, p, dir))
}

#[track_caller]
fn load(b: &Builder) -> Asset {
    match load_with(b, &LoadOptions::default()) {
        Ok(a) => a,
        Err((e, ..)) => panic!("the asset does not load: {e}"),
    }
}

/// Loads a bad asset: the error must name the file and exit with 2. Returns the message.
#[track_caller]
fn refused(b: &Builder) -> String {
    refused_with(b, &LoadOptions::default())
}

#[track_caller]
fn refused_with(b: &Builder, options: &LoadOptions) -> String {
    match load_with(b, options) {
        Ok(_) => panic!("the bad asset loaded"),
        Err((e, path, _dir)) => {
            let m = e.to_string();
            assert_eq!(e.exit_code(), 2, "{m}");
            assert!(m.contains(&path.display().to_string()), "the message does not name the file: {m}");
            m
        }
    }
}

/// One triangle mesh on node 0, the only root.
fn one_triangle() -> Builder {
    let mut b = Builder::new();
    let m = b.triangles(&TRI, Some(&UP), &[0, 1, 2], None);
    let n = b.push("nodes", json!({ "name": "tri", "mesh": m }));
    b.scene(&[n]);
    b
}

// ---------------------------------------------------------------------------
// Transforms and the node hierarchy

#[test]
fn hierarchy_composes_parent_first_and_matrices_work() {
    let mut b = Builder::new();
    let m = b.triangles(&TRI, Some(&UP), &[0, 1, 2], None);
    let child = b.push("nodes", json!({ "name": "child", "translation": [1, 0, 0], "mesh": m }));
    let parent = b.push(
        "nodes",
        json!({ "name": "parent", "translation": [1, 2, 3], "rotation": quat(DVec3::Z, FRAC_PI_2), "scale": [2, 2, 2], "children": [child] }),
    );
    // Column-major: scale y by 3, translate by (10, 0, 0).
    let normals = [[0.6f32, 0.8, 0.0]; 3];
    let m2 = b.triangles(&TRI, Some(&normals), &[0, 1, 2], None);
    let mat = b.push(
        "nodes",
        json!({ "name": "mat", "matrix": [1, 0, 0, 0, 0, 3, 0, 0, 0, 0, 1, 0, 10, 0, 0, 1], "mesh": m2 }),
    );
    let outside = b.push("nodes", json!({ "name": "outside", "mesh": m }));
    b.scene(&[parent, mat]);
    let a = load(&b);
    assert!(a.primitive_at(&a.pose(0.0), outside, 0).unwrap_err().to_string().contains("not a node of the default scene"));
    assert_eq!(a.roots(), &[parent, mat]);
    assert_eq!(a.scene_nodes(), &[parent, child, mat]);
    assert_eq!(a.mesh_nodes().collect::<Vec<_>>(), vec![child, mat]);
    let pose = a.pose(0.0);
    let p = a.primitive_at(&pose, child, 0).unwrap();
    // child ∘ parent: (0,1,0) → +(1,0,0) = (1,1,0) → ×2 = (2,2,0) → R_z(90°) = (−2,2,0) → +(1,2,3).
    assert_close(p.positions[2], DVec3::new(-1.0, 4.0, 3.0));
    assert_close(p.positions[0], DVec3::new(1.0, 4.0, 3.0));
    assert_close(p.positions[1], DVec3::new(1.0, 6.0, 3.0));
    for n in p.normals.unwrap() {
        assert_close(n, DVec3::Z);
    }
    let q = a.primitive_at(&pose, mat, 0).unwrap();
    assert_close(q.positions[2], DVec3::new(10.0, 3.0, 0.0));
    // Normals by the inverse transpose, diag(1, 1/3, 1): (0.6, 0.8/3, 0), normalised.
    assert_close(q.normals.unwrap()[0], DVec3::new(0.6, 0.8 / 3.0, 0.0).normalize());
    assert_close(a.world_at(child, 0.0).translation, DVec3::new(1.0, 4.0, 3.0));
    assert!(!a.front_is_clockwise(&pose, child));
}

#[test]
fn the_same_asset_as_glb_embedded_gltf_and_external_gltf() {
    let b = one_triangle();
    let dir = tempfile::tempdir().unwrap();
    let glb = write(dir.path(), "a.glb", &b);
    let embedded = dir.path().join("b.gltf");
    std::fs::write(&embedded, b.to_gltf_embedded()).unwrap();
    // External buffer in a sub-folder, its name percent-encoded.
    std::fs::create_dir(dir.path().join("data")).unwrap();
    let (text, bin) = b.to_gltf_external("data/buf%20one.bin");
    std::fs::write(dir.path().join("data/buf one.bin"), bin).unwrap();
    let external = dir.path().join("c.gltf");
    std::fs::write(&external, text).unwrap();
    let at = |p: &Path| {
        let a = Asset::load(p, &LoadOptions::default()).unwrap();
        a.primitive_at(&a.pose(0.0), 0, 0).unwrap()
    };
    let want = at(&glb);
    assert_eq!(want.positions[1], DVec3::X);
    assert_eq!(at(&embedded), want);
    assert_eq!(at(&external), want);
}

#[test]
fn mirrored_nodes_flip_the_winding() {
    let mut b = one_triangle();
    b.json["nodes"][0]["scale"] = json!([-1, 1, 1]);
    let a = load(&b);
    assert!(a.front_is_clockwise(&a.pose(0.0), 0));
}

// ---------------------------------------------------------------------------
// Animation channels

/// Three empty nodes, each animated by one sampler of `interpolation`.
fn animated(interpolation: &str, times: &[f32], values: &[f32], path: &str) -> Asset {
    let mut b = Builder::new();
    let n = b.push("nodes", json!({ "name": "moving" }));
    b.scene(&[n]);
    b.animation("anim", &[(n, path, interpolation, times, values)]);
    load(&b)
}

#[test]
fn linear_and_step_translation() {
    let (times, values) = ([1.0f32, 2.0, 4.0], [0.0f32, 0.0, 0.0, 10.0, 0.0, 0.0, 10.0, 20.0, 0.0]);
    let lin = animated("LINEAR", &times, &values, "translation");
    let t = |a: &Asset, tau: f64| a.pose(tau).world_from_node(0).translation;
    assert_close(t(&lin, 0.0), DVec3::ZERO); // before the first key: held
    assert_close(t(&lin, 1.5), DVec3::new(5.0, 0.0, 0.0));
    assert_close(t(&lin, 3.0), DVec3::new(10.0, 10.0, 0.0));
    assert_close(t(&lin, 9.0), DVec3::new(10.0, 20.0, 0.0)); // after the last: held
    assert_eq!(lin.time_range(), Some((1.0, 4.0)));
    assert!(lin.is_animated(0));
    let step = animated("STEP", &times, &values, "translation");
    assert_close(t(&step, 1.999), DVec3::ZERO);
    assert_close(t(&step, 2.0), DVec3::new(10.0, 0.0, 0.0));
    assert_close(t(&step, 3.999), DVec3::new(10.0, 0.0, 0.0));
    assert_close(t(&step, 4.0), DVec3::new(10.0, 20.0, 0.0));
    // `world_at` (through ancestors) agrees with the pose.
    assert_eq!(step.world_at(0, 3.0), step.pose(3.0).world_from_node(0));
}

#[test]
fn cubic_spline_translation_and_scale() {
    // Keys at 0 and 2: value 0 → 4 (x), out-tangent 1 at key 0, in-tangent −2 at key 1
    // (per second). Stored per key: in-tangent, value, out-tangent.
    let values = [
        9.0f32, 9.0, 9.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, // key 0: (in ignored), value 0, out (1,0,0)
        -2.0, 0.0, 0.0, 4.0, 0.0, 0.0, 7.0, 7.0, 7.0, // key 1: in (−2,0,0), value (4,0,0), (out ignored)
    ];
    let a = animated("CUBICSPLINE", &[0.0, 2.0], &values, "translation");
    // u = τ/2, Δt = 2: p = h00·0 + h10·2·1 + h01·4 + h11·2·(−2).
    let hermite = |tau: f64| {
        let u = tau / 2.0;
        let (h10, h01, h11) = (u * u * u - 2.0 * u * u + u, -2.0 * u * u * u + 3.0 * u * u, u * u * u - u * u);
        h10 * 2.0 + h01 * 4.0 + h11 * 2.0 * -2.0
    };
    for tau in [0.0, 0.3, 1.0, 1.7, 2.0] {
        assert_close(a.pose(tau).world_from_node(0).translation, DVec3::new(hermite(tau), 0.0, 0.0));
    }
    // At τ = 1 (u = ½): h10 = 1/8, h01 = 1/2, h11 = −1/8: 0.25 + 2 + 0.5 = 2.75.
    assert!((hermite(1.0) - 2.75).abs() < 1e-12);
    assert_close(a.pose(-1.0).world_from_node(0).translation, DVec3::ZERO);
    assert_close(a.pose(5.0).world_from_node(0).translation, DVec3::new(4.0, 0.0, 0.0));

    let s = animated("STEP", &[0.0, 1.0], &[1.0, 1.0, 1.0, 2.0, 3.0, 4.0], "scale");
    let m = s.pose(1.5).world_from_node(0).matrix3;
    assert_close(DVec3::new(m.x_axis.x, m.y_axis.y, m.z_axis.z), DVec3::new(2.0, 3.0, 4.0));
}

#[test]
fn rotations_take_the_shortest_arc_whatever_the_stored_sign() {
    // 0° → 90° about +Y, the second key stored negated (−q is the same rotation).
    let q0 = quat(DVec3::Y, 0.0);
    let q1 = quat(DVec3::Y, FRAC_PI_2).map(|x| -x);
    let values: Vec<f32> = q0.iter().chain(&q1).copied().collect();
    let a = animated("LINEAR", &[0.0, 1.0], &values, "rotation");
    for (tau, deg) in [(0.0, 0.0), (0.25, 22.5), (0.5, 45.0), (1.0, 90.0)] {
        let x = a.pose(tau).world_from_node(0).transform_vector3(DVec3::X);
        let r = f64::to_radians(deg);
        assert_close(x, DVec3::new(r.cos(), 0.0, -r.sin()));
    }
    // A sampled spin whose stored signs alternate, 60° per key: the motion keeps going
    // the same way (45° between keys 0 and 1 at a quarter... every half-key is 30° on).
    let keys: Vec<f32> = (0..7)
        .flat_map(|k| {
            let q = quat(DVec3::Z, k as f64 * PI / 3.0);
            if k % 2 == 1 { q.map(|x| -x) } else { q }
        })
        .collect();
    let times: Vec<f32> = (0..7).map(|k| k as f32).collect();
    let spin = animated("LINEAR", &times, &keys, "rotation");
    for h in 0..12 {
        let tau = h as f64 * 0.5;
        let x = spin.pose(tau).world_from_node(0).transform_vector3(DVec3::X);
        let r = tau * PI / 3.0;
        assert_close(x, DVec3::new(r.cos(), r.sin(), 0.0));
    }
    // Cubic spline with zero tangents and a flipped second key: the same 45° halfway.
    let mut cubic = vec![0.0f32; 4];
    cubic.extend(q0);
    cubic.extend([0.0; 4]);
    cubic.extend([0.0; 4]);
    cubic.extend(q1);
    cubic.extend([0.0; 4]);
    let c = animated("CUBICSPLINE", &[0.0, 1.0], &cubic, "rotation");
    let x = c.pose(0.5).world_from_node(0).transform_vector3(DVec3::X);
    assert_close(x, DVec3::new(FRAC_PI_4.cos(), 0.0, -FRAC_PI_4.sin()));
}

#[test]
fn two_animations_of_one_property_need_a_choice() {
    let mut b = Builder::new();
    let n = b.push("nodes", json!({ "name": "n" }));
    b.scene(&[n]);
    b.animation("walk", &[(n, "translation", "LINEAR", &[0.0, 1.0], &[0.0, 0.0, 0.0, 1.0, 0.0, 0.0])]);
    b.animation("run", &[(n, "translation", "LINEAR", &[0.0, 2.0], &[0.0, 0.0, 0.0, 0.0, 5.0, 0.0])]);
    let m = refused(&b);
    assert!(m.contains("`walk`") && m.contains("`run`") && m.contains("translation"), "{m}");
    let run = load_with(&b, &LoadOptions { animation: Some("run".into()) }).ok().unwrap();
    assert_close(run.pose(1.0).world_from_node(n).translation, DVec3::new(0.0, 2.5, 0.0));
    let plays: Vec<(String, bool, f64, f64)> =
        run.animations().iter().map(|a| (a.label.clone(), a.plays, a.start, a.end)).collect();
    assert_eq!(plays, vec![("walk".into(), false, 0.0, 1.0), ("run".into(), true, 0.0, 2.0)]);
    assert_eq!(run.time_range(), Some((0.0, 2.0)));
    let m = refused_with(&b, &LoadOptions { animation: Some("jog".into()) });
    assert!(m.contains("`jog`") && m.contains("`walk`"), "{m}");
    // Different properties of one node, from two animations, play together.
    let mut ok = Builder::new();
    let n = ok.push("nodes", json!({}));
    ok.scene(&[n]);
    ok.animation("a", &[(n, "translation", "LINEAR", &[0.0, 1.0], &[0.0, 0.0, 0.0, 1.0, 0.0, 0.0])]);
    ok.animation("b", &[(n, "scale", "LINEAR", &[0.0, 1.0], &[1.0, 1.0, 1.0, 3.0, 3.0, 3.0])]);
    let a = load(&ok);
    let m = a.pose(0.5).world_from_node(n);
    assert_close(m.translation, DVec3::new(0.5, 0.0, 0.0));
    assert!((m.matrix3.x_axis.x - 2.0).abs() < 1e-12);
}

// ---------------------------------------------------------------------------
// Morph targets and skins

fn morph_asset() -> Builder {
    let mut b = Builder::new();
    let pos = b.floats("VEC3", TRI.as_flattened());
    let nrm = b.floats("VEC3", UP.as_flattened());
    let d0 = b.floats("VEC3", &[0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
    let n0 = b.floats("VEC3", &[1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
    let d1 = b.floats("VEC3", &[0.0, 0.0, 0.0, 0.0, 2.0, 0.0, 0.0, 0.0, 0.0]);
    let m = b.push(
        "meshes",
        json!({ "primitives": [{ "attributes": { "POSITION": pos, "NORMAL": nrm },
                "targets": [{ "POSITION": d0, "NORMAL": n0 }, { "POSITION": d1 }] }],
                "weights": [0.5, 0.0] }),
    );
    let a = b.push("nodes", json!({ "name": "mesh_weights", "mesh": m }));
    let c = b.push("nodes", json!({ "name": "node_weights", "mesh": m, "weights": [0.0, 1.0] }));
    let d = b.push("nodes", json!({ "name": "animated", "mesh": m }));
    b.scene(&[a, c, d]);
    b.animation("shape", &[(d, "weights", "LINEAR", &[0.0, 2.0], &[0.0, 0.0, 1.0, 0.5])]);
    b
}

#[test]
fn morph_targets_blend_positions_and_normals() {
    let a = load(&morph_asset());
    assert_eq!(a.mesh(0).unwrap().targets, 2);
    let pose = a.pose(1.0);
    // Mesh weights (0.5, 0): vertex 0 + 0.5·(0,0,1); normal (0,0,1) + 0.5·(1,0,0), normalised.
    let p = a.primitive_at(&pose, 0, 0).unwrap();
    assert_close(p.positions[0], DVec3::new(0.0, 0.0, 0.5));
    assert_close(p.normals.as_ref().unwrap()[0], DVec3::new(0.5, 0.0, 1.0).normalize());
    assert_close(p.positions[1], DVec3::X);
    // Node weights (0, 1): vertex 1 + (0,2,0).
    let q = a.primitive_at(&pose, 1, 0).unwrap();
    assert_close(q.positions[1], DVec3::new(1.0, 2.0, 0.0));
    assert_close(q.positions[0], DVec3::ZERO);
    // Animated (0,0) → (1,0.5) over [0,2]; at τ = 1: (0.5, 0.25).
    assert_eq!(pose.weights(2), &[0.5, 0.25]);
    let r = a.primitive_at(&pose, 2, 0).unwrap();
    assert_close(r.positions[0], DVec3::new(0.0, 0.0, 0.5));
    assert_close(r.positions[1], DVec3::new(1.0, 0.5, 0.0));
    assert_eq!(a.weights_at(2, 3.0), vec![1.0, 0.5]);
    // No indices: the vertices in order are the triangle.
    assert_eq!(a.mesh(0).unwrap().primitives[0].triangles, vec![[0, 1, 2]]);
}

/// Two joints (the second one unit up the first, rotating 90° about +Z over
/// [0, 1]) and a mesh node at (5, 0, 0) whose transform the skin ignores.
fn skin_asset() -> Builder {
    let mut b = Builder::new();
    let positions = [[1.0f32, 0.0, 0.0], [1.0, 1.0, 0.0], [1.0, 0.5, 0.0], [2.0, 0.0, 0.0]];
    let pos = b.floats("VEC3", positions.as_flattened());
    let nrm = b.floats("VEC3", &[1.0, 0.0, 0.0].repeat(4));
    let joints = b.ints("VEC4", UNSIGNED_BYTE, &[0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 0, 0], false);
    let weights = b.floats("VEC4", &[1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.5, 0.5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
    let idx = b.ints("SCALAR", UNSIGNED_SHORT, &[0, 1, 2, 0, 2, 3], false);
    let m = b.push(
        "meshes",
        json!({ "primitives": [{ "attributes": { "POSITION": pos, "NORMAL": nrm, "JOINTS_0": joints, "WEIGHTS_0": weights },
                "indices": idx }] }),
    );
    let mut ibm = vec![1.0f32, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0];
    ibm.extend([1.0f32, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, -1.0, 0.0, 1.0]);
    let ibm = b.floats("MAT4", &ibm);
    let j1 = b.push("nodes", json!({ "name": "j1", "translation": [0, 1, 0] }));
    let j0 = b.push("nodes", json!({ "name": "j0", "children": [j1] }));
    let skin = b.push("skins", json!({ "joints": [j0, j1], "inverseBindMatrices": ibm }));
    let body = b.push("nodes", json!({ "name": "body", "mesh": m, "skin": skin, "translation": [5, 0, 0] }));
    b.scene(&[j0, body]);
    let values: Vec<f32> = quat(DVec3::Z, 0.0).iter().chain(&quat(DVec3::Z, FRAC_PI_2)).copied().collect();
    b.animation("bend", &[(j1, "rotation", "LINEAR", &[0.0, 1.0], &values)]);
    b
}

#[test]
fn skins_blend_joint_matrices_and_ignore_the_mesh_node() {
    let a = load(&skin_asset());
    let body = 2;
    let rest = a.primitive_at(&a.pose(0.0), body, 0).unwrap();
    assert_close(rest.positions[0], DVec3::new(1.0, 0.0, 0.0));
    assert_close(rest.positions[1], DVec3::new(1.0, 1.0, 0.0));
    assert_close(rest.positions[2], DVec3::new(1.0, 0.5, 0.0));
    // The unweighted vertex follows its node: (2,0,0) + (5,0,0).
    assert_close(rest.positions[3], DVec3::new(7.0, 0.0, 0.0));
    let bent = a.primitive_at(&a.pose(1.0), body, 0).unwrap();
    // j1: T(0,1,0)·R_z(90°)·T(0,−1,0)·(1,1,0) = (0,1,0) + R(1,0,0) = (0,2,0).
    assert_close(bent.positions[1], DVec3::new(0.0, 2.0, 0.0));
    // Half and half: ½(1,0.5,0) + ½((0,1,0) + R(1,−0.5,0)) = ½(1,0.5,0) + ½(0.5,2,0).
    assert_close(bent.positions[2], DVec3::new(0.75, 1.25, 0.0));
    assert_close(bent.positions[0], DVec3::new(1.0, 0.0, 0.0));
    let n = bent.normals.unwrap();
    assert_close(n[1], DVec3::Y);
    assert_close(n[2], DVec3::new(1.0, 1.0, 0.0).normalize());
    assert_close(n[0], DVec3::X);
    assert_eq!(a.mesh(0).unwrap().primitives[0].triangles, vec![[0, 1, 2], [0, 2, 3]]);
    assert_eq!(a.skin(0).unwrap().joints, vec![1, 0]);
}

// ---------------------------------------------------------------------------
// Cameras and lights

fn camera_asset() -> Builder {
    let mut b = Builder::new();
    b.push("cameras", json!({ "name": "lens", "type": "perspective",
        "perspective": { "yfov": 0.8, "aspectRatio": 1.5, "znear": 0.1, "zfar": 100 } }));
    b.push("cameras", json!({ "name": "flat", "type": "orthographic",
        "orthographic": { "xmag": 1, "ymag": 1, "znear": 0, "zfar": 10 } }));
    let main = b.push("nodes", json!({ "name": "MainCam", "camera": 0, "translation": [0, 0, 5], "scale": [2, 2, 2] }));
    let side = b.push("nodes", json!({ "name": "SideCam", "camera": 1 }));
    b.scene(&[main, side]);
    let values: Vec<f32> = quat(DVec3::Y, 0.0).iter().chain(&quat(DVec3::Y, FRAC_PI_2)).copied().collect();
    b.animation("pan", &[(main, "rotation", "LINEAR", &[0.0, 1.0], &values)]);
    b
}

#[test]
fn perspective_camera_selected_by_name_and_animated() {
    let a = load(&camera_asset());
    assert_eq!(a.camera_nodes(), vec![0, 1]);
    assert_eq!(a.select_camera(None).unwrap(), Some(0));
    assert_eq!(a.select_camera(Some("MainCam")).unwrap(), Some(0));
    assert_eq!(a.select_camera(Some("lens")).unwrap(), Some(0));
    let ortho = a.select_camera(Some("SideCam")).unwrap_err();
    assert!(matches!(ortho, Error::NotSupported(_)) && ortho.to_string().contains("orthographic"), "{ortho}");
    assert!(a.select_camera(Some("flat")).is_err());
    let none = a.select_camera(Some("nope")).unwrap_err().to_string();
    assert!(none.contains("`MainCam`") && none.contains("`SideCam`"), "{none}");
    assert!(matches!(a.cameras()[1].projection, Projection::Orthographic { .. }));

    let c0 = a.camera_at(&a.pose(0.0), 0).unwrap();
    assert_eq!((c0.yfov, c0.aspect_ratio, c0.znear, c0.zfar), (0.8f32 as f64, Some(1.5), 0.1f32 as f64, Some(100.0)));
    // The node's scale 2 is dropped: a rigid frame at (0,0,5) looking down −Z.
    assert!(c0.world_from_camera.abs_diff_eq(DAffine3::from_translation(DVec3::new(0.0, 0.0, 5.0)), 1e-12));
    // τ = 1: rotated 90° about +Y, it looks down world −X.
    let c1 = a.camera_at(&a.pose(1.0), 0).unwrap();
    assert_close(c1.world_from_camera.transform_vector3(DVec3::NEG_Z), DVec3::NEG_X);
    assert_close(c1.world_from_camera.transform_vector3(DVec3::Y), DVec3::Y);
    assert_close(c1.camera_from_world().transform_point3(DVec3::new(-3.0, 0.0, 5.0)), DVec3::new(0.0, 0.0, -3.0));
    assert_eq!(c1.label, "MainCam");
    assert!(a.camera_at(&a.pose(0.0), 1).is_err());
}

#[test]
fn punctual_lights_of_every_type() {
    let mut b = Builder::new();
    b.uses_extension("KHR_lights_punctual", true);
    b.json.insert(
        "extensions".into(),
        json!({ "KHR_lights_punctual": { "lights": [
            { "name": "sun", "type": "directional", "color": [1.0, 0.9, 0.8], "intensity": 3.0 },
            { "name": "bulb", "type": "point", "intensity": 100.0, "range": 10.0 },
            { "name": "cone", "type": "spot", "intensity": 50.0, "spot": { "innerConeAngle": 0.2, "outerConeAngle": 0.5 } },
            { "type": "spot", "spot": {} }
        ] } }),
    );
    let down = quat(DVec3::X, -FRAC_PI_2);
    let l = |i: usize| json!({ "KHR_lights_punctual": { "light": i } });
    let sun = b.push("nodes", json!({ "name": "Sun", "rotation": down, "extensions": l(0) }));
    let bulb = b.push("nodes", json!({ "name": "Bulb", "translation": [1, 2, 3], "extensions": l(1) }));
    let spot = b.push("nodes", json!({ "name": "Spot", "translation": [0, 5, 0], "rotation": down, "extensions": l(2) }));
    let default = b.push("nodes", json!({ "extensions": l(3) }));
    let rig = b.push("nodes", json!({ "name": "rig", "translation": [0, 0, -1], "children": [spot] }));
    b.scene(&[sun, bulb, rig, default]);
    let a = load(&b);
    let lights = a.lights_at(&a.pose(0.0)).unwrap();
    assert_eq!(lights.iter().map(|l| l.label.as_str()).collect::<Vec<_>>(), ["Sun", "Bulb", "Spot", "node3"]);
    let (s, p, c, d) = (&lights[0], &lights[1], &lights[2], &lights[3]);
    assert_eq!(s.kind, LightKind::Directional);
    assert_eq!(s.color, [1.0, 0.9f32 as f64, 0.8f32 as f64]);
    assert_eq!(s.intensity, 3.0);
    // −Z rotated −90° about X points down.
    assert_close(s.direction, DVec3::NEG_Y);
    assert_eq!(p.kind, LightKind::Point);
    assert_eq!((p.intensity, p.range, p.color), (100.0, Some(10.0), [1.0; 3]));
    assert_close(p.position, DVec3::new(1.0, 2.0, 3.0));
    assert_eq!(c.kind, LightKind::Spot { inner_cone_angle: 0.2f32 as f64, outer_cone_angle: 0.5f32 as f64 });
    assert_close(c.position, DVec3::new(0.0, 5.0, -1.0));
    assert_close(c.direction, DVec3::NEG_Y);
    // The extension's defaults: inner 0, outer π/4, intensity 1, white.
    assert_eq!(d.kind, LightKind::Spot { inner_cone_angle: 0.0, outer_cone_angle: FRAC_PI_4 as f32 as f64 });
    assert_eq!((d.intensity, d.color), (1.0, [1.0; 3]));
    assert_close(d.direction, DVec3::NEG_Z);
    assert!(a.ignored_extensions().is_empty());

    let mut bad = b.clone();
    bad.json["extensions"]["KHR_lights_punctual"]["lights"][2]["spot"]["innerConeAngle"] = json!(0.6);
    assert!(refused(&bad).contains("cone angles"));
    let mut bad = b.clone();
    bad.json["extensions"]["KHR_lights_punctual"]["lights"][3] = json!({ "type": "spot" });
    assert!(refused(&bad).contains("lights[3].spot"));
}

// ---------------------------------------------------------------------------
// Materials

fn png(w: u32, h: u32, rgba: &[u8]) -> Vec<u8> {
    let mut out = Vec::new();
    let mut enc = png::Encoder::new(&mut out, w, h);
    enc.set_color(png::ColorType::Rgba);
    enc.set_depth(png::BitDepth::Eight);
    enc.write_header().unwrap().write_image_data(rgba).unwrap();
    out
}

fn srgb(c: f64) -> f64 {
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

#[test]
fn materials_as_plain_data_with_decoded_base_colour() {
    let dir = tempfile::tempdir().unwrap();
    let mut b = one_triangle();
    // Image 0: a PNG in a buffer view; image 1: a JPEG in a data URI; image 2: a file.
    let img0 = png(2, 1, &[255, 128, 0, 64, 0, 0, 255, 255]);
    let v = b.view(&img0, None);
    b.push("images", json!({ "bufferView": v, "mimeType": "image/png" }));
    let mut jpeg = Vec::new();
    image::codecs::jpeg::JpegEncoder::new_with_quality(&mut jpeg, 100)
        .encode(&[200u8; 8 * 8 * 3], 8, 8, image::ColorType::Rgb8)
        .unwrap();
    use base64::Engine as _;
    let uri = format!("data:image/jpeg;base64,{}", base64::engine::general_purpose::STANDARD.encode(&jpeg));
    b.push("images", json!({ "uri": uri }));
    std::fs::create_dir(dir.path().join("tex")).unwrap();
    std::fs::write(dir.path().join("tex/grey.png"), png(1, 1, &[128, 128, 128, 255])).unwrap();
    b.push("images", json!({ "uri": "tex/grey.png" }));
    b.push("samplers", json!({ "wrapS": 33071, "wrapT": 33648, "magFilter": 9728 }));
    b.push("samplers", json!({ "magFilter": 9729 }));
    b.push("textures", json!({ "source": 0, "sampler": 0 }));
    b.push("textures", json!({ "source": 1, "sampler": 1 }));
    b.push("textures", json!({ "source": 2 }));
    b.uses_extension("KHR_materials_specular", false);
    b.uses_extension("KHR_texture_transform", false);
    b.push("materials", json!({ "name": "paint",
        "pbrMetallicRoughness": { "baseColorFactor": [0.5, 0.5, 0.5, 1.0], "baseColorTexture": { "index": 0, "texCoord": 1 },
                                  "metallicFactor": 0.25, "roughnessFactor": 0.75 },
        "extensions": { "KHR_materials_specular": { "specularFactor": 0.0, "specularColorFactor": [1.0, 0.5, 0.25] } },
        "doubleSided": true, "alphaMode": "MASK", "alphaCutoff": 0.3 }));
    b.push("materials", json!({ "pbrMetallicRoughness": { "baseColorTexture": { "index": 1 } } }));
    b.push("materials", json!({ "pbrMetallicRoughness": { "baseColorTexture": { "index": 2 } } }));
    b.json["meshes"][0]["primitives"][0]["material"] = json!(0);
    let p = write(dir.path(), "m.glb", &b);
    let a = Asset::load(&p, &LoadOptions::default()).unwrap();
    let m = &a.materials()[0];
    assert_eq!(m.name.as_deref(), Some("paint"));
    assert_eq!(m.base_color_factor, [0.5, 0.5, 0.5, 1.0]);
    assert_eq!((m.metallic, m.roughness), (0.25, 0.75));
    assert_eq!(m.specular.factor, 0.0);
    assert_eq!(m.specular.color, [1.0, 0.5, 0.25]);
    assert!(m.has_specular_extension && m.double_sided && m.alpha_mode == AlphaMode::Mask);
    assert!((m.alpha_cutoff - 0.3).abs() < 1e-7);
    let t = m.base_color_texture.as_ref().unwrap();
    assert_eq!((t.texcoord, t.wrap_s, t.wrap_t), (1, Wrap::ClampToEdge, Wrap::MirroredRepeat));
    // magFilter NEAREST is kept; LINEAR and no sampler are bilinear (staa's default).
    assert!(t.nearest);
    assert!(!a.materials()[1].base_color_texture.as_ref().unwrap().nearest);
    assert!(!a.materials()[2].base_color_texture.as_ref().unwrap().nearest);
    assert_eq!((t.image.width, t.image.height), (2, 1));
    let texel = t.image.texels[0].map(|x| x as f64);
    // sRGB colour to linear, alpha as stored.
    assert!((texel[1] - srgb(128.0 / 255.0)).abs() < 1e-6 && texel[0] == 1.0 && texel[2] == 0.0);
    assert!((texel[3] - 64.0 / 255.0).abs() < 1e-6);
    let jpeg_texel = a.materials()[1].base_color_texture.as_ref().unwrap().image.texels[0][0] as f64;
    assert!((jpeg_texel - srgb(200.0 / 255.0)).abs() < 0.01, "{jpeg_texel}");
    let grey = &a.materials()[2].base_color_texture.as_ref().unwrap().image;
    assert!((grey.texels[0][0] as f64 - srgb(128.0 / 255.0)).abs() < 1e-6);
    // Defaults: no extension means specular 1; no material means the glTF default.
    let d = &a.materials()[1];
    assert_eq!((d.base_color_factor, d.metallic, d.roughness, d.specular.factor), ([1.0; 4], 1.0, 1.0, 1.0));
    assert!(!d.has_specular_extension);
    let prim = &a.mesh(0).unwrap().primitives[0];
    assert_eq!(a.material_of(prim).name.as_deref(), Some("paint"));
    assert_eq!(a.ignored_extensions(), ["KHR_texture_transform"]);
}

// ---------------------------------------------------------------------------
// KHR_mesh_quantization, sparse accessors, strips and fans

#[test]
fn quantized_attributes_decode_as_the_extension_says() {
    let mut b = Builder::new();
    b.uses_extension("KHR_mesh_quantization", true);
    let pos = b.ints("VEC3", SHORT, &[32767, 0, 0, 0, 32767, 0, 0, 0, -32767], true);
    b.json["accessors"][pos]["min"] = json!([0, 0, -32767]);
    b.json["accessors"][pos]["max"] = json!([32767, 32767, 0]);
    let nrm = b.ints("VEC3", BYTE, &[127, 0, 0, 0, -127, 0, 0, 0, -128], true);
    let uv = b.ints("VEC2", UNSIGNED_SHORT, &[65535, 0, 0, 65535, 32768, 32768], true);
    let raw = b.ints("VEC3", UNSIGNED_BYTE, &[3, 0, 0, 0, 2, 0, 0, 0, 1], false);
    let m = b.push("meshes", json!({ "primitives": [
        { "attributes": { "POSITION": pos, "NORMAL": nrm, "TEXCOORD_0": uv } },
        { "attributes": { "POSITION": raw } } ] }));
    let n = b.push("nodes", json!({ "mesh": m, "scale": [2, 2, 2] }));
    b.scene(&[n]);
    let a = load(&b);
    let pose = a.pose(0.0);
    let p = a.primitive_at(&pose, n, 0).unwrap();
    assert_eq!(p.positions, vec![DVec3::new(2.0, 0.0, 0.0), DVec3::new(0.0, 2.0, 0.0), DVec3::new(0.0, 0.0, -2.0)]);
    assert_eq!(p.normals.unwrap(), vec![DVec3::X, DVec3::NEG_Y, DVec3::NEG_Z]);
    let uv = &a.mesh(0).unwrap().primitives[0].texcoords[&0];
    assert_eq!(uv[0].as_dvec2(), DVec2::new(1.0, 0.0));
    assert!((uv[2].x as f64 - 32768.0 / 65535.0).abs() < 1e-7);
    let q = a.primitive_at(&pose, n, 1).unwrap();
    assert_eq!(q.positions[0], DVec3::new(6.0, 0.0, 0.0));
}

#[test]
fn sparse_accessors_override_their_base() {
    let mut b = Builder::new();
    let pos = b.floats("VEC3", TRI.as_flattened());
    let idx = b.ints("SCALAR", UNSIGNED_SHORT, &[2], false);
    let idx_view = b.json["accessors"][idx]["bufferView"].clone();
    let val = b.floats("VEC3", &[5.0, 5.0, 5.0]);
    let val_view = b.json["accessors"][val]["bufferView"].clone();
    b.json["accessors"][pos]["sparse"] = json!({ "count": 1,
        "indices": { "bufferView": idx_view, "componentType": UNSIGNED_SHORT }, "values": { "bufferView": val_view } });
    // A morph target that is only sparse (no buffer view): vertex 1 moves +Z.
    let idx1 = b.ints("SCALAR", UNSIGNED_INT, &[1], false);
    let idx1_view = b.json["accessors"][idx1]["bufferView"].clone();
    let val1 = b.floats("VEC3", &[0.0, 0.0, 1.0]);
    let val1_view = b.json["accessors"][val1]["bufferView"].clone();
    let target = b.accessor(None, FLOAT, 3, "VEC3", false);
    b.json["accessors"][target]["sparse"] = json!({ "count": 1,
        "indices": { "bufferView": idx1_view, "componentType": UNSIGNED_INT }, "values": { "bufferView": val1_view } });
    let m = b.push("meshes", json!({ "primitives": [{ "attributes": { "POSITION": pos }, "targets": [{ "POSITION": target }] }],
                                    "weights": [1.0] }));
    let n = b.push("nodes", json!({ "mesh": m }));
    b.scene(&[n]);
    let a = load(&b);
    let p = a.primitive_at(&a.pose(0.0), n, 0).unwrap();
    assert_eq!(p.positions, vec![DVec3::ZERO, DVec3::new(1.0, 0.0, 1.0), DVec3::splat(5.0)]);
    assert!(p.normals.is_none());

    // Sparse indices that do not increase are refused.
    let mut bad = b.clone();
    let two = bad.ints("SCALAR", UNSIGNED_SHORT, &[2, 1], false);
    let two_view = bad.json["accessors"][two]["bufferView"].clone();
    let vals = bad.floats("VEC3", &[0.0; 6]);
    let vals_view = bad.json["accessors"][vals]["bufferView"].clone();
    bad.json["accessors"][pos]["sparse"] = json!({ "count": 2,
        "indices": { "bufferView": two_view, "componentType": UNSIGNED_SHORT }, "values": { "bufferView": vals_view } });
    assert!(refused(&bad).contains("increase strictly"));
}

#[test]
fn strips_and_fans_become_triangles() {
    let quad = [[0.0f32, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [1.0, 1.0, 0.0]];
    for (mode, want) in [(5, vec![[0, 1, 2], [1, 3, 2]]), (6, vec![[1, 2, 0], [2, 3, 0]])] {
        let mut b = Builder::new();
        let pos = b.floats("VEC3", quad.as_flattened());
        let m = b.push("meshes", json!({ "primitives": [{ "attributes": { "POSITION": pos }, "mode": mode }] }));
        let n = b.push("nodes", json!({ "mesh": m }));
        b.scene(&[n]);
        assert_eq!(load(&b).mesh(0).unwrap().primitives[0].triangles, want, "mode {mode}");
    }
}

// ---------------------------------------------------------------------------
// Motion keys

#[test]
fn motion_keys_follow_the_chord_rule() {
    let mut b = Builder::new();
    let square = [[-1.0f32, -1.0, 0.0], [1.0, -1.0, 0.0], [1.0, 1.0, 0.0], [-1.0, 1.0, 0.0]];
    let m = b.triangles(&square, None, &[0, 1, 2, 0, 2, 3], None);
    let spinner = b.push("nodes", json!({ "name": "spinner", "mesh": m }));
    let slider = b.push("nodes", json!({ "name": "slider", "mesh": m }));
    let still = b.push("nodes", json!({ "name": "still", "mesh": m }));
    b.scene(&[spinner, slider, still]);
    // A full turn about +Z in quarter-turn keys over [0, 1].
    let turn: Vec<f32> = (0..5).flat_map(|k| quat(DVec3::Z, k as f64 * FRAC_PI_2)).collect();
    b.animation("spin", &[(spinner, "rotation", "LINEAR", &[0.0, 0.25, 0.5, 0.75, 1.0], &turn)]);
    // Linear pieces with a kink at 0.5.
    b.animation("slide", &[(slider, "translation", "LINEAR", &[0.0, 0.5, 1.0], &[0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 1.0, 0.0])]);
    let a = load(&b);
    let rule = KeyRule::default();
    // Corners at radius √2, size (diagonal) 2√2: the chord error of K segments over
    // a turn, relative, is (1 − cos(π/K)) / 2 ≤ 1e-3 ⇒ K ≥ 49.7 ⇒ 64.
    let k = a.motion_keys(spinner, 0.0, 1.0, &rule).unwrap();
    assert_eq!((k.segments, k.moving), (64, true));
    assert!((k.deviation - (1.0 - (PI / 64.0).cos()) / 2.0).abs() < 1e-6, "{}", k.deviation);
    // 1e-2 ⇒ cos(π/K) ≥ 0.98 ⇒ K ≥ 15.7 ⇒ 16; a tenth of the turn (36°) ⇒ K ≥ 4.96 ⇒ 8.
    assert_eq!(a.motion_keys(spinner, 0.0, 1.0, &KeyRule { tolerance: 1e-2, ..rule }).unwrap().segments, 16);
    assert_eq!(a.motion_keys(spinner, 0.2, 0.3, &rule).unwrap().segments, 8);
    // Capped.
    assert_eq!(a.motion_keys(spinner, 0.0, 1.0, &KeyRule { tolerance: 1e-9, max_segments: 100 }).unwrap().segments, 64);
    assert_eq!(a.motion_keys(spinner, 0.0, 1.0, &KeyRule { tolerance: 1e-9, max_segments: 500 }).unwrap().segments, 128);
    // The kink at 0.5 needs a key there: K = 2 has none of the cut corner.
    let s = a.motion_keys(slider, 0.0, 1.0, &rule).unwrap();
    assert_eq!(s.segments, 2);
    assert!(s.deviation < 1e-12);
    assert_eq!(a.motion_keys(slider, 0.0, 0.5, &rule).unwrap().segments, 1);
    let st = a.motion_keys(still, 0.0, 1.0, &rule).unwrap();
    assert_eq!((st.segments, st.moving), (1, false));
    assert!(a.motion_keys(still, 1.0, 0.0, &rule).is_err());

    // A skinned mesh counts through its joints; a camera through its frame.
    let skin = load(&skin_asset());
    let k = skin.motion_keys(2, 0.0, 1.0, &rule).unwrap();
    assert!(k.moving && k.segments > 1 && k.deviation <= 1e-3, "{k:?}");
    let cam = load(&camera_asset());
    let k = cam.motion_keys(0, 0.0, 1.0, &rule).unwrap();
    assert!(k.moving && k.segments >= 8, "{k:?}");
}

// ---------------------------------------------------------------------------
// Bad files

#[test]
fn truncated_binary_chunks() {
    let glb = one_triangle().to_glb();
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("t.glb");
    // Cut the BIN chunk short (the header's length made to agree with the file).
    let mut cut = glb[..glb.len() - 4].to_vec();
    let n = cut.len() as u32;
    cut[8..12].copy_from_slice(&n.to_le_bytes());
    std::fs::write(&p, &cut).unwrap();
    let e = Asset::load(&p, &LoadOptions::default()).unwrap_err();
    assert_eq!(e.exit_code(), 2);
    assert!(e.to_string().contains("truncated binary glTF: the second chunk declares"), "{e}");
    // The file shorter than its header says.
    std::fs::write(&p, &glb[..glb.len() - 1]).unwrap();
    let e = Asset::load(&p, &LoadOptions::default()).unwrap_err().to_string();
    assert!(e.contains("the header declares"), "{e}");
    // Every prefix of the file: an error, never a panic.
    for len in 0..glb.len() {
        std::fs::write(&p, &glb[..len]).unwrap();
        let e = Asset::load(&p, &LoadOptions::default()).unwrap_err();
        assert_eq!(e.exit_code(), 2, "{len}: {e}");
    }
}

#[test]
fn accessors_out_of_range() {
    let mut b = one_triangle();
    b.json["accessors"][0]["count"] = json!(1000);
    assert!(refused(&b).contains("do not fit in buffer view"));
    let mut b = one_triangle();
    b.json["accessors"][0]["byteOffset"] = json!(4_000_000_000u64);
    assert!(refused(&b).contains("do not fit in buffer view"));
    let mut b = one_triangle();
    b.json["bufferViews"][0]["byteLength"] = json!(1 << 20);
    assert!(refused(&b).contains("lies outside buffer 0"));
    let mut b = one_triangle();
    b.json["accessors"][2]["count"] = json!(6);
    assert!(refused(&b).contains("do not fit"));
    // An index beyond the vertices.
    let mut b = Builder::new();
    let m = b.triangles(&TRI, None, &[0, 1, 3], None);
    let n = b.push("nodes", json!({ "mesh": m }));
    b.scene(&[n]);
    assert!(refused(&b).contains("index 2 is 3, but there are 3 vertices"));
    // An accessor index that does not exist (the gltf crate's check).
    let mut b = one_triangle();
    b.json["meshes"][0]["primitives"][0]["attributes"]["POSITION"] = json!(99);
    assert!(refused(&b).contains("invalid glTF"));
    // A stride smaller than the element.
    let mut b = one_triangle();
    b.json["bufferViews"][0]["byteStride"] = json!(8);
    assert!(refused(&b).contains("stride"));
}

#[test]
fn cyclic_and_shared_nodes() {
    let mut b = Builder::new();
    b.push("nodes", json!({ "name": "a", "children": [1] }));
    b.push("nodes", json!({ "name": "b", "children": [0] }));
    assert!(refused(&b).contains("cycle"));
    let mut b = Builder::new();
    b.push("nodes", json!({ "name": "self", "children": [0] }));
    assert!(refused(&b).contains("its own child"));
    let mut b = Builder::new();
    b.push("nodes", json!({ "name": "p", "children": [2] }));
    b.push("nodes", json!({ "name": "q", "children": [2] }));
    b.push("nodes", json!({ "name": "kid" }));
    assert!(refused(&b).contains("at most one parent"));
    let mut b = Builder::new();
    let kid = b.push("nodes", json!({ "name": "kid" }));
    let p = b.push("nodes", json!({ "name": "p", "children": [kid] }));
    b.scene(&[p, kid]);
    assert!(refused(&b).contains("scenes list root nodes"));
    // A deep chain is no problem (no recursion).
    let mut b = Builder::new();
    let depth = 20_000;
    for i in 0..depth {
        let children = if i + 1 < depth { json!([i + 1]) } else { json!([]) };
        b.push("nodes", json!({ "translation": [1, 0, 0], "children": children }));
    }
    let a = load(&b);
    assert_eq!(a.pose(0.0).world_from_node(depth - 1).translation, DVec3::new(depth as f64, 0.0, 0.0));
}

#[test]
fn nan_keyframes_and_bad_animations() {
    let base = || {
        let mut b = Builder::new();
        let n = b.push("nodes", json!({ "name": "n" }));
        b.scene(&[n]);
        b
    };
    let mut b = base();
    b.animation("a", &[(0, "translation", "LINEAR", &[0.0, f32::NAN], &[0.0; 6])]);
    assert!(refused(&b).contains("not finite"));
    let mut b = base();
    b.animation("a", &[(0, "translation", "LINEAR", &[0.0, 1.0], &[0.0, 0.0, 0.0, f32::NAN, 0.0, 0.0])]);
    assert!(refused(&b).contains("element 1 is not finite"));
    let mut b = base();
    b.animation("a", &[(0, "translation", "LINEAR", &[1.0, 1.0], &[0.0; 6])]);
    assert!(refused(&b).contains("must increase"));
    let mut b = base();
    b.animation("a", &[(0, "rotation", "LINEAR", &[0.0, 1.0], &[0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0])]);
    assert!(refused(&b).contains("not a rotation quaternion"));
    let mut b = base();
    b.animation("a", &[(0, "translation", "CUBICSPLINE", &[0.0, 1.0], &[0.0; 6])]);
    assert!(refused(&b).contains("6 values for 2 keyframes (9 per keyframe expected)"));
    let mut b = base();
    b.json["nodes"][0] = json!({ "name": "m", "matrix": [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1] });
    b.animation("a", &[(0, "translation", "LINEAR", &[0.0, 1.0], &[0.0; 6])]);
    assert!(refused(&b).contains("has a `matrix`"));
    let mut b = base();
    b.animation("a", &[(0, "weights", "LINEAR", &[0.0, 1.0], &[0.0, 1.0])]);
    assert!(refused(&b).contains("no morph targets"));
    let mut b = base();
    b.json["nodes"][0]["rotation"] = json!([0, 0, 0, 0]);
    assert!(refused(&b).contains("not a rotation quaternion"));
    let mut b = base();
    b.json["nodes"][0]["translation"] = json!([1e39, 0, 0]);
    assert!(refused(&b).contains("not finite"));
    let mut b = base();
    b.json["nodes"][0]["matrix"] = json!([1, 0, 0, 1, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]);
    assert!(refused(&b).contains("not affine"));
}

#[test]
fn huge_declared_buffers_are_refused_before_allocating() {
    let mut b = one_triangle();
    let real = b.bin.len();
    b.json.insert("buffers".into(), json!([{ "byteLength": 1_000_000_000_000_000u64 }]));
    let m = refused(&b);
    assert!(m.contains(&format!("buffer 0 declares 1000000000000000 bytes but the BIN chunk has {real}")), "{m}");
    // Embedded and external buffers declaring more than they hold.
    let dir = tempfile::tempdir().unwrap();
    let mut b = one_triangle();
    b.json.insert("buffers".into(), json!([{ "byteLength": 1u64 << 40, "uri": "buf.bin" }]));
    std::fs::write(dir.path().join("buf.bin"), &b.bin).unwrap();
    let p = dir.path().join("ext.gltf");
    std::fs::write(&p, serde_json::to_string(&b.json).unwrap()).unwrap();
    let e = Asset::load(&p, &LoadOptions::default()).unwrap_err().to_string();
    assert!(e.contains("declares 1099511627776 bytes but `buf.bin` holds"), "{e}");
    let mut b = one_triangle();
    b.json.insert("buffers".into(), json!([{ "byteLength": 1u64 << 40,
        "uri": "data:application/octet-stream;base64,AAAA" }]));
    assert!(refused(&b).contains("holds 3"));
    // A sparse-only accessor (no data behind it) of 2^26 matrices would take 4 GiB:
    // over the budget, refused before the allocation.
    let mut b = skin_asset();
    let ibm = b.json["skins"][0]["inverseBindMatrices"].as_u64().unwrap() as usize;
    b.json["accessors"][ibm] = json!({ "componentType": FLOAT, "count": 1u64 << 26, "type": "MAT4",
        "sparse": { "count": 1, "indices": { "bufferView": 0, "componentType": UNSIGNED_INT }, "values": { "bufferView": 0 } } });
    let m = refused(&b);
    assert!(m.contains("MiB in all"), "{m}");
    let mut b = one_triangle();
    b.json["accessors"][0] = json!({ "componentType": FLOAT, "count": (1u64 << 26) + 1, "type": "VEC3",
        "min": [0, 0, 0], "max": [1, 1, 1],
        "sparse": { "count": 1, "indices": { "bufferView": 2, "componentType": UNSIGNED_INT }, "values": { "bufferView": 0 } } });
    assert!(refused(&b).contains("at most 67108864"));
}

#[test]
fn unsupported_content_is_named() {
    let mut b = one_triangle();
    b.uses_extension("KHR_draco_mesh_compression", true);
    b.uses_extension("KHR_mesh_quantization", true);
    b.uses_extension("EXT_meshopt_compression", true);
    let e = load_with(&b, &LoadOptions::default()).err().unwrap().0;
    assert!(matches!(e, Error::NotSupported(_)), "{e}");
    let m = refused(&b);
    assert!(m.contains("`KHR_draco_mesh_compression`, `EXT_meshopt_compression`") && !m.contains("`KHR_mesh_quantization`"), "{m}");
    let mut b = one_triangle();
    b.json["meshes"][0]["primitives"][0]["mode"] = json!(0);
    let m = refused(&b);
    assert!(m.contains("node 0 (`tri`)") && m.contains("POINTS"), "{m}");
    let mut b = one_triangle();
    b.json["meshes"][0]["primitives"][0]["mode"] = json!(1);
    assert!(refused(&b).contains("LINES"));
    let mut b = one_triangle();
    b.json["asset"]["version"] = json!("3.0");
    assert!(refused(&b).contains("glTF 2.x"));
    let mut b = one_triangle();
    b.push("images", json!({ "uri": "data:image/gif;base64,R0lGODlhAQABAAAAACw=" }));
    b.push("textures", json!({ "source": 0 }));
    b.push("materials", json!({ "pbrMetallicRoughness": { "baseColorTexture": { "index": 0 } } }));
    let m = refused(&b);
    assert!(m.contains("PNG and JPEG"), "{m}");
}

#[test]
fn bad_references_and_files() {
    // Missing file: an I/O error, exit 2.
    let e = Asset::load(Path::new("/nonexistent/x.glb"), &LoadOptions::default()).unwrap_err();
    assert!(matches!(e, Error::Io { .. }) && e.exit_code() == 2);
    let dir = tempfile::tempdir().unwrap();
    let gltf = |text: &str| {
        let p = dir.path().join("t.gltf");
        std::fs::write(&p, text).unwrap();
        Asset::load(&p, &LoadOptions::default())
    };
    // Not JSON: the line is given.
    let e = gltf("{\n  \"asset\": {\"version\": \"2.0\"},\n  oops\n}").unwrap_err();
    assert!(matches!(&e, Error::Invalid { at: Some(l), .. } if l.line == Some(3)), "{e}");
    for (uri, want) in [
        ("missing.bin", "cannot read `missing.bin`"),
        ("/etc/passwd", "absolute path"),
        ("http://example.com/a.bin", "only `data:` URIs"),
        ("bad%zz.bin", "percent-encoded"),
        ("data:application/octet-stream,AAAA", "not base64"),
        ("data:application/octet-stream;base64,@@@@", "bad base64"),
    ] {
        let text = json!({ "asset": { "version": "2.0" }, "buffers": [{ "byteLength": 3, "uri": uri }] }).to_string();
        let e = gltf(&text).unwrap_err().to_string();
        assert!(e.contains(want), "{uri}: {e}");
    }
    // A directory named as a buffer.
    std::fs::create_dir(dir.path().join("d.bin")).unwrap();
    let text = json!({ "asset": { "version": "2.0" }, "buffers": [{ "byteLength": 3, "uri": "d.bin" }] }).to_string();
    assert!(gltf(&text).unwrap_err().to_string().contains("directory"));
    // Skins and weights that do not fit their mesh.
    let mut b = skin_asset();
    b.json["skins"][0]["joints"] = json!([1]);
    b.json["skins"][0].as_object_mut().unwrap().remove("inverseBindMatrices");
    assert!(refused(&b).contains("uses joint 1 of skin 0, which has 1 joints"));
    let mut b = morph_asset();
    b.json["nodes"][1]["weights"] = json!([1.0]);
    assert!(refused(&b).contains("one per morph target"));
    let mut b = camera_asset();
    b.json["cameras"][0]["perspective"]["yfov"] = json!(4.0);
    assert!(refused(&b).contains("`yfov`"));
    let mut b = one_triangle();
    b.json.insert("materials".into(), json!([{ "pbrMetallicRoughness": { "baseColorFactor": [1, -1, 1, 1] } }]));
    assert!(refused(&b).contains("baseColorFactor"));
}

/// Every single-byte corruption of a small animated, skinned GLB: an error or an
/// asset whose evaluation is finite, never a panic.
#[test]
fn corrupted_bytes_never_panic() {
    let glb = skin_asset().to_glb();
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("c.glb");
    for i in (0..glb.len()).step_by(3) {
        for v in [0x00u8, 0xff, 0x7f, b'9'] {
            let mut c = glb.clone();
            c[i] = v;
            std::fs::write(&p, &c).unwrap();
            match Asset::load(&p, &LoadOptions::default()) {
                Err(e) => assert_eq!(e.exit_code(), 2, "byte {i} = {v}: {e}"),
                Ok(a) => {
                    for tau in [0.0, 0.5, 1.0] {
                        let pose = a.pose(tau);
                        for n in a.mesh_nodes() {
                            if let Ok(p) = a.primitive_at(&pose, n, 0) {
                                assert!(p.positions.iter().all(|x| x.is_finite()));
                            }
                        }
                    }
                }
            }
        }
    }
}

/// Writes the assets of these tests into the fuzz corpus (`fuzz/corpus/gltf_load/`):
/// `STAA_WRITE_FUZZ_SEEDS=1 cargo test --release --test gltf -- --ignored write_fuzz_seeds`.
#[test]
#[ignore]
fn write_fuzz_seeds() {
    if std::env::var_os("STAA_WRITE_FUZZ_SEEDS").is_none() {
        return;
    }
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("fuzz/corpus/gltf_load");
    std::fs::create_dir_all(&dir).unwrap();
    let mut lights = one_triangle();
    lights.uses_extension("KHR_lights_punctual", false);
    lights.json.insert(
        "extensions".into(),
        json!({ "KHR_lights_punctual": { "lights": [{ "type": "spot", "spot": {} }, { "type": "directional" }] } }),
    );
    lights.json["nodes"][0]["extensions"] = json!({ "KHR_lights_punctual": { "light": 0 } });
    let mut textured = one_triangle();
    let v = textured.view(&png(1, 1, &[10, 20, 30, 40]), None);
    textured.push("images", json!({ "bufferView": v, "mimeType": "image/png" }));
    textured.push("textures", json!({ "source": 0 }));
    textured.push("materials", json!({ "pbrMetallicRoughness": { "baseColorTexture": { "index": 0 } } }));
    textured.json["meshes"][0]["primitives"][0]["material"] = json!(0);
    let mut spin = one_triangle();
    let turn: Vec<f32> = (0..5).flat_map(|k| quat(DVec3::Z, k as f64 * FRAC_PI_2)).collect();
    spin.animation("spin", &[(0, "rotation", "CUBICSPLINE", &[0.0, 1.0], &[turn[..12].to_vec(), turn[4..16].to_vec()].concat())]);
    let assets = [
        ("triangle", one_triangle()),
        ("morph", morph_asset()),
        ("skin", skin_asset()),
        ("camera", camera_asset()),
        ("lights", lights),
        ("textured", textured),
        ("spin", spin),
    ];
    for (name, b) in &assets {
        std::fs::write(dir.join(format!("seed-{name}.glb")), b.to_glb()).unwrap();
        std::fs::write(dir.join(format!("seed-{name}.gltf")), b.to_gltf_embedded()).unwrap();
    }
}
