//! Safe RAII layer over Embree scenes and geometries: triangle meshes with linear
//! multi-segment motion (one vertex buffer per key), user geometries whose
//! primitives are visited through a Rust trait, and single-ray queries.
//!
//! Private to `accel::embree`; it may call only [`super::sys`] and [`super::device`].
//! The layer is thin on purpose: it speaks Embree 3's call sequence and struct
//! layouts, so a move to Embree 4 (`RTCRayQueryContext`, `rtcIntersectArguments`)
//! changes this file and `sys`, not the accelerator built on top.
//!
//! Lifetimes: every wrapper holds a [`Device`] clone, so the device outlives it.
//! User-geometry data is boxed inside [`UserScene`], which releases its Embree scene
//! before the data (field order), so no callback can see freed data.

use super::device::Device;
use super::sys;
use crate::accel::{Hit, Ray};
use crate::{Error, Result};
use glam::Vec3;
use std::any::Any;
use std::ffi::c_void;
use std::panic::{catch_unwind, resume_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicBool, Ordering};

const _: () = assert!(std::mem::size_of::<Vec3>() == 12 && std::mem::align_of::<Vec3>() == 4);

/// Embree's BVH build quality (`RTCBuildQuality`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum BuildQuality {
    Low,
    #[default]
    Medium,
    /// Higher-quality SAH (spatial splits for static triangles); slower builds.
    High,
}

impl BuildQuality {
    fn raw(self) -> sys::RTCBuildQuality {
        match self {
            BuildQuality::Low => sys::RTC_BUILD_QUALITY_LOW,
            BuildQuality::Medium => sys::RTC_BUILD_QUALITY_MEDIUM,
            BuildQuality::High => sys::RTC_BUILD_QUALITY_HIGH,
        }
    }
}

/// How a scene's acceleration structure is built.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub(super) struct SceneConfig {
    /// `RTC_SCENE_FLAG_ROBUST`: traversal without accuracy-reducing shortcuts.
    pub robust: bool,
    pub quality: BuildQuality,
}

/// An Embree geometry handle (released on drop; scenes it is attached to keep their
/// own reference).
pub(super) struct Geometry {
    raw: sys::RTCGeometry,
    _device: Device,
}

impl Drop for Geometry {
    fn drop(&mut self) {
        // SAFETY: `raw` is a live geometry we hold one reference to.
        unsafe { sys::rtcReleaseGeometry(self.raw) };
    }
}

impl Geometry {
    fn new(device: &Device, kind: sys::RTCGeometryType, what: &str) -> Result<Geometry> {
        // SAFETY: `device.raw()` is live; `kind` is one of the geometry-type constants.
        let raw = unsafe { sys::rtcNewGeometry(device.raw(), kind) };
        if raw.is_null() {
            device.check(what)?;
            return Err(Error::Internal(format!("Embree returned no geometry while {what}")));
        }
        Ok(Geometry { raw, _device: device.clone() })
    }

