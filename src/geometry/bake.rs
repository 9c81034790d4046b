//! The one bake step from scene time to render-space keys (DESIGN.md §1).
//!
//! A scene describes motion by [`Track`](super::Track)s in scene time. Baking samples
//! each track at its own `K + 1` uniform shutter times `t_k = k / K` (`K` = the
//! object's, camera's or light's `motion_segments`; [`Shutter`] maps `t` to scene
//! time); in between, the sampled quantity is linear in `t`. When two motions with
//! different `K` meet (an object seen by a moving camera) the render-space keys are
//! the common refinement, `lcm` of the counts of what moves, and each motion is
//! evaluated on the finer keys by linear interpolation of its own samples
//! ([`refine`]): so whatever is static in the world moves identically in render
//! space, whichever object it belongs to. [`Bake`] is that refinement, shared by
//! objects and lights; [`CameraKeys`] is the camera sampled at its own keys.
//!
//! Pure math; errors are plain values for the caller to put into words.

use super::keys::MAX_TIME_STEPS;
use super::track::lerp_affine;
use glam::DAffine3;

/// Greatest common divisor (`gcd(0, b) = b`).
pub fn gcd(mut a: u32, mut b: u32) -> u32 {
    while b != 0 {
        (a, b) = (b, a % b);
    }
    a
}

/// Least common multiple of two positive numbers, `None` on overflow.
pub fn lcm(a: u32, b: u32) -> Option<u32> {
    if a == 0 || b == 0 {
        return Some(a.max(b));
    }
    (a / gcd(a, b)).checked_mul(b)
}

/// Where the key `k` of `fine` uniform segments falls among `coarse` uniform
/// segments (`coarse` divides `fine`): segment index and local parameter, computed
/// in integers so that shared keys are hit exactly (`u = 0`).
pub fn refine(k: u32, fine: u32, coarse: u32) -> (usize, f64) {
    debug_assert!(coarse > 0 && fine % coarse == 0);
    let m = fine / coarse;
    let j = k / m;
    let r = k % m;
    if j == coarse {
        // The last key.
        (j as usize, 0.0)
    } else {
        (j as usize, r as f64 / m as f64)
    }
}

/// Evaluates `samples` (K + 1 values over K uniform segments) at key `k` of `fine`.
pub fn sample_refined<T: Copy>(samples: &[T], k: u32, fine: u32, lerp: impl Fn(&T, &T, f64) -> T) -> T {
    if samples.len() == 1 {
        return samples[0];
    }
    let coarse = (samples.len() - 1) as u32;
    let (j, u) = refine(k, fine, coarse);
    if u == 0.0 {
        samples[j]
    } else {
        lerp(&samples[j], &samples[j + 1], u)
    }
}

/// Maps normalised shutter time to scene time (in frames).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Shutter {
    /// Scene time at `t = 0`.
    pub open: f64,
    /// Scene time at `t = 1`; `close >= open` (equal: no exposure).
    pub close: f64,
}

impl Shutter {
    pub fn scene_time(&self, t: f64) -> f64 {
        self.open + (self.close - self.open) * t
    }

    /// The scene times of `segments` uniform segments' keys, `t_j = j / segments`.
    pub fn key_times(&self, segments: u32) -> impl Iterator<Item = f64> + '_ {
        (0..=segments).map(move |j| self.scene_time(j as f64 / segments as f64))
    }
}

/// The camera sampled at its own uniform keys: `camera_from_world` at
/// `t_j = j / K_cam`, one entry when the camera does not move.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraKeys {
    samples: Vec<DAffine3>,
}

impl CameraKeys {
    /// From the samples at the camera's keys (`K + 1` of them); identical samples
    /// collapse to one. `None` without samples.
    pub fn new(mut samples: Vec<DAffine3>) -> Option<CameraKeys> {
        let first = *samples.first()?;
        if samples.iter().all(|m| *m == first) {
            samples.truncate(1);
        }
        Some(CameraKeys { samples })
    }

