//! The adaptive decisions of the analytic method (§5.2–5.3, Mitchell 1987), pure
//! functions of what the initial passes found: the visibility contrast per object
//! and smooth patch, the shading contrast in space and in time, and the temporal
//! refinement that completes a position's strata. [`super::analytic`] drives them.

use crate::scene::Rgb;

/// One object's shading at one position: its contribution `(τ_l/N_l) Σ_k L_l(t_k)`
/// from `n = N_l` samples, and the range of its coverage-weighted samples
/// `τ_l L_l(t_k)`, per channel.
#[derive(Debug, Clone, Copy)]
pub(super) struct Contribution {
    pub(super) object: u32,
    pub(super) value: Rgb,
    pub(super) n: u32,
    pub(super) lo: Rgb,
    pub(super) hi: Rgb,
}

/// What the shading contrast of a pixel asks for.
#[derive(Debug, PartialEq)]
pub(super) enum ShadingRefine {
    None,
    /// The objects whose shading varies in time only: more temporal samples at
    /// the pixel's own visibility positions, for these objects.
    Temporal(Vec<u32>),
    /// Shading varies in space: extra spatial positions borrowing visibility.
    Spatial,
}

/// The new samples of a temporal refinement, as visible measures in `[0, τ)`:
/// each of the `n` strata `[k, k + 1)·τ/n` is split into `r` sub-strata; its
/// initial sample, at jitter `first(k)` in `[0, 1)`, already lies in sub-stratum
/// `⌊first(k)·r⌋`, and every other sub-stratum `j` takes one sample at jitter
/// `u(k, j)` inside it. With the initial samples that is one sample in each of
/// the `n·r` sub-strata: a stratified set, each sample uniform in its cell
/// (given that the initial jitter is uniform over whole sub-strata). `first =
/// None`: no initial sample to keep, every sub-stratum takes a new one.
pub fn completion_measures(n: u32, r: u32, tau: f64, first: Option<&dyn Fn(u32) -> f64>, u: impl Fn(u32, u32) -> f64) -> Vec<f64> {
    let mut out = Vec::with_capacity((n * r) as usize);
    for k in 0..n {
        let taken = first.map(|f| ((f(k) * r as f64) as u32).min(r.saturating_sub(1)));
        for j in (0..r).filter(|&j| Some(j) != taken) {
            out.push((k as f64 + (j as f64 + u(k, j)) / r as f64) / n as f64 * tau);
        }
    }
    out
}

/// The split `r ≥ 2` of every temporal stratum in a temporal refinement: the
/// nearest to `adaptive / samples`.
pub fn temporal_split(samples: u32, adaptive: u32) -> u32 {
    ((adaptive as f64 / samples.max(1) as f64).round() as u32).max(2)
}

/// Mitchell's contrast `(max − min)/(max + min)`; 0 when both are 0.
fn contrast(min: f32, max: f32) -> f32 {
    if max + min > 0.0 {
        (max - min) / (max + min)
    } else {
        0.0
    }
}

fn exceeds(c: f32, threshold: f32) -> bool {
    threshold <= 0.0 || c > threshold
}

/// Visibility contrast over the positions of a pixel neighbourhood: whether the
/// visible time `τ` of any object varies beyond `threshold` — taken per object
/// and smooth patch (`patch_tau` of each position), which also sees a visible
/// face of the object giving way to another of its faces. (The per-object
/// contrast cannot exceed the largest per-patch one: `τ_l` is the sum of its
/// patches' and Mitchell's contrast of a sum is at most the largest of its
/// terms', so this refines wherever the paper's per-object test does.)
pub(super) fn visibility_refine(positions: &[&[(u64, f32)]], threshold: f32) -> bool {
    if threshold <= 0.0 {
        return true;
    }
    let mut keys: Vec<u64> = positions
        .iter()
        .flat_map(|p| p.iter().map(|o| o.0))
        .collect();
    keys.sort_unstable();
    keys.dedup();
    keys.iter().any(|&key| {
        let (mut lo, mut hi) = (f32::INFINITY, f32::NEG_INFINITY);
        for p in positions {
            let tau = p
                .binary_search_by_key(&key, |e| e.0)
                .map_or(0.0, |i| p[i].1);
            lo = lo.min(tau);
            hi = hi.max(tau);
        }
        exceeds(contrast(lo, hi), threshold)
    })
}

