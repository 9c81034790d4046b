//! Objects: the `[[objects]]` tables (shape or deformation keys, transform keys,
//! material), the loaded [`ObjectMotion`] in scene time, and its bake into the
//! render-space [`Object`] of one frame.
//!
//! Baking (DESIGN.md §1): the object's own `K_obj` uniform keys sample its transform
//! track and local pose; its render-space keys are uniform at `t_k = k / K` with
//! `K = lcm(K_obj if it moves in the world, K_cam if the camera moves)` (the
//! [`Bake`] step), and a vertex at key `k` is
//! `camera_from_world(t_k) · world_from_object(t_k) · local_k`, each factor
//! interpolated linearly between its own samples where `t_k` falls between them. A
//! mesh whose render-space keys are all identical keeps a single key.

use super::include::AssetLink;
use super::load::{Baker, Loader, GIB};
use super::material::{load_material, ForObject, Material, MaterialRef};
use super::parse::{first_key, no_second_key, v3, Num, Splat3, Vec3Spec};
use super::shapes::{self, LocalMesh};
use super::source::{fmt3, KeyPath};
use super::SceneFile;
use crate::geometry::{
    lerp3, locate, normal_matrix, AxisAngle, Bake, MotionMesh, TooManyKeys, Track, TransformKey, MAX_TIME_STEPS,
};
use crate::error::printable;
use crate::{Error, Result};
use glam::{DAffine3, DVec3, Vec3};
use serde::de::{self, Deserializer, MapAccess, Visitor};
use serde::Deserialize;
use std::fmt;
use std::sync::Arc;

/// Largest sphere, in vertices (`(rings + 1) (sectors + 1)`), e.g. 2048 × 2046.
pub const MAX_SPHERE_VERTICES: u64 = 1 << 22;
/// Largest render-space geometry of a scene (vertex positions and normals at every
/// motion key, rest positions, uvs, triangles), in bytes.
pub const MAX_GEOMETRY_BYTES: u64 = 4 << 30;

/// One object of a frame: a render-space mesh, its material and what it does with
/// light. Objects are the unit of the paper's per-object visible lists and adaptivity.
#[derive(Debug, Clone)]
pub struct Object {
    pub name: String,
    /// Shared with the accelerators (never copied).
    pub mesh: Arc<MotionMesh>,
    pub material: Material,
    /// Whether the object blocks shadow rays.
    pub casts_shadows: bool,
}

/// Largest render-space coordinate magnitude accepted. Embree silently drops
/// triangles with a vertex beyond `1.844e18` (its `FLT_LARGE`), and `f32` products
/// of two coordinate differences (edge cross products, squared distances) overflow
/// beyond about `1.3e19`: geometry past this bound cannot be traced right, so the
/// loader refuses it, naming the object ([`coordinate_error`]).
pub const MAX_COORDINATE: f32 = 1e18;

/// Why render-space positions cannot be rendered, if they cannot: a coordinate
/// that is not finite or beyond [`MAX_COORDINATE`].
pub fn coordinate_error<'a>(positions: impl IntoIterator<Item = &'a Vec3>) -> Option<String> {
    let mut largest = 0.0f32;
    for p in positions {
        if !p.is_finite() {
            return Some("render-space positions are not finite (coordinates too large for f32)".into());
        }
        largest = largest.max(p.abs().max_element());
    }
    (largest > MAX_COORDINATE).then(|| {
        format!(
            "a render-space coordinate is {largest:e}, beyond ±{MAX_COORDINATE:e}, the largest staa can trace \
             (Embree drops vertices beyond 1.8e18 and f32 products of coordinates overflow); scale the scene \
             down or bring it nearer the camera"
        )
    })
}

// ---------------------------------------------------------------------------
// The file format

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

/// `gltf = "asset.glb", node = "Name"`: the mesh of one node of a glTF asset, with
/// its glTF animation (transforms, morph targets, skin), in the asset's world space.
#[derive(Debug, Clone, PartialEq)]
pub struct GltfShapeSpec {
    /// The asset, relative to the scene file.
    pub file: String,
    /// The node's name (or label, `node<i>`).
    pub node: Option<String>,
}

/// An object's `shape`.
#[derive(Debug, Clone)]
pub enum ShapeSpec {
    Quad(QuadSpec),
    Box(BoxSpec),
    Sphere(SphereSpec),
    /// A Wavefront OBJ file, relative to the scene file.
    Mesh(String),
    /// A node of a glTF asset.
    Gltf(GltfShapeSpec),
}

