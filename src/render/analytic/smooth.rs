//! Smooth shading integrated in time by adaptive Gauss–Legendre quadrature
//! ([`super::closed_form::ClosedForm::Smooth`]; DESIGN.md §5, "Shading in closed
//! form in time").
//!
//! A moving object that is flat-shaded (no vertex normals), of at most
//! [`MAX_TRIANGLES`] triangles and one constant albedo, under static sun and point lights, whose shadow rays nothing can block
//! ([`ShadowPlan::unshadowed`]: no other caster reaches them and the object casts
//! none or is convex and seen from outside — a box or a die turning, a cube
//! tumbling through the frame) shades every visible point by the triangle's
//! normal, the point and the lights alone. Along a visible span that is a smooth
//! function of time (a rational function of the segment parameter under a sqrt),
//! except where a light passes the triangle's plane (`N(u) · (light) = 0`: the
//! Lambert term's clamp, a kink) — and `N(u) = e1(u) × e2(u)` is a quadratic,
//! so those times are the roots of a quadratic (sun) or a cubic (point light:
//! `N(u) · (P − a(u))`).
//!
//! The object's visible time is cut at those kinks and into runs of abutting spans
//! over which the shading is continuous (the same triangle in successive segments,
//! or triangles of one plane); each run's `∫ L dμ` is the 3-point Gauss–Legendre
//! rule in the temporal measure, accepted where it agrees with the 2-point rule
//! within [`QUAD_TOL`] (relative, of the run's mean radiance, or absolute below
//! radiance 1) and otherwise halved, down to [`MAX_DEPTH`] halvings (where the
//! 3-point value is taken). A run of tens of segments of a door turning by a few
//! degrees each takes the first five evaluations; the rule's own error there is
//! far below the tolerance (the difference of the two rules bounds the coarser
//! one's error, and the finer one's is smaller by orders of magnitude).
//!
//! What is not exact: the quadrature error (bounded as above); the Blinn-Phong lobe
//! `(n·h)^e` is smooth to order `e` where `n · h` passes zero, and not split there;
//! a non-box temporal filter's own kink (the triangle filter's peak) is not split.

use super::{Analytic, ShadeAt};
use crate::coverage::moving_cross;
use crate::math::poly::Poly;
use crate::render::shadow_plan::ShadowPlan;
use crate::render::visibility::{Span, VisibleList};
use crate::scene::{Albedo, LightKind, Rgb, Scene};
use glam::{DVec3, Vec3};

/// Relative tolerance of a run's two quadrature rules (of `max(1, mean radiance)`
/// times the run's measure).
const QUAD_TOL: f64 = 1e-3;

/// The most halvings of a run.
const MAX_DEPTH: u32 = 12;

/// The most triangles of a smooth object. Every run takes at least five
/// evaluations and a faceted object's runs end at every edge its point crosses:
/// a dense one (a faceted ball of 2256 triangles turning, 128²) would take
/// several times the evaluations of its temporal strata. A decision per object,
/// not per position, so that it does not depend on how a position's spans are cut.
const MAX_TRIANGLES: usize = 256;

/// Whether the triangle normals of two spans meeting at a time may differ by at
/// most this much (`|n̂_a × n̂_b|`) for their shading to be one continuous run.
const SAME_PLANE: f64 = 1e-7;

/// Whether moving `object` qualifies as [`super::closed_form::ClosedForm::Smooth`]
/// (module docs); the lights are static (the caller's condition).
pub(super) fn is_smooth(scene: &Scene, plan: &ShadowPlan, object: usize) -> bool {
    let o = &scene.objects[object];
    !o.mesh.is_static()
        && o.mesh.triangle_count() <= MAX_TRIANGLES
        && o.mesh.normals().is_none()
        && matches!(o.material.albedo, Albedo::Constant(_))
        && scene.lights.iter().all(|l| matches!(l.kind, LightKind::Sun | LightKind::Point))
        && plan.unshadowed(scene, object as u32)
}

/// A piece of a run: `[t0, t1]` of span `span` (an index into the list's spans).
#[derive(Debug, Clone, Copy)]
struct Piece {
    span: usize,
    t0: f64,
    t1: f64,
}

