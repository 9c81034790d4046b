//! Raw Embree 3 FFI: the committed bindgen output (`vendor-bindings/embree3.rs`,
//! regenerated only by `vendor-bindings/generate.sh`) plus the few items bindgen cannot
//! emit. Nothing outside `accel::embree` may use this module; the safe layer
//! (`device`, `scene`) is the only caller.
//!
//! The struct layouts depend on the library's build options
//! (`RTC_MAX_INSTANCE_LEVEL_COUNT = 1`, `RTC_MIN_WIDTH = 0` in Debian's 3.13.5): the
//! compile-time checks below pin them, so a header change that alters them fails the
//! build instead of corrupting memory.

#![allow(
    non_upper_case_globals,
    non_camel_case_types,
    non_snake_case,
    dead_code,
    unreachable_pub,
    clippy::all
)]

include!(concat!(env!("CARGO_MANIFEST_DIR"), "/vendor-bindings/embree3.rs"));

/// `#define RTC_INVALID_GEOMETRY_ID ((unsigned int)-1)` (`rtcore_common.h`; a cast
/// macro, which bindgen skips).
pub const RTC_INVALID_GEOMETRY_ID: u32 = u32::MAX;

/// Port of the inline `RTCRayN_tfar` of `rtcore_ray.h`: the address of lane `i`'s
/// `tfar` in an `N`-wide SOA ray (`RTCRayHitN` starts with its `RTCRayN`), i.e.
/// `((float*)ray)[8*N + i]`.
///
/// # Safety
/// `rayhit` must point to a live `RTCRayHitN` of width `n` and `i < n`.
pub unsafe fn rtc_ray_n_tfar(rayhit: *mut RTCRayHitN, n: u32, i: u32) -> *mut f32 {
    // SAFETY: the caller guarantees the SOA layout of width `n`; lane `i` of the
    // ninth float array (`tfar`) is inside it.
    unsafe { rayhit.cast::<f32>().add(8 * n as usize + i as usize) }
}

/// Port of the header-only `RTC_FORCEINLINE void rtcInitIntersectContext(...)` of
/// `rtcore_common.h` (3.13.5): incoherent flags, no context filter, every level of the
/// instance-ID stack invalid. The `instStackSize` and `minWidthDistanceFactor` members
/// exist only when `RTC_MAX_INSTANCE_LEVEL_COUNT > 1` / `RTC_MIN_WIDTH`, which the
/// assertions below rule out, so there is nothing else to set.
pub fn rtcInitIntersectContext(context: &mut RTCIntersectContext) {
    context.flags = RTC_INTERSECT_CONTEXT_FLAG_INCOHERENT;
    context.filter = None;
    for id in context.instID.iter_mut().take(RTC_MAX_INSTANCE_LEVEL_COUNT as usize) {
        *id = RTC_INVALID_GEOMETRY_ID;
    }
}

impl RTCIntersectContext {
    /// A context initialised as by [`rtcInitIntersectContext`].
    pub fn initialised() -> Self {
        let mut context = RTCIntersectContext {
            flags: RTC_INTERSECT_CONTEXT_FLAG_INCOHERENT,
            filter: None,
            instID: [RTC_INVALID_GEOMETRY_ID; RTC_MAX_INSTANCE_LEVEL_COUNT as usize],
        };
        rtcInitIntersectContext(&mut context);
        context
    }
}

// The hand-written pieces above and the safe layer assume this library build.
const _: () = assert!(RTC_MAX_INSTANCE_LEVEL_COUNT == 1, "regenerate bindings and revisit rtcInitIntersectContext");
const _: () = assert!(RTC_MIN_WIDTH == 0, "RTCIntersectContext gains minWidthDistanceFactor");
const _: () = assert!(RTC_MAX_TIME_STEP_COUNT as usize == crate::geometry::MAX_TIME_STEPS);

// Layout checks for every struct the safe layer passes across the boundary (bindgen's
// own layout tests are off: `--no-layout-tests`). Sizes are those of the C structs on
// x86-64 / aarch64 Linux with this header.
const _: () = {
    use std::mem::{align_of, size_of};
    assert!(size_of::<RTCRay>() == 48 && align_of::<RTCRay>() == 16);
    assert!(size_of::<RTCHit>() == 32 && align_of::<RTCHit>() == 16);
    assert!(size_of::<RTCRayHit>() == 80 && align_of::<RTCRayHit>() == 16);
    assert!(size_of::<RTCIntersectContext>() == 24);
    assert!(size_of::<RTCBounds>() == 32 && align_of::<RTCBounds>() == 16);
    assert!(size_of::<RTCBoundsFunctionArguments>() == 24);
    assert!(size_of::<RTCIntersectFunctionNArguments>() == 48);
    assert!(size_of::<RTCOccludedFunctionNArguments>() == 48);
};

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn init_intersect_context_matches_the_header() {
        let mut context = RTCIntersectContext {
            flags: RTC_INTERSECT_CONTEXT_FLAG_COHERENT,
            filter: None,
            instID: [7],
        };
        rtcInitIntersectContext(&mut context);
        assert_eq!(context.flags, RTC_INTERSECT_CONTEXT_FLAG_INCOHERENT);
        assert!(context.filter.is_none());
        assert_eq!(context.instID, [u32::MAX]);
        let fresh = RTCIntersectContext::initialised();
        assert_eq!(fresh.flags, 0);
        assert_eq!(fresh.instID, [RTC_INVALID_GEOMETRY_ID]);
    }
}
