//! Which shadow rays need casting: an exact shortcut of the analytic method
//! (DESIGN.md §5, "Shadow rays only where a caster can occlude").
//!
//! A shadow ray from a point of object `O` towards light `L` can only be blocked by
//! a shadow caster. Decided once per frame, per `(L, O)`:
//!
//! * **other casters**: the ray lies in a region known before any ray is cast — for
//!   a point or spot light, the box around `O`'s swept box and the light's positions
//!   over the shutter (a segment between two points of a box stays in it); for a
//!   sun, per axis, `O`'s range extended to `±∞` on the side the light's directions
//!   point to (all keys' components of one sign keep that sign between keys; both
//!   signs: unbounded). A caster whose swept box (every key, so every time) misses
//!   that region on some axis is never met, and the accelerators answer "not
//!   occluded" for it by their own box culling: skipping it is what they do, done
//!   once instead of per ray. All boxes are padded by [`PAD`] of their magnitude,
//!   far beyond the accelerators' own padding. Per ray, the assumptions are checked
//!   (the origin inside `O`'s padded box, a point light's segment end inside the
//!   region, a sun direction's signs those of its keys); any failure casts the ray.
//! * **the object itself**: one that casts no shadow never blocks its own rays. One
//!   that does is skipped only when it is **axis-planar** — every vertex of every key
//!   has the same coordinate `c` on one render-space axis `k` (a floor or a wall
//!   facing the camera axes, static or moving in its plane), and then only when the
//!   exact predicate provably misses every one of its triangles ([`Planar::misses`]).
//!   Anything else (a convex closed mesh included: its convexity would have to hold
//!   at every shutter time in `f64`, which staa does not prove) casts the ray.
//!
//! When neither can occlude, the ray is not cast (visibility 1), exactly what it
//! would have returned. Only the exact path ([`super::shade::Shadows::Exact`]) uses
//! the plan; the stochastic method's backend (`f32`) rays are all cast.

use crate::geometry::MotionMesh;
use crate::scene::{LightKind, Scene};
use glam::{DVec3, Vec3};
use std::cell::Cell;

/// Relative padding of every box of the plan (of the largest coordinate magnitude).
pub const PAD: f64 = 1.0 / 65536.0;

/// The bound `2⁻⁴⁴` on the relative rounding of the exact predicate's signed
/// volumes (about 500 times the `~30 u` a 3 × 3 determinant of differences can lose).
const EPS: f64 = 1.0 / 17_592_186_044_416.0;

/// An axis-aligned box in `f64`, possibly unbounded.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Box3 {
    lo: DVec3,
    hi: DVec3,
}

impl Box3 {
    fn of_mesh(mesh: &MotionMesh) -> Option<Box3> {
        mesh.bounds().map(|(lo, hi)| Box3 { lo: lo.as_dvec3(), hi: hi.as_dvec3() })
    }

    fn of_points(points: impl Iterator<Item = Vec3>) -> Option<Box3> {
        points.fold(None, |b: Option<Box3>, p| {
            let p = p.as_dvec3();
            Some(match b {
                None => Box3 { lo: p, hi: p },
                Some(b) => Box3 { lo: b.lo.min(p), hi: b.hi.max(p) },
            })
        })
    }

    /// Grown by [`PAD`] of its largest finite magnitude (and a little absolute).
    fn padded(self) -> Box3 {
        let m = self.lo.abs().max(self.hi.abs()).max_element();
        let p = PAD * m + 1e-30;
        Box3 { lo: self.lo - DVec3::splat(p), hi: self.hi + DVec3::splat(p) }
    }

    fn union(self, o: Box3) -> Box3 {
        Box3 { lo: self.lo.min(o.lo), hi: self.hi.max(o.hi) }
    }

    fn contains(&self, p: DVec3) -> bool {
        p.cmpge(self.lo).all() && p.cmple(self.hi).all()
    }

