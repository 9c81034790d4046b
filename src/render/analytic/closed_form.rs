//! Shading integrated along the visible spans in closed form, where it is known
//! exactly (DESIGN.md §5, "Shading in closed form in time"; `render.closed_form`,
//! on by default): the limit of the temporal sampler, with no temporal noise.
//!
//! The eye ray of a position is fixed. When an object lies in one plane that is
//! the same at every shutter time (a floor or a wall sliding or turning in its own
//! plane, a conveyor belt, a turntable), the ray meets it at the same point `p`
//! with the same normal all shutter long: only *which part of the object* is at
//! `p` changes. With static lights and no moving caster that can reach its shadow
//! rays ([`ShadowPlan::fixed_shadows`]), its shading at the
//! position is then a function of the albedo at `p` alone. For an albedo that is
//! constant or a procedural checker, that is a step function of time whose steps
//! are known exactly: the checker's lines `x_rest = c` (and `y_rest = c`) are
//! crossed where `Σ_i e_i(u) (r_i − c) = 0` — the span's oriented edge functions
//! `e_i` (quadratics in the segment parameter `u`, the solver's own) weighted by
//! the vertices' rest coordinates `r_i`, since the barycentrics are
//! `e_i / Σ e_j` — so the breakpoints are roots of quadratics. The object's
//! contribution `∫ L dμ` over its visible time is then `Σ_pieces L(piece) μ(piece)`,
//! one shading evaluation per distinct albedo of a span, with no temporal noise at
//! all: the temporal strata of such an object are not sampled.
//!
//! Which lines can be crossed: on a visible span `Σ e_j` keeps its sign, and the
//! rest position `Σ e_i r_i / Σ e_j` is a rational quadratic Bézier curve with
//! positive weights, inside the hull of its control points (the Bernstein
//! coefficients' ratios); only lines through that range are solved (the
//! triangle's rest box where the weights change sign).
//!
//! **Moving shadows on a static object** ([`ClosedForm::Shadowed`]): a static
//! object under static lights has a fixed point and normal; what changes is
//! whether its shadow rays are blocked by the moving casters that can reach them
//! (the shadow plan's regions). The times where a shadow ray may start or stop
//! hitting a caster's triangle are where one edge function changes sign while the
//! other two agree (and the hit is in front), or where `D` changes sign inside
//! ([`coverage_changes`]); they cut each span into pieces, each shaded once at its
//! midpoint with the exact shadow rays of that time. A superset of the changes:
//! a breakpoint lost in rounding costs a piece's measure at most.
//!
//! What is approximate, and how much: the plane test allows each vertex
//! [`PLANE_TOL`] (relative) off the plane (render-space vertices are `f32`
//! transforms of the scene's), so `p` may move by that much; the shading of all
//! the pieces of a span with one albedo is evaluated at the first one's midpoint
//! (as any sample in them would be, bit for bit up to the `f32` rounding of `p`).
//! Objects whose shading could vary otherwise (textures on moving objects, a
//! deforming or tilting object, moving lights, moving casters over a moving
//! object, more than [`MAX_SWEEPS`] moving sweeps over a static one) are sampled in
//! time as before — except a moving flat-shaded object of one albedo that nothing can
//! shadow, under sun and point lights, whose smooth shading is integrated by
//! adaptive quadrature ([`ClosedForm::Smooth`], [`super::smooth`]).

use super::{Analytic, ShadeAt};
use crate::coverage::{moving_cross, orientation_cubic, MovingTriangle, PreparedTriangle};
use crate::math::poly::Poly;
use crate::render::shade;
use crate::render::shadow_plan::{Planar, ShadowPlan};
use crate::render::visibility::{Span, SpanGeometry, VisibleList};
use crate::scene::{Albedo, Rgb, Scene};
use glam::{DVec3, Vec3};
use std::collections::HashMap;
use std::sync::Arc;

/// Relative distance (of the object's largest coordinate) a vertex may lie off
/// the object's plane at any key.
pub(super) const PLANE_TOL: f64 = 1e-6;

/// The most checker lines per axis over an object's rest extent: beyond that the
/// object is sampled in time (each span would solve up to this many quadratics).
const MAX_LINES: f64 = 4096.0;

