//! # staa — spatial-temporal antialiasing
//!
//! A motion-blur renderer after Sung, Pearce and Wang, *Spatial-Temporal
//! Antialiasing* (IEEE TVCG 2002). For each spatial sample, visibility is solved
//! **analytically in time** (exact coverage intervals of moving triangles, clipped
//! against each other in depth); shading is then sampled **stochastically in time**
//! inside what is visible. `../shared/DESIGN.md` (copied into `docs/DESIGN.md`) is the
//! reference for how the parts agree.
//!
//! How the layers relate:
//!
//! * [`math`] — pure numerics: polynomials and their roots, sampling sequences,
//!   reconstruction filters. Knows nothing of scenes.
//! * [`geometry`] — the motion model in one place: render space (camera space at
//!   every motion key; vertices move linearly between keys), the render-space mesh,
//!   its `f32`/`f64` evaluators and the exact predicate, tracks in scene time and the
//!   bake step between them.
//! * [`coverage`] — the exact temporal coverage of one moving triangle for one eye
//!   ray (pure math on `f64`).
//! * [`scene`] — the scene file format and its loading and baking into render
//!   space, one module per element.
//! * [`accel`] — the accelerator trait (conservative candidates over the shutter,
//!   rays at one time) and its backends: Embree (the only `unsafe` code), a pure-Rust
//!   BVH, a brute-force reference.
//! * [`render`] — tiles, sample generation, the three methods (analytic,
//!   stochastic, instantaneous), shading and reconstruction.
//! * [`output`] — OpenEXR and PNG writing, image comparison.
//!
//! The library is the renderer only: the `staa` command line and `staa bench` (git
//! calls, `/proc` reading, plots, criterion files) are modules of the binary
//! (`src/main.rs`, `src/cli/`, `src/bench/`).

#![forbid(unsafe_op_in_unsafe_fn)]
#![deny(unsafe_code)]

pub mod accel;
pub mod coverage;
pub mod error;
pub mod geometry;
pub mod math;
pub mod output;
pub mod render;
pub mod scene;

pub use error::{Error, Result};
