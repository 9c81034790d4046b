//! The flattened node layout and the conservative ray–box (slab) test.
//!
//! Pure data and arithmetic: knows nothing of scenes or meshes.

/// Number of quantisation steps of shutter time in a node: times are stored as
/// `u16` in units of `1 / TIME_STEPS`, rounded outwards.
pub(super) const TIME_STEPS: u32 = u16::MAX as u32;

/// Bits of [`Node::link`] holding the index; the top bits hold the leaf count.
const INDEX_BITS: u32 = 28;
const INDEX_MASK: u32 = (1 << INDEX_BITS) - 1;
/// Largest number of primitives in one leaf (the count has 4 bits, 0 = inner).
pub(super) const MAX_LEAF_PRIMS: usize = 15;
/// Largest index of a primitive or a node pair.
pub(super) const MAX_INDEX: usize = INDEX_MASK as usize;

/// One BVH node, 32 bytes: a padded box, a link and a quantised time range.
///
/// * Inner node (`count == 0`): `index` is the [`NodePair`] holding both children.
/// * Leaf (`count > 0`): `index` is its first primitive; the leaf holds `count`.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
#[repr(C)]
pub(super) struct Node {
    pub lo: [f32; 3],
    pub hi: [f32; 3],
    /// Low 28 bits: index; high 4 bits: leaf count (0 for an inner node).
    link: u32,
    /// Low 16 bits: start of the time range; high 16 bits: its end, in units of
    /// `1 / TIME_STEPS`, start rounded down and end rounded up.
    time: u32,
}

/// The two children of an inner node, side by side in one 64-byte cache line
/// (both are tested when their parent is visited).
#[derive(Debug, Clone, Copy, Default)]
#[repr(C, align(64))]
pub(super) struct NodePair(pub [Node; 2]);

impl Node {
    pub fn inner(lo: [f32; 3], hi: [f32; 3], q0: u16, q1: u16, pair: usize) -> Node {
        debug_assert!(pair <= MAX_INDEX);
        Node { lo, hi, link: pair as u32 & INDEX_MASK, time: q0 as u32 | (q1 as u32) << 16 }
    }

    pub fn leaf(lo: [f32; 3], hi: [f32; 3], q0: u16, q1: u16, first: usize, count: usize) -> Node {
        debug_assert!(first <= MAX_INDEX && (1..=MAX_LEAF_PRIMS).contains(&count));
        Node {
            lo,
            hi,
            link: (first as u32 & INDEX_MASK) | (count as u32) << INDEX_BITS,
            time: q0 as u32 | (q1 as u32) << 16,
        }
    }

    #[inline(always)]
    pub fn count(&self) -> usize {
        (self.link >> INDEX_BITS) as usize
    }

    #[inline(always)]
    pub fn index(&self) -> usize {
        (self.link & INDEX_MASK) as usize
    }

    #[inline(always)]
    pub fn is_leaf(&self) -> bool {
        self.count() != 0
    }

    /// The node's quantised time range `(start, end)`.
    pub fn time_range(&self) -> (u16, u16) {
        (self.time as u16, (self.time >> 16) as u16)
    }

    /// Whether the node can hold a primitive alive at the quantised ray time
    /// `tq = t · TIME_STEPS` (computed in `f32` from `t ∈ [0, 1]`). Conservative:
    /// the stored range is rounded outwards and rounding of `tq` is monotone, so a
    /// time inside the exact range is never rejected. A NaN time is never rejected.
    #[inline(always)]
    pub fn alive_at(&self, tq: f32) -> bool {
        let q0 = (self.time & 0xffff) as f32;
        let q1 = (self.time >> 16) as f32;
        !(tq < q0 || tq > q1)
    }
}

/// `1 + 2 γ₃` of Ize (2013), rounded up: scaling each slab's far distance by it
/// makes the float slab test accept every ray that meets the exact box.
const FAR_SCALE: f32 = 1.0 + 8.0 * f32::EPSILON;

/// A ray prepared for slab tests against many boxes.
///
/// For each axis the near plane is `lo` when the direction component is
/// non-negative, `hi` otherwise. A zero component gives an infinite reciprocal:
/// the plane distance is then `±∞` (origin strictly on one side) or NaN (origin
/// exactly on the plane), and NaN is dropped by `f32::max`/`min`, so a ray lying in
/// a face of a box counts as meeting it. A nonzero component whose reciprocal
/// overflows (a subnormal) would make the near distance wrongly `+∞`; such an axis
/// is made unbounded instead (near origin `+∞`, far origin `−∞`), which only adds
/// candidates.
#[derive(Debug, Clone, Copy)]
pub(super) struct SlabRay {
    near_origin: [f32; 3],
    far_origin: [f32; 3],
    inv: [f32; 3],
    negative: [bool; 3],
}

impl SlabRay {
    /// `None` when the origin or the direction has a NaN component (such a ray
    /// meets nothing).
    pub fn new(origin: [f32; 3], dir: [f32; 3]) -> Option<SlabRay> {
        if origin.iter().chain(dir.iter()).any(|x| x.is_nan()) {
            return None;
        }
        let mut r = SlabRay { near_origin: origin, far_origin: origin, inv: [0.0; 3], negative: [false; 3] };
        for i in 0..3 {
            let inv = 1.0 / dir[i];
            r.negative[i] = inv.is_sign_negative();
            r.inv[i] = inv;
            if dir[i] != 0.0 && inv.is_infinite() {
                r.inv[i] = f32::INFINITY;
                r.negative[i] = false;
                r.near_origin[i] = f32::INFINITY;
                r.far_origin[i] = f32::NEG_INFINITY;
            }
        }
        Some(r)
    }

