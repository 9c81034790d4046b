//! Intel Embree 3 backend (DESIGN.md §8): the only module of staa with `unsafe`.
//!
//! Layers, bottom to top (the rust-pcre2 pattern):
//!
//! * `sys` — raw FFI: the committed bindgen output of `vendor-bindings/` plus the
//!   hand-written `rtcInitIntersectContext` and `RTC_INVALID_GEOMETRY_ID`.
//! * `device`, `scene` — a thin private RAII layer: device (error callback, memory
//!   monitor), geometries, scenes, single-ray queries, user geometries driven by a
//!   Rust trait through `extern "C"` trampolines that never unwind. All Embree-3
//!   specifics live there and in `sys`, so a move to Embree 4 stays inside them.
//! * `candidates` — safe code: the shadow casters' per-key boxes and their exact test.
//! * this file — [`EmbreeAccel`], the [`Accel`] built from a [`Scene`].
//!
//! [`EmbreeAccel`] holds four Embree scenes of one device:
//!
//! * **rays** — one `RTC_GEOMETRY_TYPE_TRIANGLE` geometry per object (geometry ID =
//!   object index): one time step for a static mesh, `K + 1` for a mesh with `K`
//!   segments (vertex buffer slot = key), which Embree interpolates linearly exactly
//!   as the motion model does. `intersect` = `rtcIntersect1` at `ray.time`.
//! * **shadows** — the same geometries without the objects that cast no shadows;
//!   built only when such objects exist (otherwise `occluded` uses **rays**).
//! * **occluders** — one motion-blur user geometry per shadow caster (a box per
//!   key), whose callback runs the exact `f64` predicate: `occluded_exact`.
//! * **slab boxes** — one user geometry of flat image-plane boxes, the analytic
//!   method's space-time candidate slabs ([`crate::accel::slabs`]), queried with
//!   `rtcPointQuery` (`slabs_in_rect`).
//!
//! Scene flags and build quality: see [`EmbreeOptions`] for what was measured and
//! chosen. `build_stats().memory_bytes` is what Embree's memory monitor counts for
//! the device (BVHs and the copied vertex and index buffers) plus the occluder
//! boxes and the slabs.

mod candidates;
mod device;
mod scene;
mod sys;

pub use device::{Version, BINDINGS_VERSION};
pub use scene::BuildQuality;

use super::{Accel, BuildStats, Hit, Ray};
use crate::geometry::MAX_TIME_STEPS;
use crate::scene::Scene;
use crate::{Error, Result};
use candidates::{OcclusionQuery, TimeBoxes};
use device::Device;
use glam::Vec3;
use scene::{BoxScene, CommittedScene, Geometry, SceneBuilder, SceneConfig, UserScene};
use super::slabs::{Rect2, Slabs};
use std::time::Instant;

/// How the Embree scenes are built.
///
/// The defaults were measured (`STAA_BENCH_VARIANTS=1 STAA_BENCH_COMPARE=1 cargo
/// bench --bench accel`: interleaved best-of-15 on 2 shared cores) and tested:
///
/// * `RTC_SCENE_FLAG_ROBUST` **on** for both scenes. On the ray scenes it makes
///   shared edges watertight (`tests/embree_rays.rs`, `shared_edges_are_watertight`:
///   0 of 15,027 edge-aimed rays leak, against 721 (4.8 %) without it; rays exactly
///   through shared vertices: 18 of 4,973 against 950) — the stochastic reference
///   and shadow rays must not leak. Cost: closest hit 0–30 % slower (moving sphere
///   3.9 vs 4.4 M rays/s, soup 0.16 vs 0.23 M rays/s), occlusion and builds within
///   noise. On the candidate scene it costs nothing measurable and adds a margin
///   to the box padding (which alone passes the conservativeness tests).
/// * Build quality **medium** (Embree's default) for both: high gave no consistent
///   gain in query throughput on the moving sphere or the soup, and no faster builds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct EmbreeOptions {
    /// `RTC_SCENE_FLAG_ROBUST` on the ray and candidate scenes.
    pub robust: bool,
    /// Build quality of the ray (and shadow) scenes.
    pub ray_quality: BuildQuality,
    /// Build quality of the candidate scene.
    pub candidate_quality: BuildQuality,
    /// Whether the analytic method's slabs leave out the back faces of closed
    /// meshes seen from outside (an exact shortcut; `--no-shortcuts` turns it off).
    pub cull_back_faces: bool,
}