const SHAPES: &[&str] = &["quad", "box", "sphere", "mesh", "gltf"];

struct ShapeVisitor;

impl<'de> Visitor<'de> for ShapeVisitor {
    type Value = ShapeSpec;
    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        write!(f, "a shape table: {{ quad = {{ .. }} }}, {{ box = {{ .. }} }}, {{ sphere = {{ .. }} }}, {{ mesh = \"file.obj\" }} or {{ gltf = \"file.glb\", node = \"name\" }}")
    }
    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<ShapeSpec, A::Error> {
        let kind = first_key(&mut map, "shape", SHAPES)?;
        if kind == "gltf" || kind == "node" {
            // The one shape with two keys, in either order.
            let (mut file, mut node) = (None, None);
            let mut key = Some(kind);
            while let Some(k) = key {
                match k.as_str() {
                    "gltf" if file.is_none() => file = Some(map.next_value::<String>()?),
                    "node" if node.is_none() => node = Some(map.next_value::<String>()?),
                    "gltf" | "node" => return Err(de::Error::custom(format!("`shape` has `{k}` twice"))),
                    other => return Err(de::Error::unknown_field(other, &["gltf", "node"])),
                }
                key = map.next_key::<String>()?;
            }
            let Some(file) = file else {
                return Err(de::Error::custom("a glTF shape needs `gltf = \"file.glb\"` besides `node`"));
            };
            return Ok(ShapeSpec::Gltf(GltfShapeSpec { file, node }));
        }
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

// ---------------------------------------------------------------------------
// Loading: the object in scene time

/// An object loaded and checked, its motion still in scene time: baked per frame.
#[derive(Debug, Clone)]
pub(super) struct ObjectMotion {
    /// `objects.<i>` (or the `include`), for messages.
    path: KeyPath,
    name: String,
    /// The local mesh whose topology, rest positions, normals (whether there are
    /// any) and uvs the render-space mesh takes.
    first: Arc<LocalMesh>,
    source: ObjectSource,
    material: Material,
    /// For the `CryptoMaterial` layer.
    material_name: String,
    casts_shadows: bool,
}

/// Where an object's motion comes from.
#[derive(Debug, Clone)]
enum ObjectSource {
    /// The scene file: local pose keys in scene time (one shape, or OBJ deformation
    /// keys with one topology) and a transform track, sampled at `segments` keys.
    Toml { deform_times: Vec<f64>, meshes: Vec<Arc<LocalMesh>>, track: Track<TransformKey>, segments: u32 },
    /// A node of a glTF asset (its primitives merged), evaluated in the asset's world
    /// space and placed by `placement` (a `[[objects]]` transform; `None` for an
    /// `include`).
    Gltf { link: AssetLink, node: usize, primitives: Vec<usize>, placement: Option<Track<TransformKey>> },
}

impl ObjectMotion {
    pub(super) fn name(&self) -> &str {
        &self.name
    }

    pub(super) fn material_name(&self) -> &str {
        &self.material_name
    }

    /// An object of an `include`: node `node`'s `primitives` as one mesh (`first`, in
    /// bind pose), with the asset's motion.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn from_gltf(
        path: KeyPath,
        name: String,
        first: Arc<LocalMesh>,
        link: AssetLink,
        node: usize,
        primitives: Vec<usize>,
        (material, material_name): (Material, String),
        casts_shadows: bool,
    ) -> ObjectMotion {
        ObjectMotion {
            path,
            name,
            first,
            source: ObjectSource::Gltf { link, node, primitives, placement: None },
            material,
            material_name,
            casts_shadows,
        }
    }
}

