//! Space-time candidate bounds in the image plane: **slabs** (DESIGN.md §8).
//!
//! Why this module exists: every eye ray of the analytic method starts at the eye
//! (the origin of render space) and has `d.z = −1`, so the point `d` *is* the
//! ray's position `(x, y)` on the image plane `z = −1`, and "which triangles can
//! cover this sample during the shutter" is a 2D question about projected regions,
//! not a 3D ray–box one. A slab is one (object, triangle, motion segment) over a
//! sub-interval `[u0, u1]` of its segment, with a conservative image-plane box of
//! everything the triangle covers in that time and the range of its depth `−z`
//! (which is the ray parameter `s` of a hit, since `d.z = −1`).
//!
//! What it touches: the render-space keys and triangles of the scene's meshes
//! (read once, at build time) and the projection's view window. The backends
//! ([`super::embree`], [`super::bvh`], [`super::brute`]) only index these boxes;
//! the exact per-sample test and the solve are shared code in
//! [`crate::render::visibility`], so every backend sees the same candidates.
//!
//! # Why the boxes are conservative
//!
//! On a segment each vertex moves linearly in render space, `p(u) = p0 + u (p1 − p0)`.
//! Where all three vertices are in front of the eye (`z < 0`) at both ends of a
//! sub-interval, they are in front throughout it (`z` is linear), the central
//! projection `p ↦ (x/−z, y/−z)` maps each vertex's path to a straight segment
//! between its end projections, and maps the triangle at time `u` to the triangle of
//! its projected vertices. So the triangle at every `u` of the sub-interval projects
//! into the convex hull of the six projected end positions, and a sample it covers
//! (a hit `s d`, `s > 0`, inside it) lies in their bounding box. The box is computed
//! in `f64`, widened by a relative `1e-9` (far above the rounding of the
//! interpolation, the projection and the solver's own noise rule) and rounded
//! outwards to `f32`. The depth range is the min/max of `−z` over the six positions
//! (the triangle's depth at any time of the sub-interval is a convex combination).
//! The same hull also lies in the slab's **diagonal box**, the bounds of `x + y`
//! and `x − y` over the six projections (padded and rounded the same way): with the
//! box, an octagon around the hull, which cuts the corners an axis-aligned box
//! leaves around diagonal motion, edges and rotation (the stress scene at 480×270:
//! 28 % fewer candidates per visibility sample, 53 % fewer empty solves).
//!
//! * Where every vertex is behind the eye or on its plane (`z ≥ 0`) at both ends,
//!   the triangle is in the closed half-space `z ≥ 0` throughout and no eye ray
//!   (`s > 0`, `d.z = −1`) can hit it: **no slab**.
//! * Where some vertex crosses the eye plane, the sub-interval is halved (up to
//!   [`MAX_LEVEL`]); what still crosses gets the whole view window as its box
//!   (conservative, and rare: only geometry passing beside the eye).
//! * **Back faces.** For an object whose front faces alone can be visible
//!   ([`crate::render::visibility::front_faces_only`]), a sub-interval on which
//!   `D(u) = a·(b×c)` is robustly positive (Bernstein lower bound above a relative
//!   `1e-9` of its coefficients — far above the solver's noise, so the solver too sees
//!   `D > 0` there) is a back face throughout and gets no slab. The solver clips
//!   coverage to `D < 0` for such objects, so what it would find there is nothing.
//! * **Time subdivision.** A sub-interval is halved while the two halves' boxes
//!   together have less than [`SPLIT_AREA`] of its box's area (rotation, diagonal or
//!   depth motion, fast motion of small triangles), up to [`MAX_LEVEL`] levels.
//! * Boxes are clipped to the **view window** (the image-plane rectangle of every
//!   film position of the full frame, padded); a slab outside it is dropped: no
//!   sample ever lies there.
//!
//! Static meshes (one key) give one slab per triangle over the whole shutter.

use crate::coverage::{orientation_poly, MovingTriangle};
use crate::geometry::MotionMesh;
use crate::scene::Scene;
use glam::DVec3;
use rayon::prelude::*;

/// Deepest time subdivision of a segment: at most `2^MAX_LEVEL` slabs per segment.
pub const MAX_LEVEL: u32 = 4;

/// A sub-interval is halved when its halves' boxes together cover less than this
/// fraction of its own box's area.
pub const SPLIT_AREA: f64 = 0.75;


