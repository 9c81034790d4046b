//! Temporal visibility of one spatial sample: the paper's visible lists (§5.2,
//! DESIGN.md §3).
//!
//! Input: the eye ray and its conservative candidates. Each candidate's exact
//! coverage intervals come from [`crate::coverage`]; inside every elementary
//! interval (between consecutive coverage ends) the set of covering triangles is
//! fixed, and the front-most one changes only where two depth functions cross:
//! `s_i = s_j ⟺ D_i N_j − D_j N_i = 0`, a polynomial of degree ≤ 5 found with the
//! same robust root finder, and skipped when the two depth ranges on the interval
//! (conservative Bernstein bounds) cannot overlap.
//!
//! Output: the sample's [`VisibleList`] — disjoint time spans `(object, triangle,
//! segment, t0, t1)` in shutter order, the rest of the shutter being background —
//! and per object its temporal-filter-weighted visible time `τ_l`.
//!
//! Static meshes (one render-space key) take the static fast path: one coverage
//! test, no root solve, and of all static triangles covering the sample only the
//! nearest is kept (the ones behind it can never be visible). Both shortcuts are
//! exact; [`Visibility::shortcuts`] turns them off for tests and benchmarks.

use crate::accel::{Accel, Candidate};
use crate::coverage::{self, MovingTriangle, PreparedTriangle, TrianglePolys};
use crate::math::filter::Temporal;
use crate::math::poly::Poly;
use crate::geometry::SegmentIndex;
use crate::scene::Scene;
use glam::DVec3;
use std::time::Instant;

/// One visible span of a triangle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Span {
    pub object: u32,
    pub triangle: u32,
    pub segment: SegmentIndex,
    /// Shutter times, `t0 < t1`.
    pub t0: f64,
    pub t1: f64,
    /// Index of the triangle's polynomials in [`VisibleList::polys`].
    pub poly: u32,
}

/// The visibility result of one spatial sample (the paper's `V^n`).
#[derive(Debug, Clone, Default)]
pub struct VisibleList {
    /// The sample's eye-ray direction (the `f32` ray the candidates were found
    /// for, widened).
    pub dir: DVec3,
    /// Spans in shutter order, disjoint.
    pub spans: Vec<Span>,
    /// Per visible object, `(object, τ_l)` in increasing object order.
    pub objects: Vec<(u32, f64)>,
    /// Coverage polynomials of the triangles referenced by `spans`.
    pub polys: Vec<SpanGeometry>,
}

/// What shading needs to evaluate a span's triangle at a time: the oriented
/// edge functions and `D` of the sample's ray (104 bytes; the solver's full state
/// is not kept).
#[derive(Debug, Clone, Copy)]
pub enum SpanGeometry {
    Moving { edges: [Poly<3>; 3], d: Poly<4>, segments: u32 },
    /// A static triangle: barycentrics and distance are constant.
    Static { bary: [f64; 3], distance: f64 },
}

impl SpanGeometry {
    /// Barycentrics `(w0, w1, w2)` and ray distance at shutter time `t`, as
    /// [`TrianglePolys::barycentrics`] and [`TrianglePolys::distance`] give them.
    pub fn at(&self, segment: SegmentIndex, t: f64) -> ([f64; 3], f64) {
        match self {
            SpanGeometry::Static { bary, distance } => (*bary, *distance),
            SpanGeometry::Moving { edges, d, segments } => {
                let u = (t * *segments as f64 - segment as f64).clamp(0.0, 1.0);
                let e = edges.map(|p| p.eval(u));
                (coverage::barycentrics_from_edges(e), coverage::distance_from(d.eval(u), e))
            }
        }
    }
}

impl VisibleList {
    /// Total covered measure `Σ τ_l`.
    pub fn coverage(&self) -> f64 {
        self.objects.iter().map(|o| o.1).sum()
    }

    pub fn tau(&self, object: u32) -> f64 {
        self.objects.iter().find(|o| o.0 == object).map(|o| o.1).unwrap_or(0.0)
    }
}

