//! The paper scenes in `scenes/` load into render space with exactly the numbers of
//! PAPER_SCENES.md: checked numerically on the loaded geometry and lights.

use glam::{DVec3, Vec3};
use staa::geometry::MotionMesh;
use staa::scene::{load_scene, Albedo, LightKind, Method, PixelFilterKind, Scene, TemporalFilter};
use std::path::PathBuf;

fn scene(name: &str) -> Scene {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenes").join(name);
    load_scene(&p, &[]).unwrap_or_else(|e| panic!("{name}: {e}"))
}

fn close(a: Vec3, b: DVec3, eps: f64) -> bool {
    (a.as_dvec3() - b).abs().max_element() <= eps
}

fn centre(m: &MotionMesh, key: usize) -> Vec3 {
    let k = &m.keys()[key];
    k.iter().copied().sum::<Vec3>() / k.len() as f32
}

/// Radiance of a Lambertian surface of `albedo` and unit normal `n` under the
/// scene's suns (no shadows), PAPER_SCENES: `a · E · max(0, n·l) / π`.
fn sun_radiance(s: &Scene, albedo: f64, n: DVec3) -> f64 {
    s.lights
        .iter()
        .filter(|l| l.kind == LightKind::Sun)
        .map(|l| {
            let k = l.at(0.5);
            albedo * k.intensity.x as f64 * n.dot(k.direction.as_dvec3()).max(0.0) / std::f64::consts::PI
        })
        .sum()
}

/// The geometric unit normal of triangle `t` at key `key`.
fn face_normal(m: &MotionMesh, t: usize, key: usize) -> DVec3 {
    let [a, b, c] = m.triangles()[t].map(|i| m.keys()[key][i as usize].as_dvec3());
    (b - a).cross(c - a).normalize()
}

fn common_checks(s: &Scene) {
    assert_eq!((s.settings.width, s.settings.height), (512, 512));
    assert_eq!(s.settings.method, Method::Analytic);
    assert_eq!(s.settings.pixel_filter.kind, PixelFilterKind::Box);
    assert_eq!(s.settings.pixel_filter.width, 1.0);
    assert_eq!(s.settings.temporal_filter, TemporalFilter::Box);
    assert_eq!((s.shutter.open, s.shutter.close), (0.0, 1.0));
    assert_eq!(s.background, Vec3::ZERO);
    // fov: the plane z = 0 (render z = -4) spans [-2, 2]: tan(fov/2) · 4 = 2.
    let half = (s.camera.fov_y as f64 / 2.0).tan() * 4.0;
    assert!((half - 2.0).abs() < 1e-6, "half extent {half}");
    for l in &s.lights {
        assert!(l.is_static() && l.casts_shadows);
    }
    for o in &s.objects {
        assert!(o.casts_shadows);
    }
}

#[test]
fn checker_fall() {
    let s = scene("checker_fall.toml");
    common_checks(&s);
    assert_eq!(s.objects.len(), 1);
    let m = &s.objects[0].mesh;
    assert_eq!(m.keys().len(), 2);
    assert!(close(centre(m, 0), DVec3::new(0.0, 0.8, -4.0), 1e-6));
    assert!(close(centre(m, 1), DVec3::new(0.0, -0.8, -4.0), 1e-6));
    // Local x, y ∈ [-1, 1], normal +Z (towards the eye).
    let lo = m.rest().iter().fold(Vec3::MAX, |a, p| a.min(*p));
    let hi = m.rest().iter().fold(Vec3::MIN, |a, p| a.max(*p));
    assert_eq!((lo, hi), (Vec3::new(-1.0, -1.0, 0.0), Vec3::new(1.0, 1.0, 0.0)));
    assert!((face_normal(m, 0, 0) - DVec3::Z).length() < 1e-7);
    match &s.objects[0].material.albedo {
        Albedo::Checker { cell, offset, even, odd } => {
            assert_eq!(*cell, 0.25);
            assert_eq!(offset.to_array(), [1.0, 1.0]);
            assert_eq!((*even, *odd), (Vec3::splat(0.8), Vec3::splat(0.2)));
            // 8 × 8 cells over the plane.
            assert_eq!(2.0 / cell, 8.0);
        }
        other => panic!("{other:?}"),
    }
    // Sun: radiance = albedo for a surface facing the camera.
    assert_eq!(s.lights.len(), 1);
    assert_eq!(s.lights[0].keys[0].direction, Vec3::Z);
    assert!((sun_radiance(&s, 0.8, DVec3::Z) - 0.8).abs() < 1e-6);

    // The row means of PAPER_SCENES from the loaded motion: fraction of the shutter
    // in which the plane covers height y (mean albedo 0.5).
    let f = |y: f32| -> f64 {
        let n = 100_000;
        (0..n)
            .filter(|&i| {
                let t = (i as f32 + 0.5) / n as f32;
                let ys: Vec<f32> = (0..4).map(|v| m.position_at(v, t).y).collect();
                let (lo, hi) = ys.iter().fold((f32::MAX, f32::MIN), |(l, h), &y| (l.min(y), h.max(y)));
                lo <= y && y <= hi
            })
            .count() as f64
            / n as f64
    };
    for (y, want) in [(0.0, 0.5), (0.2, 0.5), (-0.2, 0.5), (1.0, 0.25), (-1.0, 0.25), (1.7, 0.03125), (-1.7, 0.03125)] {
        let got = 0.5 * f(y);
        assert!((got - want).abs() < 1e-4, "y = {y}: {got} vs {want}");
    }
}

