//! The paper's method (§5, eq. 17–18): analytic visibility in time, stochastic
//! shading in time inside what is visible, both supersampled adaptively.
//!
//! **Visibility.** Each pixel takes `visibility_samples` stratified spatial
//! positions (an Owen-scrambled Sobol stream keyed by the pixel); each position gets
//! an exact visible list ([`super::visibility`]). With adaptivity on, the
//! *visibility contrast* `(max τ − min τ)/(max τ + min τ)` over the initial
//! positions of the pixel and its 8 neighbours (an absent surface counts as
//! `τ = 0`) decides, once, whether the pixel takes `visibility_adaptive` more
//! positions (the continuation of the same stratified stream). It is taken per
//! object *and smooth patch* ([`super::patches`]): the paper's per-object test,
//! which it implies, misses a box turning a new face to the camera (the object
//! covers the pixel all the time, the visible face changes), and borrowing such a
//! list for extra shading positions would shade the wrong face at the wrong time.
//!
//! **Shading.** For each visible object `l` of a position,
//! `N_l = max(1, round(shading_samples · τ_l))` times are stratified over the
//! object's visible spans in the temporal filter's measure and jittered in their
//! strata — jointly with the pixel's positions: for each (object, stratum) the
//! positions and their jitters are one (0, m, 3)-net in `(x, y, t)` ([`TimeJitter`]);
//! at each time the span's triangle gives the hit point, normals and
//! texture coordinates through the exact solver's barycentrics — no new visibility
//! ray — and shadows are rays at that time. The position's value is
//! `Σ_l (τ_l / N_l) Σ_k L_l(t_k) + (1 − Σ τ_l) · background` (eq. 18).
//!
//! **Adaptive shading** (§5.3), decided once per pixel and object from the
//! initial shading of the pixel and its neighbours, per channel against
//! `shading_contrast` (Mitchell's contrast):
//!
//! * *in space* — the contrast of the positions' contributions `(τ_l / N_l) Σ_k L_l`
//!   (the paper's measure) triggers up to `shading_adaptive` extra spatial
//!   positions. Each borrows the visible list of the nearest visibility position
//!   of its pixel: its own ray meets the borrowed triangle's plane at the shading
//!   time, and the point is pulled to the closest point of the triangle when it
//!   falls outside. Where the visible polygons are much smaller than the pixel
//!   (mean projected area under a quarter pixel) the extra positions are clamped
//!   to the visibility count (the paper's caveat). Coverage stays from the
//!   visibility positions.
//! * *in time* — otherwise, the contrast of the individual coverage-weighted
//!   samples `τ_l L_l(t_k)` (which sees a texture edge or a shadow crossing a
//!   position during the shutter, averaged away in the contributions) raises the
//!   object's temporal samples at the pixel's own positions to
//!   `shading_samples_adaptive` per unit of visible time: each temporal stratum is
//!   split `r` ways and the sub-strata the initial sample left empty get one each,
//!   so the result is one stratified set. No visibility is borrowed. Off
//!   (`shading_samples_adaptive = 0`) by default, like `shading_adaptive`.
//!
//! A contrast threshold of 0 refines every pixel, 1 none.
//!
//! **Tiles.** A tile's decisions need its neighbours: with both kinds of
//! adaptivity on, initial visibility runs on the region grown by 2 pixels,
//! visibility decisions and shading on the region grown by 1, shading decisions
//! on the region itself (each ring only when its adaptivity is on). Everything is a pure
//! function of the pixel, so the image does not depend on the tiling.
//!
//! **Shortcuts** (exact, DESIGN.md §9): time-constant shading (a static object under
//! static lights, when no moving object casts shadows) takes one shading sample
//! per object; static meshes take the static visibility path. `shortcuts = false`
//! turns all of them off (the same image, slower).
//!
//! **Shading in closed form** (`render.closed_form`, on by default; DESIGN.md §5):
//! an object moving in its own fixed plane under fixed lighting, with a constant
//! or checker albedo, and a static object whose shadows move, are integrated in
//! time exactly (the `closed_form` module) instead of sampled: not the same image as the
//! sampler's, but its limit.

mod closed_form;
mod smooth;
mod target;

use super::adaptive::{completion_measures, shading_refine, temporal_split, visibility_refine, Contribution, ShadingRefine};
use super::camera::Projection;
use super::closest::pull_to_triangle;
use super::film::{Matte, Rect, RegionSamples, Sample};
use super::shade::{self, saturate, surface_point};
use super::shadow_plan::ShadowPlan;
use super::visibility::{Span, VisStats, Visibility, VisibleList};
use super::counters::{AnalyticCounters, Merge};
use super::RegionSampler;
use crate::accel::Accel;
use crate::math::filter::{Spatial, Temporal};
use crate::math::sampling::PixelStream;
use crate::scene::{Aovs, Rgb, Scene};
use crate::Result;
use glam::{DVec3, Vec2, Vec3};
use std::ops::Range;
use std::time::Instant;

/// Sample-stream domains (separate random streams per purpose).
const DOMAIN_VIS: u64 = 0x4156_4953; // "AVIS"
const DOMAIN_SHADE_POS: u64 = 0x4153_5053; // "ASPS"
const DOMAIN_SHADE_TIME: u64 = 0x4153_5449; // "ASTI"

