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
//! What is approximate, and how much: the plane test allows each vertex
//! [`PLANE_TOL`] (relative) off the plane (render-space vertices are `f32`
//! transforms of the scene's), so `p` may move by that much; a piece's shading is
//! evaluated at its first piece's midpoint (as any sample in it would be, bit for
//! bit up to the `f32` rounding of `p`). Objects whose shading could vary
//! otherwise (textures, a deforming or tilting object, moving lights, moving
//! casters) are sampled in time as before.

use super::{Analytic, ShadeAt};
use crate::coverage::{MovingTriangle, PreparedTriangle};
use crate::render::shade;
use crate::render::shadow_plan::{Planar, ShadowPlan};
use crate::render::visibility::{Span, SpanGeometry, VisibleList};
use crate::scene::{Albedo, Rgb, Scene};
use glam::{DVec3, Vec3};

/// Relative distance (of the object's largest coordinate) a vertex may lie off
/// the object's plane at any key.
pub(super) const PLANE_TOL: f64 = 1e-6;

/// The most checker lines per axis over an object's rest extent: beyond that the
/// object is sampled in time (each span would solve up to this many quadratics).
const MAX_LINES: f64 = 4096.0;

/// Per object: whether its shading at a fixed eye ray is a step function of time
/// with breakpoints solved here (module docs). `enabled` false
/// (`render.closed_form = false`): none.
pub(super) fn closed_form_objects(scene: &Scene, enabled: bool, plan: &ShadowPlan) -> Vec<bool> {
    let lights_static = scene.lights.iter().all(|l| l.is_static());
    let shadows = scene.lights.iter().any(|l| l.casts_shadows);
    scene
        .objects
        .iter()
        .enumerate()
        .map(|(i, o)| {
            if !enabled || !lights_static || o.mesh.is_static() {
                return false;
            }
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
        })
        .collect()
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
        let obj = &self.scene.objects[object as usize];
        let lines = match &obj.material.albedo {
            Albedo::Checker { cell, offset, .. } => Some([
                Lines { cell: *cell as f64, offset: offset.x as f64 },
                Lines { cell: *cell as f64, offset: offset.y as f64 },
            ]),
            _ => None,
        };
        let mut sum = Rgb::ZERO;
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
            breaks.sort_by(f64::total_cmp);
            groups.clear();
            for w in breaks.windows(2) {
                let (a, b) = (w[0].max(span.t0), w[1].min(span.t1));
                if !(b > a) {
                    continue;
                }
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
                sum += l * m as f32;
                evaluations += 1;
            }
        }
        Some((sum, evaluations))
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
        closed_form_objects(s, true, &ShadowPlan::new(s, true))
    }

    #[test]
    fn objects_moving_in_their_own_plane_under_fixed_lighting_qualify() {
        for keys in [SLIDE, TURN] {
            for albedo in ["0.7", CHECKER] {
                for shadows in [false, true] {
                    let s = scene(keys, albedo, shadows, "");
                    assert_eq!(eligible(&s), vec![true], "{keys} {albedo} {shadows}");
                    // Turned off: everything is sampled.
                    assert_eq!(closed_form_objects(&s, false, &ShadowPlan::new(&s, true)), vec![false]);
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
        // Static: the constant-shading shortcut's, not this one's.
        assert_eq!(eligible(&scene("", CHECKER, false, "")), vec![false]);
        // A moving light.
        let moving_light = "[[lights]]\ntype = \"point\"\nintensity = 1\n[[lights.keys]]\ntime = 0\nposition = [0, 0, 2]\n[[lights.keys]]\ntime = 1\nposition = [1, 0, 2]";
        assert_eq!(eligible(&scene(SLIDE, CHECKER, false, moving_light)), vec![false]);
        // A moving shadow caster between the plane and the sun (which casts shadows).
        let ball = |z: f32| format!("[[objects]]\nname = \"ball\"\nshape = {{ sphere = {{ radius = 0.2 }} }}\n[[objects.keys]]\ntime = 0\ntranslate = [0, 0, {z}]\n[[objects.keys]]\ntime = 1\ntranslate = [0.5, 0, {z}]");
        assert!(!eligible(&scene(SLIDE, CHECKER, true, &ball(1.0)))[0]);
        // ... which does not matter when no light casts shadows, nor when it moves
        // behind the plane, where no shadow ray of the plane can reach it.
        assert!(eligible(&scene(SLIDE, CHECKER, false, &ball(1.0)))[0]);
        assert!(eligible(&scene(SLIDE, CHECKER, true, &ball(-1.0)))[0]);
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
