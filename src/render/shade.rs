//! Surface shading shared by every method: the hit point and its frame from a
//! triangle, a time and barycentrics; Lambert plus Blinn-Phong under delta lights
//! with shadow rays at the same shutter time (direct lighting only).
//!
//! Everything here is in render space at one time `t`: the lights, the vertices
//! and the shadow rays all come from the same keys (DESIGN.md §1).

use super::camera::Projection;
use super::shadow_plan::ShadowPlan;
use crate::accel::{Accel, Ray};
use crate::geometry::triangle_at_f64;
use crate::scene::{Albedo, LightKey, LightKind, Material, Object, Rgb, Scene, TextureFilter};
use glam::{DVec3, Vec2, Vec3};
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
        // The f32 cross product overflows for edges beyond ~4e9 (its squared length
        // passes f32::MAX): take it in f64. Only then, so that ordinary triangles
        // keep their f32 normal bit for bit.
        let [a, b, c] = p.map(|v| v.as_dvec3());
        ng = (b - a).cross(c - a).normalize_or_zero().as_vec3();
    }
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
/// the eye; finite always (saturated where an end projects beyond `f32`).
pub fn motion_vector(scene: &Scene, proj: &Projection, object: u32, tri: u32, b: Bary) -> Vec2 {
    let mesh = &scene.objects[object as usize].mesh;
    if mesh.is_static() {
        return Vec2::ZERO;
    }
    let p0 = interp3(mesh.triangle_at(tri, 0.0), b).as_dvec3();
    let p1 = interp3(mesh.triangle_at(tri, 1.0), b).as_dvec3();
    match (proj.project(p0), proj.project(p1)) {
        (Some(a), Some(c)) => {
            let m = Vec2::new((c.0 - a.0) as f32, -(c.1 - a.1) as f32);
            if m.is_finite() {
                m
            } else {
                // An end a hair in front of the eye projects to ±inf: saturated,
                // and inf - inf (both ends there) is no motion.
                Vec2::new(m.x, m.y).map(|v| if v.is_nan() { 0.0 } else { saturate1(v) })
            }
        }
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
            // Wrapping keeps the parity (2 divides 2⁶⁴); `as i64` saturates far out.
            if i.wrapping_add(j).rem_euclid(2) == 0 {
                *even
            } else {
                *odd
            }
        }
        Albedo::Texture(tex, filter) => texture_lookup(tex, *filter, sp.uv),
    }
}

/// The linear value of `tex` at texture coordinates `uv` (`v` up, row 0 of the
/// image at the top), the image repeating in both directions.
///
/// With `u' = frac(u)`, `v' = frac(v)` the point is `(x, y) = (u' W, (1 − v') H)` in
/// texel units; texel `(i, j)` covers `[i, i+1) × [j, j+1)`, its centre at
/// `(i + ½, j + ½)`. [`TextureFilter::Nearest`] takes the texel the point is in;
/// [`TextureFilter::Bilinear`] the four texels whose centres surround it, `i₀ =
/// ⌊x − ½⌋` and `i₀ + 1` (each taken modulo `W`, so the taps repeat like the image)
/// with weights `1 − f` and `f`, `f = x − ½ − i₀`, and the same in `y`. The
/// texels are linear already (decoded from sRGB once), so the filter averages
/// linear values. A coordinate that is not finite reads texel 0 with weight 1.
pub fn texture_lookup(tex: &crate::scene::Texture, filter: TextureFilter, uv: Vec2) -> Rgb {
    let (w, h) = (tex.width, tex.height);
    if w == 0 || h == 0 || tex.texels.len() < w as usize * h as usize {
        return Rgb::ZERO;
    }
    let u = uv.x - uv.x.floor();
    let v = uv.y - uv.y.floor();
    let texel = |x: u32, y: u32| tex.texels[y as usize * w as usize + x as usize];
    match filter {
        TextureFilter::Nearest => {
            let x = ((u * w as f32) as u32).min(w - 1);
            let y = (((1.0 - v) * h as f32) as u32).min(h - 1);
            texel(x, y)
        }
        TextureFilter::Bilinear => {
            // One axis: the two taps (repeating) and the weight of the second.
            let axis = |s: f32, n: u32| -> (u32, u32, f32) {
                let x = s * n as f32 - 0.5;
                if !x.is_finite() {
                    return (0, 0, 0.0);
                }
                let i0 = x.floor();
                let f = (x - i0).clamp(0.0, 1.0);
                let i0 = (i0 as i64).rem_euclid(n as i64) as u32;
                (i0, if i0 + 1 == n { 0 } else { i0 + 1 }, f)
            };
            let (x0, x1, fx) = axis(u, w);
            let (y0, y1, fy) = axis(1.0 - v, h);
            let top = texel(x0, y0) * (1.0 - fx) + texel(x1, y0) * fx;
            let bottom = texel(x0, y1) * (1.0 - fx) + texel(x1, y1) * fx;
            top * (1.0 - fy) + bottom * fy
        }
    }
}