    /// A triangle mesh (`RTC_GEOMETRY_TYPE_TRIANGLE`) with `keys.len()` uniform time
    /// steps over `t ∈ [0, 1]`: one vertex buffer per key (`slot` = key), linear
    /// motion between keys; one key is a static mesh. The data is copied into
    /// Embree-owned buffers (which Embree pads for its 16-byte vertex loads).
    ///
    /// The caller guarantees `1 <= keys.len() <= 129`, equal key lengths, and
    /// indices below the vertex count (checked here too, as `Error::Internal`).
    pub(super) fn triangles(
        device: &Device,
        keys: &[Vec<Vec3>],
        triangles: &[[u32; 3]],
        quality: BuildQuality,
    ) -> Result<Geometry> {
        let vertex_count = keys.first().map_or(0, Vec::len);
        if keys.is_empty() || keys.len() > sys::RTC_MAX_TIME_STEP_COUNT as usize {
            return Err(Error::Internal(format!("{} motion keys (Embree takes 1 to 129)", keys.len())));
        }
        if keys.iter().any(|k| k.len() != vertex_count) {
            return Err(Error::Internal("motion keys of different lengths".into()));
        }
        if triangles.iter().flatten().any(|&i| i as usize >= vertex_count) {
            return Err(Error::Internal("triangle vertex index out of range".into()));
        }
        let geometry = Geometry::new(device, sys::RTC_GEOMETRY_TYPE_TRIANGLE, "creating a triangle mesh")?;
        let raw = geometry.raw;
        // SAFETY: `raw` is the live geometry just created. The time-step count is in
        // range (checked above). Each `rtcSetNewGeometryBuffer` returns a buffer of
        // `count * 12` bytes (or null on failure, checked before writing), and we copy
        // exactly that many bytes from slices of `Vec3` (12-byte `repr(C)` f32 triples,
        // asserted above) or `[u32; 3]` of that length; source and destination are
        // distinct allocations.
        unsafe {
            if keys.len() > 1 {
                sys::rtcSetGeometryTimeStepCount(raw, keys.len() as u32);
            }
            sys::rtcSetGeometryBuildQuality(raw, quality.raw());
            for (slot, key) in keys.iter().enumerate() {
                let dst = sys::rtcSetNewGeometryBuffer(
                    raw,
                    sys::RTC_BUFFER_TYPE_VERTEX,
                    slot as u32,
                    sys::RTC_FORMAT_FLOAT3,
                    12,
                    vertex_count,
                );
                if dst.is_null() {
                    device.check("allocating a vertex buffer")?;
                    return Err(Error::Internal("Embree returned no vertex buffer".into()));
                }
                std::ptr::copy_nonoverlapping(key.as_ptr().cast::<u8>(), dst.cast::<u8>(), vertex_count * 12);
            }
            let dst =
                sys::rtcSetNewGeometryBuffer(raw, sys::RTC_BUFFER_TYPE_INDEX, 0, sys::RTC_FORMAT_UINT3, 12, triangles.len());
            if dst.is_null() {
                device.check("allocating an index buffer")?;
                return Err(Error::Internal("Embree returned no index buffer".into()));
            }
            std::ptr::copy_nonoverlapping(triangles.as_ptr().cast::<u8>(), dst.cast::<u8>(), triangles.len() * 12);
            sys::rtcCommitGeometry(raw);
        }
        device.check("committing a triangle mesh")?;
        Ok(geometry)
    }
}

/// A committed scene: immutable, shareable, queried by many threads at once.
pub(super) struct CommittedScene {
    raw: sys::RTCScene,
    _device: Device,
}

// SAFETY: after `rtcCommitScene` the scene is only read: Embree documents ray queries
// on a committed scene as thread-safe, each query carrying its own context and ray
// structures. No method of `CommittedScene` modifies the scene, and dropping it needs
// `&mut self`, so no query can race the release.
unsafe impl Send for CommittedScene {}
// SAFETY: see `Send`: shared access only issues thread-safe queries.
unsafe impl Sync for CommittedScene {}

impl Drop for CommittedScene {
    fn drop(&mut self) {
        // SAFETY: `raw` is a live scene we hold one reference to.
        unsafe { sys::rtcReleaseScene(self.raw) };
    }
}

/// A scene being filled: attach geometries, then [`commit`](SceneBuilder::commit).
pub(super) struct SceneBuilder {
    raw: sys::RTCScene,
    device: Device,
}

impl Drop for SceneBuilder {
    fn drop(&mut self) {
        if !self.raw.is_null() {
            // SAFETY: `raw` is a live scene we hold one reference to (null once
            // `commit` handed it on).
            unsafe { sys::rtcReleaseScene(self.raw) };
        }
    }
}

impl SceneBuilder {
    pub(super) fn new(device: &Device, config: SceneConfig) -> Result<SceneBuilder> {
        // SAFETY: `device.raw()` is live.
        let raw = unsafe { sys::rtcNewScene(device.raw()) };
        if raw.is_null() {
            device.check("creating a scene")?;
            return Err(Error::Internal("Embree returned no scene".into()));
        }
        let flags = if config.robust { sys::RTC_SCENE_FLAG_ROBUST } else { sys::RTC_SCENE_FLAG_NONE };
        // SAFETY: `raw` is the live scene just created; flags and quality are valid
        // enum values.
        unsafe {
            sys::rtcSetSceneFlags(raw, flags);
            sys::rtcSetSceneBuildQuality(raw, config.quality.raw());
        }
        device.check("configuring a scene")?;
        Ok(SceneBuilder { raw, device: device.clone() })
    }

    /// Attaches `geometry` under the geometry ID `id` (which queries report back).
    pub(super) fn attach(&mut self, geometry: &Geometry, id: u32) -> Result<()> {
        // SAFETY: scene and geometry are live and belong to the same device (both
        // were created from clones of `self.device`; the accelerator uses one device).
        unsafe { sys::rtcAttachGeometryByID(self.raw, geometry.raw, id) };
        self.device.check("attaching a geometry")
    }