/// How an object's shading at a fixed eye ray is integrated in time.
#[derive(Debug, Clone, PartialEq)]
pub(super) enum ClosedForm {
    /// Sampled in time (stratified temporal samples).
    Sampled,
    /// Moving in its own fixed plane under fixed lighting and shadows: a step
    /// function of its albedo's steps (checker lines).
    Plane,
    /// Static under static lights, shadowed by moving casters: a step function
    /// of the times its shadow rays are blocked, per light the (caster,
    /// triangle, segment) sweeps that can block them.
    Shadowed(Vec<Sweeps>),
    /// Moving, flat-shaded, of one albedo, unshadowed, under sun and point
    /// lights: smooth between known kinks, integrated by adaptive quadrature
    /// ([`super::smooth`]).
    Smooth,
}

impl ClosedForm {
    pub(super) fn is_closed(&self) -> bool {
        !matches!(self, ClosedForm::Sampled)
    }
}

/// The (caster, triangle, segment) sweeps that can block one light's shadow rays
/// of an object, grouped per (caster, segment) with the box of the group's sweep
/// over the segment (padded by [`SWEEP_PAD`] of its magnitude): a shadow ray is
/// tested against its caster's box over the whole shutter, then a group's box,
/// before any of its triangles.
#[derive(Debug, Clone, Default, PartialEq)]
pub(super) struct Sweeps {
    groups: Vec<Group>,
    casters: Vec<CasterSweep>,
}

/// One caster's groups: `groups[first..first + segments]`, in segment order, and
/// the union of their boxes.
#[derive(Debug, Clone, PartialEq)]
struct CasterSweep {
    lo: DVec3,
    hi: DVec3,
    first: usize,
    segments: u32,
}

#[derive(Debug, Clone, PartialEq)]
struct Group {
    object: u32,
    segment: u32,
    lo: DVec3,
    hi: DVec3,
    /// Per triangle of the caster, the padded box of its sweep over the segment
    /// (shared by every object the caster can shadow).
    triangles: Arc<[(DVec3, DVec3)]>,
}

/// Per (caster, segment): its triangles' sweep boxes ([`Group::triangles`]).
type BoxCache = HashMap<(u32, u32), Arc<[(DVec3, DVec3)]>>;

/// The padded box of `points`.
fn padded_box(points: impl Iterator<Item = DVec3>) -> (DVec3, DVec3) {
    let (lo, hi) = points.fold((DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)), |(a, b), p| (a.min(p), b.max(p)));
    let pad = DVec3::splat(SWEEP_PAD * lo.abs().max(hi.abs()).max_element() + 1e-30);
    (lo - pad, hi + pad)
}

impl Sweeps {
    fn is_empty(&self) -> bool {
        self.groups.is_empty()
    }
}

/// Relative padding of a sweep's box.
const SWEEP_PAD: f64 = 1e-6;

/// The most sweeps a shadowed object may test per position, over all lights:
/// beyond that it is sampled in time. A span scans the triangles of every group
/// its shadow ray meets, a few nanoseconds each, where sampling costs a few
/// shadow rays per stratum: a faceted ball of 2256 triangles in 8 segments over a
/// backdrop (18 048 sweeps) took 10.2 s in closed form against 2.2 s sampled
/// (128², `--target-error 0.008`); `door_swing`'s door has 768.
const MAX_SWEEPS: usize = 2048;

/// Per object: how its shading at a fixed eye ray is integrated in time (module
/// docs). `enabled` false (`render.closed_form = false`): all sampled.
pub(super) fn closed_form_objects(scene: &Scene, enabled: bool, plan: &ShadowPlan) -> Vec<ClosedForm> {
    let lights_static = scene.lights.iter().all(|l| l.is_static());
    let mut boxes = HashMap::new();
    (0..scene.objects.len())
        .map(|i| {
            if !enabled || !lights_static {
                ClosedForm::Sampled
            } else if scene.objects[i].mesh.is_static() {
                shadowed(scene, plan, i as u32, &mut boxes)
            } else if moving_in_plane(scene, plan, i) {
                ClosedForm::Plane
            } else if super::smooth::is_smooth(scene, plan, i) {
                ClosedForm::Smooth
            } else {
                ClosedForm::Sampled
            }
        })
        .collect()
}

