//! Scenes: the file format and the loaded, render-space scene that the renderer and
//! the accelerators consume. The motion model and the render-space mesh are
//! [`crate::geometry`]'s.
//!
//! * [`parse`] — the TOML document, its value types, `--set` overrides; [`source`] —
//!   key paths and the file lines (or overrides) errors point at.
//! * [`load`] — a file loaded once ([`SceneDescription`]) and baked into the [`Scene`]
//!   of a frame; the shared checks and file reading.
//! * One module per element, each with its file format, its type and its creation:
//!   [`settings`] (`[render]`, `[output]`), [`camera`] (`[camera]`, `[shutter]`),
//!   [`material`], [`object`], [`light`].
//! * The data behind objects: [`shapes`] (built-in primitives), [`obj`] (Wavefront
//!   OBJ files), [`texture`] (PNG textures), [`gltf`] (glTF 2.0 assets) and
//!   [`include`] (how a scene takes a glTF asset: `[include]`, a glTF `shape`, a
//!   `.glb` rendered directly).
//!
//! What it touches: the scene file and the OBJ, PNG and glTF files it names (reading).

pub mod camera;
mod fingerprint;
/// glTF 2.0 assets: read, checked and evaluated at any time into their own types.
pub mod gltf;
pub mod include;
pub mod light;
pub mod load;
pub mod material;
pub mod obj;
pub mod object;
pub mod parse;
pub mod settings;
pub mod shapes;
pub mod source;
pub mod texture;

pub use camera::Camera;
pub use light::{Light, LightKey, LightKind};
pub use load::{load_scene, load_scene_str, Overrides, SceneDescription};
pub use material::{Albedo, Material, Specular, TextureFilter};
pub use object::{coordinate_error, Object, MAX_COORDINATE};
pub use parse::SceneFile;
pub use settings::{AccelKind, Aov, Aovs, Method, Outputs, PixelFilter, PixelFilterKind, RenderSettings, TemporalFilter,
    ValueOrigin,
};
pub use texture::Texture;

use crate::geometry::Shutter;
use glam::Vec3;
use std::path::PathBuf;

/// Linear RGB radiance or reflectance.
pub type Rgb = Vec3;

/// A loaded scene at one frame, everything in render space.
#[derive(Debug, Clone)]
pub struct Scene {
    /// The scene file this came from (for messages).
    pub source: PathBuf,
    pub camera: Camera,
    pub shutter: Shutter,
    pub objects: Vec<Object>,
    pub lights: Vec<Light>,
    /// Radiance of rays that hit nothing.
    pub background: Rgb,
    pub settings: RenderSettings,
    pub outputs: Outputs,
    /// The files the scene read besides the scene file (OBJ meshes, textures),
    /// resolved against the scene's folder: an output must not replace one.
    pub inputs: Vec<PathBuf>,
}

impl Scene {
    pub fn triangle_count(&self) -> usize {
        self.objects.iter().map(|o| o.mesh.triangle_count()).sum()
    }

    /// Whether anything moves in render space during the shutter.
    pub fn has_motion(&self) -> bool {
        self.objects.iter().any(|o| !o.mesh.is_static()) || self.lights.iter().any(|l| !l.is_static())
    }
}