#[test]
fn spot_sweep() {
    let s = scene("spot_sweep.toml");
    common_checks(&s);
    let m = &s.objects[0].mesh;
    assert_eq!(m.keys().len(), 2);
    assert!(close(centre(m, 0), DVec3::new(-1.0, 0.0, -4.0), 1e-6));
    assert!(close(centre(m, 1), DVec3::new(1.0, 0.0, -4.0), 1e-6));
    // x, y ∈ [-4, 4]: the plane fills the view (±2) at every t.
    for key in 0..2 {
        let lo = m.keys()[key].iter().fold(Vec3::MAX, |a, p| a.min(*p));
        let hi = m.keys()[key].iter().fold(Vec3::MIN, |a, p| a.max(*p));
        assert!(lo.x <= -2.0 && hi.x >= 2.0 && lo.y <= -2.0 && hi.y >= 2.0);
    }
    match &s.objects[0].material.albedo {
        Albedo::Checker { cell, offset, .. } => {
            assert_eq!(*cell, 0.8);
            assert_eq!(offset.to_array(), [4.0, 4.0]);
            assert!((8.0 / cell - 10.0).abs() < 1e-6);
        }
        other => panic!("{other:?}"),
    }
    let fill = s.lights.iter().find(|l| l.name == "fill").unwrap();
    assert_eq!(fill.kind, LightKind::Sun);
    assert_eq!(fill.keys[0].direction, Vec3::Z);
    assert!((fill.keys[0].intensity.x as f64 - 0.2 * std::f64::consts::PI).abs() < 1e-6);
    let spot = s.lights.iter().find(|l| l.name == "spot").unwrap();
    let LightKind::Spot { cos_half_angle, .. } = spot.kind else { panic!("{:?}", spot.kind) };
    let k = spot.keys[0];
    assert!(close(k.position, DVec3::new(0.0, 0.0, -1.0), 1e-7));
    assert_eq!(k.direction, Vec3::new(0.0, 0.0, -1.0));
    assert!((k.intensity.x as f64 - 36.0 * std::f64::consts::PI).abs() < 1e-4);
    // The cone meets z = 0 (render z = -4, 3 below the spot) in a circle of radius 0.75.
    let c = cos_half_angle as f64;
    let radius = 3.0 * (1.0 - c * c).sqrt() / c;
    assert!((radius - 0.75).abs() < 1e-6, "radius {radius}");
    // Radiance inside the circle: albedo · (0.2 + 4 cos³θ).
    for r in [0.0, 0.3, 0.7] {
        let p = DVec3::new(r, 0.0, -4.0);
        let to = k.position.as_dvec3() - p;
        let cos_t = to.normalize().z;
        let e_spot = k.intensity.x as f64 * cos_t / to.length_squared();
        let radiance = 0.8 * (e_spot / std::f64::consts::PI) + sun_radiance(&s, 0.8, DVec3::Z);
        let want = 0.8 * (0.2 + 4.0 * cos_t.powi(3));
        assert!((radiance - want).abs() < 1e-5, "r = {r}: {radiance} vs {want}");
    }
    assert!((0.8 * 4.2_f64 - 3.36).abs() < 1e-12); // "up to about 3.4"
}