/// A static object under static lights: [`ClosedForm::Shadowed`] by the moving
/// casters that can reach its shadow rays (none: one evaluation per span), unless
/// they have more than [`MAX_SWEEPS`] (triangle, segment) sweeps.
fn shadowed(scene: &Scene, plan: &ShadowPlan, object: u32, boxes: &mut BoxCache) -> ClosedForm {
    let casters: Vec<Vec<u32>> = (0..scene.lights.len())
        .map(|li| if scene.lights[li].casts_shadows { plan.moving_casters(scene, li, object) } else { Vec::new() })
        .collect();
    // Counted before any box is built.
    let total: usize = casters
        .iter()
        .flatten()
        .map(|&c| scene.objects[c as usize].mesh.triangle_count() * scene.objects[c as usize].mesh.segments() as usize)
        .sum();
    if total > MAX_SWEEPS {
        return ClosedForm::Sampled;
    }
    let mut per_light = Vec::with_capacity(scene.lights.len());
    for list in &casters {
        let mut sweeps = Sweeps::default();
        for &c in list {
            let mesh = &scene.objects[c as usize].mesh;
            let first = sweeps.groups.len();
            for segment in 0..mesh.segments() {
                let triangles = boxes
                    .entry((c, segment))
                    .or_insert_with(|| {
                        (0..mesh.triangle_count() as u32)
                            .map(|t| padded_box(mesh.segment_vertices(t, segment).iter().flat_map(|p| [p[0].as_dvec3(), p[1].as_dvec3()])))
                            .collect()
                    })
                    .clone();
                let (lo, hi) = triangles.iter().fold((DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)), |(a, b), t| (a.min(t.0), b.max(t.1)));
                sweeps.groups.push(Group { object: c, segment, lo, hi, triangles });
            }
            let (lo, hi) =
                sweeps.groups[first..].iter().fold((DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)), |(a, b), g| (a.min(g.lo), b.max(g.hi)));
            sweeps.casters.push(CasterSweep { lo, hi, first, segments: mesh.segments() });
        }
        per_light.push(sweeps);
    }
    ClosedForm::Shadowed(per_light)
}

/// Whether moving `object` qualifies as [`ClosedForm::Plane`] (module docs).
fn moving_in_plane(scene: &Scene, plan: &ShadowPlan, i: usize) -> bool {
    let shadows = scene.lights.iter().any(|l| l.casts_shadows);
    let o = &scene.objects[i];
    let Some(normal) = fixed_plane(o.mesh.keys(), o.mesh.triangles()) else {
        return false;
    };
    // Shading normals, where the mesh has them, must all be the plane's.
    if let Some(normals) = o.mesh.normals() {
        let along = |n: &Vec3| {
            let n = n.as_dvec3();
            n.length() > 0.0 && n.normalize().cross(normal).length() <= PLANE_TOL
        };
        if !normals.iter().flatten().all(along) {
            return false;
        }
    }
    let pattern_ok = match &o.material.albedo {
        Albedo::Constant(_) => true,
        Albedo::Checker { cell, .. } => {
            let rest = o.mesh.rest();
            let extent = |k: usize| {
                let (lo, hi) = rest.iter().fold((f32::INFINITY, f32::NEG_INFINITY), |(a, b), r| (a.min(r[k]), b.max(r[k])));
                (hi - lo) as f64
            };
            *cell > 0.0 && cell.is_finite() && extent(0) / (*cell as f64) <= MAX_LINES && extent(1) / (*cell as f64) <= MAX_LINES
        }
        Albedo::Texture(..) => false,
    };
    if !pattern_ok {
        return false;
    }
    // Its shadows must not change: no other caster that moves can reach
    // its shadow rays (the shadow plan's regions), and the object itself
    // either casts none or is axis-planar (a shadow ray leaving such a
    // plane cannot meet it again).
    if shadows {
        let self_clear = !o.casts_shadows || Planar::of(&o.mesh).is_some();
        if !(self_clear && plan.fixed_shadows(scene, i as u32)) {
            return false;
        }
    }
    true
}