impl Analytic<'_> {
    /// `∫ L dμ` of a smooth `object` over its visible spans in `list` (module
    /// docs) and the shading evaluations it took.
    pub(super) fn smooth_integral(&self, list: &VisibleList, object: u32, at: ShadeAt, wo: Vec3) -> (Rgb, u32) {
        let mesh = &self.scene.objects[object as usize].mesh;
        let mut sum = DVec3::ZERO;
        let mut evaluations = 0u32;
        let mut run: Vec<Piece> = Vec::new();
        let mut breaks = Vec::new();
        let mut last: Option<(usize, f64)> = None;
        for (si, span) in list.spans.iter().enumerate().filter(|(_, s)| s.object == object) {
            breaks.clear();
            self.kinks(span, &mut breaks);
            // A new run unless this span continues the last one's shading.
            let continues = last.is_some_and(|(li, t1)| t1 == span.t0 && continuous(mesh, &list.spans[li], span));
            if !continues && !run.is_empty() {
                let (v, n) = self.integrate_run(list, &run, at, wo);
                sum += v;
                evaluations += n;
                run.clear();
            }
            let mut a = span.t0;
            for &k in breaks.iter().chain(std::iter::once(&span.t1)) {
                if k > a {
                    run.push(Piece { span: si, t0: a, t1: k });
                    if k < span.t1 {
                        // A kink: the run ends here.
                        let (v, n) = self.integrate_run(list, &run, at, wo);
                        sum += v;
                        evaluations += n;
                        run.clear();
                    }
                    a = k;
                }
            }
            last = Some((si, span.t1));
        }
        if !run.is_empty() {
            let (v, n) = self.integrate_run(list, &run, at, wo);
            sum += v;
            evaluations += n;
        }
        (sum.as_vec3(), evaluations)
    }

    /// The times inside `span` where a light passes its triangle's plane, sorted:
    /// the roots over the whole segment, so that they do not depend on where the
    /// span's own ends fall.
    fn kinks(&self, span: &Span, out: &mut Vec<f64>) {
        let mesh = &self.scene.objects[span.object as usize].mesh;
        let segs = mesh.segments().max(1) as f64;
        let k = span.segment as f64;
        let (u0, u1) = ((span.t0 * segs - k).clamp(0.0, 1.0), (span.t1 * segs - k).clamp(0.0, 1.0));
        if !(u1 > u0) {
            return;
        }
        let v = mesh.segment_vertices(span.triangle, span.segment).map(|p| [p[0].as_dvec3(), p[1].as_dvec3()]);
        let (a0, da) = (v[0][0], v[0][1] - v[0][0]);
        let n = moving_cross(v[1][0] - a0, v[2][0] - a0, (v[1][1] - v[1][0]) - da, (v[2][1] - v[2][0]) - da);
        for light in &self.scene.lights {
            let state = light.at(0.0);
            let roots = match light.kind {
                LightKind::Sun => {
                    let l = state.direction.as_dvec3();
                    Poly::new([n[0].dot(l), n[1].dot(l), n[2].dot(l), 0.0]).sign_change_roots(0.0, 1.0)
                }
                _ => {
                    let r = state.position.as_dvec3() - a0;
                    Poly::new([n[0].dot(r), n[1].dot(r) - n[0].dot(da), n[2].dot(r) - n[1].dot(da), -n[2].dot(da)]).sign_change_roots(0.0, 1.0)
                }
            };
            out.extend(roots.as_slice().iter().map(|&u| (k + u) / segs).filter(|&t| t > span.t0 && t < span.t1));
        }
        out.sort_by(f64::total_cmp);
        out.dedup();
    }

    /// `∫ L dμ` over a run of abutting pieces with continuous shading.
    fn integrate_run(&self, list: &VisibleList, run: &[Piece], at: ShadeAt, wo: Vec3) -> (DVec3, u32) {
        let (Some(first), Some(last)) = (run.first(), run.last()) else {
            return (DVec3::ZERO, 0);
        };
        let mut evaluations = 0;
        let value = self.adaptive(list, run, first.t0, last.t1, at, wo, MAX_DEPTH, &mut evaluations);
        (value, evaluations)
    }

    /// The 3-point rule over `[a, b]` of `run` where the 2-point rule agrees with
    /// it, else the sum over the two halves.
    #[allow(clippy::too_many_arguments)]
    fn adaptive(&self, list: &VisibleList, run: &[Piece], a: f64, b: f64, at: ShadeAt, wo: Vec3, depth: u32, evaluations: &mut u32) -> DVec3 {
        let h = self.temporal.measure(a, b);
        if !(h > 0.0) {
            return DVec3::ZERO;
        }
        let mut eval = |x: f64| {
            *evaluations += 1;
            self.radiance_in_run(list, run, a, b, h, x, at, wo)
        };
        const G2: f64 = 0.288_675_134_594_812_9; // 1 / (2 √3)
        const G3: f64 = 0.387_298_334_620_741_7; // √(3/5) / 2
        let two = (eval(0.5 - G2) + eval(0.5 + G2)) * (0.5 * h);
        let mid = eval(0.5);
        let three = (eval(0.5 - G3) * 5.0 + mid * 8.0 + eval(0.5 + G3) * 5.0) * (h / 18.0);
        let scale = (three.abs().max_element() / h).max(1.0);
        if (three - two).abs().max_element() <= QUAD_TOL * scale * h || depth == 0 || !three.is_finite() {
            return three;
        }
        let m = self.time_at(a, h, 0.5);
        if !(m > a && m < b) {
            return three;
        }
        self.adaptive(list, run, a, m, at, wo, depth - 1, evaluations) + self.adaptive(list, run, m, b, at, wo, depth - 1, evaluations)
    }

    /// The time at measure fraction `x` of `[a, a + …]` whose measure is `h`.
    fn time_at(&self, a: f64, h: f64, x: f64) -> f64 {
        if self.temporal.is_box() {
            a + h * x
        } else {
            self.temporal.inverse(self.temporal.cdf(a) + h * x)
        }
    }

    /// The radiance at measure fraction `x` of `[a, b]` (of measure `h`) in `run`.
    #[allow(clippy::too_many_arguments)]
    fn radiance_in_run(&self, list: &VisibleList, run: &[Piece], a: f64, b: f64, h: f64, x: f64, at: ShadeAt, wo: Vec3) -> DVec3 {
        let t = self.time_at(a, h, x).clamp(a, b);
        let piece = run.iter().find(|p| t <= p.t1).or(run.last());
        match piece {
            Some(p) => self.shade_at(list, &list.spans[p.span], t.clamp(p.t0, p.t1), at, wo).as_dvec3(),
            None => DVec3::ZERO,
        }
    }
}