    /// Builds the acceleration structure.
    pub(super) fn commit(mut self) -> Result<CommittedScene> {
        // SAFETY: `raw` is a live scene whose geometries are committed.
        unsafe { sys::rtcCommitScene(self.raw) };
        self.device.check("building a scene")?;
        let raw = std::mem::replace(&mut self.raw, std::ptr::null_mut());
        Ok(CommittedScene { raw, _device: self.device.clone() })
    }
}

/// Embree's largest valid ray coordinate (`FLT_LARGE`): a ray with an origin or
/// direction component beyond it fails Embree's `ray.valid()` (an assertion that
/// aborts the process in Debian's build).
const EMBREE_LARGE: f32 = 1.844e18;

/// Embree's ray layout for `ray`, and the factor that turns its `tfar` back into
/// `ray`'s units; `None` for a ray that can hit nothing (NaN or infinite
/// components, an empty or reversed interval) or that Embree cannot trace (an
/// origin beyond [`EMBREE_LARGE`]: the loader keeps geometry within 1e18, so no
/// surface point is there). `tmin` is clamped to 0 and `time` to `[0, 1]`, as
/// Embree requires. A direction beyond [`EMBREE_LARGE`] (a shadow ray towards a
/// point light 1e30 away) is scaled down by a power of two, which is exact, and
/// its interval up by the same power: the same ray.
fn embree_ray(ray: &Ray) -> Option<(sys::RTCRay, f32)> {
    let finite = ray.origin.is_finite() && ray.dir.is_finite() && ray.dir != Vec3::ZERO;
    let tnear = ray.tmin.max(0.0);
    if !finite || ray.tmax.is_nan() || ray.tmin.is_nan() || tnear > ray.tmax {
        return None;
    }
    if ray.origin.abs().max_element() > EMBREE_LARGE {
        return None;
    }
    let (mut dir, mut tnear, mut tfar, mut back) = (ray.dir, tnear, ray.tmax, 1.0f32);
    while dir.abs().max_element() > EMBREE_LARGE {
        dir *= 2f32.powi(-64);
        tnear *= 2f32.powi(64);
        tfar *= 2f32.powi(64);
        back *= 2f32.powi(-64);
    }
    let time = if ray.time >= 0.0 { ray.time.min(1.0) } else { 0.0 };
    Some((
        sys::RTCRay {
            org_x: ray.origin.x,
            org_y: ray.origin.y,
            org_z: ray.origin.z,
            tnear,
            dir_x: dir.x,
            dir_y: dir.y,
            dir_z: dir.z,
            time,
            tfar,
            mask: u32::MAX,
            id: 0,
            flags: 0,
        },
        back,
    ))
}

impl CommittedScene {
    /// Closest hit (`rtcIntersect1`): `object` is the geometry ID, `triangle` the
    /// primitive ID, `distance` the hit's `tfar`, `u`/`v` Embree's barycentrics.
    pub(super) fn intersect1(&self, ray: &Ray) -> Option<Hit> {
        let (ray, back) = embree_ray(ray)?;
        let mut context = sys::RTCIntersectContext::initialised();
        let mut rayhit = sys::RTCRayHit {
            ray,
            hit: sys::RTCHit {
                Ng_x: 0.0,
                Ng_y: 0.0,
                Ng_z: 0.0,
                u: 0.0,
                v: 0.0,
                primID: sys::RTC_INVALID_GEOMETRY_ID,
                geomID: sys::RTC_INVALID_GEOMETRY_ID,
                instID: [sys::RTC_INVALID_GEOMETRY_ID; sys::RTC_MAX_INSTANCE_LEVEL_COUNT as usize],
            },
        };
        // SAFETY: the scene is committed and live; `context` is initialised as
        // `rtcInitIntersectContext` does; `rayhit` is a 16-byte aligned `RTCRayHit`
        // (asserted in `sys`) with flags 0, `geomID` invalid, `0 <= tnear <= tfar`,
        // time in [0, 1]. Both live on this stack frame for the whole call. No user
        // geometry is attached to triangle scenes, so no callback runs.
        unsafe { sys::rtcIntersect1(self.raw, &mut context, &mut rayhit) };
        let hit = rayhit.hit;
        (hit.geomID != sys::RTC_INVALID_GEOMETRY_ID).then_some(Hit {
            object: hit.geomID,
            triangle: hit.primID,
            distance: rayhit.ray.tfar * back,
            u: hit.u,
            v: hit.v,
        })
    }