/// The unit normal of the one plane every vertex of every key lies in (within
/// [`PLANE_TOL`]), if there is one.
fn fixed_plane(keys: &[Vec<Vec3>], triangles: &[[u32; 3]]) -> Option<DVec3> {
    let first = keys.first()?;
    // The plane of the key's largest triangle.
    let mut best = (0.0, DVec3::ZERO, DVec3::ZERO);
    for t in triangles {
        let [a, b, c] = t.map(|v| first.get(v as usize).map(|p| p.as_dvec3()));
        let (Some(a), Some(b), Some(c)) = (a, b, c) else { return None };
        let n = (b - a).cross(c - a);
        if n.length() > best.0 {
            best = (n.length(), n, a);
        }
    }
    if !(best.0 > 0.0 && best.0.is_finite()) {
        return None;
    }
    let n = best.1 / best.0;
    let d = n.dot(best.2);
    let magnitude = keys.iter().flatten().fold(0.0f64, |m, p| m.max(p.abs().max_element() as f64));
    let tol = PLANE_TOL * magnitude;
    keys.iter().flatten().all(|p| (n.dot(p.as_dvec3()) - d).abs() <= tol).then_some(n)
}

/// `Σ L μ` over the pieces of an object's spans, the measures of equal radiances
/// summed first (in `f64`): shading that does not change comes out as `L · τ`,
/// bit for bit what one sample of it gives.
#[derive(Default)]
struct Radiances(Vec<(Rgb, f64)>);

impl Radiances {
    fn add(&mut self, l: Rgb, measure: f64) {
        match self.0.iter_mut().find(|e| e.0 == l) {
            Some(e) => e.1 += measure,
            None => self.0.push((l, measure)),
        }
    }

    fn total(&self) -> Rgb {
        self.0.iter().fold(Rgb::ZERO, |a, &(l, m)| a + l * m as f32)
    }
}

/// A checker's lines on one rest axis: `x = k · cell − offset`.
#[derive(Clone, Copy)]
struct Lines {
    cell: f64,
    offset: f64,
}

