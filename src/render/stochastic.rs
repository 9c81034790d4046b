//! Distributed ray tracing (Cook 1984) — the `stochastic` method — and the
//! `instantaneous` method (no exposure: every sample at `instant_time`).
//!
//! Each pixel takes `spp` samples whose `(x, y, t)` are the first three
//! dimensions of an Owen-scrambled Sobol sequence keyed by `(seed, pixel)`; `t` is
//! drawn from the temporal filter by inversion, so every sample has weight 1. The
//! primary ray and the shadow rays are accelerator rays at that `t`; shading is the
//! shared [`super::shade`] code, so this method's converged image is the reference
//! the analytic method must match.

use super::camera::Projection;
use super::film::{Rect, RegionSamples, Sample};
use super::shade::{self, surface_point};
use super::counters::{Merge, StochasticCounters};
use super::RegionSampler;
use crate::accel::{Accel, Ray};
use crate::math::filter::{Spatial, Temporal};
use crate::math::sampling::PixelStream;
use crate::scene::{Aovs, Method, Scene};
use glam::{Vec2, Vec3};
use std::time::Instant;

/// Sample-stream domain of the stochastic method (separates it from others).
const DOMAIN: u64 = 0x5354_4f43; // "STOC"

pub struct Stochastic<'a> {
    scene: &'a Scene,
    accel: &'a dyn Accel,
    proj: Projection,
    temporal: Temporal,
    /// `Some(t)` for the instantaneous method.
    instant: Option<f32>,
    spp: u32,
    seed: u64,
    /// Where samples go in their pixel ([`Spatial::place`]).
    filter: Spatial,
    aovs: Aovs,
    /// Nanoseconds spent on AOVs beyond `Z` (motion vectors), all threads.
    aov_nanos: std::sync::atomic::AtomicU64,
}

impl<'a> Stochastic<'a> {
    pub fn new(scene: &'a Scene, accel: &'a dyn Accel, aovs: Aovs) -> Self {
        let s = &scene.settings;
        Stochastic {
            scene,
            accel,
            proj: Projection::new(&scene.camera, s.width, s.height),
            temporal: Temporal::new(&s.temporal_filter),
            instant: (s.method == Method::Instantaneous).then_some(s.instant_time.clamp(0.0, 1.0)),
            spp: s.spp.max(1),
            seed: s.seed,
            filter: Spatial::new(s.pixel_filter),
            aovs,
            aov_nanos: std::sync::atomic::AtomicU64::new(0),
        }
    }

    fn sample(&self, stream: &PixelStream, px: u32, py: u32, i: u32) -> Sample {
        let (u, v) = stream.sobol2_f64(i);
        let (fx, fy) = (self.filter.place(px, u), self.filter.place(py, v));
        let t = match self.instant {
            Some(t) => t,
            None => self.temporal.inverse(stream.sobol_f64(i, 2)) as f32,
        };
        let dir = self.proj.dir(fx, fy);
        let ray = Ray { origin: Vec3::ZERO, dir, tmin: 0.0, tmax: f32::INFINITY, time: t };
        let (x, y) = (fx as f32, fy as f32);
        match self.accel.intersect(&ray) {
            None => Sample { x, y, rgb: shade::saturate(self.scene.background), alpha: 0.0, depth: f32::INFINITY, id: -1, motion: Vec2::ZERO },
            Some(hit) => {
                let bary = [1.0 - hit.u - hit.v, hit.u, hit.v];
                let position = dir * hit.distance;
                let sp = surface_point(self.scene, hit.object, hit.triangle, t, bary, Some(position), -dir);
                let rgb = shade::shade(self.scene, self.accel, shade::Shadows::Backend, None, &sp, -dir, t);
                let motion = if self.aovs.motion {
                    let start = Instant::now();
                    let m = shade::motion_vector(self.scene, &self.proj, hit.object, hit.triangle, bary);
                    self.aov_nanos.fetch_add(start.elapsed().as_nanos() as u64, std::sync::atomic::Ordering::Relaxed);
                    m
                } else {
                    Vec2::ZERO
                };
                Sample { x, y, rgb, alpha: 1.0, depth: hit.distance * dir.length(), id: hit.object as i32, motion }
            }
        }
    }
}

impl RegionSampler for Stochastic<'_> {
    type Counters = StochasticCounters;

    fn sample_region(&self, region: Rect, core: Rect, out: &mut RegionSamples, counters: &mut StochasticCounters) {
        let start = Instant::now();
        for (px, py) in region.pixels() {
            let stream = PixelStream::new(self.seed, px, py, DOMAIN);
            let samples: Vec<Sample> = (0..self.spp).map(|i| self.sample(&stream, px, py, i)).collect();
            if let Some(cell) = out.get_mut(px, py) {
                cell.visibility_samples = self.spp;
                cell.shading_samples = samples.iter().filter(|s| s.alpha > 0.0).count() as u32;
                cell.samples = samples;
            }
        }
        let aov = self.aov_nanos.swap(0, std::sync::atomic::Ordering::Relaxed);
        counters.merge(&StochasticCounters {
            samples: core.area() as u64 * self.spp as u64,
            seconds_trace_and_shade: start.elapsed().as_secs_f64(),
            seconds_aov: aov as f64 * 1e-9,
        });
    }
}
