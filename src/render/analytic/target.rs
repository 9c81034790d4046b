//! Target-error mode of the analytic method (`render.target_error`, DESIGN.md §5):
//! each pixel takes samples until the estimated standard error of its value is
//! below the target in every channel, or its budget (`render.max_samples`) is
//! spent.
//!
//! Visibility is exact, so what is left is the error of the shading integral
//! over `(x, y, t)` in the pixel. Its estimate comes from the pixel's own samples:
//!
//! * **in time**, per position `j` and object `l`: the `n` temporal samples are
//!   one per stratum of the object's visible measure `τ`, and the variance of the
//!   contribution `(τ/n) Σ L` is `(τ/n)² Σ_k σ_k²` (`σ_k²` the variance within
//!   stratum `k`). The second differences `D_k = L_k+1 − 2 L_k + L_k−1` estimate it
//!   from above: `E[D_k²] = σ_k−1² + 4 σ_k² + σ_k+1² + (μ_k+1 − 2 μ_k + μ_k−1)²`, so
//!   `V_t(j, l) = (τ/n)² · n/(n − 2) · ⅙ Σ_k D_k²` (first differences,
//!   `n/(n − 1) · ½ Σ (L_k+1 − L_k)²`, for `n = 2`). A trend of the shading in
//!   time cancels in `D_k` (it does not in first differences, which overstate the
//!   variance of a linear ramp 7×, of smooth shading 4–7×: the pixel then spends
//!   samples it does not need); a step still shows in the `D_k` of the strata
//!   beside it (1.5–2.5× the true variance, 2–3.4× with first differences;
//!   simulated in the tests). Every stratum is looked at (pairs of strata alone
//!   would miss a texture edge that falls between two pairs, as a checker does).
//!   Objects whose shading is constant over the shutter take one sample and
//!   contribute nothing;
//! * **in space**, over the positions' values `v_j` (each including its own
//!   temporal noise): stream positions `2i` and `2i + 1` are a stratified pair of
//!   the pixel (the two points of an aligned pair of Sobol indices), so
//!   `V_pair = (1/m²) Σ_i (v_2i − v_2i+1)²` estimates — from above — the variance of
//!   the mean of the `m` values, temporal noise included.
//!
//! * **an edge between the positions**: a sharp edge (a spot's rim, a shadow, a
//!   texture) that cuts off part of the pixel can miss all of its few positions,
//!   which then agree and whose pairs see nothing: on `spot_sweep` such pixels
//!   stopped at 4 positions with errors up to 0.5. The pixel therefore also reads
//!   its eight neighbours' initial means (a pure function of those pixels): a
//!   difference beyond its own spread and their noise is taken for an edge's
//!   contrast `Δ`, and `V_edge = 0.2 Δ² / m^1.5` (the variance of `m` stratified
//!   positions across a straight edge) floors the estimate ([`edge_floor`]).
//!
//! The pixel's variance estimate is `V = max(V_pair, V_t, V_edge)`, per channel, with
//! `V_t = (1/m²) Σ_j Σ_l V_t(j, l)` (the temporal part alone, better determined
//! than the pairs of positions). Refinement, while `V > E²` in some channel and
//! the budget allows it, doubles what dominates: where the spatial part
//! `V_pair − V_t` exceeds the temporal one, the positions (new visibility
//! positions continuing the pixel's Sobol stream: exact visibility, no borrowing);
//! otherwise every temporal stratum of every position is halved (the sample
//! already in it keeps its half; the other half takes a new jittered sample, so
//! the set stays one sample per stratum, each uniform in its cell). The temporal
//! jitters come from the pixel stream's third dimension (`TimeJitter::growing`),
//! so positions and times stay one (1, k, 3)-net in `(x, y, t)` however far the
//! positions grow. Everything reads only the pixel's own samples and its
//! neighbours' initial ones: the image is a pure function of the pixel.

use super::{Analytic, ShadeAt, TimeJitter, VisPos, DOMAIN_VIS};
use crate::math::sampling::PixelStream;
use crate::render::film::Sample;
use crate::render::visibility::{VisStats, Visibility, VisibleList};
use crate::scene::Rgb;

