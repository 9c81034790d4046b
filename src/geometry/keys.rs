//! Uniform motion keys over the shutter: which segment a time falls in, and the
//! value of keyed data at a time — in `f32` (what Embree interpolates; shading and
//! lights) and in `f64` (the exact predicate and the coverage solver).
//!
//! `K + 1` keys at `t_k = k / K` cut the shutter `[0, 1]` into `K` segments; one key
//! means constant. `t` is clamped to `[0, 1]` and `t = 1` belongs to the last segment.

/// Largest number of motion keys Embree accepts per geometry (`RTC_MAX_TIME_STEP_COUNT`);
/// the loader keeps every render-space key count within it.
pub const MAX_TIME_STEPS: usize = 129;

/// Index of a motion segment of a mesh, `0..segments`.
pub type SegmentIndex = u32;

/// The segment of `segments` uniform segments containing `t`, and the local
/// parameter on it (`f32`). `t` is clamped to `[0, 1]`; `t = 1` belongs to the last
/// segment. `(0, 0)` without segments.
#[inline]
pub fn segment_at(segments: u32, t: f32) -> (SegmentIndex, f32) {
    if segments == 0 {
        return (0, 0.0);
    }
    let x = t.clamp(0.0, 1.0) * segments as f32;
    let k = (x.floor() as u32).min(segments - 1);
    (k, x - k as f32)
}

/// The motion segment of `segments` uniform ones that contains shutter time `t`, in
/// `f64` (clamped to `[0, 1]`; `t = 1` is in the last). 0 for a static mesh. The
/// exact predicate and every backend's segment choice use this one function.
#[inline]
pub fn segment_of_time(segments: u32, t: f64) -> SegmentIndex {
    if segments == 0 {
        return 0;
    }
    let x = t.clamp(0.0, 1.0) * segments as f64;
    (x.floor() as u32).min(segments - 1)
}

/// The value of uniformly keyed data at time `t` (`f32`): `keys[0]` for one key,
/// else `lerp(keys[k], keys[k + 1], u)` on the segment containing `t`.
/// `keys` must not be empty.
#[inline]
pub fn value_at<T: Copy>(keys: &[T], t: f32, lerp: impl Fn(T, T, f32) -> T) -> T {
    if keys.len() <= 1 {
        return keys[0];
    }
    let (k, u) = segment_at(keys.len() as u32 - 1, t);
    lerp(keys[k as usize], keys[k as usize + 1], u)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn segments_of_times() {
        assert_eq!(segment_at(0, 0.7), (0, 0.0));
        assert_eq!(segment_at(4, 1.0), (3, 1.0));
        assert_eq!(segment_at(4, 0.5), (2, 0.0));
        assert_eq!(segment_at(2, -1.0), (0, 0.0));
        assert_eq!(segment_of_time(0, 0.7), 0);
        assert_eq!(segment_of_time(4, 1.0), 3);
        assert_eq!(segment_of_time(4, 0.5), 2);
        assert_eq!(segment_of_time(3, f64::NAN), 0);
        assert_eq!(value_at(&[1.0f32], 0.5, |a, b, u| a + (b - a) * u), 1.0);
        assert_eq!(value_at(&[0.0f32, 2.0, 0.0], 0.25, |a, b, u| a + (b - a) * u), 1.0);
    }
}