    /// Any hit (`rtcOccluded1`): Embree sets `tfar` to `-inf` when it finds one.
    pub(super) fn occluded1(&self, ray: &Ray) -> bool {
        let Some((mut ray, _)) = embree_ray(ray) else { return false };
        let mut context = sys::RTCIntersectContext::initialised();
        // SAFETY: as in `intersect1`, with a 16-byte aligned `RTCRay`.
        unsafe { sys::rtcOccluded1(self.raw, &mut context, &mut ray) };
        ray.tfar == f32::NEG_INFINITY
    }
}

/// Primitives of a user geometry, visited by Rust code from Embree's callbacks.
///
/// Implementations must be cheap and must not panic (a panic is caught: in
/// `visit` it is re-raised after the query returns; in `bounds` the build fails
/// with `Error::Internal`).
pub(super) trait UserPrimitives: Send + Sync + 'static {
    /// Per-query state handed to [`visit`](UserPrimitives::visit) (one ray).
    type Query;
    fn count(&self) -> u32;
    /// Time steps of the primitives' boxes, spread evenly over the shutter (1: one
    /// box for the whole shutter; more: Embree interpolates the boxes linearly in
    /// time and a query at time `t` meets only the box at `t`). At most 129.
    fn time_steps(&self) -> u32 {
        1
    }
    /// The box `[lower, upper]` of primitive `prim` at time step `step`.
    fn bounds(&self, prim: u32, step: u32) -> (Vec3, Vec3);
    /// Called for every primitive whose box Embree's traversal could not exclude.
    /// Never reports a hit; returns `true` to stop the traversal (the query's
    /// answer is known), `false` to continue.
    fn visit(&self, prim: u32, query: &mut Self::Query) -> bool;
}

/// What a user geometry's `geometryUserPtr` points to.
struct UserData<P> {
    prims: P,
    /// Set when `bounds` panicked (the box written then is empty, so the build
    /// must be discarded).
    bounds_panicked: AtomicBool,
}

/// The intersect context of a user-scene query: Embree's context first, so that a
/// pointer to this struct is a valid `RTCIntersectContext*` and the callback can
/// cast `args->context` back.
#[repr(C)]
struct QueryContext<Q> {
    base: sys::RTCIntersectContext,
    query: Q,
    panic: Option<Box<dyn Any + Send>>,
}

/// A committed scene of user geometries of one type `P` (so every callback knows the
/// type behind its pointers), each attached under a chosen geometry ID.
pub(super) struct UserScene<P: UserPrimitives> {
    // Field order matters: the scene (and with it every geometry and its user
    // pointer) is released before the boxed data it points to.
    scene: CommittedScene,
    data: Vec<Box<UserData<P>>>,
}

impl<P: UserPrimitives> UserScene<P> {
    /// Builds one user geometry per `(id, prims)` pair (empty ones are skipped).
    pub(super) fn build(device: &Device, config: SceneConfig, geometries: Vec<(u32, P)>) -> Result<UserScene<P>> {
        let mut builder = SceneBuilder::new(device, config)?;
        let mut data = Vec::with_capacity(geometries.len());
        for (id, prims) in geometries {
            let count = prims.count();
            if count == 0 {
                continue;
            }
            let boxed = Box::new(UserData { prims, bounds_panicked: AtomicBool::new(false) });
            let user = (&*boxed as *const UserData<P>).cast_mut().cast::<c_void>();
            let geometry = Geometry::new(device, sys::RTC_GEOMETRY_TYPE_USER, "creating a user geometry")?;
            // SAFETY: `geometry.raw` is a live user geometry. `user` points to the
            // boxed `UserData<P>`, which is moved into `data` below and lives at a
            // fixed address until after the scene is released (field order of
            // `UserScene`). The three trampolines are instantiated for this same `P`,
            // so the pointer casts inside them match.
            unsafe {
                sys::rtcSetGeometryUserPrimitiveCount(geometry.raw, count);
                if boxed.prims.time_steps() > 1 {
                    sys::rtcSetGeometryTimeStepCount(geometry.raw, boxed.prims.time_steps());
                }
                sys::rtcSetGeometryUserData(geometry.raw, user);
                sys::rtcSetGeometryBoundsFunction(geometry.raw, Some(bounds_trampoline::<P>), user);
                sys::rtcSetGeometryIntersectFunction(geometry.raw, Some(intersect_trampoline::<P>));
                sys::rtcSetGeometryOccludedFunction(geometry.raw, Some(occluded_trampoline));
                sys::rtcSetGeometryBuildQuality(geometry.raw, config.quality.raw());
                sys::rtcCommitGeometry(geometry.raw);
            }
            device.check("committing a user geometry")?;
            builder.attach(&geometry, id)?;
            data.push(boxed);
        }
        let scene = builder.commit()?;
        if data.iter().any(|d| d.bounds_panicked.load(Ordering::Relaxed)) {
            return Err(Error::Internal("a user-geometry bounds callback panicked".into()));
        }
        Ok(UserScene { scene, data })
    }