/// Counters of the visibility stage.
#[derive(Debug, Clone, Copy, Default)]
pub struct VisStats {
    pub samples: u64,
    pub candidates: u64,
    /// Candidates of static meshes decided by one coverage test.
    pub static_tests: u64,
    /// Candidates of moving meshes decided by the root-finding solver.
    pub moving_solves: u64,
    /// Candidates skipped as back faces of closed meshes seen from outside.
    pub back_faces_skipped: u64,
    /// Candidates not solved because something nearer covers the whole shutter.
    pub occluded_skipped: u64,
    pub spans: u64,
    pub depth_solves: u64,
    pub seconds_candidates: f64,
    pub seconds_coverage: f64,
    pub seconds_depth: f64,
}

/// A covering piece of one candidate: `[t0, t1]` in shutter time.
#[derive(Debug, Clone, Copy)]
struct Piece {
    cand: usize,
    t0: f64,
    t1: f64,
}

/// Depth functions of a candidate on an elementary interval `[a, b]`,
/// re-parametrised to `w ∈ [0, 1]`, signs normalised so `D, N > 0` where covered.
#[derive(Debug, Clone, Copy)]
struct LocalDepth {
    d: Poly<4>,
    n: Poly<3>,
    lo: f64,
    hi: f64,
}

/// Per-thread scratch and the settings of the visibility stage.
pub struct Visibility<'a> {
    scene: &'a Scene,
    accel: &'a dyn Accel,
    temporal: &'a Temporal,
    /// Use the static fast paths (exact; off only to test that they are).
    pub shortcuts: bool,
    /// Per object: only front faces can be visible (see [`front_faces_only`]).
    front_only: &'a [bool],
    cands: Vec<Candidate>,
    geo: Vec<Option<SpanGeometry>>,
    meta: Vec<Candidate>,
    pieces: Vec<Piece>,
    intervals: Vec<(f64, f64)>,
    events: Vec<(f64, bool, u32)>,
    /// Per piece: its depth range over its covering interval, NaN until needed.
    ranges: Vec<(f64, f64)>,
    /// Solving order: `(box entry distance, box exit distance, candidate)`.
    order: Vec<(f64, f64, u32)>,
    /// Union of the covering pieces found so far (sorted, disjoint).
    covered: Vec<(f64, f64)>,
    /// Direct-mapped cache of the direction-independent part of the solver
    /// (`D(u)` and its sign runs, edge set-up) per (object, triangle, segment):
    /// neighbouring samples of a tile meet the same candidates.
    prepared: Vec<Option<(Candidate, PreparedTriangle)>>,
    static_tests: u64,
    moving_solves: u64,
    back_faces: u64,
    occluded: u64,
}

const PREPARED_CACHE: usize = 1 << 12;

fn cache_slot(c: &Candidate) -> usize {
    let h = crate::math::sampling::mix64(((c.object as u64) << 40) ^ ((c.segment as u64) << 32) ^ c.triangle as u64);
    (h as usize) & (PREPARED_CACHE - 1)
}

impl<'a> Visibility<'a> {
    /// `front_only` as [`front_faces_only`] gives it (empty: no culling). It is
    /// ignored when `shortcuts` is off.
    pub fn new(scene: &'a Scene, accel: &'a dyn Accel, temporal: &'a Temporal, shortcuts: bool, front_only: &'a [bool]) -> Self {
        Visibility {
            scene,
            accel,
            temporal,
            shortcuts,
            front_only,
            cands: Vec::new(),
            geo: Vec::new(),
            meta: Vec::new(),
            pieces: Vec::new(),
            intervals: Vec::new(),
            events: Vec::new(),
            ranges: Vec::new(),
            order: Vec::new(),
            covered: Vec::new(),
            prepared: vec![None; PREPARED_CACHE],
            static_tests: 0,
            moving_solves: 0,
            back_faces: 0,
            occluded: 0,
        }
    }

