//! Scenes: the file format ([`parse`]) and the loaded, render-space scene that the
//! renderer and the accelerators consume (this module's types, built by [`load`]).
//! The motion model and the render-space mesh are [`crate::geometry`]'s.

pub mod load;
pub mod obj;
pub mod parse;
pub mod shapes;
pub mod source;
pub mod texture;

pub use load::{load_scene, load_scene_str};

use crate::geometry::{value_at, MotionMesh, Shutter};
use glam::{Vec2, Vec3};
use std::path::PathBuf;
use std::sync::Arc;

/// Linear RGB radiance or reflectance.
pub type Rgb = Vec3;

/// Reflectance of a Lambertian surface.
#[derive(Debug, Clone)]
pub enum Albedo {
    Constant(Rgb),
    /// Object-space checker on the local `(x, y)` plane (PAPER_SCENES.md):
    /// `i = floor((x + offset.x) / cell)`, `j = floor((y + offset.y) / cell)`;
    /// `even` where `i + j` is even.
    Checker { cell: f32, offset: Vec2, even: Rgb, odd: Rgb },
    /// An image looked up by the mesh's texture coordinates (nearest texel,
    /// repeating), linear values.
    Texture(Arc<Texture>),
}

/// A decoded image texture in linear RGB, row 0 at the top (`v = 1`).
#[derive(Debug, Clone)]
pub struct Texture {
    pub path: PathBuf,
    pub width: u32,
    pub height: u32,
    pub texels: Vec<Rgb>,
}

/// Blinn-Phong specular lobe (energy-normalised: `ks · (n + 8)/(8π) · (n·h)^e`).
#[derive(Debug, Clone, Copy)]
pub struct Specular {
    pub color: Rgb,
    pub exponent: f32,
}

#[derive(Debug, Clone)]
pub struct Material {
    pub albedo: Albedo,
    pub specular: Option<Specular>,
}

/// One object: a mesh, its material and what it does with light. Objects are the
/// unit of the paper's per-object visible lists and adaptivity.
#[derive(Debug, Clone)]
pub struct Object {
    pub name: String,
    /// Shared with the accelerators (never copied).
    pub mesh: Arc<MotionMesh>,
    pub material: Material,
    /// Whether the object blocks shadow rays.
    pub casts_shadows: bool,
}

/// The state of a light at one key, in render space.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LightKey {
    /// Position (point, spot). Unused for a sun.
    pub position: Vec3,
    /// Sun: unit direction *towards* the light. Spot: unit axis the cone points
    /// along. Unused for a point light.
    pub direction: Vec3,
    /// Sun: irradiance on a surface facing it. Point, spot: radiant intensity (W/sr).
    pub intensity: Rgb,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LightKind {
    /// A directional light at infinity.
    Sun,
    /// An isotropic point light, `1/r²` falloff.
    Point,
    /// A point light inside a hard cone of `cos_half_angle` around its axis.
    Spot { cos_half_angle: f32 },
}

/// A delta light with uniform keys over the shutter (like [`MotionMesh::keys`]).
#[derive(Debug, Clone)]
pub struct Light {
    pub name: String,
    pub kind: LightKind,
    /// One key: constant. `K + 1` keys: linear on each of `K` uniform segments.
    pub keys: Vec<LightKey>,
    pub casts_shadows: bool,
}

impl Light {
    pub fn is_static(&self) -> bool {
        self.keys.len() <= 1
    }

    /// The light's state at time `t` (directions re-normalised).
    pub fn at(&self, t: f32) -> LightKey {
        if self.is_static() {
            return self.keys[0];
        }
        value_at(&self.keys, t, |a, b, u| LightKey {
            position: a.position + (b.position - a.position) * u,
            direction: (a.direction + (b.direction - a.direction) * u).normalize_or_zero(),
            intensity: a.intensity + (b.intensity - a.intensity) * u,
        })
    }
}

/// The pinhole camera. Its position and orientation are baked into render space;
/// what remains is the projection.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    /// Vertical field of view in radians.
    pub fov_y: f32,
}

/// Rendering method.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Method {
    /// Analytic visibility in time, stochastic shading inside it (the paper).
    Analytic,
    /// Distributed ray tracing in `(x, y, t)` (Cook 1984): the reference.
    Stochastic,
    /// No exposure: every sample at `instant_time`.
    Instantaneous,
}