/// Loads object `i` of `doc`: reads its geometry, checks its keys and material.
pub(super) fn load_object(ld: &mut Loader, doc: &SceneFile, i: usize, spec: &ObjectSpec) -> Result<ObjectMotion> {
    let path = KeyPath::root().key("objects").index(i);
    let name = spec.name.clone().unwrap_or_else(|| format!("object{i}"));
    let track = transform_track(ld, spec, &path)?;
    let segments = ld.segments(spec.motion_segments, &path.key("motion_segments"))?;
    let (first, source, quad_half, gltf_material) = match &spec.shape {
        Some(ShapeSpec::Gltf(g)) if spec.deform.is_none() => {
            let spath = path.key("shape");
            let fps = super::include::fps(ld, doc)?;
            let asset = ld.gltf(&g.file, None, &spath.key("gltf"))?;
            let node = super::include::mesh_node(ld, &asset, g.node.as_deref(), &spath)?;
            let (mesh, primitives, material) = super::include::node_mesh(ld, &asset, node, &spath)?;
            let link = AssetLink::new(asset, fps, spec.motion_segments.map(|_| segments));
            let placement = if spec.translate.is_none() && spec.rotate.is_none() && spec.scale.is_none() && spec.keys.is_empty() {
                None
            } else {
                Some(track)
            };
            (Arc::new(mesh), ObjectSource::Gltf { link, node, primitives, placement }, None, Some(material))
        }
        _ => {
            let Geometry { times: deform_times, meshes, quad_half } = geometry(ld, spec, &path)?;
            (meshes[0].clone(), ObjectSource::Toml { deform_times, meshes, track, segments }, quad_half, None)
        }
    };
    let has_uvs = first.uvs.is_some();
    let for_object = || ForObject { path: &path, name: &name, has_uvs };

    let material_name = match &spec.material {
        None => gltf_material.as_ref().map_or_else(|| "default".to_string(), |(_, n)| n.clone()),
        Some(MaterialRef::Named(m)) => m.clone(),
        Some(MaterialRef::Inline(_)) => format!("{name}.material"),
    };
    let material = match &spec.material {
        None => gltf_material.map(|(m, _)| m).unwrap_or_default(),
        Some(MaterialRef::Named(m)) => match doc.materials.get(m) {
            Some(ms) => {
                let mpath = KeyPath::root().key("materials").key(m);
                load_material(ld, ms, &mpath, quad_half, Some(for_object()))?
            }
            None => {
                let known: Vec<&str> = doc.materials.keys().map(String::as_str).collect();
                return Err(ld.err(
                    &path.key("material"),
                    if known.is_empty() {
                        format!("unknown material `{m}`: the scene defines no [materials]")
                    } else {
                        format!("unknown material `{m}` (defined: {})", known.join(", "))
                    },
                ));
            }
        },
        Some(MaterialRef::Inline(ms)) => load_material(ld, ms, &path.key("material"), quad_half, Some(for_object()))?,
    };
    let casts_shadows = spec.casts_shadows.unwrap_or(true);
    Ok(ObjectMotion { path, name, first, source, material, material_name, casts_shadows })
}

/// An object's local mesh keys in scene time (one for a rigid shape).
struct Geometry {
    times: Vec<f64>,
    meshes: Vec<Arc<LocalMesh>>,
    /// The quad's half extents (the checker's default offset).
    quad_half: Option<[f64; 2]>,
}

/// A built-in shape or OBJ; also the quad's half extents.
fn shape(ld: &mut Loader, shape: &ShapeSpec, path: &KeyPath) -> Result<(Arc<LocalMesh>, Option<[f64; 2]>)> {
    Ok(match shape {
        ShapeSpec::Quad(q) => {
            let (sx, sy) = (q.size[0].0, q.size[1].0);
            if sx < 0.0 || sy < 0.0 {
                return Err(ld.err(&path.key("quad").key("size"), format!("size [{sx}, {sy}] must not be negative")));
            }
            (Arc::new(shapes::quad(sx, sy)), Some([sx / 2.0, sy / 2.0]))
        }
        ShapeSpec::Box(b) => {
            let (min, max) = (v3(&b.min), v3(&b.max));
            if min.cmpgt(max).any() {
                return Err(ld.err(
                    &path.key("box").key("max"),
                    format!("max {} is below min {} on some axis", fmt3(max), fmt3(min)),
                ));
            }
            (Arc::new(shapes::cuboid(min, max, b.face_uvs.unwrap_or(false))), None)
        }
        ShapeSpec::Sphere(s) => {
            let sp = path.key("sphere");
            if s.radius.0 <= 0.0 {
                return Err(ld.err(&sp.key("radius"), format!("radius {} must be positive", s.radius.0)));
            }
            let rings = s.rings.unwrap_or(32);
            let sectors = s.sectors.unwrap_or(64);
            if rings < 2 {
                return Err(ld.err(&sp.key("rings"), "a sphere needs at least 2 rings"));
            }
            if sectors < 3 {
                return Err(ld.err(&sp.key("sectors"), "a sphere needs at least 3 sectors"));
            }
            let vertices = (rings as u64 + 1) * (sectors as u64 + 1);
            if vertices > MAX_SPHERE_VERTICES {
                // Positions, normals (f64) and uvs, plus 2 triangles per quad.
                let bytes = vertices * 56 + 2 * rings as u64 * sectors as u64 * 12;
                return Err(ld.err(
                    &sp,
                    format!(
                        "{rings} rings × {sectors} sectors = {vertices} vertices would need {:.1} GiB before \
                         motion; at most {MAX_SPHERE_VERTICES} vertices",
                        bytes as f64 / GIB
                    ),
                ));
            }
            (Arc::new(shapes::sphere(s.radius.0, rings, sectors)), None)
        }
        ShapeSpec::Mesh(name) => (ld.obj(name, &path.key("mesh"))?, None),
        ShapeSpec::Gltf(_) => return Err(ld.err(path, "a glTF shape has no `deform` keys (its motion is the asset's)")),
    })
}