    /// Solves the visible list of the eye ray along `dir` into `out`.
    pub fn solve(&mut self, dir: glam::Vec3, out: &mut VisibleList, stats: &mut VisStats) {
        out.spans.clear();
        out.objects.clear();
        out.polys.clear();
        let d = dir.as_dvec3();
        out.dir = d;
        stats.samples += 1;

        let t_start = Instant::now();
        self.cands.clear();
        self.accel.candidates(glam::Vec3::ZERO, dir, &mut self.cands);
        // Backends return candidates in their own order; sort so that every backend
        // produces bit-identical results.
        self.cands.sort_unstable();
        self.cands.dedup();
        stats.candidates += self.cands.len() as u64;
        let t_cov = Instant::now();
        stats.seconds_candidates += (t_cov - t_start).as_secs_f64();

        self.static_tests = 0;
        self.moving_solves = 0;
        self.back_faces = 0;
        self.occluded = 0;
        self.coverage(d);
        stats.static_tests += self.static_tests;
        stats.moving_solves += self.moving_solves;
        stats.back_faces_skipped += self.back_faces;
        stats.occluded_skipped += self.occluded;
        let t_depth = Instant::now();
        stats.seconds_coverage += (t_depth - t_cov).as_secs_f64();

        self.resolve_depth(out, stats);
        stats.spans += out.spans.len() as u64;
        stats.seconds_depth += t_depth.elapsed().as_secs_f64();
    }

    /// Exact coverage of every candidate; fills `pieces`, `geo`, `meta` (slot `i`
    /// is candidate `i` of the sorted candidate list).
    ///
    /// With the shortcuts on, candidates are solved front to back by the entry
    /// distance of the ray into their segment's box, and once the covering pieces
    /// found so far cover the whole shutter with every one of them nearer than
    /// some depth `T` (their boxes' exit distances), every candidate whose box
    /// starts beyond `T` is hidden at every time and is not solved (counted as
    /// `occluded_skipped`). A static covering triangle hides everything beyond
    /// its distance on its own. The visible lists are the same; the order of
    /// the pieces (and with it every tie-break downstream) is the candidate
    /// order either way.
    fn coverage(&mut self, d: DVec3) {
        self.pieces.clear();
        self.geo.clear();
        self.meta.clear();
        let n = self.cands.len();
        self.geo.resize(n, None);
        self.meta.extend_from_slice(&self.cands);
        self.order.clear();
        self.covered.clear();
        if self.shortcuts {
            for (ci, c) in self.cands.iter().enumerate() {
                let mesh = &self.scene.objects[c.object as usize].mesh;
                let (near, far) = box_span(d, &mesh.segment_vertices(c.triangle, c.segment));
                self.order.push((near, far, ci as u32));
            }
            self.order.sort_unstable_by(|x, y| x.0.total_cmp(&y.0).then(x.2.cmp(&y.2)));
        } else {
            self.order.extend((0..n as u32).map(|ci| (0.0, f64::INFINITY, ci)));
        }
        // Nearest static covering triangle (distance, candidate slot).
        let mut best_static: Option<(f64, usize)> = None;
        // Everything beyond this distance is hidden at every time.
        let mut hidden_beyond = f64::INFINITY;
        // Farthest exit distance of the candidates that gave covering pieces.
        let mut cover_far = 0.0f64;
        for oi in 0..self.order.len() {
            let (near, far, ci) = self.order[oi];
            if near > hidden_beyond {
                self.occluded += (self.order.len() - oi) as u64;
                break;
            }
            let slot = ci as usize;
            let c = self.cands[slot];
            let mesh = &self.scene.objects[c.object as usize].mesh;
            let idx = mesh.triangles()[c.triangle as usize];
            let front_only = self.shortcuts && self.front_only.get(c.object as usize).copied().unwrap_or(false);
            if mesh.is_static() && self.shortcuts {
                let verts = mesh.segment_vertices(c.triangle, c.segment);
                self.static_tests += 1;
                let tri = verts.map(|v| v[0].as_dvec3());
                // A back face of a closed mesh seen from outside is never visible.
                if front_only && !(tri[0].dot(tri[1].cross(tri[2])) < 0.0) {
                    self.back_faces += 1;
                    continue;
                }
                if coverage::static_covers(d, tri, idx) {
                    let polys = TrianglePolys::new(d, &MovingTriangle { start: tri, end: tri, ids: idx });
                    let distance = polys.distance(0.5);
                    let bary = polys.barycentrics(0.5);
                    // Only the nearest static surface can ever be visible.
                    let replace = match best_static {
                        None => true,
                        Some((bd, bslot)) => distance < bd || (distance == bd && c < self.meta[bslot]),
                    };
                    if replace {
                        best_static = Some((distance, slot));
                    }
                    // It covers the whole shutter: nothing beyond it shows (the
                    // box's exit distance bounds the computed distance as well).
                    hidden_beyond = hidden_beyond.min(far.max(distance));
                    self.geo[slot] = Some(SpanGeometry::Static { bary, distance });
                }
                continue;
            }
            self.moving_solves += 1;
            let slot_c = cache_slot(&c);
            if !matches!(&self.prepared[slot_c], Some((key, _)) if *key == c) {
                let verts = mesh.segment_vertices(c.triangle, c.segment);
                let tri = MovingTriangle { start: verts.map(|v| v[0].as_dvec3()), end: verts.map(|v| v[1].as_dvec3()), ids: idx };
                self.prepared[slot_c] = Some((c, PreparedTriangle::new(&tri)));
            }
            let Some((_, prep)) = &self.prepared[slot_c] else {
                continue;
            };
            // Back faces of a closed mesh seen from outside are never visible: skip
            // the solve where `D > 0` throughout (front-facing is `D < 0`), clip the
            // covered set to `D < 0` otherwise.
            let d_runs = prep.d_runs();
            if front_only && d_runs.single_sign().is_some_and(|sg| sg >= 0) {
                self.back_faces += 1;
                continue;
            }
            self.intervals.clear();
            prep.covered(d, &mut self.intervals);
            if front_only && d_runs.single_sign().is_none() {
                clip_to_negative(&mut self.intervals, &d_runs);
            }
            if self.intervals.is_empty() {
                continue;
            }
            let geometry = SpanGeometry::Moving { edges: prep.edge_polys(d), d: prep.d_poly(), segments: mesh.segments().max(1) };
            let segments = mesh.segments();
            let k = c.segment as f64;
            let mut any = false;
            for &(u0, u1) in &self.intervals {
                let (t0, t1) = if segments == 0 {
                    (u0, u1)
                } else {
                    ((k + u0) / segments as f64, (k + u1) / segments as f64)
                };
                if t1 > t0 {
                    self.pieces.push(Piece { cand: slot, t0, t1 });
                    if self.shortcuts {
                        add_interval(&mut self.covered, t0, t1);
                    }
                    any = true;
                }
            }
            if any && self.shortcuts {
                cover_far = cover_far.max(far);
                if matches!(self.covered.as_slice(), [(a, b)] if *a <= 0.0 && *b >= 1.0) {
                    hidden_beyond = hidden_beyond.min(cover_far);
                }
            }
            self.geo[slot] = Some(geometry);
        }
        // Pieces in candidate order (each candidate's in time order), whatever the
        // order of solving.
        self.pieces.sort_by_key(|p| p.cand);
        if let Some((_, slot)) = best_static {
            self.pieces.push(Piece { cand: slot, t0: 0.0, t1: 1.0 });
        }
    }