    /// Whether the closed boxes overlap on every axis (false: separated on one).
    fn meets(&self, o: &Box3) -> bool {
        self.lo.cmple(o.hi).all() && o.lo.cmple(self.hi).all()
    }
}

/// An object every vertex of which, at every key, has coordinate `c` on axis `k`.
#[derive(Debug, Clone, Copy)]
pub struct Planar {
    axis: usize,
    c: f64,
    bounds: Box3,
    /// The least `|2 · area|` of any triangle at any shutter time (in the plane's
    /// two other coordinates), before the rounding allowance of [`Planar::misses`].
    twice_area_min: f64,
    /// The largest coordinate magnitude of the object.
    magnitude: f64,
}

impl Planar {
    /// `mesh` as an axis-planar object, if it is one.
    pub fn of(mesh: &MotionMesh) -> Option<Planar> {
        let first = *mesh.keys().first()?.first()?;
        let axis = (0..3).find(|&k| mesh.keys().iter().flatten().all(|p| p[k] == first[k]))?;
        let bounds = Box3::of_mesh(mesh)?;
        let (i, j) = ((axis + 1) % 3, (axis + 2) % 3);
        let keys = mesh.keys();
        let mut least = f64::INFINITY;
        for t in mesh.triangles() {
            let edges = |key: &[Vec3]| {
                let [a, b, c] = t.map(|v| key[v as usize].as_dvec3());
                (b - a, c - a)
            };
            let area = |e1: DVec3, e2: DVec3| e1[i] * e2[j] - e1[j] * e2[i];
            if keys.len() == 1 {
                let (e1, e2) = edges(&keys[0]);
                least = least.min(area(e1, e2).abs());
                continue;
            }
            for seg in keys.windows(2) {
                // The area is a quadratic q0 + q1 u + q2 u² over the segment.
                let (e1, e2) = edges(&seg[0]);
                let (g1, g2) = edges(&seg[1]);
                let (f1, f2) = (g1 - e1, g2 - e2);
                let q0 = area(e1, e2);
                let q1 = area(e1, f2) + area(f1, e2);
                let q2 = area(f1, f2);
                let q = |u: f64| q0 + (q1 + q2 * u) * u;
                let mut values = vec![q(0.0), q(1.0)];
                if q2 != 0.0 {
                    let u = -q1 / (2.0 * q2);
                    if u > 0.0 && u < 1.0 {
                        values.push(q(u));
                    }
                }
                let same_sign = values.iter().all(|&v| v > 0.0) || values.iter().all(|&v| v < 0.0);
                least = least.min(if same_sign { values.iter().fold(f64::INFINITY, |m, v| m.min(v.abs())) } else { 0.0 });
            }
        }
        let magnitude = bounds.lo.abs().max(bounds.hi.abs()).max_element();
        (least.is_finite() && magnitude.is_finite()).then_some(Planar {
            axis,
            c: first[axis] as f64,
            bounds,
            twice_area_min: least,
            magnitude,
        })
    }

