//! Exact temporal coverage of one moving triangle for one eye ray (DESIGN.md §2).
//!
//! Pure math on `f64`: no scene types, no accelerators. See the module docs of the
//! implementation for the numerical rules (canonical edge order, perturbation of
//! identically-zero edge functions, root isolation).

use glam::DVec3;

/// A triangle whose vertices move linearly over one motion segment, parametrised
/// by the local segment parameter `u ∈ [0, 1]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MovingTriangle {
    /// Vertex positions at `u = 0`.
    pub start: [DVec3; 3],
    /// Vertex positions at `u = 1`.
    pub end: [DVec3; 3],
    /// Mesh vertex indices: they fix the canonical orientation of each edge, so
    /// triangles sharing an edge evaluate it identically (negated).
    pub ids: [u32; 3],
}