    /// Depth of candidate `slot` on `[a, b]` as local polynomials in `w ∈ [0, 1]`.
    fn local_depth(&self, slot: usize, a: f64, b: f64) -> Option<LocalDepth> {
        let (d, n) = match self.geo[slot]? {
            SpanGeometry::Static { distance, .. } => {
                // s = D / N with N = 1: constant depth.
                (Poly { c: [distance, 0.0, 0.0, 0.0] }, Poly { c: [1.0, 0.0, 0.0] })
            }
            SpanGeometry::Moving { edges, d, segments } => {
                let seg = self.meta[slot].segment as f64;
                let k = segments as f64;
                // u = (a + w (b - a)) K - seg
                let alpha = a * k - seg;
                let beta = (b - a) * k;
                let n = edges[0].add(&edges[1]).add(&edges[2]);
                (d.compose_affine(alpha, beta), n.compose_affine(alpha, beta))
            }
        };
        // Orient so that D, N > 0 on the covered interval (sign of N at the middle).
        let sign = if n.eval(0.5) < 0.0 { -1.0 } else { 1.0 };
        let d = Poly { c: d.c.map(|x| x * sign) };
        let n = Poly { c: n.c.map(|x| x * sign) };
        let (dlo, dhi) = d.bounds_unit();
        let (nlo, nhi) = n.bounds_unit();
        let (lo, hi) = if nlo > 0.0 { (dlo.max(0.0) / nhi, dhi / nlo) } else { (0.0, f64::INFINITY) };
        Some(LocalDepth { d, n, lo, hi })
    }