/// Shading contrast over a neighbourhood (the positions of a pixel and its 8
/// neighbours), per object and channel, Mitchell's `(max − min)/(max + min)`; a
/// position that does not see the object counts as 0.
///
/// * **Spatial**: over the positions' contributions `(τ_l/N_l) Σ_k L_l(t_k)` (the
///   paper's §5.3 measure). Exceeded for any object: extra spatial positions.
/// * **Temporal**: over the positions' individual coverage-weighted samples
///   `τ_l L_l(t_k)`, which also sees shading that changes in time at a position
///   (a texture edge or a shadow crossing it during the shutter) and that the
///   averaged contributions hide. Exceeded (spatial not, or spatial refinement
///   off: `spatial = false`): more temporal samples for those objects at the
///   pixel's own visibility positions. (A position's contribution is the mean of
///   its samples, so the temporal contrast is never below the spatial one.)
pub(super) fn shading_refine(
    contribs: &[&Vec<Contribution>],
    thresholds: [f32; 3],
    spatial: bool,
) -> ShadingRefine {
    if spatial && thresholds.iter().all(|&t| t <= 0.0) {
        return ShadingRefine::Spatial;
    }
    let mut objects: Vec<u32> = contribs
        .iter()
        .flat_map(|c| c.iter().map(|o| o.object))
        .collect();
    objects.sort_unstable();
    objects.dedup();
    let mut temporal = Vec::new();
    for &obj in &objects {
        let inf = Rgb::splat(f32::INFINITY);
        let (mut lo, mut hi, mut vlo, mut vhi) = (inf, -inf, inf, -inf);
        for c in contribs {
            match c.iter().find(|o| o.object == obj) {
                Some(o) => {
                    lo = lo.min(o.lo);
                    hi = hi.max(o.hi);
                    vlo = vlo.min(o.value);
                    vhi = vhi.max(o.value);
                }
                None => {
                    lo = lo.min(Rgb::ZERO);
                    vlo = vlo.min(Rgb::ZERO);
                }
            }
        }
        if spatial && exceeds_rgb(vlo, vhi, thresholds) {
            return ShadingRefine::Spatial;
        }
        if exceeds_rgb(lo, hi, thresholds) {
            temporal.push(obj);
        }
    }
    if temporal.is_empty() {
        ShadingRefine::None
    } else {
        ShadingRefine::Temporal(temporal)
    }
}

/// Whether Mitchell's contrast of `[lo, hi]` exceeds `thresholds` in any channel.
fn exceeds_rgb(lo: Rgb, hi: Rgb, thresholds: [f32; 3]) -> bool {
    (0..3).any(|ch| exceeds(contrast(lo[ch], hi[ch]), thresholds[ch]))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_temporal_refinement_fills_every_other_sub_stratum() {
        // Pseudo-random jitters; every (n, r) and every place of the initial sample.
        let hash = |a: u32, b: u32| {
            ((a.wrapping_mul(2654435761) ^ b.wrapping_mul(40503)) % 1000) as f64 / 1000.0
        };
        for n in 1..6u32 {
            for r in 2..7u32 {
                let tau = 0.625;
                let first = |k: u32| hash(k, n * 7 + r);
                let new = completion_measures(n, r, tau, Some(&first), |k, j| hash(k * 31 + j, r));
                assert_eq!(new.len(), (n * (r - 1)) as usize);
                let mut all: Vec<f64> = (0..n)
                    .map(|k| (k as f64 + first(k)) / n as f64 * tau)
                    .collect();
                all.extend(&new);
                // One sample in each of the n·r cells.
                let mut cells: Vec<u32> = all
                    .iter()
                    .map(|&m| (m / tau * (n * r) as f64).floor() as u32)
                    .collect();
                cells.sort_unstable();
                assert_eq!(cells, (0..n * r).collect::<Vec<_>>(), "n {n}, r {r}");
                // Nothing kept: every cell takes a new sample.
                let fresh = completion_measures(n, r, tau, None, |k, j| hash(k * 31 + j, r));
                let mut cells: Vec<u32> = fresh.iter().map(|&m| (m / tau * (n * r) as f64).floor() as u32).collect();
                cells.sort_unstable();
                assert_eq!(cells, (0..n * r).collect::<Vec<_>>(), "n {n}, r {r}, fresh");
            }
        }
    }

    #[test]
    fn temporal_split_rounds_to_a_multiple_of_at_least_two() {
        assert_eq!(temporal_split(8, 32), 4);
        assert_eq!(temporal_split(6, 24), 4);
        assert_eq!(temporal_split(6, 20), 3);
        assert_eq!(temporal_split(8, 1), 2);
        assert_eq!(temporal_split(0, 5), 5);
    }
}
