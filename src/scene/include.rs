//! glTF assets in a scene: the top-level `[include]` table (a whole asset: every
//! mesh primitive of its default scene, its camera, its `KHR_lights_punctual`
//! lights), an object's `shape = { gltf = "asset.glb", node = "…" }`, and what a
//! `.glb`/`.gltf` given to `staa render` directly is (an `[include]` of it and
//! nothing else, so `--set render.*`, `--set shutter.*` and `--frames` work on it as
//! on any scene).
//!
//! Time: glTF time `τ` seconds is scene time `τ · fps` frames (`render.fps`,
//! default 24), the convention of DCC exporters; frame `f` with the shutter
//! `[open, close]` covers `τ ∈ [(f + open)/fps, (f + close)/fps]`. Each node's own
//! key count over the shutter comes from its motion ([`Asset::motion_keys`], the
//! chord rule of [`KeyRule::default`]) unless `motion_segments` fixes it; the bake
//! into render space is then the one of every other object ([`crate::geometry::Bake`]).
//!
//! Mappings (README "glTF scenes" says the same for users):
//! * objects: one per primitive of each mesh node (named after the node; `<node>.<i>`
//!   where a mesh has several primitives); positions and normals as glTF gives them
//!   (morphed, skinned), uvs of the base colour texture's set with `v` flipped
//!   (staa's `v` points up, glTF's down);
//! * materials ([`material`]): the base colour (factor × texture, sRGB decoded) times
//!   `1 − metallic` is the Lambertian albedo; the specular lobe has `F0 =
//!   mix(0.04 · specularColor · specularFactor, baseColor, metallic)` as its colour and
//!   the Blinn–Phong exponent `2/α² − 2` with `α = roughness²` (clamped to `[1, 10⁴]`);
//!   `KHR_materials_specular` with `specularFactor = 0` on a non-metal is no lobe;
//! * lights: directional → sun (`intensity` lux is the sun's irradiance), point →
//!   point, spot → spot with the glTF smooth falloff between the cones (intensities in
//!   candela are W/sr); `range` is ignored (staa's lights fall off as `1/r²`);
//! * camera: the perspective camera (by node or camera name, else the first), its
//!   `yfov`; `aspectRatio`, `znear` and `zfar` are not used (the image's aspect is
//!   `render.width / render.height`).
//!
//! What it touches: the asset file and the files it names (through
//! [`super::gltf::Asset::load`]).

use super::camera::{Camera, CameraMotion};
use super::gltf::{Asset, KeyRule, Material as GltfMaterial};
use super::light::LightMotion;
use super::load::Loader;
use super::material::{Albedo, Material, Specular, TextureFilter};
use super::object::ObjectMotion;
use super::parse::Num;
use super::shapes::LocalMesh;
use super::source::KeyPath;
use super::texture::Texture;
use super::SceneFile;
use crate::geometry::Shutter;
use crate::Result;
use glam::{DVec3, Vec2};
use serde::Deserialize;
use std::sync::Arc;

/// `render.fps` when the scene does not set it.
pub const DEFAULT_FPS: f64 = 24.0;

/// Largest Blinn–Phong exponent a glTF roughness maps to (roughness 0).
pub const MAX_EXPONENT: f64 = 1e4;

/// `[include]`: a glTF asset whose whole default scene joins the scene.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IncludeSpec {
    /// The `.glb` or `.gltf` file, relative to the scene file.
    pub file: String,
    /// The camera to render through (node or camera name); default the asset's
    /// first camera, when it has one.
    pub camera: Option<String>,
    /// `false`: keep the scene's `[camera]` even though the asset has a camera.
    pub use_camera: Option<bool>,
    /// Play only this animation (default: all of them, together).
    pub animation: Option<String>,
    /// `false`: leave the asset's lights out.
    pub lights: Option<bool>,
    /// Fixes every included node's own motion segments (default: from its motion).
    pub motion_segments: Option<u32>,
    pub casts_shadows: Option<bool>,
}