/// Visible time (fraction of the shutter measure) below which a patch counts as
/// absent in the visibility contrast.
const SLIVER: f64 = 1e-9;

thread_local! {
    /// Visible lists of finished regions, kept for the next positions of this
    /// thread: a list's three vectors are then allocated once per thread rather
    /// than once per position (a tenth of a static scene's render time).
    static LISTS: std::cell::RefCell<Vec<VisibleList>> = const { std::cell::RefCell::new(Vec::new()) };
}

/// The most lists a thread keeps (a 32 × 32 tile of 16 positions per pixel).
const POOLED_LISTS: usize = 1 << 14;

/// Lists that held more spans than this are freed, not kept: what they would
/// save is nothing next to solving that many spans, and a pool of them would hold
/// memory long after the dense part of the frame.
const POOLED_SPANS: usize = 256;

/// An empty visible list, reusing a recycled one's storage where there is one.
fn fresh_list() -> VisibleList {
    LISTS.with(|p| p.borrow_mut().pop()).unwrap_or_default()
}

/// Gives lists back for [`fresh_list`].
fn recycle_lists(lists: impl Iterator<Item = VisibleList>) {
    LISTS.with(|p| {
        let mut p = p.borrow_mut();
        for l in lists {
            if p.len() >= POOLED_LISTS {
                break;
            }
            if l.spans.capacity() <= POOLED_SPANS {
                p.push(l);
            }
        }
    });
}

pub struct Analytic<'a> {
    scene: &'a Scene,
    accel: &'a dyn Accel,
    proj: Projection,
    temporal: Temporal,
    /// Where positions go in their pixel ([`Spatial::place`]).
    filter: Spatial,
    aovs: Aovs,
    shortcuts: bool,
    /// Count the ideal candidates per sample ([`super::RenderOptions::count_ideal`]).
    pub count_ideal: bool,
    /// Per object: whether its shading is constant over the shutter.
    constant_shading: Vec<bool>,
    /// Per object: whether and how its shading is integrated in time in closed
    /// form ([`closed_form`]).
    closed_form: Vec<closed_form::ClosedForm>,
    /// Per object: only its front faces can be visible (closed, seen from outside).
    front_only: Vec<bool>,
    /// Per object, per triangle: its smooth patch (only with adaptive visibility).
    patches: Vec<Vec<u32>>,
    /// Which shadow rays nothing can block (all cast without the shortcuts).
    shadow_plan: ShadowPlan,
    full: Rect,
}

/// The shaded result of one position.
#[derive(Debug, Clone, Copy)]
pub struct Shaded {
    pub rgb: Rgb,
    pub alpha: f32,
    pub depth: f32,
    pub id: i32,
    pub motion: Vec2,
    /// Shading evaluations spent.
    pub evaluations: u32,
    /// Seconds spent on AOVs beyond `Z` (motion vectors); 0 when none is asked.
    pub aov_seconds: f64,
}

/// Where a list is shaded: at its own ray, or at a new position borrowing it.
#[derive(Debug, Clone, Copy)]
enum ShadeAt {
    Own,
    Borrowed { dir: DVec3 },
}

/// One visibility position of a pixel.
struct VisPos {
    x: f64,
    y: f64,
    list: VisibleList,
    /// `τ` per (object, smooth patch), keyed `object << 32 | patch`, in key order
    /// (only with adaptive visibility).
    patch_tau: Vec<(u64, f32)>,
}

#[derive(Default)]
struct PixelWork {
    vis: Vec<VisPos>,
    /// Shaded value and per-object sample ranges of each visibility position.
    shaded: Vec<(Shaded, Vec<Contribution>)>,
    extra_vis: u32,
}

impl<'a> Analytic<'a> {
    pub fn new(scene: &'a Scene, accel: &'a dyn Accel, aovs: Aovs) -> Result<Self> {
        Ok(Self::with_shortcuts(scene, accel, aovs, true))
    }

    /// As [`Analytic::new`]; `shortcuts = false` turns off every exact shortcut
    /// (static coverage, nearest-static pruning, time-constant shading).
    pub fn with_shortcuts(scene: &'a Scene, accel: &'a dyn Accel, aovs: Aovs, shortcuts: bool) -> Self {
        let s = &scene.settings;
        // Shading of a static object is constant over the shutter when the lights
        // are static and nothing that moves can change its shadows.
        let lights_static = scene.lights.iter().all(|l| l.is_static());
        let moving_casters = scene.objects.iter().any(|o| o.casts_shadows && !o.mesh.is_static());
        let shadows_static = !moving_casters || scene.lights.iter().all(|l| !l.casts_shadows);
        let lights_static = lights_static && shadows_static;
        let shadow_plan = ShadowPlan::new(scene, shortcuts);
        let constant_shading: Vec<bool> = scene.objects.iter().map(|o| shortcuts && lights_static && o.mesh.is_static()).collect();
        // Constant shading takes one sample: nothing to integrate.
        // Which objects take a closed form does not depend on the shortcuts (a
        // plan without them casts every ray, which returns what the skip assumes).
        let full_plan = if shortcuts { None } else { Some(ShadowPlan::new(scene, true)) };
        let closed_form = closed_form::closed_form_objects(scene, s.closed_form, full_plan.as_ref().unwrap_or(&shadow_plan))
            .into_iter()
            .zip(&constant_shading)
            .map(|(c, &constant)| if constant { closed_form::ClosedForm::Sampled } else { c })
            .collect();
        Analytic {
            scene,
            accel,
            proj: Projection::new(&scene.camera, s.width, s.height),
            temporal: Temporal::new(&s.temporal_filter),
            filter: Spatial::new(s.pixel_filter),
            aovs,
            shortcuts,
            count_ideal: false,
            constant_shading,
            closed_form,
            front_only: if shortcuts {
                // The same flags the slabs were culled with (computed once per frame).
                accel.slabs().front_only().map_or_else(|| super::visibility::front_faces_only(scene), <[bool]>::to_vec)
            } else {
                Vec::new()
            },
            patches: if s.visibility_adaptive > 0 {
                scene
                    .objects
                    .iter()
                    .map(|o| super::patches::smooth_patches(&o.mesh))
                    .collect()
            } else {
                Vec::new()
            },
            shadow_plan,
            full: Rect::new(0, 0, s.width, s.height),
        }
    }

