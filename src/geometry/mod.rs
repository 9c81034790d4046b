//! Render-space geometry and the one motion model (DESIGN.md §1), in one place.
//!
//! Time `t` is normalised shutter time in `[0, 1]`; [`Shutter`] maps it to scene time.
//! **Render space is camera space**: at every motion key `t_k = k / K` each vertex is
//! transformed into the camera frame of that key's time, and between keys it moves
//! linearly in render space. That is exactly what Embree's linear motion-blur
//! triangles interpolate, so the analytic solver, Embree, the BVH and the stochastic
//! reference all see the same geometry at every `t`. The eye is the render-space
//! origin at all times, looking down `-Z`, `+Y` up, `+X` right.
//!
//! * [`track`] — motion in scene time: [`Track`] of transform, camera or light keys.
//! * [`bake`] — the one step from scene time to render-space keys: the camera at its
//!   keys ([`CameraKeys`]) and the common refinement of two motions ([`Bake`]).
//! * [`keys`] — uniform keys over the shutter: which segment a time is in, keyed
//!   values at a time ([`segment_at`] in `f32`, [`segment_of_time`] in `f64`).
//! * [`mesh`] — [`MotionMesh`], the render-space triangle mesh (checked at
//!   construction, shared by `Arc`), and its `f32` evaluators.
//! * [`exact`] — the `f64` evaluators and the exact ray–triangle predicate that every
//!   backend's exact occlusion uses.
//!
//! Render-space positions are stored as `f32` (what Embree consumes); the exact
//! solvers widen them to `f64`, so every backend starts from the same numbers.
//!
//! Touches nothing but its arguments: no scene files, no accelerators. The scene
//! loader ([`crate::scene`]) builds these types; the accelerators and the renderer
//! read them.

pub mod bake;
pub mod exact;
pub mod keys;
pub mod mesh;
pub mod track;

pub use bake::{collapse_static, lcm, refine, sample_refined, Bake, CameraKeys, Shutter, TooManyKeys};
pub use exact::{exact_hit_at, ray_triangle_f64, triangle_at_f64};
pub use keys::{segment_at, segment_of_time, value_at, SegmentIndex, MAX_TIME_STEPS};
pub use mesh::{MeshError, MotionMesh};
pub use track::{
    interpolate_rotation, lerp, lerp3, lerp_affine, locate, normal_matrix, AxisAngle, CameraKey, Keyframe, Track,
    TransformKey,
};