/// A glTF asset as a scene uses it: where its time runs, and how many keys its
/// nodes take.
#[derive(Debug, Clone)]
pub(super) struct AssetLink {
    pub(super) asset: Arc<Asset>,
    /// Scene frames per glTF second.
    pub(super) fps: f64,
    /// A fixed segment count for every node, else each node's own from its motion.
    pub(super) fixed: Option<u32>,
}

impl AssetLink {
    pub(super) fn new(asset: Arc<Asset>, fps: f64, fixed: Option<u32>) -> AssetLink {
        AssetLink { asset, fps, fixed }
    }

    /// glTF time of scene time `s`.
    pub(super) fn tau(&self, s: f64) -> f64 {
        s / self.fps
    }

    /// `node`'s own uniform segments over `shutter`.
    pub(super) fn segments(&self, node: usize, shutter: &Shutter) -> Result<u32> {
        if let Some(k) = self.fixed {
            return Ok(k);
        }
        let keys =
            self.asset.motion_keys(node, self.tau(shutter.open), self.tau(shutter.close), &KeyRule::default())?;
        Ok(keys.segments)
    }
}

/// `render.fps`, checked: positive and finite.
pub(super) fn fps(ld: &Loader, doc: &SceneFile) -> Result<f64> {
    match doc.render.fps {
        None => Ok(DEFAULT_FPS),
        Some(Num(f)) if f > 0.0 && f.is_finite() => Ok(f),
        Some(Num(f)) => {
            Err(ld.err(&KeyPath::root().key("render").key("fps"), format!("{f}: frames per second must be positive")))
        }
    }
}

/// The mesh node called `name` (node name or label); without a name, the asset's
/// only mesh node.
pub(super) fn mesh_node(ld: &Loader, asset: &Asset, name: Option<&str>, path: &KeyPath) -> Result<usize> {
    let nodes: Vec<usize> = asset.mesh_nodes().collect();
    let labels = || nodes.iter().map(|&n| format!("`{}`", asset.nodes()[n].label)).collect::<Vec<_>>().join(", ");
    let file = asset.source().display();
    match name {
        None => match nodes.as_slice() {
            [n] => Ok(*n),
            [] => Err(ld.err(path, format!("{file}: its default scene has no mesh"))),
            _ => Err(ld.err(
                &path.key("node"),
                format!("{file} has several mesh nodes ({}): name one with `node = \"…\"`", labels()),
            )),
        },
        Some(want) => {
            let hits: Vec<usize> = nodes
                .iter()
                .copied()
                .filter(|&n| asset.nodes()[n].label == want || asset.nodes()[n].name.as_deref() == Some(want))
                .collect();
            match hits.as_slice() {
                [n] => Ok(*n),
                [] => Err(ld.err(
                    &path.key("node"),
                    format!("{file} has no mesh node called `{want}` in its default scene (mesh nodes: {})", labels()),
                )),
                _ => Err(ld.err(&path.key("node"), format!("{file}: the node name `{want}` is ambiguous"))),
            }
        }
    }
}

/// The texture coordinate set a material's base colour reads (0 without a texture).
fn texcoord_set(m: &GltfMaterial) -> u32 {
    m.base_color_texture.as_ref().map_or(0, |t| t.texcoord)
}

/// Primitives `prims` of `node`'s mesh merged into one local mesh in bind pose
/// (normals only when every primitive has them; uvs of set `set` flipped to staa's
/// `v` up, only when every primitive has that set).
fn merged_mesh(asset: &Asset, node: usize, prims: &[usize], set: u32) -> LocalMesh {
    let mesh = asset.nodes()[node].mesh.and_then(|m| asset.mesh(m));
    let ps: Vec<_> = prims.iter().filter_map(|&i| mesh.and_then(|m| m.primitives.get(i))).collect();
    let all_normals = ps.iter().all(|p| p.normals.is_some());
    let all_uvs = ps.iter().all(|p| p.texcoords.contains_key(&set));
    let mut out = LocalMesh {
        positions: Vec::new(),
        normals: all_normals.then(Vec::new),
        uvs: all_uvs.then(Vec::new),
        triangles: Vec::new(),
    };
    for p in ps {
        let base = out.positions.len() as u32;
        out.positions.extend(p.positions.iter().map(|v| v.as_dvec3()));
        if let (Some(n), Some(pn)) = (out.normals.as_mut(), p.normals.as_ref()) {
            n.extend(pn.iter().map(|v| v.as_dvec3()));
        }
        if let (Some(uv), Some(puv)) = (out.uvs.as_mut(), p.texcoords.get(&set)) {
            uv.extend(puv.iter().map(|t| Vec2::new(t.x, 1.0 - t.y)));
        }
        out.triangles.extend(p.triangles.iter().map(|t| t.map(|i| i + base)));
    }
    out
}