    /// Conservative depth range of a piece over its whole covering interval
    /// (computed once per piece).
    fn piece_range(&mut self, piece: u32) -> (f64, f64) {
        let r = self.ranges[piece as usize];
        if !r.0.is_nan() {
            return r;
        }
        let p = self.pieces[piece as usize];
        let r = match self.local_depth(p.cand, p.t0, p.t1) {
            Some(l) => (l.lo, l.hi),
            None => (f64::INFINITY, f64::INFINITY),
        };
        self.ranges[piece as usize] = r;
        r
    }

    /// The live piece whose whole-interval depth range is strictly in front of
    /// every other live piece's, if there is one.
    fn dominant(&mut self, live: &[u32]) -> Option<u32> {
        let mut best: Option<(u32, f64)> = None;
        for &q in live {
            let (_, hi) = self.piece_range(q);
            if best.is_none_or(|b| hi < b.1) {
                best = Some((q, hi));
            }
        }
        let (front, hi) = best?;
        for &q in live {
            if q != front && !(self.piece_range(q).0 > hi) {
                return None;
            }
        }
        Some(front)
    }

    /// Builds the visible list from the covering pieces.
    fn resolve_depth(&mut self, out: &mut VisibleList, stats: &mut VisStats) {
        // Sweep the coverage ends in time order: `(time, is_start, piece)`, ends
        // before starts at equal times, so the active set between two consecutive
        // distinct times is exactly the pieces covering that elementary interval.
        self.events.clear();
        for (i, p) in self.pieces.iter().enumerate() {
            self.events.push((p.t0, true, i as u32));
            self.events.push((p.t1, false, i as u32));
        }
        self.events.sort_unstable_by(|x, y| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)).then(x.2.cmp(&y.2)));
        self.ranges.clear();
        self.ranges.resize(self.pieces.len(), (f64::NAN, f64::NAN));
        let mut slot_of_cand: Vec<u32> = vec![u32::MAX; self.geo.len()];
        let mut live: Vec<u32> = Vec::new();
        let mut active: Vec<usize> = Vec::new();
        let mut locals: Vec<LocalDepth> = Vec::new();
        let mut cuts: Vec<f64> = Vec::new();
        let mut e = 0;
        while e < self.events.len() {
            let a = self.events[e].0;
            while e < self.events.len() && self.events[e].0 == a {
                let (_, start, piece) = self.events[e];
                if start {
                    live.push(piece);
                } else if let Some(k) = live.iter().position(|&q| q == piece) {
                    live.swap_remove(k);
                }
                e += 1;
            }
            let Some(&(b, _, _)) = self.events.get(e) else { break };
            if live.is_empty() || !(b > a) {
                continue;
            }
            active.clear();
            active.extend(live.iter().map(|&q| self.pieces[q as usize].cand));
            if active.len() == 1 {
                push_span(out, &mut slot_of_cand, &self.meta, &self.geo, active[0], a, b);
                continue;
            }
            // When one piece's depth range over its whole covering interval lies in
            // front of every other live piece's, it is the front-most here: no
            // per-interval bounds, no root solve (the common case of a closed
            // surface's front and back).
            if let Some(front) = self.dominant(&live) {
                push_span(out, &mut slot_of_cand, &self.meta, &self.geo, self.pieces[front as usize].cand, a, b);
                continue;
            }
            active.sort_unstable();
            active.dedup();
            locals.clear();
            for &slot in &active {
                match self.local_depth(slot, a, b) {
                    Some(l) => locals.push(l),
                    None => locals.push(LocalDepth { d: Poly { c: [0.0; 4] }, n: Poly { c: [1.0, 0.0, 0.0] }, lo: f64::INFINITY, hi: f64::INFINITY }),
                }
            }
            // A candidate whose nearest depth lies behind some other candidate's
            // farthest depth is never in front: pairs involving it need no solve, and
            // neither do pairs whose depth ranges cannot overlap.
            let front_lo = locals.iter().map(|l| l.hi).fold(f64::INFINITY, f64::min);
            cuts.clear();
            cuts.push(0.0);
            {
                for i in 0..locals.len() {
                    for j in i + 1..locals.len() {
                        let (li, lj) = (&locals[i], &locals[j]);
                        if li.lo > lj.hi || lj.lo > li.hi || li.lo > front_lo || lj.lo > front_lo {
                            continue;
                        }
                        // s_i - s_j has the sign of D_i N_j - D_j N_i (N > 0).
                        let diff: Poly<6> = li.d.mul::<3, 6>(&lj.n).sub(&lj.d.mul::<3, 6>(&li.n));
                        stats.depth_solves += 1;
                        cuts.extend_from_slice(diff.sign_change_roots(0.0, 1.0).as_slice());
                    }
                }
            }
            cuts.push(1.0);
            cuts.sort_unstable_by(f64::total_cmp);
            cuts.dedup();
            for c in 0..cuts.len() - 1 {
                let (w0, w1) = (cuts[c], cuts[c + 1]);
                if !(w1 > w0) {
                    continue;
                }
                let wm = 0.5 * (w0 + w1);
                let mut best = 0usize;
                let mut best_s = f64::INFINITY;
                for (i, l) in locals.iter().enumerate() {
                    let n = l.n.eval(wm);
                    let s = if n != 0.0 { l.d.eval(wm) / n } else { f64::INFINITY };
                    // Ties (coincident surfaces) go to the lower candidate (object, triangle).
                    if s < best_s {
                        best_s = s;
                        best = i;
                    }
                }
                let t0 = if c == 0 { a } else { a + (b - a) * w0 };
                let t1 = if c + 2 == cuts.len() { b } else { a + (b - a) * w1 };
                push_span(out, &mut slot_of_cand, &self.meta, &self.geo, active[best], t0, t1);
            }
        }
        // τ per object, in object order.
        out.objects.clear();
        for s in &out.spans {
            let m = self.temporal.measure(s.t0, s.t1);
            match out.objects.iter_mut().find(|o| o.0 == s.object) {
                Some(o) => o.1 += m,
                None => out.objects.push((s.object, m)),
            }
        }
        out.objects.sort_unstable_by_key(|o| o.0);
    }
}