impl Default for EmbreeOptions {
    fn default() -> Self {
        EmbreeOptions { robust: true, ray_quality: BuildQuality::Medium, candidate_quality: BuildQuality::Medium, cull_back_faces: true }
    }
}

/// The Embree version loaded at run time (creates a short-lived device).
pub fn library_version() -> Result<Version> {
    let device = Device::new()?;
    let version = device.version();
    device.check("reading the version")?;
    Ok(version)
}

/// Where occlusion queries go.
enum Shadows {
    /// Every object casts shadows: the ray scene answers.
    All,
    /// No object casts shadows: nothing is ever occluded.
    Nothing,
    /// Only the shadow casters.
    Casters(CommittedScene),
}

/// The Embree accelerator. Immutable after [`new`](EmbreeAccel::new); `Send + Sync`,
/// queried by all render threads at once (Embree queries on committed scenes are
/// thread-safe).
pub struct EmbreeAccel {
    rays: CommittedScene,
    shadows: Shadows,
    /// The shadow casters' triangles with a box per motion key, for the exact
    /// occlusion test at one time.
    occluders: UserScene<TimeBoxes>,
    /// The analytic method's candidate slabs, and Embree's BVH over their boxes.
    slabs: Slabs,
    slab_boxes: BoxScene,
    stats: BuildStats,
    options: EmbreeOptions,
    /// Last: every scene above holds a clone anyway; kept for its memory counter.
    device: Device,
}

impl EmbreeAccel {
    /// Builds the accelerator for `scene` with [`EmbreeOptions::default`].
    pub fn new(scene: &Scene) -> Result<Self> {
        Self::with_options(scene, EmbreeOptions::default())
    }

    /// Builds the accelerator for `scene`. Copies the vertex and index buffers into
    /// Embree and shares the meshes (`Arc`) for the exact tests: `scene` may be
    /// dropped afterwards.
    ///
    /// Errors: [`Error::Invalid`] for meshes Embree cannot take (non-finite
    /// vertices, more than 129 motion keys, bad indices), [`Error::Internal`] for
    /// Embree device errors.
    pub fn with_options(scene: &Scene, options: EmbreeOptions) -> Result<Self> {
        let start = Instant::now();
        validate(scene)?;
        let device = Device::new()?;
        let ray_config = SceneConfig { robust: options.robust, quality: options.ray_quality };
        let mut rays = SceneBuilder::new(&device, ray_config)?;
        let casters = scene.objects.iter().filter(|o| o.casts_shadows).count();
        let mut shadows = if casters > 0 && casters < scene.objects.len() {
            Some(SceneBuilder::new(&device, ray_config)?)
        } else {
            None
        };
        let mut occluders = Vec::with_capacity(casters);
        for (index, object) in scene.objects.iter().enumerate() {
            let mesh = &object.mesh;
            if mesh.triangle_count() == 0 {
                continue;
            }
            let id = index as u32;
            let geometry = Geometry::triangles(&device, mesh.keys(), mesh.triangles(), options.ray_quality)?;
            rays.attach(&geometry, id)?;
            if let (Some(shadows), true) = (shadows.as_mut(), object.casts_shadows) {
                shadows.attach(&geometry, id)?;
            }
            if object.casts_shadows {
                occluders.push((id, TimeBoxes::new(std::sync::Arc::clone(mesh))));
            }
        }
        let rays = rays.commit()?;
        let shadows = match shadows {
            Some(builder) => Shadows::Casters(builder.commit()?),
            None if casters == 0 => Shadows::Nothing,
            None => Shadows::All,
        };
        let candidate_config = SceneConfig { robust: options.robust, quality: options.candidate_quality };
        let occluders = UserScene::build(&device, candidate_config, occluders)?;
        let slabs = crate::accel::slabs::for_scene(scene, options.cull_back_faces);
        let slab_boxes = BoxScene::build(&device, candidate_config, slabs.boxes().to_vec())?;
        let own_bytes: u64 = occluders.primitives().map(TimeBoxes::memory_bytes).sum::<u64>()
            + slabs.memory_bytes();
        let stats = BuildStats {
            build_seconds: start.elapsed().as_secs_f64(),
            memory_bytes: device.memory_bytes() + own_bytes,
        };
        Ok(EmbreeAccel { rays, shadows, occluders, slabs, slab_boxes, stats, options, device })
    }