    /// The entry distance of the ray into the box `[lo, hi]` clipped to
    /// `[0, limit]`, or `None` when the ray misses it there. Never `None` when the
    /// exact ray meets the box at some `0 ≤ s ≤ limit` (for distances and
    /// coordinates below `1e38` in magnitude).
    #[inline(always)]
    pub fn enter(&self, lo: &[f32; 3], hi: &[f32; 3], limit: f32) -> Option<f32> {
        let mut t_near = 0.0f32;
        let mut t_far = limit;
        for i in 0..3 {
            let (near, far) = if self.negative[i] { (hi[i], lo[i]) } else { (lo[i], hi[i]) };
            let tn = (near - self.near_origin[i]) * self.inv[i];
            let tf = (far - self.far_origin[i]) * self.inv[i] * FAR_SCALE;
            t_near = t_near.max(tn);
            t_far = t_far.min(tf);
        }
        if t_near <= t_far {
            Some(t_near)
        } else {
            None
        }
    }
}

/// A distance limit for [`SlabRay::enter`] that is at least `s` (an `f64` ray
/// distance) times `1 + γ₃`, so that pruning by it never drops a box whose exact
/// entry is at most `s`. NaN (no limit) becomes `+∞`.
#[inline]
pub(super) fn prune_limit(s: f64) -> f32 {
    let l = s as f32 * (1.0 + 16.0 * f32::EPSILON);
    if l.is_nan() {
        f32::INFINITY
    } else {
        l
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn node_packs_fields() {
        let n = Node::leaf([0.0; 3], [1.0; 3], 7, 9, MAX_INDEX, MAX_LEAF_PRIMS);
        assert_eq!((n.index(), n.count(), n.time_range()), (MAX_INDEX, MAX_LEAF_PRIMS, (7, 9)));
        let n = Node::inner([0.0; 3], [1.0; 3], 0, u16::MAX, 12345);
        assert!(!n.is_leaf());
        assert_eq!((n.index(), n.time_range()), (12345, (0, u16::MAX)));
        assert_eq!(std::mem::size_of::<Node>(), 32);
        assert_eq!(std::mem::size_of::<NodePair>(), 64);
    }

    #[test]
    fn alive_at_is_inclusive_and_keeps_nan() {
        let n = Node::leaf([0.0; 3], [1.0; 3], 100, 200, 0, 1);
        assert!(n.alive_at(100.0) && n.alive_at(200.0) && n.alive_at(150.0));
        assert!(!n.alive_at(99.9) && !n.alive_at(200.1));
        assert!(n.alive_at(f32::NAN));
    }

    #[test]
    fn slab_handles_zero_components_on_faces() {
        let lo = [0.0, 0.0, 0.0];
        let hi = [1.0, 1.0, 1.0];
        // Ray in the face x = 0, parallel to it.
        let r = SlabRay::new([0.0, 0.5, -1.0], [0.0, 0.0, 1.0]).unwrap();
        assert!(r.enter(&lo, &hi, f32::INFINITY).is_some());
        let r = SlabRay::new([1.0, 0.5, -1.0], [-0.0, 0.0, 1.0]).unwrap();
        assert!(r.enter(&lo, &hi, f32::INFINITY).is_some());
        // Just outside the face.
        let r = SlabRay::new([-1e-6, 0.5, -1.0], [0.0, 0.0, 1.0]).unwrap();
        assert!(r.enter(&lo, &hi, f32::INFINITY).is_none());
        // Zero direction: hits only from inside.
        let r = SlabRay::new([0.5, 0.5, 0.5], [0.0, 0.0, 0.0]).unwrap();
        assert_eq!(r.enter(&lo, &hi, f32::INFINITY), Some(0.0));
        let r = SlabRay::new([0.5, 0.5, 2.0], [0.0, 0.0, 0.0]).unwrap();
        assert!(r.enter(&lo, &hi, f32::INFINITY).is_none());
        // Behind the origin.
        let r = SlabRay::new([0.5, 0.5, 2.0], [0.0, 0.0, 1.0]).unwrap();
        assert!(r.enter(&lo, &hi, f32::INFINITY).is_none());
        // Starting inside.
        let r = SlabRay::new([0.5, 0.5, 0.5], [0.3, -0.2, 1.0]).unwrap();
        assert_eq!(r.enter(&lo, &hi, f32::INFINITY), Some(0.0));
        // Limit.
        let r = SlabRay::new([0.5, 0.5, -2.0], [0.0, 0.0, 1.0]).unwrap();
        assert!(r.enter(&lo, &hi, 1.5).is_none());
        assert!(r.enter(&lo, &hi, 2.0).is_some());
        assert!(SlabRay::new([f32::NAN, 0.0, 0.0], [0.0, 0.0, 1.0]).is_none());
    }

    #[test]
    fn slab_subnormal_component_is_conservative() {
        // Origin just below the slab y ∈ [0, 1]; the direction climbs into it at
        // s = 1e-40 / 1e-39 = 0.1, but 1 / 1e-39 overflows.
        let r = SlabRay::new([0.5, -1e-40, 0.5], [0.0, 1e-39, 0.0]).unwrap();
        assert!(r.enter(&[0.0; 3], &[1.0; 3], f32::INFINITY).is_some());
    }

    #[test]
    fn prune_limit_bounds_the_distance() {
        for s in [1e-30, 0.1, 1.0, 3.0, 1e30, 1e300] {
            assert!(prune_limit(s) as f64 >= s * (1.0 + 3.0 * f32::EPSILON as f64));
        }
        assert_eq!(prune_limit(f64::NAN), f32::INFINITY);
    }
}