/// Which objects can show only their front faces: closed, consistently oriented
/// meshes ([`crate::geometry::MotionMesh::is_closed`]) whose bounds over the shutter do
/// not contain the eye. From outside a closed surface, the front-most hit along any
/// ray is a front face, so skipping back faces leaves the visible lists unchanged
/// (the solver is watertight: a front surface never leaks).
pub fn front_faces_only(scene: &Scene) -> Vec<bool> {
    scene
        .objects
        .iter()
        .map(|o| {
            let outside = match o.mesh.bounds() {
                Some((lo, hi)) => lo.cmpgt(glam::Vec3::ZERO).any() || hi.cmplt(glam::Vec3::ZERO).any(),
                None => false,
            };
            outside && o.mesh.is_closed()
        })
        .collect()
}

/// The distances `(near, far)` along the ray `s d`, `s >= 0`, between which it can
/// meet the triangle of `verts` at any time of its segment: the ray's entry into
/// and exit from the box of the six key positions (which contains the triangle at
/// every time between them), widened by a relative 1e-9 for rounding.
/// `(inf, inf)` when the ray misses the box.
fn box_span(d: DVec3, verts: &[[glam::Vec3; 2]; 3]) -> (f64, f64) {
    let mut lo = DVec3::splat(f64::INFINITY);
    let mut hi = DVec3::splat(f64::NEG_INFINITY);
    for v in verts.iter().flatten() {
        let p = v.as_dvec3();
        lo = lo.min(p);
        hi = hi.max(p);
    }
    let (mut near, mut far) = (0.0f64, f64::INFINITY);
    for axis in 0..3 {
        let (l, h, di) = (lo[axis], hi[axis], d[axis]);
        if di == 0.0 {
            if l > 0.0 || h < 0.0 {
                return (f64::INFINITY, f64::INFINITY);
            }
            continue;
        }
        let (a, b) = (l / di, h / di);
        let (a, b) = if a <= b { (a, b) } else { (b, a) };
        near = near.max(a);
        far = far.min(b);
    }
    // NaN (non-finite vertices) falls through as "not missed".
    if near > far * (1.0 + 1e-9) + f64::MIN_POSITIVE {
        return (f64::INFINITY, f64::INFINITY);
    }
    (near * (1.0 - 1e-9), if far.is_nan() { f64::INFINITY } else { far * (1.0 + 1e-9) })
}