/// One parallel chunk's slabs: boxes, diagonal boxes, depth ranges, keys and its
/// counters.
type ChunkSlabs = (Vec<Rect2>, Vec<Rect2>, Vec<[f32; 2]>, Vec<SlabKey>, SlabStats);

/// Relative widening of every box and depth range (see the module docs).
const REL_PAD: f64 = 1e-9;

/// An axis-aligned rectangle on the image plane `z = −1`: `[x0, y0, x1, y1]`.
pub type Rect2 = [f32; 4];

/// The diagonal box of no bound: what a slab crossing the eye plane gets.
pub const NO_DIAG: Rect2 = [f32::NEG_INFINITY, f32::NEG_INFINITY, f32::INFINITY, f32::INFINITY];

/// The image-plane point `(x, y)` in diagonal coordinates `(x + y, x − y)`, as an
/// `f32` interval `[u0, v0, u1, v1]` that holds the exact values (the `f64` sums'
/// rounding included); a slab's diagonal box can hold the point only where
/// [`overlaps`] says the two meet.
#[inline]
pub fn diag_point(x: f64, y: f64) -> Rect2 {
    let (u, v) = (x + y, x - y);
    let e = 4.0 * f64::EPSILON * (x.abs() + y.abs());
    round_out([u - e, v - e, u + e, v + e])
}

/// The image-plane point `(x, y) / −z` of the eye ray of direction `dir`, as a
/// degenerate rectangle for [`crate::accel::Accel::slabs_in_rect`]; `None` for a
/// direction that does not point in front of the eye (`z ≥ 0`) or is not finite.
pub fn eye_point(dir: glam::Vec3) -> Option<Rect2> {
    if !(dir.z < 0.0) || !dir.is_finite() {
        return None;
    }
    let (x, y) = (dir.x / -dir.z, dir.y / -dir.z);
    Some([x, y, x, y])
}

/// What a slab belongs to: object, triangle, motion segment, and the sub-interval
/// `[index, index + 1] / 2^level` of the segment's parameter `u`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct SlabKey {
    pub object: u32,
    pub triangle: u32,
    pub segment: u16,
    /// `level << 12 | index` (level ≤ [`MAX_LEVEL`], index < `2^level`).
    pub part: u16,
}

impl SlabKey {
    /// The sub-interval `[u0, u1]` of the segment's parameter.
    pub fn interval(&self) -> (f64, f64) {
        let level = (self.part >> 12) as i32;
        let index = (self.part & 0xfff) as f64;
        let w = (0.5f64).powi(level);
        (index * w, (index + 1.0) * w)
    }
}

/// The slabs of a scene, in (object, triangle, segment, sub-interval) order.
#[derive(Debug, Default)]
pub struct Slabs {
    boxes: Vec<Rect2>,
    /// Each slab's diagonal box: bounds of `x + y` and `x − y` (see the module docs).
    diag: Vec<Rect2>,
    /// `[near, far]`: bounds of the hit distance `s` (= depth `−z`) of the slab.
    depth: Vec<[f32; 2]>,
    keys: Vec<SlabKey>,
    /// The view window every box was clipped to.
    window: Rect2,
    stats: SlabStats,
    /// The [`front_faces_only`] flags back faces were culled with, if any (the
    /// analytic method takes them from here rather than weld every mesh's vertices
    /// a second time: ~0.3 s on the 399k-triangle sphere).
    front_only: Option<Vec<bool>>,
}

/// Counters of the slab build (for `--stats` and the benches).
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct SlabStats {
    /// (triangle, segment) pairs considered.
    pub pairs: u64,
    pub slabs: u64,
    /// Sub-intervals dropped as back faces throughout.
    pub back_faces: u64,
    /// Sub-intervals dropped as behind the eye throughout.
    pub behind: u64,
    /// Sub-intervals dropped as outside the view window.
    pub outside: u64,
    /// Slabs that cross the eye plane (the whole window as their box).
    pub crossing: u64,
    /// Wall time of the build.
    pub seconds: f64,
}

