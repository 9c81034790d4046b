//! A small glTF writer: JSON built with `serde_json`, one binary buffer, written as
//! `.glb`, as `.gltf` with the buffer in a `data:` URI, or as `.gltf` plus a `.bin`
//! file. It writes what it is told, valid or not, so tests can make broken files
//! too; nothing is checked here.
//!
//! Used by the tests (every asset they load is generated, no binary files are
//! committed), the fuzz seeds and the sample scenes.

use base64::Engine as _;
use serde_json::{json, Map, Value};

pub const BYTE: u32 = 5120;
pub const UNSIGNED_BYTE: u32 = 5121;
pub const SHORT: u32 = 5122;
pub const UNSIGNED_SHORT: u32 = 5123;
pub const UNSIGNED_INT: u32 = 5125;
pub const FLOAT: u32 = 5126;

/// One animation channel for [`Builder::animation`]: target node, path
/// (`translation`, `rotation`, `scale`, `weights`), interpolation, keyframe times,
/// and the output values, flattened.
pub type Channel<'a> = (usize, &'a str, &'a str, &'a [f32], &'a [f32]);

/// A glTF document under construction and its binary buffer (buffer 0).
#[derive(Debug, Clone, PartialEq)]
pub struct Builder {
    /// The top-level JSON object; edit it freely.
    pub json: Map<String, Value>,
    /// Buffer 0's bytes. Unless the JSON has a `buffers` entry of its own, buffer 0
    /// is declared with exactly this length when the file is written.
    pub bin: Vec<u8>,
}

impl Default for Builder {
    fn default() -> Self {
        Builder::new()
    }
}

fn components(type_: &str) -> usize {
    match type_ {
        "SCALAR" => 1,
        "VEC2" => 2,
        "VEC3" => 3,
        "VEC4" | "MAT2" => 4,
        "MAT3" => 9,
        "MAT4" => 16,
        _ => 1,
    }
}

impl Builder {
    pub fn new() -> Builder {
        let mut json = Map::new();
        json.insert("asset".into(), json!({ "version": "2.0", "generator": "staa gltf::build" }));
        Builder { json, bin: Vec::new() }
    }

    /// Appends `value` to the top-level array `array` (created when missing) and
    /// returns its index.
    pub fn push(&mut self, array: &str, value: Value) -> usize {
        let a = self.json.entry(array).or_insert_with(|| Value::Array(Vec::new()));
        if !a.is_array() {
            *a = Value::Array(Vec::new());
        }
        let v = a.as_array_mut().expect("an array");
        v.push(value);
        v.len() - 1
    }

    /// Appends `bytes` to the buffer (at a multiple of 4) as a new buffer view.
    pub fn view(&mut self, bytes: &[u8], stride: Option<usize>) -> usize {
        self.bin.resize(self.bin.len().div_ceil(4) * 4, 0);
        let offset = self.bin.len();
        self.bin.extend_from_slice(bytes);
        let mut v = json!({ "buffer": 0, "byteOffset": offset, "byteLength": bytes.len() });
        if let Some(s) = stride {
            v["byteStride"] = json!(s);
        }
        self.push("bufferViews", v)
    }

    /// An accessor over buffer view `view` (`None`: no view, for sparse accessors).
    pub fn accessor(
        &mut self,
        view: Option<usize>,
        component_type: u32,
        count: usize,
        type_: &str,
        normalized: bool,
    ) -> usize {
        let mut a = json!({ "componentType": component_type, "count": count, "type": type_ });
        if let Some(v) = view {
            a["bufferView"] = json!(v);
        }
        if normalized {
            a["normalized"] = json!(true);
        }
        self.push("accessors", a)
    }

    /// Floats as a new view and accessor of `type_` (`VEC3` gets `min`/`max`, as
    /// POSITION needs).
    pub fn floats(&mut self, type_: &str, values: &[f32]) -> usize {
        let n = components(type_);
        let bytes: Vec<u8> = values.iter().flat_map(|v| v.to_le_bytes()).collect();
        let view = self.view(&bytes, None);
        let a = self.accessor(Some(view), FLOAT, values.len() / n, type_, false);
        if type_ == "VEC3" && !values.is_empty() {
            let mut lo = [f32::INFINITY; 3];
            let mut hi = [f32::NEG_INFINITY; 3];
            for p in values.chunks_exact(3) {
                for k in 0..3 {
                    lo[k] = lo[k].min(p[k]);
                    hi[k] = hi[k].max(p[k]);
                }
            }
            self.json["accessors"][a]["min"] = json!(lo);
            self.json["accessors"][a]["max"] = json!(hi);
        }
        a
    }

