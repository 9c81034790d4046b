//! The two user geometries of the Embree backend (safe code only: the FFI glue
//! is in [`super::scene`]; each touches nothing but its mesh):
//!
//! * [`SweptBoxes`], candidate collection for the analytic solver: primitives are
//!   (triangle, motion segment) pairs whose boxes are the triangle swept over the
//!   segment (min/max of its 6 key vertices), padded by [`pad_box`]. Embree's
//!   traversal finds the boxes a ray may cross; [`SweptBoxes::visit`] confirms each
//!   with a conservative slab test (Embree skips the box test when the BVH is a
//!   single leaf) and appends the [`Candidate`].
//! * [`TimeBoxes`], the exact occlusion test at one time: primitives are the
//!   triangles of a shadow caster, with one box per motion key (Embree's
//!   motion-blur user geometry), so a shadow ray at time `t` meets only the boxes
//!   interpolated to `t` — not every segment's sweep — and [`TimeBoxes::visit`]
//!   runs the backend-independent exact predicate ([`exact_hit_at`]) on each. It
//!   holds the scene's mesh by `Arc` (no copy).

use super::scene::UserPrimitives;
use crate::accel::{pad_box, pad_for, Candidate};
use crate::geometry::{exact_hit_at, MotionMesh};
use glam::{DVec3, Vec3};
use std::sync::Arc;

/// The swept boxes of one object; primitive `tri * segments + seg`.
pub(super) struct SweptBoxes {
    object: u32,
    /// Motion segments per triangle (1 for a static mesh).
    segments: u32,
    /// Padded boxes `[lo.x, lo.y, lo.z, hi.x, hi.y, hi.z]`, one per primitive.
    boxes: Vec<[f32; 6]>,
}

impl SweptBoxes {
    pub(super) fn new(object: u32, mesh: &MotionMesh) -> SweptBoxes {
        let segments = mesh.segments().max(1);
        let mut boxes = Vec::with_capacity(mesh.triangle_count() * segments as usize);
        for tri in 0..mesh.triangle_count() as u32 {
            for seg in 0..segments {
                let [a, b, c] = mesh.segment_vertices(tri, seg);
                let lo = a[0].min(a[1]).min(b[0].min(b[1])).min(c[0].min(c[1]));
                let hi = a[0].max(a[1]).max(b[0].max(b[1])).max(c[0].max(c[1]));
                let (lo, hi) = pad_box(lo, hi);
                boxes.push([lo.x, lo.y, lo.z, hi.x, hi.y, hi.z]);
            }
        }
        SweptBoxes { object, segments, boxes }
    }

    /// Bytes held by the boxes.
    pub(super) fn memory_bytes(&self) -> u64 {
        (self.boxes.capacity() * std::mem::size_of::<[f32; 6]>() + std::mem::size_of::<Self>()) as u64
    }
}

/// The state of one candidate query: the ray prepared for slab tests, and the
/// caller's output vector (moved in for the query, moved back out after it).
pub(super) struct CandidateQuery {
    pub(super) ray: SlabRay,
    pub(super) out: Vec<Candidate>,
}

impl UserPrimitives for SweptBoxes {
    type Query = CandidateQuery;

    fn count(&self) -> u32 {
        self.boxes.len() as u32
    }

    fn bounds(&self, prim: u32, _step: u32) -> (Vec3, Vec3) {
        match self.boxes.get(prim as usize) {
            Some(b) => (Vec3::new(b[0], b[1], b[2]), Vec3::new(b[3], b[4], b[5])),
            None => (Vec3::ONE, Vec3::ZERO), // unreachable (count = boxes.len()); empty
        }
    }

    fn visit(&self, prim: u32, q: &mut CandidateQuery) -> bool {
        if let Some(b) = self.boxes.get(prim as usize) {
            if q.ray.meets(b) {
                q.out.push(Candidate { object: self.object, triangle: prim / self.segments, segment: prim % self.segments });
            }
        }
        false
    }
}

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

