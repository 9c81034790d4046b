//! Linear motion bounds: turns the builder's tree (boxes swept over each node's
//! time range) into the final one, whose moving nodes carry a box that moves
//! linearly over the node's time range.
//!
//! Why: with swept boxes a ray at time `t` meets every triangle whose path over
//! its segment crosses the ray — on a sphere moving by its radius that is a strip
//! dozens of triangles wide, all tested exactly. A linearly moving box is tight at
//! every `t` for linear motion (Embree's motion-blur BVHs do the same), and its
//! hull over the range is exactly the swept box, which time-free candidate
//! queries keep using.
//!
//! Fitting, per coordinate, for the lower face (the upper one by symmetry): every
//! item (a primitive, or a child node) is a box at time `a` and a box at time `b`
//! moving linearly in between. The node's face `lo + τ·d` must lie below each
//! item's face at `a` and at `b` (then, by linearity, in between; and a triangle's
//! box is concave-below / convex-above its chord, so the chord bound holds for the
//! triangle). When all items span the node's range the tightest face is exact
//! (the chord through the two minima); otherwise the slope is chosen among 0 and
//! the items' own slopes, maximising the face's mean height. The face is then
//! lowered by the rounding error of evaluating it in `f32` at traversal time
//! ([`MotionNode::box_at`]) and rounded down. Pure data: no scenes.

use super::node::{Link, MotionNode, MotionPair, Node, NodePair};

/// A box at time `a` and at time `b` (quantised time units, real-valued),
/// moving linearly in between.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Item {
    pub a: f64,
    pub b: f64,
    pub lo_a: [f64; 3],
    pub hi_a: [f64; 3],
    pub lo_b: [f64; 3],
    pub hi_b: [f64; 3],
}

/// A tree for traversal: inner links of kind "static" index `static_pairs`,
/// of kind "motion" `motion_pairs`.
#[derive(Debug, Default)]
pub(super) struct Tree {
    pub root: MotionNode,
    pub static_pairs: Vec<NodePair>,
    pub motion_pairs: Vec<MotionPair>,
}

impl Tree {
    /// Whether any node has linear motion bounds.
    pub fn moves(&self) -> bool {
        let r = &self.root;
        !self.motion_pairs.is_empty() || r.dlo.iter().chain(r.dhi.iter()).any(|&d| d != 0.0)
    }

    /// Bytes held (the root included).
    pub fn bytes(&self) -> u64 {
        (std::mem::size_of::<MotionNode>()
            + self.static_pairs.capacity() * std::mem::size_of::<NodePair>()
            + self.motion_pairs.capacity() * std::mem::size_of::<MotionPair>()) as u64
    }
}

/// Converts the builder's tree rooted at `root` (children in `pairs`).
/// `leaf_items(first, count, out)` appends the items of a leaf's primitives.
pub(super) fn finish(root: &Node, pairs: &[NodePair], leaf_items: &dyn Fn(usize, usize, &mut Vec<Item>)) -> Tree {
    let mut tree = Tree { root: MotionNode::default(), static_pairs: Vec::new(), motion_pairs: Vec::new() };
    let mut scratch = Vec::new();
    let mut cx = Context { pairs, leaf_items, tree: &mut tree, scratch: &mut scratch };
    let (node, _) = convert(root, &mut cx);
    tree.root = node;
    tree.static_pairs.shrink_to_fit();
    tree.motion_pairs.shrink_to_fit();
    tree
}

struct Context<'a> {
    pairs: &'a [NodePair],
    leaf_items: &'a dyn Fn(usize, usize, &mut Vec<Item>),
    tree: &'a mut Tree,
    scratch: &'a mut Vec<Item>,
}