    /// Shades one visible list (eq. 18) at its own ray or at a borrowing position;
    /// `jitter` places its temporal samples in their strata (jointly with the
    /// pixel's other positions, see [`TimeJitter`]). Each object's contribution
    /// `(τ_l/N_l) Σ L`, its sample count and the range (least and greatest, per
    /// channel) of its individual samples weighted by its coverage, `τ_l L_l(t_k)`,
    /// go to `contrib` (cleared first): the inputs of the spatial and the temporal
    /// shading contrast.
    fn shade_list(
        &self,
        list: &VisibleList,
        at: ShadeAt,
        jitter: TimeJitter,
        contrib: &mut Vec<Contribution>,
    ) -> Shaded {
        let wo = -match at {
            ShadeAt::Own => list.dir,
            ShadeAt::Borrowed { dir } => dir,
        }
        .as_vec3();
        let mut rgb = Rgb::ZERO;
        let mut evaluations = 0u32;
        contrib.clear();
        for &(object, tau) in &list.objects {
            if !(tau > 0.0) {
                continue;
            }
            let closed = if self.closed_form[object as usize].is_closed() { self.closed_form_contribution(list, object, at, wo) } else { None };
            let c = closed.unwrap_or_else(|| {
                let n = self.temporal_count(object, tau);
                let times = (0..n).map(|k| (k as f64 + jitter.at(object, k)) / n as f64 * tau);
                self.shade_object(list, object, tau, at, wo, times)
            });
            evaluations += c.n;
            rgb = saturate(rgb + c.value);
            contrib.push(c);
        }
        let alpha = list.coverage().clamp(0.0, 1.0);
        rgb = saturate(rgb + saturate(self.scene.background) * (1.0 - alpha) as f32);
        let (depth, id, motion, aov_seconds) = self.front_aovs(list);
        Shaded { rgb, alpha: alpha as f32, depth, id, motion, evaluations, aov_seconds }
    }

    /// The contribution `∫ L dμ` of a closed-form object ([`closed_form`]): no
    /// temporal noise, so its range is its value.
    fn closed_form_contribution(&self, list: &VisibleList, object: u32, at: ShadeAt, wo: Vec3) -> Option<Contribution> {
        let (value, n) = self.closed_form_integral(list, object, at, wo)?;
        Some(Contribution { object, value, n, lo: value, hi: value })
    }

    /// `N_l`: the temporal samples of an object visible for `τ_l` (one when its
    /// shading is constant over the shutter).
    fn temporal_count(&self, object: u32, tau: f64) -> u32 {
        if self.constant_shading[object as usize] {
            1
        } else {
            ((self.scene.settings.shading_samples as f64 * tau).round() as u32).max(1)
        }
    }

    /// Shades `object` of `list` at the times where its visible measure reaches
    /// each `p` of `measures`; the contribution is `τ/count · Σ L`.
    fn shade_object(
        &self,
        list: &VisibleList,
        object: u32,
        tau: f64,
        at: ShadeAt,
        wo: Vec3,
        measures: impl Iterator<Item = f64>,
    ) -> Contribution {
        let mut sum = Rgb::ZERO;
        let (mut lo, mut hi) = (Rgb::splat(f32::INFINITY), Rgb::splat(f32::NEG_INFINITY));
        let mut n = 0u32;
        for p in measures {
            let (span, t) = self.time_at_measure(list, object, p);
            let l = self.shade_at(list, &span, t, at, wo);
            lo = lo.min(l);
            hi = hi.max(l);
            sum = saturate(sum + l);
            n += 1;
        }
        let value = sum * (tau / n.max(1) as f64) as f32;
        Contribution {
            object,
            value,
            n,
            lo: lo * tau as f32,
            hi: hi * tau as f32,
        }
    }

