//! The pure-Rust accelerator: a bounding volume hierarchy over space **and time**
//! (DESIGN.md §8), behind the same [`Accel`] trait as Embree.
//!
//! Why it exists: staa must render without Embree (the `embree` feature off), and
//! a second, independent backend keeps the first honest — both are checked against
//! [`super::brute::BruteForce`] and benchmarked against each other.
//!
//! What it touches: it keeps a shared reference (`Arc`) to the render-space mesh of
//! every object of the [`Scene`] (nothing else, and no copies), so it is
//! `Send + Sync` and outlives the scene.
//!
//! # Structure
//!
//! A primitive is one (object, triangle, motion segment). Its box is the triangle's
//! box **swept over the segment** (min/max of the six vertex positions at the
//! segment's two keys, padded by [`pad_box`]); its time interval is
//! `[k/K, (k+1)/K]` (static meshes: the triangle's box, segment 0, `[0, 1]`).
//! The tree is built by a binned SAH over x, y, z **and time** (module `build`): a time
//! split separates motion segments, so the boxes of different segments of a
//! spinning object do not inflate each other.
//!
//! Every node stores the union time interval of its primitives (quantised to
//! `u16`, rounded outwards): a ray at time `t` skips subtrees not alive at `t`.
//! The builder's tree stores for each node the box swept over that interval
//! (32-byte nodes, the two children of a node in one 64-byte cache line); it
//! answers candidate queries. When something moves, a second copy of the same
//! tree answers time queries: its moving nodes carry **linear motion bounds** over
//! their interval (module `bounds`; 64-byte nodes), a box that moves linearly and holds
//! every primitive alive at each time, so a ray at time `t` meets the box of the
//! geometry at `t` rather than the box swept over the segment. Measured with
//! `cargo bench --bench bvh` (CPU time, this 2-core machine): on a 100k-triangle
//! sphere moving by its radius with one segment, closest-hit rays about 9× faster
//! (1.6 M/s against 0.18 M/s), occlusion 5×; candidate queries were up to 1.7×
//! faster on the compact swept tree than on the motion tree, hence two trees. The
//! copy costs 22–28 bytes per primitive; [`BvhOptions::motion_bounds`] = false
//! drops it. Leaves hold up to 14 primitives.
//!
//! Traversal tests both children of a node, descends into the nearer first (by
//! entry distance, which subsumes ordering by the direction signs) and keeps the
//! other on a fixed-size stack (the builder bounds the depth).
//!
//! # The three queries
//!
//! * [`Accel::candidates`] ignores time: every primitive whose padded swept box the
//!   ray meets at some `s ≥ 0` (nodes by their boxes over their whole time interval,
//!   leaves each primitive's own swept box). The slab test
//!   (`node::SlabRay`) is conservative (Ize 2013, and careful with zero direction
//!   components and rays starting inside), so nothing the exact box meets is lost.
//! * [`Accel::intersect`] and [`Accel::occluded`] test, at each leaf, only the
//!   primitive whose segment contains `ray.time` (the segment the reference picks)
//!   with the exact `f64` test on the interpolated triangle
//!   ([`triangle_at_f64`], [`ray_triangle_f64`] of [`crate::geometry`]). Equal distances resolve to the
//!   lowest (object, triangle), as the brute force does, and pruning by the best
//!   distance so far is widened by the slab test's error bound, so the result
//!   equals [`super::brute::BruteForce`]'s bit for bit.

mod bounds;
mod build;
mod node;
pub mod slab_tree;

pub use build::BvhOptions;

use super::slabs::{Rect2, Slabs};
use super::{pad_box, Accel, BuildStats, Hit, Ray};
use slab_tree::SlabTree;
use crate::geometry::{ray_triangle_f64, segment_of_time, triangle_at_f64, MotionMesh, SegmentIndex};
use crate::scene::Scene;
use crate::{Error, Result};
use bounds::{Item, Tree};
use build::BuildPrim;
use glam::Vec3;
use node::{prune_limit, Link, MotionNode, Node, SlabRay, MAX_INDEX, TIME_STEPS};
use std::sync::Arc;
use std::time::Instant;

