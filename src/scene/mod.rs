//! Scenes: the file format ([`parse`]) and the loaded, render-space scene that the
//! renderer and the accelerators consume (this module's types, built by [`load`]).
//!
//! # The motion model (DESIGN.md §1)
//!
//! Time `t` is normalised shutter time in `[0, 1]`; [`Shutter`] maps it to scene
//! time. **Render space is camera space**: at every motion key `t_k = k / K` each
//! vertex is transformed into the camera frame of that key's time, and between keys
//! it moves linearly in render space. That is exactly what Embree's linear
//! motion-blur triangles interpolate, so the analytic solver, Embree, the BVH and the
//! stochastic reference all see the same geometry at every `t`. The eye is the
//! render-space origin at all times, looking down `-Z`, `+Y` up, `+X` right.
//!
//! Render-space positions are stored as `f32` (what Embree consumes); the exact
//! solvers widen them to `f64`, so every backend starts from the same numbers.

pub mod load;
pub mod motion;
pub mod obj;
pub mod parse;
pub mod shapes;
pub mod source;
pub mod texture;

pub use load::{load_scene, load_scene_str};

use glam::{Vec2, Vec3};
use std::path::PathBuf;
use std::sync::Arc;

/// Linear RGB radiance or reflectance.
pub type Rgb = Vec3;

/// Largest number of motion keys Embree accepts per geometry (`RTC_MAX_TIME_STEP_COUNT`).
pub const MAX_TIME_STEPS: usize = 129;

/// Index of a motion segment of a mesh, `0..segments`.
pub type SegmentIndex = u32;

/// A triangle mesh in render space with `keys.len()` uniform motion keys.
///
/// * `keys.len() == 1`: static in render space (no motion at all).
/// * `keys.len() == K + 1 >= 2`: key `k` holds the render-space positions at
///   `t = k / K`; on segment `k` (`t ∈ [k/K, (k+1)/K]`) vertex `v` moves linearly
///   from `keys[k][v]` to `keys[k+1][v]`.
#[derive(Debug, Clone, Default)]
pub struct MotionMesh {
    /// Render-space vertex positions per key; every key has the same length.
    pub keys: Vec<Vec<Vec3>>,
    /// Render-space shading normals per key (same shape as `keys`), when the mesh
    /// has smooth normals. Interpolated like positions, then normalised.
    pub normals: Option<Vec<Vec<Vec3>>>,
    /// Object-space ("reference pose") position of each vertex: what object-space
    /// textures such as the checker are evaluated on. Moves with the object.
    pub rest: Vec<Vec3>,
    /// Texture coordinates per vertex, when the mesh has them.
    pub uvs: Option<Vec<Vec2>>,
    /// Vertex indices, counter-clockwise seen from the front.
    pub triangles: Vec<[u32; 3]>,
}

impl MotionMesh {
    /// Number of motion segments `K` (0 for a static mesh).
    pub fn segments(&self) -> u32 {
        self.keys.len().saturating_sub(1) as u32
    }

    /// Whether the mesh does not move in render space during the shutter.
    pub fn is_static(&self) -> bool {
        self.keys.len() <= 1
    }

    pub fn vertex_count(&self) -> usize {
        self.rest.len()
    }

    /// The segment containing time `t` and the local parameter `u ∈ [0, 1]` on it.
    /// For a static mesh: segment 0, `u = 0`.
    pub fn segment_at(&self, t: f32) -> (SegmentIndex, f32) {
        segment_at(self.segments(), t)
    }

    /// Render-space position of vertex `v` at time `t`.
    pub fn position_at(&self, v: u32, t: f32) -> Vec3 {
        if self.is_static() {
            return self.keys[0][v as usize];
        }
        let (k, u) = self.segment_at(t);
        let a = self.keys[k as usize][v as usize];
        let b = self.keys[k as usize + 1][v as usize];
        a + (b - a) * u
    }

    /// The three vertices of triangle `tri` at the start and end of segment `seg`
    /// (`[start, end]` per vertex). For a static mesh both are key 0.
    pub fn segment_vertices(&self, tri: u32, seg: SegmentIndex) -> [[Vec3; 2]; 3] {
        let idx = self.triangles[tri as usize];
        let (k0, k1) = if self.is_static() { (0, 0) } else { (seg as usize, seg as usize + 1) };
        idx.map(|v| [self.keys[k0][v as usize], self.keys[k1][v as usize]])
    }
}

