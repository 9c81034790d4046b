//! The TOML scene format (documented in `scenes/README.md`): the typed document that
//! serde reads, and the `--set` overrides applied to the text before it is read.
//!
//! This stage checks syntax, key names (unknown keys are denied everywhere), types,
//! enum values and that every number is finite; the errors carry the span serde
//! reports, turned into a line of the original file (or the `--set` override that
//! supplied the value) by [`super::source`]. Everything that needs more than one value
//! or a file on disk is checked by [`super::load`]. Nothing here touches the disk.

use super::source::{line_of_offset, line_text, KeyPath, Override, Seg, Source, SourceMap};
use crate::error::{Error, Location};
use serde::de::{self, Deserializer, MapAccess, SeqAccess, Visitor};
use serde::Deserialize;
use std::collections::BTreeMap;
use std::fmt;
use std::path::Path;

// ---------------------------------------------------------------------------
// Value types with their own rules

/// A finite number (TOML integer or float). `nan` and `inf` are rejected here, so
/// the error points at the value.
#[derive(Debug, Clone, Copy, PartialEq, PartialOrd)]
pub struct Num(pub f64);

struct NumVisitor;

impl Visitor<'_> for NumVisitor {
    type Value = Num;
    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        write!(f, "a finite number")
    }
    fn visit_i64<E: de::Error>(self, v: i64) -> Result<Num, E> {
        Ok(Num(v as f64))
    }
    fn visit_u64<E: de::Error>(self, v: u64) -> Result<Num, E> {
        Ok(Num(v as f64))
    }
    fn visit_f64<E: de::Error>(self, v: f64) -> Result<Num, E> {
        if v.is_finite() {
            Ok(Num(v))
        } else {
            Err(E::custom(format!("expected a finite number, found {v}")))
        }
    }
}

impl<'de> Deserialize<'de> for Num {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        d.deserialize_any(NumVisitor)
    }
}

/// Three numbers, written either as one number (all three equal) or as `[a, b, c]`:
/// colours (`0.5` is grey) and scales (`2` is uniform).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Splat3(pub [f64; 3]);

struct Splat3Visitor;

impl<'de> Visitor<'de> for Splat3Visitor {
    type Value = Splat3;
    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        write!(f, "a number or an array of 3 numbers")
    }
    fn visit_i64<E: de::Error>(self, v: i64) -> Result<Splat3, E> {
        Ok(Splat3([v as f64; 3]))
    }
    fn visit_u64<E: de::Error>(self, v: u64) -> Result<Splat3, E> {
        Ok(Splat3([v as f64; 3]))
    }
    fn visit_f64<E: de::Error>(self, v: f64) -> Result<Splat3, E> {
        NumVisitor.visit_f64(v).map(|n| Splat3([n.0; 3]))
    }
    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Splat3, A::Error> {
        let mut out = [0.0; 3];
        for (i, o) in out.iter_mut().enumerate() {
            match seq.next_element::<Num>()? {
                Some(n) => *o = n.0,
                None => return Err(de::Error::invalid_length(i, &self)),
            }
        }
        if seq.next_element::<de::IgnoredAny>()?.is_some() {
            return Err(de::Error::custom("expected a number or an array of 3 numbers, found more than 3"));
        }
        Ok(Splat3(out))
    }
}

impl<'de> Deserialize<'de> for Splat3 {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        d.deserialize_any(Splat3Visitor)
    }
}

pub type Vec3Spec = [Num; 3];

// ---------------------------------------------------------------------------
// The document