    /// Whether the exact predicate ([`crate::geometry::ray_triangle_f64`] with the
    /// `f64` motion model) misses every triangle of the object for the ray `o + s d`,
    /// `s > 0`, at any time.
    ///
    /// Every vertex `V` has `V_k = c`, so `(V − o)_k = c − o_k` exactly (a difference
    /// of two `f32` values, exact in `f64`; the interpolation `a + (b − a) u` keeps
    /// `c`). With `a, b, c` the vertices relative to `o`, the identity `vol · d =
    /// e_bc a + e_ca b + e_ab c` on axis `k` gives `vol · d_k = −(o_k − c) n`, so the
    /// plane crossing `s = vol / n = −(o_k − c)/d_k` is negative whenever `o` is off
    /// the plane and `d` points away from it (checked: `(o_k − c) d_k > 0`). The
    /// computed `s` keeps that sign when neither `n` nor `vol` can change sign in
    /// rounding: `|n| = |d_k| · |2A|` and `|vol| = |o_k − c| · |2A|` must exceed
    /// `EPS · |d|∞ D²` and `EPS · D³`, `D` the largest distance (∞-norm) from `o` to
    /// the object's box (which bounds every `|a|, |b|, |c|`), `2A` no less than the
    /// least twice-area over the shutter less an allowance `EPS · D · M` (`M` the
    /// object's magnitude) for the rounding of the area and of the interpolated
    /// vertices. A ray that fails any test is cast.
    pub fn misses(&self, o: Vec3, d: Vec3) -> bool {
        let (o, d) = (o.as_dvec3(), d.as_dvec3());
        let k = self.axis;
        let h = o[k] - self.c;
        if !(h * d[k] > 0.0) {
            return false;
        }
        let reach = (self.bounds.lo - o).abs().max((self.bounds.hi - o).abs()).max_element();
        let area = self.twice_area_min - EPS * reach * self.magnitude.max(o.abs().max_element());
        let dmax = d.abs().max_element();
        area > 0.0
            && d[k].abs() * area > EPS * dmax * reach * reach
            && h.abs() * area > EPS * reach * reach * reach
    }
}

/// What one `(light, object)` pair needs.
#[derive(Debug, Clone, Copy)]
struct Pair {
    /// Some caster other than the object may block its rays.
    others: bool,
    /// The box every ray of the pair lies in (`None`: unknown, anywhere).
    area: Option<Box3>,
    /// The region every ray of the pair lies in (checked per ray).
    region: Region,
}

#[derive(Debug, Clone, Copy)]
enum Region {
    /// A point or spot light: the box of the object and the light's positions.
    Segment(Box3),
    /// A sun: per axis, the sign every key's direction has there
    /// (`Some(1)`: ≥ 0, `Some(-1)`: ≤ 0, `Some(0)`: = 0, `None`: mixed).
    Sun([Option<i8>; 3]),
}

/// How an object's own triangles stand towards its shadow rays.
#[derive(Debug, Clone, Copy)]
enum SelfShadow {
    /// It casts no shadows.
    Never,
    /// Axis-planar: [`Planar::misses`] decides per ray.
    Planar(Planar),
    /// Anything else: its rays are cast.
    Unknown,
}

thread_local! {
    /// Shadow rays `[cast, skipped]` on this thread since the last
    /// [`ShadowPlan::take_counts`] (per thread: no shared cache line on the hot path).
    static COUNTS: Cell<[u64; 2]> = const { Cell::new([0, 0]) };
}

/// The plan of a frame: per light and object, whether its shadow rays may be
/// skipped. The rays skipped and cast are counted per thread
/// ([`ShadowPlan::take_counts`]).
#[derive(Debug)]
pub struct ShadowPlan {
    /// `[light][object]`.
    pairs: Vec<Vec<Pair>>,
    objects: Vec<(Option<Box3>, SelfShadow)>,
}

/// The shadow casters other than `object` whose (padded, swept) box meets
/// `area` (any box, where it or the caster's box is unknown) — only the moving
/// ones with `moving_only` — in object order.
fn casters<'a>(
    scene: &'a Scene,
    box_of: impl Fn(usize) -> Option<Box3> + 'a,
    object: usize,
    area: Option<Box3>,
    moving_only: bool,
) -> impl Iterator<Item = usize> + 'a {
    scene.objects.iter().enumerate().filter_map(move |(ci, c)| {
        let meets = match (area, box_of(ci)) {
            (Some(a), Some(cb)) => cb.meets(&a),
            _ => true,
        };
        (ci != object && c.casts_shadows && c.mesh.triangle_count() > 0 && !(moving_only && c.mesh.is_static()) && meets).then_some(ci)
    })
}

