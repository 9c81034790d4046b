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
//!   Objects whose shading is constant over the shutter take one sample, and
//!   objects integrated in time in closed form (`super::closed_form`) one exact
//!   value: both contribute nothing;
//! * **in space**, over the positions' values `v_j` (each including its own
//!   temporal noise), `V_space` ([`spatial_variance`]): from 8 positions on, the
//!   least-squares plane through the values is taken out and `V_space = Σ r² /
//!   (m (m − 3)) + (b² Sxx + c² Syy) / m⁴` — the residuals' spread as if the
//!   positions were independent (an edge, a highlight, temporal noise), plus a
//!   stratified mean's error on the plane itself (a gradient across the pixel is
//!   not noise to stratified positions); from 16 positions on the residuals'
//!   spread is that between the means of aligned blocks of them
//!   ([`block_variance`]: each block is a stratified set, so an edge costs what it
//!   costs stratified positions, not independent ones). With fewer, stream positions `2i` and
//!   `2i + 1` are a stratified pair of the pixel (the two points of an aligned
//!   pair of Sobol indices), and `V_pair = (1/m²) Σ_i (v_2i − v_2i+1)²` over the
//!   values less the plane of the neighbourhood (the least-squares plane through
//!   the initial means of the pixel's 3 × 3 block, [`Neighbourhood`]), plus that
//!   plane's stratified error. Both estimate the variance of the mean of the `m`
//!   values from above; the bare pairs count a gradient as noise (simulated in the
//!   tests: 5–18× the variance at an edge or a disc's rim, 160–5400× on a ramp at
//!   8–32 positions, 8–47× at 2–4, against 1.0–3.1× for the plane's residuals and,
//!   with the neighbourhood's plane taken out of the pairs, 1.0–2.3× on a ramp, a
//!   bend, noise and an edge, 6.4–7.2× at the rim).
//!
//! * **an edge between the positions**: a sharp edge (a spot's rim, a shadow, a
//!   texture) that cuts off part of the pixel can miss all of its few positions,
//!   which then agree and whose pairs see nothing: on `spot_sweep` such pixels
//!   stopped at 4 positions with errors up to 0.5. The pixel therefore also reads
//!   its eight neighbours' initial means (a pure function of those pixels): a
//!   difference beyond its own spread and their noise is taken for an edge's
//!   contrast `Δ`, and `V_edge = 0.5 Δ² / m²` (the error of the sliver such an
//!   edge cuts off beside `m` stratified positions that all miss it, with a
//!   margin of 4) floors the estimate ([`edge_floor`]).
//!
//! The pixel's variance estimate is `V = max(V_space, V_t, V_edge)`, per channel, with
//! `V_t = (1/m²) Σ_j Σ_l V_t(j, l)` (the temporal part alone, better determined
//! than the spread of the positions). Refinement, while `V > E²` in some channel and
//! the budget allows it, doubles what dominates: where the spatial part
//! `V_space − V_t` exceeds the temporal one, the positions (new visibility
//! positions continuing the pixel's Sobol stream: exact visibility, no borrowing,
//! the initial temporal strata); otherwise every temporal stratum of every
//! position is halved (the sample already in it keeps its half; the other half
//! takes a new jittered sample, so the set stays one sample per stratum, each
//! uniform in its cell). Where what dominates no longer fits the budget, the
//! other is taken if it fits (a pixel at a glint that had spent its budget on
//! strata stopped at four positions, one of them on the glint). The temporal
//! jitters come from the pixel stream's third dimension (`TimeJitter::growing`),
//! so positions and their initial times stay one (1, k, 3)-net in `(x, y, t)`
//! however far the positions grow. Everything reads only the pixel's own samples and its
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

/// The fewest positions of a pixel: one aligned pair of the pixel's Sobol stream,
/// a point in each half of the pixel, whose difference is the first estimate of
/// the spread across it. (It was two pairs before the missed-edge floor
/// ([`edge_floor`]) read the neighbours: one pair alone then missed a sub-pixel
/// highlight on `spot_sweep` too often. With the floor, and with the
/// contrast-driven extra positions left out of target-error mode, one pair took
/// `door_swing` to RMSE 0.002 in 0.98 s against 2.50 s, 6.3× sooner than
/// stochastic sampling: docs/BENCHMARKS.md.)
pub(super) const MIN_POSITIONS: u32 = 2;

/// One object's temporal samples at one position: one per stratum of its visible
/// measure `[0, τ)`, in stratum order, as `(measure, radiance)`.
#[derive(Debug, Clone)]
pub(crate) struct Strata {
    pub(crate) object: u32,
    pub(crate) tau: f64,
    /// Shading constant over the shutter, or integrated in closed form: one
    /// sample (the mean), no temporal variance.
    pub(crate) constant: bool,
    pub(crate) samples: Vec<(f64, Rgb)>,
    /// The shading evaluations behind a closed-form mean; `None`: one per sample.
    pub(crate) evaluations: Option<u32>,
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

/// What a pixel reads of the pixels around it: their summaries (for the
/// missed-edge floor) and the image's gradient across it, the slopes per channel
/// of the least-squares plane through the initial means of its 3 × 3 block (for
/// the spatial estimate of few positions, [`spatial_variance`]).
pub(super) struct Neighbourhood {
    around: Vec<Summary>,
    gradient: Option<([f64; 3], [f64; 3])>,
}

impl Neighbourhood {
    /// From the summaries of the block's pixels in the frame, each at its offset
    /// `(dx, dy)` from the pixel (`(0, 0)`: the pixel itself).
    pub(super) fn new(block: &[(i32, i32, Summary)]) -> Self {
        let around = block.iter().filter(|b| (b.0, b.1) != (0, 0)).map(|b| b.2).collect();
        let points: Vec<(f64, f64)> = block.iter().map(|b| (b.0 as f64, b.1 as f64)).collect();
        let means: Vec<Rgb> = block.iter().map(|b| b.2.mean).collect();
        let gradient = fit_plane(&points, &means).map(|f| (f.b, f.c));
        Neighbourhood { around, gradient }
    }