/// The whole scene file.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneFile {
    /// Radiance of rays that hit nothing.
    pub background: Option<Splat3>,
    #[serde(default)]
    pub render: RenderSpec,
    #[serde(default)]
    pub shutter: ShutterSpec,
    #[serde(default)]
    pub camera: CameraSpec,
    #[serde(default)]
    pub materials: BTreeMap<String, MaterialSpec>,
    #[serde(default)]
    pub objects: Vec<ObjectSpec>,
    #[serde(default)]
    pub lights: Vec<LightSpec>,
    #[serde(default)]
    pub output: OutputSpec,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum MethodSpec {
    Analytic,
    Stochastic,
    Instantaneous,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum AccelSpec {
    Embree,
    Bvh,
    #[serde(alias = "brute_force")]
    Brute,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PixelFilterKindSpec {
    Box,
    Triangle,
    Gaussian,
    Mitchell,
}

/// `pixel_filter = { type = "gaussian", width = 3 }`.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PixelFilterSpec {
    /// Default: box.
    #[serde(rename = "type")]
    pub kind: Option<PixelFilterKindSpec>,
    /// Full support in pixels; defaults per kind (see the README).
    pub width: Option<Num>,
}

/// `temporal_filter = "box" | "tent" | { curve = [[t, w], ...] }`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TemporalFilterSpec {
    Box,
    Tent,
    Curve(Vec<[Num; 2]>),
}

/// The `[render]` table; every key optional.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RenderSpec {
    pub width: Option<u32>,
    pub height: Option<u32>,
    pub method: Option<MethodSpec>,
    pub spp: Option<u32>,
    pub visibility_samples: Option<u32>,
    pub shading_samples: Option<u32>,
    pub visibility_adaptive: Option<u32>,
    pub visibility_contrast: Option<Num>,
    pub shading_adaptive: Option<u32>,
    pub shading_samples_adaptive: Option<u32>,
    pub shading_contrast: Option<Splat3>,
    pub seed: Option<u64>,
    pub pixel_filter: Option<PixelFilterSpec>,
    pub temporal_filter: Option<TemporalFilterSpec>,
    pub instant_time: Option<Num>,
    pub accel: Option<AccelSpec>,
    pub tile_size: Option<u32>,
    /// The frame being rendered (scene time of its start); the shutter is relative
    /// to it. `staa render --frames` sets it per frame.
    pub frame: Option<Num>,
}

/// `[shutter]`: scene times (frames) at `t = 0` and `t = 1`, relative to
/// `render.frame`.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ShutterSpec {
    pub open: Option<Num>,
    pub close: Option<Num>,
}

/// One `[[camera.keys]]` entry; what it leaves out holds the previous key's value.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraKeySpec {
    pub time: Num,
    pub position: Option<Vec3Spec>,
    pub look_at: Option<Vec3Spec>,
    pub up: Option<Vec3Spec>,
}

/// `[camera]`. The top-level `position`/`look_at`/`up` are the camera's state
/// before its first key (or always, without keys).
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraSpec {
    /// Vertical field of view in degrees.
    pub fov: Option<Num>,
    pub position: Option<Vec3Spec>,
    pub look_at: Option<Vec3Spec>,
    pub up: Option<Vec3Spec>,
    pub motion_segments: Option<u32>,
    #[serde(default)]
    pub keys: Vec<CameraKeySpec>,
}

/// `{ cell = 0.25, offset = [1, 1], even = 0.8, odd = 0.2 }`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CheckerSpec {
    pub cell: Num,
    pub offset: Option<[Num; 2]>,
    pub even: Splat3,
    pub odd: Splat3,
}

/// The table forms of an albedo: `{ checker = {...} }` or `{ texture = "file.png" }`.
const ALBEDO_TABLES: &[&str] = &["checker", "texture"];

/// The key of a table that must have exactly one (`{ KIND = ... }`, a variant).
fn first_key<'de, A: MapAccess<'de>>(
    map: &mut A,
    what: &str,
    kinds: &'static [&'static str],
) -> Result<String, A::Error> {
    match map.next_key::<String>()? {
        Some(k) => Ok(k),
        None => Err(de::Error::custom(format!(
            "`{what}` takes a table with one key (`{}`), found an empty table",
            kinds.join("`, `")
        ))),
    }
}

/// Fails if a one-key table has a second key (serde's derived enums would ignore it).
fn no_second_key<'de, A: MapAccess<'de>>(map: &mut A, what: &str, first: &str) -> Result<(), A::Error> {
    match map.next_key::<String>()? {
        Some(k) => {
            Err(de::Error::custom(format!("`{what}` takes a table with one key, found both `{first}` and `{k}`")))
        }
        None => Ok(()),
    }
}

/// A material's albedo: a number (grey), `[r, g, b]`, a checker or a texture.
#[derive(Debug, Clone)]
pub enum AlbedoSpec {
    Constant(Splat3),
    Checker(CheckerSpec),
    Texture(String),
}

