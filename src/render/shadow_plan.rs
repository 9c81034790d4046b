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
//!   (the shaded point inside `O`'s padded box — the ray's origin is that point
//!   moved off its surface by the shadow offset, a few `2⁻³²` of its magnitude, far
//!   inside the padding —, a point light's segment end inside the region, a sun
//!   direction's signs those of its keys); any failure casts the ray. The origin
//!   itself is computed only for the axis-planar test below, or for a cast ray.
//! * **the object itself**: one that casts no shadow never blocks its own rays. One
//!   that does is skipped only when it is **axis-planar** — every vertex of every key
//!   has the same coordinate `c` on one render-space axis `k` (a floor or a wall
//!   facing the camera axes, static or moving in its plane), and then only when the
//!   exact predicate provably misses every one of its triangles ([`Planar::misses`]).
//!   One that is **convex at every shutter time** ([`Convex::of`]: at the first key
//!   every vertex lies on the inner side of every triangle's plane, within
//!   [`CONVEX_TOL`] of its magnitude, and each segment is an orientation-preserving
//!   affine map of its start key, so every time is an affine image of that key — a
//!   box or a sphere turning, sliding, stretching) is skipped when the ray leaves the
//!   shaded triangle on its outward side at the ray's time: the whole body lies
//!   behind that triangle's plane. Faces flat only up to `f32` (a box's two
//!   triangles per face) bend by up to the tolerance, and a ray grazing one within
//!   that angle could meet its neighbour within `CONVEX_TOL · magnitude / cos` of
//!   its origin: rounding-level self-shadowing of a flat face, which the skip does
//!   not reproduce (at a light contribution `∝ cos` that small).
//!   Anything else casts the ray.
//!
//! When neither can occlude, the ray is not cast (visibility 1), exactly what it
//! would have returned (up to that self-shadowing of a convex object's flat faces). Only the exact path ([`super::shade::Shadows::Exact`]) uses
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

/// The relative tolerance (of the object's largest coordinate magnitude) of
/// [`Convex::of`]: how far a vertex may lie outside a face's plane, or off the
/// affine image of the key before it.
pub const CONVEX_TOL: f64 = 1.0 / 1_048_576.0;

/// The most `triangles × vertices` [`Convex::of`] tests (about 0.05 s).
const CONVEX_WORK: usize = 1 << 26;

/// An object convex at every shutter time: at the first key each vertex lies on
/// the inner side of every (non-degenerate) triangle's plane, and each segment's
/// end key is an affine image `A v + b` of its start key with a positive
/// `det((1 − u) I + u A)` over the segment — so every time's vertices are an
/// orientation-preserving affine image of the first key (a rigid or affine motion
/// of a convex body: a box, a sphere, a die turning and sliding), with the same
/// outward sides.
#[derive(Debug, Clone)]
pub struct Convex {
    /// Per triangle: `1` where `(b − a) × (c − a)` points outwards, `-1` where
    /// inwards, `0` for a degenerate triangle (its rays are cast).
    outward: Vec<i8>,
}

impl Convex {
    /// `mesh` as a convex object, if [`CONVEX_TOL`] proves it one (and the proof
    /// costs at most `CONVEX_WORK` vertex–plane tests).
    pub fn of(mesh: &MotionMesh) -> Option<Convex> {
        let keys = mesh.keys();
        let tris = mesh.triangles();
        let nv = mesh.vertex_count();
        if tris.len() < 4 || tris.len().saturating_mul(nv) > CONVEX_WORK {
            return None;
        }
        let magnitude = keys.iter().flatten().fold(0.0f64, |m, p| m.max(p.abs().max_element() as f64));
        if !(magnitude.is_finite() && magnitude > 0.0) {
            return None;
        }
        let tol = CONVEX_TOL * magnitude;
        // Every later key (and every time between) an orientation-preserving affine
        // image of the first (the cheaper test, first), and the first key convex.
        for seg in keys.windows(2) {
            if !affine_preserving(&seg[0], &seg[1], tol) {
                return None;
            }
        }
        let v: Vec<DVec3> = keys.first()?.iter().map(|p| p.as_dvec3()).collect();
        let mut outward = Vec::with_capacity(tris.len());
        for t in tris {
            let [a, b, c] = t.map(|i| v[i as usize]);
            let n = (b - a).cross(c - a);
            let len = n.length();
            if !(len > 0.0 && len.is_finite()) {
                outward.push(0);
                continue;
            }
            let n = n / len;
            let (lo, hi) = v.iter().fold((0.0f64, 0.0f64), |(lo, hi), p| {
                let h = n.dot(*p - a);
                (lo.min(h), hi.max(h))
            });
            // Every vertex below the plane (within the tolerance) on one side
            // only; a plane every vertex lies in is no body's face.
            outward.push(match (hi <= tol, lo >= -tol) {
                (true, false) => 1,
                (false, true) => -1,
                _ => return None,
            });
        }
        outward.iter().any(|&s| s != 0).then_some(Convex { outward })
    }