/// The object's local mesh keys in scene time: one shape, or OBJ deformation keys
/// with the same topology.
fn geometry(ld: &mut Loader, spec: &ObjectSpec, path: &KeyPath) -> Result<Geometry> {
    match (&spec.shape, &spec.deform) {
        (Some(_), Some(_)) => Err(ld.err(&path.key("deform"), "an object has either `shape` or `deform`, not both")),
        (None, None) => Err(ld.err(path, "an object needs a `shape` (or `deform` keys)")),
        (Some(s), None) => {
            let (m, half) = shape(ld, s, &path.key("shape"))?;
            Ok(Geometry { times: vec![0.0], meshes: vec![m], quad_half: half })
        }
        (None, Some(keys)) => {
            let dpath = path.key("deform");
            if keys.is_empty() {
                return Err(ld.err(&dpath, "`deform` needs at least one key { time, mesh }"));
            }
            let times =
                ld.sorted_times(&keys.iter().map(|k| k.time).collect::<Vec<_>>(), |i| dpath.index(i).key("time"))?;
            let mut meshes: Vec<Arc<LocalMesh>> = Vec::with_capacity(keys.len());
            for (k, key) in keys.iter().enumerate() {
                let kpath = dpath.index(k).key("mesh");
                let m = ld.obj(&key.mesh, &kpath)?;
                if let Some(first) = meshes.first() {
                    if let Some(what) = topology_difference(first, &m) {
                        return Err(ld.err(
                            &kpath,
                            format!(
                                "deformation key {k} ({}) does not match key 0 ({}): {what}; \
                                 every key needs the same vertices and triangles",
                                key.mesh, keys[0].mesh
                            ),
                        ));
                    }
                }
                meshes.push(m);
            }
            Ok(Geometry { times, meshes, quad_half: None })
        }
    }
}

fn rotation(ld: &Loader, r: &RotateSpec, path: &KeyPath) -> Result<AxisAngle> {
    let axis = ld.unit(v3(&r.axis), &path.key("axis"))?;
    Ok(AxisAngle { axis, angle: r.angle.0.to_radians() })
}

fn transform_track(ld: &Loader, spec: &ObjectSpec, path: &KeyPath) -> Result<Track<TransformKey>> {
    let base = TransformKey {
        translate: spec.translate.as_ref().map_or(DVec3::ZERO, v3),
        rotate: match &spec.rotate {
            Some(r) => rotation(ld, r, &path.key("rotate"))?,
            None => AxisAngle::IDENTITY,
        },
        scale: spec.scale.as_ref().map_or(DVec3::ONE, Splat3::dvec3),
    };
    if spec.keys.is_empty() {
        return Ok(Track::constant(base));
    }
    let kp = path.key("keys");
    let times = ld.sorted_times(&spec.keys.iter().map(|k| k.time).collect::<Vec<_>>(), |i| kp.index(i).key("time"))?;
    let mut keys = Vec::with_capacity(spec.keys.len());
    let mut prev = base;
    for (i, k) in spec.keys.iter().enumerate() {
        let key = TransformKey {
            translate: k.translate.as_ref().map_or(prev.translate, v3),
            rotate: match &k.rotate {
                Some(r) => rotation(ld, r, &kp.index(i).key("rotate"))?,
                None => prev.rotate,
            },
            scale: k.scale.as_ref().map_or(prev.scale, Splat3::dvec3),
        };
        keys.push(key);
        prev = key;
    }
    Track::new(times, keys).ok_or_else(|| Error::Internal("a transform track without keys".into()))
}