struct AlbedoVisitor;

impl<'de> Visitor<'de> for AlbedoVisitor {
    type Value = AlbedoSpec;
    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        write!(f, "a number, [r, g, b], {{ checker = {{ ... }} }} or {{ texture = \"file.png\" }}")
    }
    fn visit_i64<E: de::Error>(self, v: i64) -> Result<AlbedoSpec, E> {
        Splat3Visitor.visit_i64(v).map(AlbedoSpec::Constant)
    }
    fn visit_u64<E: de::Error>(self, v: u64) -> Result<AlbedoSpec, E> {
        Splat3Visitor.visit_u64(v).map(AlbedoSpec::Constant)
    }
    fn visit_f64<E: de::Error>(self, v: f64) -> Result<AlbedoSpec, E> {
        Splat3Visitor.visit_f64(v).map(AlbedoSpec::Constant)
    }
    fn visit_seq<A: SeqAccess<'de>>(self, seq: A) -> Result<AlbedoSpec, A::Error> {
        Splat3Visitor.visit_seq(seq).map(AlbedoSpec::Constant)
    }
    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<AlbedoSpec, A::Error> {
        let kind = first_key(&mut map, "albedo", ALBEDO_TABLES)?;
        let albedo = match kind.as_str() {
            "checker" => AlbedoSpec::Checker(map.next_value()?),
            "texture" => AlbedoSpec::Texture(map.next_value()?),
            other => return Err(de::Error::unknown_variant(other, ALBEDO_TABLES)),
        };
        no_second_key(&mut map, "albedo", &kind)?;
        Ok(albedo)
    }
}

impl<'de> Deserialize<'de> for AlbedoSpec {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        d.deserialize_any(AlbedoVisitor)
    }
}

/// `specular = { color = 0.04, exponent = 64 }`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpecularSpec {
    pub color: Splat3,
    pub exponent: Num,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MaterialSpec {
    /// Default: grey 0.5.
    pub albedo: Option<AlbedoSpec>,
    pub specular: Option<SpecularSpec>,
}

/// An object's `material`: the name of a `[materials]` entry, or an inline table.
#[derive(Debug, Clone)]
pub enum MaterialRef {
    Named(String),
    Inline(MaterialSpec),
}

struct MaterialRefVisitor;

impl<'de> Visitor<'de> for MaterialRefVisitor {
    type Value = MaterialRef;
    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        write!(f, "a material name or a material table")
    }
    fn visit_str<E: de::Error>(self, v: &str) -> Result<MaterialRef, E> {
        Ok(MaterialRef::Named(v.to_string()))
    }
    fn visit_map<A: MapAccess<'de>>(self, map: A) -> Result<MaterialRef, A::Error> {
        MaterialSpec::deserialize(de::value::MapAccessDeserializer::new(map)).map(MaterialRef::Inline)
    }
}

impl<'de> Deserialize<'de> for MaterialRef {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        d.deserialize_any(MaterialRefVisitor)
    }
}

/// `quad = { size = [sx, sy] }`: `x ∈ [-sx/2, sx/2]`, `y ∈ [-sy/2, sy/2]`, `z = 0`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct QuadSpec {
    pub size: [Num; 2],
}

/// `box = { min = [..], max = [..], face_uvs = false }`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoxSpec {
    pub min: Vec3Spec,
    pub max: Vec3Spec,
    /// 24 vertices with a `[0, 1]²` uv square per face instead of 8 shared corners.
    pub face_uvs: Option<bool>,
}

/// `sphere = { radius = 1, rings = 32, sectors = 64 }`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SphereSpec {
    pub radius: Num,
    pub rings: Option<u32>,
    pub sectors: Option<u32>,
}

/// An object's `shape`.
#[derive(Debug, Clone)]
pub enum ShapeSpec {
    Quad(QuadSpec),
    Box(BoxSpec),
    Sphere(SphereSpec),
    /// A Wavefront OBJ file, relative to the scene file.
    Mesh(String),
}

const SHAPES: &[&str] = &["quad", "box", "sphere", "mesh"];