    /// Whether a ray along `dir` leaves triangle `tri` (vertices `v` at the ray's
    /// time) on its outward side: it cannot meet the convex object again.
    fn leaves(&self, tri: u32, v: [DVec3; 3], dir: DVec3) -> bool {
        let sign = self.outward.get(tri as usize).copied().unwrap_or(0) as f64;
        let n = (v[1] - v[0]).cross(v[2] - v[0]);
        sign != 0.0 && sign * n.dot(dir) > 0.0
    }
}

/// Whether `to` is an affine image `A v + b` of `from` (every vertex within `tol`)
/// with `det((1 − u) I + u A) > 0` for `u ∈ [0, 1]`: every blend of the two keys is
/// an orientation-preserving affine image of `from`.
fn affine_preserving(from: &[Vec3], to: &[Vec3], tol: f64) -> bool {
    let f: Vec<DVec3> = from.iter().map(|p| p.as_dvec3()).collect();
    let g: Vec<DVec3> = to.iter().map(|p| p.as_dvec3()).collect();
    let Some(&o) = f.first() else { return false };
    // Three far-apart directions from the first vertex: the fit's basis.
    let far = |score: &dyn Fn(DVec3) -> f64| (0..f.len()).max_by(|&i, &j| score(f[i]).total_cmp(&score(f[j])));
    let Some(i1) = far(&|p| (p - o).length_squared()) else { return false };
    let e1 = f[i1] - o;
    let Some(i2) = far(&|p| e1.cross(p - o).length_squared()) else { return false };
    let e2 = f[i2] - o;
    let normal = e1.cross(e2);
    let Some(i3) = far(&|p| normal.dot(p - o).abs()) else { return false };
    let e3 = f[i3] - o;
    // A flat key (no fourth direction beyond the tolerance) has no fit.
    if !(normal.length() > 0.0 && normal.dot(e3).abs() > tol * normal.length()) {
        return false;
    }
    let basis = glam::DMat3::from_cols(e1, e2, e3);
    let image = glam::DMat3::from_cols(g[i1] - g[0], g[i2] - g[0], g[i3] - g[0]);
    let a = image * basis.inverse();
    let b = g[0] - a * o;
    if !(a.is_finite() && b.is_finite()) || f.iter().zip(&g).any(|(p, q)| (a * *p + b - *q).abs().max_element() > tol) {
        return false;
    }
    // det(I + u B), B = A − I: 1 + c1 u + c2 u² + c3 u³ (c2 the sum of B's
    // principal 2 × 2 minors); in Bernstein form on [0, 1].
    let m = a - glam::DMat3::IDENTITY;
    let m2 = m * m;
    let tr = m.x_axis.x + m.y_axis.y + m.z_axis.z;
    let tr2 = m2.x_axis.x + m2.y_axis.y + m2.z_axis.z;
    let (c1, c2, c3) = (tr, 0.5 * (tr * tr - tr2), m.determinant());
    let bernstein = [1.0, 1.0 + c1 / 3.0, 1.0 + 2.0 * c1 / 3.0 + c2 / 3.0, 1.0 + c1 + c2 + c3];
    positive_cubic(bernstein, 12)
}

