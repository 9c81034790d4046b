//! Binned SAH construction over space and time.
//!
//! Input: one [`BuildPrim`] per (object, triangle, segment) with its padded swept
//! box and its quantised time interval. Output: the root node, the node pairs and
//! the primitive order the leaves index into. Pure data: no scenes, no meshes.
//!
//! # Cost model
//!
//! A ray at a uniformly random shutter time `t` meets a node with probability
//! proportional to its box's surface area **times the length of its time
//! interval** (a node is skipped when `t` is outside). So every split is scored by
//! `Σ_child area · duration · count` — a four-dimensional SAH. Candidates come
//! from [`BvhOptions::bins`] bins along x, y and z (by box centroid) and, when
//! [`BvhOptions::time_splits`] is on, along time (by the midpoint of the time
//! interval: a *time split*, which separates motion segments so that the swept
//! boxes of different segments of a spinning object do not inflate each other).
//! With no motion every duration is 1 and the cost is the classic SAH.
//!
//! Depth is bounded: past [`MAX_SAH_DEPTH`] levels the builder splits at the
//! median of the widest centroid axis, so the traversal stack of
//! [`super::STACK_SIZE`] entries never overflows.
//!
//! Large subtrees are built in parallel with `rayon::join`; the result does not
//! depend on the thread count (each subtree is built the same way, then spliced in
//! a fixed order).

use super::node::{Node, NodePair, MAX_LEAF_PRIMS, TIME_STEPS};
use glam::Vec4;

/// Levels of SAH splits before the builder falls back to median splits. With at
/// most 2^28 primitives a median split needs at most 28 more levels.
pub(super) const MAX_SAH_DEPTH: u32 = 40;

/// Subtrees with at least this many primitives build their two halves in parallel.
const PARALLEL_MIN_PRIMS: usize = 16 * 1024;

/// Largest number of bins per axis.
pub const MAX_BINS: usize = 32;

/// Build settings (defaults are what [`super::Bvh::new`] uses).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BvhOptions {
    /// SAH bins per axis, clamped to `2..=32`.
    pub bins: usize,
    /// Whether time is a fourth split axis.
    pub time_splits: bool,
    /// Largest leaf the SAH may choose, clamped to `1..=14`.
    pub max_leaf: usize,
    /// Cost of visiting an inner node relative to testing one primitive.
    pub traversal_cost: f64,
    /// Whether large subtrees are built on the rayon pool.
    pub parallel: bool,
    /// Whether time queries on moving geometry get their own copy of the tree with
    /// linear motion bounds (see [`super`]); without it they use the boxes swept
    /// over each node's time range (leaner, much slower on moving geometry).
    pub motion_bounds: bool,
    /// Whether the analytic method's slabs leave out the back faces of closed
    /// meshes seen from outside (an exact shortcut; `--no-shortcuts` turns it off).
    pub cull_back_faces: bool,
}

impl Default for BvhOptions {
    fn default() -> Self {
        BvhOptions {
            bins: 16,
            time_splits: true,
            max_leaf: 8,
            traversal_cost: 2.0,
            parallel: true,
            motion_bounds: true,
            cull_back_faces: true,
        }
    }
}

/// A primitive as the builder sees it (48 bytes; moved around by partitioning).
///
/// The box is a `Vec4` pair whose fourth lane is the quantised time interval, so
/// one SIMD `min`/`max` pair grows a bin in space and time at once.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct BuildPrim {
    /// `(x, y, z, q0)`: padded swept box corner and time start. Finite.
    lo: Vec4,
    /// `(x, y, z, q1)`: the other corner and time end. Finite.
    hi: Vec4,
    /// Index of the primitive's reference.
    pub index: u32,
}