#[test]
fn door_swing() {
    let s = scene("door_swing.toml");
    common_checks(&s);
    let backdrop = &s.objects.iter().find(|o| o.name == "backdrop").unwrap().mesh;
    assert!(backdrop.is_static());
    assert!(backdrop.keys()[0].iter().all(|p| p.z == -6.0));
    assert!((sun_radiance(&s, 0.5, DVec3::Z) - 0.3260).abs() < 5e-5);

    let door = &s.objects.iter().find(|o| o.name == "door").unwrap().mesh;
    assert_eq!(door.segments(), 32);
    // Every key reproduces PAPER_SCENES' formula at φ = 90° · k / 32, shifted by the camera.
    for k in 0..=32 {
        let phi = std::f64::consts::FRAC_PI_2 * k as f64 / 32.0;
        for (v, p) in door.rest().iter().enumerate() {
            let (x, y, z) = (p.x as f64, p.y as f64, p.z as f64);
            let want = DVec3::new(-0.75 + x * phi.cos() + z * phi.sin(), y, -x * phi.sin() + z * phi.cos() - 4.0);
            assert!(close(door.keys()[k][v], want, 1e-6), "key {k} vertex {v}: {} vs {want}", door.keys()[k][v]);
        }
    }
    // The free edge at φ = 90° is at world z = -1.5, render z = -5.5.
    let free: Vec<usize> = (0..door.rest().len()).filter(|&v| door.rest()[v].x == 1.5).collect();
    assert_eq!(free.len(), 4);
    for &v in &free {
        // Render z = world z - 4 (camera at z = 4); x = -0.75 + z_local at φ = 90°.
        let z_local = door.rest()[v].z;
        assert!((door.keys()[32][v].z + 5.5).abs() < 1e-6, "{}", door.keys()[32][v]);
        assert!((door.keys()[32][v].x - (-0.75 + z_local)).abs() < 1e-6);
        assert!((door.keys()[0][v].x - 0.75).abs() < 1e-6 && (door.keys()[0][v].z - (z_local - 4.0)).abs() < 1e-6);
    }
    // Front face radiance: 0.5217 at φ = 0 and 2.3881 at φ = 90°.
    let front: Vec<usize> = (0..door.triangles().len())
        .filter(|&t| door.triangles()[t].iter().all(|&i| door.rest()[i as usize].z == 0.05))
        .collect();
    assert_eq!(front.len(), 2);
    for &t in &front {
        let n0 = face_normal(door, t, 0);
        let n1 = face_normal(door, t, 32);
        assert!((n0 - DVec3::Z).length() < 1e-6 && (n1 - DVec3::X).length() < 1e-6, "{n0} {n1}");
        assert!((sun_radiance(&s, 0.8, n0) - 0.5217).abs() < 5e-5);
        assert!((sun_radiance(&s, 0.8, n1) - 2.3881).abs() < 5e-5);
    }
    // Chord vs arc at 256²: the free edge's sagitta per segment, in pixels at its depth.
    let sagitta = 1.5 * (1.0 - (std::f64::consts::FRAC_PI_2 / 32.0 / 2.0).cos());
    let pixel = 2.0 * 4.0 * (s.camera.fov_y as f64 / 2.0).tan() / 256.0; // at z = 0
    assert!(sagitta / pixel < 0.03, "{}", sagitta / pixel);
    let dim = s.lights.iter().find(|l| l.name == "dim").unwrap();
    assert!(close(dim.keys[0].direction, DVec3::new(-1.0, 0.0, 1.0).normalize(), 1e-7));
    let bright = s.lights.iter().find(|l| l.name == "bright").unwrap();
    assert!(close(bright.keys[0].direction, DVec3::new(1.0, 0.0, 0.1).normalize(), 1e-7));
}

#[test]
fn door_segments_can_be_overridden() {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenes/door_swing.toml");
    for k in [1u32, 4, 16, 64] {
        let s = load_scene(&p, &[("objects.1.motion_segments".into(), k.to_string())]).unwrap();
        let door = &s.objects[1].mesh;
        assert_eq!(door.segments(), k);
        // The last key is φ = 90° whatever K.
        let v = door.rest().iter().position(|p| p.x == 1.5).unwrap();
        assert!((door.keys()[k as usize][v].z + 5.5).abs() < 1e-6);
    }
}