impl Analytic<'_> {
    /// `∫ L dμ` of `object` over its visible spans in `list`, shaded `at` the
    /// list's own ray or a position borrowing it, and the shading evaluations it
    /// took; `None` where the steps cannot be found (a non-finite polynomial), for
    /// the caller to sample instead. A borrowing ray takes the steps of its own
    /// point on the plane (the edge functions of its direction) and is shaded as
    /// any borrowing sample is.
    pub(super) fn closed_form_integral(&self, list: &VisibleList, object: u32, at: ShadeAt, wo: Vec3) -> Option<(Rgb, u32)> {
        if let ClosedForm::Shadowed(sweeps) = &self.closed_form[object as usize] {
            return Some(self.shadowed_integral(list, object, at, wo, sweeps));
        }
        if self.closed_form[object as usize] == ClosedForm::Smooth {
            return Some(self.smooth_integral(list, object, at, wo));
        }
        let obj = &self.scene.objects[object as usize];
        let lines = match &obj.material.albedo {
            Albedo::Checker { cell, offset, .. } => Some([
                Lines { cell: *cell as f64, offset: offset.x as f64 },
                Lines { cell: *cell as f64, offset: offset.y as f64 },
            ]),
            _ => None,
        };
        let mut sum = Radiances::default();
        let mut evaluations = 0u32;
        let mut breaks = Vec::new();
        // Per distinct albedo of a span: (albedo, measure, a time inside).
        let mut groups: Vec<(Rgb, f64, f64)> = Vec::new();
        for span in list.spans.iter().filter(|s| s.object == object) {
            breaks.clear();
            breaks.push(span.t0);
            let geometry = match at {
                ShadeAt::Own => list.polys[span.poly as usize],
                ShadeAt::Borrowed { dir } => self.geometry_for(span, dir),
            };
            if let Some(lines) = &lines {
                self.checker_breaks(&geometry, span, lines, &mut breaks)?;
            }
            breaks.push(span.t1);
            groups.clear();
            for (a, b) in pieces(&mut breaks, span) {
                let mid = 0.5 * (a + b);
                let key = self.albedo_at(list, span, mid, at, wo);
                let m = self.temporal.measure(a, b);
                match groups.iter_mut().find(|g| g.0 == key) {
                    Some(g) => g.1 += m,
                    None => groups.push((key, m, mid)),
                }
            }
            for &(_, m, t) in &groups {
                let l = self.shade_at(list, span, t, at, wo);
                sum.add(l, m);
                evaluations += 1;
            }
        }
        Some((sum.total(), evaluations))
    }

    /// [`Self::closed_form_integral`] of a [`ClosedForm::Shadowed`] object: its
    /// point does not move, so its shading changes only where one of its shadow
    /// rays starts or stops being blocked, which is where the ray starts or stops
    /// covering one of the sweeps — the exact coverage solver's interval ends, the
    /// shadow ray taken as a ray from its origin. Every piece between successive
    /// ends (a superset of the changes) is shaded at its midpoint, with the exact
    /// shadow rays of that time.
    fn shadowed_integral(&self, list: &VisibleList, object: u32, at: ShadeAt, wo: Vec3, sweeps: &[Sweeps]) -> (Rgb, u32) {
        let mut sum = Radiances::default();
        let mut evaluations = 0u32;
        let mut breaks = Vec::new();
        for span in list.spans.iter().filter(|s| s.object == object) {
            breaks.clear();
            breaks.push(span.t0);
            breaks.push(span.t1);
            let sp = self.surface_at(list, span, 0.5 * (span.t0 + span.t1), at, wo);
            for (li, light) in self.scene.lights.iter().enumerate() {
                let Some(groups) = sweeps.get(li).filter(|s| !s.is_empty()) else { continue };
                // The shadow ray shading casts (its direction, its end).
                let Some((wi, dir, tmax, _)) = shade::towards_light(light.kind, &light.at(0.0), sp.position) else { continue };
                if !wi.is_finite() {
                    continue;
                }
                let smax = tmax as f64;
                let origin = shade::shadow_origin(self.scene, &sp, span.t0 as f32, wi, shade::Shadows::Exact).as_dvec3();
                let d = dir.as_dvec3();
                for c in &groups.casters {
                    if !ray_meets_box(origin, d, smax, c.lo, c.hi) {
                        continue;
                    }
                    // Only the segments the span's times reach.
                    let segs = c.segments.max(1) as f64;
                    let k0 = ((span.t0 * segs).floor().max(0.0) as usize).min(c.segments as usize);
                    let k1 = ((span.t1 * segs).ceil().max(0.0) as usize).min(c.segments as usize);
                    for g in &groups.groups[c.first + k0..c.first + k1] {
                        let mesh = &self.scene.objects[g.object as usize].mesh;
                        let k = g.segment as f64;
                        let (u0, u1) = ((span.t0 * segs - k).max(0.0), (span.t1 * segs - k).min(1.0));
                        if !(u1 > u0) || !ray_meets_box(origin, d, smax, g.lo, g.hi) {
                            continue;
                        }
                        for (tri, &(lo, hi)) in g.triangles.iter().enumerate() {
                            // The triangle's own sweep box first.
                            if ray_meets_box(origin, d, smax, lo, hi) {
                                let v = mesh.segment_vertices(tri as u32, g.segment).map(|p| [p[0].as_dvec3() - origin, p[1].as_dvec3() - origin]);
                                coverage_changes(v, d, u0, u1, |u| breaks.push((k + u) / segs));
                            }
                        }
                    }
                }
            }
            for (a, b) in pieces(&mut breaks, span) {
                let l = self.shade_at(list, span, 0.5 * (a + b), at, wo);
                sum.add(l, self.temporal.measure(a, b));
                evaluations += 1;
            }
        }
        (sum.total(), evaluations)
    }

    /// The albedo of `span`'s surface point at time `t` (the point shading takes:
    /// [`Analytic::surface_at`]).
    fn albedo_at(&self, list: &VisibleList, span: &Span, t: f64, at: ShadeAt, wo: Vec3) -> Rgb {
        shade::albedo(&self.scene.objects[span.object as usize].material, &self.surface_at(list, span, t, at, wo))
    }

    /// The edge functions and `D` of `span`'s triangle for the ray along `dir`.
    fn geometry_for(&self, span: &Span, dir: DVec3) -> SpanGeometry {
        let mesh = &self.scene.objects[span.object as usize].mesh;
        if mesh.is_static() {
            // Never a closed-form object's (they move); a still point has no steps.
            return SpanGeometry::Static { bary: [1.0 / 3.0; 3], distance: 0.0 };
        }
        let verts = mesh.segment_vertices(span.triangle, span.segment);
        let tri = MovingTriangle {
            start: verts.map(|v| v[0].as_dvec3()),
            end: verts.map(|v| v[1].as_dvec3()),
            ids: mesh.triangles()[span.triangle as usize],
        };
        let prep = PreparedTriangle::new(&tri);
        SpanGeometry::Moving { edges: prep.edge_polys(dir), d: prep.d_poly(), segments: mesh.segments() }
    }

    /// Appends the times in `(span.t0, span.t1)` where the span's rest point
    /// crosses a checker line (either axis).
    fn checker_breaks(&self, geometry: &SpanGeometry, span: &Span, lines: &[Lines; 2], out: &mut Vec<f64>) -> Option<()> {
        let SpanGeometry::Moving { edges, segments, .. } = *geometry else {
            // A static triangle's point does not move.
            return Some(());
        };
        let mesh = &self.scene.objects[span.object as usize].mesh;
        let idx = mesh.triangles()[span.triangle as usize];
        let rest = idx.map(|v| mesh.rest()[v as usize].as_dvec3());
        let s = segments.max(1) as f64;
        let k = span.segment as f64;
        let (u0, u1) = ((span.t0 * s - k).clamp(0.0, 1.0), (span.t1 * s - k).clamp(0.0, 1.0));
        if !(u1 > u0) {
            return Some(());
        }
        let denom = edges[0].add(&edges[1]).add(&edges[2]);
        if !denom.is_finite() {
            return None;
        }
        let db = denom.bernstein(u0, u1);
        let positive = db.iter().all(|&w| w > 0.0);
        let negative = db.iter().all(|&w| w < 0.0);
        for (axis, l) in lines.iter().enumerate() {
            let num = edges[0].scale(rest[0][axis]).add(&edges[1].scale(rest[1][axis])).add(&edges[2].scale(rest[2][axis]));
            if !num.is_finite() {
                return None;
            }
            // The range of the rest coordinate over the span.
            let (lo, hi) = if positive || negative {
                let nb = num.bernstein(u0, u1);
                (0..nb.len()).fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), i| {
                    let r = nb[i] / db[i];
                    (a.min(r), b.max(r))
                })
            } else {
                let r = [rest[0][axis], rest[1][axis], rest[2][axis]];
                (r[0].min(r[1]).min(r[2]), r[0].max(r[1]).max(r[2]))
            };
            if !(lo.is_finite() && hi.is_finite()) {
                return None;
            }
            let first = ((lo + l.offset) / l.cell).ceil();
            let last = ((hi + l.offset) / l.cell).floor();
            if !(last - first <= MAX_LINES) {
                return None;
            }
            let mut j = first;
            while j <= last {
                let c = j * l.cell - l.offset;
                let g = num.sub(&denom.scale(c));
                for &u in g.sign_change_roots(u0, u1).as_slice() {
                    out.push((k + u) / s);
                }
                j += 1.0;
            }
        }
        Some(())
    }
}

