//! The Embree device: RAII ownership of an `RTCDevice`, its error callback (which
//! records every device error so that builds can turn them into
//! [`Error::Internal`]) and its memory monitor (which counts the bytes Embree holds,
//! for [`BuildStats`](crate::accel::BuildStats)).
//!
//! Private to `accel::embree`; it may call only [`super::sys`]. Everything Embree-3
//! specific about devices lives here, so a move to Embree 4 changes this file, not
//! its callers.

use std::io::Write;
use super::sys;
use crate::{Error, Result};
use std::ffi::{c_char, c_void, CStr};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicI64, Ordering};
use std::sync::{Arc, Mutex};

/// Most device errors kept between two checks (the first ones matter; a runaway
/// error loop must not grow memory without bound).
const MAX_RECORDED_ERRORS: usize = 16;

/// A library version `major.minor.patch`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct Version {
    pub major: u32,
    pub minor: u32,
    pub patch: u32,
}

impl std::fmt::Display for Version {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}.{}.{}", self.major, self.minor, self.patch)
    }
}

/// The version of the headers the vendored bindings were generated from.
pub const BINDINGS_VERSION: Version = Version {
    major: sys::RTC_VERSION_MAJOR,
    minor: sys::RTC_VERSION_MINOR,
    patch: sys::RTC_VERSION_PATCH,
};

/// What the callbacks write to. Boxed inside [`DeviceInner`], so its address (the
/// callbacks' user pointer) is stable for the device's whole life.
#[derive(Default)]
struct Shared {
    errors: Mutex<Vec<String>>,
    /// Bytes currently allocated by the device (sum of the monitor's signed counts).
    memory: AtomicI64,
    /// Largest value `memory` reached.
    peak: AtomicI64,
}

struct DeviceInner {
    raw: sys::RTCDevice,
    shared: Box<Shared>,
}

// SAFETY: an `RTCDevice` is a handle to a reference-counted, internally synchronised
// Embree object: the Embree API documents device-level calls (creating objects,
// `rtcGetDeviceError`, which keeps one error code per thread) as callable from any
// thread, and the only state of ours that the callbacks touch (`Shared`) is a mutex
// and atomics. Nothing here is tied to the creating thread.
unsafe impl Send for DeviceInner {}
// SAFETY: as above; `&DeviceInner` only hands out the raw handle for thread-safe API
// calls and reads `Shared` through its mutex and atomics.
unsafe impl Sync for DeviceInner {}

impl Drop for DeviceInner {
    fn drop(&mut self) {
        // SAFETY: `raw` is the live device created in `Device::new`; every scene and
        // geometry wrapper holds a clone of the `Arc` around us, so they are all
        // released already and Embree frees nothing more of ours after this point.
        // The callbacks are unregistered before the last reference goes, so they can
        // never see `shared` after it is freed below.
        unsafe {
            sys::rtcSetDeviceErrorFunction(self.raw, None, std::ptr::null_mut());
            sys::rtcSetDeviceMemoryMonitorFunction(self.raw, None, std::ptr::null_mut());
            sys::rtcReleaseDevice(self.raw);
        }
        // Errors nobody checked (e.g. raised while releasing objects) are printed
        // rather than lost: there is no caller left to return them to.
        let errors = self.shared.errors.get_mut().map(std::mem::take).unwrap_or_default();
        // Written without `eprintln!`, which panics when stderr fails (a panic
        // in a destructor could abort).
        let mut err = std::io::stderr().lock();
        for e in errors {
            let _ = writeln!(err, "staa: embree: {e}");
        }
    }
}

/// A shared handle to one Embree device. Cloning is cheap (an `Arc`); every scene
/// and geometry keeps a clone, so the device outlives them all.
#[derive(Clone)]
pub(super) struct Device {
    inner: Arc<DeviceInner>,
}

