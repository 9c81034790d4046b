//! The shadow casters' user geometry of the Embree backend (safe code only: the
//! FFI glue is in [`super::scene`]; it touches nothing but its mesh):
//!
//! * [`TimeBoxes`], the exact occlusion test at one time: primitives are the
//!   triangles of a shadow caster, with one box per motion key (Embree's
//!   motion-blur user geometry), so a shadow ray at time `t` meets only the boxes
//!   interpolated to `t` — not every segment's sweep — and [`TimeBoxes::visit`]
//!   runs the backend-independent exact predicate ([`exact_hit_at`]) on each. It
//!   holds the scene's mesh by `Arc` (no copy).

use super::scene::UserPrimitives;
use crate::accel::pad_for;
use crate::geometry::{exact_hit_at, MotionMesh};
use glam::{DVec3, Vec3};
use std::sync::Arc;

/// The triangles of one shadow caster, a box per motion key; primitive = triangle.
pub(super) struct TimeBoxes {
    /// The scene's mesh (shared), for the boxes and the exact test.
    mesh: Arc<MotionMesh>,
    /// Per triangle, the padding of its boxes at every key (see `bounds`).
    pads: Vec<f32>,
}

impl TimeBoxes {
    pub(super) fn new(mesh: Arc<MotionMesh>) -> TimeBoxes {
        let keys = mesh.keys();
        let pads = mesh
            .triangles()
            .iter()
            .map(|tri| pad_for(keys.iter().flat_map(|k| tri.map(|v| k[v as usize].abs().max_element())).fold(0.0f32, f32::max)))
            .collect();
        TimeBoxes { mesh, pads }
    }

    /// Bytes held by the paddings (the mesh is the scene's).
    pub(super) fn memory_bytes(&self) -> u64 {
        (self.pads.capacity() * 4 + std::mem::size_of::<Self>()) as u64
    }
}

/// An exact occlusion query at one time: the backend-independent shadow test
/// (`brute::exact_hit_at` on every shadow caster whose box at `time` the ray may
/// meet), so every accelerator answers it identically.
pub(super) struct OcclusionQuery {
    pub(super) origin: DVec3,
    pub(super) dir: DVec3,
    pub(super) tmin: f64,
    pub(super) tmax: f64,
    pub(super) time: f64,
    pub(super) hit: bool,
}

impl UserPrimitives for TimeBoxes {
    type Query = OcclusionQuery;

    fn count(&self) -> u32 {
        self.mesh.triangle_count() as u32
    }

    fn time_steps(&self) -> u32 {
        self.mesh.keys().len() as u32
    }

    /// The triangle's box at key `step`, padded by 16 ulps of its largest
    /// coordinate over *all* keys: Embree interpolates the boxes of neighbouring
    /// keys in `f32`, and that rounding (a few ulps of the larger key's
    /// magnitude) must stay inside the padding at every time, while the triangle
    /// at time `t` lies in the exact interpolation of its key boxes (its vertices
    /// move linearly within a segment).
    /// (The padding is computed once per triangle, in `new`: Embree asks for every
    /// key's box, and the largest magnitude over all keys is the same each time.)
    fn bounds(&self, prim: u32, step: u32) -> (Vec3, Vec3) {
        let (Some(tri), Some(key), Some(&pad)) =
            (self.mesh.triangles().get(prim as usize), self.mesh.keys().get(step as usize), self.pads.get(prim as usize))
        else {
            return (Vec3::ONE, Vec3::ZERO); // unreachable (count and steps match); empty
        };
        let [a, b, c] = tri.map(|v| key.get(v as usize).copied().unwrap_or(Vec3::ZERO));
        let (lo, hi) = (a.min(b).min(c), a.max(b).max(c));
        (lo - Vec3::splat(pad), hi + Vec3::splat(pad))
    }

    fn visit(&self, prim: u32, q: &mut OcclusionQuery) -> bool {
        if (prim as usize) >= self.mesh.triangle_count() {
            return false;
        }
        if let Some(s) = exact_hit_at(&self.mesh, prim, q.origin, q.dir, q.time) {
            if s > q.tmin && s < q.tmax {
                q.hit = true;
                return true;
            }
        }
        false
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn time_boxes_hold_each_key_and_interpolate_conservatively() {
        let mesh = Arc::new(
            MotionMesh::new(
                vec![vec![Vec3::ZERO, Vec3::X, Vec3::Y], vec![Vec3::splat(1000.0), Vec3::new(1001.0, 1000.0, 1000.0), Vec3::new(1000.0, 1001.0, 1000.0)]],
                vec![[0, 1, 2]],
            )
            .unwrap(),
        );
        let boxes = TimeBoxes::new(Arc::clone(&mesh));
        assert_eq!((boxes.count(), boxes.time_steps()), (1, 2));
        let (l0, h0) = boxes.bounds(0, 0);
        let (l1, h1) = boxes.bounds(0, 1);
        // Padded by the magnitude over both keys (~1001), at both keys.
        assert!(l0.x < -1e-3 && l0.x > -1e-2 && h0.x > 1.0 && h0.x < 1.01, "{l0} {h0}");
        assert!(l1.x < 1000.0 && h1.x > 1001.0);
        // The triangle at any time lies in the f32 interpolation of the two boxes.
        for i in 0..=64 {
            let u = i as f32 / 64.0;
            let lo = l0 * (1.0 - u) + l1 * u;
            let hi = h0 * (1.0 - u) + h1 * u;
            let tri = crate::geometry::triangle_at_f64(&mesh, 0, u as f64);
            for p in tri {
                assert!(p.cmpge(lo.as_dvec3()).all() && p.cmple(hi.as_dvec3()).all(), "u {u}: {p} outside {lo} {hi}");
            }
        }
        // The exact test at one time.
        let mut q = OcclusionQuery { origin: DVec3::new(0.2, 0.2, 5.0), dir: -DVec3::Z, tmin: 0.0, tmax: f64::INFINITY, time: 0.0, hit: false };
        assert!(boxes.visit(0, &mut q) && q.hit);
        let mut q = OcclusionQuery { time: 1.0, hit: false, ..q };
        assert!(!boxes.visit(0, &mut q) && !q.hit, "the triangle has moved away by t = 1");
    }

}