impl BuildPrim {
    /// Clamps the box to finite values: NaN and infinite coordinates (from
    /// non-finite vertices) become `±f32::MAX`, which every finite ray point
    /// crosses exactly when it crosses the unbounded box.
    pub fn new(lo: [f32; 3], hi: [f32; 3], q0: u16, q1: u16, index: u32) -> BuildPrim {
        let lo = lo.map(|x| if x.is_nan() { f32::MIN } else { x.clamp(f32::MIN, f32::MAX) });
        let hi = hi.map(|x| if x.is_nan() { f32::MAX } else { x.clamp(f32::MIN, f32::MAX) });
        BuildPrim {
            lo: Vec4::new(lo[0], lo[1], lo[2], q0 as f32),
            hi: Vec4::new(hi[0], hi[1], hi[2], q1 as f32),
            index,
        }
    }

    /// Centroid `(x, y, z, time midpoint)`, as `0.5 lo + 0.5 hi` so that it never
    /// overflows.
    #[inline(always)]
    fn centroid(&self) -> Vec4 {
        self.lo * 0.5 + self.hi * 0.5
    }
}

/// A box with a time interval and a count: a bin or a node's contents.
#[derive(Debug, Clone, Copy)]
struct Bounds {
    lo: Vec4,
    hi: Vec4,
    count: usize,
}

impl Bounds {
    const EMPTY: Bounds = Bounds { lo: Vec4::INFINITY, hi: Vec4::NEG_INFINITY, count: 0 };

    #[inline(always)]
    fn add(&mut self, p: &BuildPrim) {
        self.lo = self.lo.min(p.lo);
        self.hi = self.hi.max(p.hi);
        self.count += 1;
    }

    #[inline(always)]
    fn merge(&mut self, b: &Bounds) {
        self.lo = self.lo.min(b.lo);
        self.hi = self.hi.max(b.hi);
        self.count += b.count;
    }

    fn q0(&self) -> u16 {
        self.lo.w as u16
    }

    fn q1(&self) -> u16 {
        self.hi.w as u16
    }

    /// Half the surface area times the duration: the (unnormalised) probability
    /// that a random ray at a random time visits the node. Computed in `f64` so
    /// huge boxes do not overflow.
    #[inline]
    fn measure(&self) -> f64 {
        if self.count == 0 {
            return 0.0;
        }
        let duration = ((self.hi.w - self.lo.w) as f64).max(1.0) / TIME_STEPS as f64;
        // f32 where it neither overflows nor underflows, else f64.
        let d = (self.hi - self.lo).max(Vec4::ZERO);
        let area = d.x * d.y + d.y * d.z + d.z * d.x;
        if area.is_finite() && area > 1e-30 {
            return area as f64 * duration;
        }
        let d = [0, 1, 2].map(|i| (self.hi[i] as f64 - self.lo[i] as f64).max(0.0));
        (d[0] * d[1] + d[1] * d[2] + d[2] * d[0]) * duration
    }
}

/// How a node's primitives are divided.
enum Split {
    Leaf,
    /// Primitives `..mid` go left, the rest right (already partitioned).
    At(usize),
}

/// Builds the hierarchy over `prims`, reordering them into leaf order. Returns the
/// root and the node pairs. `prims` must not be empty and hold at most
/// [`super::node::MAX_INDEX`] primitives.
pub(super) fn build(prims: &mut [BuildPrim], opts: &BvhOptions) -> (Node, Vec<NodePair>) {
    let opts = BvhOptions {
        bins: opts.bins.clamp(2, MAX_BINS),
        max_leaf: opts.max_leaf.clamp(1, MAX_LEAF_PRIMS),
        traversal_cost: if opts.traversal_cost.is_finite() { opts.traversal_cost.max(0.0) } else { 1.0 },
        ..*opts
    };
    subtree(prims, 0, 0, &opts)
}