    /// The primitive sets, in attachment order.
    pub(super) fn primitives(&self) -> impl Iterator<Item = &P> {
        self.data.iter().map(|d| &d.prims)
    }

    /// Traces the ray `origin + s dir`, `s ∈ [0, tmax)`, at shutter time `time`
    /// (it matters only for primitives with several time steps), calling
    /// `P::visit` with `query` for every primitive Embree reaches until a visit
    /// asks to stop. A panic in `visit` resumes here.
    pub(super) fn query(&self, origin: Vec3, dir: Vec3, tmax: f32, time: f32, query: P::Query) -> P::Query {
        let mut context = QueryContext { base: sys::RTCIntersectContext::initialised(), query, panic: None };
        let Some((ray, _)) = embree_ray(&Ray { origin, dir, tmin: 0.0, tmax, time }) else {
            return context.query;
        };
        let mut rayhit = sys::RTCRayHit {
            ray,
            hit: sys::RTCHit {
                Ng_x: 0.0,
                Ng_y: 0.0,
                Ng_z: 0.0,
                u: 0.0,
                v: 0.0,
                primID: sys::RTC_INVALID_GEOMETRY_ID,
                geomID: sys::RTC_INVALID_GEOMETRY_ID,
                instID: [sys::RTC_INVALID_GEOMETRY_ID; sys::RTC_MAX_INSTANCE_LEVEL_COUNT as usize],
            },
        };
        let context_ptr: *mut QueryContext<P::Query> = &mut context;
        // SAFETY: the scene is committed and holds only `P` user geometries, whose
        // intersect trampoline casts `args->context` back to `QueryContext<P::Query>`:
        // we pass a pointer derived from the whole `repr(C)` struct, whose first field
        // is an initialised `RTCIntersectContext`, so the cast is valid. `context` and
        // `rayhit` (aligned, valid, as in `intersect1`) outlive the call; Embree calls
        // the callbacks synchronously on this thread, so nothing else touches
        // `context` meanwhile, and we do not use `context` until the call returns.
        unsafe { sys::rtcIntersect1(self.scene.raw, context_ptr.cast(), &mut rayhit) };
        if let Some(payload) = context.panic.take() {
            resume_unwind(payload);
        }
        context.query
    }
}

/// Bounds callback: writes `P::bounds(primID)`. Never unwinds.
unsafe extern "C" fn bounds_trampoline<P: UserPrimitives>(args: *const sys::RTCBoundsFunctionArguments) {
    // SAFETY: Embree passes valid arguments for the duration of the call; the user
    // pointer is the `UserData<P>` registered in `UserScene::<P>::build` (alive for
    // the scene's life) and is only read; `bounds_o` points to one writable box.
    unsafe {
        let args = &*args;
        let data = &*args.geometryUserPtr.cast::<UserData<P>>();
        let (lo, hi) = match catch_unwind(AssertUnwindSafe(|| data.prims.bounds(args.primID, args.timeStep))) {
            Ok(b) => b,
            Err(_) => {
                data.bounds_panicked.store(true, Ordering::Relaxed);
                (Vec3::ONE, Vec3::ZERO) // empty: the build is rejected afterwards
            }
        };
        *args.bounds_o = sys::RTCBounds {
            lower_x: lo.x,
            lower_y: lo.y,
            lower_z: lo.z,
            align0: 0.0,
            upper_x: hi.x,
            upper_y: hi.y,
            upper_z: hi.z,
            align1: 0.0,
        };
    }
}