/// The unit roundoff of `f32`, `2⁻²⁴`.
const U32: f64 = f32::EPSILON as f64 / 2.0;

/// The next `f32` after `x` towards `+inf` (`up`) or `-inf`, for finite `x`
/// (`f32::next_up` needs Rust 1.86).
fn next_f32(x: f32, up: bool) -> f32 {
    if x == 0.0 {
        let tiny = f32::from_bits(1);
        return if up { tiny } else { -tiny };
    }
    let b = x.to_bits();
    f32::from_bits(if (x > 0.0) == up { b + 1 } else { b - 1 })
}

/// Where shadow rays from `sp` start at time `t`, on the side of the surface the
/// light direction `wi` is on: an error-bounded spawn point after pbrt-v4
/// (`OffsetRayOrigin`), scale-invariant and relative to the surface's own
/// coordinates, never to the camera or to an absolute length.
///
/// 1. The surface is the triangle at `t` as the exact shadow test sees it
///    (`triangle_at_f64`: the `f32` keys interpolated in `f64`). The shading
///    position is projected onto its plane, so the base point's height above the
///    plane is zero up to `f64` rounding, whatever error the position had (the
///    analytic solver's `f32` rounding, the stochastic method's float hit distance).
/// 2. The base is moved along the unit normal by `δ`, then rounded to `f32`
///    **away from the surface** in each component, so the `f32` origin's height
///    above the plane is at least `δ` (at most `δ` plus one `f32` spacing per
///    component, ~1 ulp of the coordinates: 0.06 at 10⁶ units from the camera).
/// 3. `δ` bounds what the shadow test itself may get wrong about which side of the
///    plane the origin is on, with `r` the triangle's extent around the base and
///    `a = r² / |2·area|` its thinness:
///    * the exact `f64` predicate ([`Shadows::Exact`], and the BVH and brute-force
///      backends): `2⁻³² (n̂·|p| + r (1 + a))`, a million times its rounding error;
///    * Embree's `f32` test ([`Shadows::Backend`]) adds `16 u r (1 + a)` (its
///      triangle test works on `f32` differences of vertices and origin; `u = 2⁻²⁴`)
///      and, for a moving mesh, `4 u n̂·|v|` (Embree interpolates the keys in `f32`).
///
/// Everything scales with the scene: at any scale the offset is a fixed number of
/// `f32` spacings of the surface's own coordinates. Only what `f32` cannot resolve
/// (a caster closer to the receiver than ~1 ulp of their coordinates) is lost.
pub fn shadow_origin(scene: &Scene, sp: &SurfacePoint, t: f32, wi: Vec3, shadows: Shadows) -> Vec3 {
    let mesh = &scene.objects[sp.object as usize].mesh;
    let tri = triangle_at_f64(mesh, sp.triangle, t as f64);
    let p = sp.position.as_dvec3();
    let wi = wi.as_dvec3();
    let cross = (tri[1] - tri[0]).cross(tri[2] - tri[0]);
    let twice_area = cross.length();
    let (n, base) = if twice_area > 0.0 && twice_area.is_finite() {
        let n = cross / twice_area;
        let n = if n.dot(wi) < 0.0 { -n } else { n };
        (n, p - n * (p - tri[0]).dot(n))
    } else {
        // No plane (a degenerate triangle, which the exact test never hits): along
        // the shading frame's geometric normal, from the position itself.
        let ng = sp.ng.as_dvec3();
        (if ng.dot(wi) < 0.0 { -ng } else { ng }, p)
    };
    if !(base.is_finite() && n.is_finite()) {
        return sp.position;
    }
    let r = tri.iter().map(|v| (*v - base).abs().max_element()).fold(0.0, f64::max);
    let thin = if twice_area > 0.0 { (r * r / twice_area).min(1e12) } else { 1e12 };
    let mut delta = 2f64.powi(-32) * (n.abs().dot(base.abs()) + r * (1.0 + thin));
    if shadows == Shadows::Backend {
        delta += 16.0 * U32 * r * (1.0 + thin);
        if !mesh.is_static() {
            let (seg, _) = mesh.segment_at(t);
            let m = mesh
                .segment_vertices(sp.triangle, seg)
                .iter()
                .flatten()
                .fold(DVec3::ZERO, |m, v| m.max(v.as_dvec3().abs()));
            delta += 4.0 * U32 * n.abs().dot(m);
        }
    }
    let o = base + n * delta;
    let mut out = o.as_vec3().to_array();
    for (i, x) in out.iter_mut().enumerate() {
        if n[i] > 0.0 && (*x as f64) < o[i] {
            *x = next_f32(*x, true);
        } else if n[i] < 0.0 && (*x as f64) > o[i] {
            *x = next_f32(*x, false);
        }
    }
    let out = Vec3::from_array(out);
    if out.is_finite() {
        out
    } else {
        sp.position
    }
}