    /// Temporal refinement of a position shaded by [`Analytic::shade_list`] with
    /// the same `jitter`: every temporal stratum of each of `objects` is split into
    /// `r` sub-strata; the initial sample already lies in one of them, the other
    /// `r − 1` take a new jittered sample each (from `extra`). Together that is a
    /// stratified set of `r · N_l` samples, each uniform in its cell (the initial
    /// jitter is uniform in `[0, 1)`, so uniform in whichever sub-stratum it fell
    /// in); the new ones go to `contrib` for [`Analytic::merge`]. Returns the
    /// shading evaluations spent.
    fn complete_in_time(
        &self,
        list: &VisibleList,
        jitter: TimeJitter,
        r: u32,
        objects: &[u32],
        extra: &PixelStream,
        contrib: &mut Vec<Contribution>,
    ) -> u32 {
        contrib.clear();
        let wo = -list.dir.as_vec3();
        let mut evaluations = 0;
        let index = jitter.index;
        for &(object, tau) in &list.objects {
            if !(tau > 0.0) || self.constant_shading[object as usize] || self.closed_form[object as usize].is_closed() || !objects.contains(&object) {
                continue;
            }
            let n = self.temporal_count(object, tau);
            let first = |k: u32| jitter.at(object, k);
            let measures = completion_measures(n, r, tau, Some(&first), |k, j| extra.uniform(index, object, k * r + j));
            let c = self.shade_object(list, object, tau, ShadeAt::Own, wo, measures.into_iter());
            evaluations += c.n;
            contrib.push(c);
        }
        evaluations
    }

    /// A position's value after more temporal samples: each object of `new`
    /// takes the sample-count-weighted mean of its two estimates (both unbiased;
    /// with the completed strata of [`Analytic::complete_in_time`] this is the
    /// plain mean of one stratified set), the others keep theirs; plus the
    /// background's share.
    fn merge(&self, initial: &[Contribution], new: &[Contribution], alpha: f32) -> Rgb {
        let mut rgb = Rgb::ZERO;
        for c in initial {
            rgb = saturate(
                rgb + match new.iter().find(|o| o.object == c.object) {
                    Some(o) => saturate(saturate(c.value * c.n as f32) + saturate(o.value * o.n as f32)) / (c.n + o.n) as f32,
                    None => c.value,
                },
            );
        }
        saturate(rgb + saturate(self.scene.background) * (1.0 - alpha))
    }

    /// The span of `object` and the time at which the cumulative measure of its
    /// spans reaches `p`.
    fn time_at_measure(&self, list: &VisibleList, object: u32, p: f64) -> (Span, f64) {
        let mut acc = 0.0;
        let mut last = None;
        for sp in list.spans.iter().filter(|sp| sp.object == object) {
            let m = self.temporal.measure(sp.t0, sp.t1);
            last = Some(*sp);
            if p < acc + m {
                return (*sp, self.time_in_span(sp, p - acc));
            }
            acc += m;
        }
        // Rounding put `p` at (or a hair past) the end: the last span's end.
        match last {
            Some(sp) => (sp, sp.t1),
            None => (list.spans[0], list.spans[0].t0),
        }
    }

    fn time_in_span(&self, sp: &Span, r: f64) -> f64 {
        let t = if self.temporal.is_box() { sp.t0 + r } else { self.temporal.inverse(self.temporal.cdf(sp.t0) + r) };
        t.clamp(sp.t0, sp.t1)
    }

    fn shade_at(&self, list: &VisibleList, span: &Span, t: f64, at: ShadeAt, wo: Vec3) -> Rgb {
        let sp = self.surface_at(list, span, t, at, wo);
        shade::shade(self.scene, self.accel, shade::Shadows::Exact, Some(&self.shadow_plan), &sp, wo, t as f32)
    }

    /// The surface point `span` gives at time `t`, at the list's own ray (the
    /// solver's barycentrics and distance) or at a borrowing ray (its point on
    /// the triangle's plane, pulled to the triangle).
    fn surface_at(&self, list: &VisibleList, span: &Span, t: f64, at: ShadeAt, wo: Vec3) -> shade::SurfacePoint {
        let (b, position) = match at {
            ShadeAt::Own => {
                let (bary, distance) = list.polys[span.poly as usize].at(span.segment, t);
                (bary.map(|x| x as f32), (list.dir * distance).as_vec3())
            }
            ShadeAt::Borrowed { dir } => {
                let mesh = &self.scene.objects[span.object as usize].mesh;
                let tri = crate::geometry::triangle_at_f64(mesh, span.triangle, t);
                let (p, bary) = pull_to_triangle(dir, tri);
                (bary.map(|x| x as f32), p.as_vec3())
            }
        };
        surface_point(self.scene, span.object, span.triangle, t as f32, b, Some(position), wo)
    }

    /// Depth and id of the nearest surface the position sees during the shutter,
    /// evaluated at the ends of its visible spans, and — only when the motion AOV
    /// is asked for — that surface point's motion vector and the seconds it took.
    fn front_aovs(&self, list: &VisibleList) -> (f32, i32, Vec2, f64) {
        let len = list.dir.length();
        let mut best = (f64::INFINITY, -1i32, None::<(Span, f64)>);
        for sp in &list.spans {
            for t in [sp.t0, sp.t1] {
                let dist = list.polys[sp.poly as usize].distance_at(sp.segment, t);
                if dist * len < best.0 {
                    best = (dist * len, sp.object as i32, Some((*sp, t)));
                }
            }
        }
        let (motion, seconds) = match (self.aovs.motion, best.2) {
            (true, Some((sp, t))) => {
                let start = Instant::now();
                let (bary, _) = list.polys[sp.poly as usize].at(sp.segment, t);
                let m = shade::motion_vector(self.scene, &self.proj, sp.object, sp.triangle, bary.map(|x| x as f32));
                (m, start.elapsed().as_secs_f64())
            }
            _ => (Vec2::ZERO, 0.0),
        };
        (best.0 as f32, best.1, motion, seconds)
    }

