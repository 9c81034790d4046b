//! The flattened node layout and the conservative ray–box (slab) test.
//!
//! Pure data and arithmetic: knows nothing of scenes or meshes.

/// Number of quantisation steps of shutter time in a node: times are stored as
/// `u16` in units of `1 / TIME_STEPS`, rounded outwards.
pub(super) const TIME_STEPS: u32 = u16::MAX as u32;

/// Bits of a [`Link`] holding the index; the top 4 bits hold its kind.
const INDEX_BITS: u32 = 28;
const INDEX_MASK: u32 = (1 << INDEX_BITS) - 1;
/// Kind of an inner node whose children sit in a [`MotionPair`].
const MOTION_KIND: u32 = 15;
/// Largest number of primitives in one leaf (kinds 1..=14).
pub(super) const MAX_LEAF_PRIMS: usize = 14;
/// Largest index of a primitive or a node pair.
pub(super) const MAX_INDEX: usize = INDEX_MASK as usize;

/// Where a node leads: low 28 bits an index, high 4 bits the kind — 0: inner,
/// children in a [`NodePair`]; 15: inner, children in a [`MotionPair`];
/// 1..=14: a leaf of that many primitives starting at the index.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
#[repr(transparent)]
pub(super) struct Link(u32);

impl Link {
    pub fn leaf(first: usize, count: usize) -> Link {
        debug_assert!(first <= MAX_INDEX && (1..=MAX_LEAF_PRIMS).contains(&count));
        Link((first as u32 & INDEX_MASK) | (count as u32) << INDEX_BITS)
    }

    pub fn inner(pair: usize, motion: bool) -> Link {
        debug_assert!(pair <= MAX_INDEX);
        Link((pair as u32 & INDEX_MASK) | if motion { MOTION_KIND << INDEX_BITS } else { 0 })
    }

    #[inline(always)]
    fn kind(self) -> u32 {
        self.0 >> INDEX_BITS
    }

    /// Primitives of a leaf (0 for an inner node).
    #[inline(always)]
    pub fn count(self) -> usize {
        let k = self.kind();
        if k == MOTION_KIND {
            0
        } else {
            k as usize
        }
    }

    #[inline(always)]
    pub fn index(self) -> usize {
        (self.0 & INDEX_MASK) as usize
    }

    #[inline(always)]
    pub fn is_leaf(self) -> bool {
        self.count() != 0
    }

    /// Whether an inner node's children are a [`MotionPair`].
    #[inline(always)]
    pub fn is_motion(self) -> bool {
        self.kind() == MOTION_KIND
    }
}

/// Packs a quantised time range: start in the low 16 bits, end in the high.
fn pack_time(q0: u16, q1: u16) -> u32 {
    q0 as u32 | (q1 as u32) << 16
}

/// Whether the packed range `time` can hold a primitive alive at the quantised
/// ray time `tq = t · TIME_STEPS` (computed in `f32` from `t ∈ [0, 1]`).
/// Conservative: ranges are rounded outwards and rounding of `tq` is monotone,
/// so a time inside the exact range is never rejected. A NaN time never is.
#[inline(always)]
fn alive(time: u32, tq: f32) -> bool {
    let q0 = (time & 0xffff) as f32;
    let q1 = (time >> 16) as f32;
    !(tq < q0 || tq > q1)
}

/// A node whose box does not move: 32 bytes. Also the builder's node (box swept
/// over the node's time range).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
#[repr(C)]
pub(super) struct Node {
    pub lo: [f32; 3],
    pub hi: [f32; 3],
    pub link: Link,
    /// Quantised time range (start rounded down, end rounded up).
    time: u32,
}

impl Node {
    pub fn new(lo: [f32; 3], hi: [f32; 3], q0: u16, q1: u16, link: Link) -> Node {
        Node { lo, hi, link, time: pack_time(q0, q1) }
    }

    pub fn leaf(lo: [f32; 3], hi: [f32; 3], q0: u16, q1: u16, first: usize, count: usize) -> Node {
        Node::new(lo, hi, q0, q1, Link::leaf(first, count))
    }

    /// An inner node of the builder's tree (children in the builder's pairs).
    pub fn inner(lo: [f32; 3], hi: [f32; 3], q0: u16, q1: u16, pair: usize) -> Node {
        Node::new(lo, hi, q0, q1, Link::inner(pair, false))
    }

    pub fn is_leaf(&self) -> bool {
        self.link.is_leaf()
    }

    pub fn index(&self) -> usize {
        self.link.index()
    }

    pub fn count(&self) -> usize {
        self.link.count()
    }

    /// The node's quantised time range `(start, end)`.
    pub fn time_range(&self) -> (u16, u16) {
        (self.time as u16, (self.time >> 16) as u16)
    }

    #[inline(always)]
    pub fn alive_at(&self, tq: f32) -> bool {
        alive(self.time, tq)
    }
}

/// A node with **linear motion bounds**: 64 bytes. At normalised node time
/// `τ ∈ [0, 1]` over its time range the box is `lo + τ·dlo`, `hi + τ·dhi`; it holds
/// every primitive alive at that time. Rounding of that evaluation (and of `τ`)
/// is already folded into the stored values, so evaluating it in `f32` is
/// conservative. Over the whole range the node covers `[min(lo, lo + dlo),
/// max(hi, hi + dhi)]`, the box that time-free queries test.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
#[repr(C)]
pub(super) struct MotionNode {
    pub lo: [f32; 3],
    pub hi: [f32; 3],
    pub dlo: [f32; 3],
    pub dhi: [f32; 3],
    pub link: Link,
    time: u32,
    /// `1 / (q1 - q0)` of the time range.
    time_scale: f32,
    _pad: u32,
}