/// A subtree whose inner links index its own `Vec<NodePair>` from 0.
fn subtree(prims: &mut [BuildPrim], offset: usize, depth: u32, opts: &BvhOptions) -> (Node, Vec<NodePair>) {
    if !opts.parallel || prims.len() < PARALLEL_MIN_PRIMS {
        let mut pairs = Vec::with_capacity(prims.len() / 2);
        let root = sequential(prims, offset, depth, opts, &mut pairs);
        return (root, pairs);
    }
    let (bounds, cmin, cmax) = bounds_of(prims);
    match choose_split(prims, &bounds, cmin, cmax, depth, opts) {
        Split::Leaf => (leaf(&bounds, offset), Vec::new()),
        Split::At(mid) => {
            let (left, right) = prims.split_at_mut(mid);
            let ((l, lp), (r, rp)) = rayon::join(
                || subtree(left, offset, depth + 1, opts),
                || subtree(right, offset + mid, depth + 1, opts),
            );
            // Splice: [our pair] ++ left pairs ++ right pairs, shifting links.
            let mut pairs = Vec::with_capacity(1 + lp.len() + rp.len());
            pairs.push(NodePair([shift(l, 1), shift(r, 1 + lp.len())]));
            pairs.extend(lp.into_iter().map(|p| NodePair(p.0.map(|n| shift(n, 1)))));
            let base = pairs.len();
            pairs.extend(rp.into_iter().map(|p| NodePair(p.0.map(|n| shift(n, base)))));
            (inner(&bounds, 0), pairs)
        }
    }
}

/// Moves an inner node's pair link by `by` (leaves are unchanged).
fn shift(n: Node, by: usize) -> Node {
    if n.is_leaf() {
        return n;
    }
    let (q0, q1) = n.time_range();
    Node::inner(n.lo, n.hi, q0, q1, n.index() + by)
}

fn sequential(
    prims: &mut [BuildPrim],
    offset: usize,
    depth: u32,
    opts: &BvhOptions,
    pairs: &mut Vec<NodePair>,
) -> Node {
    let (bounds, cmin, cmax) = bounds_of(prims);
    match choose_split(prims, &bounds, cmin, cmax, depth, opts) {
        Split::Leaf => leaf(&bounds, offset),
        Split::At(mid) => {
            let p = pairs.len();
            pairs.push(NodePair::default());
            let (left, right) = prims.split_at_mut(mid);
            let l = sequential(left, offset, depth + 1, opts, pairs);
            let r = sequential(right, offset + mid, depth + 1, opts, pairs);
            pairs[p] = NodePair([l, r]);
            inner(&bounds, p)
        }
    }
}

fn leaf(b: &Bounds, first: usize) -> Node {
    Node::leaf(b.lo.truncate().to_array(), b.hi.truncate().to_array(), b.q0(), b.q1(), first, b.count)
}

fn inner(b: &Bounds, pair: usize) -> Node {
    Node::inner(b.lo.truncate().to_array(), b.hi.truncate().to_array(), b.q0(), b.q1(), pair)
}

/// The node's bounds and the bounds of its centroids (one pass).
fn bounds_of(prims: &[BuildPrim]) -> (Bounds, Vec4, Vec4) {
    let mut b = Bounds::EMPTY;
    let mut cmin = Vec4::INFINITY;
    let mut cmax = Vec4::NEG_INFINITY;
    for p in prims {
        b.add(p);
        let c = p.centroid();
        cmin = cmin.min(c);
        cmax = cmax.max(c);
    }
    (b, cmin, cmax)
}

/// Maps centroids to bins along the four dimensions.
struct Binner {
    bins: usize,
    cmin: Vec4,
    /// `bins / extent` per dimension (0: the dimension is not split).
    scale: Vec4,
    /// The same in `f64`, used when some scale is not a normal `f32` (extents
    /// below ~1e-37).
    wide: Option<([f64; 4], [f64; 4])>,
}

impl Binner {
    /// The bin of `p` along every dimension, each in `0..bins`. Binning and
    /// partitioning both use it, so they always agree.
    #[inline(always)]
    fn bins_of(&self, p: &BuildPrim) -> [usize; 4] {
        let c = p.centroid();
        match &self.wide {
            None => {
                // Clamp, then round to an integer by adding 2^23 and reading the
                // low mantissa bits (round-to-nearest of `x - 0.5` is the floor
                // of `x` up to ties; either way a fixed monotone map). Avoids the
                // saturating float-to-int casts.
                let last = (self.bins - 1) as f32;
                let r = ((c - self.cmin) * self.scale - Vec4::splat(0.5)).clamp(Vec4::ZERO, Vec4::splat(last))
                    + Vec4::splat(8_388_608.0);
                r.to_array().map(|x| (x.to_bits() & 0xff) as usize)
            }
            Some((cmin, scale)) => {
                let c = c.to_array();
                std::array::from_fn(|d| (((c[d] as f64 - cmin[d]) * scale[d]) as usize).min(self.bins - 1))
            }
        }
    }
}