impl Slabs {
    /// Builds the slabs of `scene` for sample directions inside `window` (the
    /// image-plane rectangle of the full frame). `front_only[o]`: object `o` shows
    /// only front faces (empty: none does).
    pub fn build(scene: &Scene, window: Rect2, front_only: &[bool]) -> Slabs {
        let t = std::time::Instant::now();
        // Work items: (object, first triangle, end triangle), in order.
        const CHUNK: u32 = 2048;
        let mut items = Vec::new();
        for (oi, o) in scene.objects.iter().enumerate() {
            let n = o.mesh.triangles().len() as u32;
            let mut t = 0;
            while t < n {
                items.push((oi as u32, t, (t + CHUNK).min(n)));
                t += CHUNK;
            }
        }
        let parts: Vec<ChunkSlabs> = items
            .par_iter()
            .map(|&(oi, t0, t1)| {
                let mesh = &scene.objects[oi as usize].mesh;
                let fo = front_only.get(oi as usize).copied().unwrap_or(false);
                let mut b = Builder { window, front_only: fo, out: Part::default(), scratch: Vec::new() };
                for tri in t0..t1 {
                    b.triangle(mesh, oi, tri);
                }
                let p = b.out;
                (p.boxes, p.diag, p.depth, p.keys, p.stats)
            })
            .collect();
        let n: usize = parts.iter().map(|p| p.0.len()).sum();
        let mut s = Slabs {
            boxes: Vec::with_capacity(n),
            diag: Vec::with_capacity(n),
            depth: Vec::with_capacity(n),
            keys: Vec::with_capacity(n),
            window,
            stats: SlabStats::default(),
            front_only: (!front_only.is_empty()).then(|| front_only.to_vec()),
        };
        let mut stats = SlabStats::default();
        for (b, g, d, k, st) in parts {
            s.boxes.extend(b);
            s.diag.extend(g);
            s.depth.extend(d);
            s.keys.extend(k);
            stats.pairs += st.pairs;
            stats.back_faces += st.back_faces;
            stats.behind += st.behind;
            stats.outside += st.outside;
            stats.crossing += st.crossing;
        }
        stats.slabs = s.keys.len() as u64;
        stats.seconds = t.elapsed().as_secs_f64();
        s.stats = stats;
        s
    }

    /// What the build did (counters and its time).
    pub fn stats(&self) -> SlabStats {
        self.stats
    }

    /// One slab per (object, triangle, segment) whose box is the whole view window
    /// and whose depth range is `[0, ∞]`: every triangle a candidate of every
    /// sample, no culling at all. The brute-force reference uses these, so that it
    /// checks the real slabs of the other backends instead of sharing them.
    pub fn trivial(scene: &Scene, window: Rect2) -> Slabs {
        let mut s = Slabs { window, ..Slabs::default() };
        for (oi, o) in scene.objects.iter().enumerate() {
            let segs = o.mesh.segments().max(1);
            for tri in 0..o.mesh.triangles().len() as u32 {
                for seg in 0..segs {
                    s.boxes.push(window);
                    s.diag.push(NO_DIAG);
                    s.depth.push([0.0, f32::INFINITY]);
                    s.keys.push(SlabKey { object: oi as u32, triangle: tri, segment: seg as u16, part: 0 });
                }
            }
        }
        s
    }

    pub fn len(&self) -> usize {
        self.keys.len()
    }

    pub fn is_empty(&self) -> bool {
        self.keys.is_empty()
    }

    pub fn boxes(&self) -> &[Rect2] {
        &self.boxes
    }

    pub fn box_of(&self, i: u32) -> Rect2 {
        self.boxes[i as usize]
    }

    /// Slab `i`'s diagonal box (see [`diag_point`]).
    pub fn diag_of(&self, i: u32) -> Rect2 {
        self.diag[i as usize]
    }

    pub fn depth_of(&self, i: u32) -> [f32; 2] {
        self.depth[i as usize]
    }

    pub fn key_of(&self, i: u32) -> SlabKey {
        self.keys[i as usize]
    }

    pub fn window(&self) -> Rect2 {
        self.window
    }

    /// Every slab whose box meets `rect` (closed boxes), by a linear scan: the
    /// reference the backends' broad phases are checked against.
    pub fn in_rect_linear(&self, rect: Rect2, out: &mut Vec<u32>) {
        out.extend((0..self.boxes.len() as u32).filter(|&i| overlaps(&self.boxes[i as usize], &rect)));
    }

    /// The [`front_faces_only`] flags the slabs were culled with, when they were.
    pub fn front_only(&self) -> Option<&[bool]> {
        self.front_only.as_deref()
    }

    /// Bytes held.
    pub fn memory_bytes(&self) -> u64 {
        (self.boxes.capacity() * 16 + self.diag.capacity() * 16 + self.depth.capacity() * 8 + self.keys.capacity() * std::mem::size_of::<SlabKey>()) as u64
    }
}

