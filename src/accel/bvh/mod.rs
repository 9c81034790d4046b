//! The pure-Rust accelerator: a bounding volume hierarchy over space **and time**
//! (DESIGN.md §8), behind the same [`Accel`] trait as Embree.
//!
//! Why it exists: staa must render without Embree (the `embree` feature off), and
//! a second, independent backend keeps the first honest — both are checked against
//! [`super::brute::BruteForce`] and benchmarked against each other.
//!
//! What it touches: it copies the render-space keys and triangles of every object
//! out of the [`Scene`] (nothing else), so it is `Send + Sync` and owns its data.
//!
//! # Structure
//!
//! A primitive is one (object, triangle, motion segment). Its box is the triangle's
//! box **swept over the segment** (min/max of the six vertex positions at the
//! segment's two keys, padded by [`pad_box`]); its time interval is
//! `[k/K, (k+1)/K]` (static meshes: the triangle's box, segment 0, `[0, 1]`).
//! Nodes store the union box and the union time interval (quantised to `u16`,
//! rounded outwards), so a ray at time `t` skips every subtree that is not alive at
//! `t`. The tree is built by a binned SAH over x, y, z and time ([`build`]).
//!
//! Nodes are 32 bytes, the two children of a node side by side in one cache line;
//! leaves hold up to 15 primitives. Traversal tests both children, descends into
//! the nearer first (by entry distance, which subsumes ordering by the direction
//! signs) and keeps the other on a fixed-size stack.
//!
//! # The three queries
//!
//! * [`Accel::candidates`] ignores time: every primitive whose padded swept box the
//!   ray meets at some `s ≥ 0` (leaves test each primitive's own box). The slab test
//!   ([`node::SlabRay`]) is conservative (Ize 2013, and careful with zero direction
//!   components and rays starting inside), so nothing the exact box meets is lost.
//! * [`Accel::intersect`] and [`Accel::occluded`] test, at each leaf, only the
//!   primitive whose segment contains `ray.time` (the segment the reference picks)
//!   with the exact `f64` test on the interpolated triangle
//!   ([`triangle_at_f64`], [`ray_triangle_f64`]). Equal distances resolve to the
//!   lowest (object, triangle), as the brute force does, and pruning by the best
//!   distance so far is widened by the slab test's error bound, so the result
//!   equals [`super::brute::BruteForce`]'s bit for bit.

mod build;
mod node;

pub use build::BvhOptions;

use super::brute::{ray_triangle_f64, triangle_at_f64};
use super::{pad_box, Accel, BuildStats, Candidate, Hit, Ray};
use crate::scene::{MotionMesh, Scene, SegmentIndex};
use crate::{Error, Result};
use build::BuildPrim;
use glam::Vec3;
use node::{prune_limit, Node, NodePair, SlabRay, MAX_INDEX, TIME_STEPS};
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
    /// Keys and triangles only (`normals`, `rest`, `uvs` are left empty).
    mesh: MotionMesh,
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
    /// Longest root-to-leaf path (the root alone has depth 0).
    pub max_depth: u32,
    /// Bytes of nodes.
    pub node_bytes: u64,
    /// Bytes of primitive references (12 per primitive).
    pub primitive_bytes: u64,
    /// Bytes of the copied keys and triangles.
    pub mesh_bytes: u64,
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
    root: Node,
    pairs: Vec<NodePair>,
    prims: Vec<PrimRef>,
    objects: Vec<ObjectData>,
    info: BvhInfo,
    build_seconds: f64,
}

impl Bvh {
    /// Builds the hierarchy for `scene` with the default [`BvhOptions`].
    pub fn new(scene: &Scene) -> Result<Bvh> {
        Bvh::with_options(scene, &BvhOptions::default())
    }

