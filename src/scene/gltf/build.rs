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
