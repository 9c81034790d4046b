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

use crate::accel::slabs::{diag_point, overlaps, round_out, Rect2};
use crate::accel::{Accel, Candidate};
use crate::coverage::{self, MovingTriangle, PreparedTriangle, QuickReject};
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

/// Shutter time `t` as the parameter `u ∈ [0, 1]` of motion segment `segment` of
/// `segments` (what [`SpanGeometry::at`] and [`SpanGeometry::distance_at`] evaluate at).
#[inline]
fn segment_parameter(segments: u32, segment: SegmentIndex, t: f64) -> f64 {
    (t * segments as f64 - segment as f64).clamp(0.0, 1.0)
}

impl SpanGeometry {
    /// Barycentrics `(w0, w1, w2)` and ray distance at shutter time `t`, as
    /// [`TrianglePolys::barycentrics`] and [`TrianglePolys::distance`] give them.
    pub fn at(&self, segment: SegmentIndex, t: f64) -> ([f64; 3], f64) {
        match self {
            SpanGeometry::Static { bary, distance } => (*bary, *distance),
            SpanGeometry::Moving { edges, d, segments } => {
                let u = segment_parameter(*segments, segment, t);
                let e = edges.map(|p| p.eval(u));
                (coverage::barycentrics_from_edges(e), coverage::distance_from(d.eval(u), e))
            }
        }
    }