impl ShadowPlan {
    /// The plan of `scene`; `enabled = false` casts every ray (what the
    /// `--no-shortcuts` render compares against).
    pub fn new(scene: &Scene, enabled: bool) -> ShadowPlan {
        let boxes: Vec<Option<Box3>> = scene.objects.iter().map(|o| Box3::of_mesh(&o.mesh).map(Box3::padded)).collect();
        let objects = scene
            .objects
            .iter()
            .zip(&boxes)
            .map(|(o, b)| {
                let self_shadow = if !enabled || b.is_none() {
                    SelfShadow::Unknown
                } else if !o.casts_shadows {
                    SelfShadow::Never
                } else {
                    Planar::of(&o.mesh).map_or(SelfShadow::Unknown, SelfShadow::Planar)
                };
                (*b, self_shadow)
            })
            .collect();
        let pairs = scene
            .lights
            .iter()
            .map(|light| {
                scene
                    .objects
                    .iter()
                    .enumerate()
                    .map(|(oi, _)| {
                        let (region, area) = match (light.kind, boxes[oi]) {
                            (LightKind::Sun, Some(ob)) => {
                                let sign = |k: usize| {
                                    let v: Vec<f32> = light.keys.iter().map(|key| key.direction[k]).collect();
                                    if v.iter().all(|&x| x == 0.0) {
                                        Some(0)
                                    } else if v.iter().all(|&x| x >= 0.0) {
                                        Some(1)
                                    } else if v.iter().all(|&x| x <= 0.0) {
                                        Some(-1)
                                    } else {
                                        None
                                    }
                                };
                                let signs = [sign(0), sign(1), sign(2)];
                                let mut area = ob;
                                for (k, s) in signs.iter().enumerate() {
                                    match s {
                                        Some(0) => {}
                                        Some(1) => area.hi[k] = f64::INFINITY,
                                        Some(-1) => area.lo[k] = f64::NEG_INFINITY,
                                        _ => {
                                            area.lo[k] = f64::NEG_INFINITY;
                                            area.hi[k] = f64::INFINITY;
                                        }
                                    }
                                }
                                (Region::Sun(signs), Some(area))
                            }
                            (LightKind::Point | LightKind::Spot { .. }, Some(ob)) => {
                                match Box3::of_points(light.keys.iter().map(|k| k.position)) {
                                    Some(lb) => {
                                        let b = ob.union(lb.padded());
                                        (Region::Segment(b), Some(b))
                                    }
                                    None => (Region::Sun([None; 3]), None),
                                }
                            }
                            (_, None) => (Region::Sun([None; 3]), None),
                        };
                        let others = !enabled || area.is_none() || casters(scene, |ci| boxes[ci], oi, area, false).next().is_some();
                        Pair { others, area, region }
                    })
                    .collect()
            })
            .collect();
        ShadowPlan { pairs, objects }
    }

    /// Whether no caster other than `object` that moves can block a shadow ray
    /// of `object` towards any light that casts shadows (by the regions above,
    /// which hold for every ray of the object): its shadows from others do not
    /// change over the shutter. Lights must be static for this to mean anything.
    pub fn fixed_shadows(&self, scene: &Scene, object: u32) -> bool {
        (0..scene.lights.len()).all(|li| !scene.lights[li].casts_shadows || self.moving_casters(scene, li, object).is_empty())
    }

    /// The moving casters other than `object` whose swept box meets the region
    /// of every shadow ray of `object` towards `light` (all moving casters where
    /// that region is unknown), in object order.
    pub fn moving_casters(&self, scene: &Scene, light: usize, object: u32) -> Vec<u32> {
        let area = self.pairs.get(light).and_then(|p| p.get(object as usize)).and_then(|p| p.area);
        casters(scene, |ci| self.objects[ci].0, object as usize, area, true).map(|c| c as u32).collect()
    }