fn convert(node: &Node, cx: &mut Context) -> (MotionNode, Item) {
    let (q0, q1) = node.time_range();
    if node.is_leaf() {
        cx.scratch.clear();
        (cx.leaf_items)(node.index(), node.count(), cx.scratch);
        let fitted = fit(cx.scratch, q0, q1, node.link);
        return (fitted, item_of(&fitted));
    }
    let pair = &cx.pairs[node.index()].0;
    let (c0, i0) = convert(&pair[0], cx);
    let (c1, i1) = convert(&pair[1], cx);
    let moving = |c: &MotionNode| c.dlo.iter().chain(c.dhi.iter()).any(|&d| d != 0.0);
    let tree = &mut *cx.tree;
    let link = if moving(&c0) || moving(&c1) {
        tree.motion_pairs.push(MotionPair([c0, c1]));
        Link::inner(tree.motion_pairs.len() - 1, true)
    } else {
        tree.static_pairs.push(NodePair([still(&c0), still(&c1)]));
        Link::inner(tree.static_pairs.len() - 1, false)
    };
    let fitted = fit(&[i0, i1], q0, q1, link);
    (fitted, item_of(&fitted))
}

/// A motion node that does not move, as a static node.
fn still(m: &MotionNode) -> Node {
    let (q0, q1) = m.time_range();
    Node::new(m.lo, m.hi, q0, q1, m.link)
}

/// The node's stored bounds as an item for its parent (the stored values are
/// already conservative, so containing them is enough).
fn item_of(m: &MotionNode) -> Item {
    let (q0, q1) = m.time_range();
    let lo_a = m.lo.map(|x| x as f64);
    let hi_a = m.hi.map(|x| x as f64);
    let lo_b = std::array::from_fn(|i| m.lo[i] as f64 + m.dlo[i] as f64);
    let hi_b = std::array::from_fn(|i| m.hi[i] as f64 + m.dhi[i] as f64);
    Item { a: q0 as f64, b: q1 as f64, lo_a, hi_a, lo_b, hi_b }
}

/// Fits linear bounds over `[q0, q1]` holding every item.
fn fit(items: &[Item], q0: u16, q1: u16, link: Link) -> MotionNode {
    let frame = Frame { start: q0 as f64, span: (q1 as f64 - q0 as f64).max(1.0) };
    let mut lo = [0.0f32; 3];
    let mut dlo = [0.0f32; 3];
    let mut hi = [0.0f32; 3];
    let mut dhi = [0.0f32; 3];
    for i in 0..3 {
        (lo[i], dlo[i]) = lower_face(items, &frame, |it| (it.lo_a[i], it.lo_b[i]));
        // The upper face is the lower face of the negated values.
        let (l, d) = lower_face(items, &frame, |it| (-it.hi_a[i], -it.hi_b[i]));
        (hi[i], dhi[i]) = (-l, -d);
    }
    MotionNode::new(lo, hi, dlo, dhi, q0, q1, link)
}

/// The node's time range, in quantised units.
struct Frame {
    start: f64,
    span: f64,
}

impl Frame {
    fn tau(&self, q: f64) -> f64 {
        (q - self.start) / self.span
    }
}

/// `(base, slope)` of a line `base + τ·slope` below every item's face (`face`
/// gives its values at the item's two times), made safe for `f32` evaluation.
fn lower_face(items: &[Item], frame: &Frame, face: impl Fn(&Item) -> (f64, f64)) -> (f32, f32) {
    let base_for = |d: f64| {
        items
            .iter()
            .map(|it| {
                let (va, vb) = face(it);
                (va - d * frame.tau(it.a)).min(vb - d * frame.tau(it.b))
            })
            .fold(f64::INFINITY, f64::min)
    };
    let slope_of = |va: f64, vb: f64, it: &Item| {
        let dt = frame.tau(it.b) - frame.tau(it.a);
        if dt > 0.0 {
            ((vb - va) / dt) as f32
        } else {
            0.0
        }
    };
    let first = &items[0];
    let shared = items.iter().all(|it| it.a == first.a && it.b == first.b);
    let slope = if shared {
        // One time range for all: the chord through the minima is the tightest.
        let va = items.iter().map(|it| face(it).0).fold(f64::INFINITY, f64::min);
        let vb = items.iter().map(|it| face(it).1).fold(f64::INFINITY, f64::min);
        slope_of(va, vb, first)
    } else {
        // Best mean height among slope 0 and the items' own slopes.
        let mut best = (0.0f32, base_for(0.0));
        for it in items {
            let (va, vb) = face(it);
            let d = slope_of(va, vb, it);
            if d.is_finite() && d != best.0 {
                let base = base_for(d as f64);
                if base + 0.5 * d as f64 > best.1 + 0.5 * best.0 as f64 {
                    best = (d, base);
                }
            }
        }
        best.0
    };
    let slope = if slope.is_finite() { slope } else { 0.0 };
    let d = slope as f64;
    let base = base_for(d);
    let margin = if slope == 0.0 { 0.0 } else { evaluation_error(base, d, frame.span) };
    (round_down(base - margin), slope)
}

