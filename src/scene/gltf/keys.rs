//! How many uniform motion keys a node needs over a time interval.
//!
//! staa's motion model (DESIGN.md §1) moves every vertex linearly in render space
//! between `K + 1` uniform keys: the chord of each segment replaces the true path.
//! This picks the smallest `K` whose chords stay within a tolerance of the true
//! motion of a few probe points of the node, measured at a dense grid of times and
//! at every keyframe time inside the interval. A rotation by `θ` per segment at
//! radius `r` leaves a chord error of `r (1 − cos(θ/2)) ≈ r θ²/8`, so large
//! rotations get many segments — the rule the scene README gives by hand for
//! `motion_segments` — and a translation that is linear between two keyframes
//! needs a key at each kink, or enough segments that the cut corners are small.
//!
//! `K` is a power of two up to [`KeyRule::max_segments`] (at most 128, Embree's 129
//! time steps): the render-space keys of an object seen by a moving camera are the
//! least common multiple of both counts, and for powers of two that is the larger
//! one, so it never exceeds the limit. A discontinuity (a `STEP` key inside the
//! interval) can never meet the tolerance and takes the maximum.

use super::*;

/// Grid samples per segment of the finest candidate `K`.
pub const SAMPLES_PER_SEGMENT: u32 = 4;

/// Most probe vertices taken per primitive of a deforming mesh.
const MAX_PROBES_PER_PRIMITIVE: usize = 64;

/// Most keyframe times inside the interval that are sampled besides the grid.
const MAX_EXTRA_TIMES: usize = 4096;

/// What [`Asset::motion_keys`] aims for.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KeyRule {
    /// Largest chord deviation allowed, relative to the size of the node: twice the
    /// largest distance of a probe from the probes' centroid (the diagonal of a rigid
    /// mesh's bounding box, whichever way it turns), the largest over the interval.
    pub tolerance: f64,
    /// Most segments (rounded down to a power of two, at most 128).
    pub max_segments: u32,
}

impl Default for KeyRule {
    fn default() -> Self {
        KeyRule { tolerance: 1e-3, max_segments: 128 }
    }
}

/// The segment count chosen for a node over an interval.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotionKeys {
    /// `K`: a power of two, `1..=max_segments`.
    pub segments: u32,
    /// Whether any probe moves at all (a still node can take a single key).
    pub moving: bool,
    /// The largest chord deviation with `segments`, relative to the node's size.
    pub deviation: f64,
}

fn largest_power_of_two(n: u32) -> u32 {
    if n <= 1 {
        1
    } else {
        1 << (31 - n.leading_zeros())
    }
}

/// The smallest power-of-two `K` meeting `rule` for probe positions sampled over an
/// interval: `uniform[j]` at the interval's fraction `j / G` (`G = uniform.len() − 1`,
/// a multiple of every candidate `K`), and `extra` at fractions of their own. Every
/// sample holds the same probes in the same order.
pub fn choose_segments(uniform: &[Vec<DVec3>], extra: &[(f64, Vec<DVec3>)], rule: &KeyRule) -> MotionKeys {
    let still = MotionKeys { segments: 1, moving: false, deviation: 0.0 };
    let Some(first) = uniform.first() else { return still };
    let g = uniform.len() as u32 - 1;
    let moving = uniform.iter().chain(extra.iter().map(|(_, p)| p)).any(|s| s != first);
    if !moving || g == 0 {
        return still;
    }
    // The node's size, the same whichever way it turns: twice the largest distance
    // of a probe from the probes' centroid, at the time where that is largest.
    let extent = |ps: &[DVec3]| -> f64 {
        if ps.is_empty() {
            return 0.0;
        }
        let c = ps.iter().copied().sum::<DVec3>() / ps.len() as f64;
        2.0 * ps.iter().map(|p| (*p - c).length()).fold(0.0, f64::max)
    };
    let mut size = uniform.iter().chain(extra.iter().map(|(_, p)| p)).map(|s| extent(s)).fold(0.0, f64::max);
    if size == 0.0 {
        // Point-like probes: relative to the extent of the motion.
        let all: Vec<DVec3> = uniform.iter().flatten().copied().collect();
        size = extent(&all);
    }
    let mut max = largest_power_of_two(rule.max_segments.clamp(1, 128));
    while g % max != 0 {
        max /= 2;
    }
    let deviation = |k: u32| -> f64 {
        let step = g / k;
        let chord = |u: f64, ps: &[DVec3]| -> f64 {
            let x = (u.clamp(0.0, 1.0) * k as f64).min(k as f64);
            let seg = (x.floor() as u32).min(k - 1);
            let t = x - seg as f64;
            let (a, b) = (&uniform[(seg * step) as usize], &uniform[((seg + 1) * step) as usize]);
            ps.iter()
                .zip(a.iter().zip(b))
                .map(|(p, (a, b))| (*p - (*a + (*b - *a) * t)).length())
                .fold(0.0, f64::max)
        };
        let grid = (0..=g).map(|j| chord(j as f64 / g as f64, &uniform[j as usize]));
        let more = extra.iter().map(|(u, ps)| chord(*u, ps));
        grid.chain(more).fold(0.0, f64::max) / size
    };
    let mut k = 1;
    loop {
        let d = deviation(k);
        if d <= rule.tolerance || k >= max {
            return MotionKeys { segments: k, moving: true, deviation: d };
        }
        k *= 2;
    }
}