/// Relative bound on the error of one slab parameter `(bound - origin) · (1/dir)`
/// computed in `f64` from `f32` inputs: at most three roundings (subtraction,
/// reciprocal, product), `≈ 3 · 2⁻⁵³`; widened by 16 · 2⁻⁵³ to be safe.
const SLAB_RELATIVE_ERROR: f64 = 8.0 * f64::EPSILON;

/// A ray `origin + s dir`, `s > 0`, prepared for conservative slab tests.
///
/// The test runs in `f64` on the `f32` box and ray: no overflow or underflow is
/// possible there (`1/dir` of any nonzero `f32` is a normal `f64`), so the only
/// error is rounding, bounded by [`SLAB_RELATIVE_ERROR`]. Each slab interval is
/// widened by that bound, hence a ray that truly meets the (closed) box is never
/// rejected; one that misses it by more than ~1e-15 relative is.
#[derive(Debug, Clone, Copy)]
pub(super) struct SlabRay {
    origin: [f64; 3],
    /// `1 / dir` per axis; unused where `dir` is zero.
    inv_dir: [f64; 3],
    zero: [bool; 3],
}

impl SlabRay {
    /// `None` when the ray is not finite or `dir` is zero.
    pub(super) fn new(origin: Vec3, dir: Vec3) -> Option<SlabRay> {
        if !origin.is_finite() || !dir.is_finite() || dir == Vec3::ZERO {
            return None;
        }
        let d = dir.as_dvec3().to_array();
        Some(SlabRay {
            origin: origin.as_dvec3().to_array(),
            inv_dir: d.map(|x| if x == 0.0 { 0.0 } else { 1.0 / x }),
            zero: d.map(|x| x == 0.0),
        })
    }

    /// Whether the ray meets the closed box `[lo, hi]` (`b = [lo, hi]` as in
    /// [`SweptBoxes`]) at some `s > 0` — never `false` when it truly does.
    pub(super) fn meets(&self, b: &[f32; 6]) -> bool {
        self.meets_before(b, f64::INFINITY)
    }