/// A bound on the error of evaluating `base + τ·d` in `f32` at traversal time:
/// the ray's quantised time `tq = t·65535` is off by at most `2^-9` time units, the
/// scaled `τ` by two more roundings, then one product and one sum.
fn evaluation_error(base: f64, d: f64, span: f64) -> f64 {
    let eps = f32::EPSILON as f64;
    d.abs() * (2f64.powi(-9) / span + 8.0 * eps) + 4.0 * eps * base.abs() + 1e-37
}

/// The largest `f32` not above `v` (`v` finite or infinite; NaN gives `-∞`).
pub(super) fn round_down(v: f64) -> f32 {
    if v.is_nan() {
        return f32::NEG_INFINITY;
    }
    let x = v as f32;
    if (x as f64) <= v {
        return x;
    }
    // x > v: step one f32 down.
    if x == f32::INFINITY {
        return f32::MAX;
    }
    if x == 0.0 {
        return -f32::from_bits(1);
    }
    if x > 0.0 {
        f32::from_bits(x.to_bits() - 1)
    } else {
        f32::from_bits(x.to_bits() + 1)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn item(a: f64, b: f64, lo_a: f64, lo_b: f64) -> Item {
        Item { a, b, lo_a: [lo_a; 3], hi_a: [lo_a + 1.0; 3], lo_b: [lo_b; 3], hi_b: [lo_b + 1.0; 3] }
    }

    /// The `f32` evaluation at many times inside each item's range holds the item.
    fn assert_holds(items: &[Item], q0: u16, q1: u16) {
        let m = fit(items, q0, q1, Link::leaf(0, 1));
        for it in items {
            for k in 0..=200 {
                let s = k as f64 / 200.0;
                let q = it.a + (it.b - it.a) * s;
                let t = (q / 65535.0) as f32;
                let tq = t * 65535.0;
                // The item is only alive in its own range, at the exact time of t.
                let s_t = (t as f64 * 65535.0 - it.a) / (it.b - it.a);
                if !m.alive_at(tq) || !(0.0..=1.0).contains(&s_t) {
                    continue;
                }
                let (lo, hi) = m.box_at(tq);
                for i in 0..3 {
                    let want_lo = it.lo_a[i] + (it.lo_b[i] - it.lo_a[i]) * s_t;
                    let want_hi = it.hi_a[i] + (it.hi_b[i] - it.hi_a[i]) * s_t;
                    assert!(lo[i] as f64 <= want_lo, "lo {} > {want_lo} at s {s}", lo[i]);
                    assert!(hi[i] as f64 >= want_hi, "hi {} < {want_hi} at s {s}", hi[i]);
                }
                let (slo, shi) = m.swept();
                for i in 0..3 {
                    assert!(slo[i] <= lo[i] && shi[i] >= hi[i]);
                }
            }
        }
    }

    #[test]
    fn full_range_items_give_exact_chords() {
        let items = [item(0.0, 65535.0, 0.0, 10.0), item(0.0, 65535.0, 1.0, 9.0)];
        let m = fit(&items, 0, u16::MAX, Link::leaf(0, 2));
        assert!((m.lo[0] - 0.0).abs() < 1e-4 && (m.dlo[0] - 9.0).abs() < 1e-5, "{m:?}");
        assert!((m.hi[0] - 2.0).abs() < 1e-4 && (m.dhi[0] - 9.0).abs() < 1e-5, "{m:?}");
        assert_holds(&items, 0, u16::MAX);
    }

    #[test]
    fn static_items_give_static_bounds() {
        let items = [item(0.0, 65535.0, 3.0, 3.0), item(0.0, 65535.0, -1.0, -1.0)];
        let m = fit(&items, 0, u16::MAX, Link::leaf(0, 2));
        assert_eq!((m.lo, m.dlo, m.hi, m.dhi), ([-1.0; 3], [0.0; 3], [4.0; 3], [0.0; 3]));
    }

    #[test]
    fn mixed_ranges_are_held() {
        let q = |k: u32, n: u32| k as f64 * 65535.0 / n as f64;
        // Segments of K = 3 and K = 4 objects and a static one in one node.
        let items = [
            item(q(1, 3), q(2, 3), 0.0, 5.0),
            item(q(2, 4), q(3, 4), 3.0, 4.0),
            item(0.0, 65535.0, 2.0, 2.0),
            item(q(0, 4), q(1, 4), -1e6, 1e6),
        ];
        assert_holds(&items, 0, u16::MAX);
        assert_holds(&items[..2], (q(1, 3) as u16).min(q(2, 4) as u16), u16::MAX);
    }

    #[test]
    fn huge_and_tiny_motion_is_held() {
        for (a, b) in [(1e30, -1e30), (1e-30, 3e-30), (1.0, 1.0 + 1e-6), (3e38, -3e38)] {
            let items = [item(0.0, 65535.0, a, b), item(16383.75, 32767.5, b, a)];
            assert_holds(&items, 0, u16::MAX);
            let items = [item(512.0, 1024.0, a, b)];
            assert_holds(&items, 511, 1025);
        }
    }

    #[test]
    fn random_items_are_held() {
        let mut seed = 0x1234_5678u64;
        let mut rnd = move || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        for case in 0..300 {
            let k = [1u32, 2, 3, 7, 32, 128][case % 6];
            let scale = [1.0, 1e-20, 1e20, 3.0][case % 4];
            let n = 1 + (rnd() * 6.0) as usize;
            let mut items = Vec::new();
            let (mut q0, mut q1) = (u16::MAX, 0u16);
            let first_seg = (rnd() * k as f64) as u32;
            for _ in 0..n {
                let seg = if rnd() < 0.5 { first_seg } else { (rnd() * k as f64) as u32 };
                let (a, b) = (seg as f64 * 65535.0 / k as f64, (seg + 1) as f64 * 65535.0 / k as f64);
                q0 = q0.min(a.floor() as u16);
                q1 = q1.max(b.ceil() as u16);
                let la = ((rnd() - 0.5) * 10.0 * scale) as f32 as f64;
                let lb = ((rnd() - 0.5) * 10.0 * scale) as f32 as f64;
                let (wa, wb) = ((rnd() * scale) as f32 as f64, (rnd() * scale) as f32 as f64);
                items.push(Item { a, b, lo_a: [la; 3], hi_a: [la + wa; 3], lo_b: [lb; 3], hi_b: [lb + wb; 3] });
            }
            assert_holds(&items, q0, q1);
        }
    }

    #[test]
    fn round_down_is_below() {
        for v in [0.0, 1e-50, -1e-50, 1.0 / 3.0, -1.0 / 3.0, 1e300, -1e300, f32::MAX as f64 * 1.5] {
            let r = round_down(v);
            assert!(r as f64 <= v, "{v} -> {r}");
        }
        assert_eq!(round_down(2.0), 2.0);
    }
}