impl Asset {
    /// The uniform motion segments `node` needs over glTF times `[tau0, tau1]`
    /// (seconds) to stay within `rule` (see the module docs). Probes: the corners of a
    /// rigid mesh's bounding box, up to 64 vertices per primitive of a skinned or
    /// morphing mesh (its extreme vertices first), the origin and unit axes of a node
    /// without a mesh (a camera, a light).
    pub fn motion_keys(&self, node: usize, tau0: f64, tau1: f64, rule: &KeyRule) -> crate::Result<MotionKeys> {
        if node >= self.nodes.len() {
            return Err(crate::Error::invalid_at(&self.source, None, format!("node {node} does not exist")));
        }
        if !(tau0.is_finite() && tau1.is_finite() && tau1 >= tau0) {
            return Err(crate::Error::invalid(format!("the time interval [{tau0}, {tau1}] is not an interval")));
        }
        let max = largest_power_of_two(rule.max_segments.clamp(1, 128));
        let g = max * SAMPLES_PER_SEGMENT;
        let at = |u: f64| tau0 + (tau1 - tau0) * u;

        // Every node whose motion moves this one: itself, its ancestors, and for a
        // skin its joints and theirs.
        let mut movers = Vec::new();
        let push_chain = |mut n: usize, movers: &mut Vec<usize>| loop {
            movers.push(n);
            match self.nodes[n].parent {
                Some(p) => n = p,
                None => break,
            }
        };
        push_chain(node, &mut movers);
        let mesh = self.nodes[node].mesh.and_then(|m| self.mesh(m));
        let skin = self.nodes[node].skin.and_then(|s| self.skin(s)).filter(|_| mesh.is_some());
        if let Some(s) = skin {
            for &j in &s.joints {
                push_chain(j, &mut movers);
            }
        }
        movers.sort_unstable();
        movers.dedup();
        let mut extra_times: Vec<f64> = movers
            .iter()
            .flat_map(|&n| self.tracks[n].all())
            .flat_map(|t| t.times.iter().copied())
            .filter(|&t| t > tau0 && t < tau1)
            .collect();
        extra_times.sort_by(f64::total_cmp);
        extra_times.dedup();
        if extra_times.len() > MAX_EXTRA_TIMES {
            let step = extra_times.len().div_ceil(MAX_EXTRA_TIMES);
            extra_times = extra_times.into_iter().step_by(step).collect();
        }

        let deforming = mesh.is_some() && (skin.is_some() || self.tracks[node].weights.is_some());
        let probes: Box<dyn Fn(f64) -> Vec<DVec3>> = match mesh {
            Some(mesh) if deforming => {
                let picks: Vec<Vec<usize>> = mesh.primitives.iter().map(probe_vertices).collect();
                Box::new(move |tau: f64| {
                    let world = |n: usize| self.world_at(n, tau);
                    let weights = self.weights_at(node, tau);
                    mesh.primitives
                        .iter()
                        .zip(&picks)
                        .flat_map(|(p, v)| self.vertices_at(&world, &weights, node, p, v))
                        .collect()
                })
            }
            Some(mesh) => {
                let (lo, hi) = mesh
                    .primitives
                    .iter()
                    .flat_map(|p| &p.positions)
                    .fold((DVec3::INFINITY, DVec3::NEG_INFINITY), |(lo, hi), p| (lo.min(p.as_dvec3()), hi.max(p.as_dvec3())));
                let corners: Vec<DVec3> = (0..8)
                    .map(|i| DVec3::new(if i & 1 == 0 { lo.x } else { hi.x }, if i & 2 == 0 { lo.y } else { hi.y }, if i & 4 == 0 { lo.z } else { hi.z }))
                    .collect();
                Box::new(move |tau: f64| {
                    let m = self.world_at(node, tau);
                    corners.iter().map(|&c| m.transform_point3(c)).collect()
                })
            }
            None => Box::new(move |tau: f64| {
                let m = self.world_at(node, tau);
                [DVec3::ZERO, DVec3::X, DVec3::Y, DVec3::Z].iter().map(|&c| m.transform_point3(c)).collect()
            }),
        };
        let uniform: Vec<Vec<DVec3>> = (0..=g).map(|j| probes(at(j as f64 / g as f64))).collect();
        let extra: Vec<(f64, Vec<DVec3>)> = extra_times
            .iter()
            .map(|&t| ((t - tau0) / (tau1 - tau0), probes(t)))
            .collect();
        Ok(choose_segments(&uniform, &extra, &KeyRule { max_segments: max, ..*rule }))
    }
}

