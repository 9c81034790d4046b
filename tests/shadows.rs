//! Shadows at every scene scale and camera distance (issue 14, item 5).
//!
//! A ball of radius `R` floats a gap `g = R` in front of a wall; a sun 70° off the
//! wall's normal throws its shadow beside it, an ellipse of area `π R² / cos 70°`
//! (a little less for the tessellated ball). The camera looks straight at the
//! shadow from distance `D` with a field of view that frames `1.4 R × 1.4 R` of the
//! wall (the ball itself stays out of view). The shadow's area is read from the
//! image: every pixel contributes its shadowed fraction `1 − v / v_lit`.
//!
//! The spawn offset of shadow rays must not depend on the scene's scale or on the
//! camera's distance: the area must be the same at scales 10⁻⁶ … 10⁶ (everything,
//! camera included, scaled) and at camera distances up to 10⁶ (scene unscaled,
//! where `f32` coordinates near 10⁶ are 1/16 apart: the ball and the gap of 0.2
//! are then a few `f32` spacings, which bounds what any offset can do).

use staa::accel;
use staa::render::{self, RenderOptions};
use staa::scene::{load_scene_str, AccelKind};
use std::path::Path;

const ALPHA_DEGREES: f64 = 70.0;

/// Image side and ball tessellation (rings; twice as many sectors).
#[derive(Clone, Copy)]
struct Detail {
    pixels: u32,
    rings: u32,
}

/// For the scale test.
const FINE: Detail = Detail { pixels: 64, rings: 48 };
/// For the distance test: far from the camera the analytic method's candidate
/// boxes, padded by 16 ulps of coordinates near 10⁶, each hold most of the ball,
/// so every sample solves most of its triangles; fewer keep the test short.
const COARSE: Detail = Detail { pixels: 32, rings: 24 };

fn default_accel() -> &'static str {
    if cfg!(feature = "embree") {
        "embree"
    } else {
        "bvh"
    }
}

/// The scene at `scale` (every length times it) seen from `distance` (also times
/// `scale`), rendered by `method`: the measured shadow area over `π R² / cos α`.
fn shadow_area_ratio(scale: f64, distance: f64, method: &str, accel: &str, detail: Detail) -> f64 {
    let Detail { pixels, rings } = detail;
    let r = 0.2 * scale;
    let gap = r;
    let alpha = ALPHA_DEGREES.to_radians();
    // The ball's centre at x = 0, z = gap + r; the sun is towards +x, so the
    // shadow's centre on z = 0 is at -x.
    let cx = -(gap + r) * alpha.tan();
    // Half the framed side: the ellipse is R / cos α long in x, R in y.
    let half = 1.15 * r / alpha.cos();
    let d = distance * scale;
    let fov = 2.0 * (half / d).atan().to_degrees();
    let text = format!(
        "[render]\nwidth = {pixels}\nheight = {pixels}\nmethod = \"{method}\"\nspp = 16\nvisibility_samples = 4\n\
         accel = \"{accel}\"\n\
         [camera]\nposition = [{cx:e}, 0, {d:e}]\nlook_at = [{cx:e}, 0, 0]\nup = [0, 1, 0]\nfov = {fov:e}\n\
         [[objects]]\nname = \"wall\"\nshape = {{ quad = {{ size = [{w:e}, {w:e}] }} }}\ntranslate = [{cx:e}, 0, 0]\n\
         material = {{ albedo = 0.5 }}\n\
         [[objects]]\nname = \"ball\"\nshape = {{ sphere = {{ radius = {r:e}, rings = {rings}, sectors = {sectors} }} }}\n\
         translate = [0, 0, {bz:e}]\n\
         [[lights]]\ntype = \"sun\"\ndirection = [{sx}, 0, {sz}]\nirradiance = 3.141592653589793\n",
        w = 8.0 * half,
        bz = gap + r,
        sx = alpha.sin(),
        sz = alpha.cos(),
        sectors = 2 * rings,
    );
    let mut scene = load_scene_str(Path::new("shadow.toml"), &text, &[]).unwrap_or_else(|e| panic!("{e}"));
    if accel == "brute" {
        scene.settings.accel = AccelKind::BruteForce;
    }
    let a = accel::build(&scene, scene.settings.accel).unwrap();
    let out = render::render(&scene, a.as_ref(), &RenderOptions::default()).unwrap();
    let red = out.frame.channel("R").unwrap();
    assert!(red.iter().all(|v| v.is_finite()));
    // Lit: albedo 0.5 under irradiance π at 70°: 0.5 cos α.
    let lit = 0.5 * alpha.cos();
    let pixel = (2.0 * half / pixels as f64).powi(2);
    let shadow: f64 = red.iter().map(|&v| (1.0 - v as f64 / lit).clamp(0.0, 1.0)).sum::<f64>() * pixel;
    shadow / (std::f64::consts::PI * r * r / alpha.cos())
}

fn methods() -> Vec<(&'static str, &'static str)> {
    vec![("analytic", default_accel()), ("stochastic", default_accel()), ("stochastic", "bvh")]
}