/// Entries of the traversal stack. The builder bounds the depth by
/// `build::MAX_SAH_DEPTH` SAH levels plus at most 28 median levels.
const STACK_SIZE: usize = 80;
const _: () = assert!(build::MAX_SAH_DEPTH as usize + 29 < STACK_SIZE);

/// A primitive in leaf order.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(C)]
struct PrimRef {
    object: u32,
    triangle: u32,
    segment: SegmentIndex,
}

/// What the BVH keeps of an object.
#[derive(Debug)]
struct ObjectData {
    /// The scene's mesh, shared.
    mesh: Arc<MotionMesh>,
    casts_shadows: bool,
}

/// Shape and size of a built hierarchy (for benchmarks and `--stats`).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct BvhInfo {
    /// (object, triangle, segment) primitives.
    pub primitives: usize,
    /// Nodes, the root included.
    pub nodes: usize,
    pub leaves: usize,
    /// Nodes with linear motion bounds (64 bytes each) in the copy of the tree
    /// that answers time queries; the others are 32.
    pub moving_nodes: usize,
    /// Longest root-to-leaf path (the root alone has depth 0).
    pub max_depth: u32,
    /// Bytes of nodes (both trees).
    pub node_bytes: u64,
    /// Bytes of primitive references (12 per primitive).
    pub primitive_bytes: u64,
}

impl BvhInfo {
    /// Bytes of the hierarchy itself (nodes and references) per primitive.
    pub fn bytes_per_primitive(&self) -> f64 {
        if self.primitives == 0 {
            return 0.0;
        }
        (self.node_bytes + self.primitive_bytes) as f64 / self.primitives as f64
    }
}

/// The pure-Rust BVH accelerator.
#[derive(Debug)]
pub struct Bvh {
    /// The builder's tree: boxes swept over each node's time range, 32-byte
    /// nodes. Answers candidate queries (which ignore time), and time queries
    /// when there is no `timed` tree.
    swept: Tree,
    /// The same tree with linear motion bounds on moving nodes, for time queries;
    /// absent when nothing moves or [`BvhOptions::motion_bounds`] is off.
    timed: Option<Tree>,
    prims: Vec<PrimRef>,
    objects: Vec<ObjectData>,
    info: BvhInfo,
    build_seconds: f64,
    /// The analytic method's candidate slabs and the 2D BVH over them.
    slabs: Slabs,
    slab_tree: SlabTree,
}

impl Bvh {
    /// Builds the hierarchy for `scene` with the default [`BvhOptions`].
    pub fn new(scene: &Scene) -> Result<Bvh> {
        Bvh::with_options(scene, &BvhOptions::default())
    }

    /// Builds the hierarchy for `scene`. Errors: more than 2^28 primitives
    /// (`NotSupported`). (The meshes are consistent by construction.)
    pub fn with_options(scene: &Scene, options: &BvhOptions) -> Result<Bvh> {
        let start = Instant::now();
        let mut objects = Vec::with_capacity(scene.objects.len());
        let mut total = 0usize;
        for o in &scene.objects {
            total = total.saturating_add(o.mesh.triangle_count().saturating_mul(o.mesh.segments().max(1) as usize));
            objects.push(ObjectData { mesh: Arc::clone(&o.mesh), casts_shadows: o.casts_shadows });
        }
        if total > MAX_INDEX {
            return Err(Error::NotSupported(format!(
                "the BVH holds at most {MAX_INDEX} (triangle, motion segment) primitives; this scene has {total}"
            )));
        }

        let mut refs = Vec::with_capacity(total);
        let mut build_prims = Vec::with_capacity(total);
        for (oi, o) in objects.iter().enumerate() {
            let k = o.mesh.segments();
            for ti in 0..o.mesh.triangle_count() as u32 {
                for seg in 0..k.max(1) {
                    let (lo, hi) = prim_box(&o.mesh, ti, seg);
                    let (q0, q1) = quantised_interval(seg, k);
                    build_prims.push(BuildPrim::new(lo, hi, q0, q1, refs.len() as u32));
                    refs.push(PrimRef { object: oi as u32, triangle: ti, segment: seg });
                }
            }
        }

        let mut bvh = Bvh {
            swept: Tree::default(),
            timed: None,
            prims: Vec::new(),
            objects,
            info: BvhInfo::default(),
            build_seconds: 0.0,
            slabs: Slabs::default(),
            slab_tree: SlabTree::empty(),
        };
        if !build_prims.is_empty() {
            let (root, mut pairs) = build::build(&mut build_prims, options);
            pairs.shrink_to_fit();
            bvh.prims = build_prims.iter().map(|b| refs[b.index as usize]).collect();
            drop(build_prims);
            drop(refs);
            if options.motion_bounds {
                let timed = bounds::finish(&root, &pairs, &|first, count, out| {
                    for p in &bvh.prims[first..first + count] {
                        out.push(prim_item(&bvh.objects[p.object as usize].mesh, p));
                    }
                });
                if timed.moves() {
                    bvh.timed = Some(timed);
                }
            }
            let (q0, q1) = root.time_range();
            bvh.swept = Tree {
                root: MotionNode::new(root.lo, root.hi, [0.0; 3], [0.0; 3], q0, q1, root.link),
                static_pairs: pairs,
                motion_pairs: Vec::new(),
            };
        }
        bvh.slabs = crate::accel::slabs::for_scene(scene, options.cull_back_faces);
        bvh.slab_tree = SlabTree::new(&bvh.slabs)?;
        bvh.info = bvh.measure();
        bvh.build_seconds = start.elapsed().as_secs_f64();
        Ok(bvh)
    }