impl MotionMesh {
    /// Whether the mesh is a closed, consistently oriented 2-manifold at every
    /// key: after welding vertices that coincide at every key (copies made for
    /// texture seams), every directed edge `a → b` is matched by exactly one
    /// `b → a` and no edge is used more than twice. A mesh with a degenerate
    /// (repeated-vertex) triangle does not count. Such a mesh, seen from outside,
    /// shows only front faces.
    pub fn is_closed(&self) -> bool {
        let n = self.vertex_count();
        if self.triangles.is_empty() || self.keys.iter().any(|k| k.len() != n) {
            return false;
        }
        // Weld: vertices with bit-identical positions at every key.
        let key_of = |v: usize| -> Vec<u32> { self.keys.iter().flat_map(|k| k[v].to_array().map(f32::to_bits)).collect() };
        let mut order: Vec<usize> = (0..n).collect();
        order.sort_by_cached_key(|&v| (key_of(v), v));
        let mut weld = vec![0u32; n];
        let mut i = 0;
        while i < n {
            let k = key_of(order[i]);
            let mut j = i;
            while j < n && key_of(order[j]) == k {
                weld[order[j]] = order[i] as u32;
                j += 1;
            }
            i = j;
        }
        let mut edges: Vec<(u32, u32)> = Vec::with_capacity(self.triangles.len() * 3);
        for t in &self.triangles {
            if t.iter().any(|&v| v as usize >= n) {
                return false;
            }
            let [a, b, c] = t.map(|v| weld[v as usize]);
            if a == b || b == c || c == a {
                return false;
            }
            edges.extend([(a, b), (b, c), (c, a)]);
        }
        let mut forward = edges.clone();
        forward.sort_unstable();
        if forward.windows(2).any(|w| w[0] == w[1]) {
            return false; // a directed edge used twice: inconsistent or non-manifold
        }
        let mut reverse: Vec<(u32, u32)> = edges.into_iter().map(|(a, b)| (b, a)).collect();
        reverse.sort_unstable();
        forward == reverse
    }

    /// The render-space bounding box of every key (the mesh stays inside it
    /// during the whole shutter, since vertices move linearly between keys).
    pub fn bounds(&self) -> Option<(Vec3, Vec3)> {
        let mut it = self.keys.iter().flatten();
        let first = *it.next()?;
        Some(it.fold((first, first), |(lo, hi), p| (lo.min(*p), hi.max(*p))))
    }
}

/// The segment of `segments` uniform segments containing `t`, and the local
/// parameter on it. `t` is clamped to `[0, 1]`; `t = 1` belongs to the last segment.
pub fn segment_at(segments: u32, t: f32) -> (SegmentIndex, f32) {
    if segments == 0 {
        return (0, 0.0);
    }
    let x = t.clamp(0.0, 1.0) * segments as f32;
    let k = (x.floor() as u32).min(segments - 1);
    (k, x - k as f32)
}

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
    pub mesh: MotionMesh,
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
        let (k, u) = segment_at(self.keys.len() as u32 - 1, t);
        let a = self.keys[k as usize];
        let b = self.keys[k as usize + 1];
        LightKey {
            position: a.position + (b.position - a.position) * u,
            direction: (a.direction + (b.direction - a.direction) * u).normalize_or_zero(),
            intensity: a.intensity + (b.intensity - a.intensity) * u,
        }
    }
}

/// Maps normalised shutter time to scene time (in frames).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Shutter {
    /// Scene time at `t = 0`.
    pub open: f64,
    /// Scene time at `t = 1`; `close >= open` (equal: no exposure).
    pub close: f64,
}

impl Shutter {
    pub fn scene_time(&self, t: f64) -> f64 {
        self.open + (self.close - self.open) * t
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
        self.objects.iter().map(|o| o.mesh.triangles.len()).sum()
    }

    /// Whether anything moves in render space during the shutter.
    pub fn has_motion(&self) -> bool {
        self.objects.iter().any(|o| !o.mesh.is_static()) || self.lights.iter().any(|l| !l.is_static())
    }
}

#[cfg(test)]
mod tests {
    use super::shapes::{cuboid, quad, sphere, LocalMesh};
    use super::*;
    use glam::DVec3;

    fn mesh_of(l: &LocalMesh, moving: bool) -> MotionMesh {
        let k0: Vec<Vec3> = l.positions.iter().map(|p| p.as_vec3() + Vec3::new(0.0, 0.0, -5.0)).collect();
        let keys = if moving { vec![k0.clone(), k0.iter().map(|p| *p + Vec3::X).collect()] } else { vec![k0.clone()] };
        MotionMesh { keys, normals: None, rest: k0, uvs: None, triangles: l.triangles.clone() }
    }

    #[test]
    fn closed_meshes_are_recognised() {
        let bx = cuboid(DVec3::splat(-1.0), DVec3::splat(1.0), false);
        assert!(mesh_of(&bx, false).is_closed());
        assert!(mesh_of(&bx, true).is_closed());
        // Per-face uvs duplicate the corners: welding still sees a closed box.
        assert!(mesh_of(&cuboid(DVec3::splat(-1.0), DVec3::splat(1.0), true), true).is_closed());
        // The sphere duplicates its seam and poles for uvs.
        assert!(mesh_of(&sphere(1.0, 12, 24), true).is_closed());
        assert!(!mesh_of(&quad(2.0, 2.0), false).is_closed(), "a quad has a boundary");
        // A box missing a face, and one with a flipped face, are not closed.
        let mut open = mesh_of(&bx, false);
        open.triangles.truncate(10);
        assert!(!open.is_closed());
        let mut flipped = mesh_of(&bx, false);
        flipped.triangles[0].swap(1, 2);
        assert!(!flipped.is_closed());
    }
}