struct ShapeVisitor;

impl<'de> Visitor<'de> for ShapeVisitor {
    type Value = ShapeSpec;
    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        write!(f, "a shape table: {{ quad = {{ .. }} }}, {{ box = {{ .. }} }}, {{ sphere = {{ .. }} }} or {{ mesh = \"file.obj\" }}")
    }
    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<ShapeSpec, A::Error> {
        let kind = first_key(&mut map, "shape", SHAPES)?;
        let shape = match kind.as_str() {
            "quad" => ShapeSpec::Quad(map.next_value()?),
            "box" => ShapeSpec::Box(map.next_value()?),
            "sphere" => ShapeSpec::Sphere(map.next_value()?),
            "mesh" => ShapeSpec::Mesh(map.next_value()?),
            other => return Err(de::Error::unknown_variant(other, SHAPES)),
        };
        no_second_key(&mut map, "shape", &kind)?;
        Ok(shape)
    }
}

impl<'de> Deserialize<'de> for ShapeSpec {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        d.deserialize_any(ShapeVisitor)
    }
}

/// `rotate = { axis = [x, y, z], angle = degrees }`.
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RotateSpec {
    pub axis: Vec3Spec,
    pub angle: Num,
}

/// One `[[objects.keys]]` entry; what it leaves out holds the previous key's value.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TransformKeySpec {
    pub time: Num,
    pub translate: Option<Vec3Spec>,
    pub rotate: Option<RotateSpec>,
    pub scale: Option<Splat3>,
}

/// One deformation key: the object's local mesh at a scene time.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DeformKeySpec {
    pub time: Num,
    pub mesh: String,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObjectSpec {
    pub name: Option<String>,
    pub shape: Option<ShapeSpec>,
    pub deform: Option<Vec<DeformKeySpec>>,
    pub material: Option<MaterialRef>,
    pub motion_segments: Option<u32>,
    pub casts_shadows: Option<bool>,
    /// The transform before the first key (or always, without keys).
    pub translate: Option<Vec3Spec>,
    pub rotate: Option<RotateSpec>,
    pub scale: Option<Splat3>,
    #[serde(default)]
    pub keys: Vec<TransformKeySpec>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum LightKindSpec {
    Sun,
    Point,
    Spot,
}

/// One `[[lights.keys]]` entry; what it leaves out holds the previous key's value.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LightKeySpec {
    pub time: Num,
    pub position: Option<Vec3Spec>,
    pub direction: Option<Vec3Spec>,
    pub axis: Option<Vec3Spec>,
    pub intensity: Option<Splat3>,
    pub irradiance: Option<Splat3>,
}

/// A light. Which keys apply depends on `type` (checked by the loader).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LightSpec {
    #[serde(rename = "type")]
    pub kind: LightKindSpec,
    pub name: Option<String>,
    pub position: Option<Vec3Spec>,
    pub direction: Option<Vec3Spec>,
    pub axis: Option<Vec3Spec>,
    pub half_angle: Option<Num>,
    pub intensity: Option<Splat3>,
    pub irradiance: Option<Splat3>,
    pub color: Option<Splat3>,
    pub casts_shadows: Option<bool>,
    pub motion_segments: Option<u32>,
    #[serde(default)]
    pub keys: Vec<LightKeySpec>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
pub enum AovSpec {
    #[serde(rename = "Z", alias = "z", alias = "depth")]
    Depth,
    #[serde(rename = "motion")]
    Motion,
    #[serde(rename = "id")]
    Id,
    #[serde(rename = "coverage")]
    Coverage,
    #[serde(rename = "samples")]
    Samples,
}

#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutputSpec {
    pub path: Option<String>,
    pub aovs: Option<Vec<AovSpec>>,
}

// ---------------------------------------------------------------------------
// Reading the text