/// How shadow rays are answered.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Shadows {
    /// The backend's own (fast, float) occlusion test.
    Backend,
    /// [`Accel::occluded_exact`]: identical on every backend.
    Exact,
}

/// `v` with every component clamped to the finite range: the saturating step of
/// the shading arithmetic (see [`shade`]). The identity on finite values.
pub fn saturate(v: Rgb) -> Rgb {
    v.clamp(Rgb::splat(-f32::MAX), Rgb::splat(f32::MAX))
}

fn saturate1(x: f32) -> f32 {
    x.clamp(-f32::MAX, f32::MAX)
}

/// The energy-normalised Blinn-Phong lobe `(e + 8)/(8π) · (n·h)^e`, as `f32`
/// computes it where that is finite (so ordinary lobes keep their bits); where the
/// normalisation overflows (an exponent beyond `f32`, which the scene's `f64`
/// value becomes as `inf`) it saturates, and `(n·h)^e = 0` then gives the lobe's
/// limit 0 off the peak instead of `inf · 0 = NaN`.
pub fn blinn_phong_lobe(exponent: f32, nh: f32) -> f32 {
    let lobe = (exponent + 8.0) / (8.0 * PI) * nh.powf(exponent);
    if lobe.is_finite() {
        return lobe;
    }
    saturate1(saturate1((exponent + 8.0) / (8.0 * PI)) * nh.powf(exponent))
}

/// Outgoing radiance towards the viewer at `sp`, time `t`: the sum over all
/// lights of Lambert plus normalised Blinn-Phong, each light tested for shadow
/// with a ray at `t` when it casts shadows. `wo` points towards the viewer.
///
/// The arithmetic cannot overflow into `inf` or `NaN`: every factor and partial
/// result is saturated to the finite range ([`saturate`], the identity on finite
/// values, so ordinary scenes keep their bits). An albedo, irradiance or lobe
/// beyond `f32` (or their product) gives the largest finite radiance, and a zero
/// factor then still gives zero, not `inf · 0 = NaN`.
///
/// `plan` (the analytic method's, with [`Shadows::Exact`] only) skips the shadow rays
/// nothing can block ([`ShadowPlan`]), which never changes the result.
/// From `p` towards a light in `state`: the unit direction `wi`, the shadow ray's
/// direction (`wi` for a sun; the unnormalised vector to a point or spot light),
/// the ray's end in units of that direction (∞; just short of the light), and
/// the squared distance (∞ for a sun). `None` at the light itself.
#[inline]
pub fn towards_light(kind: LightKind, state: &LightKey, p: Vec3) -> Option<(Vec3, Vec3, f32, f32)> {
    match kind {
        LightKind::Sun => Some((state.direction, state.direction, f32::INFINITY, f32::INFINITY)),
        LightKind::Point | LightKind::Spot { .. } => {
            let d = state.position - p;
            let r2 = d.length_squared();
            if r2 <= 0.0 {
                return None;
            }
            Some((d / r2.sqrt(), d, 1.0 - 1e-4, r2))
        }
    }
}