    /// Builds the hierarchy for `scene`. Errors: a mesh whose keys differ in length
    /// or whose triangles index missing vertices (`Invalid`), more than 2^28
    /// primitives (`NotSupported`).
    pub fn with_options(scene: &Scene, options: &BvhOptions) -> Result<Bvh> {
        let start = Instant::now();
        let mut objects = Vec::with_capacity(scene.objects.len());
        let mut total = 0usize;
        for o in &scene.objects {
            validate(scene, o.name.as_str(), &o.mesh)?;
            total = total.saturating_add(o.mesh.triangles.len().saturating_mul(o.mesh.segments().max(1) as usize));
            objects.push(ObjectData {
                mesh: MotionMesh {
                    keys: o.mesh.keys.clone(),
                    normals: None,
                    rest: Vec::new(),
                    uvs: None,
                    triangles: o.mesh.triangles.clone(),
                },
                casts_shadows: o.casts_shadows,
            });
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
            for ti in 0..o.mesh.triangles.len() as u32 {
                for seg in 0..k.max(1) {
                    let (lo, hi) = prim_box(&o.mesh, ti, seg);
                    let (q0, q1) = quantised_interval(seg, k);
                    build_prims.push(BuildPrim::new(lo, hi, q0, q1, refs.len() as u32));
                    refs.push(PrimRef { object: oi as u32, triangle: ti, segment: seg });
                }
            }
        }

        let (root, pairs, prims) = if build_prims.is_empty() {
            (Node::default(), Vec::new(), Vec::new())
        } else {
            let (root, mut pairs) = build::build(&mut build_prims, options);
            pairs.shrink_to_fit();
            let prims: Vec<PrimRef> = build_prims.iter().map(|b| refs[b.index as usize]).collect();
            (root, pairs, prims)
        };
        drop(build_prims);
        drop(refs);

        let mut bvh = Bvh { root, pairs, prims, objects, info: BvhInfo::default(), build_seconds: 0.0 };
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
            node_bytes: (std::mem::size_of::<Node>() + self.pairs.capacity() * std::mem::size_of::<NodePair>()) as u64,
            primitive_bytes: (self.prims.capacity() * std::mem::size_of::<PrimRef>()) as u64,
            mesh_bytes: self
                .objects
                .iter()
                .map(|o| {
                    let keys: usize = o.mesh.keys.iter().map(|k| k.capacity() * std::mem::size_of::<Vec3>()).sum();
                    (keys + o.mesh.triangles.capacity() * 12) as u64
                })
                .sum(),
            ..BvhInfo::default()
        };
        if self.prims.is_empty() {
            return info;
        }
        let mut stack = vec![(&self.root, 0u32)];
        while let Some((n, depth)) = stack.pop() {
            info.nodes += 1;
            info.max_depth = info.max_depth.max(depth);
            if n.is_leaf() {
                info.leaves += 1;
            } else {
                let pair = &self.pairs[n.index()].0;
                stack.push((&pair[0], depth + 1));
                stack.push((&pair[1], depth + 1));
            }
        }
        info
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

        if !self.root.alive_at(tq) || slab.enter(&self.root.lo, &self.root.hi, limit).is_none() {
            return None;
        }
        let mut stack: [(&Node, f32); STACK_SIZE] = [(&self.root, 0.0); STACK_SIZE];
        let mut sp = 0usize;
        let mut node = &self.root;
        'walk: loop {
            if node.is_leaf() {
                for p in &self.prims[node.index()..node.index() + node.count()] {
                    let o = &self.objects[p.object as usize];
                    if shadow && !o.casts_shadows {
                        continue;
                    }
                    if !o.mesh.is_static() && segment_of(o.mesh.segments(), t) != p.segment {
                        continue;
                    }
                    let tri = triangle_at_f64(&o.mesh, p.triangle, t);
                    let Some((s, u, v)) = ray_triangle_f64(origin, dir, tri) else { continue };
                    if !(s > tmin && s < tmax) {
                        continue;
                    }
                    let hit = Hit { object: p.object, triangle: p.triangle, distance: s as f32, u: u as f32, v: v as f32 };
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
                let pair = &self.pairs[node.index()].0;
                let enter = |c: &Node| if c.alive_at(tq) { slab.enter(&c.lo, &c.hi, limit) } else { None };
                match (enter(&pair[0]), enter(&pair[1])) {
                    (Some(d0), Some(d1)) => {
                        let (near, far, d_far) = if d1 < d0 { (&pair[1], &pair[0], d0) } else { (&pair[0], &pair[1], d1) };
                        stack[sp] = (far, d_far);
                        sp += 1;
                        node = near;
                        continue 'walk;
                    }
                    (Some(_), None) => {
                        node = &pair[0];
                        continue 'walk;
                    }
                    (None, Some(_)) => {
                        node = &pair[1];
                        continue 'walk;
                    }
                    (None, None) => {}
                }
            }
            while sp > 0 {
                sp -= 1;
                let (n, d) = stack[sp];
                if d <= limit {
                    node = n;
                    continue 'walk;
                }
            }
            return best;
        }
    }
}

