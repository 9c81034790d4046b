//! Accelerators: one trait, several backends side by side (DESIGN.md §8).
//!
//! An [`Accel`] answers two kinds of question about the render-space scene:
//!
//! * **Candidates** — every (object, triangle, motion segment) whose swept bounding
//!   box over the segment the ray crosses. Conservative: a triangle that covers the
//!   ray at *any* time of the segment is always among them; extra ones are fine (the
//!   exact coverage solver rejects them).
//! * **Rays at one time** — closest hit and occlusion for a ray at shutter time `t`
//!   against the linearly interpolated triangles (stochastic and instantaneous
//!   methods, shadow rays).
//!
//! Backends: [`embree`] (Intel Embree 3 through FFI — the only module with
//! `unsafe`), [`bvh`] (a pure-Rust BVH over space and time) and [`brute`] (every
//! triangle is tested; the reference the others are validated against). Kernels are
//! plain `&self` code; threads come from the tile scheduler.
//!
//! What they touch: the render-space meshes of a [`Scene`], which every backend
//! shares by `Arc` (none copies keys or triangles; Embree copies them into its own
//! vertex buffers, which it needs for its triangle geometry), and the exact
//! predicate of [`crate::geometry::exact`].

pub mod brute;
pub mod bvh;
pub mod slabs;
// The one place `unsafe` is allowed (the crate denies it everywhere else).
#[cfg(feature = "embree")]
#[allow(unsafe_code)]
pub mod embree;

use crate::geometry::SegmentIndex;
use crate::scene::{AccelKind, Scene};
use crate::Result;
use glam::Vec3;

/// A conservative candidate: a triangle of an object on one motion segment.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct Candidate {
    pub object: u32,
    pub triangle: u32,
    /// Motion segment (0 for static meshes).
    pub segment: SegmentIndex,
}

/// A ray at one shutter time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ray {
    pub origin: Vec3,
    /// Need not be normalised; distances are in units of `dir`.
    pub dir: Vec3,
    pub tmin: f32,
    pub tmax: f32,
    /// Normalised shutter time in `[0, 1]`.
    pub time: f32,
}

/// The closest hit of a [`Ray`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hit {
    pub object: u32,
    pub triangle: u32,
    /// Ray parameter of the hit (`origin + distance · dir`).
    pub distance: f32,
    /// Barycentrics of vertices 1 and 2 (`p = (1-u-v) v0 + u v1 + v v2`).
    pub u: f32,
    pub v: f32,
}

/// Counters an accelerator may keep (for `--stats`).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct BuildStats {
    pub build_seconds: f64,
    /// Bytes held by the accelerator's own structures, where known.
    pub memory_bytes: u64,
}

/// The questions the renderer asks about geometry. Implementations are immutable
/// after construction and shared by all render threads.
pub trait Accel: Send + Sync {

    /// The closest hit with `tmin < distance < tmax` at `ray.time`.
    fn intersect(&self, ray: &Ray) -> Option<Hit>;

    /// Whether any shadow-casting triangle is hit with `tmin < distance < tmax` at `ray.time`.
    fn occluded(&self, ray: &Ray) -> bool;

    /// [`occluded`](Accel::occluded) decided by the exact `f64` predicate
    /// [`crate::geometry::exact_hit_at`] for every shadow caster the backend cannot cull
    /// conservatively: the same answer on every backend, bit for bit. The analytic
    /// method uses it so that its images do not depend on the accelerator.
    fn occluded_exact(&self, ray: &Ray) -> bool;

    /// The scene's candidate slabs (built for the analytic method only; empty
    /// otherwise), which [`Accel::slabs_in_rect`] indexes.
    fn slabs(&self) -> &slabs::Slabs;

    /// Appends the index (into [`Accel::slabs`]) of every slab whose image-plane box
    /// meets the closed rectangle `rect`, in any order, each once: the broad phase
    /// of the analytic method's candidates. Every backend returns the same set.
    fn slabs_in_rect(&self, rect: slabs::Rect2, out: &mut Vec<u32>);

    /// The backend's name, for stats and EXR headers.
    fn name(&self) -> &'static str;

    fn build_stats(&self) -> BuildStats;
}

/// Builds the accelerator `kind` for `scene`, with the exact shortcuts of its
/// build on.
pub fn build(scene: &Scene, kind: AccelKind) -> Result<Box<dyn Accel>> {
    build_with(scene, kind, true)
}

/// Builds the accelerator `kind` for `scene`; `shortcuts = false` keeps the back
/// faces of closed meshes among the analytic method's slabs (what `--no-shortcuts`
/// asks: the same image, every candidate solved).
pub fn build_with(scene: &Scene, kind: AccelKind, shortcuts: bool) -> Result<Box<dyn Accel>> {
    match kind {
        #[cfg(feature = "embree")]
        AccelKind::Embree => Ok(Box::new(embree::EmbreeAccel::with_options(
            scene,
            embree::EmbreeOptions { cull_back_faces: shortcuts, ..Default::default() },
        )?)),
        #[cfg(not(feature = "embree"))]
        AccelKind::Embree => Err(crate::Error::NotSupported(
            "this staa was built without the `embree` feature; use accel = \"bvh\"".into(),
        )),
        AccelKind::Bvh => {
            Ok(Box::new(bvh::Bvh::with_options(scene, &bvh::BvhOptions { cull_back_faces: shortcuts, ..Default::default() })?))
        }
        AccelKind::BruteForce => Ok(Box::new(brute::BruteForce::new(scene))),
    }
}

/// Relative padding applied to swept boxes so that float ray-box and ray-triangle
/// tests that graze a box never miss it: Embree's float triangle test accepts hits
/// up to ~1e-6 outside the exact box (REFERENCES.md); 16 ulps of the largest
/// coordinate magnitude of the box plus a tiny absolute term is plenty.
pub fn pad_box(lo: Vec3, hi: Vec3) -> (Vec3, Vec3) {
    let pad = pad_for(lo.abs().max(hi.abs()).max_element());
    (lo - Vec3::splat(pad), hi + Vec3::splat(pad))
}

/// The padding [`pad_box`] applies to a box whose largest coordinate magnitude is `mag`.
pub fn pad_for(mag: f32) -> f32 {
    mag * (16.0 * f32::EPSILON) + 1e-30
}