    /// Shape and size of the hierarchy.
    pub fn info(&self) -> BvhInfo {
        self.info
    }

    fn measure(&self) -> BvhInfo {
        let mut info = BvhInfo {
            primitives: self.prims.len(),
            node_bytes: self.swept.bytes() + self.timed.as_ref().map_or(0, Tree::bytes),
            primitive_bytes: (self.prims.capacity() * std::mem::size_of::<PrimRef>()) as u64,
            moving_nodes: self.timed.as_ref().map_or(0, |t| 2 * t.motion_pairs.len()),
            ..BvhInfo::default()
        };
        if self.prims.is_empty() {
            return info;
        }
        let mut stack = vec![(self.swept.root.link, 0u32)];
        while let Some((link, depth)) = stack.pop() {
            info.nodes += 1;
            info.max_depth = info.max_depth.max(depth);
            if link.is_leaf() {
                info.leaves += 1;
            } else {
                for c in self.swept.static_pairs[link.index()].0 {
                    stack.push((c.link, depth + 1));
                }
            }
        }
        info
    }

    /// Entry distances (within `limit`) of the two children of inner node `link`
    /// of `tree` at the quantised time `tq`, with their links.
    #[inline(always)]
    fn enter_children(tree: &Tree, link: Link, slab: &SlabRay, tq: f32, limit: f32) -> [(Option<f32>, Link); 2] {
        if link.is_motion() {
            let pair = &tree.motion_pairs[link.index()].0;
            let test = |c: &MotionNode| {
                let d = if c.alive_at(tq) {
                    let (lo, hi) = c.box_at(tq);
                    slab.enter(&lo, &hi, limit)
                } else {
                    None
                };
                (d, c.link)
            };
            [test(&pair[0]), test(&pair[1])]
        } else {
            let pair = &tree.static_pairs[link.index()].0;
            let test = |c: &Node| (if c.alive_at(tq) { slab.enter(&c.lo, &c.hi, limit) } else { None }, c.link);
            [test(&pair[0]), test(&pair[1])]
        }
    }