/// Decides how to divide `prims` (and partitions them accordingly).
fn choose_split(
    prims: &mut [BuildPrim],
    bounds: &Bounds,
    cmin: Vec4,
    cmax: Vec4,
    depth: u32,
    opts: &BvhOptions,
) -> Split {
    let n = prims.len();
    if n <= 1 {
        return Split::Leaf;
    }
    let dims = if opts.time_splits { 4 } else { 3 };
    let extent: [f64; 4] = std::array::from_fn(|d| if d < dims { cmax[d] as f64 - cmin[d] as f64 } else { 0.0 });

    if depth >= MAX_SAH_DEPTH {
        return median_split(prims, &extent, opts.max_leaf);
    }

    // Small nodes need few bins (sweeping them dominates the cost down there).
    let bins = opts.bins.min(n.max(4));
    let scale: [f64; 4] = extent.map(|e| if e > 0.0 && e.is_finite() { bins as f64 / e } else { 0.0 });
    let scale32 = Vec4::from_array(scale.map(|s| s as f32));
    let active: [bool; 4] = std::array::from_fn(|d| scale[d] > 0.0);
    let narrow = (0..4).all(|d| !active[d] || scale32[d].is_normal());
    let binner = Binner {
        bins,
        cmin,
        scale: scale32,
        wide: if narrow { None } else { Some((cmin.to_array().map(|x| x as f64), scale)) },
    };

    let mut grid = [[Bounds::EMPTY; MAX_BINS]; 4];
    for p in prims.iter() {
        let b = binner.bins_of(p);
        for d in 0..4 {
            if active[d] {
                grid[d][b[d]].add(p);
            }
        }
    }

    // Sweep every dimension: cost of splitting after bin `i`.
    let mut best: Option<(f64, usize, usize)> = None;
    for d in 0..4 {
        if !active[d] {
            continue;
        }
        let g = &grid[d][..bins];
        let mut right_cost = [0.0f64; MAX_BINS];
        let mut acc = Bounds::EMPTY;
        for i in (1..bins).rev() {
            acc.merge(&g[i]);
            right_cost[i] = acc.measure() * acc.count as f64;
        }
        let mut acc = Bounds::EMPTY;
        for i in 0..bins - 1 {
            acc.merge(&g[i]);
            if acc.count == 0 || acc.count == n {
                continue;
            }
            let cost = acc.measure() * acc.count as f64 + right_cost[i + 1];
            if best.is_none_or(|(c, _, _)| cost < c) {
                best = Some((cost, d, i));
            }
        }
    }

    let parent = bounds.measure();
    let leaf_cost = n as f64;
    match best {
        None => {
            // Every centroid coincides: no plane separates them.
            if n <= opts.max_leaf {
                Split::Leaf
            } else {
                Split::At(n / 2)
            }
        }
        Some((cost, d, i)) => {
            let split_cost = if parent > 0.0 { opts.traversal_cost + cost / parent } else { opts.traversal_cost };
            if n <= opts.max_leaf && leaf_cost <= split_cost {
                return Split::Leaf;
            }
            let mid = partition(prims, |p| binner.bins_of(p)[d] <= i);
            if mid == 0 || mid == n {
                // Cannot happen (the bins said both sides are non-empty), but never loop.
                Split::At(n / 2)
            } else {
                Split::At(mid)
            }
        }
    }
}