impl Device {
    /// Creates a device with Embree's default configuration (all hardware threads
    /// for builds, automatic ISA) and registers the error and memory callbacks.
    pub(super) fn new() -> Result<Device> {
        // SAFETY: a null config string is documented as "default configuration".
        let raw = unsafe { sys::rtcNewDevice(std::ptr::null()) };
        if raw.is_null() {
            // SAFETY: `rtcGetDeviceError(NULL)` is the documented way to read the
            // per-thread error of a failed `rtcNewDevice`.
            let code = unsafe { sys::rtcGetDeviceError(std::ptr::null_mut()) };
            return Err(Error::Internal(format!("cannot create an Embree device: {}", error_name(code))));
        }
        let shared = Box::<Shared>::default();
        let user = (&*shared as *const Shared).cast_mut().cast::<c_void>();
        // SAFETY: `raw` is a live device. `user` points to the boxed `Shared`, which
        // lives (at a fixed address) until `DeviceInner::drop` has unregistered both
        // callbacks. The trampolines only take `&Shared` from it (mutex, atomics), so
        // calls from several Embree threads at once are fine.
        unsafe {
            sys::rtcSetDeviceErrorFunction(raw, Some(on_error), user);
            sys::rtcSetDeviceMemoryMonitorFunction(raw, Some(on_memory), user);
        }
        Ok(Device { inner: Arc::new(DeviceInner { raw, shared }) })
    }

    pub(super) fn raw(&self) -> sys::RTCDevice {
        self.inner.raw
    }

    /// Turns any error raised since the last check — this thread's device error code
    /// and everything the error callback recorded from any thread — into
    /// [`Error::Internal`] naming `what` was being done.
    pub(super) fn check(&self, what: &str) -> Result<()> {
        // SAFETY: `raw` is a live device (we hold a reference).
        let code = unsafe { sys::rtcGetDeviceError(self.inner.raw) };
        let recorded = std::mem::take(&mut *self.inner.shared.errors.lock().unwrap_or_else(|e| e.into_inner()));
        if code == sys::RTC_ERROR_NONE && recorded.is_empty() {
            return Ok(());
        }
        let detail = if recorded.is_empty() { error_name(code).to_string() } else { recorded.join("; ") };
        Err(Error::Internal(format!("Embree failed while {what}: {detail}")))
    }

    /// Bytes the device holds now, as counted by the memory monitor.
    pub(super) fn memory_bytes(&self) -> u64 {
        self.inner.shared.memory.load(Ordering::Relaxed).max(0) as u64
    }

    /// The most bytes the device held at any time so far.
    pub(super) fn peak_memory_bytes(&self) -> u64 {
        self.inner.shared.peak.load(Ordering::Relaxed).max(0) as u64
    }

    /// The version of the library loaded at run time, decoded from
    /// `RTC_DEVICE_PROPERTY_VERSION` (`10000 · major + 100 · minor + patch`).
    pub(super) fn version(&self) -> Version {
        let v = u32::try_from(self.property(sys::RTC_DEVICE_PROPERTY_VERSION)).unwrap_or(0);
        Version { major: v / 10000, minor: v / 100 % 100, patch: v % 100 }
    }

    fn property(&self, prop: sys::RTCDeviceProperty) -> isize {
        // SAFETY: `raw` is a live device; reading a property has no side effect
        // (an unknown one sets an error code, which `check` reports).
        unsafe { sys::rtcGetDeviceProperty(self.inner.raw, prop) }
    }
}

/// Error callback. Never unwinds: the body is caught, and a poisoned mutex is
/// entered anyway (a panic while recording cannot leave the list inconsistent).
unsafe extern "C" fn on_error(user: *mut c_void, code: sys::RTCError, message: *const c_char) {
    let _ = catch_unwind(AssertUnwindSafe(|| {
        if user.is_null() {
            return;
        }
        // SAFETY: `user` is the `Shared` registered in `Device::new`, alive until the
        // callback is unregistered (see `DeviceInner::drop`); shared access only.
        let shared = unsafe { &*user.cast::<Shared>() };
        let text = if message.is_null() {
            String::new()
        } else {
            // SAFETY: Embree passes a NUL-terminated message valid for this call.
            unsafe { CStr::from_ptr(message) }.to_string_lossy().into_owned()
        };
        let mut errors = shared.errors.lock().unwrap_or_else(|e| e.into_inner());
        if errors.len() < MAX_RECORDED_ERRORS {
            errors.push(if text.is_empty() { error_name(code).to_string() } else { format!("{}: {text}", error_name(code)) });
        }
    }));
}