/// The pieces of `span` between successive `breaks` (sorted here), clipped to
/// the span, empty ones left out.
fn pieces<'b>(breaks: &'b mut Vec<f64>, span: &Span) -> impl Iterator<Item = (f64, f64)> + 'b {
    breaks.sort_by(f64::total_cmp);
    breaks.dedup();
    let (t0, t1) = (span.t0, span.t1);
    breaks.windows(2).map(move |w| (w[0].max(t0), w[1].min(t1))).filter(|(a, b)| b > a)
}

/// Calls `push(u)` at every `u` of `(u0, u1)` where the ray `s d`, `s > 0`, may
/// start or stop hitting the triangle whose vertices move from `v[i][0]` to
/// `v[i][1]` (relative to the ray's origin): where one edge function `e_ij =
/// d · (v_i × v_j)` changes sign while the other two agree in sign (the hit point
/// crosses that edge) and the hit lies in front (`D = v_0 · (v_1 × v_2)` of their
/// sign), or where `D` changes sign with all three agreeing (the triangle's plane
/// passes the origin). Plain `f64`: a change missed in rounding costs only the
/// measure of a piece, whose shading is evaluated exactly at its midpoint.
///
/// Out of line: inlined into `Analytic::closed_form_integral` (as the compiler
/// chose after unrelated changes elsewhere) `door_swing`'s closed form took 4 % more
/// instructions (callgrind, 96², 1 thread: 1866M against 1796M).
#[inline(never)]
fn coverage_changes(v: [[DVec3; 2]; 3], d: DVec3, u0: f64, u1: f64, mut push: impl FnMut(f64)) {
    let p = v.map(|x| x[0]);
    let dp = v.map(|x| x[1] - x[0]);
    let edge = |i: usize, j: usize| {
        let k = moving_cross(p[i], p[j], dp[i], dp[j]);
        Poly::new([d.dot(k[0]), d.dot(k[1]), d.dot(k[2])])
    };
    let e = [edge(1, 2), edge(2, 0), edge(0, 1)];
    // Cheap rejection: an edge function of one sign throughout, against another
    // of the other sign throughout, leaves the ray outside at every u.
    let signs = e.map(|q| q.fixed_sign(u0, u1));
    if signs.contains(&1) && signs.contains(&-1) {
        return;
    }
    let (dd, _) = orientation_cubic(&MovingTriangle { start: p, end: v.map(|x| x[1]), ids: [0, 1, 2] });
    for i in 0..3 {
        for &u in e[i].sign_change_roots(u0, u1).as_slice() {
            let (a, b) = (e[(i + 1) % 3].eval(u), e[(i + 2) % 3].eval(u));
            let dv = dd.eval(u);
            if a * b >= 0.0 && dv * (a + b) >= 0.0 {
                push(u);
            }
        }
    }
    for &u in dd.sign_change_roots(u0, u1).as_slice() {
        let x = e.map(|q| q.eval(u));
        if (x[0] >= 0.0 && x[1] >= 0.0 && x[2] >= 0.0) || (x[0] <= 0.0 && x[1] <= 0.0 && x[2] <= 0.0) {
            push(u);
        }
    }
}