    /// Whether the triangles a pixel's positions see are much smaller than the
    /// pixel: their mean projected area (at the middle of each visible span) is
    /// under a quarter of a pixel. Motion alone (a sample crossing many large
    /// triangles in time) does not count.
    fn small_polygons(&self, w: &PixelWork) -> bool {
        let mut tris: Vec<(u32, u32, u32, u64)> = Vec::new();
        for v in &w.vis {
            for sp in &v.list.spans {
                tris.push((sp.object, sp.triangle, sp.segment, (0.5 * (sp.t0 + sp.t1)).to_bits()));
            }
        }
        tris.sort_unstable();
        tris.dedup_by_key(|t| (t.0, t.1));
        if tris.is_empty() {
            return false;
        }
        let mut area = 0.0;
        for &(object, tri, _, t) in &tris {
            let mesh = &self.scene.objects[object as usize].mesh;
            let p = crate::geometry::triangle_at_f64(mesh, tri, f64::from_bits(t));
            match (self.proj.project(p[0]), self.proj.project(p[1]), self.proj.project(p[2])) {
                (Some(a), Some(b), Some(c)) => area += 0.5 * ((b.0 - a.0) * (c.1 - a.1) - (c.0 - a.0) * (b.1 - a.1)).abs(),
                // Partly behind the eye: certainly not small.
                _ => area += f64::INFINITY,
            }
        }
        area / (tris.len() as f64) < 0.25
    }

    /// The visible time of each (object, smooth patch) of a list, under the
    /// temporal filter; empty without adaptive visibility. A patch visible for
    /// less than [`SLIVER`] of the shutter counts as absent: rounding leaves
    /// spans of ~1e-16 where faces meet, and the contrast must not see them.
    fn patch_tau(&self, list: &VisibleList) -> Vec<(u64, f32)> {
        if self.patches.is_empty() {
            return Vec::new();
        }
        let mut v: Vec<(u64, f64)> = list
            .spans
            .iter()
            .map(|sp| {
                let patch = self.patches[sp.object as usize]
                    .get(sp.triangle as usize)
                    .copied()
                    .unwrap_or(0);
                (
                    ((sp.object as u64) << 32) | patch as u64,
                    self.temporal.measure(sp.t0, sp.t1),
                )
            })
            .collect();
        v.sort_unstable_by_key(|e| e.0);
        v.dedup_by(|later, kept| {
            if later.0 == kept.0 {
                kept.1 += later.1;
                true
            } else {
                false
            }
        });
        v.into_iter()
            .filter(|e| e.1 >= SLIVER)
            .map(|e| (e.0, e.1 as f32))
            .collect()
    }

    /// Solves visibility positions `positions` of pixel `(px, py)`.
    fn visibility(&self, vis: &mut Visibility, stats: &mut VisStats, px: u32, py: u32, positions: Range<u32>, out: &mut Vec<VisPos>) {
        for j in positions {
            let (x, y) = visibility_position(self.scene.settings.seed, &self.filter, px, py, j);
            let mut list = fresh_list();
            vis.solve(self.proj.dir(x, y), &mut list, stats);
            let patch_tau = self.patch_tau(&list);
            out.push(VisPos {
                x,
                y,
                list,
                patch_tau,
            });
        }
    }
}

/// Where the temporal jitters of one shading position come from: point `index`
/// of the pixel stream whose dimensions 0 and 1 placed the position, one of the
/// pixel's `m` positions (`bits = ⌈log₂ m⌉`). The jitter of temporal stratum `k`
/// of `object` is the point's [`PixelStream::stratum_f64`] coordinate under the
/// salt `(object, k)`: for every (object, stratum) the pixel's positions and
/// their jitters together form one (0, bits, 3)-net in `(x, y, t)` when `m` is a
/// power of two (the positions' sub-strata of each temporal stratum are all
/// distinct, and jointly stratified with where the positions lie), and each
/// jitter alone is uniform in `[0, 1)`, so every estimate stays unbiased.
///
/// Target-error mode adds positions, so its count is not known ahead:
/// [`TimeJitter::growing`] takes the jitter from the stream's dimension 2
/// ([`PixelStream::sequence_f64`]), a (1, k, 3)-net for every power-of-two
/// prefix (with the point-set jitters, positions added later fell in the sub-strata
/// of the first ones, and a pixel of 128 positions near the spot's rim on
/// `spot_sweep` had 3× the error of the fixed 128 positions).
#[derive(Debug, Clone, Copy)]
struct TimeJitter<'s> {
    stream: &'s PixelStream,
    index: u32,
    /// The point's coordinate before the per-(object, stratum) scramble (the same
    /// for every stratum, so computed once).
    word: u32,
    /// `false`: the growing stream's jitter.
    fixed: bool,
}