/// The fewest temporal strata of an object whose shading varies in time, at
/// every position: the second differences need enough of them to see an
/// edge crossing the position in time.
const MIN_STRATA: u32 = 8;

/// The fewest positions of a pixel: two pairs of the pixel's Sobol stream (with
/// one pair alone a sub-pixel feature, a highlight, was missed by both points
/// too often on `spot_sweep`).
pub(super) const MIN_POSITIONS: u32 = 4;

/// One object's temporal samples at one position: one per stratum of its visible
/// measure `[0, τ)`, in stratum order, as `(measure, radiance)`.
#[derive(Debug, Clone)]
pub(crate) struct Strata {
    pub(crate) object: u32,
    pub(crate) tau: f64,
    /// Shading constant over the shutter: one sample, no temporal variance.
    pub(crate) constant: bool,
    pub(crate) samples: Vec<(f64, Rgb)>,
}

impl Strata {
    /// The contribution `(τ/n) Σ L`.
    pub(crate) fn value(&self) -> Rgb {
        let sum = self.samples.iter().fold(Rgb::ZERO, |a, s| a + s.1);
        sum * (self.tau / self.samples.len().max(1) as f64) as f32
    }

    /// `V_t`: the estimated variance of [`Strata::value`] from the second
    /// differences of successive strata (first differences for two; 0 for
    /// constant shading or a single sample).
    pub(crate) fn variance(&self) -> Rgb {
        if self.constant {
            return Rgb::ZERO;
        }
        let n = self.samples.len();
        if n < 2 {
            return Rgb::ZERO;
        }
        let w = self.tau / n as f64;
        if n == 2 {
            let d = self.samples[1].1 - self.samples[0].1;
            return d * d * (w * w) as f32;
        }
        let sum = self.samples.windows(3).fold(Rgb::ZERO, |acc, p| {
            let d = p[2].1 - p[1].1 * 2.0 + p[0].1;
            acc + d * d
        });
        sum * (w * w * n as f64 / (6 * (n - 2)) as f64) as f32
    }
}

/// `Σ_i (a_2i − a_2i+1)²` per channel over consecutive pairs, scaled by
/// `n / (2⌊n/2⌋)` when `n` is odd; `None` for fewer than two values.
pub(crate) fn pair_sum(values: impl Iterator<Item = Rgb>) -> Option<Rgb> {
    let v: Vec<Rgb> = values.collect();
    let pairs = v.len() / 2;
    if pairs == 0 {
        return None;
    }
    let sum = v.chunks_exact(2).fold(Rgb::ZERO, |acc, p| {
        let d = p[0] - p[1];
        acc + d * d
    });
    Some(sum * (v.len() as f32 / (2 * pairs) as f32))
}

/// The measures of `n` strata of `[0, τ)` halved into `2n`: the sample at
/// `old[k]` (in stratum `k`) keeps whichever half it lies in, the other half
/// takes a new sample at jitter `u(k)` in `[0, 1)`. Returned in stratum order,
/// each with whether it is new.
pub(crate) fn halve_strata(old: &[f64], tau: f64, u: impl Fn(u32) -> f64) -> Vec<(f64, bool)> {
    let n = old.len();
    let mut out = Vec::with_capacity(2 * n);
    for (k, &p) in old.iter().enumerate() {
        let x = p / tau * n as f64 - k as f64;
        let kept = ((x * 2.0).floor().clamp(0.0, 1.0)) as usize;
        let fresh = ((2 * k + 1 - kept) as f64 + u(k as u32)) / (2 * n) as f64 * tau;
        if kept == 0 {
            out.extend([(p, false), (fresh, true)]);
        } else {
            out.extend([(fresh, true), (p, false)]);
        }
    }
    out
}

/// One position of a pixel in target-error mode.
struct Position {
    x: f64,
    y: f64,
    list: VisibleList,
    strata: Vec<Strata>,
    alpha: f32,
    depth: f32,
    id: i32,
    motion: glam::Vec2,
}

/// What a pixel of target-error mode produced.
pub(super) struct TargetPixel {
    pub(super) samples: Vec<Sample>,
    /// Shading evaluations.
    pub(super) evaluations: u32,
    /// The estimated standard error, largest over R, G, B.
    pub(super) error: f32,
    /// The estimated variance, mean over R, G, B.
    pub(super) variance: f64,
    pub(super) aov_seconds: f64,
}

