//! The BVH against the brute force on random scenes (property tests).
//!
//! Random triangle soups with random motion (jitter and spins), a mix of segment
//! counts per object (static included), some non-shadow-casting objects and
//! degenerate triangles; random rays of every kind (see `bvh_support::random_ray`).
//! For every ray: candidates ⊇ the exact `f64` swept-box set and ⊇ every triangle
//! hit at sampled times of each segment; `intersect` equals the brute force bit for
//! bit and `occluded` agrees, at random times (segment ends, shutter ends, outside
//! the shutter and NaN included). `STAA_BVH_CASES` sets the number of scenes.

mod bvh_support;

use bvh_support::*;
use proptest::prelude::*;
use staa::accel::brute::BruteForce;
use staa::accel::bvh::{Bvh, BvhOptions};
use staa::accel::{Accel, Ray};

#[derive(Debug, Clone)]
struct ObjectSpec {
    segments: u32,
    triangles: usize,
    spin: bool,
    shadow: bool,
}

fn object_spec() -> impl Strategy<Value = ObjectSpec> {
    (prop::sample::select(vec![0u32, 0, 1, 2, 3, 4, 5, 8, 32]), 1usize..60, any::<bool>(), prop::bool::weighted(0.8))
        .prop_map(|(segments, triangles, spin, shadow)| ObjectSpec { segments, triangles, spin, shadow })
}

fn build_scene(specs: &[ObjectSpec], seed: u64) -> Scene {
    let mut rng = Rng(seed);
    let objects = specs
        .iter()
        .enumerate()
        .map(|(i, s)| {
            let motion = if s.spin { Motion::Spin } else { Motion::Jitter };
            random_object(&mut rng, &format!("o{i}"), s.segments, s.triangles, motion, s.shadow)
        })
        .collect();
    scene(objects)
}

use staa::scene::Scene;

proptest! {
    #![proptest_config(ProptestConfig { cases: cases(24), ..ProptestConfig::default() })]

    #[test]
    fn bvh_matches_brute_force(specs in prop::collection::vec(object_spec(), 1..6), seed in any::<u64>()) {
        let scene = build_scene(&specs, seed);
        let mut rng = Rng(seed ^ 0x5eed);
        let stats = check_scene(&scene, &mut rng, 250).map_err(TestCaseError::fail)?;
        prop_assert!(stats.rays == 1000);
    }

    #[test]
    fn other_tree_shapes_match_brute_force(specs in prop::collection::vec(object_spec(), 1..4), seed in any::<u64>()) {
        // The same checks on trees built from spatial splits only, with swept
        // boxes instead of linear motion bounds, with two bins and leaves of one
        // primitive, and with big leaves.
        let scene = build_scene(&specs, seed);
        let brute = BruteForce::new(&scene);
        for opts in [
            BvhOptions { time_splits: false, ..BvhOptions::default() },
            BvhOptions { motion_bounds: false, parallel: false, ..BvhOptions::default() },
            BvhOptions { bins: 2, max_leaf: 1, ..BvhOptions::default() },
            BvhOptions { max_leaf: 15, traversal_cost: 100.0, ..BvhOptions::default() },
        ] {
            let bvh = Bvh::with_options(&scene, &opts).map_err(|e| TestCaseError::fail(e.to_string()))?;
            let mut rng = Rng(seed ^ 0xface);
            for _ in 0..100 {
                let (o, d) = random_ray(&mut rng, &scene);
                check_candidates(&bvh, &scene, o, d).map_err(TestCaseError::fail)?;
                let (tmin, tmax) = random_extent(&mut rng);
                let ray = Ray { origin: o, dir: d, tmin, tmax, time: random_time(&mut rng, &scene) };
                check_ray(&bvh, &brute, &ray).map_err(TestCaseError::fail)?;
            }
        }
    }
}