impl TimeJitter<'_> {
    fn new(stream: &PixelStream, index: u32, positions: u32) -> TimeJitter<'_> {
        let bits = positions.max(1).next_power_of_two().trailing_zeros();
        TimeJitter { stream, index, word: stream.stratum_word(index, bits), fixed: true }
    }

    fn growing(stream: &PixelStream, index: u32) -> TimeJitter<'_> {
        TimeJitter { stream, index, word: stream.sequence_word(index), fixed: false }
    }

    /// The jitter in `[0, 1)` of temporal stratum `k` of `object`:
    /// [`PixelStream::stratum_f64`] or [`PixelStream::sequence_f64`] of the point
    /// under the salt `(object, k)`.
    fn at(&self, object: u32, k: u32) -> f64 {
        let salt = ((object as u64) << 32) | k as u64;
        if self.fixed {
            self.stream.stratum_scrambled(self.word, salt)
        } else {
            self.stream.sequence_scrambled(self.word, salt)
        }
    }
}

/// The 3 × 3 block of pixels around `(px, py)`, itself included, row by row;
/// those beyond the top or left edge of the frame are left out, the rest are for
/// the caller's region to look up.
fn block3(px: u32, py: u32) -> impl Iterator<Item = (u32, u32)> {
    (py.saturating_sub(1)..=py + 1).flat_map(move |qy| (px.saturating_sub(1)..=px + 1).map(move |qx| (qx, qy)))
}

/// Film position of visibility position `j` of pixel `(px, py)` under `seed`: the
/// `j`-th point of the pixel's Owen-scrambled Sobol stream (stratified for every
/// power-of-two prefix; adaptive positions continue the stream), placed in the
/// pixel by `filter` ([`Spatial::place`]: the pixel square unless the filter is
/// narrower).
pub fn visibility_position(seed: u64, filter: &Spatial, px: u32, py: u32, j: u32) -> (f64, f64) {
    let stream = PixelStream::new(seed, px, py, DOMAIN_VIS);
    let (u, v) = stream.sobol2_f64(j);
    (filter.place(px, u), filter.place(py, v))
}