/// A pixel's initial samples in target-error mode (its positions before any
/// refinement), kept so that its neighbours can read their [`Summary`].
pub(super) struct TargetStart {
    positions: Vec<Position>,
    aov_seconds: f64,
}

impl TargetStart {
    /// The positions' visible lists (for reuse).
    pub(super) fn into_lists(self) -> impl Iterator<Item = VisibleList> {
        self.positions.into_iter().map(|p| p.list)
    }

    /// Whether some position sees an object at some time.
    pub(super) fn covered(&self) -> bool {
        self.positions.iter().any(|p| !p.list.spans.is_empty())
    }
}

/// What the neighbours of a pixel read of its initial samples: their mean and
/// its estimated variance, per channel.
#[derive(Debug, Clone, Copy)]
pub(super) struct Summary {
    mean: Rgb,
    variance: Rgb,
}

/// The spatial variance of a stratified mean over `m` positions of a pixel that
/// a straight edge of contrast `Δ` crosses: `C_EDGE · Δ² / m^1.5` (jittered
/// strata of side `1/√m`: the edge crosses about `1.3 √m` of them, each an
/// indicator of variance `Δ²/6` on average, weighted `1/m²`).
const C_EDGE: f64 = 0.2;

impl Analytic<'_> {
    /// The initial positions `vis` of pixel `(px, py)` (initial and
    /// contrast-refined), shaded with the initial temporal strata.
    pub(super) fn target_start(&self, px: u32, py: u32, vis: Vec<VisPos>) -> TargetStart {
        let s = &self.scene.settings;
        let stream = PixelStream::new(s.seed, px, py, DOMAIN_VIS);
        let mut aov_seconds = 0.0;
        let positions = vis
            .into_iter()
            .enumerate()
            .map(|(j, v)| self.target_position(v, TimeJitter::growing(&stream, j as u32), 0, &mut aov_seconds))
            .collect();
        TargetStart { positions, aov_seconds }
    }

    /// What the neighbours of a pixel read of its start.
    pub(super) fn target_summary(&self, start: &TargetStart) -> Summary {
        let m = start.positions.len().max(1) as f32;
        let mean = start.positions.iter().fold(Rgb::ZERO, |a, p| a + self.position_value(p)) / m;
        Summary { mean, variance: self.target_estimate(&start.positions, &[]).0 }
    }

    /// Samples pixel `(px, py)` to the error target from its start; `neighbours`
    /// are the summaries of the pixels around it (those in the frame).
    pub(super) fn target_pixel(
        &self,
        visibility: &mut Visibility,
        vstats: &mut VisStats,
        px: u32,
        py: u32,
        start: TargetStart,
        neighbours: &[Summary],
    ) -> TargetPixel {
        let s = &self.scene.settings;
        let target = (s.target_error as f64).powi(2);
        let budget = s.max_samples as u64;
        let stream = PixelStream::new(s.seed, px, py, DOMAIN_VIS);
        let mut level = 0u32; // temporal doublings so far
        let TargetStart { mut positions, mut aov_seconds } = start;
        let mut estimate = self.target_estimate(&positions, neighbours);
        loop {
            let (v, vt) = estimate;
            if (0..3).all(|c| v[c] as f64 <= target) || level > 24 {
                break;
            }
            let evaluations = evaluations(&positions);
            let temporal_cost: u64 = positions.iter().flat_map(|p| &p.strata).filter(|st| !st.constant).map(|st| st.samples.len() as u64).sum();
            let spatial: f64 = (0..3).map(|c| (v[c] - vt[c]).max(0.0) as f64).sum();
            let temporal: f64 = (0..3).map(|c| vt[c] as f64).sum();
            let m = positions.len() as u32;
            if temporal_cost > 0 && temporal >= spatial {
                if evaluations + temporal_cost > budget {
                    break;
                }
                level += 1;
                for (j, p) in positions.iter_mut().enumerate() {
                    self.halve_position(p, TimeJitter::growing(&stream, j as u32));
                }
            } else {
                // Doubling the positions costs about what they cost so far.
                if evaluations + evaluations.max(m as u64) > budget || 2 * m as u64 > budget {
                    break;
                }
                let mut new = Vec::with_capacity(m as usize);
                self.visibility(visibility, vstats, px, py, m..2 * m, &mut new);
                for (j, v) in (m..).zip(new) {
                    positions.push(self.target_position(v, TimeJitter::growing(&stream, j), level, &mut aov_seconds));
                }
            }
            estimate = self.target_estimate(&positions, neighbours);
        }
        let (v, _) = estimate;
        let samples = positions
            .iter()
            .map(|p| Sample {
                x: p.x as f32,
                y: p.y as f32,
                rgb: self.position_value(p),
                alpha: p.alpha,
                depth: p.depth,
                id: p.id,
                motion: p.motion,
            })
            .collect();
        let pixel = TargetPixel {
            samples,
            evaluations: evaluations(&positions) as u32,
            error: v.max_element().max(0.0).sqrt(),
            variance: (v.x as f64 + v.y as f64 + v.z as f64) / 3.0,
            aov_seconds,
        };
        super::recycle_lists(positions.into_iter().map(|p| p.list));
        pixel
    }

    /// Shades a new position: each visible object with `N_l · 2^level` temporal
    /// samples, `N_l = max(2, round(shading_samples · τ_l))` (one when its shading
    /// is constant), jittered jointly with the pixel's positions.
    fn target_position(&self, v: VisPos, jitter: TimeJitter, level: u32, aov_seconds: &mut f64) -> Position {
        let wo = -v.list.dir.as_vec3();
        let mut strata = Vec::new();
        for &(object, tau) in &v.list.objects {
            if !(tau > 0.0) {
                continue;
            }
            let constant = self.constant_shading[object as usize];
            let n = if constant { 1 } else { self.temporal_count(object, tau).max(MIN_STRATA) << level.min(16) };
            let samples = (0..n)
                .map(|k| {
                    let p = (k as f64 + jitter.at(object, k)) / n as f64 * tau;
                    let (span, t) = self.time_at_measure(&v.list, object, p);
                    (p, self.shade_at(&v.list, &span, t, ShadeAt::Own, wo))
                })
                .collect();
            strata.push(Strata { object, tau, constant, samples });
        }
        let alpha = v.list.coverage().clamp(0.0, 1.0) as f32;
        let (depth, id, motion, secs) = self.front_aovs(&v.list);
        *aov_seconds += secs;
        Position { x: v.x, y: v.y, list: v.list, strata, alpha, depth, id, motion }
    }

    /// Halves every temporal stratum of position `j` (see [`halve_strata`]).
    fn halve_position(&self, p: &mut Position, jitter: TimeJitter) {
        let wo = -p.list.dir.as_vec3();
        for st in p.strata.iter_mut().filter(|st| !st.constant) {
            let n = st.samples.len() as u32;
            let old: Vec<f64> = st.samples.iter().map(|s| s.0).collect();
            // Stratum k of level 2n draws under salt 2n + k: unique per level (the
            // initial strata use k < n), stratified across the positions.
            let halves = halve_strata(&old, st.tau, |k| jitter.at(st.object, 2 * n + k));
            let mut kept = st.samples.iter();
            st.samples = halves
                .into_iter()
                .map(|(m, new)| {
                    if new {
                        let (span, t) = self.time_at_measure(&p.list, st.object, m);
                        (m, self.shade_at(&p.list, &span, t, ShadeAt::Own, wo))
                    } else {
                        // `halve_strata` returns the old samples in their order.
                        kept.next().copied().unwrap_or((m, Rgb::ZERO))
                    }
                })
                .collect();
        }
    }

    fn position_value(&self, p: &Position) -> Rgb {
        let rgb = p.strata.iter().fold(Rgb::ZERO, |a, st| a + st.value());
        rgb + self.scene.background * (1.0 - p.alpha)
    }

    /// `(V, V_t)` of the pixel, per channel (module docs): `V` the largest of the
    /// temporal estimate `V_t`, the pairs' `V_pair` and the missed-edge floor
    /// from `neighbours` ([`edge_floor`]).
    fn target_estimate(&self, positions: &[Position], neighbours: &[Summary]) -> (Rgb, Rgb) {
        let m = positions.len().max(1) as f32;
        let vt = positions.iter().flat_map(|p| &p.strata).fold(Rgb::ZERO, |a, st| a + st.variance()) / (m * m);
        let values: Vec<Rgb> = positions.iter().map(|p| self.position_value(p)).collect();
        let vpair = pair_sum(values.iter().copied()).map_or(vt, |v| v / (m * m));
        let v = vpair.max(vt);
        (v.max(edge_floor(&values, v, neighbours)), vt)
    }
}