/// Parses `--set` overrides (`key=value`, dotted TOML keys) into key paths.
/// Numeric segments index arrays; where they meet a table they are keys.
pub fn parse_overrides(overrides: &[(String, String)]) -> crate::Result<Vec<Override>> {
    overrides
        .iter()
        .map(|(k, v)| {
            let text = format!("{k}={v}");
            // `toml` checks the key first (see `read_document`).
            if let Err(e) = toml::from_str::<toml::Table>(&format!("{} = 0", k.trim())) {
                return Err(Error::invalid(format!(
                    "--set {text}: `{k}` is not a dotted TOML key: {}",
                    e.message().trim()
                )));
            }
            let keys = toml_edit::Key::parse(k.trim()).map_err(|e| {
                Error::invalid(format!("--set {text}: `{k}` is not a dotted TOML key: {}", e.message()))
            })?;
            let path = KeyPath(
                keys.iter()
                    .map(|key| match key.get().parse::<usize>() {
                        Ok(i) if key.get().bytes().all(|b| b.is_ascii_digit()) => Seg::Index(i),
                        _ => Seg::Key(key.get().to_string()),
                    })
                    .collect(),
            );
            if path.0.is_empty() {
                return Err(Error::invalid(format!("--set {text}: empty key")));
            }
            Ok(Override { path, text })
        })
        .collect()
}

/// The value of an override: a TOML value if it parses as one, else the string.
/// (`toml` checks it before toml_edit sees it, as in [`read_document`].)
fn override_value(v: &str) -> toml_edit::Value {
    let v = v.trim();
    match v.parse::<toml::Value>() {
        Ok(_) => v.parse::<toml_edit::Value>().unwrap_or_else(|_| toml_edit::Value::from(v)),
        Err(_) => toml_edit::Value::from(v),
    }
}

fn seg_key(seg: &Seg) -> String {
    match seg {
        Seg::Key(k) => k.clone(),
        Seg::Index(i) => i.to_string(),
    }
}

/// Applies one override to the document: walks the path (creating missing tables
/// on the way) and sets the value at its end.
fn apply_override(doc: &mut toml_edit::DocumentMut, o: &Override, value: &str) -> Result<(), String> {
    set_in_item(doc.as_item_mut(), &o.path.0, value, &o.path, 0)
}

/// Continues an override inside a `[table]` (reached through an array of tables).
fn set_in_table(
    t: &mut toml_edit::Table,
    rest: &[Seg],
    value: &str,
    full: &KeyPath,
    depth: usize,
) -> Result<(), String> {
    use toml_edit::Item;
    let Some((first, tail)) = rest.split_first() else {
        return Err(format!("`{full}` is a table entry; set its keys instead"));
    };
    let k = seg_key(first);
    if tail.is_empty() {
        t.insert(&k, Item::Value(override_value(value)));
        return Ok(());
    }
    if !t.contains_key(&k) {
        let mut sub = toml_edit::Table::new();
        sub.set_implicit(true);
        t.insert(&k, Item::Table(sub));
    }
    let item = t.get_mut(&k).ok_or_else(|| format!("cannot set `{full}`"))?;
    set_in_item(item, tail, value, full, depth + 1)
}

fn set_in_item(
    item: &mut toml_edit::Item,
    rest: &[Seg],
    value: &str,
    full: &KeyPath,
    depth: usize,
) -> Result<(), String> {
    use toml_edit::Item;
    match item {
        Item::Table(t) => set_in_table(t, rest, value, full, depth),
        Item::Value(v) => set_in_value(v, rest, value, full, depth),
        Item::ArrayOfTables(a) => {
            let Some((Seg::Index(i), tail)) = rest.split_first() else {
                return Err(format!("`{}` is an array: index it with a number", KeyPath(full.0[..depth].to_vec())));
            };
            let len = a.len();
            match a.get_mut(*i) {
                Some(t) => set_in_table(t, tail, value, full, depth + 1),
                None => Err(format!(
                    "`{}` has {len} entries, so index {i} is out of range",
                    KeyPath(full.0[..depth].to_vec())
                )),
            }
        }
        Item::None => Err(format!("cannot set `{full}`")),
    }
}