/// What differs between the topology of deformation key 0 and another key.
pub(super) fn topology_difference(a: &LocalMesh, b: &LocalMesh) -> Option<String> {
    if a.positions.len() != b.positions.len() {
        return Some(format!("{} vertices instead of {}", b.positions.len(), a.positions.len()));
    }
    if a.triangles.len() != b.triangles.len() {
        return Some(format!("{} triangles instead of {}", b.triangles.len(), a.triangles.len()));
    }
    if let Some(t) = (0..a.triangles.len()).find(|&t| a.triangles[t] != b.triangles[t]) {
        return Some(format!("triangle {t} has vertices {:?} instead of {:?}", b.triangles[t], a.triangles[t]));
    }
    if a.normals.is_some() != b.normals.is_some() {
        return Some(if b.normals.is_some() {
            "it has normals, key 0 has none".into()
        } else {
            "it has no normals, key 0 has".into()
        });
    }
    if a.uvs.is_some() != b.uvs.is_some() {
        return Some(if b.uvs.is_some() {
            "it has texture coordinates, key 0 has none".into()
        } else {
            "it has no texture coordinates, key 0 has".into()
        });
    }
    None
}

// ---------------------------------------------------------------------------
// Baking: the object in render space at one frame

impl ObjectMotion {
    /// The render-space object over `bk`'s shutter, seen by its camera; counts its
    /// geometry against the scene's budget.
    pub(super) fn bake(&self, bk: &mut Baker<'_>) -> Result<Object> {
        match &self.source {
            ObjectSource::Toml { deform_times, meshes, track, segments } => {
                self.bake_toml(bk, deform_times, meshes, track, *segments)
            }
            ObjectSource::Gltf { link, node, primitives, placement } => {
                self.bake_gltf(bk, link, *node, primitives, placement.as_ref())
            }
        }
    }

    fn bake_toml(
        &self,
        bk: &mut Baker<'_>,
        deform_times: &[f64],
        meshes: &[Arc<LocalMesh>],
        track: &Track<TransformKey>,
        segments: u32,
    ) -> Result<Object> {
        let shutter = bk.shutter;

        // The object sampled at its own keys: world_from_object and the local pose.
        let local_at = |s: f64| -> (usize, f64) { locate(deform_times, s) };
        let world_at = |j: u32| -> (DAffine3, (usize, f64)) {
            let s = shutter.scene_time(j as f64 / segments as f64);
            (track.at(s), local_at(s))
        };
        let obj_samples: Vec<(DAffine3, (usize, f64))> = (0..=segments).map(world_at).collect();
        let local_positions = |(a, u): (usize, f64), v: usize| -> DVec3 {
            if u == 0.0 {
                meshes[a].positions[v]
            } else {
                lerp3(meshes[a].positions[v], meshes[a + 1].positions[v], u)
            }
        };
        let local_normal = |(a, u): (usize, f64), v: usize| -> Option<DVec3> {
            let n0 = meshes[a].normals.as_ref()?[v];
            if u == 0.0 {
                Some(n0)
            } else {
                Some(lerp3(n0, meshes[a + 1].normals.as_ref()?[v], u))
            }
        };
        let nv = self.first.positions.len();
        let world_pos = |j: usize, v: usize| obj_samples[j].0.transform_point3(local_positions(obj_samples[j].1, v));
        let world_nrm = |j: usize, v: usize| -> Option<DVec3> {
            let n = local_normal(obj_samples[j].1, v)?;
            Some((normal_matrix(&obj_samples[j].0.matrix3) * n).normalize_or_zero())
        };
        let obj_moving = (1..obj_samples.len()).any(|j| {
            obj_samples[j].0 != obj_samples[0].0
                || (obj_samples[j].1 != obj_samples[0].1
                    && (0..nv).any(|v| {
                        local_positions(obj_samples[j].1, v) != local_positions(obj_samples[0].1, v)
                            || local_normal(obj_samples[j].1, v) != local_normal(obj_samples[0].1, v)
                    }))
        });
        // A mirroring transform flips the winding: restore counter-clockwise fronts.
        let mirrored = obj_samples[0].0.matrix3.determinant() < 0.0;
        self.finish(bk, segments, obj_moving, world_pos, world_nrm, mirrored)
    }