/// Probe vertices of a primitive: the extreme ones along each axis, then evenly
/// spaced ones, at most [`MAX_PROBES_PER_PRIMITIVE`].
fn probe_vertices(p: &Primitive) -> Vec<usize> {
    let n = p.positions.len();
    let mut v = Vec::new();
    for axis in 0..3 {
        let key = |i: &usize| p.positions[*i][axis];
        if let Some(lo) = (0..n).min_by(|a, b| key(a).total_cmp(&key(b))) {
            v.push(lo);
        }
        if let Some(hi) = (0..n).max_by(|a, b| key(a).total_cmp(&key(b))) {
            v.push(hi);
        }
    }
    let step = n.div_ceil(MAX_PROBES_PER_PRIMITIVE - v.len().min(MAX_PROBES_PER_PRIMITIVE - 1)).max(1);
    v.extend((0..n).step_by(step));
    v.sort_unstable();
    v.dedup();
    v.truncate(MAX_PROBES_PER_PRIMITIVE);
    v
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A point on a circle of radius 1 turning by `angle` over the interval.
    fn spin(angle: f64, g: u32) -> Vec<Vec<DVec3>> {
        (0..=g)
            .map(|j| {
                let a = angle * j as f64 / g as f64;
                vec![DVec3::new(a.cos(), a.sin(), 0.0), DVec3::new(-a.cos(), -a.sin(), 0.0)]
            })
            .collect()
    }

    #[test]
    fn rotation_needs_segments_by_the_chord_rule() {
        let rule = KeyRule { tolerance: 1e-3, max_segments: 128 };
        let g = 128 * SAMPLES_PER_SEGMENT;
        for angle in [0.1f64, 0.5, 1.5, 3.0, 6.0] {
            let k = choose_segments(&spin(angle, g), &[], &rule);
            // Chord error r(1 − cos(θ/2K)) relative to the diameter 2.
            let err = |k: u32| (1.0 - (angle / (2.0 * k as f64)).cos()) / 2.0;
            assert!(k.moving);
            assert!(k.segments.is_power_of_two());
            assert!(err(k.segments) <= 1e-3 * 1.0001, "θ={angle}: K={} err {}", k.segments, err(k.segments));
            if k.segments > 1 {
                assert!(err(k.segments / 2) > 1e-3, "θ={angle}: K={} is not the smallest", k.segments);
            }
            assert!((k.deviation - err(k.segments)).abs() < 2e-4, "θ={angle}: {} vs {}", k.deviation, err(k.segments));
        }
    }

    #[test]
    fn linear_motion_and_stillness_take_one_segment() {
        let g = 16;
        let line: Vec<Vec<DVec3>> = (0..=g).map(|j| vec![DVec3::ZERO, DVec3::X * (1.0 + j as f64)]).collect();
        let k = choose_segments(&line, &[], &KeyRule { max_segments: 4, ..KeyRule::default() });
        assert_eq!((k.segments, k.moving), (1, true));
        let still = vec![vec![DVec3::ONE; 3]; (g + 1) as usize];
        assert_eq!(choose_segments(&still, &[], &KeyRule::default()), MotionKeys { segments: 1, moving: false, deviation: 0.0 });
    }

    #[test]
    fn a_jump_takes_the_maximum_and_a_kink_is_seen_between_grid_points() {
        let g = 8 * SAMPLES_PER_SEGMENT;
        let step: Vec<Vec<DVec3>> =
            (0..=g).map(|j| vec![DVec3::ZERO, DVec3::X + DVec3::Y * if j * 3 > g { 1.0 } else { 0.0 }]).collect();
        let rule = KeyRule { tolerance: 1e-3, max_segments: 8 };
        assert_eq!(choose_segments(&step, &[], &rule).segments, 8);
        // Linear on the grid but with an off-grid sample that is not on the chord.
        let line: Vec<Vec<DVec3>> = (0..=g).map(|j| vec![DVec3::ZERO, DVec3::X * (1.0 + j as f64 / g as f64)]).collect();
        let off = vec![(0.51, vec![DVec3::ZERO, DVec3::new(1.51, 0.5, 0.0)])];
        assert_eq!(choose_segments(&line, &[], &rule).segments, 1);
        assert_eq!(choose_segments(&line, &off, &rule).segments, 8);
    }

    #[test]
    fn powers_of_two() {
        assert_eq!(largest_power_of_two(0), 1);
        assert_eq!(largest_power_of_two(1), 1);
        assert_eq!(largest_power_of_two(100), 64);
        assert_eq!(largest_power_of_two(128), 128);
    }
}
