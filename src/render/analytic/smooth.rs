//! Smooth shading integrated in time by adaptive Gauss–Legendre quadrature
//! ([`super::closed_form::ClosedForm::Smooth`]; DESIGN.md §5, "Shading in closed
//! form in time").
//!
//! A moving object that is flat-shaded (no vertex normals), of one constant
//! albedo, under static sun and point lights, whose shadow rays nothing can block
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

/// Whether the triangle normals of two spans meeting at a time may differ by at
/// most this much (`|n̂_a × n̂_b|`) for their shading to be one continuous run.
const SAME_PLANE: f64 = 1e-7;

/// Whether moving `object` qualifies as [`super::closed_form::ClosedForm::Smooth`]
/// (module docs); the lights are static (the caller's condition).
pub(super) fn is_smooth(scene: &Scene, plan: &ShadowPlan, object: usize) -> bool {
    let o = &scene.objects[object];
    !o.mesh.is_static()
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