/// Whether two closed rectangles meet.
#[inline]
pub fn overlaps(a: &Rect2, b: &Rect2) -> bool {
    a[0] <= b[2] && b[0] <= a[2] && a[1] <= b[3] && b[1] <= a[3]
}

/// Whether the closed rectangle `r` contains the point `(x, y)`.
#[inline]
pub fn contains(r: &Rect2, x: f32, y: f32) -> bool {
    r[0] <= x && x <= r[2] && r[1] <= y && y <= r[3]
}

#[derive(Default)]
struct Part {
    boxes: Vec<Rect2>,
    diag: Vec<Rect2>,
    depth: Vec<[f32; 2]>,
    keys: Vec<SlabKey>,
    stats: SlabStats,
}

struct Builder {
    window: Rect2,
    front_only: bool,
    out: Part,
    scratch: Vec<SegmentSlab>,
}

/// The projected box and depth range of a set of render-space points, or why
/// there is none.
enum Footprint {
    /// `[x0, y0, x1, y1]`, `[near, far]` and the diagonal box `[u0, v0, u1, v1]`
    /// of `u = x + y`, `v = x − y`, in `f64`, already widened.
    Bounded([f64; 4], [f64; 2], [f64; 4]),
    /// Every point behind the eye or on its plane.
    Behind,
    /// Some point on or behind the eye plane, some in front.
    Crossing,
}

fn footprint(points: &[DVec3]) -> Footprint {
    let (mut x0, mut y0, mut x1, mut y1) = (f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY);
    let (mut near, mut far) = (f64::INFINITY, f64::NEG_INFINITY);
    let (mut u0, mut v0, mut u1, mut v1) = (f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY);
    // The largest |x| + |y| of a projection (for the diagonal pad).
    let mut l1 = 0.0f64;
    let mut behind = 0;
    let mut mag = 0.0f64;
    for p in points {
        mag = mag.max(p.abs().max_element());
    }
    if !mag.is_finite() {
        return Footprint::Crossing; // non-finite input: the conservative answer
    }
    for p in points {
        let w = -p.z;
        // Too close to the eye plane for a well-conditioned projection: treat as
        // crossing (the conservative answer).
        if !(w > 1e-6 * mag) {
            behind += 1;
            continue;
        }
        let (x, y) = (p.x / w, p.y / w);
        x0 = x0.min(x);
        x1 = x1.max(x);
        y0 = y0.min(y);
        y1 = y1.max(y);
        u0 = u0.min(x + y);
        u1 = u1.max(x + y);
        v0 = v0.min(x - y);
        v1 = v1.max(x - y);
        l1 = l1.max(x.abs() + y.abs());
        near = near.min(w);
        far = far.max(w);
    }
    if behind == points.len() {
        // All on or behind the eye plane (up to the margin above): behind only when
        // strictly so, else let the caller treat it as crossing.
        return if points.iter().all(|p| p.z >= 0.0) { Footprint::Behind } else { Footprint::Crossing };
    }
    if behind > 0 {
        return Footprint::Crossing;
    }
    // Rounding of the interpolated positions (~ε·mag) moves `x/w` by about
    // ε·(mag/w)·(1 + |x/w|); `w > 1e-6 mag` keeps that far below the pad.
    let pad = |a: f64, b: f64| REL_PAD * (a.abs().max(b.abs()) + mag / near) + f64::MIN_POSITIVE;
    let px = pad(x0, x1);
    let py = pad(y0, y1);
    let pd = REL_PAD * far + f64::MIN_POSITIVE;
    // `x/w + y/w` adds both projections' rounding and the sum's own.
    let pg = REL_PAD * (l1 + 2.0 * mag / near) + f64::MIN_POSITIVE;
    Footprint::Bounded([x0 - px, y0 - py, x1 + px, y1 + py], [(near - pd).max(0.0), far + pd], [u0 - pg, v0 - pg, u1 + pg, v1 + pg])
}

fn area(b: &[f64; 4]) -> f64 {
    (b[2] - b[0]).max(0.0) * (b[3] - b[1]).max(0.0)
}

/// `x` rounded down (`up = false`) or up to an `f32`.
#[inline]
fn round_f32(x: f64, up: bool) -> f32 {
    let f = x as f32;
    if up && (f as f64) < x {
        f.next_up()
    } else if !up && (f as f64) > x {
        f.next_down()
    } else {
        f
    }
}