    /// The options this accelerator was built with.
    pub fn options(&self) -> EmbreeOptions {
        self.options
    }

    /// The most bytes Embree held at once during the build (BVH builders need
    /// temporary memory beyond what the finished scenes keep).
    pub fn peak_memory_bytes(&self) -> u64 {
        self.device.peak_memory_bytes()
    }
}

/// Rejects what Embree cannot take, naming the object.
fn validate(scene: &Scene) -> Result<()> {
    if scene.objects.len() >= u32::MAX as usize {
        return Err(Error::invalid_at(&scene.source, None, "too many objects for Embree"));
    }
    for object in &scene.objects {
        let mesh = &object.mesh;
        let bad = |message: String| Error::invalid_at(&scene.source, None, format!("object `{}`: {message}", crate::error::printable(&object.name)));
        // (Key lengths and indices are consistent by construction.)
        if mesh.keys().len() > MAX_TIME_STEPS {
            return Err(bad(format!("{} motion keys; Embree takes at most {MAX_TIME_STEPS}", mesh.keys().len())));
        }
        if mesh.triangle_count() as u64 * mesh.segments().max(1) as u64 >= u32::MAX as u64 {
            return Err(bad("too many triangles × motion segments for Embree".into()));
        }
        if mesh.keys().iter().flatten().any(|p| !p.is_finite()) {
            return Err(bad("a vertex position is not finite".into()));
        }
    }
    Ok(())
}

impl Accel for EmbreeAccel {

    fn occluded_exact(&self, ray: &Ray) -> bool {
        if !(ray.tmax > ray.tmin) || !ray.time.is_finite() || !ray.origin.is_finite() || !ray.dir.is_finite() || ray.dir == Vec3::ZERO {
            return false;
        }
        let query = OcclusionQuery {
            origin: ray.origin.as_dvec3(),
            dir: ray.dir.as_dvec3(),
            tmin: ray.tmin as f64,
            tmax: ray.tmax as f64,
            time: ray.time as f64,
            hit: false,
        };
        // Embree culls by the f32 boxes interpolated to the ray's time; their
        // padding (see `TimeBoxes::bounds`) makes that safe. `tmax` may be infinite.
        let tmax = if ray.tmax.is_finite() { ray.tmax.next_up() } else { f32::INFINITY };
        self.occluders.query(ray.origin, ray.dir, tmax, ray.time, query).hit
    }

    fn intersect(&self, ray: &Ray) -> Option<Hit> {
        self.rays.intersect1(ray)
    }

    fn occluded(&self, ray: &Ray) -> bool {
        match &self.shadows {
            Shadows::All => self.rays.occluded1(ray),
            Shadows::Nothing => false,
            Shadows::Casters(scene) => scene.occluded1(ray),
        }
    }

    fn slabs(&self) -> &Slabs {
        &self.slabs
    }

    fn slabs_in_rect(&self, rect: Rect2, out: &mut Vec<u32>) {
        self.slab_boxes.query(rect, out);
    }