    /// Whether the shadow ray from `origin` along `dir` (the segment to `origin +
    /// dir` for a point or spot light, the half-line for a sun) of `light` at a
    /// point of `object` can be skipped: nothing can block it. Counts the ray
    /// as skipped or cast.
    pub fn skips(&self, light: usize, object: u32, origin: Vec3, dir: Vec3) -> bool {
        let skip = self.decide(light, object as usize, origin, dir);
        COUNTS.with(|c| {
            let mut n = c.get();
            n[skip as usize] += 1;
            c.set(n);
        });
        skip
    }

    fn decide(&self, light: usize, object: usize, origin: Vec3, dir: Vec3) -> bool {
        let (Some(pair), Some((Some(ob), self_shadow))) =
            (self.pairs.get(light).and_then(|p| p.get(object)), self.objects.get(object))
        else {
            return false;
        };
        if pair.others {
            return false;
        }
        let o = origin.as_dvec3();
        let d = dir.as_dvec3();
        if !ob.contains(o) {
            return false;
        }
        let in_region = match pair.region {
            Region::Segment(b) => b.contains(o + d),
            Region::Sun(signs) => signs.iter().enumerate().all(|(k, s)| match s {
                Some(0) => d[k] == 0.0,
                Some(1) => d[k] >= 0.0,
                Some(-1) => d[k] <= 0.0,
                _ => true,
            }),
        };
        in_region
            && match self_shadow {
                SelfShadow::Never => true,
                SelfShadow::Planar(p) => p.misses(origin, dir),
                SelfShadow::Unknown => false,
            }
    }