/// The suite must see hits, misses and occlusion, or it tests little.
#[test]
fn random_scenes_exercise_hits_and_candidates() {
    let specs: Vec<ObjectSpec> =
        [(0, 50, false, true), (4, 40, true, false), (32, 30, true, true), (3, 50, false, true)]
            .iter()
            .map(|&(segments, triangles, spin, shadow)| ObjectSpec { segments, triangles, spin, shadow })
            .collect();
    let scene = build_scene(&specs, 7);
    let mut rng = Rng(99);
    let stats = check_scene(&scene, &mut rng, 1000).unwrap();
    assert!(stats.hits > stats.rays / 10, "{stats:?}");
    assert!(stats.hits < stats.rays, "{stats:?}");
    assert!(stats.candidates > 0);
    // The BVH must actually prune: far fewer candidates than primitives.
    let bvh = Bvh::new(&scene).unwrap();
    let mean = stats.candidates as f64 / 1000.0;
    assert!(mean < bvh.info().primitives as f64 / 4.0, "mean {mean} of {}", bvh.info().primitives);
}

/// A backend with one deliberate defect, to show the checks catch it.
struct Faulty<'a> {
    inner: &'a Bvh,
    /// Drop the last slab of every broad-phase query.
    drop_candidate: bool,
    /// Move every hit one ulp further away.
    nudge_hit: bool,
    /// Report no occlusion.
    never_occluded: bool,
}

impl Accel for Faulty<'_> {
    fn slabs(&self) -> &staa::accel::slabs::Slabs {
        self.inner.slabs()
    }
    fn slabs_in_rect(&self, rect: staa::accel::slabs::Rect2, out: &mut Vec<u32>) {
        self.inner.slabs_in_rect(rect, out);
        if self.drop_candidate {
            out.pop();
        }
    }
    fn intersect(&self, ray: &Ray) -> Option<staa::accel::Hit> {
        let mut h = self.inner.intersect(ray);
        if let (true, Some(h)) = (self.nudge_hit, h.as_mut()) {
            h.distance = f32::from_bits(h.distance.to_bits() + 1);
        }
        h
    }
    fn occluded(&self, ray: &Ray) -> bool {
        !self.never_occluded && self.inner.occluded(ray)
    }
    fn occluded_exact(&self, ray: &Ray) -> bool {
        self.occluded(ray)
    }
    fn name(&self) -> &'static str {
        "faulty"
    }
    fn build_stats(&self) -> staa::accel::BuildStats {
        self.inner.build_stats()
    }
}

/// The checks themselves must be able to fail: a backend that drops a candidate,
/// moves a hit by one ulp or misses an occluder is caught within a few rays.
#[test]
fn checks_detect_a_wrong_backend() {
    let specs = vec![ObjectSpec { segments: 2, triangles: 40, spin: false, shadow: true }];
    // The first seed from 3 whose object is in view (slabs exist to drop).
    let scene = (3..).map(|seed| build_scene(&specs, seed)).find(|s| !Bvh::new(s).unwrap().slabs().is_empty()).unwrap();
    let bvh = Bvh::new(&scene).unwrap();
    let brute = BruteForce::new(&scene);
    let base = Faulty { inner: &bvh, drop_candidate: false, nudge_hit: false, never_occluded: false };
    let faults = [
        Faulty { drop_candidate: true, ..base },
        Faulty { nudge_hit: true, ..base },
        Faulty { never_occluded: true, ..base },
    ];
    for (i, faulty) in faults.iter().enumerate() {
        let mut rng = Rng(5);
        let mut caught = false;
        for _ in 0..500 {
            let (o, d) = random_ray(&mut rng, &scene);
            let ray = Ray { origin: o, dir: d, tmin: 0.0, tmax: f32::INFINITY, time: rng.f32() };
            // The sound backend passes the same rays.
            check_candidates(&bvh, &scene, o, d).unwrap();
            check_ray(&bvh, &brute, &ray).unwrap();
            // An eye ray aimed at a point of a random triangle (inside the window
            // mostly), for the broad phase.
            let obj = &scene.objects[rng.below(scene.objects.len())].mesh;
            let aim = obj.triangle_at(rng.below(obj.triangle_count()) as u32, rng.f32()).iter().sum::<glam::Vec3>() / 3.0;
            check_candidates(&bvh, &scene, glam::Vec3::ZERO, aim).unwrap();
            if check_candidates(faulty, &scene, o, d).is_err()
                || check_candidates(faulty, &scene, glam::Vec3::ZERO, aim).is_err()
                || check_ray(faulty, &brute, &ray).is_err()
            {
                caught = true;
                break;
            }
        }
        assert!(caught, "fault {i} not detected");
    }
}