/// The rectangle `[x0, y0, x1, y1]` rounded outwards to `f32` (lower corner down,
/// upper corner up): it holds the `f64` one.
#[inline]
pub(crate) fn round_out(b: [f64; 4]) -> Rect2 {
    [round_f32(b[0], false), round_f32(b[1], false), round_f32(b[2], true), round_f32(b[3], true)]
}

/// One slab of a (triangle, segment) pair, as [`segment_slabs`] makes it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SegmentSlab {
    /// `level << 12 | index`, as in [`SlabKey::part`].
    pub part: u16,
    pub rect: Rect2,
    /// The diagonal box (see [`diag_point`]; [`NO_DIAG`] where the slab crosses
    /// the eye plane).
    pub diag: Rect2,
    /// `[near, far]` depth (`−z`).
    pub depth: [f32; 2],
}

/// The slabs of one triangle over one motion segment, the vertices moving
/// linearly from `start` (`u = 0`) to `end` (`u = 1`); `is_static`: a triangle of
/// a static mesh (one slab over the whole shutter, the static path's plain
/// back-face rule). `window` is the view window the boxes are clipped to;
/// `front_only` drops the sub-intervals on which the triangle is a back face
/// throughout. Appends to `out` in sub-interval order; counts into `stats`.
// Eight plain inputs of one triangle's segment, each named at the call: a struct
// would only rename them.
#[allow(clippy::too_many_arguments)]
pub fn segment_slabs(
    start: [DVec3; 3],
    end: [DVec3; 3],
    ids: [u32; 3],
    is_static: bool,
    window: Rect2,
    front_only: bool,
    stats: &mut SlabStats,
    out: &mut Vec<SegmentSlab>,
) {
    let win = [window[0] as f64, window[1] as f64, window[2] as f64, window[3] as f64];
    let clip = |b: &[f64; 4]| [b[0].max(win[0]), b[1].max(win[1]), b[2].min(win[2]), b[3].min(win[3])];
    let mut emit = |stats: &mut SlabStats, part: u32, b: Option<([f64; 4], [f64; 2], [f64; 4])>| {
        let (c, d, g) = match b {
            Some((b, d, g)) => (clip(&b), d, round_out(g)),
            None => {
                stats.crossing += 1;
                (win, [0.0, f64::INFINITY], NO_DIAG)
            }
        };
        if !(c[0] <= c[2] && c[1] <= c[3]) {
            stats.outside += 1;
            return;
        }
        out.push(SegmentSlab {
            part: part as u16,
            rect: round_out(c),
            diag: g,
            depth: [round_f32(d[0], false), round_f32(d[1], true)],
        });
    };
    stats.pairs += 1;
    if is_static {
        // The static visibility path's own back-face rule (`D` evaluated plainly).
        if front_only && !(start[0].dot(start[1].cross(start[2])) < 0.0) {
            stats.back_faces += 1;
            return;
        }
        match footprint(&start) {
            Footprint::Bounded(b, d, g) => emit(stats, 0, Some((b, d, g))),
            Footprint::Behind => stats.behind += 1,
            Footprint::Crossing => emit(stats, 0, None),
        }
        return;
    }
    let d_poly = if front_only { Some(orientation_poly(&MovingTriangle { start, end, ids })) } else { None };
    let at = |u: f64| -> [DVec3; 3] { [0, 1, 2].map(|i| start[i] + (end[i] - start[i]) * u) };
    // Depth-first over the binary subdivision, left to right.
    let mut stack: Vec<(u32, u32)> = vec![(0, 0)];
    while let Some((level, index)) = stack.pop() {
        let part = (level << 12) | index;
        let w = (0.5f64).powi(level as i32);
        let (u0, u1) = (index as f64 * w, (index + 1) as f64 * w);
        if let Some(dp) = &d_poly {
            let (lo, _) = dp.compose_affine(u0, u1 - u0).bounds_unit();
            let mag: f64 = dp.c.iter().map(|c| c.abs()).sum();
            if lo > REL_PAD * mag {
                stats.back_faces += 1;
                continue;
            }
        }
        let (a, b) = (at(u0), at(u1));
        match footprint(&[a[0], a[1], a[2], b[0], b[1], b[2]]) {
            Footprint::Behind => stats.behind += 1,
            Footprint::Crossing => {
                if level < MAX_LEVEL {
                    stack.push((level + 1, 2 * index + 1));
                    stack.push((level + 1, 2 * index));
                } else {
                    emit(stats, part, None);
                }
            }
            Footprint::Bounded(bx, dr, dg) => {
                if level < MAX_LEVEL {
                    let m = at(0.5 * (u0 + u1));
                    let left = footprint(&[a[0], a[1], a[2], m[0], m[1], m[2]]);
                    let right = footprint(&[m[0], m[1], m[2], b[0], b[1], b[2]]);
                    if let (Footprint::Bounded(l, _, _), Footprint::Bounded(r, _, _)) = (&left, &right) {
                        if area(&clip(l)) + area(&clip(r)) < SPLIT_AREA * area(&clip(&bx)) {
                            stack.push((level + 1, 2 * index + 1));
                            stack.push((level + 1, 2 * index));
                            continue;
                        }
                    }
                }
                emit(stats, part, Some((bx, dr, dg)));
            }
        }
    }
}