/// Whether span `b`, starting where `a` ends, continues `a`'s shading: the same
/// triangle (the next segment), or a triangle of the same plane then.
fn continuous(mesh: &crate::geometry::MotionMesh, a: &Span, b: &Span) -> bool {
    if a.triangle == b.triangle {
        return true;
    }
    let t = b.t0;
    let normal = |s: &Span| {
        let v = crate::geometry::triangle_at_f64(mesh, s.triangle, t);
        (v[1] - v[0]).cross(v[2] - v[0]).normalize_or_zero()
    };
    let (na, nb) = (normal(a), normal(b));
    na.dot(nb) > 0.0 && na.cross(nb).length() <= SAME_PLANE
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::render::shadow_plan::Convex;
    use crate::scene::load_scene_str;
    use std::path::Path;

    /// A box turning in front of the camera, with `lights` and `extra` TOML.
    fn scene(shape: &str, albedo: &str, lights: &str, extra: &str) -> Scene {
        let text = format!(
            r#"
[render]
width = 8
height = 8
[camera]
position = [0, 0, 4]
[[objects]]
name = "body"
shape = {shape}
material = {{ albedo = {albedo} }}
motion_segments = 4
[[objects.keys]]
time = 0
rotate = {{ axis = [0, 1, 0], angle = 0 }}
[[objects.keys]]
time = 1
rotate = {{ axis = [0, 1, 0], angle = 90 }}
{lights}
{extra}
"#
        );
        load_scene_str(Path::new("t.toml"), &text, &[]).unwrap_or_else(|e| panic!("{e}"))
    }

    const BOX: &str = "{ box = { min = [-0.5, -0.5, -0.5], max = [0.5, 0.5, 0.5] } }";
    const SUN: &str = "[[lights]]\ntype = \"sun\"\ndirection = [1, 0.2, 1]";
    const POINT: &str = "[[lights]]\ntype = \"point\"\nposition = [1, 1, 2]\nintensity = 4";
    const SPOT: &str = "[[lights]]\ntype = \"spot\"\nposition = [0, 0, 3]\naxis = [0, 0, -1]\nhalf_angle = 40\nintensity = 20";

    fn smooth(s: &Scene) -> bool {
        is_smooth(s, &ShadowPlan::new(s, true), 0)
    }

    #[test]
    fn what_takes_the_quadrature_and_what_does_not() {
        // A turning box under suns and point lights, nothing else: smooth.
        assert!(smooth(&scene(BOX, "0.8", SUN, "")));
        assert!(smooth(&scene(BOX, "0.8", &format!("{SUN}\n{POINT}"), "")));
        // A spot's cone edge is a step in time.
        assert!(!smooth(&scene(BOX, "0.8", &format!("{SUN}\n{SPOT}"), "")));
        // A checker steps where its lines pass the point.
        assert!(!smooth(&scene(BOX, "{ checker = { cell = 0.25, even = 0.8, odd = 0.2 } }", SUN, "")));
        // Vertex normals (a sphere's) are not the flat normal the kinks are solved for.
        assert!(!smooth(&scene("{ sphere = { radius = 0.5, rings = 8, sectors = 16 } }", "0.8", SUN, "")));
        // Another caster between the box and the sun can shadow it.
        let blocker = "[[objects]]\nname = \"blocker\"\nshape = { quad = { size = [3, 3] } }\ntranslate = [1.5, 0, 1.5]\nrotate = { axis = [0, 1, 0], angle = 45 }";
        assert!(!smooth(&scene(BOX, "0.8", SUN, blocker)));
        // One behind it cannot (the sun's rays from the box go towards +z).
        let behind = "[[objects]]\nname = \"behind\"\nshape = { quad = { size = [8, 8] } }\ntranslate = [0, 0, -3]";
        assert!(smooth(&scene(BOX, "0.8", SUN, behind)));
        // Not convex (two boxes as one mesh would be; here a box with a notch is
        // modelled as an L of two boxes): its own shadows fall on it.
        let dir = tempfile::tempdir().unwrap();
        let obj = dir.path().join("l.obj");
        let mut text = String::new();
        for (x0, x1, y1) in [(0.0, 1.0, 0.4), (0.0, 0.4, 1.0)] {
            let base = text.lines().filter(|l| l.starts_with("v ")).count();
            for v in 0..8 {
                let (x, y, z) = ([x0, x1][v & 1], [0.0, y1][(v >> 1) & 1], [0.0, 0.5][v >> 2]);
                text += &format!("v {x} {y} {z}\n");
            }
            for [a, b, c, d] in [[1, 3, 4, 2], [5, 6, 8, 7], [1, 2, 6, 5], [3, 7, 8, 4], [1, 5, 7, 3], [2, 4, 8, 6]] {
                text += &format!("f {} {} {}\nf {} {} {}\n", a + base, b + base, c + base, a + base, c + base, d + base);
            }
        }
        std::fs::write(&obj, text).unwrap();
        assert!(!smooth(&scene(&format!("{{ mesh = {:?} }}", obj.to_string_lossy()), "0.8", SUN, "")));
        // The eye inside its swept box: its visible faces may be its inside.
        let big = "{ box = { min = [-5, -5, -5], max = [5, 5, 5] } }";
        assert!(!smooth(&scene(big, "0.8", SUN, "")));
        // Casting no shadows at all, it needs no convexity.
        let mut s = scene(big, "0.8", SUN, "");
        s.objects[0].casts_shadows = false;
        assert!(smooth(&s));
        // Finely faceted (flat, 2 × 11 × 24 triangles): sampled.
        let dir2 = tempfile::tempdir().unwrap();
        let fine = dir2.path().join("fine.obj");
        // The scene's own UV sphere, written without its normals.
        let ball = crate::scene::shapes::sphere(0.5, 12, 24);
        let mut text: String = ball.positions.iter().map(|p| format!("v {} {} {}\n", p.x, p.y, p.z)).collect();
        for t in &ball.triangles {
            text += &format!("f {} {} {}\n", t[0] + 1, t[1] + 1, t[2] + 1);
        }
        std::fs::write(&fine, text).unwrap();
        let s = scene(&format!("{{ mesh = {:?} }}", fine.to_string_lossy()), "0.8", SUN, "");
        assert!(s.objects[0].mesh.triangle_count() > MAX_TRIANGLES && s.objects[0].mesh.normals().is_none());
        assert!(Convex::of(&s.objects[0].mesh).is_some(), "the faceted ball is convex");
        assert!(!smooth(&s));
        // Static: constant (or shadowed) shading, not this form.
        let mut s = scene(BOX, "0.8", SUN, "");
        let still = vec![s.objects[0].mesh.keys()[0].clone()];
        s.objects[0].mesh = crate::geometry::MotionMesh::new(still, s.objects[0].mesh.triangles().to_vec()).unwrap().into();
        assert!(!smooth(&s));
    }
}