    /// Integers of `component_type` (stored little-endian in its width).
    pub fn ints(&mut self, type_: &str, component_type: u32, values: &[i64], normalized: bool) -> usize {
        let n = components(type_);
        let bytes: Vec<u8> = values
            .iter()
            .flat_map(|&v| match component_type {
                BYTE | UNSIGNED_BYTE => vec![v as u8],
                SHORT | UNSIGNED_SHORT => (v as u16).to_le_bytes().to_vec(),
                _ => (v as u32).to_le_bytes().to_vec(),
            })
            .collect();
        let view = self.view(&bytes, None);
        self.accessor(Some(view), component_type, values.len() / n, type_, normalized)
    }

    /// A mesh of one triangle primitive: positions (and normals), `UNSIGNED_INT`
    /// indices, optional material. Returns the mesh index.
    pub fn triangles(&mut self, positions: &[[f32; 3]], normals: Option<&[[f32; 3]]>, indices: &[u32], material: Option<usize>) -> usize {
        let pos = self.floats("VEC3", positions.as_flattened());
        let mut attributes = json!({ "POSITION": pos });
        if let Some(n) = normals {
            attributes["NORMAL"] = json!(self.floats("VEC3", n.as_flattened()));
        }
        let idx: Vec<i64> = indices.iter().map(|&i| i as i64).collect();
        let ind = self.ints("SCALAR", UNSIGNED_INT, &idx, false);
        let mut prim = json!({ "attributes": attributes, "indices": ind });
        if let Some(m) = material {
            prim["material"] = json!(m);
        }
        self.push("meshes", json!({ "primitives": [prim] }))
    }

    /// An animation with one channel per `(node, path, interpolation, times, values)`.
    pub fn animation(&mut self, name: &str, channels: &[Channel]) -> usize {
        let mut samplers = Vec::new();
        let mut chans = Vec::new();
        for (i, (node, path, interpolation, times, values)) in channels.iter().enumerate() {
            let input = self.floats("SCALAR", times);
            let type_ = match *path {
                "translation" | "scale" => "VEC3",
                "rotation" => "VEC4",
                _ => "SCALAR",
            };
            let output = self.floats(type_, values);
            samplers.push(json!({ "input": input, "output": output, "interpolation": interpolation }));
            chans.push(json!({ "sampler": i, "target": { "node": node, "path": path } }));
        }
        self.push("animations", json!({ "name": name, "samplers": samplers, "channels": chans }))
    }

    /// Sets the default scene to one scene of these root nodes.
    pub fn scene(&mut self, roots: &[usize]) {
        self.json.insert("scenes".into(), json!([{ "nodes": roots }]));
        self.json.insert("scene".into(), json!(0));
    }

    /// Adds `name` to `extensionsUsed` (and to `extensionsRequired` with `required`).
    pub fn uses_extension(&mut self, name: &str, required: bool) {
        for key in if required { &["extensionsUsed", "extensionsRequired"][..] } else { &["extensionsUsed"][..] } {
            self.push(key, json!(name));
        }
    }

    fn with_buffer(&self, uri: Option<String>) -> Map<String, Value> {
        let mut json = self.json.clone();
        if !json.contains_key("buffers") && !self.bin.is_empty() {
            let mut b = json!({ "byteLength": self.bin.len() });
            if let Some(u) = uri {
                b["uri"] = json!(u);
            }
            json.insert("buffers".into(), json!([b]));
        }
        json
    }

    /// A binary glTF file: the JSON chunk, then the buffer as the BIN chunk.
    pub fn to_glb(&self) -> Vec<u8> {
        let mut json = serde_json::to_vec(&Value::Object(self.with_buffer(None))).expect("JSON");
        json.resize(json.len().div_ceil(4) * 4, b' ');
        let mut bin = self.bin.clone();
        bin.resize(bin.len().div_ceil(4) * 4, 0);
        let total = 12 + 8 + json.len() + if bin.is_empty() { 0 } else { 8 + bin.len() };
        let mut out = Vec::with_capacity(total);
        out.extend_from_slice(b"glTF");
        out.extend_from_slice(&2u32.to_le_bytes());
        out.extend_from_slice(&(total as u32).to_le_bytes());
        out.extend_from_slice(&(json.len() as u32).to_le_bytes());
        out.extend_from_slice(b"JSON");
        out.extend_from_slice(&json);
        if !bin.is_empty() {
            out.extend_from_slice(&(bin.len() as u32).to_le_bytes());
            out.extend_from_slice(b"BIN\0");
            out.extend_from_slice(&bin);
        }
        out
    }