/// The missed-edge floor of a pixel whose positions have `values` and whose
/// estimate so far is `v`: an edge (a shadow, a texture, a spot's rim) that
/// cuts off part of the pixel can lie between all its positions, so that they
/// agree and their pairs see nothing, while the pixel beside it differs.
/// Per channel, the largest difference to a neighbour's initial mean beyond
/// what the pixel's own spread (twice its range: a smooth gradient) and three
/// standard errors of both explain is taken for the contrast `Δ` of an edge
/// crossing the pixel, whose variance is [`C_EDGE`]` · Δ² / m^1.5`. Where the
/// positions find the edge their range takes it up and the floor goes; where it
/// lies in the neighbour only, the floor falls with `m` like the error of an
/// edge would. Reads only the pixel's and its neighbours' own samples.
pub(crate) fn edge_floor(values: &[Rgb], v: Rgb, neighbours: &[Summary]) -> Rgb {
    let Some(&first) = values.first() else { return Rgb::ZERO };
    let m = values.len() as f32;
    let (lo, hi) = values.iter().fold((first, first), |(lo, hi), &x| (lo.min(x), hi.max(x)));
    let mean = values.iter().fold(Rgb::ZERO, |a, &x| a + x) / m;
    let delta = neighbours.iter().fold(Rgb::ZERO, |d, q| {
        let explained = (hi - lo) * 2.0 + ((v + q.variance).max(Rgb::ZERO)).powf(0.5) * 3.0;
        d.max(((mean - q.mean).abs() - explained).max(Rgb::ZERO))
    });
    delta * delta * (C_EDGE as f32 / m.powf(1.5))
}