impl Method {
    pub fn name(self) -> &'static str {
        match self {
            Method::Analytic => "analytic",
            Method::Stochastic => "stochastic",
            Method::Instantaneous => "instantaneous",
        }
    }

    pub fn parse(s: &str) -> Option<Method> {
        match s {
            "analytic" => Some(Method::Analytic),
            "stochastic" => Some(Method::Stochastic),
            "instantaneous" => Some(Method::Instantaneous),
            _ => None,
        }
    }
}

/// Spatial reconstruction filter kind (`width` in pixels is in [`PixelFilter`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PixelFilterKind {
    Box,
    Triangle,
    /// Truncated Gaussian with standard deviation `width / 6`... see `math::filter`.
    Gaussian,
    /// Mitchell–Netravali with `B = C = 1/3`.
    Mitchell,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PixelFilter {
    pub kind: PixelFilterKind,
    /// Full support width in pixels (box 1 = the pixel square).
    pub width: f32,
}

/// Temporal reconstruction filter over normalised shutter time.
#[derive(Debug, Clone, PartialEq)]
pub enum TemporalFilter {
    Box,
    Tent,
    /// A shutter-efficiency curve: piecewise linear through `(t, weight)` points
    /// covering `[0, 1]`, weights `>= 0`, not all zero.
    Curve(Vec<(f32, f32)>),
}

/// Which accelerator answers candidate and ray queries.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AccelKind {
    Embree,
    Bvh,
    /// Every triangle is a candidate; for tests only.
    BruteForce,
}

impl AccelKind {
    /// Embree when this staa is built with the `embree` feature (the default),
    /// else the pure-Rust BVH.
    pub const DEFAULT: AccelKind = if cfg!(feature = "embree") { AccelKind::Embree } else { AccelKind::Bvh };
}

/// The `[render]` table.
#[derive(Debug, Clone, PartialEq)]
pub struct RenderSettings {
    pub width: u32,
    pub height: u32,
    pub method: Method,
    /// Samples per pixel of the stochastic and instantaneous methods.
    pub spp: u32,
    /// Initial spatial (visibility) positions per pixel of the analytic method.
    pub visibility_samples: u32,
    /// Temporal shading samples per unit of visible time (`N_l = max(1, round(shading_samples · τ_l))`).
    pub shading_samples: u32,
    /// Extra visibility positions a pixel may take when its contrast is exceeded.
    pub visibility_adaptive: u32,
    pub visibility_contrast: f32,
    /// Extra spatial shading positions a pixel may take.
    pub shading_adaptive: u32,
    /// Temporal shading samples per unit of visible time, at the pixel's own
    /// positions, where shading varies in time but not in space (0: no temporal
    /// refinement; else at least twice `shading_samples`, rounded to a multiple of it).
    pub shading_samples_adaptive: u32,
    /// Per-channel (R, G, B) shading contrast thresholds.
    pub shading_contrast: [f32; 3],
    pub seed: u64,
    pub pixel_filter: PixelFilter,
    pub temporal_filter: TemporalFilter,
    /// Shutter time of the instantaneous method.
    pub instant_time: f32,
    pub accel: AccelKind,
    /// Tile edge in pixels (does not change the image).
    pub tile_size: u32,
}

impl Default for RenderSettings {
    fn default() -> Self {
        RenderSettings {
            width: 512,
            height: 512,
            method: Method::Analytic,
            spp: 16,
            visibility_samples: 1,
            shading_samples: 1,
            visibility_adaptive: 8,
            visibility_contrast: 0.1,
            shading_adaptive: 0,
            shading_samples_adaptive: 0,
            shading_contrast: [0.4, 0.3, 0.6],
            seed: 0,
            pixel_filter: PixelFilter { kind: PixelFilterKind::Box, width: 1.0 },
            temporal_filter: TemporalFilter::Box,
            instant_time: 0.5,
            accel: AccelKind::DEFAULT,
            tile_size: 32,
        }
    }
}

/// Arbitrary output variables a scene or the command line can ask for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Aovs {
    /// `Z`: camera distance of the front-most surface, `inf` for background.
    pub depth: bool,
    /// `motion.X`, `motion.Y`: screen-space motion over the shutter, in pixels.
    pub motion: bool,
    /// `id`: object index of the front-most surface (`-1` background).
    pub id: bool,
    /// `coverage`: visible fraction of the shutter.
    pub coverage: bool,
    /// `samples.visibility`, `samples.shading`: sample counts per pixel.
    pub samples: bool,
}

/// The `[output]` table.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Outputs {
    /// Default EXR path (the command line's `-o` wins).
    pub path: Option<PathBuf>,
    pub aovs: Aovs,
}

/// A loaded scene, everything in render space.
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
