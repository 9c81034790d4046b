//! Surface shading shared by every method: the hit point and its frame from a
//! triangle, a time and barycentrics; Lambert plus Blinn-Phong under delta lights
//! with shadow rays at the same shutter time (direct lighting only).
//!
//! Everything here is in render space at one time `t`: the lights, the vertices
//! and the shadow rays all come from the same keys (DESIGN.md §1).

use super::camera::Projection;
use crate::accel::{Accel, Ray};
use crate::scene::{Albedo, LightKind, Material, Object, Rgb, Scene};
use glam::{Vec2, Vec3};
use std::f32::consts::PI;

/// A point on a surface at one time, with everything shading needs.
#[derive(Debug, Clone, Copy)]
pub struct SurfacePoint {
    pub object: u32,
    pub triangle: u32,
    /// Render-space position.
    pub position: Vec3,
    /// Unit geometric normal, facing the viewer.
    pub ng: Vec3,
    /// Unit shading normal, on the viewer's side of the surface.
    pub n: Vec3,
    /// Object-space (rest pose) position, for object-space textures.
    pub rest: Vec3,
    pub uv: Vec2,
}

/// Barycentric weights of the three vertices `(w0, w1, w2)`.
pub type Bary = [f32; 3];

fn interp3(values: [Vec3; 3], b: Bary) -> Vec3 {
    values[0] * b[0] + values[1] * b[1] + values[2] * b[2]
}

/// Builds the surface point of `object`'s triangle `tri` at time `t` with
/// barycentrics `b`. `position` overrides the interpolated position when the caller
/// has a more precise one (the analytic solver's `s(t) d` in `f64`). `wo` points
/// from the surface towards the viewer and orients the normals.
pub fn surface_point(scene: &Scene, object: u32, tri: u32, t: f32, b: Bary, position: Option<Vec3>, wo: Vec3) -> SurfacePoint {
    let obj = &scene.objects[object as usize];
    let mesh = &obj.mesh;
    let p = mesh.triangle_at(tri, t);
    let position = position.unwrap_or_else(|| interp3(p, b));
    let mut ng = (p[1] - p[0]).cross(p[2] - p[0]).normalize_or_zero();
    if ng == Vec3::ZERO {
        ng = wo.normalize_or_zero();
    }
    let idx = mesh.triangles()[tri as usize];
    let mut n = match mesh.triangle_normals_at(tri, t) {
        Some(nv) => interp3(nv, b).normalize_or_zero(),
        None => ng,
    };
    if n == Vec3::ZERO {
        n = ng;
    }
    if ng.dot(wo) < 0.0 {
        ng = -ng;
    }
    if n.dot(ng) < 0.0 {
        n = -n;
    }
    let rest = interp3(idx.map(|v| mesh.rest()[v as usize]), b);
    let uv = match mesh.uvs() {
        Some(uvs) => {
            let [a, c, d] = idx.map(|v| uvs[v as usize]);
            a * b[0] + c * b[1] + d * b[2]
        }
        None => Vec2::ZERO,
    };
    SurfacePoint { object, triangle: tri, position, ng, n, rest, uv }
}

/// Screen-space motion over the shutter of the surface point with barycentrics
/// `b` on `object`'s triangle `tri`: its film position at `t = 1` minus that at
/// `t = 0`, in pixels, `x` to the right and `y` **up** (the convention of
/// compositing vector-blur tools such as Nuke's). Zero when either end is behind
/// the eye.
pub fn motion_vector(scene: &Scene, proj: &Projection, object: u32, tri: u32, b: Bary) -> Vec2 {
    let mesh = &scene.objects[object as usize].mesh;
    if mesh.is_static() {
        return Vec2::ZERO;
    }
    let p0 = interp3(mesh.triangle_at(tri, 0.0), b).as_dvec3();
    let p1 = interp3(mesh.triangle_at(tri, 1.0), b).as_dvec3();
    match (proj.project(p0), proj.project(p1)) {
        (Some(a), Some(c)) => Vec2::new((c.0 - a.0) as f32, -(c.1 - a.1) as f32),
        _ => Vec2::ZERO,
    }
}