    /// Closest hit (or, with `shadow`, any hit of a shadow caster).
    fn closest(&self, ray: &Ray, shadow: bool) -> Option<Hit> {
        if self.prims.is_empty() {
            return None;
        }
        let slab = SlabRay::new(ray.origin.to_array(), ray.dir.to_array())?;
        // `clamp` keeps NaN, and a NaN time prunes nothing (the reference then
        // still hits static meshes).
        let tq = ray.time.clamp(0.0, 1.0) * TIME_STEPS as f32;
        let t = ray.time as f64;
        let origin = ray.origin.as_dvec3();
        let dir = ray.dir.as_dvec3();
        let tmin = ray.tmin as f64;
        let tmax = ray.tmax as f64;

        let mut best: Option<Hit> = None;
        let mut best_s = tmax;
        let mut limit = prune_limit(tmax);

        let tree = self.timed.as_ref().unwrap_or(&self.swept);
        if !tree.root.alive_at(tq) {
            return None;
        }
        let (lo, hi) = tree.root.box_at(tq);
        slab.enter(&lo, &hi, limit)?;
        let mut stack = [(Link::default(), 0.0f32); STACK_SIZE];
        let mut sp = 0usize;
        let mut link = tree.root.link;
        'walk: loop {
            if link.is_leaf() {
                for p in &self.prims[link.index()..link.index() + link.count()] {
                    let o = &self.objects[p.object as usize];
                    if shadow && !o.casts_shadows {
                        continue;
                    }
                    if !o.mesh.is_static() && segment_of_time(o.mesh.segments(), t) != p.segment {
                        continue;
                    }
                    let tri = triangle_at_f64(&o.mesh, p.triangle, t);
                    let Some((s, u, v)) = ray_triangle_f64(origin, dir, tri) else { continue };
                    if !(s > tmin && s < tmax) {
                        continue;
                    }
                    let hit =
                        Hit { object: p.object, triangle: p.triangle, distance: s as f32, u: u as f32, v: v as f32 };
                    if shadow {
                        return Some(hit);
                    }
                    let better = match &best {
                        None => true,
                        Some(b) => s < best_s || (s == best_s && (p.object, p.triangle) < (b.object, b.triangle)),
                    };
                    if better {
                        best = Some(hit);
                        best_s = s;
                        limit = prune_limit(s);
                    }
                }
            } else {
                match Self::enter_children(tree, link, &slab, tq, limit) {
                    [(Some(d0), l0), (Some(d1), l1)] => {
                        let (near, far, d_far) = if d1 < d0 { (l1, l0, d0) } else { (l0, l1, d1) };
                        stack[sp] = (far, d_far);
                        sp += 1;
                        link = near;
                        continue 'walk;
                    }
                    [(Some(_), l), (None, _)] | [(None, _), (Some(_), l)] => {
                        link = l;
                        continue 'walk;
                    }
                    [(None, _), (None, _)] => {}
                }
            }
            while sp > 0 {
                sp -= 1;
                let (l, d) = stack[sp];
                if d <= limit {
                    link = l;
                    continue 'walk;
                }
            }
            return best;
        }
    }
}

/// `[seg/K, (seg+1)/K]` in units of `1 / TIME_STEPS`, rounded outwards (exact
/// integer arithmetic). Static meshes (`K = 0`): the whole shutter.
fn quantised_interval(seg: u32, segments: u32) -> (u16, u16) {
    if segments == 0 {
        return (0, TIME_STEPS as u16);
    }
    let (k, n, steps) = (seg as u64, segments as u64, TIME_STEPS as u64);
    let q0 = k * steps / n;
    let q1 = ((k + 1) * steps).div_ceil(n);
    (q0 as u16, q1.min(steps) as u16)
}

/// The padding `pad_box` applies to the box `[lo, hi]` (same formula).
#[inline]
fn pad_of(lo: Vec3, hi: Vec3) -> f32 {
    crate::accel::pad_for(lo.abs().max(hi.abs()).max_element())
}

/// The padded box of triangle `tri` swept over segment `seg` (the box of its six
/// key positions; a hot path of candidate queries).
#[inline]
fn prim_box(mesh: &MotionMesh, tri: u32, seg: SegmentIndex) -> ([f32; 3], [f32; 3]) {
    let [i0, i1, i2] = mesh.triangles()[tri as usize].map(|i| i as usize);
    let keys = mesh.keys();
    let (ka, kb) = if mesh.is_static() { (&keys[0], &keys[0]) } else { (&keys[seg as usize], &keys[seg as usize + 1]) };
    let (a0, a1, a2, b0, b1, b2) = (ka[i0], ka[i1], ka[i2], kb[i0], kb[i1], kb[i2]);
    let lo = a0.min(a1).min(a2).min(b0.min(b1).min(b2));
    let hi = a0.max(a1).max(a2).max(b0.max(b1).max(b2));
    let (lo, hi) = pad_box(lo, hi);
    (lo.to_array(), hi.to_array())
}