/// Splits at the median centroid of the widest dimension (or in the middle when
/// all centroids coincide): balanced, so depth grows by one per halving.
fn median_split(prims: &mut [BuildPrim], extent: &[f64; 4], max_leaf: usize) -> Split {
    let n = prims.len();
    if n <= max_leaf {
        return Split::Leaf;
    }
    let mut widest = None;
    for (d, &e) in extent.iter().enumerate() {
        if e > 0.0 && widest.is_none_or(|w: usize| e > extent[w]) {
            widest = Some(d);
        }
    }
    match widest {
        None => Split::At(n / 2),
        Some(d) => {
            let mid = n / 2;
            prims.select_nth_unstable_by(mid, |a, b| a.centroid()[d].total_cmp(&b.centroid()[d]));
            Split::At(mid)
        }
    }
}

/// Moves the elements satisfying `left` to the front; returns their count.
fn partition(prims: &mut [BuildPrim], left: impl Fn(&BuildPrim) -> bool) -> usize {
    let mut i = 0;
    let mut j = prims.len();
    loop {
        while i < j && left(&prims[i]) {
            i += 1;
        }
        while i < j && !left(&prims[j - 1]) {
            j -= 1;
        }
        if i >= j {
            return i;
        }
        prims.swap(i, j - 1);
        i += 1;
        j -= 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn prim(i: u32, c: [f32; 3], q0: u16, q1: u16) -> BuildPrim {
        BuildPrim::new(c.map(|x| x - 0.1), c.map(|x| x + 0.1), q0, q1, i)
    }

    /// Walks the tree checking that every node's box and time range hold its
    /// primitives, leaves cover every primitive once, and depth is bounded.
    fn check(node: &Node, pairs: &[NodePair], prims: &[BuildPrim], depth: u32, seen: &mut [bool]) -> u32 {
        let (q0, q1) = node.time_range();
        if node.is_leaf() {
            for p in &prims[node.index()..node.index() + node.count()] {
                for i in 0..3 {
                    assert!(node.lo[i] <= p.lo[i] && p.hi[i] <= node.hi[i]);
                }
                assert!(q0 as f32 <= p.lo.w && p.hi.w <= q1 as f32);
                assert!(!seen[p.index as usize]);
                seen[p.index as usize] = true;
            }
            return depth;
        }
        let pair = &pairs[node.index()];
        for c in &pair.0 {
            let (c0, c1) = c.time_range();
            assert!(q0 <= c0 && c1 <= q1);
            for i in 0..3 {
                assert!(node.lo[i] <= c.lo[i] && c.hi[i] <= node.hi[i]);
            }
        }
        check(&pair.0[0], pairs, prims, depth + 1, seen).max(check(&pair.0[1], pairs, prims, depth + 1, seen))
    }

    fn build_and_check(mut prims: Vec<BuildPrim>, opts: &BvhOptions) -> (Node, Vec<NodePair>, u32) {
        let (root, pairs) = build(&mut prims, opts);
        let mut seen = vec![false; prims.len()];
        let depth = check(&root, &pairs, &prims, 0, &mut seen);
        assert!(seen.iter().all(|&s| s), "every primitive in exactly one leaf");
        (root, pairs, depth)
    }

    #[test]
    fn identical_centroids_terminate_with_bounded_depth() {
        let prims: Vec<_> = (0..5000).map(|i| prim(i, [1.0, 2.0, 3.0], 0, u16::MAX)).collect();
        let (_, _, depth) = build_and_check(prims, &BvhOptions::default());
        assert!(depth <= 13, "depth {depth}");
    }

    #[test]
    fn chain_of_doubling_boxes_stays_within_the_stack() {
        // Nested boxes growing geometrically push SAH towards one-sided splits.
        let prims: Vec<_> = (0..3000)
            .map(|i| {
                let s = 1.01f32.powi(i as i32);
                BuildPrim::new([0.0; 3], [s; 3], 0, u16::MAX, i)
            })
            .collect();
        let (_, _, depth) = build_and_check(prims, &BvhOptions { parallel: false, ..Default::default() });
        assert!(depth < super::super::STACK_SIZE as u32, "depth {depth}");
    }

    #[test]
    fn time_splits_separate_segments() {
        // Two segments occupying the same space: only a time split separates them.
        let mut prims = Vec::new();
        for i in 0..64u32 {
            let x = (i % 32) as f32 * 0.01;
            let (q0, q1) = if i < 32 { (0, 32767) } else { (32767, u16::MAX) };
            prims.push(BuildPrim::new([x, 0.0, 0.0], [x + 10.0, 10.0, 10.0], q0, q1, i));
        }
        let (root, pairs, _) = build_and_check(prims.clone(), &BvhOptions::default());
        assert!(!root.is_leaf());
        let kids = pairs[root.index()].0.map(|n| n.time_range());
        assert!(kids.contains(&(0, 32767)) && kids.contains(&(32767, u16::MAX)), "{kids:?}");
        let (root, pairs, _) = build_and_check(prims, &BvhOptions { time_splits: false, ..Default::default() });
        let kids = pairs[root.index()].0.map(|n| n.time_range());
        assert!(kids.iter().all(|&k| k == (0, u16::MAX)), "{kids:?}");
    }

    #[test]
    fn parallel_and_sequential_builds_agree() {
        let mut s = 12345u64;
        let mut rnd = || {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (s >> 40) as f32 / (1u64 << 24) as f32
        };
        let prims: Vec<_> = (0..40_000).map(|i| prim(i, [rnd(), rnd(), rnd()], 0, u16::MAX)).collect();
        let mut a = prims.clone();
        let mut b = prims;
        let (ra, pa) = build(&mut a, &BvhOptions { parallel: true, ..Default::default() });
        let (rb, pb) = build(&mut b, &BvhOptions { parallel: false, ..Default::default() });
        assert_eq!(a, b);
        // Same tree up to pair numbering: compare by walking.
        fn walk(n: &Node, pairs: &[NodePair], out: &mut Vec<(Node, bool)>) {
            if n.is_leaf() {
                out.push((*n, true));
            } else {
                out.push((Node::inner(n.lo, n.hi, n.time_range().0, n.time_range().1, 0), false));
                walk(&pairs[n.index()].0[0], pairs, out);
                walk(&pairs[n.index()].0[1], pairs, out);
            }
        }
        let (mut wa, mut wb) = (Vec::new(), Vec::new());
        walk(&ra, &pa, &mut wa);
        walk(&rb, &pb, &mut wb);
        assert_eq!(wa, wb);
        let mut seen = vec![false; a.len()];
        check(&ra, &pa, &a, 0, &mut seen);
    }

    #[test]
    fn non_finite_boxes_do_not_hang() {
        let mut prims: Vec<_> = (0..100).map(|i| prim(i, [i as f32, 0.0, 0.0], 0, u16::MAX)).collect();
        prims[3] = BuildPrim::new([f32::NAN; 3], [1.0; 3], 0, u16::MAX, 3);
        prims[7] = BuildPrim::new([0.0; 3], [f32::INFINITY; 3], 0, u16::MAX, 7);
        prims[9] = BuildPrim::new([f32::NEG_INFINITY; 3], [f32::NAN, 1.0, 1.0], 0, u16::MAX, 9);
        assert_eq!(prims[3].lo.truncate(), glam::Vec3::splat(f32::MIN));
        assert_eq!(prims[9].hi.x, f32::MAX);
        assert!(prims.iter().all(|p| p.centroid().is_finite()));
        let mut p = prims.clone();
        let (root, pairs) = build(&mut p, &BvhOptions::default());
        let mut count = 0;
        fn leaves(n: &Node, pairs: &[NodePair], count: &mut usize) {
            if n.is_leaf() {
                *count += n.count();
            } else {
                pairs[n.index()].0.iter().for_each(|c| leaves(c, pairs, count));
            }
        }
        leaves(&root, &pairs, &mut count);
        assert_eq!(count, 100);
    }

    #[test]
    fn partition_moves_left_elements_first() {
        let mut prims: Vec<_> = (0..50).map(|i| prim(i, [0.0; 3], 0, 1)).collect();
        let mid = partition(&mut prims, |p| p.index % 3 == 0);
        assert_eq!(mid, 17);
        assert!(prims[..mid].iter().all(|p| p.index % 3 == 0));
        assert!(prims[mid..].iter().all(|p| p.index % 3 != 0));
    }
}