    /// A `.gltf` text with the buffer in a base64 `data:` URI.
    pub fn to_gltf_embedded(&self) -> String {
        let uri = format!(
            "data:application/octet-stream;base64,{}",
            base64::engine::general_purpose::STANDARD.encode(&self.bin)
        );
        serde_json::to_string_pretty(&Value::Object(self.with_buffer(Some(uri)))).expect("JSON")
    }

    /// A `.gltf` text naming `bin_uri` for the buffer, and the buffer's bytes.
    pub fn to_gltf_external(&self, bin_uri: &str) -> (String, Vec<u8>) {
        let text = serde_json::to_string_pretty(&Value::Object(self.with_buffer(Some(bin_uri.to_string())))).expect("JSON");
        (text, self.bin.clone())
    }
}

/// The animated sample scene shipped as `scenes/turntable.glb` (`cargo run --release
/// --example gltf_sample -- scenes/turntable.glb` writes it; a test checks the
/// shipped file is this): a floor, a cube that spins a full turn about a tilted axis
/// while it slides (rotation keys every quarter turn, `LINEAR`), a flag that waves
/// through a morph target (`CUBICSPLINE` weights), a camera that dollies in, a spot
/// light with a soft edge and a sun. Two seconds, so 48 frames at 24 fps.
pub fn sample_scene() -> Builder {
    let mut b = Builder::new();
    b.json.insert("asset".into(), json!({ "version": "2.0", "generator": "staa gltf::build::sample_scene" }));
    b.uses_extension("KHR_lights_punctual", false);
    b.uses_extension("KHR_materials_specular", false);
    let floor_m = b.push(
        "materials",
        json!({ "name": "floor", "pbrMetallicRoughness": { "baseColorFactor": [0.6, 0.6, 0.6, 1.0], "metallicFactor": 0.0, "roughnessFactor": 1.0 },
                "extensions": { "KHR_materials_specular": { "specularFactor": 0.0 } } }),
    );
    let cube_m = b.push(
        "materials",
        json!({ "name": "orange", "pbrMetallicRoughness": { "baseColorFactor": [0.9, 0.35, 0.08, 1.0], "metallicFactor": 0.0, "roughnessFactor": 0.4 } }),
    );
    let flag_m = b.push(
        "materials",
        json!({ "name": "blue", "doubleSided": true, "pbrMetallicRoughness": { "baseColorFactor": [0.1, 0.3, 0.85, 1.0], "metallicFactor": 0.0, "roughnessFactor": 0.8 } }),
    );

    // Floor: a 12 × 12 quad in the y = 0 plane, facing +Y.
    let floor = b.triangles(
        &[[-6.0, 0.0, 6.0], [6.0, 0.0, 6.0], [6.0, 0.0, -6.0], [-6.0, 0.0, -6.0]],
        Some(&[[0.0, 1.0, 0.0]; 4]),
        &[0, 1, 2, 0, 2, 3],
        Some(floor_m),
    );
    // Cube: 24 vertices, a normal per face.
    let mut pos = Vec::new();
    let mut nrm = Vec::new();
    let mut idx = Vec::new();
    for axis in 0..3 {
        for sign in [-1.0f32, 1.0] {
            let mut n = [0.0f32; 3];
            n[axis] = sign;
            let (u, v) = ((axis + 1) % 3, (axis + 2) % 3);
            let base = pos.len() as u32;
            for (a, c) in [(-1.0f32, -1.0f32), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)] {
                let mut p = [0.0f32; 3];
                p[axis] = 0.5 * sign;
                p[u] = 0.5 * a;
                p[v] = 0.5 * c;
                pos.push(p);
                nrm.push(n);
            }
            // Counter-clockwise seen from outside.
            if sign > 0.0 {
                idx.extend([base, base + 1, base + 2, base, base + 2, base + 3]);
            } else {
                idx.extend([base, base + 2, base + 1, base, base + 3, base + 2]);
            }
        }
    }
    let cube = b.triangles(&pos, Some(&nrm), &idx, Some(cube_m));
    // Flag: a 6 × 3 grid in the x-y plane; the morph target bends it along x.
    let (nx, ny) = (7usize, 4usize);
    let mut fpos = Vec::new();
    let mut fdelta = Vec::new();
    let mut fidx = Vec::new();
    for j in 0..ny {
        for i in 0..nx {
            let x = i as f32 * 0.25;
            fpos.push([x, j as f32 * 0.25, 0.0]);
            fdelta.push([0.0, 0.0, 0.35 * (x * 4.0).sin() * x]);
        }
    }
    for j in 0..ny - 1 {
        for i in 0..nx - 1 {
            let a = (j * nx + i) as u32;
            fidx.extend([a, a + 1, a + nx as u32 + 1, a, a + nx as u32 + 1, a + nx as u32]);
        }
    }
    let fp = b.floats("VEC3", fpos.as_flattened());
    let fd = b.floats("VEC3", fdelta.as_flattened());
    let fi: Vec<i64> = fidx.iter().map(|&i| i as i64).collect();
    let fi = b.ints("SCALAR", UNSIGNED_INT, &fi, false);
    let flag = b.push(
        "meshes",
        json!({ "name": "flag", "primitives": [{ "attributes": { "POSITION": fp }, "indices": fi, "material": flag_m, "targets": [{ "POSITION": fd }] }], "weights": [0.0] }),
    );

    b.push("cameras", json!({ "name": "Lens", "type": "perspective", "perspective": { "yfov": 0.6, "znear": 0.1 } }));
    b.json.insert(
        "extensions".into(),
        json!({ "KHR_lights_punctual": { "lights": [
            { "name": "key", "type": "spot", "intensity": 120.0, "color": [1.0, 0.95, 0.85], "spot": { "innerConeAngle": 0.35, "outerConeAngle": 0.6 } },
            { "name": "sky", "type": "directional", "intensity": 1.2, "color": [0.75, 0.85, 1.0] }
        ] } }),
    );
    // Camera: looks down −Z, tilted 15° down, dollies from z = 9 to z = 7.
    let (st, ct) = ((-7.5f32).to_radians().sin(), (-7.5f32).to_radians().cos());
    let camera = b.push("nodes", json!({ "name": "Camera", "camera": 0, "translation": [0.0, 2.5, 9.0], "rotation": [st, 0.0, 0.0, ct] }));
    let floor_n = b.push("nodes", json!({ "name": "Floor", "mesh": floor }));
    let cube_n = b.push("nodes", json!({ "name": "Cube", "mesh": cube, "translation": [-2.0, 1.0, 0.0] }));
    let flag_n = b.push("nodes", json!({ "name": "Flag", "mesh": flag, "translation": [1.0, 0.5, -1.0] }));
    // Spot above the front, pointing down at the cube's path (its −Z turned down 60°).
    let (ss, cs) = ((-30f32).to_radians().sin(), (-30f32).to_radians().cos());
    let spot = b.push("nodes", json!({ "name": "Key", "translation": [0.0, 6.0, 4.0], "rotation": [ss, 0.0, 0.0, cs], "extensions": { "KHR_lights_punctual": { "light": 0 } } }));
    // Sun: shining down and back (−Z turned to point downwards at 50°).
    let (us, uc) = ((-25f32).to_radians().sin(), (-25f32).to_radians().cos());
    let sun = b.push("nodes", json!({ "name": "Sky", "rotation": [us, 0.0, 0.0, uc], "extensions": { "KHR_lights_punctual": { "light": 1 } } }));

    // A full turn about the axis (1, 1, 0)/√2 in quarter-turn keys, 2 s.
    let axis = [std::f32::consts::FRAC_1_SQRT_2, std::f32::consts::FRAC_1_SQRT_2, 0.0];
    let times = [0.0f32, 0.5, 1.0, 1.5, 2.0];
    let mut rot = Vec::new();
    for k in 0..5 {
        let half = (k as f32 * 0.25 * std::f32::consts::TAU) / 2.0;
        rot.extend([axis[0] * half.sin(), axis[1] * half.sin(), 0.0, half.cos()]);
    }
    let slide = [-2.0f32, 1.0, 0.0, -0.5, 1.0, 0.5, 0.5, 1.0, 0.0, -0.5, 1.0, -0.5, -2.0, 1.0, 0.0];
    // Flag weights: a cubic spline through 0, 1, -1, 1, 0 with zero tangents.
    let wave = [0.0f32, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, -1.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0];
    let cam_move = [0.0f32, 2.5, 9.0, 0.0, 2.5, 7.0];
    b.animation(
        "Action",
        &[
            (cube_n, "rotation", "LINEAR", &times, &rot),
            (cube_n, "translation", "LINEAR", &times, &slide),
            (flag_n, "weights", "CUBICSPLINE", &times, &wave),
            (camera, "translation", "LINEAR", &[0.0, 2.0], &cam_move),
        ],
    );
    b.scene(&[camera, floor_n, cube_n, flag_n, spot, sun]);
    b
}
