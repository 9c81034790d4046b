//! glTF 2.0 assets (`.glb`, `.gltf`): reading, validation, and evaluation at any
//! glTF time `τ` (seconds).
//!
//! Why it exists: production scenes come from Blender, Maya or Houdini, whose
//! exporters write glTF. This module turns such a file into plain data — node
//! world transforms, mesh primitives' world-space positions and normals, the
//! camera and the `KHR_lights_punctual` lights, all at a chosen `τ`, and the
//! materials — with types of its own, independent of [`crate::scene::Scene`]. Baking
//! that into staa's render-space motion keys (glTF time `τ` seconds is scene time
//! `τ · fps` frames) is the caller's step; [`Asset::motion_keys`] says how many
//! uniform keys an animated node needs over a time interval.
//!
//! What it may touch: the asset file and the files it names by relative URI
//! (buffers, images), nothing else. It uses the `gltf` crate for the JSON document
//! and its index checks, and reads buffers, accessors and images itself, so that
//! every length is checked against the bytes present and the memory budget
//! ([`MAX_ASSET_BYTES`]) before anything is allocated.
//!
//! How the parts relate:
//!
//! * `read.rs` — the `.glb` container (header and chunk lengths), the JSON, the
//!   crate's validation, `extensionsRequired`, buffers from the `BIN` chunk, `data:`
//!   URIs or files.
//! * `accessor.rs` — typed accessor reading: strides, sparse accessors, the
//!   component types of `KHR_mesh_quantization`, finite floats.
//! * `load.rs` — the node forest (one parent per node, no cycles), the default
//!   scene, meshes (triangles only), morph targets, skins, cameras, lights and the
//!   animation channels, all checked once here so that evaluation cannot fail on
//!   the input.
//! * `anim.rs` — keyframe interpolation (`STEP`, `LINEAR`, `CUBICSPLINE`; shortest-arc
//!   rotations).
//! * `eval.rs` — a [`Pose`] at `τ` (world transforms, morph weights) and what
//!   follows from it: [`PrimitiveAt`], [`CameraAt`], [`LightAt`].
//! * `material.rs` — [`Material`]s as plain data, base colour images decoded
//!   (sRGB to linear).
//! * `keys.rs` — [`Asset::motion_keys`]: uniform motion segments for an interval.
//! * `build.rs` — [`build::Builder`], a small glTF writer for tests, fuzz seeds and
//!   sample scenes.
//!
//! Conventions (glTF 2.0 §3.4, §3.5): right-handed, `+Y` up, metres; a camera looks
//! down its local `−Z` with `+Y` up (the same as staa's render space), a light
//! shines down its local `−Z`. A node's local transform is `T · R · S` (or its
//! `matrix`); world transforms compose parent first. A skinned primitive's vertices
//! are `Σ_k w_k · world(joint_k) · inverseBind_k · p` — the transform of the node
//! holding the mesh is ignored (§3.7.3.3); a vertex whose weights are all zero
//! follows that node instead (what Blender shows for a vertex outside every vertex
//! group). Morph targets add `Σ_i w_i Δ_i` to positions and normals before skinning;
//! normals are then transformed by the inverse transpose and normalised. glTF
//! normals are taken as given, never recomputed; a primitive without normals is
//! flat-shaded. Texture coordinates are as stored: `(0, 0)` is the top-left corner
//! of the image.
//!
//! Animations: by default every animation of the file plays at once (what an
//! exporter writes for one scene: one animation per object or action); two
//! animations that drive the same property of the same node are an error unless
//! [`LoadOptions::animation`] picks one.

pub mod anim;
pub mod build;
mod accessor;
mod eval;
mod keys;
mod load;
mod material;
mod read;

pub use eval::{CameraAt, LightAt, Pose, PrimitiveAt};
pub use keys::{choose_segments, KeyRule, MotionKeys, SAMPLES_PER_SEGMENT};
pub use material::{AlphaMode, Image, Material, Specular, TextureRef, Wrap};

use crate::error::Result;
use anim::Track;
use glam::{DAffine3, DQuat, DVec3, Vec2, Vec3};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The extensions staa reads; any other in `extensionsRequired` is an error naming it.
pub const SUPPORTED_EXTENSIONS: &[&str] = &["KHR_lights_punctual", "KHR_materials_specular", "KHR_mesh_quantization"];

/// Largest memory one asset may take: the file, its buffers and images, and what is
/// decoded from them (the same 4 GiB as a scene's render-space geometry).
pub const MAX_ASSET_BYTES: u64 = 4 << 30;

