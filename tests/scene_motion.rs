//! Property test of the whole path from scene text to render-space keys, against an
//! independent reference built from glam's own camera and transform constructors
//! (`DMat4::look_at_rh`, `from_scale_rotation_translation`): random moving cameras
//! and objects with different segment counts (lcm refinement), spins beyond 180°,
//! mirroring scales, shutters that do not start at 0.

use glam::{DMat4, DQuat, DVec3};
use proptest::prelude::*;
use staa::scene::load_scene_str;
use std::path::Path;

fn cases() -> u32 {
    std::env::var("STAA_PROPTEST_CASES").ok().and_then(|s| s.parse().ok()).unwrap_or(64)
}

#[derive(Debug, Clone)]
struct Case {
    open: f64,
    close: f64,
    cam_segments: u32,
    eye: [DVec3; 2],
    target: [DVec3; 2],
    obj_segments: u32,
    translate: [DVec3; 2],
    axis: [DVec3; 2],
    angle: [f64; 2],
    scale: [DVec3; 2],
}

fn v3() -> impl Strategy<Value = DVec3> {
    (-3.0f64..3.0, -3.0f64..3.0, -3.0f64..3.0).prop_map(|(x, y, z)| DVec3::new(x, y, z))
}

fn scale() -> impl Strategy<Value = DVec3> {
    (0.3f64..2.0, 0.3f64..2.0, 0.3f64..2.0, any::<bool>())
        .prop_map(|(x, y, z, mirror)| DVec3::new(if mirror { -x } else { x }, y, z))
}

fn case() -> impl Strategy<Value = Case> {
    (
        (-2.0f64..2.0, 0.0f64..3.0),
        (1u32..5, v3(), v3(), any::<bool>()),
        (1u32..7, v3(), v3(), any::<bool>()),
        (-400.0f64..400.0, -400.0f64..400.0, scale(), scale()),
    )
        .prop_map(|((open, len), (cs, e0, e1, cam_moves), (os, t0, t1, same_axis), (a0, a1, s0, s1))| {
            let eye1 = if cam_moves { e1 } else { e0 };
            // Keep the target away from the eye and the view away from ±Y.
            let target = |e: DVec3| e + DVec3::new(0.7, 0.2, -1.0);
            let axis0 = DVec3::new(0.3, 1.0, -0.2).normalize();
            let axis1 = if same_axis { axis0 } else { DVec3::new(1.0, 0.1, 0.4).normalize() };
            Case {
                open,
                close: open + len,
                cam_segments: cs,
                eye: [e0, eye1],
                target: [target(e0), target(eye1) + if cam_moves { DVec3::new(0.0, 0.3, 0.0) } else { DVec3::ZERO }],
                obj_segments: os,
                translate: [t0, t1],
                axis: [axis0, axis1],
                angle: if same_axis { [a0, a1] } else { [a0.clamp(-170.0, 170.0), a1.clamp(-170.0, 170.0)] },
                scale: [s0, s1],
            }
        })
}

fn toml3(v: DVec3) -> String {
    format!("[{:?}, {:?}, {:?}]", v.x, v.y, v.z)
}

fn text(c: &Case) -> String {
    // Keys at scene times open and close (plus one before and after, held).
    let (t0, t1) = (c.open, c.close.max(c.open + 1e-3));
    format!(
        "[shutter]\nopen = {:?}\nclose = {:?}\n\
         [camera]\nmotion_segments = {}\n\
         [[camera.keys]]\ntime = {:?}\nposition = {}\nlook_at = {}\n\
         [[camera.keys]]\ntime = {:?}\nposition = {}\nlook_at = {}\n\
         [[objects]]\nshape = {{ box = {{ min = [-0.5, -0.3, -0.2], max = [0.4, 0.6, 0.25] }} }}\nmotion_segments = {}\n\
         [[objects.keys]]\ntime = {:?}\ntranslate = {}\nrotate = {{ axis = {}, angle = {:?} }}\nscale = {}\n\
         [[objects.keys]]\ntime = {:?}\ntranslate = {}\nrotate = {{ axis = {}, angle = {:?} }}\nscale = {}\n",
        c.open,
        c.close,
        c.cam_segments,
        t0,
        toml3(c.eye[0]),
        toml3(c.target[0]),
        t1,
        toml3(c.eye[1]),
        toml3(c.target[1]),
        c.obj_segments,
        t0,
        toml3(c.translate[0]),
        toml3(c.axis[0]),
        c.angle[0],
        toml3(c.scale[0]),
        t1,
        toml3(c.translate[1]),
        toml3(c.axis[1]),
        c.angle[1],
        toml3(c.scale[1]),
    )
}