    /// The ray distance of [`Self::at`] alone (bit for bit), without the barycentrics.
    pub fn distance_at(&self, segment: SegmentIndex, t: f64) -> f64 {
        match self {
            SpanGeometry::Static { distance, .. } => *distance,
            SpanGeometry::Moving { edges, d, segments } => {
                let u = segment_parameter(*segments, segment, t);
                coverage::distance_from(d.eval(u), edges.map(|p| p.eval(u)))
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
    /// Moving solves that found no coverage at all.
    pub empty_solves: u64,
    /// Moving candidates the quick test rejected before any solve.
    pub quick_rejects: u64,
    /// Candidates skipped as back faces of closed meshes seen from outside.
    pub back_faces_skipped: u64,
    /// Candidates not solved because something nearer covers the whole shutter.
    pub occluded_skipped: u64,
    /// With [`Visibility::count_ideal`]: candidates that cover the sample at some
    /// shutter time.
    pub ideal: u64,
    pub spans: u64,
    pub depth_solves: u64,
    /// Seconds gathering cells' candidates (the broad phase), every gather
    /// timed. This and the two below are CPU seconds summed over threads; the
    /// two below are estimates (see [`TIMING_STRIDE`]).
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

/// The per-sample work lists of depth resolution, kept between samples.
#[derive(Debug, Default)]
struct DepthScratch {
    /// Pieces covering the current elementary interval.
    live: Vec<u32>,
    /// Their cell slots.
    active: Vec<usize>,
    locals: Vec<LocalDepth>,
    /// Where the front-most candidate can change, in `[0, 1]`.
    cuts: Vec<f64>,
}

/// Edge of a candidate cell in film pixels: the samples of a cell share one
/// broad-phase query and the candidates' prepared solver state.
pub const CELL_PIXELS: f64 = 8.0;

/// The visibility stages are timed on one solve in this many (their seconds in
/// [`VisStats`] are that solve's times this many times over: an estimate, close
/// over the many thousands of solves of a tile).
const TIMING_STRIDE: u64 = 16;

/// How many cells a [`Visibility`] keeps (least recently used goes first): up to
/// [`CELL_CACHE`] while together they hold under [`CELL_CACHE_BYTES`], and never
/// fewer than [`CELL_CACHE_MIN`] whatever their size. A tile's region grown by its
/// ring of neighbours spans 6 × 6 cells, and target-error mode sweeps it several
/// times: with 8 cells every sweep gathered every cell again (the stress scene at
/// 480×270, `--target-error 0.03`: 2.5 gathers per cell; 2.0 with these bounds).
/// The budget is per thread (each has its own [`Visibility`]).
const CELL_CACHE: usize = 64;
const CELL_CACHE_MIN: usize = 8;
const CELL_CACHE_BYTES: usize = 48 << 20;

/// One (object, triangle, segment) of a cell, with the slabs of it that meet the
/// cell (at `first..first + count` of the cell's entry-major `slabs`) and its
/// per-cell state, all in one record: a candidate's first touch in a sample reads
/// one cache line, not one per array.
#[derive(Debug, Clone, Copy)]
struct Entry {
    cand: Candidate,
    first: u32,
    count: u32,
    /// The sample that last met it (no entry is solved twice).
    seen: u32,
    /// Index into the cell's `prepared` and `quick` (`u32::MAX`: not yet): the
    /// direction-independent solver state and the quick-reject bounds, made on
    /// first use.
    prepared_at: u32,
    quick_at: u32,
    /// Static: some sample has tested it (it is prepared at the second).
    met: bool,
    /// Static, of a closed mesh seen from outside: [`FACING_UNKNOWN`] until a
    /// sample first meets it, then [`FACING_FRONT`] or [`FACING_BACK`].
    facing: u8,
}

const FACING_UNKNOWN: u8 = 0;
const FACING_FRONT: u8 = 1;
const FACING_BACK: u8 = 2;

impl Entry {
    fn new(cand: Candidate, first: u32, count: u32) -> Self {
        Entry { cand, first, count, seen: u32::MAX, prepared_at: u32::MAX, quick_at: u32::MAX, met: false, facing: FACING_UNKNOWN }
    }
}

/// One slab of a cell's entry: its image-plane box and diagonal box, depth range,
/// sub-interval in shutter time and of its segment's parameter.
#[derive(Debug, Clone, Copy)]
struct CellSlab {
    rect: Rect2,
    diag: Rect2,
    depth: [f32; 2],
    times: [f64; 2],
    urange: [f64; 2],
}

/// The candidates of one cell of the image plane: every slab whose box meets the
/// cell, grouped per (object, triangle, segment) in candidate order, and the same
/// slabs sorted by their near depth as flat arrays for the per-sample scan.
struct Cell {
    key: (i64, i64),
    /// Last use (for the cache).
    stamp: u64,
    entries: Vec<Entry>,
    /// Entry-major.
    slabs: Vec<CellSlab>,
    /// The slabs sorted by near depth (ties: candidate order): box corners, near
    /// depth and entry, one array each, and the diagonal boxes (tested per hit).
    x0: Vec<f32>,
    diag: Vec<Rect2>,
    y0: Vec<f32>,
    x1: Vec<f32>,
    y1: Vec<f32>,
    near: Vec<f32>,
    entry: Vec<u32>,
    prepared: Vec<PreparedTriangle>,
    quick: Vec<QuickReject>,
    /// Every (object, triangle, segment) of the scene, no boxes: the fallback for
    /// directions outside the view window.
    everything: bool,
}

/// The image-plane grid of candidate cells (the view window cut into squares of
/// [`CELL_PIXELS`] film pixels).
#[derive(Debug, Clone, Copy)]
struct CellGrid {
    window: [f64; 4],
    cell: [f64; 2],
}

impl CellGrid {
    fn new(scene: &Scene, window: Rect2) -> Self {
        let s = &scene.settings;
        let w = [window[0] as f64, window[1] as f64, window[2] as f64, window[3] as f64];
        let cx = (w[2] - w[0]) / s.width.max(1) as f64 * CELL_PIXELS;
        let cy = (w[3] - w[1]) / s.height.max(1) as f64 * CELL_PIXELS;
        CellGrid { window: w, cell: [cx.max(f64::MIN_POSITIVE), cy.max(f64::MIN_POSITIVE)] }
    }

    /// The cell of image-plane point `(x, y)`, or `None` outside the window.
    fn cell_of(&self, x: f64, y: f64) -> Option<(i64, i64)> {
        let w = &self.window;
        if !(x >= w[0] && x <= w[2] && y >= w[1] && y <= w[3]) {
            return None;
        }
        Some((((x - w[0]) / self.cell[0]).floor() as i64, ((y - w[1]) / self.cell[1]).floor() as i64))
    }

    /// The rectangle of cell `key`, widened by a relative `1e-6` (every point the
    /// cell is assigned, after rounding, lies inside), rounded outwards to `f32`.
    fn rect(&self, key: (i64, i64)) -> Rect2 {
        let x0 = self.window[0] + key.0 as f64 * self.cell[0];
        let y0 = self.window[1] + key.1 as f64 * self.cell[1];
        let (x1, y1) = (x0 + self.cell[0], y0 + self.cell[1]);
        let pad = 1e-6 * (x0.abs().max(x1.abs()).max(y0.abs()).max(y1.abs()) + self.cell[0] + self.cell[1]);
        let f = |v: f64, up: bool| {
            let r = v as f32;
            if up && (r as f64) < v {
                r.next_up()
            } else if !up && (r as f64) > v {
                r.next_down()
            } else {
                r
            }
        };
        [f(x0 - pad, false), f(y0 - pad, false), f(x1 + pad, true), f(y1 + pad, true)]
    }
}

/// Per-thread scratch and the settings of the visibility stage.
pub struct Visibility<'a> {
    scene: &'a Scene,
    accel: &'a dyn Accel,
    temporal: &'a Temporal,
    /// Use the static fast paths (exact; off only to test that they are).
    pub shortcuts: bool,
    /// Count the candidates that cover each sample at some time
    /// ([`VisStats::ideal`]): an extra exact solve of every candidate.
    pub count_ideal: bool,
    /// Per object: only front faces can be visible (see [`front_faces_only`]).
    front_only: &'a [bool],
    grid: CellGrid,
    /// Boxed, so that taking one out for a sample moves a pointer, not the cell.
    #[allow(clippy::vec_box)]
    cells: Vec<Box<Cell>>,
    /// What stands in for the cell taken out during a sample (allocated once).
    spare: Option<Box<Cell>>,
    clock: u64,
    /// Counts the solves: the stages are timed on every [`TIMING_STRIDE`]-th.
    solves: u64,
    /// Scratch of [`Self::gather`]: `(near depth, slab)` keys in scan order.
    order: Vec<u64>,
    /// Per slab of the cell being gathered, its entry.
    slab_entry: Vec<u32>,
    slab_ids: Vec<u32>,
    /// Per entry of the current cell: its span geometry for this sample.
    geo: Vec<Option<SpanGeometry>>,
    /// Entries of the current cell touched by this sample (to reset `geo`).
    touched: Vec<u32>,
    /// Per entry: index into the visible list's polys (`u32::MAX`: none yet).
    poly_slot: Vec<u32>,
    /// Per entry of the current cell touched by this sample: its candidate key
    /// (for depth resolution).
    meta: Vec<Candidate>,
    pieces: Vec<Piece>,
    intervals: Vec<(f64, f64)>,
    /// The depth sweep's coverage ends, one sort key each ([`event_key`]).
    events: Vec<u128>,
    /// Per piece: its depth range over its covering interval, NaN until needed.
    ranges: Vec<(f64, f64)>,
    /// The occlusion bound of the sample being solved.
    occ: Occluders,
    /// Scratch of [`Self::resolve_depth`].
    depth_scratch: DepthScratch,
    /// The current candidate's slabs that contain the point: (shutter-time
    /// range, near, far) as ray parameters.
    hit_slabs: Vec<([f64; 2], f64, f64, [f64; 2])>,
    /// Counts the samples (the `seen` marks of the cells).
    sample_id: u32,
    candidates: u64,
    static_tests: u64,
    moving_solves: u64,
    empty_solves: u64,
    quick_rejects: u64,
    back_faces: u64,
    occluded: u64,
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
            count_ideal: false,
            front_only,
            grid: CellGrid::new(scene, accel.slabs().window()),
            cells: Vec::new(),
            spare: None,
            clock: 0,
            solves: 0,
            order: Vec::new(),
            slab_entry: Vec::new(),
            slab_ids: Vec::new(),
            geo: Vec::new(),
            touched: Vec::new(),
            poly_slot: Vec::new(),
            meta: Vec::new(),
            pieces: Vec::new(),
            intervals: Vec::new(),
            events: Vec::new(),
            ranges: Vec::new(),
            occ: Occluders::default(),
            depth_scratch: DepthScratch::default(),
            hit_slabs: Vec::new(),
            sample_id: 0,
            candidates: 0,
            static_tests: 0,
            moving_solves: 0,
            empty_solves: 0,
            quick_rejects: 0,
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

        // Each stage's seconds: read the clock on every TIMING_STRIDE-th solve only
        // (three clock reads were ~5 % of a static scene's render) and count them
        // that many times over.
        let timed = self.solves % TIMING_STRIDE == 0;
        self.solves += 1;
        let clock = || timed.then(Instant::now);
        let lap = |from: Option<Instant>, to: Option<Instant>| match (from, to) {
            (Some(a), Some(b)) => (b - a).as_secs_f64() * TIMING_STRIDE as f64,
            _ => 0.0,
        };
        // The ray's point on the image plane z = -1 (exactly (x, y) for the
        // camera's rays, whose d.z = -1).
        let key = if d.z < 0.0 && d.is_finite() { self.grid.cell_of(d.x / -d.z, d.y / -d.z) } else { None };
        let (ci, gather_seconds) = self.cell(key);
        stats.seconds_candidates += gather_seconds;
        let t_cov = clock();

        self.candidates = 0;
        self.static_tests = 0;
        self.moving_solves = 0;
        self.empty_solves = 0;
        self.quick_rejects = 0;
        self.back_faces = 0;
        self.occluded = 0;
        let stand_in = self.spare.take().unwrap_or_else(|| Box::new(Cell::empty()));
        let mut cell = std::mem::replace(&mut self.cells[ci], stand_in);
        self.coverage(d, &mut cell);
        if self.count_ideal {
            stats.ideal += self.covering(d, &cell);
        }
        stats.candidates += self.candidates;
        stats.static_tests += self.static_tests;
        stats.moving_solves += self.moving_solves;
        stats.empty_solves += self.empty_solves;
        stats.quick_rejects += self.quick_rejects;
        stats.back_faces_skipped += self.back_faces;
        stats.occluded_skipped += self.occluded;
        let t_depth = clock();
        stats.seconds_coverage += lap(t_cov, t_depth);

        self.resolve_depth(out, stats);
        self.spare = Some(std::mem::replace(&mut self.cells[ci], cell));
        for &e in &self.touched {
            self.geo[e as usize] = None;
            self.poly_slot[e as usize] = u32::MAX;
        }
        self.touched.clear();
        stats.spans += out.spans.len() as u64;
        stats.seconds_depth += lap(t_depth, clock());
    }

    /// The cache slot of cell `key` (`None`: everything), gathered if not cached,
    /// and the seconds gathering it took (every gather is timed: they are rare).
    ///
    /// This and the three other stages of a sample ([`Self::gather`],
    /// [`Self::coverage`], [`Self::resolve_depth`]) stay out of line on purpose:
    /// a profile then attributes a sample's time to its stages, and each is
    /// called at most once per sample, so the call itself costs nothing measurable.
    #[inline(never)]
    fn cell(&mut self, key: Option<(i64, i64)>) -> (usize, f64) {
        self.clock += 1;
        let want = key.unwrap_or((i64::MIN, i64::MIN));
        let mut seconds = 0.0;
        let ci = match self.cells.iter().position(|c| c.key == want) {
            Some(i) => i,
            None => {
                let t = Instant::now();
                // Far over the byte budget (cells grow as they are used), least
                // recently used cells are freed, down to the minimum count.
                let mut bytes: usize = self.cells.iter().map(|c| c.bytes()).sum();
                while bytes > 2 * CELL_CACHE_BYTES && self.cells.len() > CELL_CACHE_MIN {
                    let lru = self.cells.iter().enumerate().min_by_key(|c| c.1.stamp).map_or(0, |c| c.0);
                    bytes -= self.cells.swap_remove(lru).bytes();
                }
                // Else the least recently used cell's vectors are refilled (their
                // allocations kept: no fresh pages per gather).
                let i = if self.cells.len() < CELL_CACHE_MIN || (self.cells.len() < CELL_CACHE && bytes < CELL_CACHE_BYTES) {
                    self.cells.push(Box::new(Cell::empty()));
                    self.cells.len() - 1
                } else {
                    self.cells.iter().enumerate().min_by_key(|c| c.1.stamp).map_or(0, |c| c.0)
                };
                let mut cell = std::mem::replace(&mut self.cells[i], Box::new(Cell::empty()));
                self.gather(key, &mut cell);
                self.cells[i] = cell;
                seconds = t.elapsed().as_secs_f64();
                i
            }
        };
        self.cells[ci].stamp = self.clock;
        let n = self.cells[ci].entries.len();
        if self.geo.len() < n {
            self.geo.resize(n, None);
            self.poly_slot.resize(n, u32::MAX);
            self.meta.resize(n, Candidate { object: 0, triangle: 0, segment: 0 });
        }
        (ci, seconds)
    }

    /// The candidates of cell `key` from the accelerator's broad phase; `None`:
    /// every (object, triangle, segment) of the scene.
    #[inline(never)]
    fn gather(&mut self, key: Option<(i64, i64)>, cell: &mut Cell) {
        cell.clear();
        match key {
            Some(k) => {
                cell.key = k;
                self.slab_ids.clear();
                self.accel.slabs_in_rect(self.grid.rect(k), &mut self.slab_ids);
                // Slabs are stored in candidate order: sorting their indices groups
                // each (object, triangle, segment) and orders the entries.
                self.slab_ids.sort_unstable();
                // Every vector below but the entries gets one element per slab.
                let n = self.slab_ids.len();
                cell.slabs.reserve(n);
                for v in [&mut cell.x0, &mut cell.y0, &mut cell.x1, &mut cell.y1, &mut cell.near] {
                    v.reserve(n);
                }
                cell.entry.reserve(n);
                cell.diag.reserve(n);
                let slabs = self.accel.slabs();
                for &i in &self.slab_ids {
                    let k = slabs.key_of(i);
                    let cand = Candidate { object: k.object, triangle: k.triangle, segment: k.segment as u32 };
                    match cell.entries.last_mut() {
                        Some(e) if e.cand == cand => e.count += 1,
                        _ => cell.entries.push(Entry::new(cand, cell.slabs.len() as u32, 1)),
                    }
                    // The slab's sub-interval in shutter time.
                    let segs = self.scene.objects[k.object as usize].mesh.segments();
                    let (u0, u1) = k.interval();
                    let times = if segs == 0 {
                        [0.0, 1.0]
                    } else {
                        let kk = k.segment as f64;
                        [(kk + u0) / segs as f64, (kk + u1) / segs as f64]
                    };
                    cell.slabs.push(CellSlab { rect: slabs.box_of(i), diag: slabs.diag_of(i), depth: slabs.depth_of(i), times, urange: [u0, u1] });
                }
                // The scan order: slabs by near depth (`total_cmp`), ties by
                // candidate order — which is slab order, the entries' slabs being
                // consecutive: one integer key per slab, `(near, slab)`.
                let order = &mut self.order;
                order.clear();
                self.slab_entry.clear();
                for (ei, e) in cell.entries.iter().enumerate() {
                    for s in e.first..e.first + e.count {
                        order.push(((total_order_key_f32(cell.slabs[s as usize].depth[0]) as u64) << 32) | s as u64);
                        self.slab_entry.push(ei as u32);
                    }
                }
                if self.shortcuts {
                    order.sort_unstable();
                }
                for &key in order.iter() {
                    let s = key as u32;
                    let (near, ei) = (cell.slabs[s as usize].depth[0], self.slab_entry[s as usize]);
                    let b = cell.slabs[s as usize].rect;
                    cell.diag.push(cell.slabs[s as usize].diag);
                    cell.x0.push(b[0]);
                    cell.y0.push(b[1]);
                    cell.x1.push(b[2]);
                    cell.y1.push(b[3]);
                    cell.near.push(near);
                    cell.entry.push(ei);
                }
            }
            None => {
                cell.key = (i64::MIN, i64::MIN);
                cell.everything = true;
                for (oi, o) in self.scene.objects.iter().enumerate() {
                    let segs = o.mesh.segments().max(1);
                    for tri in 0..o.mesh.triangles().len() as u32 {
                        for segment in 0..segs {
                            cell.entries.push(Entry::new(Candidate { object: oi as u32, triangle: tri, segment }, 0, 0));
                        }
                    }
                }
            }
        }
    }

    /// Exact coverage of every candidate of `cell` the ray's point lies in; fills
    /// `pieces` and `geo` (slot = entry index in the cell, i.e. candidate order).
    ///
    /// With the shortcuts on, candidates are solved front to back by the nearest
    /// depth of their slabs, and once the covering pieces found so far cover the
    /// whole shutter with every one of them nearer than some depth `T` (the far
    /// depth of their slabs at the ray's point), every candidate whose slabs start
    /// beyond `T` is hidden at every time and is not solved (counted as
    /// `occluded_skipped`). A static covering triangle hides everything beyond its
    /// distance on its own. The visible lists are the same; the order of the
    /// pieces (and with it every tie-break downstream) is the candidate order
    /// either way.
    #[inline(never)]
    fn coverage(&mut self, d: DVec3, cell: &mut Cell) {
        self.pieces.clear();
        let (qx, qy) = (d.x / -d.z, d.y / -d.z);
        // Nearest static covering triangle (distance, candidate slot).
        let mut best_static: Option<(f64, usize)> = None;
        // What is hidden when: everything farther than the nearest covering
        // surface's far bound at each time.
        self.occ.reset();
        // The ray parameter is the depth scaled by 1 / -d.z.
        let scale = 1.0 / -d.z;
        // The point as an f32 interval (exact for the camera's rays).
        let qr = round_out([qx, qy, qx, qy]);
        let [qx0, qy0, qx1, qy1] = qr;
        // And in diagonal coordinates, for the slabs' diagonal boxes.
        let qd = diag_point(qx, qy);
        self.sample_id = self.sample_id.wrapping_add(1);
        if self.sample_id == u32::MAX {
            cell.entries.iter_mut().for_each(|e| e.seen = u32::MAX);
            self.sample_id = 0;
        }
        let sample = self.sample_id;
        let n_scan = if cell.everything { cell.entries.len() } else { cell.x0.len() };
        let mut hits: u64;
        let mut base = 0usize;
        let mut stop = false;
        while base < n_scan {
            let len = (n_scan - base).min(64);
            hits = if cell.everything {
                if len == 64 { u64::MAX } else { (1u64 << len) - 1 }
            } else {
                scan64(&cell.x0[base..base + len], &cell.y0[base..base + len], &cell.x1[base..base + len], &cell.y1[base..base + len], qx0, qx1, qy0, qy1)
            };
            while hits != 0 {
                let j = hits.trailing_zeros() as usize;
                hits &= hits - 1;
                let i = base + j;
                // The slab's diagonal box, for the slabs whose box holds the point
                // (one test per hit: cheaper than a second scan of every box on
                // the 399k sphere, where it rejects 2.4 % of the candidates).
                if !cell.everything && !overlaps(&cell.diag[i], &qd) {
                    continue;
                }
                let slot = if cell.everything { i } else { cell.entry[i] as usize };
                let e = &mut cell.entries[slot];
                if e.seen == sample {
                    continue;
                }
                e.seen = sample;
                let e = *e;
                self.candidates += 1;
                if stop {
                    self.occluded += 1;
                    continue;
                }
                // The slabs of the entry that contain the point: their time
                // ranges and depth bounds (ray parameters, widened for rounding).
                self.hit_slabs.clear();
                if cell.everything {
                    self.hit_slabs.push(([0.0, 1.0], 0.0, f64::INFINITY, [0.0, 1.0]));
                } else {
                    // An entry of one slab: the scan's, whose boxes hold the point.
                    let hit = |sl: &CellSlab| (sl.times, sl.depth[0] as f64 * scale * (1.0 - 1e-9), sl.depth[1] as f64 * scale * (1.0 + 1e-9), sl.urange);
                    if e.count == 1 {
                        self.hit_slabs.push(hit(&cell.slabs[e.first as usize]));
                    } else {
                        for sl in &cell.slabs[e.first as usize..(e.first + e.count) as usize] {
                            if overlaps(&sl.rect, &qr) && overlaps(&sl.diag, &qd) {
                                self.hit_slabs.push(hit(sl));
                            }
                        }
                    }
                    // Sorted by near: nothing after this slab starts before it.
                    if cell.near[i] as f64 * scale * (1.0 - 1e-9) > self.occ.max {
                        self.occluded += 1;
                        stop = true;
                        continue;
                    }
                }
                // Hidden at every time it can cover the point: behind a nearer
                // covering surface throughout each of its slabs' time ranges.
                if self.shortcuts && self.hit_slabs.iter().all(|&(t, near, _, _)| self.occ.below(t[0], t[1], near)) {
                    self.occluded += 1;
                    continue;
                }
                let far = self.hit_slabs.iter().fold(f64::NEG_INFINITY, |m, h| m.max(h.2));
            let c = e.cand;
            let mesh = &self.scene.objects[c.object as usize].mesh;
            let idx = mesh.triangles()[c.triangle as usize];
            let front_only = self.shortcuts && self.front_only.get(c.object as usize).copied().unwrap_or(false);
            if mesh.is_static() && self.shortcuts {
                self.static_tests += 1;
                let verts = || mesh.segment_vertices(c.triangle, c.segment).map(|v| v[0].as_dvec3());
                // A back face of a closed mesh seen from outside is never visible
                // (decided once per cell: the eye is fixed).
                if front_only {
                    if cell.entries[slot].facing == FACING_UNKNOWN {
                        let tri = verts();
                        cell.entries[slot].facing = if tri[0].dot(tri[1].cross(tri[2])) < 0.0 { FACING_FRONT } else { FACING_BACK };
                    }
                    if cell.entries[slot].facing == FACING_BACK {
                        self.back_faces += 1;
                        continue;
                    }
                }
                // Prepared once per cell, when a second sample meets it or it
                // first covers one (its hit distance needs it); from then on its
                // own predicate, which is `static_covers` (see their tests), costs
                // less. (A triangle of a dense mesh met once is not prepared.)
                let hit = match cell.entries[slot].prepared_at {
                    u32::MAX => {
                        let tri = verts();
                        let covers = coverage::static_covers(d, tri, idx);
                        let still = move || MovingTriangle { start: tri, end: tri, ids: idx };
                        let at = (covers || cell.entries[slot].met).then(|| cell.prepared_index(slot, still));
                        cell.entries[slot].met = true;
                        at.filter(|_| covers).map(|at| cell.prepared[at].static_point(d))
                    }
                    at => cell.prepared[at as usize].static_hit(d),
                };
                if let Some((distance, bary)) = hit {
                    // Only the nearest static surface can ever be visible.
                    let replace = match best_static {
                        None => true,
                        Some((bd, bslot)) => distance < bd || (distance == bd && c < self.meta[bslot]),
                    };
                    if replace {
                        best_static = Some((distance, slot));
                    }
                    // It covers the whole shutter: nothing beyond it shows (the
                    // slab's far depth bounds the computed distance as well).
                    self.occ.lower(0.0, 1.0, far.max(distance));
                    self.set_geo(slot, c, SpanGeometry::Static { bary, distance });
                }
                continue;
            }
            let tri = || {
                let verts = mesh.segment_vertices(c.triangle, c.segment);
                MovingTriangle { start: verts.map(|v| v[0].as_dvec3()), end: verts.map(|v| v[1].as_dvec3()), ids: idx }
            };
            // Cheap conservative rejection on each slab's own time range, before
            // any preparation or root solve. Not where the one slab met is the
            // whole segment: there the solver's first step (each edge's sign bound
            // over the segment, D's runs) is the same test, and stops as early.
            let whole_segment = self.hit_slabs.len() == 1 && self.hit_slabs[0].3 == [0.0, 1.0];
            if self.shortcuts && !cell.everything && !whole_segment {
                if cell.entries[slot].quick_at == u32::MAX {
                    cell.entries[slot].quick_at = cell.quick.len() as u32;
                    cell.quick.push(QuickReject::new(&tri()));
                }
                // Slabs the test rejects cannot hold coverage (nor occlusion).
                if let Some(q) = cell.quick[cell.entries[slot].quick_at as usize].along(d) {
                    self.hit_slabs.retain(|h| !q.misses(h.3[0], h.3[1]));
                }
                if self.hit_slabs.is_empty() {
                    self.quick_rejects += 1;
                    continue;
                }
            }

            self.moving_solves += 1;
            let at = cell.prepared_index(slot, tri);
            let prep = &cell.prepared[at];
            // Back faces of a closed mesh seen from outside are never visible: skip
            // the solve where `D > 0` throughout (front-facing is `D < 0`), clip the
            // covered set to `D < 0` otherwise.
            let d_runs = prep.d_runs();
            if front_only && d_runs.single_sign().is_some_and(|sg| sg >= 0) {
                self.back_faces += 1;
                continue;
            }
            self.intervals.clear();
            let edges = prep.covered_with_edges(d, &mut self.intervals);
            if front_only && d_runs.single_sign().is_none() {
                clip_to_negative(&mut self.intervals, d_runs);
            }
            if self.intervals.is_empty() {
                self.empty_solves += 1;
                continue;
            }
            let edges = edges.unwrap_or_else(|| prep.edge_polys(d));
            let geometry = SpanGeometry::Moving { edges, d: prep.d_poly(), segments: mesh.segments().max(1) };
            let segments = mesh.segments();
            let k = c.segment as f64;
            for &(u0, u1) in &self.intervals {
                let (t0, t1) = if segments == 0 {
                    (u0, u1)
                } else {
                    ((k + u0) / segments as f64, (k + u1) / segments as f64)
                };
                if t1 > t0 {
                    self.pieces.push(Piece { cand: slot, t0, t1 });
                    if self.shortcuts {
                        // Farther than the far bound of the slabs this piece lies
                        // in is hidden during the piece.
                        let f = self.hit_slabs.iter().filter(|h| h.0[0] < t1 && h.0[1] > t0).fold(f64::NEG_INFINITY, |m, h| m.max(h.2));
                        self.occ.lower(t0, t1, if f.is_finite() { f } else { far });
                    }
                }
            }
            self.set_geo(slot, c, geometry);
            }
            base += len;
        }
        // Pieces in candidate order (each candidate's in time order), whatever the
        // order of solving.
        self.pieces.sort_by_key(|p| p.cand);
        if let Some((_, slot)) = best_static {
            self.pieces.push(Piece { cand: slot, t0: 0.0, t1: 1.0 });
        }
    }

    /// How many entries of `cell` (all of them the conservative slabs may hold at
    /// the sample's point) cover the eye ray of direction `d` at some shutter
    /// time, front- or back-facing: each solved afresh, exactly, with no shortcut.
    fn covering(&mut self, d: DVec3, cell: &Cell) -> u64 {
        let (qx, qy) = (d.x / -d.z, d.y / -d.z);
        let qr = round_out([qx, qy, qx, qy]);
        let mut n = 0;
        for e in &cell.entries {
            let inside = cell.everything || cell.slabs[e.first as usize..(e.first + e.count) as usize].iter().any(|s| overlaps(&s.rect, &qr));
            if !inside {
                continue;
            }
            let c = e.cand;
            let mesh = &self.scene.objects[c.object as usize].mesh;
            let ids = mesh.triangles()[c.triangle as usize];
            let verts = mesh.segment_vertices(c.triangle, c.segment);
            let tri = MovingTriangle { start: verts.map(|v| v[0].as_dvec3()), end: verts.map(|v| v[1].as_dvec3()), ids };
            self.intervals.clear();
            PreparedTriangle::new(&tri).covered(d, &mut self.intervals);
            n += !self.intervals.is_empty() as u64;
        }
        n
    }

    /// Records the span geometry of entry `slot` (candidate `cand`) for this sample.
    fn set_geo(&mut self, slot: usize, cand: Candidate, g: SpanGeometry) {
        if self.geo[slot].is_none() {
            self.touched.push(slot as u32);
        }
        self.geo[slot] = Some(g);
        self.meta[slot] = cand;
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
    #[inline(never)]
    fn resolve_depth(&mut self, out: &mut VisibleList, stats: &mut VisStats) {
        // One candidate (a static surface alone, a triangle the sample sees
        // nothing behind): its pieces, in time order and disjoint, are the spans;
        // what the sweep below makes of them too.
        if let Some(first) = self.pieces.first() {
            let cand = first.cand;
            if self.pieces.iter().all(|p| p.cand == cand) {
                let mut slot_of_cand = std::mem::take(&mut self.poly_slot);
                for p in &self.pieces {
                    push_span(out, &mut slot_of_cand, &self.meta, &self.geo, cand, p.t0, p.t1);
                }
                self.poly_slot = slot_of_cand;
                self.object_times(out);
                return;
            }
        }
        // Sweep the coverage ends in time order (`total_cmp`), ends before starts
        // at equal times, then by piece, so the active set between two consecutive
        // distinct times is exactly the pieces covering that elementary interval:
        // one integer key per event, made once (every key is distinct, so the order
        // is the same for any sort).
        self.events.clear();
        for (i, p) in self.pieces.iter().enumerate() {
            self.events.push(event_key(p.t0, true, i as u32));
            self.events.push(event_key(p.t1, false, i as u32));
        }
        self.events.sort_unstable();
        self.ranges.clear();
        self.ranges.resize(self.pieces.len(), (f64::NAN, f64::NAN));
        let mut slot_of_cand = std::mem::take(&mut self.poly_slot);
        // Scratch kept between samples (taken out so `self` stays borrowable).
        let mut scratch = std::mem::take(&mut self.depth_scratch);
        let DepthScratch { live, active, locals, cuts } = &mut scratch;
        live.clear();
        let mut e = 0;
        while e < self.events.len() {
            let a = event_at(&self.pieces, self.events[e]).0;
            while let Some(&key) = self.events.get(e) {
                let (t, start, piece) = event_at(&self.pieces, key);
                if t != a {
                    break;
                }
                if start {
                    live.push(piece);
                } else if let Some(k) = live.iter().position(|&q| q == piece) {
                    live.swap_remove(k);
                }
                e += 1;
            }
            let Some(b) = self.events.get(e).map(|&k| event_at(&self.pieces, k).0) else { break };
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
            if let Some(front) = self.dominant(live) {
                push_span(out, &mut slot_of_cand, &self.meta, &self.geo, self.pieces[front as usize].cand, a, b);
                continue;
            }
            active.sort_unstable();
            active.dedup();
            locals.clear();
            for &slot in active.iter() {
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
        self.poly_slot = slot_of_cand;
        self.depth_scratch = scratch;
        self.object_times(out);
    }

    /// `τ` per object of the spans of `out`, in object order.
    fn object_times(&self, out: &mut VisibleList) {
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

pub use crate::accel::slabs::front_faces_only;

/// Bit `j` set where box `j` (corners `x0[j], y0[j], x1[j], y1[j]`, at most 64)
/// meets the point interval `[qx0, qx1] × [qy0, qy1]`. Branch-free so that it
/// vectorises.
#[inline]
#[allow(clippy::too_many_arguments)]
fn scan64(x0: &[f32], y0: &[f32], x1: &[f32], y1: &[f32], qx0: f32, qx1: f32, qy0: f32, qy1: f32) -> u64 {
    let n = x0.len().min(64).min(y0.len()).min(x1.len()).min(y1.len());
    let mut flags = [0u8; 64];
    for j in 0..n {
        flags[j] = ((x0[j] <= qx1) & (qx0 <= x1[j]) & (y0[j] <= qy1) & (qy0 <= y1[j])) as u8;
    }
    // Eight 0/1 bytes at a time into eight bits (bit j of a byte group's result is
    // its byte j: the multiply moves byte j's bit to bit 56 + j without carries).
    let mut mask = 0u64;
    for (k, group) in flags.chunks_exact(8).enumerate() {
        let w = u64::from_le_bytes([group[0], group[1], group[2], group[3], group[4], group[5], group[6], group[7]]);
        mask |= (w.wrapping_mul(0x0102_0408_1020_4080) >> 56) << (8 * k);
    }
    mask
}

impl Cell {
    /// Where in `prepared` entry `slot`'s solver state is, made from `tri` on
    /// first use.
    fn prepared_index(&mut self, slot: usize, tri: impl FnOnce() -> MovingTriangle) -> usize {
        let e = &mut self.entries[slot];
        if e.prepared_at == u32::MAX {
            e.prepared_at = self.prepared.len() as u32;
            self.prepared.push(PreparedTriangle::new(&tri()));
        }
        e.prepared_at as usize
    }

    /// Bytes its vectors hold (their capacities).
    fn bytes(&self) -> usize {
        use std::mem::size_of;
        self.entries.capacity() * size_of::<Entry>()
            + self.slabs.capacity() * size_of::<CellSlab>()
            + (self.x0.capacity() + self.y0.capacity() + self.x1.capacity() + self.y1.capacity() + self.near.capacity() + self.entry.capacity()) * 4
            + self.diag.capacity() * size_of::<Rect2>()
            + self.prepared.capacity() * size_of::<PreparedTriangle>()
            + self.quick.capacity() * size_of::<QuickReject>()
    }

    /// Empty again, every vector's allocation kept.
    fn clear(&mut self) {
        self.key = (i64::MAX, i64::MAX);
        self.stamp = 0;
        self.entries.clear();
        self.slabs.clear();
        for v in [&mut self.x0, &mut self.y0, &mut self.x1, &mut self.y1, &mut self.near] {
            v.clear();
        }
        self.entry.clear();
        self.diag.clear();
        self.prepared.clear();
        self.quick.clear();
        self.everything = false;
    }

    fn empty() -> Cell {
        Cell {
            key: (i64::MAX, i64::MAX),
            stamp: 0,
            entries: Vec::new(),
            slabs: Vec::new(),
            x0: Vec::new(),
            diag: Vec::new(),
            y0: Vec::new(),
            x1: Vec::new(),
            y1: Vec::new(),
            near: Vec::new(),
            entry: Vec::new(),
            prepared: Vec::new(),
            quick: Vec::new(),
            everything: false,
        }
    }
}

/// A piecewise-constant bound over the shutter: at times in `[starts[i],
/// starts[i + 1])` (the last piece ends at 1) a surface covering the sample lies
/// nearer than `depth[i]`, so anything whose hit distance is beyond it is hidden
/// then. Lowered by every covering piece found; front-to-back occlusion in time.
#[derive(Debug, Default)]
struct Occluders {
    starts: Vec<f64>,
    depth: Vec<f64>,
    /// The largest `depth` (beyond it everything is hidden at every time).
    max: f64,
    /// The infinitely deep pieces (times nothing covers yet) as `(start, end)`,
    /// in time order, `end` the next piece's start (1 for the last piece): while
    /// there are any, `max` is infinite without looking, and a candidate whose
    /// time range meets one is visible there without a scan of the pieces.
    gaps: Vec<(f64, f64)>,
    new_starts: Vec<f64>,
    new_depth: Vec<f64>,
}

impl Occluders {
    fn reset(&mut self) {
        self.starts.clear();
        self.depth.clear();
        self.starts.push(0.0);
        self.depth.push(f64::INFINITY);
        self.max = f64::INFINITY;
        self.gaps.clear();
        self.gaps.push((0.0, 1.0));
    }

    /// Whether every piece that meets the open interval `(t0, t1)` is nearer than
    /// `near` (`max_over(t0, t1) < near`, stopping at the first that is not: a
    /// visible candidate finds a gap in the bound at its own time).
    fn below(&self, t0: f64, t1: f64, near: f64) -> bool {
        // A gap meeting the interval is not nearer than anything: the scan below
        // would stop there too (or earlier), so this answers the same.
        if t0 < t1 && !self.gaps.is_empty() {
            let k = self.gaps.partition_point(|g| g.1 <= t0);
            if self.gaps.get(k).is_some_and(|g| g.0 < t1) {
                return false;
            }
        }
        let n = self.starts.len();
        let mut i = self.starts.partition_point(|&s| s <= t0).saturating_sub(1);
        loop {
            if !(self.depth[i] < near) {
                return false;
            }
            i += 1;
            if i >= n || self.starts[i] >= t1 {
                return true;
            }
        }
    }

    /// The largest bound over the pieces that meet the open interval `(t0, t1)`.
    #[cfg(test)]
    fn max_over(&self, t0: f64, t1: f64) -> f64 {
        let mut m = f64::NEG_INFINITY;
        let n = self.starts.len();
        // The piece containing t0, then on while pieces start before t1.
        let mut i = self.starts.partition_point(|&s| s <= t0).saturating_sub(1);
        loop {
            m = m.max(self.depth[i]);
            i += 1;
            if i >= n || self.starts[i] >= t1 {
                return m;
            }
        }
    }

    /// `depth = min(depth, f)` on `[t0, t1]`, equal neighbours merged (so the
    /// pieces are the maximal runs of equal depth: one representation per
    /// function). Only the pieces that meet `[t0, t1)` are rebuilt and spliced
    /// back, so a sample with many visible pieces pays for the ones it touches.
    fn lower(&mut self, t0: f64, t1: f64, f: f64) {
        let (t0, t1) = (t0.max(0.0), t1.min(1.0));
        if !(t1 > t0) || !(f < self.max) {
            return;
        }
        let n = self.starts.len();
        // One piece lowered over the whole shutter (a static surface, the first to
        // cover a sample): what the splice below makes of it, without the splice.
        if n == 1 && t0 == 0.0 && t1 == 1.0 {
            // (`f < max = depth[0]`, so `f` is finite or -inf and replaces it.)
            self.depth[0] = f;
            self.gaps.clear();
            self.max = f;
            return;
        }
        // Pieces i0..i1 meet [t0, t1): i0 contains t0, i1 is the first to start at or after t1.
        let i0 = self.starts.partition_point(|&s| s <= t0).saturating_sub(1);
        let i1 = i0 + self.starts[i0..].partition_point(|&s| s < t1);
        if self.depth[i0..i1].iter().all(|&v| v <= f) {
            return;
        }
        // The new pieces of [start of i0, start of i1), merged with the piece
        // before i0 (pieces are never empty, so starts stay strictly increasing).
        self.new_starts.clear();
        self.new_depth.clear();
        let before = if i0 > 0 { Some(self.depth[i0 - 1]) } else { None };
        let mut lowered_max = false;
        {
            let (ns, nd) = (&mut self.new_starts, &mut self.new_depth);
            let mut push = |s: f64, v: f64| {
                if nd.last().copied().or(before) != Some(v) {
                    ns.push(s);
                    nd.push(v);
                }
            };
            for i in i0..i1 {
                let (s, v) = (self.starts[i], self.depth[i]);
                let e = if i + 1 < n { self.starts[i + 1] } else { 1.0 };
                if v <= f {
                    push(s, v);
                    continue;
                }
                lowered_max |= v == self.max;
                if s < t0 {
                    push(s, v);
                }
                push(s.max(t0), f);
                if e > t1 {
                    push(t1, v);
                }
            }
        }
        // The piece at i1 merges into the last new one when their depths are equal.
        let last = self.new_depth.last().copied().or(before);
        let tail = if i1 < n && last == Some(self.depth[i1]) { i1 + 1 } else { i1 };
        // Every gap meeting [t0, t1) is lowered there (`f` is finite or -inf) and
        // keeps what lies outside, as the pieces above do: `[start, t0)`, `[t1, end)`.
        let g0 = self.gaps.partition_point(|g| g.1 <= t0);
        let g1 = g0 + self.gaps[g0..].partition_point(|g| g.0 < t1);
        if g1 > g0 {
            let (first, last) = (self.gaps[g0], self.gaps[g1 - 1]);
            let kept = [(first.0 < t0).then_some((first.0, t0)), (last.1 > t1).then_some((t1, last.1))];
            self.gaps.splice(g0..g1, kept.into_iter().flatten());
        }
        replace_range(&mut self.starts, i0, tail, &self.new_starts);
        replace_range(&mut self.depth, i0, tail, &self.new_depth);
        if lowered_max && (self.max != f64::INFINITY || self.gaps.is_empty()) {
            self.max = self.depth.iter().fold(f64::NEG_INFINITY, |m, &v| m.max(v));
        }
    }
}

/// The depth sweep's sort key of the end of a piece's coverage: its time in
/// `f64::total_cmp` order, then ends before starts, then the piece's index (the
/// low 32 bits, which the sweep reads back).
#[inline]
fn event_key(t: f64, start: bool, piece: u32) -> u128 {
    ((total_order_key(t) as u128) << 33) | ((start as u128) << 32) | piece as u128
}

/// `(time, is_start, piece)` of the event whose key is `key` ([`event_key`]).
#[inline]
fn event_at(pieces: &[Piece], key: u128) -> (f64, bool, u32) {
    let (start, piece) = ((key >> 32) & 1 == 1, key as u32);
    let p = &pieces[piece as usize];
    (if start { p.t0 } else { p.t1 }, start, piece)
}

/// An integer in the order of `f32::total_cmp` (as [`total_order_key`]).
#[inline]
fn total_order_key_f32(x: f32) -> u32 {
    let b = x.to_bits();
    if b >> 31 == 1 {
        !b
    } else {
        b | 1 << 31
    }
}

/// An integer in the order of `f64::total_cmp`: negative values (sign bit set)
/// have every bit flipped, the others only their sign bit.
#[inline]
fn total_order_key(x: f64) -> u64 {
    let b = x.to_bits();
    if b >> 63 == 1 {
        !b
    } else {
        b | 1 << 63
    }
}

/// `v[start..end] = new` (what `Vec::splice` does, without its iterator; the
/// occlusion bound is lowered many times per sample).
fn replace_range(v: &mut Vec<f64>, start: usize, end: usize, new: &[f64]) {
    let (old, n, len) = (end - start, new.len(), v.len());
    if n < old {
        v.copy_within(end..len, start + n);
        v.truncate(len - (old - n));
    } else if n > old {
        v.resize(len + (n - old), 0.0);
        v.copy_within(end..len, end + (n - old));
    }
    v[start..start + n].copy_from_slice(new);
}

/// Adds `[t0, t1]` to a sorted list of disjoint intervals, merging what touches.
#[cfg(test)]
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
    use super::{add_interval, scan64, Occluders};
    use proptest::prelude::*;

    /// The bound as a step function, rebuilt in full on every update: the
    /// reference the spliced [`Occluders::lower`] must equal piece for piece.
    fn lower_reference(pieces: &mut Vec<(f64, f64)>, t0: f64, t1: f64, f: f64) {
        let (t0, t1) = (t0.max(0.0), t1.min(1.0));
        if !(t1 > t0) {
            return;
        }
        let mut out: Vec<(f64, f64)> = Vec::new();
        let mut push = |s: f64, v: f64| {
            if out.last().map(|p| p.1) != Some(v) {
                out.push((s, v));
            }
        };
        for i in 0..pieces.len() {
            let (s, v) = pieces[i];
            let e = pieces.get(i + 1).map_or(1.0, |p| p.0);
            if e <= t0 || s >= t1 || v <= f {
                push(s, v);
                continue;
            }
            if s < t0 {
                push(s, v);
            }
            push(s.max(t0), f);
            if e > t1 {
                push(t1, v);
            }
        }
        *pieces = out;
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(if std::env::var_os("STAA_FULL_PROPTEST").is_some() { 20_000 } else { 1_000 }))]
        /// Random updates on a grid of times (so ends coincide, as they do for a
        /// mesh's shared vertices) and depths (so equal neighbours merge).
        #[test]
        fn lower_splices_like_a_full_rebuild(ops in proptest::collection::vec((0u32..=16, 0u32..=16, 0u32..8), 1..40)) {
            let mut occ = Occluders::default();
            occ.reset();
            let mut reference = vec![(0.0, f64::INFINITY)];
            for (a, b, f) in ops {
                let (t0, t1, f) = (a as f64 / 16.0 - 0.0625, b as f64 / 16.0, f as f64);
                occ.lower(t0, t1, f);
                lower_reference(&mut reference, t0, t1, f);
                let got: Vec<(f64, f64)> = occ.starts.iter().copied().zip(occ.depth.iter().copied()).collect();
                prop_assert_eq!(&got, &reference);
                let max = reference.iter().fold(f64::NEG_INFINITY, |m, p| m.max(p.1));
                prop_assert_eq!(occ.max, max);
                let gaps: Vec<(f64, f64)> = reference
                    .iter()
                    .enumerate()
                    .filter(|p| p.1 .1 == f64::INFINITY)
                    .map(|(i, p)| (p.0, reference.get(i + 1).map_or(1.0, |q| q.0)))
                    .collect();
                prop_assert_eq!(&occ.gaps, &gaps);
                for (c, d) in [(0.0, 1.0), (0.25, 0.5), (0.3, 0.31), (0.9, 1.0)] {
                    let want = reference.iter().enumerate().filter(|&(i, p)| p.0 < d && reference.get(i + 1).map_or(1.0, |q| q.0) > c).fold(f64::NEG_INFINITY, |m, (_, p)| m.max(p.1));
                    prop_assert_eq!(occ.max_over(c, d), want);
                    for near in [0.5, 3.0, 3.5, 7.0, f64::INFINITY] {
                        prop_assert_eq!(occ.below(c, d, near), want < near);
                    }
                }
            }
        }
    }

    #[test]
    fn scan64_sets_bit_j_for_box_j_containing_the_point() {
        let mut r = 0x9e37_79b9_7f4a_7c15u64;
        let mut next = || {
            r = crate::math::sampling::mix64(r);
            (r >> 40) as f32 / (1u64 << 24) as f32
        };
        for n in [0usize, 1, 7, 8, 9, 63, 64] {
            for _ in 0..200 {
                let boxes: Vec<[f32; 4]> = (0..n).map(|_| [next() * 0.6, next() * 0.6, 0.4 + next() * 0.6, 0.4 + next() * 0.6]).collect();
                let (qx, qy) = (next(), next());
                let col = |k: usize| boxes.iter().map(|b| b[k]).collect::<Vec<f32>>();
                let mask = scan64(&col(0), &col(1), &col(2), &col(3), qx, qx, qy, qy);
                let naive = boxes.iter().enumerate().filter(|(_, b)| b[0] <= qx && qx <= b[2] && b[1] <= qy && qy <= b[3]).fold(0u64, |m, (j, _)| m | 1 << j);
                assert_eq!(mask, naive, "{n} boxes");
            }
        }
    }

    /// The distance alone is the distance of `at`, bit for bit (the depth AOV
    /// reads it; shading reads `at`).
    #[test]
    fn distance_at_is_the_distance_of_at() {
        use super::SpanGeometry;
        use crate::math::poly::Poly;
        let mut r = 0x2545_f491_4f6c_dd1du64;
        let mut next = || {
            r = crate::math::sampling::mix64(r);
            (r >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        for _ in 0..2000 {
            let edges = [0, 1, 2].map(|_| Poly::new([next(), next(), next()]));
            let d = Poly::new([next(), next(), next(), next()]);
            let segments = 1 + (next().abs() * 8.0) as u32;
            let g = SpanGeometry::Moving { edges, d, segments };
            let segment = (next().abs() * segments as f64) as u32;
            for t in [0.0, 1.0, 0.5 * (next() + 1.0), next() * 3.0] {
                assert_eq!(g.distance_at(segment, t).to_bits(), g.at(segment, t).1.to_bits());
            }
            let s = SpanGeometry::Static { bary: [0.2, 0.3, 0.5], distance: next() };
            assert_eq!(s.distance_at(0, 0.3).to_bits(), s.at(0, 0.3).1.to_bits());
        }
    }

    #[test]
    fn the_total_order_key_orders_as_total_cmp() {
        let xs = [f64::NEG_INFINITY, -1e300, -1.0, -f64::MIN_POSITIVE, -0.0, 0.0, 5e-324, 1e-300, 0.5, 1.0, 1.0 + f64::EPSILON, f64::MAX, f64::INFINITY, f64::NAN, -f64::NAN];
        for a in xs {
            for b in xs {
                assert_eq!(super::total_order_key(a).cmp(&super::total_order_key(b)), a.total_cmp(&b), "{a} {b}");
            }
        }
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