    pub fn moving(&self) -> bool {
        self.samples.len() > 1
    }

    /// The camera's own segment count (0 when static).
    pub fn segments(&self) -> u32 {
        self.samples.len() as u32 - 1
    }

    /// `camera_from_world` at key `k` of `fine` uniform keys (`segments()` divides `fine`).
    pub fn at(&self, k: u32, fine: u32) -> DAffine3 {
        sample_refined(&self.samples, k, fine, lerp_affine)
    }
}

/// Too many render-space keys: what moves, seen by a camera with its own count,
/// needs more than Embree's [`MAX_TIME_STEPS`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TooManyKeys {
    /// The thing's own segments (1 when it does not move in the world).
    pub own: u32,
    /// The camera's segments (1 when it does not move).
    pub camera: u32,
    /// The common refinement, `lcm(own, camera)` (`u32::MAX` on overflow).
    pub segments: u32,
}

impl TooManyKeys {
    /// Render-space keys it would need.
    pub fn keys(&self) -> u64 {
        self.segments as u64 + 1
    }
}

/// The render-space keys of something with its own uniform samples (an object, a
/// light) seen by the camera: `K = lcm` of the segment counts of what moves (0 when
/// nothing does), and for each render-space key where it falls among the thing's own
/// samples and the camera's.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Bake {
    /// Render-space segments `K` (0: one key).
    segments: u32,
    /// The thing's own segments when it moves in the world, else 0.
    own: u32,
}

impl Bake {
    /// The refinement of `own_segments` (when `own_moving`) and the camera's.
    pub fn new(own_segments: u32, own_moving: bool, camera: &CameraKeys) -> Result<Bake, TooManyKeys> {
        let k_own = if own_moving { own_segments } else { 1 };
        let k_cam = if camera.moving() { camera.segments() } else { 1 };
        let k = if own_moving || camera.moving() { lcm(k_own, k_cam).unwrap_or(u32::MAX) } else { 0 };
        if k as u64 + 1 > MAX_TIME_STEPS as u64 {
            return Err(TooManyKeys { own: k_own, camera: k_cam, segments: k });
        }
        Ok(Bake { segments: k, own: if own_moving { own_segments } else { 0 } })
    }

    /// Render-space segments `K` (0 when neither the thing nor the camera moves).
    pub fn segments(&self) -> u32 {
        self.segments
    }

    /// The render-space keys `0..=K`.
    pub fn keys(&self) -> std::ops::RangeInclusive<u32> {
        0..=self.segments
    }

    /// Where render-space key `key` falls among the thing's own samples: sample
    /// index and local parameter (`(0, 0)` when it does not move).
    pub fn own(&self, key: u32) -> (usize, f64) {
        if self.own == 0 {
            (0, 0.0)
        } else {
            refine(key, self.segments, self.own)
        }
    }

    /// The thing's own `samples` (one, or `own_segments + 1`) at render-space key `key`.
    pub fn own_value<T: Copy>(&self, samples: &[T], key: u32, lerp: impl Fn(&T, &T, f64) -> T) -> T {
        if self.segments == 0 {
            samples[0]
        } else {
            sample_refined(samples, key, self.segments, lerp)
        }
    }

    /// `camera_from_world` at render-space key `key`.
    pub fn camera_from_world(&self, camera: &CameraKeys, key: u32) -> DAffine3 {
        if self.segments == 0 {
            camera.samples[0]
        } else {
            camera.at(key, self.segments)
        }
    }
}

/// Collapses keys that are all identical to one (a static render-space motion).
pub fn collapse_static<T: PartialEq>(keys: &mut Vec<T>) {
    if keys.len() > 1 && keys.iter().all(|k| *k == keys[0]) {
        keys.truncate(1);
    }
}

#[cfg(test)]
mod tests {
    use super::super::track::lerp;
    use super::*;
    use glam::DVec3;
    use proptest::prelude::*;