pub fn shade(
    scene: &Scene,
    accel: &dyn Accel,
    shadows: Shadows,
    plan: Option<&ShadowPlan>,
    sp: &SurfacePoint,
    wo: Vec3,
    t: f32,
) -> Rgb {
    let obj: &Object = &scene.objects[sp.object as usize];
    let kd = saturate(albedo(&obj.material, sp)) * (1.0 / PI);
    let wo = wo.normalize_or_zero();
    let mut radiance = Rgb::ZERO;
    for (li, light) in scene.lights.iter().enumerate() {
        let state = light.at(t);
        if state.intensity == Rgb::ZERO {
            continue;
        }
        // Direction towards the light, irradiance at normal incidence, and the
        // shadow ray's end (in units of the unnormalised direction).
        let Some((wi, to_light, tmax, r2)) = towards_light(light.kind, &state, sp.position) else {
            continue;
        };
        let e = match light.kind {
            LightKind::Sun => state.intensity,
            LightKind::Point | LightKind::Spot { .. } => {
                let mut e = saturate(state.intensity / r2);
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
                e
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
            // The plan decides first, from the point itself (the ray's origin, which
            // only an axis-planar object's test needs, lies within its offset of it).
            let origin = || shadow_origin(scene, sp, t, wi, shadows);
            let skipped = shadows == Shadows::Exact && plan.is_some_and(|plan| plan.skips(li, sp.object, (&obj.mesh, sp.triangle, t), sp.position, origin, to_light));
            if !skipped {
                let ray = Ray { origin: origin(), dir: to_light, tmin: 0.0, tmax, time: t };
                let blocked = match shadows {
                    Shadows::Backend => accel.occluded(&ray),
                    Shadows::Exact => accel.occluded_exact(&ray),
                };
                if blocked {
                    continue;
                }
            }
        }
        let mut brdf = kd;
        if let Some(spec) = obj.material.specular {
            let h = (wi + wo).normalize_or_zero();
            let nh = sp.n.dot(h).max(0.0);
            brdf = saturate(brdf + saturate(spec.color * blinn_phong_lobe(spec.exponent, nh)));
        }
        radiance = saturate(radiance + saturate(saturate(brdf * e) * cos));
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
            inputs: Vec::new(),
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
        let l = shade(&scene, &accel, Shadows::Exact, None, &sp, Vec3::Z, 0.5);
        assert!((l - Rgb::splat(0.8)).abs().max_element() < 1e-6, "{l}");
        // Oblique sun: cos 60° = 0.5.
        let scene = plane_scene(Albedo::Constant(Rgb::splat(0.8)), vec![sun(Vec3::new(3f32.sqrt(), 0.0, 1.0), PI)]);
        let l = shade(&scene, &accel, Shadows::Exact, None, &sp, Vec3::Z, 0.5);
        assert!((l.x - 0.4).abs() < 1e-6, "{l}");
        // Sun from behind the plane: dark.
        let scene = plane_scene(Albedo::Constant(Rgb::splat(0.8)), vec![sun(-Vec3::Z, PI)]);
        assert_eq!(shade(&scene, &accel, Shadows::Exact, None, &sp, Vec3::Z, 0.5), Rgb::ZERO);
    }

    /// The spawn point is on the light's side of the exact plane, by at least its
    /// bound and by at most a few `f32` spacings of the coordinates, at every scale
    /// and distance, for static and moving triangles; and the exact shadow test from
    /// it never hits the surface it starts on.
    #[test]
    fn shadow_origins_clear_their_surface_by_a_few_ulps_at_every_scale() {
        let mut state = 0x2545_f491_4f6c_dd1du64;
        let mut next = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut worst = 0.0f64;
        for case in 0..4000 {
            let scale = 10f64.powi((case % 13) as i32 - 6);
            let far = [0.0, 1e2, 1e4, 1e6][case % 4] * scale.max(1.0);
            let corner = |next: &mut dyn FnMut() -> f64| {
                Vec3::new(
                    ((next() - 0.5) * scale + far) as f32,
                    ((next() - 0.5) * scale) as f32,
                    ((next() - 0.5) * scale - far - 4.0 * scale) as f32,
                )
            };
            let k0: Vec<Vec3> = (0..3).map(|_| corner(&mut next)).collect();
            let moving = case % 3 == 0;
            let keys = if moving { vec![k0.clone(), (0..3).map(|_| corner(&mut next)).collect()] } else { vec![k0.clone()] };
            let mut scene = plane_scene(Albedo::Constant(Rgb::ONE), vec![]);
            scene.objects[0].mesh = std::sync::Arc::new(MotionMesh::new(keys, vec![[0, 1, 2]]).unwrap());
            let t = next() as f32;
            let (u, v) = (next(), next());
            let (u, v) = if u + v > 1.0 { (1.0 - u, 1.0 - v) } else { (u, v) };
            let b = [(1.0 - u - v) as f32, u as f32, v as f32];
            let tri = triangle_at_f64(&scene.objects[0].mesh, 0, t as f64);
            let n = (tri[1] - tri[0]).cross(tri[2] - tri[0]).normalize();
            if !n.is_finite() {
                continue;
            }
            let sp = surface_point(&scene, 0, 0, t, b, None, n.as_vec3());
            // A light direction on the normal's side, down to grazing.
            let tangent = n.any_orthonormal_vector();
            let elevation = 1e-3 + next() * 1.5;
            let wi = (n * elevation.sin() + tangent * elevation.cos()).as_vec3();
            for shadows in [Shadows::Exact, Shadows::Backend] {
                let o = shadow_origin(&scene, &sp, t, wi, shadows).as_dvec3();
                let height = (o - tri[0]).dot(n);
                let m = tri.iter().fold(0.0f64, |m, p| m.max(p.abs().max_element())).max(o.abs().max_element());
                let ulps = height / (m * f32::EPSILON as f64);
                assert!(height > 0.0, "case {case} {shadows:?}: height {height:e}");
                // The exact bound is below one ulp; Embree's adds ~16 u per extent.
                let limit = if shadows == Shadows::Exact { 2.0 } else { 64.0 };
                if shadows == Shadows::Exact {
                    worst = worst.max(ulps);
                }
                assert!(ulps < limit, "case {case} {shadows:?}: {ulps} ulps (scale {scale:e}, far {far:e})");
                let hit = crate::geometry::ray_triangle_f64(o, wi.as_dvec3(), tri);
                assert!(hit.is_none(), "case {case} {shadows:?}: the shadow ray hits its own triangle at {hit:?}");
            }
        }
        assert!(worst > 0.1, "the exact offset should be about an ulp, worst {worst}");
    }

    #[test]
    fn blinn_phong_lobe_is_finite_for_every_exponent() {
        for e in [1.0f32, 64.0, 1e6, 1e30, f32::MAX, f32::INFINITY] {
            for nh in [0.0f32, 0.5, 0.999_999, 1.0] {
                let l = blinn_phong_lobe(e, nh);
                assert!(l.is_finite() && l >= 0.0, "exponent {e}, n·h {nh}: {l}");
                let plain = (e + 8.0) / (8.0 * PI) * nh.powf(e);
                if plain.is_finite() {
                    assert_eq!(l.to_bits(), plain.to_bits(), "ordinary lobes keep their bits");
                }
            }
        }
        assert_eq!(blinn_phong_lobe(f32::INFINITY, 0.5), 0.0);
        assert_eq!(blinn_phong_lobe(f32::INFINITY, 1.0), f32::MAX);
        assert_eq!(saturate(Rgb::new(f32::INFINITY, -f32::INFINITY, 0.25)), Rgb::new(f32::MAX, -f32::MAX, 0.25));
    }

    #[test]
    fn overflowing_inputs_shade_finite() {
        // Albedo inf under irradiance 3e38, a sun's zero channel: MAX where lit, 0
        // where the light has no energy (not inf · 0 = NaN).
        let sun = Light {
            name: "sun".into(),
            kind: LightKind::Sun,
            keys: vec![LightKey { position: Vec3::ZERO, direction: Vec3::Z, intensity: Rgb::new(3e38, 0.0, 1.0) }],
            casts_shadows: true,
        };
        let scene = plane_scene(Albedo::Constant(Rgb::splat(f32::INFINITY)), vec![sun.clone(), sun]);
        let accel = BruteForce::new(&scene);
        let sp = surface_point(&scene, 0, 0, 0.5, [0.2, 0.3, 0.5], None, Vec3::Z);
        let l = shade(&scene, &accel, Shadows::Exact, None, &sp, Vec3::Z, 0.5);
        // B: two lights of 1 on an albedo saturated to f32::MAX: 2 MAX / π.
        let b = f32::MAX * (1.0 / PI);
        assert_eq!(l, Rgb::new(f32::MAX, 0.0, b + b), "{l}");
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

    /// A 4 × 2 grey texture whose texel `(i, j)` (column, row from the top) is
    /// `i + 10 j`: bilinear interpolation reproduces that affine function exactly
    /// between texel centres, `x − ½ + 10 (y − ½)` at texel coordinates `(x, y)`.
    fn ramp() -> crate::scene::Texture {
        crate::scene::Texture {
            path: "ramp".into(),
            width: 4,
            height: 2,
            texels: (0..2).flat_map(|j| (0..4).map(move |i| Vec3::splat((i + 10 * j) as f32))).collect(),
        }
    }

    #[test]
    fn bilinear_lookup_matches_hand_computed_values() {
        let tex = ramp();
        let at = |u: f32, v: f32| texture_lookup(&tex, TextureFilter::Bilinear, Vec2::new(u, v));
        let close = |a: Rgb, want: f32| (a - Rgb::splat(want)).abs().max_element() < 1e-5;
        // u = 0.4: x = 1.6, taps 1 and 2 with weights 0.9, 0.1; v = 0.3: y = 1.4, rows 0
        // and 1 with weights 0.1, 0.9: 1.1 + 10 · 0.9.
        assert!(close(at(0.4, 0.3), 10.1), "{}", at(0.4, 0.3));
        // At a texel centre, that texel: (2.5, 0.5) is texel (2, 0).
        assert!(close(at(2.5 / 4.0, 1.0 - 0.5 / 2.0), 2.0));
        // The taps repeat: u = 0.05 (x = 0.2) mixes column 3 (0.3) and column 0 (0.7);
        // v = 0.95 (y = 0.1) mixes row 1 (0.4) and row 0 (0.6): 0.9 + 4.
        assert!(close(at(0.05, 0.95), 0.3 * 3.0 + 4.0), "{}", at(0.05, 0.95));
        // Coordinates outside [0, 1) repeat the image.
        for (u, v) in [(0.4, 0.3), (0.05, 0.95), (0.71, 0.12)] {
            let far = texture_lookup(&tex, TextureFilter::Bilinear, Vec2::new(u + 3.0, v - 2.0));
            assert!((far - at(u, v)).abs().max_element() < 1e-4, "({u}, {v}): {far} vs {}", at(u, v));
        }
        // Continuous across a texel edge, unlike nearest.
        let (a, b) = (at(0.25 - 1e-4, 0.5), at(0.25 + 1e-4, 0.5));
        assert!((a - b).abs().max_element() < 1e-2, "{a} {b}");
        // Not finite: finite anyway.
        for uv in [Vec2::NAN, Vec2::splat(f32::INFINITY), Vec2::new(1e30, -1e30)] {
            assert!(texture_lookup(&tex, TextureFilter::Bilinear, uv).is_finite(), "{uv}");
        }
    }

    #[test]
    fn nearest_lookup_is_the_texel_the_point_is_in() {
        let tex = ramp();
        let mut state = 0x9e37_79b9_7f4a_7c15u64;
        for _ in 0..10_000 {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            let u = (state >> 40) as f32 / (1u32 << 24) as f32 * 6.0 - 3.0;
            let v = (state & 0xff_ffff) as f32 / (1u32 << 24) as f32 * 6.0 - 3.0;
            // What staa looked up before filters existed.
            let (fu, fv) = (u - u.floor(), v - v.floor());
            let x = ((fu * 4.0) as u32).min(3);
            let y = (((1.0 - fv) * 2.0) as u32).min(1);
            let want = tex.texels[(y * 4 + x) as usize];
            assert_eq!(texture_lookup(&tex, TextureFilter::Nearest, Vec2::new(u, v)), want, "({u}, {v})");
        }
        // Texel (1, 0) covers u in [0.25, 0.5), v in (0.5, 1].
        assert_eq!(texture_lookup(&tex, TextureFilter::Nearest, Vec2::new(0.3, 0.9)), Vec3::splat(1.0));
        assert_eq!(texture_lookup(&tex, TextureFilter::Nearest, Vec2::new(0.3, 0.1)), Vec3::splat(11.0));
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
        let l = shade(&scene, &accel, Shadows::Exact, None, &sp, wo, 0.5);
        assert!((l.x - 4.0).abs() < 1e-4, "{l}");
        // Just outside the cone (radius 0.75 at distance 3): dark.
        sp.position = Vec3::new(0.76, 0.0, -4.0);
        assert_eq!(shade(&scene, &accel, Shadows::Exact, None, &sp, wo, 0.5), Rgb::ZERO);
        sp.position = Vec3::new(0.74, 0.0, -4.0);
        assert!(shade(&scene, &accel, Shadows::Exact, None, &sp, wo, 0.5).x > 3.0);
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
            let l = shade(&scene, &accel, Shadows::Exact, None, &sp, wo, 0.5).x;
            assert!((l - want).abs() <= 1e-5 * full, "{deg}°: {l} vs {want}");
        }
    }
}