/// Memory monitor: adds Embree's signed byte counts (> 0 allocation, < 0 release;
/// each event is reported once) and never refuses an allocation. Atomics only, so
/// it cannot panic.
unsafe extern "C" fn on_memory(user: *mut c_void, bytes: isize, _post: bool) -> bool {
    if user.is_null() {
        return true;
    }
    // SAFETY: as in `on_error`: `user` is the live, registered `Shared`.
    let shared = unsafe { &*user.cast::<Shared>() };
    let now = shared.memory.fetch_add(bytes as i64, Ordering::Relaxed) + bytes as i64;
    shared.peak.fetch_max(now, Ordering::Relaxed);
    true
}

fn error_name(code: sys::RTCError) -> &'static str {
    match code {
        sys::RTC_ERROR_NONE => "no error",
        sys::RTC_ERROR_UNKNOWN => "unknown error",
        sys::RTC_ERROR_INVALID_ARGUMENT => "invalid argument",
        sys::RTC_ERROR_INVALID_OPERATION => "invalid operation",
        sys::RTC_ERROR_OUT_OF_MEMORY => "out of memory",
        sys::RTC_ERROR_UNSUPPORTED_CPU => "unsupported CPU",
        sys::RTC_ERROR_CANCELLED => "cancelled",
        _ => "unrecognised error code",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn runtime_version_is_the_bindings_version() {
        let device = Device::new().expect("device");
        assert_eq!(device.version(), BINDINGS_VERSION);
        // The packed number and the separate properties agree.
        assert_eq!(device.property(sys::RTC_DEVICE_PROPERTY_VERSION), sys::RTC_VERSION as isize);
        assert_eq!(device.property(sys::RTC_DEVICE_PROPERTY_VERSION_MAJOR), sys::RTC_VERSION_MAJOR as isize);
        assert_eq!(device.property(sys::RTC_DEVICE_PROPERTY_VERSION_MINOR), sys::RTC_VERSION_MINOR as isize);
        assert_eq!(device.property(sys::RTC_DEVICE_PROPERTY_VERSION_PATCH), sys::RTC_VERSION_PATCH as isize);
        device.check("reading the version").expect("no error");
    }

    #[test]
    fn a_device_error_becomes_an_internal_error() {
        let device = Device::new().expect("device");
        // SAFETY: a deliberately invalid but memory-safe call: 1000 time steps
        // (over RTC_MAX_TIME_STEP_COUNT = 129) is rejected by Embree's argument
        // check before it touches anything. The geometry is released right after.
        unsafe {
            let geometry = sys::rtcNewGeometry(device.raw(), sys::RTC_GEOMETRY_TYPE_TRIANGLE);
            assert!(!geometry.is_null());
            sys::rtcSetGeometryTimeStepCount(geometry, 1000);
            sys::rtcReleaseGeometry(geometry);
        }
        let err = device.check("testing").expect_err("Embree must report the bad time-step count");
        match &err {
            Error::Internal(message) => assert!(message.contains("testing"), "{message}"),
            other => panic!("expected Error::Internal, got {other:?}"),
        }
        // The error was consumed: the next check is clean.
        device.check("after the error").expect("cleared");
    }

    #[test]
    fn an_unknown_geometry_type_is_reported() {
        let device = Device::new().expect("device");
        // SAFETY: an out-of-range geometry type makes `rtcNewGeometry` fail and
        // return null; nothing is created, so nothing needs releasing.
        let geometry = unsafe { sys::rtcNewGeometry(device.raw(), 0xdead) };
        assert!(geometry.is_null());
        assert!(matches!(device.check("creating a bogus geometry"), Err(Error::Internal(_))));
    }
}