impl RegionSampler for Analytic<'_> {
    type Counters = AnalyticCounters;

    fn sample_region(&self, region: Rect, core: Rect, out: &mut RegionSamples, counters: &mut AnalyticCounters) {
        // The shadow ray counts are this thread's: start the tile from zero.
        self.shadow_plan.take_counts();
        let s = &self.scene.settings;
        let target = s.target_error > 0.0;
        // Target-error mode needs pairs of positions to see the spread across them.
        let n_init = if target { s.visibility_samples.max(target::MIN_POSITIONS) } else { s.visibility_samples.max(1) };
        // Rings: shading decisions need shaded neighbours (r1 = region + 1 when
        // shading is adaptive); visibility decisions need initial neighbours
        // (r2 = r1 + 1 when visibility is adaptive).
        let shading_adaptive = !target && (s.shading_adaptive > 0 || s.shading_samples_adaptive > 0);
        // Target-error mode reads its neighbours' initial samples (the missed-edge floor).
        let r1 = region.expand((shading_adaptive || target) as u32, self.full);
        let r2 = r1.expand((s.visibility_adaptive > 0) as u32, self.full);
        let mut vis = Visibility::new(self.scene, self.accel, &self.temporal, self.shortcuts, &self.front_only);
        vis.count_ideal = self.count_ideal;
        let mut vstats = VisStats::default();
        let mut work: Vec<PixelWork> = (0..r2.area()).map(|_| PixelWork::default()).collect();
        let at = |px: u32, py: u32| r2.index(px, py);

        // Pass 1: initial visibility.
        for (px, py) in r2.pixels() {
            if let Some(i) = at(px, py) {
                let mut v = Vec::with_capacity(n_init as usize);
                self.visibility(&mut vis, &mut vstats, px, py, 0..n_init, &mut v);
                work[i].vis = v;
            }
        }
        // Pass 2: adaptive visibility, decided on the initial positions only.
        if s.visibility_adaptive > 0 {
            let mut refine = vec![false; r1.area()];
            for (k, (px, py)) in r1.pixels().enumerate() {
                let mut positions: Vec<&[(u64, f32)]> = Vec::new();
                for i in block3(px, py).filter_map(|(qx, qy)| at(qx, qy)) {
                    positions.extend(work[i].vis.iter().map(|v| v.patch_tau.as_slice()));
                }
                refine[k] = visibility_refine(&positions, s.visibility_contrast);
            }
            for (k, (px, py)) in r1.pixels().enumerate() {
                if refine[k] {
                    if let Some(i) = at(px, py) {
                        let mut extra = Vec::new();
                        self.visibility(&mut vis, &mut vstats, px, py, n_init..n_init + s.visibility_adaptive, &mut extra);
                        work[i].vis.extend(extra);
                        work[i].extra_vis = s.visibility_adaptive;
                    }
                }
            }
        }
        let t_shade = Instant::now();
        if target {
            // The visibility of refined positions is timed by its own phases.
            let vis_seconds = |v: &VisStats| v.seconds_candidates + v.seconds_coverage + v.seconds_depth;
            let vis_before = vis_seconds(&vstats);
            let mut stats = (0u64, 0u64, 0u64, 0.0f64, 0.0f64); // non-bg pixels, vis, shading, variance, aov s
            // Initial samples on r1; those of the ring only feed their neighbours' floors.
            let mut starts: Vec<Option<target::TargetStart>> = (0..r1.area()).map(|_| None).collect();
            for ((px, py), start) in r1.pixels().zip(starts.iter_mut()) {
                if let Some(i) = at(px, py) {
                    *start = Some(self.target_start(px, py, std::mem::take(&mut work[i].vis)));
                }
            }
            let summaries: Vec<Option<target::Summary>> =
                starts.iter().map(|st| st.as_ref().map(|st| self.target_summary(st))).collect();
            for (px, py) in region.pixels() {
                let Some(start) = r1.index(px, py).and_then(|k| starts[k].take()) else { continue };
                let block: Vec<(i32, i32, target::Summary)> = block3(px, py)
                    .filter_map(|(qx, qy)| r1.index(qx, qy).and_then(|k| summaries[k]).map(|q| (qx as i32 - px as i32, qy as i32 - py as i32, q)))
                    .collect();
                let neighbours = target::Neighbourhood::new(&block);
                let covered = start.covered();
                let tp = self.target_pixel(&mut vis, &mut vstats, px, py, start, &neighbours);
                let n_vis = tp.samples.len() as u32;
                stats.4 += tp.aov_seconds;
                if core.contains(px, py) {
                    stats.3 += tp.variance;
                    if covered {
                        stats.0 += 1;
                        stats.1 += n_vis as u64;
                        stats.2 += tp.evaluations as u64;
                    }
                }
                if let Some(cell) = out.get_mut(px, py) {
                    cell.samples = tp.samples;
                    cell.visibility_samples = n_vis;
                    cell.shading_samples = tp.evaluations;
                    cell.coverage_samples = n_vis;
                    cell.error = tp.error;
                }
            }
            recycle_lists(starts.into_iter().flatten().flat_map(|st| st.into_lists()));
            recycle_lists(work.into_iter().flat_map(|w| w.vis).map(|v| v.list));
            counters.merge(&AnalyticCounters {
                nonbg_pixels: stats.0,
                nonbg_visibility_samples: stats.1,
                nonbg_shading_samples: stats.2,
                target_variance_sum: stats.3,
                // (The visibility seconds are estimates: never below zero.)
                seconds_shading: (t_shade.elapsed().as_secs_f64() - (vis_seconds(&vstats) - vis_before)).max(0.0),
                seconds_aov: stats.4,
                ..self.visibility_counters(&vstats)
            });
            return;
        }
        // Shading of every visibility position (on r1). The per-object
        // contributions are kept only for the adaptive decisions that read them
        // (otherwise one scratch list: no allocation per position).
        let mut scratch = Vec::new();
        for (px, py) in r1.pixels() {
            let Some(i) = at(px, py) else { continue };
            let stream = PixelStream::new(s.seed, px, py, DOMAIN_VIS);
            let w = &mut work[i];
            let m = w.vis.len() as u32;
            w.shaded = w
                .vis
                .iter()
                .enumerate()
                .map(|(j, v)| {
                    let mut contrib = Vec::new();
                    let into = if shading_adaptive { &mut contrib } else { &mut scratch };
                    let sh = self.shade_list(&v.list, ShadeAt::Own, TimeJitter::new(&stream, j as u32, m), into);
                    (sh, contrib)
                })
                .collect();
        }
        // Adaptive shading decisions (on `region`) and the samples.
        let mut extra_positions_total = 0u64;
        let mut temporal_positions = 0u64;
        let mut aov_seconds = 0.0f64;
        let mut stats = (0u64, 0u64, 0u64); // non-bg pixels, their visibility and shading samples
        for (px, py) in region.pixels() {
            let Some(i) = at(px, py) else { continue };
            let mut extra_samples = Vec::new();
            // For Cryptomatte: the visibility position each extra sample borrowed.
            let mut extra_borrowed: Vec<usize> = Vec::new();
            let mut extra_evals = 0u32;
            // The pixel's own positions, refined in time below (into this copy: the
            // neighbours' decisions read the initial shading only).
            let mut own: Vec<Shaded> = work[i].shaded.iter().map(|sh| sh.0).collect();
            if shading_adaptive {
                let mut contribs: Vec<&Vec<Contribution>> = Vec::new();
                for q in block3(px, py).filter_map(|(qx, qy)| at(qx, qy)) {
                    contribs.extend(work[q].shaded.iter().map(|sh| &sh.1));
                }
                let w = &work[i];
                let covered = w.vis.iter().any(|v| !v.list.spans.is_empty());
                let decision =
                    match shading_refine(&contribs, s.shading_contrast, s.shading_adaptive > 0) {
                        _ if !covered => ShadingRefine::None,
                        ShadingRefine::Temporal(_) if s.shading_samples_adaptive == 0 => {
                            ShadingRefine::None
                        }
                        d => d,
                    };
                if let ShadingRefine::Temporal(objects) = &decision {
                    // Every temporal stratum of the pixel's own positions split `r`
                    // ways: `r · shading_samples` ≈ `shading_samples_adaptive`.
                    let m = w.vis.len() as u32;
                    let r = temporal_split(s.shading_samples, s.shading_samples_adaptive);
                    let initial = PixelStream::new(s.seed, px, py, DOMAIN_VIS);
                    let extra = PixelStream::new(s.seed, px, py, DOMAIN_SHADE_TIME);
                    let mut new = Vec::new();
                    for (j, v) in w.vis.iter().enumerate() {
                        let jitter = TimeJitter::new(&initial, j as u32, m);
                        extra_evals += self.complete_in_time(&v.list, jitter, r, objects, &extra, &mut new);
                        own[j].rgb = self.merge(&w.shaded[j].1, &new, own[j].alpha);
                    }
                    temporal_positions += m as u64;
                }
                if decision == ShadingRefine::Spatial {
                    let mut count = s.shading_adaptive;
                    // Polygons much smaller than the pixel: borrowing would be a poor
                    // guess, so take no more extra positions than visibility positions.
                    if self.small_polygons(w) {
                        count = count.min(w.vis.len() as u32);
                    }
                    let pos = PixelStream::new(s.seed, px, py, DOMAIN_SHADE_POS);
                    let mut contrib = Vec::new();
                    for e in 0..count {
                        let x = self.filter.place(px, pos.sobol_f64(e, 0));
                        let y = self.filter.place(py, pos.sobol_f64(e, 1));
                        let nearest = w
                            .vis
                            .iter()
                            .enumerate()
                            .min_by(|a, b| {
                                let da = (a.1.x - x).powi(2) + (a.1.y - y).powi(2);
                                let db = (b.1.x - x).powi(2) + (b.1.y - y).powi(2);
                                da.total_cmp(&db).then(a.0.cmp(&b.0))
                            })
                            .map(|(j, _)| j)
                            .unwrap_or(0);
                        let list = &w.vis[nearest].list;
                        let dir = self.proj.dir(x, y).as_dvec3();
                        let sh = self.shade_list(list, ShadeAt::Borrowed { dir }, TimeJitter::new(&pos, e, count), &mut contrib);
                        extra_evals += sh.evaluations;
                        aov_seconds += sh.aov_seconds;
                        extra_samples.push(Sample { x: x as f32, y: y as f32, rgb: sh.rgb, alpha: sh.alpha, depth: sh.depth, id: sh.id, motion: sh.motion });
                        extra_borrowed.push(nearest);
                    }
                    extra_positions_total += count as u64;
                }
            }
            let w = &work[i];
            let mut samples: Vec<Sample> = w
                .vis
                .iter()
                .zip(&own)
                .map(|(v, sh)| Sample {
                    x: v.x as f32,
                    y: v.y as f32,
                    rgb: sh.rgb,
                    alpha: sh.alpha,
                    depth: sh.depth,
                    id: sh.id,
                    motion: sh.motion,
                })
                .collect();
            let n_vis = samples.len() as u32;
            aov_seconds += own.iter().map(|sh| sh.aov_seconds).sum::<f64>();
            let evals: u32 = own.iter().map(|sh| sh.evaluations).sum::<u32>() + extra_evals;
            samples.extend(extra_samples);
            // Cryptomatte: each sample's exact per-object visible time (τ_l of its
            // visible list; an extra shading position's borrowed list).
            let mattes = self.aovs.any_cryptomatte().then(|| {
                let lists = (0..w.vis.len()).chain(extra_borrowed.iter().copied());
                lists
                    .enumerate()
                    .flat_map(|(k, j)| {
                        w.vis[j].list.objects.iter().map(move |&(object, tau)| Matte {
                            sample: k as u32,
                            object,
                            coverage: tau as f32,
                        })
                    })
                    .collect::<Vec<_>>()
            });
            if core.contains(px, py) && w.vis.iter().any(|v| !v.list.spans.is_empty()) {
                stats.0 += 1;
                stats.1 += n_vis as u64;
                stats.2 += evals as u64;
            }
            if let Some(cell) = out.get_mut(px, py) {
                cell.samples = samples;
                cell.visibility_samples = n_vis;
                cell.shading_samples = evals;
                cell.coverage_samples = n_vis;
                cell.mattes = mattes;
            }
        }
        recycle_lists(work.into_iter().flat_map(|w| w.vis).map(|v| v.list));
        counters.merge(&AnalyticCounters {
            shading_positions_adaptive: extra_positions_total,
            shading_positions_temporal: temporal_positions,
            nonbg_pixels: stats.0,
            nonbg_visibility_samples: stats.1,
            nonbg_shading_samples: stats.2,
            seconds_shading: t_shade.elapsed().as_secs_f64(),
            seconds_aov: aov_seconds,
            ..self.visibility_counters(&vstats)
        });
    }
}

impl Analytic<'_> {
    /// The counters of a region's visibility (`vstats`) and of its shadow rays
    /// (taken from the plan's per-thread counts); the shading fields are zero.
    fn visibility_counters(&self, vstats: &VisStats) -> AnalyticCounters {
        let (shadow_rays_skipped, shadow_rays_cast) = self.shadow_plan.take_counts();
        AnalyticCounters {
            visibility_samples: vstats.samples,
            shadow_rays_cast,
            shadow_rays_skipped,
            candidates: vstats.candidates,
            static_coverage_tests: vstats.static_tests,
            moving_coverage_solves: vstats.moving_solves,
            empty_coverage_solves: vstats.empty_solves,
            quick_rejects: vstats.quick_rejects,
            ideal_candidates: vstats.ideal,
            back_faces_skipped: vstats.back_faces_skipped,
            occluded_skipped: vstats.occluded_skipped,
            visible_spans: vstats.spans,
            depth_solves: vstats.depth_solves,
            seconds_candidates: vstats.seconds_candidates,
            seconds_coverage: vstats.seconds_coverage,
            seconds_depth: vstats.seconds_depth,
            ..AnalyticCounters::default()
        }
    }
}