fn evaluations(positions: &[Position]) -> u64 {
    positions.iter().flat_map(|p| &p.strata).map(|st| st.samples.len() as u64).sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn halving_keeps_each_sample_and_fills_the_other_half() {
        let hash = |a: u32, b: u32| ((a.wrapping_mul(2654435761) ^ b.wrapping_mul(40503)) % 997) as f64 / 997.0;
        for n in 1..9u32 {
            let tau = 0.7;
            let old: Vec<f64> = (0..n).map(|k| (k as f64 + hash(k, n)) / n as f64 * tau).collect();
            let new = halve_strata(&old, tau, |k| hash(k + 100, n));
            assert_eq!(new.len(), 2 * n as usize);
            // One sample per stratum of 2n, in order; the old ones kept in order.
            for (i, &(m, _)) in new.iter().enumerate() {
                assert_eq!((m / tau * (2 * n) as f64).floor() as usize, i, "n {n}");
            }
            let kept: Vec<f64> = new.iter().filter(|s| !s.1).map(|s| s.0).collect();
            assert_eq!(kept, old);
        }
    }

    #[test]
    fn pair_sums_scale_odd_counts_and_need_two_values() {
        let r = |v: f32| Rgb::splat(v);
        assert_eq!(pair_sum([r(1.0)].into_iter()), None);
        assert_eq!(pair_sum([r(1.0), r(3.0)].into_iter()), Some(r(4.0)));
        assert_eq!(pair_sum([r(1.0), r(3.0), r(0.0), r(1.0)].into_iter()), Some(r(5.0)));
        // Three values: one pair, scaled by 3/2.
        assert_eq!(pair_sum([r(1.0), r(3.0), r(9.0)].into_iter()), Some(r(6.0)));
    }

    /// The missed-edge floor: nothing where the neighbours agree within noise or a
    /// smooth gradient the pixel's own spread shows; `C_EDGE · Δ² / m^1.5` for the
    /// contrast `Δ` beyond them where the positions all agree; gone once they
    /// straddle the edge.
    #[test]
    fn the_edge_floor_sees_an_edge_between_the_positions_only() {
        let r = Rgb::splat;
        let nb = |mean: f32, variance: f32| Summary { mean: r(mean), variance: r(variance) };
        let quiet = [r(0.1); 4];
        // Neighbours equal, or different within three standard errors: no floor.
        assert_eq!(edge_floor(&quiet, r(0.0), &[nb(0.1, 0.0); 8]), Rgb::ZERO);
        assert_eq!(edge_floor(&quiet, r(1e-4), &[nb(0.13, 0.0)]), Rgb::ZERO);
        // A smooth gradient: the pixel's positions spread by 0.05 and its
        // neighbour is 0.08 away.
        let ramp = [r(0.08), r(0.13), r(0.1), r(0.11)];
        assert_eq!(edge_floor(&ramp, r(0.0), &[nb(0.185, 0.0), nb(0.025, 0.0)]), Rgb::ZERO);
        // All four positions outside a bright region the neighbour sees.
        let f = edge_floor(&quiet, r(0.0), &[nb(0.1, 0.0), nb(1.7, 0.0)]);
        let want = (C_EDGE * 1.6f64.powi(2) / 8.0) as f32;
        assert!((f.x - want).abs() < 1e-5 * want && f.x == f.y && f.y == f.z, "{f} against {want}");
        // Per channel, and falling as m^1.5 while the positions still agree.
        let f8 = edge_floor(&[r(0.1); 8], r(0.0), &[Summary { mean: Rgb::new(1.7, 0.1, 0.1), variance: Rgb::ZERO }]);
        assert!((f8.x - want / 8f32.sqrt()).abs() < 1e-5 && f8.y < 1e-12 && f8.z < 1e-12, "{f8}");
        // The positions straddle the edge: their range explains the neighbour.
        let straddle = [r(0.1), r(1.7), r(0.1), r(1.6)];
        assert_eq!(edge_floor(&straddle, r(0.0), &[nb(1.7, 0.0), nb(0.1, 0.0)]), Rgb::ZERO);
    }

    /// The temporal estimate is honest for a stratified mean: over many
    /// replicas of shading sampled with one jittered sample per stratum, its
    /// mean is at least the true variance and within a small factor of it — for
    /// steps (a step shows in the strata beside it: up to ~4× here) and, tighter,
    /// for smooth shading, where a trend must not count as noise (first
    /// differences gave 7× on the ramp, 4–7× on the sine).
    #[test]
    fn the_temporal_estimate_bounds_the_stratified_variance() {
        let s = PixelStream::new(3, 1, 2, 9);
        let step = |edge: f64| move |t: f64| if t < edge { 1.0f32 } else { 0.25 };
        type Shading = Box<dyn Fn(f64) -> f32>;
        let cases: [(u32, Shading, f64); 8] = [
            (2, Box::new(step(0.3)), 6.0),
            (4, Box::new(step(0.55)), 6.0),
            (8, Box::new(step(0.19)), 6.0),
            (16, Box::new(step(0.77)), 6.0),
            (8, Box::new(|t: f64| t as f32), 1.5),
            (32, Box::new(|t: f64| (3.0 * t * t) as f32), 1.5),
            (16, Box::new(|t: f64| (std::f64::consts::TAU * 2.0 * t).sin() as f32), 3.0),
            (32, Box::new(|t: f64| (std::f64::consts::TAU * 2.0 * t).sin() as f32), 2.0),
        ];
        for (n, f, most) in cases {
            let (mut sum, mut sum2, mut est) = (0.0, 0.0, 0.0);
            let reps = 20_000u32;
            for r in 0..reps {
                let samples: Vec<(f64, Rgb)> =
                    (0..n).map(|k| (k as f64 + s.uniform(r, k, n)) / n as f64).map(|t| (t, Rgb::splat(f(t)))).collect();
                let st = Strata { object: 0, tau: 1.0, constant: false, samples };
                let v = st.value().x as f64;
                sum += v;
                sum2 += v * v;
                est += st.variance().x as f64;
            }
            let mean = sum / reps as f64;
            let var = sum2 / reps as f64 - mean * mean;
            let est = est / reps as f64;
            assert!(est >= 0.9 * var && est <= most * var, "n {n}: estimate {est:.3e} vs variance {var:.3e}");
        }
    }
}
