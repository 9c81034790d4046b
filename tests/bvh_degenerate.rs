//! The BVH on degenerate and extreme inputs, each checked against the brute force
//! and the `f64` swept-box reference: empty scenes, one triangle, zero-area
//! triangles, coincident centroids (and the tie-breaking of equal distances), huge
//! and tiny coordinates, axis-parallel rays in box faces, rays starting inside
//! boxes, many motion segments, deep trees, invalid meshes.

mod bvh_support;

use bvh_support::*;
use glam::{Quat, Vec3};
use staa::accel::brute::BruteForce;
use staa::accel::bvh::{Bvh, BvhOptions};
use staa::accel::{self, Accel, Candidate, Ray};
use staa::geometry::MotionMesh;
use staa::scene::{AccelKind, Scene};

fn ray(origin: Vec3, dir: Vec3, time: f32) -> Ray {
    Ray { origin, dir, tmin: 0.0, tmax: f32::INFINITY, time }
}

/// Random rays through every check; panics with the failing ray.
fn check_random(scene: &Scene, seed: u64, rays: usize) -> Stats {
    let mut rng = Rng(seed);
    check_scene(scene, &mut rng, rays).unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn bvh_is_send_sync_and_built_by_accel_build() {
    fn assert_send_sync<T: Send + Sync>() {}
    assert_send_sync::<Bvh>();
    let s = scene(vec![object("t", vec![vec![Vec3::ZERO, Vec3::X, Vec3::Y]], vec![[0, 1, 2]], true)]);
    let a = accel::build(&s, AccelKind::Bvh).unwrap();
    assert_eq!(a.name(), "bvh");
    let st = a.build_stats();
    assert!(st.memory_bytes > 0 && st.build_seconds >= 0.0, "{st:?}");
}

#[test]
fn only_moving_geometry_gets_linear_motion_bounds() {
    let mut rng = Rng(30);
    let still = scene(vec![random_object(&mut rng, "still", 0, 200, Motion::Jitter, true)]);
    let info = Bvh::new(&still).unwrap().info();
    assert_eq!(info.moving_nodes, 0, "{info:?}");
    assert!(info.nodes > 1);
    let moving = scene(vec![
        random_object(&mut rng, "still", 0, 200, Motion::Jitter, true),
        random_object(&mut rng, "spin", 4, 200, Motion::Spin, true),
    ]);
    let info = Bvh::new(&moving).unwrap().info();
    assert!(info.moving_nodes > 0 && info.moving_nodes < info.nodes, "{info:?}");
    let swept = Bvh::with_options(&moving, &BvhOptions { motion_bounds: false, ..Default::default() }).unwrap().info();
    assert_eq!(swept.moving_nodes, 0, "{swept:?}");
    assert!(swept.node_bytes < info.node_bytes);
}

#[test]
fn empty_scenes_answer_nothing() {
    let empties = [
        scene(vec![]),
        scene(vec![object("none", vec![vec![]], vec![], true)]),
        scene(vec![object("no-tris", vec![vec![Vec3::ZERO; 3], vec![Vec3::ONE; 3]], vec![], true)]),
    ];
    for s in &empties {
        let bvh = Bvh::new(s).unwrap();
        assert_eq!(bvh.info().primitives, 0);
        assert!(candidates_of(&bvh, Vec3::NEG_Z).is_empty());
        assert!(bvh.intersect(&ray(Vec3::ZERO, Vec3::NEG_Z, 0.5)).is_none());
        assert!(!bvh.occluded(&ray(Vec3::ZERO, Vec3::NEG_Z, 0.5)));
    }
}

#[test]
fn one_triangle_static_and_moving() {
    let tri = vec![Vec3::new(-1.0, -1.0, -2.0), Vec3::new(1.0, -1.0, -2.0), Vec3::new(0.0, 1.0, -2.0)];
    let moved: Vec<Vec3> = tri.iter().map(|&p| p + Vec3::new(4.0, 0.0, -1.0)).collect();
    let stat = scene(vec![object("s", vec![tri.clone()], vec![[0, 1, 2]], true)]);
    let bvh = Bvh::new(&stat).unwrap();
    let h = bvh.intersect(&ray(Vec3::ZERO, Vec3::NEG_Z, 0.3)).expect("hit");
    assert_eq!((h.object, h.triangle), (0, 0));
    assert!((h.distance - 2.0).abs() < 1e-6);
    assert!(bvh.occluded(&ray(Vec3::ZERO, Vec3::NEG_Z, 0.3)));
    assert_eq!(candidates_of(&bvh, Vec3::NEG_Z), vec![Candidate { object: 0, triangle: 0, segment: 0 }]);
    assert!(candidates_of(&bvh, Vec3::Z).is_empty(), "behind the eye");
    check_random(&stat, 1, 2000);

    // Moving: at t = 0 it is in front of the eye, at t = 1 it has left.
    let mov = scene(vec![object("m", vec![tri, moved], vec![[0, 1, 2]], true)]);
    let bvh = Bvh::new(&mov).unwrap();
    assert!(bvh.intersect(&ray(Vec3::ZERO, Vec3::NEG_Z, 0.0)).is_some());
    assert!(bvh.intersect(&ray(Vec3::ZERO, Vec3::NEG_Z, 1.0)).is_none());
    assert_eq!(candidates_of(&bvh, Vec3::NEG_Z), vec![Candidate { object: 0, triangle: 0, segment: 0 }]);
    check_random(&mov, 2, 2000);
}

#[test]
fn zero_area_triangles() {
    let mut rng = Rng(11);
    let mut keys = vec![Vec::new(), Vec::new()];
    let mut tris = Vec::new();
    for i in 0..200u32 {
        let a = rng.vec3(-2.0, 2.0);
        let b = rng.vec3(-2.0, 2.0);
        let off = rng.vec3(-0.3, 0.3);
        // A point, a repeated vertex, a collinear triple, an axis-aligned sliver.
        let pts = match i % 4 {
            0 => [a, a, a],
            1 => [a, b, a],
            2 => [a, b, a + (b - a) * 0.25],
            _ => [a, Vec3::new(b.x, a.y, a.z), Vec3::new(a.x + 0.5 * (b.x - a.x), a.y, a.z)],
        };
        let base = keys[0].len() as u32;
        for p in pts {
            keys[0].push(p);
            keys[1].push(p + off);
        }
        tris.push([base, base + 1, base + 2]);
    }
    let s = scene(vec![
        object("moving-slivers", keys.clone(), tris.clone(), true),
        object("static-slivers", vec![keys[0].clone()], tris, true),
    ]);
    check_random(&s, 3, 2000);
}

#[test]
fn coincident_centroids_and_equal_distances() {
    // 1500 copies of one triangle: every split fails, every hit ties. The
    // brute force keeps the lowest triangle; so must the BVH.
    let tri = [Vec3::new(-1.0, -1.0, -3.0), Vec3::new(1.0, -1.0, -3.0), Vec3::new(0.0, 1.0, -3.0)];
    let n = 1500u32;
    let mut verts = Vec::new();
    let mut tris = Vec::new();
    for i in 0..n {
        verts.extend_from_slice(&tri);
        tris.push([3 * i, 3 * i + 1, 3 * i + 2]);
    }
    // And a second object of rotated copies around the same centroid, moving.
    let c = (tri[0] + tri[1] + tri[2]) / 3.0;
    let mut k0 = Vec::new();
    let mut k1 = Vec::new();
    let mut tris2 = Vec::new();
    for i in 0..300u32 {
        let q = Quat::from_rotation_z(i as f32 * 0.02);
        // Behind the copies, so that the copies win clearly.
        let back = Vec3::new(0.0, 0.0, -0.5);
        for p in tri {
            k0.push(c + q * (p - c) + back);
            k1.push(c + q * (p - c) + back);
        }
        tris2.push([3 * i, 3 * i + 1, 3 * i + 2]);
    }
    let s = scene(vec![object("copies", vec![verts], tris, true), object("fan", vec![k0, k1], tris2, false)]);
    let bvh = Bvh::new(&s).unwrap();
    let brute = BruteForce::new(&s);
    let r = ray(Vec3::ZERO, Vec3::new(0.01, -0.02, -1.0), 0.5);
    let h = bvh.intersect(&r).expect("hit");
    assert_eq!((h.object, h.triangle), (0, 0), "lowest index wins a tie");
    assert!(same_hit(&Some(h), &brute.intersect(&r)));
    assert_eq!(candidates_of(&bvh, r.dir).len(), n as usize + 300, "every copy is a candidate");
    check_random(&s, 4, 300);
}

fn scaled_scene(scale: f32, seed: u64) -> Scene {
    let mut rng = Rng(seed);
    let mut objects = Vec::new();
    for (i, (k, motion)) in [(0, Motion::Jitter), (3, Motion::Jitter), (8, Motion::Spin)].into_iter().enumerate() {
        let mut o = random_object(&mut rng, &format!("o{i}"), k, 40, motion, true);
        let keys = o.mesh.keys().iter().map(|key| key.iter().map(|p| *p * scale).collect()).collect();
        o.mesh = MotionMesh::new(keys, o.mesh.triangles().to_vec()).unwrap().into();
        objects.push(o);
    }
    scene(objects)
}

#[test]
fn huge_and_tiny_coordinates() {
    for (scale, seed) in [(1e30f32, 5u64), (1e18, 6), (1e-30, 7), (1e-38, 8), (3e5, 9)] {
        let s = scaled_scene(scale, seed);
        let stats = check_random(&s, seed, 400);
        assert!(stats.hits > 0, "scale {scale}: {stats:?}");
    }
}

#[test]
fn axis_parallel_rays_in_box_faces() {
    // Axis-aligned triangles on an integer grid: their boxes are flat, and rays
    // along the axes run exactly in their planes and along their edges.
    let mut keys = vec![Vec::new(), Vec::new()];
    let mut static_keys = Vec::new();
    let mut tris = Vec::new();
    let mut n = 0u32;
    for x in -2..=2 {
        for y in -2..=2 {
            let (x, y) = (x as f32, y as f32);
            let z = -3.0 - (x + y).abs();
            let pts = [Vec3::new(x, y, z), Vec3::new(x + 1.0, y, z), Vec3::new(x, y + 1.0, z)];
            for p in pts {
                keys[0].push(p);
                keys[1].push(p + Vec3::new(0.0, 0.0, 1.0));
                static_keys.push(p);
            }
            // And one standing in the plane x = const.
            let pts = [Vec3::new(x, y, z), Vec3::new(x, y + 1.0, z), Vec3::new(x, y, z - 1.0)];
            for p in pts {
                keys[0].push(p);
                keys[1].push(p);
                static_keys.push(p);
            }
            tris.push([n, n + 1, n + 2]);
            tris.push([n + 3, n + 4, n + 5]);
            n += 6;
        }
    }
    let s = scene(vec![
        object("moving-grid", keys, tris.clone(), true),
        object("static-grid", vec![static_keys], tris, false),
    ]);
    let bvh = Bvh::new(&s).unwrap();
    let brute = BruteForce::new(&s);
    let mut count = 0;
    for x in -6..=6 {
        for y in -6..=6 {
            for z in [-12.0f32, -4.0, -3.5, -3.0, 0.0, 3.0] {
                let o = Vec3::new(x as f32 * 0.5, y as f32 * 0.5, z);
                for axis in 0..3 {
                    for sign in [1.0f32, -1.0] {
                        for zero in [0.0f32, -0.0] {
                            let mut d = Vec3::splat(zero);
                            d[axis] = sign;
                            count += check_candidates(&bvh, &s, o, d).unwrap();
                            for t in [0.0, 0.5, 1.0] {
                                check_ray(&bvh, &brute, &ray(o, d, t)).unwrap();
                            }
                        }
                    }
                }
            }
        }
    }
    assert!(count > 0);
    check_random(&s, 14, 1000);
}

#[test]
fn spinning_door_with_many_segments() {
    // A door of 2 x 60 triangles spinning a full turn with 128 segments, next to
    // a static floor: time splits matter, and results must not change.
    let mut rest = Vec::new();
    let mut tris = Vec::new();
    for i in 0..=60u32 {
        let y = i as f32 / 60.0 * 2.0 - 1.0;
        rest.push(Vec3::new(0.0, y, -5.0));
        rest.push(Vec3::new(1.0, y, -5.0));
        if i > 0 {
            let b = 2 * i;
            tris.push([b - 2, b - 1, b]);
            tris.push([b - 1, b + 1, b]);
        }
    }
    let k = 128u32;
    let keys: Vec<Vec<Vec3>> = (0..=k)
        .map(|j| {
            let q = Quat::from_rotation_y(std::f32::consts::TAU * j as f32 / k as f32);
            rest.iter().map(|&p| Vec3::new(0.0, 0.0, -5.0) + q * (p - Vec3::new(0.0, 0.0, -5.0))).collect()
        })
        .collect();
    let floor = object(
        "floor",
        vec![vec![Vec3::new(-5.0, -1.0, 0.0), Vec3::new(5.0, -1.0, 0.0), Vec3::new(0.0, -1.0, -10.0)]],
        vec![[0, 1, 2]],
        true,
    );
    let s = scene(vec![object("door", keys, tris, true), floor]);
    let stats = check_random(&s, 17, 200);
    assert!(stats.hits > 0);
    for opts in [
        BvhOptions::default(),
        BvhOptions { time_splits: false, ..Default::default() },
        BvhOptions { motion_bounds: false, ..Default::default() },
    ] {
        let bvh = Bvh::with_options(&s, &opts).unwrap();
        let brute = BruteForce::new(&s);
        let mut rng = Rng(18);
        for _ in 0..500 {
            let (o, d) = random_ray(&mut rng, &s);
            check_ray(&bvh, &brute, &ray(o, d, random_time(&mut rng, &s))).unwrap();
        }
    }
}

#[test]
fn geometric_nesting_builds_a_deep_but_bounded_tree() {
    // Nested triangles shrinking geometrically around one point push SAH towards
    // one-sided splits; the depth cap must keep traversal within its stack. (The
    // smallest stays above 1e-3 of its distance from the ray origins, where the
    // `f64` test is accurate: see `ill_conditioned_distances_stay_close`.)
    let mut verts = Vec::new();
    let mut tris = Vec::new();
    for i in 0..1500u32 {
        let s = 0.996f32.powi(i as i32);
        verts.push(Vec3::new(-s, -s, -2.0 - s));
        verts.push(Vec3::new(s, -s, -2.0));
        verts.push(Vec3::new(0.0, s, -2.0 + s));
        tris.push([3 * i, 3 * i + 1, 3 * i + 2]);
    }
    let s = scene(vec![object("nest", vec![verts], tris, true)]);
    let bvh = Bvh::new(&s).unwrap();
    assert!(bvh.info().max_depth < 80, "{:?}", bvh.info());
    check_random(&s, 19, 300);
}

#[test]
fn parity_holds_for_a_scene_seen_from_far_away() {
    // A unit-size scene seen from 1e5 away: distances dwarf the boxes, and the
    // exact test still agrees bit for bit.
    let s = scaled_scene(1.0, 12);
    let bvh = Bvh::new(&s).unwrap();
    let brute = BruteForce::new(&s);
    let mut rng = Rng(13);
    let mut hits = 0;
    for _ in 0..300 {
        let far = rng.unit() * 1e5;
        let target = point_on_scene(&mut rng, &s, 0.5).unwrap();
        let d = target - far;
        check_candidates(&bvh, &s, far, d).unwrap();
        hits += check_ray(&bvh, &brute, &ray(far, d, rng.f32())).unwrap() as usize;
    }
    assert!(hits > 100, "{hits}");
}

#[test]
fn ill_conditioned_distances_stay_close() {
    // `ray_triangle_f64` measures from the ray origin, so for a triangle of size h
    // at distance R its distance carries a relative error of about ε·(R/h)². Past
    // R/h ≈ 1e6 that error exceeds the box padding and the brute force's "closest"
    // hit among nearly coincident triangles is noise (its distance can even fall
    // outside the triangle's box); the BVH may then pick another of them. What
    // must hold: hit or miss agree, the distances agree to the error bound,
    // candidates and occlusion (which do not prune by distance) are exact.
    let near = scaled_scene(1.0, 12);
    let brute = BruteForce::new(&near);
    let bvh = Bvh::new(&near).unwrap();
    let mut rng = Rng(13);
    let (mut hits, mut inexact) = (0, 0);
    for _ in 0..300 {
        let far = rng.unit() * 2e6;
        let target = point_on_scene(&mut rng, &near, 0.5).unwrap();
        let d = target - far;
        let t = rng.f32();
        check_candidates(&bvh, &near, far, d).unwrap();
        let r = ray(far, d, t);
        assert_eq!(bvh.occluded(&r), brute.occluded(&r), "{r:?}");
        match (bvh.intersect(&r), brute.intersect(&r)) {
            (None, None) => {}
            (Some(a), Some(b)) => {
                hits += 1;
                inexact += !same_hit(&Some(a), &Some(b)) as usize;
                assert!((a.distance - b.distance).abs() <= 1e-2 * b.distance, "{r:?}: {a:?} {b:?}");
            }
            (a, b) => panic!("{r:?}: bvh {a:?}, brute {b:?}"),
        }
    }
    assert!(hits > 100, "{hits}");
    eprintln!("{hits} hits, {inexact} not bit-identical");
}

/// Meshes the BVH could not index safely cannot be built at all (the checked
/// constructor of `MotionMesh`), so no backend has to re-validate them.
#[test]
fn invalid_meshes_cannot_be_built() {
    let e = MotionMesh::new(vec![vec![Vec3::ZERO, Vec3::X, Vec3::Y]], vec![[0, 1, 3]]).unwrap_err();
    assert!(e.to_string().contains("vertex"), "{e}");
    assert!(MotionMesh::new(vec![vec![Vec3::ZERO, Vec3::X, Vec3::Y], vec![Vec3::ZERO]], vec![[0, 1, 2]]).is_err());
    assert!(MotionMesh::new(vec![], vec![[0, 1, 2]]).is_err());
}

#[test]
fn non_finite_vertices_do_not_break_the_build() {
    let verts = vec![
        Vec3::new(f32::NAN, 0.0, -1.0),
        Vec3::new(f32::INFINITY, 0.0, -1.0),
        Vec3::new(0.0, 1.0, -1.0),
        Vec3::new(-1.0, -1.0, -2.0),
        Vec3::new(1.0, -1.0, -2.0),
        Vec3::new(0.0, 1.0, -2.0),
    ];
    let s = scene(vec![object("nan", vec![verts], vec![[0, 1, 2], [3, 4, 5], [0, 4, 5]], true)]);
    let bvh = Bvh::new(&s).unwrap();
    let brute = BruteForce::new(&s);
    let mut rng = Rng(20);
    for _ in 0..300 {
        let d = rng.unit();
        check_ray(&bvh, &brute, &ray(Vec3::ZERO, d, 0.5)).unwrap();
    }
    assert!(bvh.intersect(&ray(Vec3::ZERO, Vec3::new(0.0, -0.1, -1.0), 0.5)).is_some());
}
