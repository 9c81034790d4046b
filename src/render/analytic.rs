//! The paper's method (§5, eq. 17–18): analytic visibility in time, stochastic
//! shading in time inside what is visible.
//!
//! For each pixel, `visibility_samples` stratified spatial positions (Owen-Sobol)
//! each get an exact visible list ([`super::visibility`]). For each visible object
//! `l` of a position, `N_l = max(1, round(shading_samples · τ_l))` shading times are
//! stratified over the object's visible spans in the temporal filter's measure and
//! jittered in their strata; at each time the span's triangle gives the hit point,
//! normals and texture coordinates through the barycentrics of the exact solver —
//! no new visibility ray — and shadows are accelerator rays at that time. The
//! position's value is `Σ_l (τ_l / N_l) Σ_k L_l(t_k) + (1 − Σ τ_l) · background`.
//!
//! Time-constant shading (a static object under static lights: the hit point,
//! the frame and every light are the same at every `t`) takes one shading sample
//! per object, which gives the same value (§9); `shortcuts = false` disables it
//! together with the static visibility fast paths.

use super::camera::Projection;
use super::film::{Rect, RegionSamples, Sample};
use super::shade::{self, surface_point};
use super::visibility::{Span, VisStats, Visibility, VisibleList};
use super::{Counters, RegionSampler};
use crate::accel::Accel;
use crate::math::filter::Temporal;
use crate::math::sampling::PixelStream;
use crate::scene::{Aovs, Rgb, Scene};
use crate::Result;
use glam::{Vec2, Vec3};
use std::time::Instant;

/// Sample-stream domains (separate random streams per purpose).
const DOMAIN_VIS: u64 = 0x4156_4953; // "AVIS"
const DOMAIN_SHADE: u64 = 0x4153_4844; // "ASHD"

pub struct Analytic<'a> {
    scene: &'a Scene,
    accel: &'a dyn Accel,
    proj: Projection,
    temporal: Temporal,
    aovs: Aovs,
    shortcuts: bool,
    /// Per object: whether its shading is constant over the shutter.
    constant_shading: Vec<bool>,
}

/// The shaded result of one visibility position.
#[derive(Debug, Clone, Copy)]
pub struct Shaded {
    pub rgb: Rgb,
    pub alpha: f32,
    pub depth: f32,
    pub id: i32,
    pub motion: Vec2,
    /// Shading evaluations spent.
    pub evaluations: u32,
}

impl<'a> Analytic<'a> {
    pub fn new(scene: &'a Scene, accel: &'a dyn Accel, aovs: Aovs) -> Result<Self> {
        Ok(Self::with_shortcuts(scene, accel, aovs, true))
    }

    /// As [`Analytic::new`]; `shortcuts = false` turns off every exact shortcut
    /// (static coverage, nearest-static pruning, time-constant shading).
    pub fn with_shortcuts(scene: &'a Scene, accel: &'a dyn Accel, aovs: Aovs, shortcuts: bool) -> Self {
        let s = &scene.settings;
        let lights_static = scene.lights.iter().all(|l| l.is_static());
        Analytic {
            scene,
            accel,
            proj: Projection::new(&scene.camera, s.width, s.height),
            temporal: Temporal::new(&s.temporal_filter),
            aovs,
            shortcuts,
            constant_shading: scene.objects.iter().map(|o| shortcuts && lights_static && o.mesh.is_static()).collect(),
        }
    }

    /// Shades one visibility position (eq. 18). `stream`/`index` key the jitter.
    pub fn shade_list(&self, list: &VisibleList, stream: &PixelStream, index: u32) -> Shaded {
        let s = &self.scene.settings;
        let d = list.dir;
        let wo = -d.as_vec3();
        let mut rgb = Rgb::ZERO;
        let mut evaluations = 0u32;
        let mut spans: Vec<Span> = Vec::new();
        for &(object, tau) in &list.objects {
            if !(tau > 0.0) {
                continue;
            }
            spans.clear();
            spans.extend(list.spans.iter().filter(|sp| sp.object == object).copied());
            let n = if self.constant_shading[object as usize] {
                1
            } else {
                ((s.shading_samples as f64 * tau).round() as u32).max(1)
            };
            let mut sum = Rgb::ZERO;
            for k in 0..n {
                let xi = stream.uniform(index, object, k);
                let p = (k as f64 + xi) / n as f64 * tau;
                let (span, t) = self.time_at_measure(&spans, p);
                sum += self.shade_at(list, &span, t, wo);
                evaluations += 1;
            }
            rgb += sum * (tau / n as f64) as f32;
        }
        let alpha = list.coverage().clamp(0.0, 1.0);
        rgb += self.scene.background * (1.0 - alpha) as f32;

        let (depth, id, motion) = self.front_aovs(list);
        Shaded { rgb, alpha: alpha as f32, depth, id, motion, evaluations }
    }