/// All primitives of `node` as one mesh, and the material of its first primitive
/// (an object's `shape = { gltf = …, node = … }`).
pub(super) fn node_mesh(
    ld: &Loader,
    asset: &Asset,
    node: usize,
    path: &KeyPath,
) -> Result<(LocalMesh, Vec<usize>, (Material, String))> {
    let Some(mesh) = asset.nodes()[node].mesh.and_then(|m| asset.mesh(m)) else {
        return Err(ld.err(path, format!("node `{}` holds no mesh", asset.nodes()[node].label)));
    };
    let prims: Vec<usize> = (0..mesh.primitives.len()).collect();
    let first = asset.material_of(&mesh.primitives[0]);
    let m = merged_mesh(asset, node, &prims, texcoord_set(&first));
    let material = material(ld, asset, &first, m.uvs.is_some(), &asset.nodes()[node].label, path)?;
    Ok((m, prims, (material, material_name(asset, mesh.primitives[0].material))))
}

/// The name of glTF material `index` (`material<i>` without one, `default` for
/// the glTF default material).
fn material_name(asset: &Asset, index: Option<usize>) -> String {
    match index {
        None => "default".into(),
        Some(i) => asset.materials().get(i).and_then(|m| m.name.clone()).unwrap_or_else(|| format!("material{i}")),
    }
}

/// staa's material for a glTF one (see the module docs for the mapping).
pub fn map_material(m: &GltfMaterial, source: &std::path::Path) -> std::result::Result<Material, String> {
    let [r, g, b, _] = m.base_color_factor;
    let base = DVec3::new(r, g, b);
    let metallic = m.metallic.clamp(0.0, 1.0);
    let diffuse = base * (1.0 - metallic);
    let albedo = match &m.base_color_texture {
        None => Albedo::Constant(diffuse.as_vec3()),
        Some(t) => {
            let img = &t.image;
            let texels = img
                .texels
                .iter()
                .map(|c| (DVec3::new(c[0] as f64, c[1] as f64, c[2] as f64) * diffuse).as_vec3())
                .collect();
            let filter = if t.nearest { TextureFilter::Nearest } else { TextureFilter::Bilinear };
            Albedo::Texture(
                Arc::new(Texture {
                    path: std::path::PathBuf::from(format!("{}#{}", source.display(), img.label)),
                    width: img.width,
                    height: img.height,
                    texels,
                }),
                filter,
            )
        }
    };
    let s = &m.specular;
    let dielectric = (DVec3::from_array(s.color) * 0.04).min(DVec3::ONE) * s.factor;
    let f0 = dielectric * (1.0 - metallic) + base * metallic;
    let specular = if f0 == DVec3::ZERO {
        None
    } else {
        let alpha = m.roughness.clamp(0.0, 1.0).powi(2);
        let exponent = if alpha == 0.0 { MAX_EXPONENT } else { (2.0 / (alpha * alpha) - 2.0).clamp(1.0, MAX_EXPONENT) };
        Some(Specular { color: f0.as_vec3(), exponent: exponent as f32 })
    };
    if !(albedo_finite(&albedo) && specular.is_none_or(|s| s.color.is_finite())) {
        return Err("its colours are not finite".into());
    }
    Ok(Material { albedo, specular })
}

fn albedo_finite(a: &Albedo) -> bool {
    match a {
        Albedo::Constant(c) => c.is_finite(),
        Albedo::Texture(t, _) => t.texels.iter().all(|c| c.is_finite()),
        Albedo::Checker { .. } => true,
    }
}