    /// The rays `(skipped, cast)` on this thread since the last call (then reset):
    /// a tile's, when called at the end of its sampling (a tile is sampled on one
    /// thread, start to end).
    pub fn take_counts(&self) -> (u64, u64) {
        let [cast, skipped] = COUNTS.with(|c| c.replace([0, 0]));
        (skipped, cast)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::ray_triangle_f64;

    fn xorshift(state: &mut u64) -> f64 {
        *state ^= *state << 13;
        *state ^= *state >> 7;
        *state ^= *state << 17;
        (*state >> 11) as f64 / (1u64 << 53) as f64
    }

    /// An `n × n` grid of quads on `z = c`, `[-s, s]²`.
    fn grid(n: usize, s: f32, c: f32) -> MotionMesh {
        let mut v = Vec::new();
        for j in 0..=n {
            for i in 0..=n {
                v.push(Vec3::new(-s + 2.0 * s * i as f32 / n as f32, -s + 2.0 * s * j as f32 / n as f32, c));
            }
        }
        let mut t = Vec::new();
        for j in 0..n as u32 {
            for i in 0..n as u32 {
                let a = j * (n as u32 + 1) + i;
                t.push([a, a + 1, a + n as u32 + 2]);
                t.push([a, a + n as u32 + 2, a + n as u32 + 1]);
            }
        }
        MotionMesh::new(vec![v], t).unwrap()
    }

    #[test]
    fn axis_planar_objects_are_recognised() {
        let g = grid(2, 1.0, -4.0);
        let p = Planar::of(&g).expect("planar");
        assert_eq!((p.axis, p.c), (2, -4.0));
        // Twice the area of a right triangle with legs 1: 1.
        assert!((p.twice_area_min - 1.0).abs() < 1e-12);
        // A vertex off the plane by one ulp: not planar.
        let mut keys = g.keys().to_vec();
        keys[0][4].z = f32::from_bits((-4.0f32).to_bits() + 1);
        assert!(Planar::of(&MotionMesh::new(keys.clone(), g.triangles().to_vec()).unwrap()).is_none());
        // Moving in its plane (a translation in x): planar, the same least area.
        let moved: Vec<Vec3> = g.keys()[0].iter().map(|p| *p + Vec3::new(0.5, 0.0, 0.0)).collect();
        let m = MotionMesh::new(vec![g.keys()[0].clone(), moved.clone()], g.triangles().to_vec()).unwrap();
        assert!((Planar::of(&m).unwrap().twice_area_min - 1.0).abs() < 1e-6);
        // Moving off the plane (towards the camera): not planar.
        let off: Vec<Vec3> = g.keys()[0].iter().map(|p| *p + Vec3::Z).collect();
        assert!(Planar::of(&MotionMesh::new(vec![g.keys()[0].clone(), off], g.triangles().to_vec()).unwrap()).is_none());
        // A triangle that flips during the shutter has area 0 at some time.
        let tri = vec![Vec3::new(0.0, 0.0, 1.0), Vec3::new(1.0, 0.0, 1.0), Vec3::new(0.0, 1.0, 1.0)];
        let flipped = vec![Vec3::new(0.0, 0.0, 1.0), Vec3::new(1.0, 0.0, 1.0), Vec3::new(0.0, -1.0, 1.0)];
        let m = MotionMesh::new(vec![tri.clone(), flipped], vec![[0, 1, 2]]).unwrap();
        assert_eq!(Planar::of(&m).unwrap().twice_area_min, 0.0);
        assert!(!Planar::of(&m).unwrap().misses(Vec3::new(0.2, 0.2, 1.001), Vec3::Z));
        // A rotated quad is not axis-planar.
        let r = glam::Quat::from_rotation_x(0.3);
        let rot: Vec<Vec3> = g.keys()[0].iter().map(|p| r * *p).collect();
        assert!(Planar::of(&MotionMesh::new(vec![rot], g.triangles().to_vec()).unwrap()).is_none());
    }

    /// Whenever `misses` says so, the exact predicate misses every triangle: rays
    /// from just above planes at many scales, down to grazing; and it does say so
    /// for most of them (the test is not vacuous), never for rays towards the plane.
    #[test]
    fn misses_agrees_with_the_exact_predicate() {
        let mut state = 0x1234_5678_9abc_def1u64;
        let (mut skipped, mut total) = (0, 0);
        for case in 0..300 {
            let scale = 10f32.powi(case % 9 - 4);
            let c = ((xorshift(&mut state) - 0.5) * 20.0) as f32 * scale;
            let n = 1 + case as usize % 6;
            let mesh = grid(n, 2.0 * scale, c);
            let p = Planar::of(&mesh).unwrap();
            for _ in 0..40 {
                let x = ((xorshift(&mut state) - 0.5) * 4.0) as f32 * scale;
                let y = ((xorshift(&mut state) - 0.5) * 4.0) as f32 * scale;
                // A few ulps above or below the plane.
                let ulps = 1 + (xorshift(&mut state) * 8.0) as u32;
                let above = xorshift(&mut state) < 0.5;
                let bits = c.to_bits() as i64 + if (c >= 0.0) == above { ulps as i64 } else { -(ulps as i64) };
                let z = if c == 0.0 { if above { 1e-30 } else { -1e-30 } } else { f32::from_bits(bits as u32) };
                let o = Vec3::new(x, y, z);
                let elevation = 10f64.powf(-8.0 * xorshift(&mut state)) * if xorshift(&mut state) < 0.9 { 1.0 } else { -1.0 };
                let az = xorshift(&mut state) * std::f64::consts::TAU;
                let dz = if z > c { elevation } else { -elevation };
                let d = glam::DVec3::new(az.cos(), az.sin(), dz).as_vec3() * (1.0 + 50.0 * xorshift(&mut state) as f32);
                total += 1;
                if !p.misses(o, d) {
                    continue;
                }
                skipped += 1;
                assert!((o.z as f64 - c as f64) * d.z as f64 > 0.0, "a ray towards the plane was skipped");
                for t in 0..mesh.triangle_count() as u32 {
                    let tri = crate::geometry::triangle_at_f64(&mesh, t, 0.5);
                    assert!(
                        ray_triangle_f64(o.as_dvec3(), d.as_dvec3(), tri).is_none(),
                        "case {case}: skipped a ray the predicate says hits triangle {t}: o {o}, d {d}"
                    );
                }
            }
        }
        assert!(skipped > total / 2, "only {skipped} of {total} rays skipped");
    }
}