/// Whether the cubic with Bernstein coefficients `b` (on `[0, 1]`) is positive
/// there (beyond `1e-9`), proven by its coefficients after at most `depth`
/// de Casteljau halvings.
fn positive_cubic(b: [f64; 4], depth: u32) -> bool {
    const MIN: f64 = 1e-9;
    if b.iter().all(|&x| x > MIN) {
        return true;
    }
    if !(b[0] > MIN && b[3] > MIN) || depth == 0 {
        return false;
    }
    let m01 = 0.5 * (b[0] + b[1]);
    let m12 = 0.5 * (b[1] + b[2]);
    let m23 = 0.5 * (b[2] + b[3]);
    let l2 = 0.5 * (m01 + m12);
    let r1 = 0.5 * (m12 + m23);
    let mid = 0.5 * (l2 + r1);
    positive_cubic([b[0], m01, l2, mid], depth - 1) && positive_cubic([mid, r1, m23, b[3]], depth - 1)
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
#[derive(Debug, Clone)]
enum SelfShadow {
    /// It casts no shadows.
    Never,
    /// Axis-planar: [`Planar::misses`] decides per ray.
    Planar(Planar),
    /// Convex at every time: a ray leaving a triangle outwards is skipped.
    Convex(Convex),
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
        let pairs: Vec<Vec<Pair>> = scene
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
        // A convex object's own rays matter only where no other caster can block
        // them anyway (towards some light that casts shadows): proven only then.
        let needs_self = |oi: usize| (0..scene.lights.len()).any(|li| scene.lights[li].casts_shadows && !pairs[li][oi].others);
        let objects = scene
            .objects
            .iter()
            .zip(&boxes)
            .enumerate()
            .map(|(oi, (o, b))| {
                let self_shadow = if !enabled || b.is_none() {
                    SelfShadow::Unknown
                } else if !o.casts_shadows {
                    SelfShadow::Never
                } else {
                    Planar::of(&o.mesh)
                        .map(SelfShadow::Planar)
                        .or_else(|| needs_self(oi).then(|| Convex::of(&o.mesh)).flatten().map(SelfShadow::Convex))
                        .unwrap_or(SelfShadow::Unknown)
                };
                (*b, self_shadow)
            })
            .collect();
        ShadowPlan { pairs, objects }
    }

    /// Whether no shadow ray of a visible point of `object` can be blocked at any
    /// time, by the plan: for every light that casts shadows, no other caster can
    /// reach its rays, and the object casts none, or is [`Convex`] with the eye
    /// outside its swept box (every visible point is then on its outside, and its
    /// lit rays leave it outwards). Its shading then has no shadow edges in time.
    pub fn unshadowed(&self, scene: &Scene, object: u32) -> bool {
        let Some((Some(ob), self_shadow)) = self.objects.get(object as usize) else {
            return false;
        };
        let clear = match self_shadow {
            SelfShadow::Never => true,
            SelfShadow::Convex(_) => !ob.contains(DVec3::ZERO),
            _ => false,
        };
        (0..scene.lights.len()).all(|li| {
            !scene.lights[li].casts_shadows || (clear && self.pairs.get(li).and_then(|p| p.get(object as usize)).is_some_and(|p| !p.others))
        })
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

    /// Whether the shadow ray from `origin()` along `dir` (the segment to `origin +
    /// dir` for a point or spot light, the half-line for a sun) of `light` at the
    /// point `position` of `object` can be skipped: nothing can block it. The
    /// point lies on the object's triangle `on.1` at time `on.2` (of `on.0`, the
    /// object's mesh); the origin is the point moved off its surface by the shadow
    /// offset (a few `2⁻³²` of its magnitude), far less than the boxes' padding
    /// (`2⁻¹⁶`), so the regions are checked at the point itself, and the origin is
    /// computed only for an axis-planar object's test. Counts the ray as skipped
    /// or cast.
    pub fn skips(&self, light: usize, object: u32, on: (&MotionMesh, u32, f32), position: Vec3, origin: impl FnOnce() -> Vec3, dir: Vec3) -> bool {
        let skip = self.decide(light, object as usize, on, position, origin, dir);
        COUNTS.with(|c| {
            let mut n = c.get();
            n[skip as usize] += 1;
            c.set(n);
        });
        skip
    }

    fn decide(&self, light: usize, object: usize, on: (&MotionMesh, u32, f32), position: Vec3, origin: impl FnOnce() -> Vec3, dir: Vec3) -> bool {
        let (Some(pair), Some((Some(ob), self_shadow))) =
            (self.pairs.get(light).and_then(|p| p.get(object)), self.objects.get(object))
        else {
            return false;
        };
        if pair.others {
            return false;
        }
        let o = position.as_dvec3();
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
                SelfShadow::Planar(p) => p.misses(origin(), dir),
                SelfShadow::Convex(c) => {
                    let (mesh, tri, t) = on;
                    c.leaves(tri, crate::geometry::triangle_at_f64(mesh, tri, t as f64), d)
                }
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

    /// A box `[-1, 1]³`, outward-facing counter-clockwise triangles.
    fn unit_box() -> (Vec<Vec3>, Vec<[u32; 3]>) {
        let v: Vec<Vec3> = (0..8).map(|i| Vec3::new([-1.0, 1.0][i & 1], [-1.0, 1.0][(i >> 1) & 1], [-1.0, 1.0][i >> 2])).collect();
        let quads = [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]];
        let t = quads.iter().flat_map(|q| [[q[0], q[1], q[2]], [q[0], q[2], q[3]]]).collect();
        (v, t)
    }

    /// A UV sphere of radius 1 with `n` rings and `2n` sectors (pole fans).
    fn uv_sphere(n: u32) -> (Vec<Vec3>, Vec<[u32; 3]>) {
        let mut v = vec![Vec3::new(0.0, 0.0, -1.0)];
        for r in 1..n {
            let th = std::f32::consts::PI * r as f32 / n as f32;
            for k in 0..2 * n {
                let ph = std::f32::consts::PI * k as f32 / n as f32;
                v.push(Vec3::new(th.sin() * ph.cos(), th.sin() * ph.sin(), -th.cos()));
            }
        }
        v.push(Vec3::new(0.0, 0.0, 1.0));
        let at = |r: u32, k: u32| 1 + (r - 1) * 2 * n + k % (2 * n);
        let top = v.len() as u32 - 1;
        let mut t = Vec::new();
        for k in 0..2 * n {
            t.push([0, at(1, k + 1), at(1, k)]);
            for r in 1..n - 1 {
                t.push([at(r, k), at(r, k + 1), at(r + 1, k + 1)]);
                t.push([at(r, k), at(r + 1, k + 1), at(r + 1, k)]);
            }
            t.push([at(n - 1, k), at(n - 1, k + 1), top]);
        }
        (v, t)
    }

    /// Keys of `rest` under (rotation, scale, translation) per key.
    fn keys_of(rest: &[Vec3], motion: &[(glam::Quat, Vec3, Vec3)]) -> Vec<Vec<Vec3>> {
        motion.iter().map(|(q, scale, at)| rest.iter().map(|p| *q * (*p * *scale) + *at).collect()).collect()
    }

    #[test]
    fn convex_objects_are_recognised_and_others_not() {
        let (bv, bt) = unit_box();
        let (sv, st) = uv_sphere(12);
        let turn = |deg: f32| glam::Quat::from_axis_angle(Vec3::new(1.0, 2.0, 3.0).normalize(), deg.to_radians());
        let still = (glam::Quat::IDENTITY, Vec3::ONE, Vec3::ZERO);
        let convex = |v: &[Vec3], t: &[[u32; 3]], m: &[(glam::Quat, Vec3, Vec3)]| Convex::of(&MotionMesh::new(keys_of(v, m), t.to_vec()).unwrap());
        // Static, turning, sliding, stretching: convex; outward is counter-clockwise.
        let c = convex(&bv, &bt, &[still]).expect("a box");
        assert!(c.outward.iter().all(|&s| s == 1));
        assert!(convex(&sv, &st, &[still]).is_some(), "a sphere");
        assert!(convex(&sv, &st, &[still, (turn(120.0), Vec3::new(1.0, 2.0, 0.5), Vec3::new(3.0, -1.0, -7.0))]).is_some());
        let spin: Vec<_> = (0..=8).map(|k| (turn(45.0 * k as f32), Vec3::ONE, Vec3::new(k as f32, 0.0, -5.0))).collect();
        assert!(convex(&bv, &bt, &spin).is_some());
        // Inside out (clockwise triangles): convex, outward the other way.
        let flipped: Vec<[u32; 3]> = bt.iter().map(|t| [t[0], t[2], t[1]]).collect();
        assert!(convex(&bv, &flipped, &[still]).unwrap().outward.iter().all(|&s| s == -1));
        // Half a turn in one segment passes through a flat state: not proven.
        assert!(convex(&bv, &bt, &[still, (turn(180.0), Vec3::ONE, Vec3::ZERO)]).is_none());
        // A dent: one corner pushed in.
        let mut dented = bv.clone();
        dented[7] = Vec3::splat(0.5);
        assert!(convex(&dented, &bt, &[still]).is_none());
        // Convex at both keys, but not an affine motion (one corner moves alone).
        let mut grown = keys_of(&bv, &[still, still]);
        grown[1][7] = Vec3::splat(1.5);
        assert!(Convex::of(&MotionMesh::new(grown, bt.clone()).unwrap()).is_none());
        // Flat: no body.
        assert!(Convex::of(&grid(2, 1.0, -4.0)).is_none());
    }

    /// Whenever a convex object's ray is skipped, the exact predicate misses every
    /// one of its triangles for the ray shading casts (from `shadow_origin`), except
    /// within the convexity tolerance of the origin (rounding-level self-shadowing
    /// of faces flat only up to `f32`); rays into the body are never skipped.
    /// Boxes and UV spheres turning, sliding and stretched, at scales 1e-3 to 1e3,
    /// down to grazing rays (`STAA_FULL_PROPTEST`: 2000 cases instead of 200).
    #[test]
    fn convex_skips_agree_with_the_exact_predicate() {
        use crate::render::shade;
        use crate::scene::{Camera, Material, Object, Outputs, RenderSettings};
        let mut state = 0x0ddc_0ffe_e000_0001u64;
        let (mut skipped, mut total) = (0, 0);
        let cases = if std::env::var_os("STAA_FULL_PROPTEST").is_some() { 2000 } else { 200 };
        for case in 0..cases {
            let (rest, tris) = if case % 2 == 0 { unit_box() } else { uv_sphere(3 + case as u32 % 10) };
            let scale = 10f32.powi(case % 7 - 3);
            let mut rnd = || xorshift(&mut state);
            let axis = Vec3::new(rnd() as f32 - 0.5, rnd() as f32 - 0.5, rnd() as f32 - 0.5).normalize_or(Vec3::Y);
            let nkeys = 1 + case as usize % 4;
            let motion: Vec<_> = (0..nkeys)
                .map(|k| {
                    let q = glam::Quat::from_axis_angle(axis, (k as f64 * 100.0 * rnd()).to_radians() as f32);
                    let s = Vec3::new(1.0 + rnd() as f32, 1.0 + rnd() as f32, 1.0 + rnd() as f32) * scale;
                    (q, s, Vec3::new(rnd() as f32 - 0.5, rnd() as f32 - 0.5, -5.0) * scale * 4.0)
                })
                .collect();
            let mesh = MotionMesh::new(keys_of(&rest, &motion), tris).unwrap();
            let Some(convex) = Convex::of(&mesh) else {
                // A large turn in a segment may fail the determinant test: cast.
                continue;
            };
            let magnitude = mesh.keys().iter().flatten().fold(0.0f64, |m, p| m.max(p.abs().max_element() as f64));
            let scene = Scene {
                source: "test".into(),
                camera: Camera { fov_y: 1.0 },
                shutter: crate::geometry::Shutter { open: 0.0, close: 1.0 },
                objects: vec![Object { name: "body".into(), mesh: mesh.clone().into(), material: Material::default(), casts_shadows: true }],
                lights: Vec::new(),
                background: crate::scene::Rgb::ZERO,
                settings: RenderSettings::default(),
                outputs: Outputs::default(),
                inputs: Vec::new(),
            };
            for _ in 0..30 {
                let tri = (rnd() * mesh.triangle_count() as f64) as u32;
                let t = rnd() as f32;
                let (a, b) = (rnd() as f32, rnd() as f32);
                let bary = if a + b < 1.0 { [1.0 - a - b, a, b] } else { [a + b - 1.0, 1.0 - b, 1.0 - a] };
                let v = crate::geometry::triangle_at_f64(&mesh, tri, t as f64);
                let n = (v[1] - v[0]).cross(v[2] - v[0]).normalize() * convex.outward[tri as usize] as f64;
                // Out of the face at any elevation down to grazing, sometimes inwards.
                let tangent = n.any_orthonormal_vector();
                let spin = glam::DQuat::from_axis_angle(n, rnd() * std::f64::consts::TAU);
                let elevation = 10f64.powf(-7.0 * rnd()) * if rnd() < 0.85 { 1.0 } else { -1.0 };
                let dir = (spin * tangent + n * elevation).normalize().as_vec3();
                let wo = (n + tangent).as_vec3();
                let sp = shade::surface_point(&scene, 0, tri, t, bary, None, wo);
                let origin = shade::shadow_origin(&scene, &sp, t, dir, shade::Shadows::Exact);
                total += 1;
                let leaves = convex.leaves(tri, v, dir.as_dvec3());
                if elevation < 0.0 {
                    assert!(!leaves, "case {case}: a ray into the body was skipped");
                }
                if !leaves {
                    continue;
                }
                skipped += 1;
                let cos = n.dot(dir.as_dvec3().normalize());
                let reach = 4.0 * CONVEX_TOL * magnitude / cos;
                for k in 0..mesh.triangle_count() as u32 {
                    let w = crate::geometry::triangle_at_f64(&mesh, k, t as f64);
                    if let Some((s, ..)) = ray_triangle_f64(origin.as_dvec3(), dir.as_dvec3(), w) {
                        let dist = s * dir.as_dvec3().length();
                        assert!(dist <= reach, "case {case}: skipped a ray that meets triangle {k} of the body {dist} from its origin (cos {cos})");
                    }
                }
            }
        }
        assert!(skipped > total / 2, "only {skipped} of {total} rays skipped");
    }
}