    #[test]
    fn gcd_lcm() {
        assert_eq!(gcd(12, 18), 6);
        assert_eq!(lcm(4, 6), Some(12));
        assert_eq!(lcm(1, 32), Some(32));
        assert_eq!(lcm(32, 32), Some(32));
        assert_eq!(lcm(7, 0), Some(7));
        assert_eq!(lcm(u32::MAX, u32::MAX - 1), None);
    }

    #[test]
    fn refine_hits_shared_keys_exactly() {
        // coarse 2 inside fine 6: keys 0, 3, 6 are coarse keys 0, 1, 2.
        assert_eq!(refine(0, 6, 2), (0, 0.0));
        assert_eq!(refine(3, 6, 2), (1, 0.0));
        assert_eq!(refine(6, 6, 2), (2, 0.0));
        let (j, u) = refine(4, 6, 2);
        assert_eq!(j, 1);
        assert!((u - 1.0 / 3.0).abs() < 1e-15);
        let s = [0.0_f64, 10.0, 40.0];
        let v = sample_refined(&s, 5, 6, |a, b, u| lerp(*a, *b, u));
        assert!((v - 30.0).abs() < 1e-12);
        assert_eq!(sample_refined(&[7.0_f64], 3, 6, |a, _, _| *a), 7.0);
    }

    #[test]
    fn bake_refines_what_moves() {
        let still = CameraKeys::new(vec![DAffine3::IDENTITY; 3]).unwrap();
        assert!(!still.moving());
        let moving = CameraKeys::new(vec![DAffine3::IDENTITY, DAffine3::from_translation(DVec3::X)]).unwrap();
        // Nothing moves: one key.
        let b = Bake::new(5, false, &still).unwrap();
        assert_eq!((b.segments(), b.own(0)), (0, (0, 0.0)));
        // A still object seen by a moving camera follows the camera's keys only.
        assert_eq!(Bake::new(5, false, &moving).unwrap().segments(), 1);
        // Three object segments, a camera with two: lcm 6.
        let two = CameraKeys::new((0..3).map(|i| DAffine3::from_translation(DVec3::X * i as f64)).collect()).unwrap();
        let b = Bake::new(3, true, &two).unwrap();
        assert_eq!(b.segments(), 6);
        assert_eq!(b.own(4), (2, 0.0));
        assert_eq!(b.camera_from_world(&two, 3).translation, DVec3::X);
        assert_eq!(b.own_value(&[0.0, 3.0, 6.0, 9.0], 1, |a, b, u| lerp(*a, *b, u)), 1.5);
        let e = Bake::new(100, true, &CameraKeys::new((0..4).map(|i| DAffine3::from_translation(DVec3::X * i as f64)).collect()).unwrap())
            .unwrap_err();
        assert_eq!((e.own, e.camera, e.segments, e.keys()), (100, 3, 300, 301));
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(
            std::env::var("STAA_PROPTEST_CASES").ok().and_then(|s| s.parse().ok()).unwrap_or(256)))]

        /// Refined sampling of a piecewise-linear track equals evaluating the track
        /// (as a function of t) at the fine key times.
        #[test]
        fn refinement_is_exact_on_linear_pieces(coarse in 1u32..8, m in 1u32..8, vals in proptest::collection::vec(-10.0f64..10.0, 9)) {
            let fine = coarse * m;
            let samples = &vals[..=coarse as usize];
            for k in 0..=fine {
                let t = k as f64 / fine as f64;
                let x = t * coarse as f64;
                let j = (x.floor() as usize).min(coarse as usize - 1);
                let want = samples[j] + (samples[j + 1] - samples[j]) * (x - j as f64);
                let got = sample_refined(samples, k, fine, |a, b, u| lerp(*a, *b, u));
                prop_assert!((got - want).abs() < 1e-12);
            }
        }
    }
}