/// Intersect callback: calls `P::visit` once when any lane of the packet is valid
/// (queries are single rays, `N == 1`) and never reports a hit, so Embree keeps
/// traversing — unless the visit asks to stop: then the lane's `tfar` is set to
/// `-inf` (as Embree's own occlusion does), which culls everything left. A panic is
/// caught and parked in the context for `query`.
unsafe extern "C" fn intersect_trampoline<P: UserPrimitives>(args: *const sys::RTCIntersectFunctionNArguments) {
    // SAFETY: Embree passes valid arguments for this call: `valid` has `N` entries,
    // the user pointer is our `UserData<P>` (shared access), and `context` is the
    // pointer `UserScene::<P>::query` passed, i.e. a `QueryContext<P::Query>` that
    // nothing else accesses during the call (see there).
    unsafe {
        let args = &*args;
        let valid = std::slice::from_raw_parts(args.valid, args.N as usize);
        if !valid.iter().any(|&v| v != 0) {
            return;
        }
        let data = &*args.geometryUserPtr.cast::<UserData<P>>();
        let context = &mut *args.context.cast::<QueryContext<P::Query>>();
        if context.panic.is_some() {
            return;
        }
        let prim = args.primID;
        match catch_unwind(AssertUnwindSafe(|| data.prims.visit(prim, &mut context.query))) {
            Ok(false) => {}
            Ok(true) => {
                if let Some(lane) = valid.iter().position(|&v| v != 0) {
                    *sys::rtc_ray_n_tfar(args.rayhit, args.N, lane as u32) = f32::NEG_INFINITY;
                }
            }
            Err(payload) => context.panic = Some(payload),
        }
    }
}

/// Occlusion callback of user geometries: user scenes are never asked occlusion
/// queries; this reports nothing (it only exists so that one could not crash).
unsafe extern "C" fn occluded_trampoline(_args: *const sys::RTCOccludedFunctionNArguments) {}

/// A committed scene of 2D boxes (image-plane rectangles, flat in `z`) answering
/// rectangle queries through `rtcPointQuery`: the Embree broad phase of the
/// analytic method's candidates. Box `i` is user primitive `i` of one user
/// geometry; its data is the boxed slice the bounds callback reads.
pub(super) struct BoxScene {
    // Field order: the scene is released before the boxes it reads.
    scene: CommittedScene,
    boxes: Box<BoxData>,
}

struct BoxData {
    boxes: Vec<[f32; 4]>,
    bounds_panicked: AtomicBool,
}

/// What a rectangle query's callbacks see (through `userPtr`).
struct RectQuery<'a> {
    boxes: &'a [[f32; 4]],
    rect: [f32; 4],
    out: &'a mut Vec<u32>,
}

impl BoxScene {
    /// Builds the scene over `boxes` (`[x0, y0, x1, y1]`, closed).
    pub(super) fn build(device: &Device, config: SceneConfig, boxes: Vec<[f32; 4]>) -> Result<BoxScene> {
        let data = Box::new(BoxData { boxes, bounds_panicked: AtomicBool::new(false) });
        let mut builder = SceneBuilder::new(device, config)?;
        let count = data.boxes.len() as u32;
        if count > 0 {
            let user = (&*data as *const BoxData).cast_mut().cast::<c_void>();
            let geometry = Geometry::new(device, sys::RTC_GEOMETRY_TYPE_USER, "creating the candidate boxes")?;
            // SAFETY: `geometry.raw` is a live user geometry; `user` points to the boxed
            // `BoxData`, which lives at a fixed address until after the scene is
            // released (field order of `BoxScene`) and is only read by the callbacks.
            // Ray queries are never issued on this scene, so the intersect and
            // occluded callbacks (no-ops) never run with our pointers.
            unsafe {
                sys::rtcSetGeometryUserPrimitiveCount(geometry.raw, count);
                sys::rtcSetGeometryUserData(geometry.raw, user);
                sys::rtcSetGeometryBoundsFunction(geometry.raw, Some(box_bounds_trampoline), user);
                sys::rtcSetGeometryIntersectFunction(geometry.raw, Some(box_intersect_trampoline));
                sys::rtcSetGeometryOccludedFunction(geometry.raw, Some(occluded_trampoline));
                sys::rtcSetGeometryBuildQuality(geometry.raw, config.quality.raw());
                sys::rtcCommitGeometry(geometry.raw);
            }
            device.check("committing the candidate boxes")?;
            builder.attach(&geometry, 0)?;
        }
        let scene = builder.commit()?;
        if data.bounds_panicked.load(Ordering::Relaxed) {
            return Err(Error::Internal("the candidate-box bounds callback panicked".into()));
        }
        Ok(BoxScene { scene, boxes: data })
    }