/// Diffuse reflectance of `material` at a surface point.
pub fn albedo(material: &Material, sp: &SurfacePoint) -> Rgb {
    match &material.albedo {
        Albedo::Constant(c) => *c,
        Albedo::Checker { cell, offset, even, odd } => {
            let i = ((sp.rest.x + offset.x) / cell).floor() as i64;
            let j = ((sp.rest.y + offset.y) / cell).floor() as i64;
            if (i + j).rem_euclid(2) == 0 {
                *even
            } else {
                *odd
            }
        }
        Albedo::Texture(tex) => {
            if tex.width == 0 || tex.height == 0 {
                return Rgb::ZERO;
            }
            let u = sp.uv.x - sp.uv.x.floor();
            let v = sp.uv.y - sp.uv.y.floor();
            let x = ((u * tex.width as f32) as u32).min(tex.width - 1);
            let y = (((1.0 - v) * tex.height as f32) as u32).min(tex.height - 1);
            tex.texels[(y * tex.width + x) as usize]
        }
    }
}

/// Distance by which shadow rays start off the surface, relative to the
/// magnitude of the position (covers `f32` interpolation error of the vertices).
fn shadow_offset(p: Vec3) -> f32 {
    2e-5 * (1.0 + p.abs().max_element())
}

/// How shadow rays are answered.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Shadows {
    /// The backend's own (fast, float) occlusion test.
    Backend,
    /// [`Accel::occluded_exact`]: identical on every backend.
    Exact,
}