    /// A glTF node: its primitives in the asset's world space at the object's own
    /// keys (glTF time = scene time / fps), then placed.
    fn bake_gltf(
        &self,
        bk: &mut Baker<'_>,
        link: &AssetLink,
        node: usize,
        primitives: &[usize],
        placement: Option<&Track<TransformKey>>,
    ) -> Result<Object> {
        let shutter = bk.shutter;
        let asset = &link.asset;
        let segments = link.segments(node, &shutter)?;
        let mut positions: Vec<Vec<DVec3>> = Vec::with_capacity(segments as usize + 1);
        let mut normals: Vec<Option<Vec<DVec3>>> = Vec::with_capacity(segments as usize + 1);
        let mut mirrored = false;
        for j in 0..=segments {
            let s = shutter.scene_time(j as f64 / segments as f64);
            let pose = asset.pose(link.tau(s));
            let place = placement.map(|t| t.at(s));
            let mut p = Vec::with_capacity(self.first.positions.len());
            let mut n = self.first.normals.as_ref().map(|_| Vec::with_capacity(self.first.positions.len()));
            for &prim in primitives {
                let at = asset.primitive_at(&pose, node, prim)?;
                match place {
                    None => p.extend(at.positions),
                    Some(m) => p.extend(at.positions.iter().map(|&x| m.transform_point3(x))),
                }
                if let (Some(n), Some(an)) = (n.as_mut(), at.normals) {
                    match place {
                        None => n.extend(an),
                        Some(m) => {
                            let nm = normal_matrix(&m.matrix3);
                            n.extend(an.iter().map(|&x| (nm * x).normalize_or_zero()))
                        }
                    }
                }
            }
            if j == 0 {
                mirrored = asset.front_is_clockwise(&pose, node) != place.is_some_and(|m| m.matrix3.determinant() < 0.0);
            }
            positions.push(p);
            normals.push(n);
        }
        let moving = positions.iter().any(|p| *p != positions[0]) || normals.iter().any(|n| *n != normals[0]);
        let world_pos = |j: usize, v: usize| positions[j][v];
        let world_nrm = |j: usize, v: usize| normals[j].as_ref().map(|n| n[v]);
        self.finish(bk, segments, moving, world_pos, world_nrm, mirrored)
    }