/// Adds `[t0, t1]` to a sorted list of disjoint intervals, merging what touches.
fn add_interval(list: &mut Vec<(f64, f64)>, t0: f64, t1: f64) {
    let i = list.partition_point(|iv| iv.1 < t0);
    let mut j = i;
    let (mut a, mut b) = (t0, t1);
    while j < list.len() && list[j].0 <= b {
        a = a.min(list[j].0);
        b = b.max(list[j].1);
        j += 1;
    }
    list.splice(i..j, std::iter::once((a, b)));
}

/// Intersects sorted disjoint intervals with the pieces where `runs` is negative.
fn clip_to_negative(intervals: &mut Vec<(f64, f64)>, runs: &crate::math::poly::SignRuns) {
    let mut out: Vec<(f64, f64)> = Vec::with_capacity(intervals.len());
    for &(u0, u1) in intervals.iter() {
        for (lo, hi, sg) in runs.pieces() {
            if sg < 0 {
                let (a, b) = (u0.max(lo), u1.min(hi));
                if b > a {
                    out.push((a, b));
                }
            }
        }
    }
    *intervals = out;
}

/// Appends a span, merging it with the previous one when it continues the same
/// triangle and segment.
fn push_span(
    out: &mut VisibleList,
    slot_of_cand: &mut [u32],
    meta: &[Candidate],
    geo: &[Option<SpanGeometry>],
    slot: usize,
    t0: f64,
    t1: f64,
) {
    if !(t1 > t0) {
        return;
    }
    let c = meta[slot];
    if let Some(last) = out.spans.last_mut() {
        if last.object == c.object && last.triangle == c.triangle && last.segment == c.segment && last.t1 == t0 {
            last.t1 = t1;
            return;
        }
    }
    if slot_of_cand[slot] == u32::MAX {
        slot_of_cand[slot] = out.polys.len() as u32;
        if let Some(g) = geo[slot] {
            out.polys.push(g);
        }
    }
    out.spans.push(Span { object: c.object, triangle: c.triangle, segment: c.segment, t0, t1, poly: slot_of_cand[slot] });
}

#[cfg(test)]
mod tests {
    use super::{add_interval, box_span};
    use glam::{DVec3, Vec3};

    #[test]
    fn box_span_brackets_every_hit_of_the_moving_triangle() {
        let mut state = 0x1234_5678u64;
        let mut next = || {
            state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            ((state >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
        };
        for _ in 0..2000 {
            let mut verts = [[Vec3::ZERO; 2]; 3];
            for v in &mut verts {
                let p = Vec3::new(next() as f32, next() as f32, -3.0 + 2.0 * next() as f32);
                let m = Vec3::new(next() as f32, next() as f32, next() as f32) * 2.0;
                *v = [p, p + m];
            }
            // A point of the triangle at some time, and the eye ray through it.
            let (t, a, b) = (0.5 + 0.5 * next(), 0.5 + 0.5 * next(), 0.5 + 0.5 * next());
            let (a, b) = if a + b > 1.0 { (1.0 - a, 1.0 - b) } else { (a, b) };
            let at = |k: usize| verts[k][0].as_dvec3() * (1.0 - t) + verts[k][1].as_dvec3() * t;
            let p = at(0) * (1.0 - a - b) + at(1) * a + at(2) * b;
            let d = DVec3::new(p.x, p.y, p.z) * 0.37;
            let s = p.length() / d.length();
            let (near, far) = box_span(d, &verts);
            assert!(near <= s && s <= far, "{near} <= {s} <= {far}");
        }
        // A box behind the eye is missed.
        let behind = [[Vec3::new(0.0, 0.0, 1.0), Vec3::new(0.1, 0.0, 2.0)]; 3];
        assert_eq!(box_span(DVec3::new(0.0, 0.0, -1.0), &behind), (f64::INFINITY, f64::INFINITY));
    }

    #[test]
    fn add_interval_merges_touching_and_overlapping() {
        let mut l = Vec::new();
        add_interval(&mut l, 0.5, 0.7);
        add_interval(&mut l, 0.0, 0.2);
        add_interval(&mut l, 0.8, 1.0);
        assert_eq!(l, vec![(0.0, 0.2), (0.5, 0.7), (0.8, 1.0)]);
        add_interval(&mut l, 0.2, 0.5);
        assert_eq!(l, vec![(0.0, 0.7), (0.8, 1.0)]);
        add_interval(&mut l, 0.6, 0.9);
        assert_eq!(l, vec![(0.0, 1.0)]);
    }
}