/// The segment of a mesh with `segments >= 1` segments that [`triangle_at_f64`]
/// interpolates at time `t` (same arithmetic, so the same choice at segment ends).
#[inline]
fn segment_of(segments: u32, t: f64) -> SegmentIndex {
    let x = t.clamp(0.0, 1.0) * segments as f64;
    (x.floor() as usize).min(segments as usize - 1) as SegmentIndex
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

/// The padded box of triangle `tri` swept over segment `seg`.
#[inline]
fn prim_box(mesh: &MotionMesh, tri: u32, seg: SegmentIndex) -> ([f32; 3], [f32; 3]) {
    let v = mesh.segment_vertices(tri, seg);
    let mut lo = v[0][0];
    let mut hi = v[0][0];
    for p in v.iter().flatten() {
        lo = lo.min(*p);
        hi = hi.max(*p);
    }
    let (lo, hi) = pad_box(lo, hi);
    (lo.to_array(), hi.to_array())
}

/// Rejects meshes the queries could not index safely.
fn validate(scene: &Scene, name: &str, mesh: &MotionMesh) -> Result<()> {
    let invalid = |msg: String| Error::invalid_at(&scene.source, None, format!("object '{name}': {msg}"));
    if mesh.triangles.is_empty() {
        return Ok(());
    }
    let Some(first) = mesh.keys.first() else {
        return Err(invalid("triangles but no vertex positions".into()));
    };
    let n = first.len();
    if let Some(k) = mesh.keys.iter().position(|k| k.len() != n) {
        return Err(invalid(format!("motion key {k} has {} vertices, key 0 has {n}", mesh.keys[k].len())));
    }
    if let Some((t, idx)) = mesh.triangles.iter().enumerate().find(|(_, t)| t.iter().any(|&v| v as usize >= n)) {
        return Err(invalid(format!("triangle {t} indexes vertex {idx:?}, but there are only {n} vertices")));
    }
    Ok(())
}

impl Accel for Bvh {
    fn candidates(&self, origin: Vec3, dir: Vec3, out: &mut Vec<Candidate>) {
        if self.prims.is_empty() {
            return;
        }
        let Some(slab) = SlabRay::new(origin.to_array(), dir.to_array()) else { return };
        let inf = f32::INFINITY;
        if slab.enter(&self.root.lo, &self.root.hi, inf).is_none() {
            return;
        }
        let mut stack: [&Node; STACK_SIZE] = [&self.root; STACK_SIZE];
        let mut sp = 0usize;
        let mut node = &self.root;
        loop {
            if node.is_leaf() {
                let prims = &self.prims[node.index()..node.index() + node.count()];
                if prims.len() == 1 {
                    // The leaf's box is the primitive's box, already tested.
                    let p = prims[0];
                    out.push(Candidate { object: p.object, triangle: p.triangle, segment: p.segment });
                } else {
                    for p in prims {
                        let (lo, hi) = prim_box(&self.objects[p.object as usize].mesh, p.triangle, p.segment);
                        if slab.enter(&lo, &hi, inf).is_some() {
                            out.push(Candidate { object: p.object, triangle: p.triangle, segment: p.segment });
                        }
                    }
                }
            } else {
                let pair = &self.pairs[node.index()].0;
                let h0 = slab.enter(&pair[0].lo, &pair[0].hi, inf).is_some();
                let h1 = slab.enter(&pair[1].lo, &pair[1].hi, inf).is_some();
                match (h0, h1) {
                    (true, true) => {
                        stack[sp] = &pair[1];
                        sp += 1;
                        node = &pair[0];
                        continue;
                    }
                    (true, false) => {
                        node = &pair[0];
                        continue;
                    }
                    (false, true) => {
                        node = &pair[1];
                        continue;
                    }
                    (false, false) => {}
                }
            }
            if sp == 0 {
                return;
            }
            sp -= 1;
            node = stack[sp];
        }
    }

    fn intersect(&self, ray: &Ray) -> Option<Hit> {
        self.closest(ray, false)
    }

    fn occluded(&self, ray: &Ray) -> bool {
        self.closest(ray, true).is_some()
    }

    fn name(&self) -> &'static str {
        "bvh"
    }

    fn build_stats(&self) -> BuildStats {
        let i = &self.info;
        BuildStats { build_seconds: self.build_seconds, memory_bytes: i.node_bytes + i.primitive_bytes + i.mesh_bytes }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
    fn segment_of_matches_every_f32_time_near_segment_ends() {
        // Every f32 time whose segment is chosen by `segment_of` lies in that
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
                        let s = segment_of(k, t as f64);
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