fn lerp(a: DVec3, b: DVec3, u: f64) -> DVec3 {
    a + (b - a) * u
}

/// Key interval parameter of scene time `s` for keys at `t0`, `t1` (held outside).
fn key_u(c: &Case, s: f64) -> f64 {
    let (t0, t1) = (c.open, c.close.max(c.open + 1e-3));
    ((s - t0) / (t1 - t0)).clamp(0.0, 1.0)
}

fn camera_at(c: &Case, t: f64) -> DMat4 {
    let u = key_u(c, c.open + t * (c.close - c.open));
    DMat4::look_at_rh(lerp(c.eye[0], c.eye[1], u), lerp(c.target[0], c.target[1], u), DVec3::Y)
}

fn world_at(c: &Case, t: f64) -> DMat4 {
    let u = key_u(c, c.open + t * (c.close - c.open));
    let q = if c.axis[0] == c.axis[1] {
        DQuat::from_axis_angle(c.axis[0], (c.angle[0] + (c.angle[1] - c.angle[0]) * u).to_radians())
    } else {
        let q0 = DQuat::from_axis_angle(c.axis[0], c.angle[0].to_radians());
        let q1 = DQuat::from_axis_angle(c.axis[1], c.angle[1].to_radians());
        q0.slerp(q1, u)
    };
    DMat4::from_scale_rotation_translation(lerp(c.scale[0], c.scale[1], u), q, lerp(c.translate[0], c.translate[1], u))
}

/// Piecewise-linear interpolation of `f` sampled at `n` uniform segments, at `t`.
fn piecewise<T>(n: u32, t: f64, f: impl Fn(f64) -> T, mix: impl Fn(T, T, f64) -> T) -> T {
    let x = t * n as f64;
    let j = (x.floor() as u32).min(n - 1);
    let u = x - j as f64;
    mix(f(j as f64 / n as f64), f((j + 1) as f64 / n as f64), u)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(cases()))]

    #[test]
    fn render_space_keys_match_reference(c in case()) {
        let s = load_scene_str(Path::new("/virtual/case.toml"), &text(&c), &[])
            .map_err(|e| TestCaseError::fail(format!("{e}\n{}", text(&c))))?;
        let mesh = &s.objects[0].mesh;
        let cam_moves = c.eye[0] != c.eye[1];
        // Expected segment count: lcm of the moving parts (the object always moves here
        // unless its keys coincide, which the strategy makes vanishingly unlikely).
        let gcd = |mut a: u32, mut b: u32| { while b != 0 { (a, b) = (b, a % b); } a };
        let k = if cam_moves { c.obj_segments / gcd(c.obj_segments, c.cam_segments) * c.cam_segments } else { c.obj_segments };
        prop_assert_eq!(mesh.segments(), k);
        let scale_len = 10.0;
        for key in 0..=k {
            let t = key as f64 / k as f64;
            let cam = piecewise(if cam_moves { c.cam_segments } else { 1 }, t, |t| camera_at(&c, t), |a, b, u| a + (b - a) * u);
            for (v, rest) in mesh.rest().iter().enumerate() {
                let p = rest.as_dvec3();
                let world = piecewise(c.obj_segments, t, |t| world_at(&c, t).transform_point3(p), lerp);
                let want = cam.transform_point3(world);
                let got = mesh.keys()[key as usize][v].as_dvec3();
                prop_assert!((got - want).length() < 2e-5 * scale_len, "key {} vertex {}: {} vs {}", key, v, got, want);
            }
        }
        // Front faces stay counter-clockwise seen from outside, mirrored or not.
        let m0: Vec<DVec3> = mesh.keys()[0].iter().map(|p| p.as_dvec3()).collect();
        let centre = m0.iter().copied().sum::<DVec3>() / m0.len() as f64;
        for tri in mesh.triangles() {
            let [a, b, cc] = tri.map(|i| m0[i as usize]);
            let n = (b - a).cross(cc - a);
            prop_assert!(n.dot((a + b + cc) / 3.0 - centre) > 0.0, "inward face {:?}", tri);
        }
    }
}