/// Continues an override inside a value (inline table or array).
fn set_in_value(
    v: &mut toml_edit::Value,
    rest: &[Seg],
    value: &str,
    full: &KeyPath,
    depth: usize,
) -> Result<(), String> {
    use toml_edit::Value;
    let Some((first, tail)) = rest.split_first() else {
        *v = override_value(value);
        return Ok(());
    };
    let here = KeyPath(full.0[..depth].to_vec());
    match v {
        Value::InlineTable(t) => {
            let k = seg_key(first);
            if tail.is_empty() {
                t.insert(&k, override_value(value));
                return Ok(());
            }
            if !t.contains_key(&k) {
                t.insert(&k, Value::InlineTable(toml_edit::InlineTable::new()));
            }
            match t.get_mut(&k) {
                Some(inner) => set_in_value(inner, tail, value, full, depth + 1),
                None => Err(format!("cannot set `{full}`")),
            }
        }
        Value::Array(a) => {
            let Seg::Index(i) = first else {
                return Err(format!("`{here}` is an array: index it with a number"));
            };
            let len = a.len();
            match a.get_mut(*i) {
                Some(inner) => set_in_value(inner, tail, value, full, depth + 1),
                None => Err(format!("`{here}` has {len} entries, so index {i} is out of range")),
            }
        }
        _ => Err(format!("`{here}` is a plain value, so `{full}` cannot be set")),
    }
}

/// The typed document of a scene text, with `--set` overrides applied.
///
/// Syntax and deserialization errors are [`Error::Invalid`] at the file and line
/// (quoting the line), or naming the `--set` override responsible.
pub fn read_document(file: &Path, text: &str, overrides: &[(String, String)]) -> crate::Result<(SceneFile, Source)> {
    let parsed = parse_overrides(overrides)?;

    // Syntax first, on the original text, by `toml` (the parser that reads the
    // document below). Only text it accepts goes to toml_edit (the source map, the
    // overrides): toml_edit's document builder panics on some invalid input
    // (fuzz/README.md, Findings).
    if let Err(e) = toml::from_str::<toml::Table>(text) {
        let line = e.span().map(|s| line_of_offset(text, s.start));
        return Err(syntax_error(file, text, line, e.message()));
    }
    let source = Source::new(file, text, parsed.clone());

    let effective = if parsed.is_empty() {
        text.to_string()
    } else {
        let mut doc = text
            .parse::<toml_edit::DocumentMut>()
            .map_err(|e| Error::invalid_at(file, None, e.message().to_string()))?;
        for (o, (_, v)) in parsed.iter().zip(overrides) {
            apply_override(&mut doc, o, v).map_err(|m| Error::Invalid {
                at: Some(Location { file: file.to_path_buf(), line: None }),
                message: format!("--set {}: {m}", o.text),
            })?;
        }
        doc.to_string()
    };

    match toml::from_str::<SceneFile>(&effective) {
        Ok(doc) => Ok((doc, source)),
        Err(e) => Err(deserialize_error(&source, &effective, &e)),
    }
}

fn syntax_error(file: &Path, text: &str, line: Option<usize>, message: &str) -> Error {
    let quoted = line.and_then(|l| line_text(text, l)).filter(|s| !s.is_empty());
    let message = match quoted {
        Some(q) => format!("TOML syntax error: {}\n    {q}", message.trim()),
        None => format!("TOML syntax error: {}", message.trim()),
    };
    Error::invalid_at(file, line, message)
}

/// Maps a serde error on the effective text back to the original file.
fn deserialize_error(source: &Source, effective: &str, e: &toml::de::Error) -> Error {
    let message = e.message().trim().to_string();
    let Some(span) = e.span() else {
        return Error::invalid_at(&source.file, None, message);
    };
    if source.overrides.is_empty() {
        let line = line_of_offset(effective, span.start);
        let message = match line_text(effective, line).filter(|s| !s.is_empty()) {
            Some(q) => format!("{message}\n    {q}"),
            None => message,
        };
        return Error::invalid_at(&source.file, Some(line), message);
    }
    match SourceMap::new(effective).path_at(span.start) {
        Some(path) => {
            let (at, o) = source.location(&path);
            let message = match o {
                Some(o) => format!("--set {}: {message}", o.text),
                None => match at.line.and_then(|l| line_text(source.map.text(), l)).filter(|s| !s.is_empty()) {
                    Some(q) => format!("{message}\n    {q}"),
                    None => message,
                },
            };
            Error::Invalid { at: Some(at), message }
        }
        None => Error::invalid_at(&source.file, None, message),
    }
}