    /// The render-space mesh from world positions (and normals) at the object's own
    /// `segments + 1` keys, through the [`Bake`] step.
    fn finish(
        &self,
        bk: &mut Baker<'_>,
        segments: u32,
        obj_moving: bool,
        world_pos: impl Fn(usize, usize) -> DVec3,
        world_nrm: impl Fn(usize, usize) -> Option<DVec3>,
        mirrored: bool,
    ) -> Result<Object> {
        let (path, name, first) = (&self.path, &self.name, &self.first);
        let shown = printable(name);
        let nv = first.positions.len();
        let cam = bk.camera;
        let bake = Bake::new(segments, obj_moving, cam).map_err(|TooManyKeys { own, camera, segments: k }| {
            bk.ld.err(
                &path.key("motion_segments"),
                format!(
                    "object `{shown}`: {own} object segments seen by a camera with {camera} segments need \
                     lcm = {k} render-space segments, {} keys; Embree takes at most {MAX_TIME_STEPS} \
                     (make one count divide the other)",
                    k as u64 + 1
                ),
            )
        })?;
        let k = bake.segments();
        // What the render-space mesh will take, checked before it is built.
        let per_vertex = (k as u64 + 1) * if first.normals.is_some() { 24 } else { 12 }
            + 12
            + if first.uvs.is_some() { 8 } else { 0 };
        let bytes = nv as u64 * per_vertex + first.triangles.len() as u64 * 12;
        let before = bk.geometry_bytes;
        bk.geometry_bytes = before.saturating_add(bytes);
        if bk.geometry_bytes > MAX_GEOMETRY_BYTES {
            let others = if before > 0 {
                format!(", {:.2} GiB with the objects before it", bk.geometry_bytes as f64 / GIB)
            } else {
                String::new()
            };
            return Err(bk.ld.err(
                path,
                format!(
                    "object `{shown}`: {nv} vertices × {} motion keys and {} triangles need {:.2} GiB of render-space \
                     geometry{others}; at most {:.0} GiB per scene",
                    k + 1,
                    first.triangles.len(),
                    bytes as f64 / GIB,
                    MAX_GEOMETRY_BYTES as f64 / GIB
                ),
            ));
        }

        // Render-space keys.
        let mut keys: Vec<Vec<Vec3>> = Vec::with_capacity(k as usize + 1);
        let mut normals: Option<Vec<Vec<Vec3>>> = first.normals.as_ref().map(|_| Vec::with_capacity(k as usize + 1));
        for key in bake.keys() {
            let (j, u) = bake.own(key);
            let c = bake.camera_from_world(cam, key);
            let cn = normal_matrix(&c.matrix3);
            let pos: Vec<Vec3> = (0..nv)
                .map(|v| {
                    let w = if u == 0.0 { world_pos(j, v) } else { lerp3(world_pos(j, v), world_pos(j + 1, v), u) };
                    c.transform_point3(w).as_vec3()
                })
                .collect();
            keys.push(pos);
            if let Some(ns) = normals.as_mut() {
                let nk: Vec<Vec3> = (0..nv)
                    .map(|v| {
                        let a = world_nrm(j, v).unwrap_or(DVec3::ZERO);
                        let w = if u == 0.0 { a } else { lerp3(a, world_nrm(j + 1, v).unwrap_or(DVec3::ZERO), u) };
                        (cn * w).normalize_or_zero().as_vec3()
                    })
                    .collect();
                ns.push(nk);
            }
        }
        if keys.len() > 1
            && keys.iter().all(|kk| *kk == keys[0])
            && normals.as_ref().is_none_or(|ns| ns.iter().all(|n| *n == ns[0]))
        {
            keys.truncate(1);
            if let Some(ns) = normals.as_mut() {
                ns.truncate(1);
            }
        }

        if let Some(why) = coordinate_error(keys.iter().flatten()) {
            return Err(bk.ld.err(path, format!("object `{shown}`: {why}")));
        }

        let triangles =
            if mirrored { first.triangles.iter().map(|t| [t[0], t[2], t[1]]).collect() } else { first.triangles.clone() };

        let mut mesh =
            MotionMesh::new(keys, triangles)?.with_rest(first.positions.iter().map(|p| p.as_vec3()).collect())?;
        if let Some(normals) = normals {
            mesh = mesh.with_normals(normals)?;
        }
        if let Some(uvs) = &first.uvs {
            mesh = mesh.with_uvs(uvs.clone())?;
        }
        Ok(Object {
            name: name.clone(),
            mesh: Arc::new(mesh),
            material: self.material.clone(),
            casts_shadows: self.casts_shadows,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::load::tests::{close, load};

    #[test]
    fn static_object_has_one_key_in_camera_space() {
        let s = load(
            "[camera]\nposition = [0, 0, 4]\nlook_at = [0, 0, 0]\n\
             [[objects]]\nshape = { quad = { size = [2, 2] } }\ntranslate = [0, 0, -2]\n",
        )
        .unwrap();
        let m = &s.objects[0].mesh;
        assert!(m.is_static());
        assert_eq!(m.keys()[0][0], Vec3::new(-1.0, -1.0, -6.0));
        assert_eq!(m.rest()[0], Vec3::new(-1.0, -1.0, 0.0));
        assert!(m.normals().is_none());
    }

    #[test]
    fn too_many_keys_names_the_object() {
        let text = "[camera]\nmotion_segments = 100\n[[camera.keys]]\ntime = 0\n[[camera.keys]]\ntime = 1\nposition = [1, 0, 0]\n\
                    [[objects]]\nname = \"spinner\"\nshape = { quad = { size = [1, 1] } }\nmotion_segments = 3\n\
                    [[objects.keys]]\ntime = 0\n[[objects.keys]]\ntime = 1\ntranslate = [1, 0, 0]\n";
        let e = load(text).unwrap_err().to_string();
        assert!(e.contains("spinner") && e.contains("300"), "{e}");
        assert!(e.contains("test.toml:11:"), "{e}");
    }

    #[test]
    fn rotation_keys_spin_by_angle() {
        // 270° about Z over the shutter with 4 segments: key 2 is at 135°.
        let text = "[[objects]]\nshape = { quad = { size = [2, 2] } }\nmotion_segments = 4\ntranslate = [0, 0, -3]\n\
                    [[objects.keys]]\ntime = 0\nrotate = { axis = [0, 0, 1], angle = 0 }\n\
                    [[objects.keys]]\ntime = 1\nrotate = { axis = [0, 0, 2], angle = 270 }\n";
        let s = load(text).unwrap();
        let m = &s.objects[0].mesh;
        assert_eq!(m.segments(), 4);
        let v = m.keys()[2][1]; // local (1, -1, 0)
        let a = 135f32.to_radians();
        let want = Vec3::new(a.cos() + a.sin(), a.sin() - a.cos(), -3.0);
        assert!(close(v, want, 1e-6), "{v} vs {want}");
    }

    #[test]
    fn mirrored_objects_keep_front_faces_counter_clockwise() {
        let s = load("[[objects]]\nshape = { quad = { size = [2, 2] } }\nscale = [-1, 1, 1]\ntranslate = [0, 0, -3]\n")
            .unwrap();
        let m = &s.objects[0].mesh;
        let [a, b, c] = m.triangles()[0].map(|i| m.keys()[0][i as usize]);
        // Still front-facing (+Z, towards the eye).
        assert!((b - a).cross(c - a).z > 0.0);
    }

    #[test]
    fn smooth_normals_follow_the_transform() {
        let s = load(
            "[[objects]]\nshape = { sphere = { radius = 1, rings = 4, sectors = 4 } }\nscale = [2, 1, 1]\n\
             translate = [0, 0, -5]\nrotate = { axis = [0, 1, 0], angle = 90 }\n",
        )
        .unwrap();
        let m = &s.objects[0].mesh;
        let n = m.normals().unwrap();
        for (v, nv) in n[0].iter().enumerate() {
            // The normal is perpendicular to the surface's tangents: check against the
            // gradient of the implicit ellipsoid in render space.
            let p = m.keys()[0][v] - Vec3::new(0.0, 0.0, -5.0);
            // Rotated 90° about Y: world x = local z, world z = -local x (scaled by 2).
            let grad = Vec3::new(p.x, p.y, p.z / 4.0).normalize();
            assert!(close(*nv, grad, 1e-5), "vertex {v}: {nv} vs {grad}");
        }
    }

    #[test]
    fn one_key_shape_tables_deny_a_second_key() {
        let e = load("[[objects]]\nshape = { quad = { size = [1, 1] }, sphere = { radius = 1 } }\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains(":2:") && e.contains("found both `quad` and `sphere`"), "{e}");
        let e = load("[[objects]]\nshape = {}\n").unwrap_err().to_string();
        assert!(e.contains(":2:") && e.contains("empty table"), "{e}");
        let e = load("[[objects]]\nshape = \"quad\"\n").unwrap_err().to_string();
        assert!(e.contains("expected a shape table"), "{e}");
    }

    #[test]
    fn geometry_is_refused_before_it_is_built() {
        let e = load("[[objects]]\nshape = { sphere = { radius = 1, rings = 3000, sectors = 3000 } }\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains(":2:") && e.contains("9006001 vertices") && e.contains("GiB"), "{e}");
        // 2^21 vertices are fine as a sphere, not with 129 keys (6 GiB); the message
        // counts what the objects before it took.
        let text = "[[objects]]\nshape = { quad = { size = [1, 1] } }\n\
                    [[objects]]\nname = \"ball\"\nshape = { sphere = { radius = 1, rings = 1023, sectors = 2047 } }\n\
                    motion_segments = 128\n[[objects.keys]]\ntime = 0\n[[objects.keys]]\ntime = 1\ntranslate = [1, 0, 0]\n";
        let e = load(text).unwrap_err().to_string();
        assert!(e.contains(":3:") && e.contains("object `ball`: 2097152 vertices × 129 motion keys"), "{e}");
        assert!(
            e.contains("6.13 GiB") && e.contains("with the objects before it") && e.contains("at most 4 GiB"),
            "{e}"
        );
    }

    #[test]
    fn deformation_topology_difference_is_described() {
        let a = shapes::quad(1.0, 1.0);
        let mut b = a.clone();
        assert_eq!(topology_difference(&a, &b), None);
        b.triangles[1] = [0, 3, 2];
        assert!(topology_difference(&a, &b).unwrap().contains("triangle 1"));
        let c = shapes::cuboid(DVec3::ZERO, DVec3::ONE, false);
        assert!(topology_difference(&a, &c).unwrap().contains("8 vertices instead of 4"));
    }
}