/// Whether the ray `o + s d`, `0 < s < smax`, meets the closed box `[lo, hi]`
/// (slabs; a zero component must lie inside its slab).
fn ray_meets_box(o: DVec3, d: DVec3, smax: f64, lo: DVec3, hi: DVec3) -> bool {
    let (mut s0, mut s1) = (0.0f64, smax);
    for k in 0..3 {
        if d[k] == 0.0 {
            if o[k] < lo[k] || o[k] > hi[k] {
                return false;
            }
            continue;
        }
        let (a, b) = ((lo[k] - o[k]) / d[k], (hi[k] - o[k]) / d[k]);
        let (a, b) = if a <= b { (a, b) } else { (b, a) };
        s0 = s0.max(a);
        s1 = s1.min(b);
        if !(s0 <= s1) {
            return false;
        }
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::load_scene_str;
    use std::path::Path;

    /// A scene of one object moving as `keys` with `albedo`, a sun (casting shadows
    /// when `shadows`), plus `extra` TOML.
    fn scene(keys: &str, albedo: &str, shadows: bool, extra: &str) -> Scene {
        let text = format!(
            r#"
[render]
width = 8
height = 8
[camera]
position = [0, 0, 4]
[[objects]]
name = "plane"
shape = {{ quad = {{ size = [2, 2] }} }}
material = {{ albedo = {albedo} }}
motion_segments = 4
{keys}
[[lights]]
type = "sun"
direction = [0, 0, 1]
casts_shadows = {shadows}
{extra}
"#
        );
        load_scene_str(Path::new("t.toml"), &text, &[]).unwrap_or_else(|e| panic!("{e}"))
    }

    const SLIDE: &str = "[[objects.keys]]\ntime = 0\ntranslate = [-1, 0, 0]\n[[objects.keys]]\ntime = 1\ntranslate = [1, 0.5, 0]";
    const TURN: &str = "[[objects.keys]]\ntime = 0\nrotate = { axis = [0, 0, 1], angle = 0 }\n[[objects.keys]]\ntime = 1\nrotate = { axis = [0, 0, 1], angle = 200 }";
    const TILT: &str = "[[objects.keys]]\ntime = 0\nrotate = { axis = [0, 1, 0], angle = 0 }\n[[objects.keys]]\ntime = 1\nrotate = { axis = [0, 1, 0], angle = 30 }";
    const TOWARDS: &str = "[[objects.keys]]\ntime = 0\ntranslate = [0, 0, 0]\n[[objects.keys]]\ntime = 1\ntranslate = [0, 0, 1]";
    const CHECKER: &str = "{ checker = { cell = 0.25, even = 0.8, odd = 0.2 } }";

    /// Which objects of `s` qualify (the plan as a render builds it).
    fn eligible(s: &Scene) -> Vec<bool> {
        closed_form_objects(s, true, &ShadowPlan::new(s, true)).iter().map(ClosedForm::is_closed).collect()
    }

    #[test]
    fn objects_moving_in_their_own_plane_under_fixed_lighting_qualify() {
        for keys in [SLIDE, TURN] {
            for albedo in ["0.7", CHECKER] {
                for shadows in [false, true] {
                    let s = scene(keys, albedo, shadows, "");
                    assert_eq!(eligible(&s), vec![true], "{keys} {albedo} {shadows}");
                    // Turned off: everything is sampled.
                    assert_eq!(closed_form_objects(&s, false, &ShadowPlan::new(&s, true)), vec![ClosedForm::Sampled]);
                }
            }
        }
    }

    #[test]
    fn anything_that_changes_the_shading_in_time_does_not() {
        // Leaving the plane (tilting, moving towards the camera): the hit point moves.
        for keys in [TILT, TOWARDS] {
            assert_eq!(eligible(&scene(keys, CHECKER, false, "")), vec![false], "{keys}");
        }
        // Static: shadowed by nothing (a render's constant-shading shortcut takes
        // it); by a moving caster between it and the sun, when that casts shadows.
        let sweeps = |s: &Scene| match &closed_form_objects(s, true, &ShadowPlan::new(s, true))[0] {
            ClosedForm::Shadowed(per_light) => per_light.iter().map(|g| g.groups.len()).collect::<Vec<_>>(),
            other => panic!("{other:?}"),
        };
        assert_eq!(sweeps(&scene("", CHECKER, true, "")), vec![0]);
        // A moving light.
        let moving_light = "[[lights]]\ntype = \"point\"\nintensity = 1\n[[lights.keys]]\ntime = 0\nposition = [0, 0, 2]\n[[lights.keys]]\ntime = 1\nposition = [1, 0, 2]";
        assert_eq!(eligible(&scene(SLIDE, CHECKER, false, moving_light)), vec![false]);
        // A moving shadow caster between the plane and the sun (which casts shadows).
        let ball = |z: f32| format!("[[objects]]\nname = \"ball\"\nshape = {{ sphere = {{ radius = 0.2, rings = 8, sectors = 16 }} }}\n[[objects.keys]]\ntime = 0\ntranslate = [0, 0, {z}]\n[[objects.keys]]\ntime = 1\ntranslate = [0.5, 0, {z}]");
        assert!(!eligible(&scene(SLIDE, CHECKER, true, &ball(1.0)))[0]);
        // ... which does not matter when no light casts shadows, nor when it moves
        // behind the plane, where no shadow ray of the plane can reach it.
        assert!(eligible(&scene(SLIDE, CHECKER, false, &ball(1.0)))[0]);
        assert!(eligible(&scene(SLIDE, CHECKER, true, &ball(-1.0)))[0]);
        // The static plane under that ball: its shadow rays meet the ball's sweeps
        // (one group per segment of its motion: one), none when the ball is
        // behind it or the sun casts no shadows.
        assert_eq!(sweeps(&scene("", CHECKER, true, &ball(1.0))), vec![1]);
        assert_eq!(sweeps(&scene("", CHECKER, true, &ball(-1.0))), vec![0]);
        assert_eq!(sweeps(&scene("", CHECKER, false, &ball(1.0))), vec![0]);
        // A checker too fine for its extent.
        assert_eq!(eligible(&scene(SLIDE, "{ checker = { cell = 1e-4, even = 0.8, odd = 0.2 } }", false, "")), vec![false]);
    }

    #[test]
    fn the_fixed_plane_allows_rounding_only() {
        let key = vec![Vec3::new(0.0, 0.0, -4.0), Vec3::new(1.0, 0.0, -4.0), Vec3::new(0.0, 1.0, -4.0), Vec3::new(1.0, 1.0, -4.0)];
        let tris = vec![[0, 1, 2], [1, 3, 2]];
        let n = fixed_plane(&[key.clone(), key.clone()], &tris).expect("planar");
        assert!((n.z.abs() - 1.0).abs() < 1e-12);
        // A vertex one f32 ulp off: still the plane; 1e-4 off: not.
        let mut k2 = key.clone();
        k2[3].z = f32::from_bits((-4.0f32).to_bits() + 1);
        assert!(fixed_plane(&[key.clone(), k2.clone()], &tris).is_some());
        k2[3].z = -4.0004;
        assert!(fixed_plane(&[key.clone(), k2], &tris).is_none());
        // Degenerate everywhere: no plane.
        let flat = vec![Vec3::ZERO; 4];
        assert!(fixed_plane(&[flat], &tris).is_none());
    }
}