/// Largest element count of one accessor (vertices, indices, keyframes).
pub const MAX_ELEMENTS: u64 = 1 << 26;

/// Choices made when loading.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct LoadOptions {
    /// Play only the animation of this name (or `animation<i>` label); `None`
    /// plays them all.
    pub animation: Option<String>,
}

/// A node's transform relative to its parent.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LocalTransform {
    /// An explicit matrix (never animated: glTF forbids animating such a node).
    Matrix(DAffine3),
    /// Translation, rotation (unit quaternion) and scale: `T · R · S`.
    Trs { translation: DVec3, rotation: DQuat, scale: DVec3 },
}

/// A node of the glTF node forest.
#[derive(Debug, Clone, PartialEq)]
pub struct Node {
    pub name: Option<String>,
    /// Unique among the asset's nodes: the name, `node<i>` without one, and
    /// `#<i>` appended where names repeat.
    pub label: String,
    pub parent: Option<usize>,
    pub children: Vec<usize>,
    pub mesh: Option<usize>,
    pub skin: Option<usize>,
    pub camera: Option<usize>,
    pub light: Option<usize>,
    /// The rest transform (animation channels override its parts).
    pub local: LocalTransform,
    /// Morph target weights when not animated (the node's, else the mesh's, else 0).
    pub weights: Vec<f64>,
}

/// One morph target of a primitive: displacements added per unit of weight.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct MorphTarget {
    pub positions: Option<Vec<Vec3>>,
    pub normals: Option<Vec<Vec3>>,
}

/// Skin influences of a primitive's vertices: `per_vertex` (joint, weight) pairs for
/// each vertex (4 per `JOINTS_n`/`WEIGHTS_n` set), joints as indices into the
/// skin's joint list.
#[derive(Debug, Clone, PartialEq)]
pub struct Influences {
    pub per_vertex: usize,
    pub joints: Vec<u32>,
    pub weights: Vec<f32>,
}

/// A triangle mesh primitive in its mesh's frame (bind pose).
#[derive(Debug, Clone, PartialEq)]
pub struct Primitive {
    pub material: Option<usize>,
    pub positions: Vec<Vec3>,
    pub normals: Option<Vec<Vec3>>,
    /// `TEXCOORD_n` sets by `n`.
    pub texcoords: BTreeMap<u32, Vec<Vec2>>,
    /// Counter-clockwise seen from the front, in the mesh's frame.
    pub triangles: Vec<[u32; 3]>,
    pub targets: Vec<MorphTarget>,
    pub influences: Option<Influences>,
}

/// A mesh: its primitives share the morph targets' count and weights.
#[derive(Debug, Clone, PartialEq)]
pub struct Mesh {
    pub name: Option<String>,
    pub primitives: Vec<Primitive>,
    /// Number of morph targets of every primitive.
    pub targets: usize,
}

/// A skin: joints (node indices) and their inverse bind matrices.
#[derive(Debug, Clone, PartialEq)]
pub struct Skin {
    pub name: Option<String>,
    pub joints: Vec<usize>,
    pub inverse_bind: Vec<DAffine3>,
}

/// A glTF camera's projection.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Projection {
    /// Vertical field of view in radians, `0 < yfov < π`.
    Perspective { yfov: f64, aspect_ratio: Option<f64>, znear: f64, zfar: Option<f64> },
    Orthographic { xmag: f64, ymag: f64, znear: f64, zfar: f64 },
}

#[derive(Debug, Clone, PartialEq)]
pub struct Camera {
    pub name: Option<String>,
    pub projection: Projection,
}

/// A `KHR_lights_punctual` light type.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LightKind {
    Directional,
    Point,
    /// Cone half-angles in radians, `0 ≤ inner < outer ≤ π/2`.
    Spot { inner_cone_angle: f64, outer_cone_angle: f64 },
}

/// A `KHR_lights_punctual` light: `intensity` in lux (directional) or candela
/// (point, spot), linear `color`.
#[derive(Debug, Clone, PartialEq)]
pub struct Light {
    pub name: Option<String>,
    pub kind: LightKind,
    pub color: [f64; 3],
    pub intensity: f64,
    pub range: Option<f64>,
}

/// An animation of the file.
#[derive(Debug, Clone, PartialEq)]
pub struct Animation {
    pub name: Option<String>,
    /// The name, or `animation<i>`.
    pub label: String,
    /// First and last keyframe time of its samplers, seconds.
    pub start: f64,
    pub end: f64,
    /// Whether it plays (all do, unless [`LoadOptions::animation`] picked one).
    pub plays: bool,
}