/// Outgoing radiance towards the viewer at `sp`, time `t`: the sum over all
/// lights of Lambert plus normalised Blinn-Phong, each light tested for shadow
/// with a ray at `t` when it casts shadows. `wo` points towards the viewer.
pub fn shade(scene: &Scene, accel: &dyn Accel, shadows: Shadows, sp: &SurfacePoint, wo: Vec3, t: f32) -> Rgb {
    let obj: &Object = &scene.objects[sp.object as usize];
    let kd = albedo(&obj.material, sp) * (1.0 / PI);
    let wo = wo.normalize_or_zero();
    let mut radiance = Rgb::ZERO;
    for light in &scene.lights {
        let state = light.at(t);
        if state.intensity == Rgb::ZERO {
            continue;
        }
        // Direction towards the light, irradiance at normal incidence, and the
        // shadow ray's end (in units of the unnormalised direction).
        let (wi, e, to_light, tmax) = match light.kind {
            LightKind::Sun => (state.direction, state.intensity, state.direction, f32::INFINITY),
            LightKind::Point | LightKind::Spot { .. } => {
                let d = state.position - sp.position;
                let r2 = d.length_squared();
                if r2 <= 0.0 {
                    continue;
                }
                let wi = d / r2.sqrt();
                let mut e = state.intensity / r2;
                if let LightKind::Spot { cos_half_angle, cos_inner } = light.kind {
                    let c = (-wi).dot(state.direction);
                    if c < cos_half_angle {
                        continue;
                    }
                    if c < cos_inner {
                        let a = (c - cos_half_angle) / (cos_inner - cos_half_angle);
                        e *= a * a;
                    }
                }
                (wi, e, d, 1.0 - 1e-4)
            }
        };
        // Light from behind the geometric surface does not reach it.
        if wi.dot(sp.ng) <= 0.0 {
            continue;
        }
        let cos = sp.n.dot(wi).max(0.0);
        if cos <= 0.0 {
            continue;
        }
        if light.casts_shadows {
            let origin = sp.position + sp.ng * shadow_offset(sp.position);
            let ray = Ray { origin, dir: to_light, tmin: 0.0, tmax, time: t };
            let blocked = match shadows {
                Shadows::Backend => accel.occluded(&ray),
                Shadows::Exact => accel.occluded_exact(&ray),
            };
            if blocked {
                continue;
            }
        }
        let mut brdf = kd;
        if let Some(spec) = obj.material.specular {
            let h = (wi + wo).normalize_or_zero();
            let nh = sp.n.dot(h).max(0.0);
            brdf += spec.color * ((spec.exponent + 8.0) / (8.0 * PI) * nh.powf(spec.exponent));
        }
        radiance += brdf * e * cos;
    }
    radiance
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::accel::brute::BruteForce;
    use crate::geometry::{MotionMesh, Shutter};
    use crate::scene::{Camera, Light, LightKey, Outputs, RenderSettings};

    fn plane_scene(albedo: Albedo, lights: Vec<Light>) -> Scene {
        let quad = MotionMesh::new(
            vec![vec![
                Vec3::new(-1.0, -1.0, -4.0),
                Vec3::new(1.0, -1.0, -4.0),
                Vec3::new(1.0, 1.0, -4.0),
                Vec3::new(-1.0, 1.0, -4.0),
            ]],
            vec![[0, 1, 2], [0, 2, 3]],
        )
        .and_then(|m| {
            m.with_rest(vec![Vec3::new(-1.0, -1.0, 0.0), Vec3::new(1.0, -1.0, 0.0), Vec3::new(1.0, 1.0, 0.0), Vec3::new(-1.0, 1.0, 0.0)])
        })
        .unwrap();
        Scene {
            source: "test".into(),
            camera: Camera { fov_y: 1.0 },
            shutter: Shutter { open: 0.0, close: 1.0 },
            objects: vec![Object {
                name: "plane".into(),
                mesh: quad.into(),
                material: Material { albedo, specular: None },
                casts_shadows: true,
            }],
            lights,
            background: Rgb::ZERO,
            settings: RenderSettings::default(),
            outputs: Outputs::default(),
        }
    }

    fn sun(dir: Vec3, e: f32) -> Light {
        Light {
            name: "sun".into(),
            kind: LightKind::Sun,
            keys: vec![LightKey { position: Vec3::ZERO, direction: dir.normalize(), intensity: Rgb::splat(e) }],
            casts_shadows: true,
        }
    }

    #[test]
    fn lambert_under_a_sun_is_albedo_times_irradiance_over_pi() {
        let scene = plane_scene(Albedo::Constant(Rgb::splat(0.8)), vec![sun(Vec3::Z, PI)]);
        let accel = BruteForce::new(&scene);
        let sp = surface_point(&scene, 0, 0, 0.5, [0.2, 0.3, 0.5], None, Vec3::Z);
        assert!((sp.ng - Vec3::Z).length() < 1e-6);
        let l = shade(&scene, &accel, Shadows::Exact, &sp, Vec3::Z, 0.5);
        assert!((l - Rgb::splat(0.8)).abs().max_element() < 1e-6, "{l}");
        // Oblique sun: cos 60° = 0.5.
        let scene = plane_scene(Albedo::Constant(Rgb::splat(0.8)), vec![sun(Vec3::new(3f32.sqrt(), 0.0, 1.0), PI)]);
        let l = shade(&scene, &accel, Shadows::Exact, &sp, Vec3::Z, 0.5);
        assert!((l.x - 0.4).abs() < 1e-6, "{l}");
        // Sun from behind the plane: dark.
        let scene = plane_scene(Albedo::Constant(Rgb::splat(0.8)), vec![sun(-Vec3::Z, PI)]);
        assert_eq!(shade(&scene, &accel, Shadows::Exact, &sp, Vec3::Z, 0.5), Rgb::ZERO);
    }

    #[test]
    fn checker_cell_zero_is_the_minus_x_minus_y_corner() {
        let checker = Albedo::Checker { cell: 0.25, offset: Vec2::new(1.0, 1.0), even: Rgb::splat(0.8), odd: Rgb::splat(0.2) };
        let scene = plane_scene(checker, vec![]);
        let mut sp = surface_point(&scene, 0, 0, 0.0, [1.0, 0.0, 0.0], None, Vec3::Z);
        let m = &scene.objects[0].material;
        sp.rest = Vec3::new(-0.9, -0.9, 0.0);
        assert_eq!(albedo(m, &sp), Rgb::splat(0.8));
        sp.rest = Vec3::new(-0.7, -0.9, 0.0);
        assert_eq!(albedo(m, &sp), Rgb::splat(0.2));
        sp.rest = Vec3::new(-0.7, -0.7, 0.0);
        assert_eq!(albedo(m, &sp), Rgb::splat(0.8));
    }

    #[test]
    fn spot_cone_is_hard_and_has_no_falloff_inside() {
        let spot = Light {
            name: "spot".into(),
            kind: LightKind::Spot { cos_half_angle: (0.25f32).atan().cos(), cos_inner: (0.25f32).atan().cos() },
            keys: vec![LightKey { position: Vec3::new(0.0, 0.0, -1.0), direction: -Vec3::Z, intensity: Rgb::splat(36.0 * PI) }],
            casts_shadows: true,
        };
        let scene = plane_scene(Albedo::Constant(Rgb::ONE), vec![spot]);
        let accel = BruteForce::new(&scene);
        let wo = Vec3::Z;
        let mut sp = surface_point(&scene, 0, 0, 0.5, [0.2, 0.3, 0.5], None, wo);
        // Directly below the spot at distance 3: E = I / 9, radiance = E / π = 4.
        sp.position = Vec3::new(0.0, 0.0, -4.0);
        let l = shade(&scene, &accel, Shadows::Exact, &sp, wo, 0.5);
        assert!((l.x - 4.0).abs() < 1e-4, "{l}");
        // Just outside the cone (radius 0.75 at distance 3): dark.
        sp.position = Vec3::new(0.76, 0.0, -4.0);
        assert_eq!(shade(&scene, &accel, Shadows::Exact, &sp, wo, 0.5), Rgb::ZERO);
        sp.position = Vec3::new(0.74, 0.0, -4.0);
        assert!(shade(&scene, &accel, Shadows::Exact, &sp, wo, 0.5).x > 3.0);
    }

    #[test]
    fn spot_falls_off_smoothly_between_its_cones() {
        // Outer cone 40°, inner 20° (KHR_lights_punctual's falloff): full inside the
        // inner cone, a² between, with a linear in cos θ from the outer to the inner.
        let (outer, inner) = (40f32.to_radians(), 20f32.to_radians());
        let spot = Light {
            name: "spot".into(),
            kind: LightKind::Spot { cos_half_angle: outer.cos(), cos_inner: inner.cos() },
            keys: vec![LightKey { position: Vec3::new(0.0, 0.0, -1.0), direction: -Vec3::Z, intensity: Rgb::splat(PI) }],
            casts_shadows: false,
        };
        let scene = plane_scene(Albedo::Constant(Rgb::ONE), vec![spot]);
        let accel = BruteForce::new(&scene);
        let wo = Vec3::Z;
        let mut sp = surface_point(&scene, 0, 0, 0.5, [0.2, 0.3, 0.5], None, wo);
        for deg in [0.0f32, 10.0, 19.9, 25.0, 30.0, 35.0, 39.9, 40.1, 60.0] {
            let th = deg.to_radians();
            // A point on the plane z = -4 (3 below the spot) at angle θ off the axis.
            sp.position = Vec3::new(3.0 * th.tan(), 0.0, -4.0);
            let d2 = 9.0 / th.cos().powi(2);
            let full = th.cos() / d2; // E/π with I = π: cos θ / r²
            let a = ((th.cos() - outer.cos()) / (inner.cos() - outer.cos())).clamp(0.0, 1.0);
            let want = if deg > 40.0 { 0.0 } else { full * a * a };
            let l = shade(&scene, &accel, Shadows::Exact, &sp, wo, 0.5).x;
            assert!((l - want).abs() <= 1e-5 * full, "{deg}°: {l} vs {want}");
        }
    }
}