/// A primitive as a linearly moving box for the bounds fit: the triangle's boxes
/// at the segment's two keys, each padded by the swept box's padding (so their
/// union is exactly [`prim_box`]), over the segment's exact time range.
fn prim_item(mesh: &MotionMesh, p: &PrimRef) -> Item {
    let v = mesh.segment_vertices(p.triangle, p.segment);
    let (mut lo_a, mut hi_a) = (v[0][0], v[0][0]);
    let (mut lo_b, mut hi_b) = (v[0][1], v[0][1]);
    for [a, b] in v {
        lo_a = lo_a.min(a);
        hi_a = hi_a.max(a);
        lo_b = lo_b.min(b);
        hi_b = hi_b.max(b);
    }
    let pad = Vec3::splat(pad_of(lo_a.min(lo_b), hi_a.max(hi_b)));
    let k = mesh.segments();
    let (a, b) = if k == 0 {
        (0.0, TIME_STEPS as f64)
    } else {
        let steps = TIME_STEPS as f64;
        (p.segment as f64 * steps / k as f64, (p.segment + 1) as f64 * steps / k as f64)
    };
    let d = |x: Vec3| x.to_array().map(|c| c as f64);
    Item { a, b, lo_a: d(lo_a - pad), hi_a: d(hi_a + pad), lo_b: d(lo_b - pad), hi_b: d(hi_b + pad) }
}

impl Accel for Bvh {

    fn intersect(&self, ray: &Ray) -> Option<Hit> {
        self.closest(ray, false)
    }

    fn occluded(&self, ray: &Ray) -> bool {
        self.closest(ray, true).is_some()
    }

    /// The BVH's leaves already use the exact predicate: the same answer.
    fn occluded_exact(&self, ray: &Ray) -> bool {
        self.occluded(ray)
    }

    fn name(&self) -> &'static str {
        "bvh"
    }

    fn build_stats(&self) -> BuildStats {
        let i = &self.info;
        BuildStats {
            build_seconds: self.build_seconds,
            memory_bytes: i.node_bytes + i.primitive_bytes + self.slabs.memory_bytes() + self.slab_tree.memory_bytes(),
        }
    }

    fn slabs(&self) -> &Slabs {
        &self.slabs
    }

    fn slabs_in_rect(&self, rect: Rect2, out: &mut Vec<u32>) {
        self.slab_tree.query(rect, out);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pad_of_matches_pad_box() {
        for (lo, hi) in
            [(Vec3::ZERO, Vec3::ONE), (Vec3::splat(-1e30), Vec3::splat(3.0)), (Vec3::splat(1e-38), Vec3::splat(2e-38))]
        {
            let p = pad_of(lo, hi);
            assert_eq!(pad_box(lo, hi), (lo - Vec3::splat(p), hi + Vec3::splat(p)));
        }
    }

    #[test]
    fn quantised_intervals_contain_the_exact_ones() {
        for k in 1..=200u32 {
            for seg in 0..k {
                let (q0, q1) = quantised_interval(seg, k);
                let (t0, t1) = (seg as f64 / k as f64, (seg + 1) as f64 / k as f64);
                assert!((q0 as f64) <= t0 * TIME_STEPS as f64 + 1e-9);
                assert!((q1 as f64) >= t1 * TIME_STEPS as f64 - 1e-9);
                assert!(q1 > q0);
            }
            assert_eq!(quantised_interval(k - 1, k).1, u16::MAX);
            assert_eq!(quantised_interval(0, k).0, 0);
        }
        assert_eq!(quantised_interval(0, 0), (0, u16::MAX));
    }

    #[test]
    fn segment_of_time_matches_every_f32_time_near_segment_ends() {
        // Every f32 time whose segment is chosen by `segment_of_time` lies in that
        // segment's quantised interval (the node pruning relies on it).
        for k in [1u32, 2, 3, 7, 32, 128] {
            for seg in 0..=k {
                let t0 = seg as f32 / k as f32;
                let mut t = t0;
                for _ in 0..4 {
                    t = f32::from_bits(t.to_bits().saturating_sub(1));
                }
                for _ in 0..9 {
                    if (0.0..=1.0).contains(&t) {
                        let s = segment_of_time(k, t as f64);
                        let (q0, q1) = quantised_interval(s, k);
                        let tq = t * TIME_STEPS as f32;
                        assert!(tq >= q0 as f32 && tq <= q1 as f32, "k {k} t {t} seg {s}");
                    }
                    t = f32::from_bits(t.to_bits() + 1);
                }
            }
        }
    }
}