#[test]
fn shadow_area_does_not_depend_on_scene_scale() {
    let mut failures = Vec::new();
    for (method, accel) in methods() {
        let reference = shadow_area_ratio(1.0, 4.0, method, accel, FINE);
        // The tessellated ball's shadow is a little under the ellipse's π R² / cos α.
        assert!((0.97..1.0).contains(&reference), "{method} {accel}: reference ratio {reference}");
        for scale in [1e-6, 1e-4, 1e-3, 1e-2, 1e2, 1e3, 1e4, 1e6] {
            let a = shadow_area_ratio(scale, 4.0, method, accel, FINE);
            eprintln!("{method} {accel} scale {scale:e}: area ratio {a:.5} (scale 1: {reference:.5})");
            if (a / reference - 1.0).abs() > 0.003 {
                failures.push(format!("{method} {accel} scale {scale:e}: {a:.5} vs {reference:.5}"));
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn shadow_area_does_not_depend_on_camera_distance() {
    let mut failures = Vec::new();
    for (method, accel) in methods() {
        let reference = shadow_area_ratio(1.0, 4.0, method, accel, COARSE);
        for distance in [1e2, 1e3, 1e4, 1e5, 1e6] {
            let a = shadow_area_ratio(1.0, distance, method, accel, COARSE);
            // f32 coordinates at the distance quantise the ball in depth (the f32
            // spacing at 1e6 is 1/16, a third of R); the sun at α turns a depth
            // error dz into dz tan α across the ellipse of semi-axis R / cos α.
            // Allow a whole spacing of it, not a lost shadow.
            let d32 = distance as f32;
            let spacing = (f32::from_bits(d32.to_bits() + 1) - d32) as f64;
            let alpha = ALPHA_DEGREES.to_radians();
            let tolerance = 0.003 + spacing * alpha.tan() / (0.2 / alpha.cos());
            eprintln!("{method} {accel} distance {distance:e}: area ratio {a:.5} (at 4: {reference:.5}, tolerance {tolerance:.3})");
            if (a / reference - 1.0).abs() > tolerance {
                failures.push(format!("{method} {accel} distance {distance:e}: {a:.5} vs {reference:.5}"));
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// Embree's own float shadow test, from the spawn point the stochastic method
/// uses, never hits the surface the ray starts on: random triangles (thin ones
/// too), static and moving, at scales 1e-6 to 1e6 and up to 1e6 from the eye, hit
/// by an Embree primary ray as in the stochastic method, with light directions
/// down to grazing.
#[cfg(feature = "embree")]
#[test]
fn embree_shadow_rays_do_not_hit_their_own_surface() {
    use glam::{DVec3, Vec3};
    use staa::accel::Ray;
    use staa::render::shade::{shadow_origin, surface_point, Shadows};
    use staa::geometry::{triangle_at_f64, MotionMesh, Shutter};
    use staa::scene::{Albedo, Camera, Material, Object, Outputs, RenderSettings, Scene};

    let mut state = 0x9e37_79b9_7f4a_7c15u64;
    let mut next = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    let (mut tested, mut self_hits) = (0, Vec::new());
    for case in 0..600 {
        let scale = 10f64.powi((case % 13) as i32 - 6);
        let far = [0.0, 1e2, 1e4, 1e6][case % 4] * scale.max(1.0);
        let thin = if case % 5 == 0 { 1e-3 } else { 1.0 };
        // A triangle in front of the eye (render space looks down -Z).
        let centre = DVec3::new(far * 0.3, -far * 0.2, -far - 4.0 * scale);
        let mut corner = |k: f64| {
            centre + DVec3::new((next() - 0.5) * scale, (next() - 0.5) * scale * k, (next() - 0.5) * scale)
        };
        let k0: Vec<Vec3> = vec![corner(1.0).as_vec3(), corner(thin).as_vec3(), corner(thin).as_vec3()];
        let moving = case % 3 == 0;
        let keys = if moving { vec![k0.clone(), k0.iter().map(|p| *p + corner(1.0).as_vec3() - centre.as_vec3()).collect()] } else { vec![k0.clone()] };
        let scene = Scene {
            source: "random".into(),
            camera: Camera { fov_y: 1.0 },
            shutter: Shutter { open: 0.0, close: 1.0 },
            objects: vec![Object {
                name: "t".into(),
                mesh: std::sync::Arc::new(MotionMesh::new(keys, vec![[0, 1, 2]]).unwrap()),
                material: Material { albedo: Albedo::Constant(Vec3::ONE), specular: None },
                casts_shadows: true,
            }],
            lights: vec![],
            background: Vec3::ZERO,
            settings: RenderSettings::default(),
            outputs: Outputs::default(),
            inputs: Vec::new(),
        };
        let accel = accel::build(&scene, AccelKind::Embree).unwrap();
        let t = next() as f32;
        let tri = triangle_at_f64(&scene.objects[0].mesh, 0, t as f64);
        let (u, v) = (next(), next());
        let (u, v) = if u + v > 1.0 { (1.0 - u, 1.0 - v) } else { (u, v) };
        let target = tri[0] * (1.0 - u - v) + tri[1] * u + tri[2] * v;
        let dir = target.as_vec3();
        let Some(hit) = accel.intersect(&Ray { origin: Vec3::ZERO, dir, tmin: 0.0, tmax: f32::INFINITY, time: t }) else { continue };
        let bary = [1.0 - hit.u - hit.v, hit.u, hit.v];
        let sp = surface_point(&scene, 0, 0, t, bary, Some(dir * hit.distance), -dir);
        let n = sp.ng.as_dvec3();
        let tangent = n.any_orthonormal_vector();
        for elevation in [1e-3, 0.05, 0.5, 1.5] {
            let wi = (n * f64::sin(elevation) + tangent * f64::cos(elevation)).as_vec3();
            let origin = shadow_origin(&scene, &sp, t, wi, Shadows::Backend);
            let ray = Ray { origin, dir: wi, tmin: 0.0, tmax: f32::INFINITY, time: t };
            tested += 1;
            if accel.occluded(&ray) {
                self_hits.push(format!("case {case} (scale {scale:e}, far {far:e}, moving {moving}, thin {thin}) elevation {elevation}"));
            }
        }
    }
    assert!(tested > 1500, "only {tested} rays");
    assert!(self_hits.is_empty(), "{} of {tested} shadow rays hit their own triangle:\n{}", self_hits.len(), self_hits.join("\n"));
}