impl Builder {
    fn triangle(&mut self, mesh: &MotionMesh, object: u32, tri: u32) {
        let segments = mesh.segments();
        let ids = mesh.triangles()[tri as usize];
        for seg in 0..segments.max(1) {
            let v = mesh.segment_vertices(tri, seg);
            let start = v.map(|p| p[0].as_dvec3());
            let end = v.map(|p| p[1].as_dvec3());
            self.scratch.clear();
            segment_slabs(start, end, ids, segments == 0, self.window, self.front_only, &mut self.out.stats, &mut self.scratch);
            for s in &self.scratch {
                self.out.boxes.push(s.rect);
                self.out.diag.push(s.diag);
                self.out.depth.push(s.depth);
                self.out.keys.push(SlabKey { object, triangle: tri, segment: seg as u16, part: s.part });
            }
        }
    }
}

/// The image-plane rectangle (on `z = −1`) of every film position of the full
/// frame of `scene`, widened by a relative `1e-6` for the rounding of the rays'
/// `f32` directions. Every eye ray the analytic method traces lies inside it.
pub fn view_window(scene: &Scene) -> Rect2 {
    let s = &scene.settings;
    let tan_half = (scene.camera.fov_y as f64 * 0.5).tan();
    let aspect = s.width.max(1) as f64 / s.height.max(1) as f64;
    let (hx, hy) = (tan_half * aspect, tan_half);
    let pad = 1e-6 * hx.max(hy);
    round_out([-hx - pad, -hy - pad, hx + pad, hy + pad])
}

/// The slabs the analytic method needs for `scene` (none for the other methods).
pub fn for_scene(scene: &Scene, cull_back_faces: bool) -> Slabs {
    if scene.settings.method != crate::scene::Method::Analytic {
        return Slabs { window: view_window(scene), ..Slabs::default() };
    }
    let front_only = if cull_back_faces { front_faces_only(scene) } else { Vec::new() };
    Slabs::build(scene, view_window(scene), &front_only)
}

/// Which objects can show only their front faces: closed, consistently oriented
/// meshes ([`MotionMesh::is_closed`]) wound **outwards** (counter-clockwise seen
/// from outside: a positive enclosed volume at every key) whose bounds over the
/// shutter do not contain the eye. From outside such a surface, the front-most hit
/// along any ray is a front face, so leaving out back faces leaves the visible
/// lists unchanged (the solver is watertight: a front surface never leaks). A
/// closed mesh wound inwards (an OBJ with flipped faces) shows its "back" faces
/// from outside and is not culled.
pub fn front_faces_only(scene: &Scene) -> Vec<bool> {
    scene
        .objects
        .iter()
        .map(|o| {
            let outside = match o.mesh.bounds() {
                Some((lo, hi)) => lo.cmpgt(glam::Vec3::ZERO).any() || hi.cmplt(glam::Vec3::ZERO).any(),
                None => false,
            };
            outside && o.mesh.is_closed() && wound_outwards(&o.mesh)
        })
        .collect()
}

/// Whether the closed mesh encloses a clearly positive volume at every key
/// (`Σ a · (b × c) > 0`, which does not depend on the origin for a closed mesh;
/// "clearly": above `1e-9` of the sum of the terms' magnitudes, so that rounding
/// cannot decide it).
fn wound_outwards(mesh: &MotionMesh) -> bool {
    mesh.keys().iter().all(|key| {
        let (mut v, mut mag) = (0.0f64, 0.0f64);
        for t in mesh.triangles() {
            let [a, b, c] = t.map(|i| key.get(i as usize).copied().unwrap_or_default().as_dvec3());
            let term = a.dot(b.cross(c));
            v += term;
            mag += a.length() * b.length() * c.length();
        }
        v > 1e-9 * mag
    })
}