    /// Whether the ray meets the box at some `0 < s <= tmax` — never `false` when
    /// it truly does.
    pub(super) fn meets_before(&self, b: &[f32; 6], tmax: f64) -> bool {
        let mut near = 0.0f64;
        let mut far = tmax + tmax.abs() * SLAB_RELATIVE_ERROR;
        for axis in 0..3 {
            let lo = b[axis] as f64;
            let hi = b[axis + 3] as f64;
            let o = self.origin[axis];
            if self.zero[axis] {
                if o < lo || o > hi {
                    return false;
                }
                continue;
            }
            let inv = self.inv_dir[axis];
            let t0 = (lo - o) * inv;
            let t1 = (hi - o) * inv;
            let (t0, t1) = if t0 <= t1 { (t0, t1) } else { (t1, t0) };
            near = near.max(t0 - t0.abs() * SLAB_RELATIVE_ERROR);
            far = far.min(t1 + t1.abs() * SLAB_RELATIVE_ERROR);
        }
        near <= far
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Exact reference for `meets` where the answer is clear: a ray aimed at a
    /// point of the box meets it; a ray aimed away from a box well off-axis misses.
    #[test]
    fn slab_test_accepts_rays_through_corners_edges_and_faces() {
        let b = [-1.0f32, 2.0, -7.5, 0.25, 3.0, -7.0];
        let lo = Vec3::new(b[0], b[1], b[2]);
        let hi = Vec3::new(b[3], b[4], b[5]);
        let origins = [Vec3::ZERO, Vec3::new(3.0, -2.0, 1.0), Vec3::new(-1.0, 2.5, -7.25)];
        let mut checked = 0;
        for o in origins {
            // Corners, edge midpoints, face centres and the centre: 27 points.
            for i in 0..27 {
                let f = Vec3::new((i % 3) as f32, ((i / 3) % 3) as f32, (i / 9) as f32) * 0.5;
                let p = lo + (hi - lo) * f;
                let dir = p - o;
                if dir == Vec3::ZERO {
                    continue;
                }
                let ray = SlabRay::new(o, dir).expect("finite");
                assert!(ray.meets(&b), "ray from {o} through {p} must meet the box");
                checked += 1;
            }
        }
        assert!(checked > 70);
        let ray = SlabRay::new(Vec3::ZERO, Vec3::new(0.0, 0.0, 1.0)).unwrap();
        assert!(!ray.meets(&b), "the box is behind this ray");
        let ray = SlabRay::new(Vec3::ZERO, Vec3::new(0.0, -2.5, -7.25)).unwrap();
        assert!(!ray.meets(&b), "below the box");
        // Axis-parallel rays: zero components take the exact inside test.
        let ray = SlabRay::new(Vec3::new(0.25, 3.0, 0.0), Vec3::new(0.0, 0.0, -1.0)).unwrap();
        assert!(ray.meets(&b), "along the box's corner edge");
        let ray = SlabRay::new(Vec3::new(0.25f32.next_up(), 3.0, 0.0), Vec3::new(0.0, 0.0, -1.0)).unwrap();
        assert!(!ray.meets(&b), "one ulp outside, parallel");
    }

    #[test]
    fn slab_test_rejects_a_ray_one_ulp_past_a_corner() {
        // The widening is ~1e-15 relative: a ray that misses a corner by one f32 ulp
        // (~6e-8 relative) is rejected, so the test is not trivially true.
        let b = [1.0f32, 1.0, -3.0, 2.0, 2.0, -2.0];
        let ray = SlabRay::new(Vec3::ZERO, Vec3::new(2.0, 1.0, -2.0)).unwrap();
        assert!(ray.meets(&b), "through the corner (2, 1, -2)");
        let ray = SlabRay::new(Vec3::ZERO, Vec3::new(2.0f32.next_up(), 1.0, -2.0)).unwrap();
        assert!(!ray.meets(&b), "one f32 ulp past the corner");
    }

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

    #[test]
    fn swept_box_encloses_all_six_vertices_and_indexes_segments() {
        let mesh = MotionMesh::new(
            vec![
                vec![Vec3::ZERO, Vec3::X, Vec3::Y],
                vec![Vec3::splat(5.0), Vec3::X * 6.0, Vec3::Y * 6.0],
                vec![Vec3::splat(-5.0), Vec3::X, Vec3::Y],
            ],
            vec![[0, 1, 2]],
        )
        .unwrap();
        let boxes = SweptBoxes::new(3, &mesh);
        assert_eq!(boxes.count(), 2);
        let (lo, hi) = boxes.bounds(0, 0);
        assert!(lo.cmple(Vec3::ZERO).all() && hi.cmpge(Vec3::new(6.0, 6.0, 5.0)).all());
        assert!(hi.z < 5.0 + 1e-4, "{hi}");
        // 16 ulps of the largest magnitude (6): 6 · 16 · 2⁻²³ ≈ 1.1e-5.
        assert!(lo.x < 0.0 && lo.x > -2e-5, "padded by a few ulps, not more: {lo}");
        let (lo, hi) = boxes.bounds(1, 0);
        assert!(lo.cmple(Vec3::splat(-5.0)).all() && hi.cmpge(Vec3::new(6.0, 6.0, 5.0)).all());
        let mut q = CandidateQuery { ray: SlabRay::new(Vec3::new(0.1, 0.1, 10.0), -Vec3::Z).unwrap(), out: vec![] };
        boxes.visit(1, &mut q);
        boxes.visit(7, &mut q); // out of range: ignored
        assert_eq!(q.out, vec![Candidate { object: 3, triangle: 0, segment: 1 }]);
    }
}