    fn name(&self) -> &'static str {
        "embree"
    }

    fn build_stats(&self) -> BuildStats {
        self.stats
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::{MotionMesh, Shutter};
    use crate::scene::{Albedo, Camera, Material, Object, Outputs, RenderSettings};

    fn scene_of(objects: Vec<Object>) -> Scene {
        Scene {
            source: "test.toml".into(),
            camera: Camera { fov_y: 1.0 },
            shutter: Shutter { open: 0.0, close: 1.0 },
            objects,
            lights: vec![],
            background: Vec3::ZERO,
            settings: RenderSettings::default(),
            outputs: Outputs::default(),
            inputs: Vec::new(),
        }
    }

    fn object(name: &str, keys: Vec<Vec<Vec3>>, triangles: Vec<[u32; 3]>, casts_shadows: bool) -> Object {
        Object {
            name: name.into(),
            mesh: MotionMesh::new(keys, triangles).unwrap().into(),
            material: Material { albedo: Albedo::Constant(Vec3::ONE), specular: None },
            casts_shadows,
        }
    }

    fn tri_at(z: f32, dx: f32) -> Vec<Vec3> {
        vec![Vec3::new(-1.0 + dx, -1.0, z), Vec3::new(1.0 + dx, -1.0, z), Vec3::new(dx, 1.0, z)]
    }

    #[test]
    fn accel_is_send_and_sync() {
        fn check<T: Send + Sync>() {}
        check::<EmbreeAccel>();
    }

    #[test]
    fn moving_triangle_has_one_candidate_per_segment_it_sweeps() {
        // Two segments: left to centre, centre to right.
        let keys = vec![tri_at(-2.0, -4.0), tri_at(-2.0, 0.0), tri_at(-2.0, 4.0)];
        let scene = scene_of(vec![object("m", keys, vec![[0, 1, 2]], true)]);
        let accel = EmbreeAccel::new(&scene).unwrap();
        // The slabs of the point straight ahead: both segments; of (-0.52, 0) (inside
        // the view window, half a width 0.546 or more): the first only.
        let segments_at = |x: f32| {
            let mut out = vec![];
            accel.slabs_in_rect([x, 0.0, x, 0.0], &mut out);
            let mut segs: Vec<u16> = out.iter().map(|&i| accel.slabs().key_of(i).segment).collect();
            segs.sort();
            segs.dedup();
            segs
        };
        assert_eq!(segments_at(0.0), vec![0, 1]);
        assert_eq!(segments_at(-0.52), vec![0]);
        // Rays at one time follow the motion.
        let ray = |x: f32, time: f32| Ray { origin: Vec3::ZERO, dir: Vec3::new(x, 0.0, -1.0), tmin: 0.0, tmax: f32::INFINITY, time };
        assert!(accel.intersect(&ray(-2.0, 0.0)).is_some());
        assert!(accel.intersect(&ray(-2.0, 1.0)).is_none());
        let hit = accel.intersect(&ray(2.0, 1.0)).expect("hit at t = 1");
        assert!((hit.distance - 2.0).abs() < 1e-5, "{hit:?}");
        assert!(accel.intersect(&ray(0.0, 0.5)).is_some());
    }

    #[test]
    fn shadows_skip_non_casters() {
        let scene = scene_of(vec![
            object("caster", vec![tri_at(-2.0, 0.0)], vec![[0, 1, 2]], true),
            object("ghost", vec![tri_at(-1.0, 3.0)], vec![[0, 1, 2]], false),
        ]);
        let accel = EmbreeAccel::new(&scene).unwrap();
        let ray = |x: f32| Ray { origin: Vec3::ZERO, dir: Vec3::new(x, 0.0, -1.0), tmin: 0.0, tmax: f32::INFINITY, time: 0.5 };
        assert!(accel.occluded(&ray(0.0)));
        assert!(!accel.occluded(&ray(3.0)), "the ghost casts no shadow");
        assert_eq!(accel.intersect(&ray(3.0)).map(|h| h.object), Some(1), "but it is visible");
        let only_ghost = scene_of(vec![object("ghost", vec![tri_at(-1.0, 0.0)], vec![[0, 1, 2]], false)]);
        let accel = EmbreeAccel::new(&only_ghost).unwrap();
        assert!(!accel.occluded(&ray(0.0)));
        assert!(accel.intersect(&ray(0.0)).is_some());
    }

    #[test]
    fn bad_meshes_are_invalid_input() {
        let nan = scene_of(vec![object("n", vec![vec![Vec3::NAN, Vec3::X, Vec3::Y]], vec![[0, 1, 2]], true)]);
        let err = EmbreeAccel::new(&nan).err().expect("a NaN vertex");
        assert!(matches!(err, Error::Invalid { .. }) && err.to_string().contains("object `n`"), "{err}");
        let keys = scene_of(vec![object("k", vec![tri_at(-1.0, 0.0); MAX_TIME_STEPS + 1], vec![[0, 1, 2]], true)]);
        assert!(matches!(EmbreeAccel::new(&keys), Err(Error::Invalid { .. })));
        let most = scene_of(vec![object("k", vec![tri_at(-1.0, 0.0); MAX_TIME_STEPS], vec![[0, 1, 2]], true)]);
        assert!(EmbreeAccel::new(&most).is_ok(), "129 keys is Embree's limit, allowed");
    }

    #[test]
    fn empty_scenes_and_meshes_answer_nothing() {
        let scene = scene_of(vec![object("e", vec![vec![]], vec![], true)]);
        let accel = EmbreeAccel::new(&scene).unwrap();
        let mut out = vec![];
        accel.slabs_in_rect([-1e30, -1e30, 1e30, 1e30], &mut out);
        assert!(out.is_empty());
        let ray = Ray { origin: Vec3::ZERO, dir: -Vec3::Z, tmin: 0.0, tmax: f32::INFINITY, time: 0.0 };
        assert!(accel.intersect(&ray).is_none());
        assert!(!accel.occluded(&ray));
    }

    #[test]
    fn degenerate_rays_hit_nothing() {
        let scene = scene_of(vec![object("t", vec![tri_at(-2.0, 0.0)], vec![[0, 1, 2]], true)]);
        let accel = EmbreeAccel::new(&scene).unwrap();
        let mut out = vec![];
        accel.slabs_in_rect([f32::NAN, 0.0, f32::NAN, 0.0], &mut out);
        accel.slabs_in_rect([1.0, 1.0, 0.0, 0.0], &mut out);
        assert!(out.is_empty(), "NaN or inverted rectangles meet nothing");
        let base = Ray { origin: Vec3::ZERO, dir: -Vec3::Z, tmin: 0.0, tmax: f32::INFINITY, time: 0.5 };
        assert!(accel.intersect(&base).is_some());
        assert!(accel.intersect(&Ray { tmax: 1.0, ..base }).is_none(), "hit beyond tmax");
        assert!(accel.intersect(&Ray { tmin: 3.0, ..base }).is_none(), "hit before tmin");
        assert!(accel.intersect(&Ray { time: f32::NAN, ..base }).is_some(), "NaN time is clamped to 0");
        assert!(accel.intersect(&Ray { dir: Vec3::ZERO, ..base }).is_none());
        assert!(!accel.occluded(&Ray { tmin: f32::NAN, ..base }));
    }

    #[test]
    fn build_stats_count_embree_memory() {
        let n = 2000u32;
        let keys: Vec<Vec<Vec3>> = (0..3)
            .map(|k| (0..3 * n).map(|i| Vec3::new(i as f32 * 0.01, (i % 3) as f32 + k as f32, -5.0)).collect())
            .collect();
        let triangles = (0..n).map(|t| [3 * t, 3 * t + 1, 3 * t + 2]).collect();
        let scene = scene_of(vec![object("s", keys, triangles, true)]);
        let accel = EmbreeAccel::new(&scene).unwrap();
        let stats = accel.build_stats();
        // At least the vertex buffers (3 keys × 6000 vertices × 12 bytes) and boxes.
        let floor = 3 * 3 * n as u64 * 12 + 2 * n as u64 * 24;
        assert!(stats.memory_bytes > floor, "{stats:?} vs {floor}");
        assert!(stats.memory_bytes < 200 * floor, "{stats:?}");
        assert!(stats.build_seconds > 0.0);
        assert!(accel.peak_memory_bytes() >= accel.device.memory_bytes());
    }

    #[test]
    fn a_panic_in_a_candidate_callback_resumes_after_the_query() {
        // `visit` is panic-free; force a panic through a primitive type of our own to
        // check the trampoline parks it and `query` resumes it on the Rust side.
        struct Panicky;
        impl scene::UserPrimitives for Panicky {
            type Query = u32;
            fn count(&self) -> u32 {
                1
            }
            fn bounds(&self, _prim: u32, _step: u32) -> (Vec3, Vec3) {
                (Vec3::splat(-1.0), Vec3::splat(1.0))
            }
            fn visit(&self, _prim: u32, query: &mut u32) -> bool {
                *query += 1;
                panic!("boom");
            }
        }
        let device = Device::new().unwrap();
        let scene = UserScene::build(&device, SceneConfig::default(), vec![(0, Panicky)]).unwrap();
        let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| scene.query(Vec3::Z * 5.0, -Vec3::Z, f32::INFINITY, 0.0, 0)));
        let payload = result.expect_err("the panic must come back");
        assert_eq!(payload.downcast_ref::<&str>(), Some(&"boom"));
    }
}