    /// The span and time at which the cumulative measure of `spans` reaches `p`.
    fn time_at_measure(&self, spans: &[Span], p: f64) -> (Span, f64) {
        let mut acc = 0.0;
        for (i, sp) in spans.iter().enumerate() {
            let m = self.temporal.measure(sp.t0, sp.t1);
            if p < acc + m || i + 1 == spans.len() {
                let t = if self.temporal.is_box() {
                    sp.t0 + (p - acc)
                } else {
                    self.temporal.inverse(self.temporal.cdf(sp.t0) + (p - acc))
                };
                return (*sp, t.clamp(sp.t0, sp.t1));
            }
            acc += m;
        }
        // Unreachable for non-empty spans; keep a defined answer.
        (spans[0], spans[0].t0)
    }

    fn shade_at(&self, list: &VisibleList, span: &Span, t: f64, wo: Vec3) -> Rgb {
        let (bary, distance) = list.polys[span.poly as usize].at(span.segment, t);
        let position = (list.dir * distance).as_vec3();
        let b = bary.map(|x| x as f32);
        let sp = surface_point(self.scene, span.object, span.triangle, t as f32, b, Some(position), wo);
        shade::shade(self.scene, self.accel, &sp, wo, t as f32)
    }

    /// Depth, id and motion of the nearest surface the position sees during the
    /// shutter, evaluated at the ends of its visible spans.
    fn front_aovs(&self, list: &VisibleList) -> (f32, i32, Vec2) {
        let len = list.dir.length();
        let mut best = (f64::INFINITY, -1i32, None::<(Span, f64)>);
        for sp in &list.spans {
            for t in [sp.t0, sp.t1] {
                let (_, dist) = list.polys[sp.poly as usize].at(sp.segment, t);
                if dist * len < best.0 {
                    best = (dist * len, sp.object as i32, Some((*sp, t)));
                }
            }
        }
        let motion = match (self.aovs.motion, best.2) {
            (true, Some((sp, t))) => {
                let (bary, _) = list.polys[sp.poly as usize].at(sp.segment, t);
                shade::motion_vector(self.scene, &self.proj, sp.object, sp.triangle, bary.map(|x| x as f32))
            }
            _ => Vec2::ZERO,
        };
        (best.0 as f32, best.1, motion)
    }
}

impl RegionSampler for Analytic<'_> {
    fn sample_region(&self, region: Rect, core: Rect, out: &mut RegionSamples, counters: &mut Counters) {
        let s = &self.scene.settings;
        let nv = s.visibility_samples.max(1);
        let mut vis = Visibility::new(self.scene, self.accel, &self.temporal, self.shortcuts);
        let mut list = VisibleList::default();
        let mut vstats = VisStats::default();
        let mut shading_seconds = 0.0;
        let mut nonbg_pixels = 0u64;
        let mut nonbg_vis = 0u64;
        let mut nonbg_shade = 0u64;
        for (px, py) in region.pixels() {
            let vstream = PixelStream::new(s.seed, px, py, DOMAIN_VIS);
            let sstream = PixelStream::new(s.seed, px, py, DOMAIN_SHADE);
            let mut samples = Vec::with_capacity(nv as usize);
            let mut evaluations = 0u32;
            for j in 0..nv {
                let fx = px as f64 + vstream.sobol_f64(j, 0);
                let fy = py as f64 + vstream.sobol_f64(j, 1);
                let dir = self.proj.dir(fx, fy);
                vis.solve(dir, &mut list, &mut vstats);
                let t = Instant::now();
                let sh = self.shade_list(&list, &sstream, j);
                shading_seconds += t.elapsed().as_secs_f64();
                evaluations += sh.evaluations;
                samples.push(Sample {
                    x: fx as f32,
                    y: fy as f32,
                    rgb: sh.rgb,
                    alpha: sh.alpha,
                    depth: sh.depth,
                    id: sh.id,
                    motion: sh.motion,
                });
            }
            if core.contains(px, py) && samples.iter().any(|s| s.alpha > 0.0) {
                nonbg_pixels += 1;
                nonbg_vis += nv as u64;
                nonbg_shade += evaluations as u64;
            }
            if let Some(cell) = out.get_mut(px, py) {
                cell.samples = samples;
                cell.visibility_samples = nv;
                cell.shading_samples = evaluations;
            }
        }
        counters.add("visibility_samples", vstats.samples as f64);
        counters.add("candidates", vstats.candidates as f64);
        counters.add("visible_spans", vstats.spans as f64);
        counters.add("depth_solves", vstats.depth_solves as f64);
        counters.add("nonbg_pixels", nonbg_pixels as f64);
        counters.add("nonbg_visibility_samples", nonbg_vis as f64);
        counters.add("nonbg_shading_samples", nonbg_shade as f64);
        counters.add("seconds.candidates", vstats.seconds_candidates);
        counters.add("seconds.coverage", vstats.seconds_coverage);
        counters.add("seconds.depth", vstats.seconds_depth);
        counters.add("seconds.shading", shading_seconds);
    }
}