    /// Appends the index of every box that meets `rect` (closed boxes; unordered).
    /// Embree's point query visits every primitive whose box meets the sphere
    /// around `rect` (centre, half diagonal, widened); the callback keeps those that
    /// meet `rect` itself.
    pub(super) fn query(&self, rect: [f32; 4], out: &mut Vec<u32>) {
        if self.boxes.boxes.is_empty() || !rect.iter().all(|x| x.is_finite()) || rect[0] > rect[2] || rect[1] > rect[3] {
            return;
        }
        let (cx, cy) = (0.5 * rect[0] + 0.5 * rect[2], 0.5 * rect[1] + 0.5 * rect[3]);
        let (hx, hy) = ((rect[2] - cx).max(cx - rect[0]), (rect[3] - cy).max(cy - rect[1]));
        let radius = (hx.hypot(hy) * (1.0 + 1e-5)).next_up() + f32::MIN_POSITIVE;
        let mut query = sys::RTCPointQuery { x: cx, y: cy, z: 0.0, time: 0.0, radius };
        let mut context = sys::RTCPointQueryContext {
            world2inst: [[0.0; 16]; 1],
            inst2world: [[0.0; 16]; 1],
            instID: [sys::RTC_INVALID_GEOMETRY_ID; 1],
            instStackSize: 0,
        };
        let mut q = RectQuery { boxes: &self.boxes.boxes, rect, out };
        let user: *mut RectQuery = &mut q;
        // SAFETY: the scene is committed and live; `query` and `context` (initialised
        // as `rtcInitPointQueryContext` does) are aligned structs on this frame;
        // `user` points to `q`, which outlives the call and which only the callback
        // touches, synchronously on this thread. The callback never unwinds.
        unsafe {
            sys::rtcPointQuery(self.scene.raw, &mut query, &mut context, Some(rect_query_trampoline), user.cast());
        }
    }

}

/// Bounds callback of [`BoxScene`]: box `primID`, flat at `z = 0`. Never unwinds.
unsafe extern "C" fn box_bounds_trampoline(args: *const sys::RTCBoundsFunctionArguments) {
    // SAFETY: Embree passes valid arguments for the duration of the call; the user
    // pointer is the `BoxData` registered in `BoxScene::build` (alive for the scene's
    // life, only read); `bounds_o` points to one writable box.
    unsafe {
        let args = &*args;
        let data = &*args.geometryUserPtr.cast::<BoxData>();
        let b = match data.boxes.get(args.primID as usize) {
            Some(b) => *b,
            None => {
                data.bounds_panicked.store(true, Ordering::Relaxed);
                [1.0, 1.0, 0.0, 0.0]
            }
        };
        *args.bounds_o = sys::RTCBounds {
            lower_x: b[0],
            lower_y: b[1],
            lower_z: 0.0,
            align0: 0.0,
            upper_x: b[2],
            upper_y: b[3],
            upper_z: 0.0,
            align1: 0.0,
        };
    }
}

/// Ray queries are never issued on a [`BoxScene`]; report nothing.
unsafe extern "C" fn box_intersect_trampoline(_args: *const sys::RTCIntersectFunctionNArguments) {}

/// Point-query callback of [`BoxScene::query`]: keeps the box if it meets the
/// query's rectangle; never shrinks the radius, never unwinds.
unsafe extern "C" fn rect_query_trampoline(args: *mut sys::RTCPointQueryFunctionArguments) -> bool {
    // SAFETY: Embree passes valid arguments for this call; `userPtr` is the
    // `RectQuery` of `BoxScene::query`, alive and touched by nobody else during it.
    unsafe {
        let args = &*args;
        let q = &mut *args.userPtr.cast::<RectQuery>();
        if let Some(b) = q.boxes.get(args.primID as usize) {
            let r = q.rect;
            if b[0] <= r[2] && r[0] <= b[2] && b[1] <= r[3] && r[1] <= b[3] {
                // A push can only fail by aborting on allocation failure.
                q.out.push(args.primID);
            }
        }
        false
    }
}