fn material(
    ld: &Loader,
    asset: &Asset,
    m: &GltfMaterial,
    has_uvs: bool,
    node: &str,
    path: &KeyPath,
) -> Result<Material> {
    let what = m.name.as_deref().map_or_else(|| "its material".to_string(), |n| format!("material `{n}`"));
    if m.base_color_texture.is_some() && !has_uvs {
        return Err(ld.err(
            path,
            format!(
                "{}: node `{node}`: {what} has a base colour texture of TEXCOORD_{} but the mesh has no such \
                 texture coordinates",
                asset.source().display(),
                texcoord_set(m)
            ),
        ));
    }
    map_material(m, asset.source())
        .map_err(|e| ld.err(path, format!("{}: node `{node}`: {what}: {e}", asset.source().display())))
}

/// What an `[include]` adds to a scene.
pub(super) struct Included {
    pub(super) objects: Vec<ObjectMotion>,
    pub(super) lights: Vec<LightMotion>,
    /// The asset's camera, when the scene renders through it.
    pub(super) camera: Option<(Camera, CameraMotion)>,
}

/// Loads `[include]`.
pub(super) fn load_include(ld: &mut Loader, doc: &SceneFile, inc: &IncludeSpec) -> Result<Included> {
    let path = KeyPath::root().key("include");
    let fps = fps(ld, doc)?;
    let asset = ld.gltf(&inc.file, inc.animation.as_deref(), &path.key("file"))?;
    let fixed = match inc.motion_segments {
        Some(_) => Some(ld.segments(inc.motion_segments, &path.key("motion_segments"))?),
        None => None,
    };
    let link = AssetLink::new(asset.clone(), fps, fixed);
    let casts_shadows = inc.casts_shadows.unwrap_or(true);

    let mut objects = Vec::new();
    for node in asset.mesh_nodes() {
        let Some(mesh) = asset.nodes()[node].mesh.and_then(|m| asset.mesh(m)) else { continue };
        let label = &asset.nodes()[node].label;
        for (i, p) in mesh.primitives.iter().enumerate() {
            let name = if mesh.primitives.len() == 1 { label.clone() } else { format!("{label}.{i}") };
            let gm = asset.material_of(p);
            let m = merged_mesh(&asset, node, &[i], texcoord_set(&gm));
            let material = material(ld, &asset, &gm, m.uvs.is_some(), label, &path.key("file"))?;
            objects.push(ObjectMotion::from_gltf(
                path.clone(),
                name,
                Arc::new(m),
                link.clone(),
                node,
                vec![i],
                (material, material_name(&asset, p.material)),
                casts_shadows,
            ));
        }
    }

    let mut lights = Vec::new();
    if inc.lights.unwrap_or(true) {
        for node in asset.light_nodes() {
            let Some(l) = asset.nodes()[node].light.and_then(|l| asset.lights().get(l)) else { continue };
            let name = asset.nodes()[node].label.clone();
            lights.push(LightMotion::from_gltf(path.clone(), name, link.clone(), node, l, casts_shadows));
        }
    }

    let camera = if inc.use_camera.unwrap_or(true) {
        let selected = asset.select_camera(inc.camera.as_deref()).map_err(|e| ld.err(&path.key("camera"), e))?;
        match selected {
            None => None,
            Some(node) => {
                let at = asset.camera_at(&asset.pose(0.0), node).map_err(|e| ld.err(&path.key("camera"), e))?;
                Some((Camera { fov_y: at.yfov as f32 }, CameraMotion::from_gltf(link.clone(), node)))
            }
        }
    } else {
        if inc.camera.is_some() {
            return Err(ld.err(&path.key("camera"), "`camera` names a glTF camera but `use_camera = false`"));
        }
        None
    };
    Ok(Included { objects, lights, camera })
}

/// Whether `[camera]` sets anything (it may not when the asset's camera is used).
pub(super) fn camera_table_key(doc: &SceneFile) -> Option<&'static str> {
    let c = &doc.camera;
    [
        ("fov", c.fov.is_some()),
        ("position", c.position.is_some()),
        ("look_at", c.look_at.is_some()),
        ("up", c.up.is_some()),
        ("motion_segments", c.motion_segments.is_some()),
        ("keys", !c.keys.is_empty()),
    ]
    .into_iter()
    .find_map(|(k, set)| set.then_some(k))
}