/// The animated properties of one node.
#[derive(Debug, Clone, Default, PartialEq)]
pub(crate) struct NodeTracks {
    pub translation: Option<Track>,
    pub rotation: Option<Track>,
    pub scale: Option<Track>,
    pub weights: Option<Track>,
}

impl NodeTracks {
    fn all(&self) -> impl Iterator<Item = &Track> {
        [&self.translation, &self.rotation, &self.scale, &self.weights].into_iter().flatten()
    }
}

/// A loaded, validated glTF asset. Everything is decoded at load time, so
/// evaluation only fails where arithmetic overflows (a world transform beyond
/// `f64`).
#[derive(Debug, Clone)]
pub struct Asset {
    source: PathBuf,
    nodes: Vec<Node>,
    /// Every node, parents before children.
    order: Vec<usize>,
    /// The default scene's root nodes.
    roots: Vec<usize>,
    /// The default scene's nodes, depth first, children in order.
    scene_nodes: Vec<usize>,
    /// Whether each node belongs to the default scene.
    in_scene: Vec<bool>,
    /// Meshes instanced by the default scene (others are not decoded: `None`).
    meshes: Vec<Option<Mesh>>,
    /// Skins used by the default scene (others: `None`).
    skins: Vec<Option<Skin>>,
    cameras: Vec<Camera>,
    lights: Vec<Light>,
    materials: Vec<Material>,
    animations: Vec<Animation>,
    tracks: Vec<NodeTracks>,
    ignored_extensions: Vec<String>,
}

impl Asset {
    /// Reads, validates and decodes the asset at `path`.
    ///
    /// A missing or unreadable file is [`crate::Error::Io`]; anything wrong in it
    /// (or in a file it names) is [`crate::Error::Invalid`] naming `path`; a valid
    /// asset with something staa cannot use (an unknown required extension, a
    /// non-triangle primitive, an image format other than PNG and JPEG) is
    /// [`crate::Error::NotSupported`] naming `path`.
    pub fn load(path: &Path, options: &LoadOptions) -> Result<Asset> {
        load::load(path, options)
    }

    /// The file the asset was read from.
    pub fn source(&self) -> &Path {
        &self.source
    }

    pub fn nodes(&self) -> &[Node] {
        &self.nodes
    }

    /// The default scene's root nodes (the `scene` property, else scene 0, else
    /// every node without a parent).
    pub fn roots(&self) -> &[usize] {
        &self.roots
    }

    /// The default scene's nodes, depth first from the roots, children in order.
    pub fn scene_nodes(&self) -> &[usize] {
        &self.scene_nodes
    }

    /// The default scene's nodes that hold a mesh, in [`Asset::scene_nodes`] order.
    pub fn mesh_nodes(&self) -> impl Iterator<Item = usize> + '_ {
        self.scene_nodes.iter().copied().filter(|&n| self.nodes[n].mesh.is_some())
    }

    /// Mesh `i`, when the default scene instances it.
    pub fn mesh(&self, i: usize) -> Option<&Mesh> {
        self.meshes.get(i).and_then(Option::as_ref)
    }

    /// Skin `i`, when the default scene uses it.
    pub fn skin(&self, i: usize) -> Option<&Skin> {
        self.skins.get(i).and_then(Option::as_ref)
    }

    pub fn cameras(&self) -> &[Camera] {
        &self.cameras
    }

    pub fn lights(&self) -> &[Light] {
        &self.lights
    }

    pub fn materials(&self) -> &[Material] {
        &self.materials
    }

    /// The material of a primitive (the glTF default material when it names none).
    pub fn material_of(&self, p: &Primitive) -> Material {
        p.material.and_then(|m| self.materials.get(m)).cloned().unwrap_or_else(Material::gltf_default)
    }

    pub fn animations(&self) -> &[Animation] {
        &self.animations
    }

    /// The first and last keyframe time over the animations that play; `None` for
    /// a still asset.
    pub fn time_range(&self) -> Option<(f64, f64)> {
        let mut span: Option<(f64, f64)> = None;
        for t in self.tracks.iter().flat_map(NodeTracks::all) {
            let (a, b) = t.span();
            span = Some(span.map_or((a, b), |(lo, hi)| (lo.min(a), hi.max(b))));
        }
        span
    }

    /// Whether any property of `node` is animated.
    pub fn is_animated(&self, node: usize) -> bool {
        self.tracks.get(node).is_some_and(|t| t.all().next().is_some())
    }

    /// Extensions the file uses (`extensionsUsed`) that staa ignores: what they
    /// change (a texture transform, an index of refraction, ...) is not imported.
    pub fn ignored_extensions(&self) -> &[String] {
        &self.ignored_extensions
    }
}