    /// None around (the summaries a pixel's neighbours read of it).
    fn none() -> Self {
        Neighbourhood { around: Vec::new(), gradient: None }
    }
}

/// The missed-edge floor's constant: a straight edge of contrast `Δ` that
/// crosses a pixel while every one of its `m` stratified positions lies on one
/// side cuts off a sliver of area fraction `f` of order `1/m` (a strip between
/// the pixel's border and the positions nearest it), so the error of their mean
/// is `Δ f` and the floor is `C_MISS · Δ² / m²`. In the unit test's simulation
/// (random lines, the pixel stream's positions, 4–128 of them) `E[f² | all on
/// one side] · m²` is 0.11–0.12 at every `m`; 0.5 keeps a margin of 4 and, at 4
/// positions, about the floor of before (`0.2 Δ² / m^1.5`, the variance of
/// positions across an edge — which once they straddle it explain it
/// themselves), which `spot_sweep`'s rim needs.
const C_MISS: f64 = 0.5;

/// How the missed-edge floor falls beyond the first pair, `(2/m)^EVIDENCE` on top
/// of `1/m²`: where the pixel's positions all agree and a neighbour's initial ones
/// differ, the edge lies as often in the neighbour as in the pixel, and the more of
/// its own positions have missed it the likelier it lies beyond — over random lines
/// (unit test) `E[f²] m²` falls from 0.14 at 2 positions to 0.025 at 128, about as
/// `m^-0.4`. (`1/m³`, evidence as strong as `1/m`, measured below the error from 16
/// positions on.)
const EVIDENCE: f32 = 0.4;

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
            .map(|(j, v)| self.target_position(v, TimeJitter::growing(&stream, j as u32), &mut aov_seconds))
            .collect();
        TargetStart { positions, aov_seconds }
    }

    /// What the neighbours of a pixel read of its start.
    pub(super) fn target_summary(&self, start: &TargetStart) -> Summary {
        let m = start.positions.len().max(1) as f32;
        let mean = start.positions.iter().fold(Rgb::ZERO, |a, p| a + self.position_value(p)) / m;
        Summary { mean, variance: self.target_estimate(&start.positions, &Neighbourhood::none()).0 }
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
        neighbours: &Neighbourhood,
    ) -> TargetPixel {
        let s = &self.scene.settings;
        let target = (s.target_error as f64).powi(2);
        let budget = s.max_samples as u64;
        let stream = PixelStream::new(s.seed, px, py, DOMAIN_VIS);
        let mut steps = 0u32; // temporal halvings so far
        let TargetStart { mut positions, mut aov_seconds } = start;
        let mut estimate = self.target_estimate(&positions, neighbours);
        loop {
            let (v, vt) = estimate;
            if (0..3).all(|c| v[c] as f64 <= target) || steps > 24 {
                break;
            }
            let evaluations = evaluations(&positions);
            let spatial: f64 = (0..3).map(|c| (v[c] - vt[c]).max(0.0) as f64).sum();
            let temporal: f64 = (0..3).map(|c| vt[c] as f64).sum();
            let m = positions.len() as u32;
            let temporal_cost: u64 = positions.iter().flat_map(|p| &p.strata).filter(|st| !st.constant).map(|st| st.samples.len() as u64).sum();
            // New positions take the initial temporal strata: doubling costs about what
            // the positions would cost at those.
            let initial: u64 = positions.iter().map(|p| self.initial_cost(p)).sum();
            let spatial_fits = evaluations + initial.max(m as u64) <= budget && 2 * m as u64 <= budget;
            let temporal_fits = temporal_cost > 0 && evaluations + temporal_cost <= budget;
            // What dominates, or else what the budget still allows.
            if temporal_fits && (temporal >= spatial || !spatial_fits) {
                steps += 1;
                for (j, p) in positions.iter_mut().enumerate() {
                    self.halve_position(p, TimeJitter::growing(&stream, j as u32));
                }
            } else {
                if !spatial_fits {
                    break;
                }
                let mut new = Vec::with_capacity(m as usize);
                self.visibility(visibility, vstats, px, py, m..2 * m, &mut new);
                for (j, v) in (m..).zip(new) {
                    positions.push(self.target_position(v, TimeJitter::growing(&stream, j), &mut aov_seconds));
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

    /// Shades a new position: each visible object with `max(MIN_STRATA, N_l)`
    /// temporal samples, `N_l = max(2, round(shading_samples · τ_l))` (one when its
    /// shading is constant), jittered jointly with the pixel's positions (however
    /// many times the older positions' strata have been halved).
    fn target_position(&self, v: VisPos, jitter: TimeJitter, aov_seconds: &mut f64) -> Position {
        let wo = -v.list.dir.as_vec3();
        let mut strata = Vec::new();
        for &(object, tau) in &v.list.objects {
            if !(tau > 0.0) {
                continue;
            }
            if self.closed_form[object as usize].is_closed() {
                if let Some((integral, evaluations)) = self.closed_form_integral(&v.list, object, ShadeAt::Own, wo) {
                    // One exact value: the mean radiance over the visible time.
                    let samples = vec![(0.5 * tau, integral / tau as f32)];
                    strata.push(Strata { object, tau, constant: true, samples, evaluations: Some(evaluations) });
                    continue;
                }
            }
            let constant = self.constant_shading[object as usize];
            let n = self.initial_strata(object, tau, constant);
            let samples = (0..n)
                .map(|k| {
                    let p = (k as f64 + jitter.at(object, k)) / n as f64 * tau;
                    let (span, t) = self.time_at_measure(&v.list, object, p);
                    (p, self.shade_at(&v.list, &span, t, ShadeAt::Own, wo))
                })
                .collect();
            strata.push(Strata { object, tau, constant, samples, evaluations: None });
        }
        let alpha = v.list.coverage().clamp(0.0, 1.0) as f32;
        let (depth, id, motion, secs) = self.front_aovs(&v.list);
        *aov_seconds += secs;
        Position { x: v.x, y: v.y, list: v.list, strata, alpha, depth, id, motion }
    }

    /// How many temporal strata a new position gives an object visible for `tau`
    /// (one where its shading is `constant`).
    fn initial_strata(&self, object: u32, tau: f64, constant: bool) -> u32 {
        if constant {
            1
        } else {
            self.temporal_count(object, tau).max(MIN_STRATA)
        }
    }

    /// The evaluations position `p` would take with the initial temporal strata.
    fn initial_cost(&self, p: &Position) -> u64 {
        let strata = |st: &Strata| self.initial_strata(st.object, st.tau, st.constant) as u64;
        p.strata.iter().map(|st| st.evaluations.map_or_else(|| strata(st), u64::from)).sum()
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
    /// temporal estimate `V_t`, the spatial `V_space` and the missed-edge floor
    /// from `neighbours` ([`edge_floor`]).
    fn target_estimate(&self, positions: &[Position], neighbours: &Neighbourhood) -> (Rgb, Rgb) {
        let m = positions.len().max(1) as f32;
        let vt = positions.iter().flat_map(|p| &p.strata).fold(Rgb::ZERO, |a, st| a + st.variance()) / (m * m);
        let values: Vec<Rgb> = positions.iter().map(|p| self.position_value(p)).collect();
        let points: Vec<(f64, f64)> = positions.iter().map(|p| (p.x, p.y)).collect();
        let v = spatial_variance(&points, &values, neighbours.gradient).unwrap_or(vt).max(vt);
        (v.max(edge_floor(&values, v, &neighbours.around)), vt)
    }
}

/// The fewest positions whose spatial estimate is taken from the residuals of
/// a plane fitted through their values (fewer use the stream's pairs): with 8
/// the residuals keep 5 degrees of freedom; with 4 (one) a pixel at a spot's rim
/// stopped on a small estimate too often (`spot_sweep` at `E = 0.002`: RMSE
/// 2.7e-3 against 2.0e-3).
const PLANE_POSITIONS: usize = 8;

/// `V_space`, the estimated variance of the mean of the positions' `values` (at
/// `points`, temporal noise included), per channel; `None` for fewer than two.
///
/// From [`PLANE_POSITIONS`] positions on, the plane `a + b x + c y` through the
/// values is fitted by least squares ([`Plane`]) and `V_space = Σ r² / (m (m −
/// 3)) + (b² Sxx + c² Syy) / m⁴`: the variance of the mean of `m` independent
/// values of the residuals' spread (an edge, a highlight, temporal noise stay in
/// the residuals; stratification only lowers their error; from
/// [`BLOCK_POSITIONS`] on, the residuals' [`block_variance`] instead, which sees
/// what stratification gains at an edge), plus the stratified
/// positions' error on the plane itself, which they integrate almost exactly (the
/// far pairs count a gradient across the pixel as noise: on `door_swing` at `E =
/// 0.016`, over 8 seeds, the pixels whose estimate they made had ~25× the
/// variance measured between the seeds). Below that, `V_pair = Σ_i (r_2i −
/// r_2i+1)² / m²` over the stream's aligned pairs, of the values less the
/// neighbourhood's plane (slopes `b`, `c` of `gradient`, [`Neighbourhood`]): `r_j =
/// v_j − b x_j − c y_j`, plus that plane's `(b² Sxx + c² Syy) / m⁴`; without a
/// gradient, the bare values' pairs. Both estimate the variance of the stratified
/// mean from above (tests: within 1.0–3.1× for edges, a disc's rim, noise and a
/// gradient; the pairs with the neighbourhood's plane out 1.0–7.2× at 2–4
/// positions, bare 2.4–47×, 5–5000× at 8–32). Taking the plane out matters most
/// where most pixels stop, at the first pair: a motion-blurred edge or shading
/// is a gradient across the pixel, which the bare pair counts as noise (on
/// `door_swing`, estimated RMSE 2.6× the measured one at `E = 0.008` with the bare
/// pairs, 1.3× with the plane out).
pub(crate) fn spatial_variance(points: &[(f64, f64)], values: &[Rgb], gradient: Option<([f64; 3], [f64; 3])>) -> Option<Rgb> {
    let m = values.len() as f32;
    if values.len() >= PLANE_POSITIONS {
        if let Some(f) = fit_plane(points, values) {
            let (r, plane) = f.terms(points, values);
            let blocks = block_variance(&f.residuals(points, values));
            return Some(blocks.unwrap_or(r / (m * (m - 3.0))) + plane);
        }
    }
    let Some((b, c)) = gradient else { return pair_sum(values.iter().copied()).map(|v| v / (m * m)) };
    // The neighbourhood's plane taken out of the values: what is left of the pairs'
    // differences is what varies across the pixel beyond it.
    let (x0, y0) = points.first().copied().unwrap_or_default();
    let off = values.iter().zip(points).map(|(v, &(x, y))| {
        Rgb::from_array(std::array::from_fn(|k| (v[k] as f64 - b[k] * (x - x0) - c[k] * (y - y0)) as f32))
    });
    let plane = Rgb::from_array(std::array::from_fn(|k| stratified_plane_variance(points, b[k], c[k]) as f32));
    pair_sum(off).map(|v| v / (m * m) + plane)
}

/// The fewest positions whose spatial estimate also reads the spread between
/// aligned blocks of them ([`block_variance`]).
const BLOCK_POSITIONS: usize = 16;

/// The spread between the means of `k` aligned blocks of the pixel's `m`
/// positions (stream indices `[i m/k, (i + 1) m/k)`; `k` = 4 below 64 positions,
/// else 8), `Σ (B_i − B̄)² / (k (k − 1))`: the variance of the mean of `k`
/// independent blocks. Each aligned block of the stream is itself a stratified
/// set of the pixel (a (0, 2)-net: the index scramble maps aligned blocks onto
/// aligned blocks of the Sobol sequence), so what the spread sees is the error of
/// stratified positions, not of independent ones — an edge across the pixel
/// costs a stratified mean far less than its share of the values' spread (an
/// edge square to the pixel's axes, which every stratum of one axis resolves,
/// the least). The full set is better stratified than its blocks, so the spread
/// bounds its variance from above up to the blocks' noise (`k − 1` degrees of
/// freedom). `None` below [`BLOCK_POSITIONS`] or for a count that is not a
/// power of two (blocks not aligned).
fn block_variance(values: &[Rgb]) -> Option<Rgb> {
    let m = values.len();
    if m < BLOCK_POSITIONS || !m.is_power_of_two() {
        return None;
    }
    let k = if m >= 64 { 8 } else { 4 };
    let size = m / k;
    let means: Vec<Rgb> = values.chunks_exact(size).map(|c| c.iter().fold(Rgb::ZERO, |a, &v| a + v) / size as f32).collect();
    let mean = means.iter().fold(Rgb::ZERO, |a, &b| a + b) / k as f32;
    let spread = means.iter().fold(Rgb::ZERO, |a, &b| a + (b - mean) * (b - mean));
    Some(spread / (k * (k - 1)) as f32)
}

/// Per channel, the least-squares plane `a + b x + c y` through `values` at
/// `points`: the sum of squared residuals, and the variance of a stratified
/// mean of that plane over the points, `(b² Sxx + c² Syy) / m⁴` (each axis
/// stratified into `m` intervals, whose jitter leaves `b²/(12 m³)` per unit of
/// extent squared; `Sxx/m` is the points' extent squared over 12). `None` for
/// fewer than four points or points that do not determine a plane (all on one
/// line).
/// ([`spatial_variance`] takes the same pair from its one [`Plane`].)
#[cfg(test)]
pub(crate) fn plane_fit(points: &[(f64, f64)], values: &[Rgb]) -> Option<(Rgb, Rgb)> {
    if points.len().min(values.len()) < 4 {
        return None;
    }
    fit_plane(points, values).map(|f| f.terms(points, values))
}

/// The least-squares plane `mean + b (x − cx) + c (y − cy)` through `values` at
/// `points`, per channel.
struct Plane {
    cx: f64,
    cy: f64,
    /// The points' `Σ (x − cx)²`, `Σ (y − cy)²`, and their count.
    sxx: f64,
    syy: f64,
    m: usize,
    mean: [f64; 3],
    b: [f64; 3],
    c: [f64; 3],
}

impl Plane {
    /// For the points and values it was fitted to: the sum of
    /// squared residuals and the stratified mean's variance on the plane.
    fn terms(&self, points: &[(f64, f64)], values: &[Rgb]) -> (Rgb, Rgb) {
        let (mut out, mut plane) = ([0f32; 3], [0f32; 3]);
        for (c, (o, pv)) in out.iter_mut().zip(&mut plane).enumerate() {
            let (b, g) = (self.b[c], self.c[c]);
            let sum: f64 = points
                .iter()
                .zip(values)
                .map(|(&(x, y), v)| (v[c] as f64 - self.mean[c] - b * (x - self.cx) - g * (y - self.cy)).powi(2))
                .sum();
            *o = sum as f32;
            *pv = plane_variance(b, g, self.sxx, self.syy, self.m) as f32;
        }
        (Rgb::from_array(out), Rgb::from_array(plane))
    }

    /// What is left of `values` at `points` off the plane.
    fn residuals(&self, points: &[(f64, f64)], values: &[Rgb]) -> Vec<Rgb> {
        let off = |v: &Rgb, x: f64, y: f64, c: usize| (v[c] as f64 - self.mean[c] - self.b[c] * (x - self.cx) - self.c[c] * (y - self.cy)) as f32;
        points.iter().zip(values).map(|(&(x, y), v)| Rgb::new(off(v, x, y, 0), off(v, x, y, 1), off(v, x, y, 2))).collect()
    }
}

/// [`Plane`] through at least three points that do not lie on one line, else `None`.
fn fit_plane(points: &[(f64, f64)], values: &[Rgb]) -> Option<Plane> {
    let m = points.len().min(values.len());
    if m < 3 {
        return None;
    }
    let (points, values) = (&points[..m], &values[..m]);
    let (cx, cy, sxx, sxy, syy) = moments(points);
    let det = sxx * syy - sxy * sxy;
    if !(det > 1e-9 * sxx * syy) {
        return None;
    }
    let (mut mean, mut b, mut g) = ([0f64; 3], [0f64; 3], [0f64; 3]);
    for c in 0..3 {
        mean[c] = values.iter().map(|v| v[c] as f64).sum::<f64>() / m as f64;
        let (mut sxv, mut syv) = (0.0, 0.0);
        for (&(x, y), v) in points.iter().zip(values) {
            let dv = v[c] as f64 - mean[c];
            sxv += (x - cx) * dv;
            syv += (y - cy) * dv;
        }
        b[c] = (syy * sxv - sxy * syv) / det;
        g[c] = (sxx * syv - sxy * sxv) / det;
    }
    Some(Plane { cx, cy, sxx, syy, m, mean, b, c: g })
}

/// `(b² Sxx + c² Syy) / m⁴` over `points`: the variance of the stratified mean of
/// the plane of slopes `b`, `c` over them (see [`Plane::terms`]); 0 without points.
fn stratified_plane_variance(points: &[(f64, f64)], b: f64, c: f64) -> f64 {
    if points.is_empty() {
        return 0.0;
    }
    let (_, _, sxx, _, syy) = moments(points);
    plane_variance(b, c, sxx, syy, points.len())
}

/// `(b² Sxx + c² Syy) / m⁴` from the centred moments of `m` points.
fn plane_variance(b: f64, c: f64, sxx: f64, syy: f64, m: usize) -> f64 {
    (b * b * sxx + c * c * syy) / (m as f64).powi(4)
}

/// The centroid `(cx, cy)` of `points` (not empty) and their centred moments
/// `Σ (x − cx)²`, `Σ (x − cx)(y − cy)`, `Σ (y − cy)²`.
fn moments(points: &[(f64, f64)]) -> (f64, f64, f64, f64, f64) {
    let m = points.len() as f64;
    let (sx, sy) = points.iter().fold((0.0, 0.0), |a, p| (a.0 + p.0, a.1 + p.1));
    let (cx, cy) = (sx / m, sy / m);
    let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
    for &(x, y) in points {
        let (dx, dy) = (x - cx, y - cy);
        sxx += dx * dx;
        sxy += dx * dy;
        syy += dy * dy;
    }
    (cx, cy, sxx, sxy, syy)
}

/// The missed-edge floor of a pixel whose positions have `values` and whose
/// estimate so far is `v`: an edge (a shadow, a texture, a spot's rim) that
/// cuts off part of the pixel can lie between all its positions, so that they
/// agree and their pairs see nothing, while the pixel beside it differs.
/// Per channel, the largest difference to a neighbour's initial mean beyond
/// what the pixel's own spread (twice its range: a smooth gradient) and three
/// standard errors of both explain is taken for the contrast `Δ` of an edge
/// that crosses the pixel but misses its positions, whose error is then that of
/// the sliver they miss: the floor is [`C_MISS`]` · Δ² / m² · (2/m)^`[`EVIDENCE`]
/// (the second factor: the more positions have missed it, the likelier the edge
/// lies in the neighbour). Where the positions find the edge their range takes it
/// up and the floor goes; where it lies in the neighbour only, the floor falls with
/// `m` like the error of a missed sliver would. Reads only the pixel's and its
/// neighbours' own samples.
pub(crate) fn edge_floor(values: &[Rgb], v: Rgb, neighbours: &[Summary]) -> Rgb {
    let Some(&first) = values.first() else { return Rgb::ZERO };
    let m = values.len() as f32;
    let (lo, hi) = values.iter().fold((first, first), |(lo, hi), &x| (lo.min(x), hi.max(x)));
    let mean = values.iter().fold(Rgb::ZERO, |a, &x| a + x) / m;
    let delta = neighbours.iter().fold(Rgb::ZERO, |d, q| {
        let explained = (hi - lo) * 2.0 + ((v + q.variance).max(Rgb::ZERO)).powf(0.5) * 3.0;
        d.max(((mean - q.mean).abs() - explained).max(Rgb::ZERO))
    });
    delta * delta * (C_MISS as f32 / (m * m) * (MIN_POSITIONS as f32 / m).min(1.0).powf(EVIDENCE))
}

fn evaluations(positions: &[Position]) -> u64 {
    positions.iter().flat_map(|p| &p.strata).map(|st| st.evaluations.map_or(st.samples.len() as u64, u64::from)).sum()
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

    #[test]
    fn plane_residuals_vanish_on_a_plane_and_measure_what_is_off_it() {
        let pts = [(0.1, 0.2), (0.9, 0.15), (0.4, 0.7), (0.8, 0.95), (0.3, 0.45)];
        let plane: Vec<Rgb> = pts.iter().map(|&(x, y)| Rgb::new(0.3, 1.0, -2.0) + Rgb::new(0.2, -3.0, 0.0) * x as f32 + Rgb::new(-0.5, 4.0, 1.0) * y as f32).collect();
        let (r, _) = plane_fit(&pts, &plane).expect("a plane");
        assert!(r.max_element() < 1e-10, "{r}");
        // The corners of a square with x·y: the plane leaves ±1/4 at each corner.
        let square = [(0.0, 0.0), (1.0, 0.0), (0.0, 1.0), (1.0, 1.0)];
        let xy: Vec<Rgb> = square.iter().map(|&(x, y)| Rgb::splat((x * y) as f32)).collect();
        let (r, plane) = plane_fit(&square, &xy).expect("a plane");
        assert!((r - Rgb::splat(0.25)).abs().max_element() < 1e-7, "{r}");
        // Its plane is x/2 + y/2 − 1/4 (Sxx = Syy = 1): (1/4 + 1/4) / 4⁴.
        assert!((plane - Rgb::splat(0.5 / 256.0)).abs().max_element() < 1e-9, "{plane}");
        // Points on one line determine no plane; three points leave nothing over.
        let line = [(0.0, 0.0), (0.5, 0.5), (0.25, 0.25), (1.0, 1.0)];
        assert!(plane_fit(&line, &xy).is_none());
        assert!(plane_fit(&square[..3], &xy[..3]).is_none());
    }

    /// A value over the pixel `[0, 1)²` at `(x, y)`, with a uniform `u` for noise.
    type Field = Box<dyn Fn(f64, f64, f64) -> f32>;

    /// The simulations' fields: a slanted edge, a disc's rim, noise over a ramp, a ramp.
    fn fields() -> [Field; 4] {
        [
            Box::new(|x, y, _| if 0.8 * x + 0.6 * y > 0.55 { 1.0 } else { 0.1 }),
            Box::new(|x, y, _| if (x - 1.1).powi(2) + (y - 0.4).powi(2) < 0.5 { 0.9 } else { 0.0 }),
            Box::new(|x, y, u| (0.5 + 0.3 * x - 0.2 * y + 0.2 * (u - 0.5)) as f32),
            Box::new(|x, y, _| (0.2 + 0.5 * x + 0.3 * y) as f32),
        ]
    }

    /// The spatial estimate over replicas of a pixel's stratified positions (its
    /// stream under other seeds): at least the variance of their mean, and within
    /// a small factor of it, for an edge, a disc's rim and independent (temporal)
    /// noise over a gradient, and a gradient alone, which is not counted as noise
    /// (the pairs count it: their estimate is 160–5400× the variance there); from
    /// 16 positions on with the aligned blocks' spread (1.0–3.7×, against 1.0–6.5×
    /// for the residuals as if independent, and 1.8–2.7× against 18–40× for an
    /// edge square to the axes from 32 on).
    #[test]
    fn the_spatial_estimate_bounds_a_stratified_mean() {
        let [edge, rim, noisy, ramp] = fields();
        let square: Field = Box::new(|x, _, _| if x > 0.37 { 0.9 } else { 0.2 });
        let cases: [(&str, Field, f64, f64); 5] =
            [("edge", edge, 0.9, 8.0), ("rim", rim, 0.9, 8.0), ("noisy ramp", noisy, 0.9, 2.0), ("ramp", ramp, 0.9, 4.0), ("square edge", square, 0.9, 8.0)];
        for (name, f, least, most) in cases {
            for m in [8u32, 16, 32, 64, 128] {
                let reps = 4000u64;
                let (mut sum, mut sum2, mut est, mut pairs, mut indep) = (0.0, 0.0, 0.0, 0.0, 0.0);
                for r in 0..reps {
                    let stream = PixelStream::new(r, 3, 5, 1);
                    let pts: Vec<(f64, f64)> = (0..m).map(|j| (stream.sobol_f64(j, 0), stream.sobol_f64(j, 1))).collect();
                    let vals: Vec<Rgb> = pts.iter().enumerate().map(|(j, &(x, y))| Rgb::splat(f(x, y, stream.uniform(j as u32, 7, 0)))).collect();
                    let mean = vals.iter().map(|v| v.x as f64).sum::<f64>() / m as f64;
                    sum += mean;
                    sum2 += mean * mean;
                    est += spatial_variance(&pts, &vals, None).expect("an estimate").x as f64;
                    let (r, plane) = plane_fit(&pts, &vals).expect("a plane");
                    indep += (r.x / (m * (m - 3)) as f32 + plane.x) as f64;
                    pairs += pair_sum(vals.iter().copied()).expect("pairs").x as f64 / (m * m) as f64;
                }
                let var = sum2 / reps as f64 - (sum / reps as f64).powi(2);
                let (est, pairs) = (est / reps as f64, pairs / reps as f64);
                let indep = indep / reps as f64;
                // An edge square to the axes: every stratum of one axis resolves it, which the
                // residuals of independent positions cannot see (18–40× the variance); the
                // aligned blocks see it from 32 positions on (4 blocks of 4 do not).
                let most = if name == "square edge" && m < 32 { 24.0 } else { most };
                assert!(est >= least * var && est <= most * var, "{name}, m {m}: estimate {est:.3e} vs variance {var:.3e}");
                if name == "square edge" && m >= 32 {
                    assert!(est < 0.2 * indep, "{name}, m {m}: blocks {est:.3e}, independent {indep:.3e}, variance {var:.3e}");
                }
                if name == "ramp" {
                    assert!(est < 0.05 * pairs, "{name}, m {m}: estimate {est:.3e}, variance {var:.3e}, pairs {pairs:.3e}");
                }
            }
        }
    }

    /// With fewer positions than a plane needs, the gradient of the neighbourhood's
    /// initial means is taken out of the pairs: over replicas of a 3 × 3 block of
    /// pixels (each its own stream of 2 or 4 positions), the centre's estimate is
    /// at least the variance of its mean and within a small factor of it for an
    /// edge, a disc's rim and noise over a gradient, and a gradient alone no
    /// longer counts as noise (the bare pairs: 8–47× the variance there).
    #[test]
    fn the_neighbourhood_gradient_keeps_a_ramp_out_of_the_pairs() {
        let [edge, rim, noisy, ramp] = fields();
        let bend: Field = Box::new(|x, y, _| (0.2 + 0.5 * x * x + 0.3 * y) as f32);
        let cases: [(&str, Field, f64, f64); 5] =
            [("edge", edge, 0.9, 12.0), ("rim", rim, 0.9, 12.0), ("noisy ramp", noisy, 0.9, 3.0), ("ramp", ramp, 0.9, 2.0), ("bend", bend, 0.9, 4.0)];
        for (name, f, least, most) in cases {
            for m in [2u32, 4] {
                let reps = 4000u64;
                let (mut sum, mut sum2, mut est, mut pairs) = (0.0, 0.0, 0.0, 0.0);
                for r in 0..reps {
                    // Pixel (dx, dy) of the block covers [dx, dx + 1) × [dy, dy + 1).
                    let pixel = |dx: i32, dy: i32| {
                        let stream = PixelStream::new(r, (10 + dx) as u32, (20 + dy) as u32, 1);
                        let pts: Vec<(f64, f64)> = (0..m).map(|j| (dx as f64 + stream.sobol_f64(j, 0), dy as f64 + stream.sobol_f64(j, 1))).collect();
                        let vals: Vec<Rgb> = pts.iter().enumerate().map(|(j, &(x, y))| Rgb::splat(f(x, y, stream.uniform(j as u32, 7, 0)))).collect();
                        (pts, vals)
                    };
                    let block: Vec<(i32, i32, Summary)> = (-1..=1)
                        .flat_map(|dy| (-1..=1).map(move |dx| (dx, dy)))
                        .map(|(dx, dy)| {
                            let (_, vals) = pixel(dx, dy);
                            let mean = vals.iter().fold(Rgb::ZERO, |a, &v| a + v) / m as f32;
                            (dx, dy, Summary { mean, variance: Rgb::ZERO })
                        })
                        .collect();
                    let (pts, vals) = pixel(0, 0);
                    let mean = vals.iter().map(|v| v.x as f64).sum::<f64>() / m as f64;
                    sum += mean;
                    sum2 += mean * mean;
                    let around = Neighbourhood::new(&block);
                    assert!(around.gradient.is_some() && around.around.len() == 8);
                    est += spatial_variance(&pts, &vals, around.gradient).expect("an estimate").x as f64;
                    pairs += spatial_variance(&pts, &vals, None).expect("pairs").x as f64;
                }
                let var = sum2 / reps as f64 - (sum / reps as f64).powi(2);
                let (est, pairs) = (est / reps as f64, pairs / reps as f64);
                eprintln!("{name}, m {m}: estimate/variance {:.2}, pairs/variance {:.2}", est / var, pairs / var);
                assert!(est >= least * var && est <= most * var, "{name}, m {m}: estimate {est:.3e} vs variance {var:.3e}");
                if name == "ramp" {
                    assert!(est < 0.3 * pairs, "{name}, m {m}: estimate {est:.3e}, variance {var:.3e}, pairs {pairs:.3e}");
                }
            }
        }
    }

    /// The area of the unit square where `n · p > c` (the square clipped by the
    /// half-plane, shoelace formula).
    fn square_area_above(n: (f64, f64), c: f64) -> f64 {
        let sq = [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)];
        let side = |p: (f64, f64)| n.0 * p.0 + n.1 * p.1 - c;
        let mut poly = Vec::new();
        for i in 0..4 {
            let (a, b) = (sq[i], sq[(i + 1) % 4]);
            let (sa, sb) = (side(a), side(b));
            if sa > 0.0 {
                poly.push(a);
            }
            if (sa > 0.0) != (sb > 0.0) {
                let t = sa / (sa - sb);
                poly.push((a.0 + t * (b.0 - a.0), a.1 + t * (b.1 - a.1)));
            }
        }
        let k = poly.len();
        (0..k).map(|i| poly[i].0 * poly[(i + 1) % k].1 - poly[(i + 1) % k].0 * poly[i].1).sum::<f64>().abs() / 2.0
    }

    /// The missed-edge floor bounds the error of a sliver that a straight edge
    /// cuts off a pixel while all its stratified positions lie on the other side:
    /// over random lines through the pixel and the stream's positions under many
    /// seeds, `E[f² | missed]` of the sliver's area fraction `f` is below
    /// `C_MISS / m²` (and not far below: within 10×).
    #[test]
    fn the_missed_edge_floor_bounds_a_missed_sliver() {
        let area = square_area_above;
        for m in [4u32, 8, 16, 32, 64, 128] {
            let (mut missed, mut f2) = (0u32, 0.0);
            for r in 0..20_000u64 {
                let stream = PixelStream::new(r, 7, 1, 2);
                let theta = stream.uniform(0, 0, 1) * std::f64::consts::TAU;
                let n = (theta.cos(), theta.sin());
                // An offset between the square's extremes along n: the line crosses it.
                let corners = [0.0, n.0, n.1, n.0 + n.1];
                let (lo, hi) = corners.iter().fold((f64::MAX, f64::MIN), |(l, h), &x| (l.min(x), h.max(x)));
                let c = lo + (hi - lo) * stream.uniform(0, 1, 1);
                let above = (0..m).filter(|&j| n.0 * stream.sobol_f64(j, 0) + n.1 * stream.sobol_f64(j, 1) > c).count() as u32;
                if above == 0 || above == m {
                    let f = if above == 0 { area(n, c) } else { 1.0 - area(n, c) };
                    missed += 1;
                    f2 += f * f;
                }
            }
            let scaled = f2 / missed.max(1) as f64 * (m * m) as f64;
            assert!(missed > 100 && (0.1 * C_MISS..=C_MISS).contains(&scaled), "m {m}: E[f² | missed] m² = {scaled:.3} over {missed} misses");
        }
    }

    /// The missed-edge floor against what it sees: over random lines across a pixel
    /// and its right neighbour where all `m` positions of the pixel lie on one side
    /// and both initial positions of the neighbour on the other, the pixel's share of
    /// the other side `f` has `E[f²] m² / (2/m)^EVIDENCE` below `C_MISS` at every `m`
    /// and within 10× of it (0.13–0.18 from 2 to 128 positions: the floor's margin,
    /// about 3).
    #[test]
    fn the_missed_edge_floor_bounds_what_the_neighbour_shows() {
        for m in [2u32, 4, 8, 16, 32, 64, 128] {
            let (mut seen, mut f2) = (0u32, 0.0);
            for r in 0..40_000u64 {
                let stream = PixelStream::new(r, 7, 1, 2);
                let theta = stream.uniform(0, 0, 1) * std::f64::consts::TAU;
                let n = (theta.cos(), theta.sin());
                // An offset between the extremes of [0, 2) × [0, 1) along n.
                let corners = [0.0, 2.0 * n.0, n.1, 2.0 * n.0 + n.1];
                let (lo, hi) = corners.iter().fold((f64::MAX, f64::MIN), |(l, h), &x| (l.min(x), h.max(x)));
                let c = lo + (hi - lo) * stream.uniform(0, 1, 1);
                let side = |x: f64, y: f64| n.0 * x + n.1 * y > c;
                let neighbour = PixelStream::new(r, 8, 1, 2);
                let own: Vec<bool> = (0..m).map(|j| side(stream.sobol_f64(j, 0), stream.sobol_f64(j, 1))).collect();
                let theirs: Vec<bool> = (0..MIN_POSITIONS).map(|j| side(1.0 + neighbour.sobol_f64(j, 0), neighbour.sobol_f64(j, 1))).collect();
                let agree = |v: &[bool]| v.iter().all(|&b| b == v[0]);
                if agree(&own) && agree(&theirs) && own[0] != theirs[0] {
                    // The pixel's area on the neighbour's side.
                    let above = square_area_above(n, c);
                    let f = if own[0] { 1.0 - above } else { above };
                    seen += 1;
                    f2 += f * f;
                }
            }
            let scaled = f2 / seen.max(1) as f64 * (m * m) as f64 / (MIN_POSITIONS as f64 / m as f64).powf(EVIDENCE as f64);
            assert!(seen > 1000 && (0.1 * C_MISS..=C_MISS).contains(&scaled), "m {m}: E[f²] m² / (2/m)^{EVIDENCE} = {scaled:.3} over {seen}");
        }
    }

    /// The missed-edge floor: nothing where the neighbours agree within noise or a
    /// smooth gradient the pixel's own spread shows; `C_MISS · Δ² / m²` for the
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
        let evidence = |m: f64| (MIN_POSITIONS as f64 / m).powf(EVIDENCE as f64);
        let want = (C_MISS * 1.6f64.powi(2) / 16.0 * evidence(4.0)) as f32;
        assert!((f.x - want).abs() < 1e-5 * want && f.x == f.y && f.y == f.z, "{f} against {want}");
        // Per channel, and falling as m^2.4 while the positions still agree.
        let f8 = edge_floor(&[r(0.1); 8], r(0.0), &[Summary { mean: Rgb::new(1.7, 0.1, 0.1), variance: Rgb::ZERO }]);
        let want8 = (C_MISS * 1.6f64.powi(2) / 64.0 * evidence(8.0)) as f32;
        assert!((f8.x - want8).abs() < 1e-5 * want8 && f8.y < 1e-12 && f8.z < 1e-12, "{f8} against {want8}");
        // At the first pair, no evidence yet: the sliver's floor alone.
        let f2 = edge_floor(&[r(0.1); 2], r(0.0), &[nb(1.7, 0.0)]);
        assert!((f2.x as f64 - C_MISS * 1.6f64.powi(2) / 4.0).abs() < 1e-5, "{f2}");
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
                let st = Strata { object: 0, tau: 1.0, constant: false, samples, evaluations: None };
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