impl MotionNode {
    pub fn new(lo: [f32; 3], hi: [f32; 3], dlo: [f32; 3], dhi: [f32; 3], q0: u16, q1: u16, link: Link) -> MotionNode {
        let span = (q1 as f32 - q0 as f32).max(1.0);
        MotionNode { lo, hi, dlo, dhi, link, time: pack_time(q0, q1), time_scale: 1.0 / span, _pad: 0 }
    }

    pub fn time_range(&self) -> (u16, u16) {
        (self.time as u16, (self.time >> 16) as u16)
    }

    #[inline(always)]
    pub fn alive_at(&self, tq: f32) -> bool {
        alive(self.time, tq)
    }

    /// The box at the quantised ray time `tq`. A NaN time, or one outside the
    /// range (only through rounding, after [`Self::alive_at`]), gives the box over
    /// the whole range.
    #[inline(always)]
    pub fn box_at(&self, tq: f32) -> ([f32; 3], [f32; 3]) {
        let tau = (tq - (self.time & 0xffff) as f32) * self.time_scale;
        if !(0.0..=1.0).contains(&tau) {
            return self.swept();
        }
        let mut lo = [0.0; 3];
        let mut hi = [0.0; 3];
        for i in 0..3 {
            lo[i] = self.lo[i] + self.dlo[i] * tau;
            hi[i] = self.hi[i] + self.dhi[i] * tau;
        }
        (lo, hi)
    }

    /// The box over the whole time range.
    #[inline(always)]
    pub fn swept(&self) -> ([f32; 3], [f32; 3]) {
        let mut lo = [0.0; 3];
        let mut hi = [0.0; 3];
        for i in 0..3 {
            let l1 = self.lo[i] + self.dlo[i];
            let h1 = self.hi[i] + self.dhi[i];
            lo[i] = if l1 < self.lo[i] { l1 } else { self.lo[i] };
            hi[i] = if h1 > self.hi[i] { h1 } else { self.hi[i] };
        }
        (lo, hi)
    }
}

/// The two children of an inner node, side by side in one 64-byte cache line
/// (both are tested when their parent is visited).
#[derive(Debug, Clone, Copy, Default)]
#[repr(C, align(64))]
pub(super) struct NodePair(pub [Node; 2]);

/// Two children with linear motion bounds (two cache lines).
#[derive(Debug, Clone, Copy, Default)]
#[repr(C, align(64))]
pub(super) struct MotionPair(pub [MotionNode; 2]);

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
        for (i, &d) in dir.iter().enumerate() {
            let inv = 1.0 / d;
            r.negative[i] = inv.is_sign_negative();
            r.inv[i] = inv;
            if d != 0.0 && inv.is_infinite() {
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
    fn links_and_nodes_pack_fields() {
        let l = Link::leaf(MAX_INDEX, MAX_LEAF_PRIMS);
        assert_eq!((l.index(), l.count(), l.is_leaf(), l.is_motion()), (MAX_INDEX, MAX_LEAF_PRIMS, true, false));
        let l = Link::inner(12345, false);
        assert_eq!((l.index(), l.count(), l.is_leaf(), l.is_motion()), (12345, 0, false, false));
        let l = Link::inner(MAX_INDEX, true);
        assert_eq!((l.index(), l.count(), l.is_leaf(), l.is_motion()), (MAX_INDEX, 0, false, true));
        let n = Node::new([0.0; 3], [1.0; 3], 7, 9, l);
        assert_eq!(n.time_range(), (7, 9));
        assert_eq!(std::mem::size_of::<Node>(), 32);
        assert_eq!(std::mem::size_of::<NodePair>(), 64);
        assert_eq!(std::mem::size_of::<MotionNode>(), 64);
        assert_eq!(std::mem::size_of::<MotionPair>(), 128);
    }

    #[test]
    fn alive_at_is_inclusive_and_keeps_nan() {
        let n = Node::new([0.0; 3], [1.0; 3], 100, 200, Link::leaf(0, 1));
        assert!(n.alive_at(100.0) && n.alive_at(200.0) && n.alive_at(150.0));
        assert!(!n.alive_at(99.9) && !n.alive_at(200.1));
        assert!(n.alive_at(f32::NAN));
    }

    #[test]
    fn motion_boxes_interpolate() {
        let n = MotionNode::new([0.0; 3], [1.0; 3], [2.0, 0.0, -1.0], [2.0, 0.0, 0.0], 100, 300, Link::leaf(0, 1));
        assert_eq!(n.box_at(100.0), ([0.0; 3], [1.0; 3]));
        assert_eq!(n.box_at(200.0), ([1.0, 0.0, -0.5], [2.0, 1.0, 1.0]));
        assert_eq!(n.box_at(300.0), ([2.0, 0.0, -1.0], [3.0, 1.0, 1.0]));
        assert_eq!(n.swept(), ([0.0, 0.0, -1.0], [3.0, 1.0, 1.0]));
        assert_eq!(n.box_at(f32::NAN), n.swept());
        assert_eq!(n.box_at(99.0), n.swept());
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
