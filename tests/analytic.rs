//! The analytic method end to end: closed forms (coverage, depth crossings), the
//! exact shortcuts, backend independence, and convergence to the stochastic
//! reference on the paper scenes.

use staa::accel::{self, Accel};
use staa::math::filter::Temporal;
use staa::render::analytic::visibility_position;
use staa::render::visibility::{VisStats, Visibility, VisibleList};
use staa::render::counters::AnalyticCounters;
use staa::render::{self, Frame, RenderOptions};
use staa::scene::{load_scene, load_scene_str, AccelKind, Scene};
use std::path::{Path, PathBuf};

fn default_accel() -> AccelKind {
    if cfg!(feature = "embree") {
        AccelKind::Embree
    } else {
        AccelKind::Bvh
    }
}

fn from_text(text: &str, overrides: &[(&str, &str)]) -> Scene {
    let o: Vec<(String, String)> = overrides.iter().map(|(k, v)| (k.to_string(), v.to_string())).collect();
    let mut s = load_scene_str(Path::new("inline.toml"), text, &o).unwrap_or_else(|e| panic!("{e}"));
    s.settings.accel = default_accel();
    s
}

fn paper(name: &str, overrides: &[(&str, &str)]) -> Scene {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenes").join(name);
    let o: Vec<(String, String)> = overrides.iter().map(|(k, v)| (k.to_string(), v.to_string())).collect();
    let mut s = load_scene(&path, &o).unwrap_or_else(|e| panic!("{name}: {e}"));
    s.settings.accel = default_accel();
    s
}

fn render_with(scene: &Scene, accel: &dyn Accel, shortcuts: bool) -> (Frame, render::RenderStats) {
    let opts = RenderOptions { shortcuts, ..RenderOptions::default() };
    let out = render::render(scene, accel, &opts).unwrap();
    assert!(out.frame.all_finite(), "NaN or Inf in the image");
    (out.frame, out.stats)
}

fn render_frame(scene: &Scene) -> (Frame, render::RenderStats) {
    let a = accel::build(scene, scene.settings.accel).unwrap();
    render_with(scene, a.as_ref(), true)
}

fn rgb(f: &Frame) -> Vec<f32> {
    let (r, g, b) = (f.channel("R").unwrap(), f.channel("G").unwrap(), f.channel("B").unwrap());
    (0..r.len()).flat_map(|i| [r[i], g[i], b[i]]).collect()
}

fn mse(a: &[f32], b: &[f32]) -> f64 {
    a.iter().zip(b).map(|(x, y)| ((x - y) as f64).powi(2)).sum::<f64>() / a.len() as f64
}

/// A white (radiance 1) 2 × 2 plane at z = 0 crossing the paper camera's view from
/// x = -3 to x = 3 during the shutter; black background.
const WHITE_PLANE: &str = r#"
[render]
width = 64
height = 64
method = "analytic"
visibility_samples = 1
visibility_adaptive = 0
[camera]
fov = 53.13010235415598
position = [0, 0, 4]
[materials.white]
albedo = 1
[[objects]]
name = "plane"
shape = { quad = { size = [2, 2] } }
material = "white"
[[objects.keys]]
time = 0
translate = [-3, 0, 0]
[[objects.keys]]
time = 1
translate = [3, 0, 0]
[[lights]]
type = "sun"
direction = [0, 0, 1]
irradiance = 3.141592653589793
"#;

/// The fraction of the shutter during which the plane covers the point (x, y) of
/// the plane z = 0: `|x - c(t)| <= 1` with `c(t) = -3 + 6 t`, and `|y| <= 1`.
fn white_plane_coverage(x: f64, y: f64) -> f64 {
    if y.abs() > 1.0 {
        return 0.0;
    }
    let t0 = ((x - 1.0 + 3.0) / 6.0).clamp(0.0, 1.0);
    let t1 = ((x + 1.0 + 3.0) / 6.0).clamp(0.0, 1.0);
    t1 - t0
}

#[test]
fn one_sample_per_pixel_equals_the_exact_coverage_fraction() {
    let scene = from_text(WHITE_PLANE, &[]);
    let (frame, _) = render_frame(&scene);
    let r = frame.channel("R").unwrap();
    let a = frame.channel("A").unwrap();
    let n = 64u32;
    let mut worst: f64 = 0.0;
    let mut covered = 0;
    for py in 0..n {
        for px in 0..n {
            let filter = staa::math::filter::Spatial::new(scene.settings.pixel_filter);
            let (fx, fy) = visibility_position(scene.settings.seed, &filter, px, py, 0);
            let x = fx / n as f64 * 4.0 - 2.0;
            let y = 2.0 - fy / n as f64 * 4.0;
            let expected = white_plane_coverage(x, y);
            let i = (py * n + px) as usize;
            // Far from the plane's top and bottom edges (y = ±1 is where a sample
            // may fall on either side of the float image of the edge).
            if (y.abs() - 1.0).abs() < 1e-5 {
                continue;
            }
            worst = worst.max((r[i] as f64 - expected).abs());
            assert!((r[i] as f64 - expected).abs() < 1e-6, "pixel ({px},{py}): {} vs {expected}", r[i]);
            assert!((a[i] as f64 - expected).abs() < 1e-6, "alpha ({px},{py})");
            covered += (expected > 0.0) as u32;
        }
    }
    eprintln!("worst |pixel - coverage| = {worst:.2e} over {covered} covered pixels");
    assert!(covered > 1000);
}

/// Two large planes facing the camera: A static at z = 0 (red), B (green)
/// tilted, `z = -1 + 4t + 0.5 x`, passing through A during the shutter. Seen
/// through the point x of A, B is behind A until `t_c = (1 - 0.5 x) / 4`.
const CROSSING: &str = r#"
[render]
width = 16
height = 16
method = "analytic"
visibility_adaptive = 0
[camera]
fov = 53.13010235415598
position = [0, 0, 4]
[materials.red]
albedo = [1, 0, 0]
[materials.green]
albedo = [0, 1, 0]
[[objects]]
name = "a"
shape = { quad = { size = [40, 40] } }
material = "red"
[[objects]]
name = "b"
shape = { quad = { size = [40, 40] } }
material = "green"
[[objects.keys]]
time = 0
translate = [0, 0, -1]
rotate = { axis = [0, 1, 0], angle = -26.56505117707799 }
[[objects.keys]]
time = 1
translate = [0, 0, 3]
rotate = { axis = [0, 1, 0], angle = -26.56505117707799 }
[[lights]]
type = "sun"
direction = [0, 0, 1]
irradiance = 3.141592653589793
"#;

#[test]
fn depth_crossing_splits_visible_time_at_the_analytic_crossing() {
    // rotate about +Y by -atan(1/2): local (x, 0, 0) -> (x cos, 0, x sin) with
    // tan = 1/2, so the plane is z = z0 + 0.5 x (the quad's local z = 0).
    let scene = from_text(CROSSING, &[]);
    let a = accel::build(&scene, scene.settings.accel).unwrap();
    let temporal = Temporal::new(&scene.settings.temporal_filter);
    for shortcuts in [true, false] {
        let front = staa::render::visibility::front_faces_only(&scene);
        let mut vis = Visibility::new(&scene, a.as_ref(), &temporal, shortcuts, &front);
        let mut list = VisibleList::default();
        let mut stats = VisStats::default();
        let mut checked = 0;
        for i in 0..200 {
            // Rays through points x ∈ [-1.9, 1.9] of the plane z = 0 (render z = -4).
            let x = -1.9 + 3.8 * (i as f64 / 199.0);
            let y = 0.37 * ((i * 7) % 11) as f64 / 11.0 - 0.15;
            let dir = glam::Vec3::new(x as f32, y as f32, -4.0);
            vis.solve(dir, &mut list, &mut stats);
            // Reference from the f32 render-space geometry the solver sees: the
            // point of A on the ray, and the time at which B's moving plane passes
            // through it (bisection of the cubic det in f64).
            let d = dir.as_dvec3();
            let mesh_a = &scene.objects[0].mesh;
            let pa = staa::geometry::triangle_at_f64(mesh_a, 0, 0.0);
            let na = (pa[1] - pa[0]).cross(pa[2] - pa[0]);
            let p = d * (na.dot(pa[0]) / na.dot(d));
            let side = |t: f64| {
                let b = staa::geometry::triangle_at_f64(&scene.objects[1].mesh, 0, t);
                (b[0] - p).dot((b[1] - p).cross(b[2] - p))
            };
            let (mut lo, mut hi) = (0.0f64, 1.0f64);
            assert!(side(lo) * side(hi) < 0.0, "B passes through A's point during the shutter");
            for _ in 0..200 {
                let mid = 0.5 * (lo + hi);
                if side(lo) * side(mid) <= 0.0 {
                    hi = mid;
                } else {
                    lo = mid;
                }
            }
            let tc = 0.5 * (lo + hi);
            // The ideal scene's closed form, to the precision of f32 geometry.
            let ideal = ((1.0 - 0.5 * p.x) / 4.0).clamp(0.0, 1.0);
            assert!((tc - ideal).abs() < 1e-6, "reference {tc} vs closed form {ideal}");
            let tau_a = list.tau(0);
            let tau_b = list.tau(1);
            assert!((tau_a - tc).abs() < 1e-9, "x = {}: τ_A = {tau_a}, expected {tc} (shortcuts {shortcuts})", p.x);
            assert!((tau_b - (1.0 - tc)).abs() < 1e-9, "x = {}: τ_B = {tau_b}", p.x);
            assert!((list.coverage() - 1.0).abs() < 1e-12);
            // Spans are disjoint, ordered, and A comes first.
            for w in list.spans.windows(2) {
                assert!(w[0].t1 <= w[1].t0);
            }
            assert_eq!(list.spans.first().map(|s| s.object), Some(0));
            checked += 1;
        }
        assert_eq!(checked, 200);
        assert!(stats.depth_solves > 0, "the crossing needs depth solves");
    }
}

#[test]
fn shortcuts_give_the_same_image() {
    // door_swing: a static backdrop (static coverage, time-constant shading) and a
    // moving door; checker_fall frozen (no motion at all).
    let door = paper("door_swing.toml", &[("render.width", "48"), ("render.height", "48"), ("render.shading_samples", "4")]);
    let frozen = paper(
        "checker_fall.toml",
        &[("render.width", "48"), ("render.height", "48"), ("objects.0.keys.1.translate", "[0, 0.8, 0]"), ("render.shading_samples", "4")],
    );
    // A moving closed sphere (back faces culled), one around the eye (not), and
    // a closed cube whose OBJ faces are all wound inwards (its visible faces are
    // "back" faces: not culled).
    let sphere = |z: &str, shape: &str| {
        from_text(
            &format!(
                r#"
[render]
width = 40
height = 40
shading_samples = 2
[camera]
fov = 53.13010235415598
position = [0, 0, 4]
[materials.grey]
albedo = 0.6
[[objects]]
name = "ball"
shape = {shape}
material = "grey"
[[objects.keys]]
time = 0
translate = [-0.7, 0, {z}]
rotate = {{ axis = [1, 1, 0], angle = 0 }}
[[objects.keys]]
time = 1
translate = [0.7, 0.2, {z}]
rotate = {{ axis = [1, 1, 0], angle = 40 }}
[[lights]]
type = "point"
position = [0, 0, 4.5]
intensity = 20
"#
            ),
            &[],
        )
    };
    let ball_shape = |r: &str| format!("{{ sphere = {{ radius = {r}, rings = 24, sectors = 48 }} }}");
    let ball = sphere("0", &ball_shape("1"));
    let around = sphere("3", &ball_shape("10"));
    let dir = tempfile::tempdir().unwrap();
    let obj = dir.path().join("inward_cube.obj");
    // The unit cube, every face clockwise seen from outside.
    let mut text = String::new();
    for v in 0..8 {
        text += &format!("v {} {} {}\n", (v & 1) as f64 - 0.5, ((v >> 1) & 1) as f64 - 0.5, ((v >> 2) & 1) as f64 - 0.5);
    }
    for [a, b, c, d] in [[2, 4, 3, 1], [7, 8, 6, 5], [5, 6, 2, 1], [4, 8, 7, 3], [3, 7, 5, 1], [6, 8, 4, 2]] {
        text += &format!("f {a} {b} {c}\nf {a} {c} {d}\n");
    }
    std::fs::write(&obj, text).unwrap();
    let inward = sphere("0", &format!("{{ mesh = {:?} }}", obj.to_string_lossy()));
    assert!(inward.objects[0].mesh.is_closed());
    assert_eq!(staa::render::visibility::front_faces_only(&ball), vec![true]);
    assert_eq!(staa::render::visibility::front_faces_only(&around), vec![false], "the eye is inside");
    assert_eq!(staa::render::visibility::front_faces_only(&inward), vec![false], "wound inwards");
    for scene in [&door, &frozen, &ball, &around, &inward] {
        let a = accel::build(scene, scene.settings.accel).unwrap();
        let plain = accel::build_with(scene, scene.settings.accel, false).unwrap();
        let (on, stats_on) = render_with(scene, a.as_ref(), true);
        let (off, stats_off) = render_with(scene, plain.as_ref(), false);
        let worst = rgb(&on).iter().zip(rgb(&off)).map(|(x, y)| (x - y).abs()).fold(0.0f32, f32::max);
        assert!(worst < 1e-5, "shortcuts changed the image by {worst}");
        assert_eq!(on.channel("A"), off.channel("A"), "coverage is exact either way");
        let has_static = scene.objects.iter().any(|o| o.mesh.is_static());
        assert_eq!(stats_on.counters.analytic().unwrap().static_coverage_tests > 0, has_static);
        assert_eq!(stats_off.counters.analytic().unwrap().static_coverage_tests, 0);
        let culls = staa::render::visibility::front_faces_only(scene).iter().any(|&b| b);
        // Back faces go at the slab build where a whole sub-interval faces away,
        // else at the solve.
        let culled = a.slabs().stats().back_faces + stats_on.counters.analytic().unwrap().back_faces_skipped;
        assert_eq!(culled > 0, culls);
        assert_eq!(stats_off.counters.analytic().unwrap().back_faces_skipped, 0);
        assert_eq!(plain.slabs().stats().back_faces, 0);
        assert_eq!(stats_off.counters.analytic().unwrap().occluded_skipped, 0);
    }
    // In front of its own back half, the moving ball hides it: those candidates are
    // never solved.
    let a = accel::build(&ball, ball.settings.accel).unwrap();
    let (_, stats) = render_with(&ball, a.as_ref(), true);
    assert!(stats.counters.analytic().unwrap().occluded_skipped > 0);
    // Without motion every candidate takes the static test: no root solve at all.
    let a = accel::build(&frozen, frozen.settings.accel).unwrap();
    let (_, stats) = render_with(&frozen, a.as_ref(), true);
    assert_eq!(stats.counters.analytic().unwrap().moving_coverage_solves, 0);
    assert!(stats.counters.analytic().unwrap().static_coverage_tests > 0);
}

#[test]
fn analytic_images_do_not_depend_on_the_accelerator() {
    for name in ["door_swing.toml", "spot_sweep.toml", "checker_fall.toml"] {
        let scene = paper(name, &[("render.width", "32"), ("render.height", "32"), ("render.shading_adaptive", "4")]);
        let brute = accel::build(&scene, AccelKind::BruteForce).unwrap();
        let (a, _) = render_with(&scene, brute.as_ref(), true);
        let mut kinds = vec![AccelKind::Bvh];
        if cfg!(feature = "embree") {
            kinds.push(AccelKind::Embree);
        }
        for kind in kinds {
            let fast = accel::build(&scene, kind).unwrap();
            let (b, _) = render_with(&scene, fast.as_ref(), true);
            for ((na, da), (nb, db)) in a.channels.iter().zip(&b.channels) {
                assert_eq!(na, nb);
                let same = da.iter().zip(db).all(|(x, y)| x.to_bits() == y.to_bits());
                assert!(same, "{name}: channel {na} differs between brute force and {}", fast.name());
            }
        }
    }
}

/// The three paper scenes at 128²: the analytic method at high settings matches
/// the stochastic method at high spp within the stochastic image's own noise. The
/// noise of each method is estimated from two seeds; what remains of the squared
/// difference after the two noises is the squared bias.
#[test]
fn paper_scenes_converge_to_the_stochastic_reference() {
    for name in ["checker_fall.toml", "spot_sweep.toml", "door_swing.toml"] {
        let res = [("render.width", "128"), ("render.height", "128")];
        let stoch = |seed: &'static str| {
            let mut o = vec![("render.method", "\"stochastic\""), ("render.spp", "256"), ("render.seed", seed)];
            o.extend(res);
            rgb(&render_frame(&paper(name, &o)).0)
        };
        let anal = |seed: &'static str| {
            let mut o = vec![
                ("render.method", "\"analytic\""),
                ("render.visibility_samples", "64"),
                ("render.shading_samples", "8"),
                ("render.seed", seed),
            ];
            o.extend(res);
            rgb(&render_frame(&paper(name, &o)).0)
        };
        let (s1, s2, a1, a2) = (stoch("1"), stoch("2"), anal("3"), anal("4"));
        let noise_s = mse(&s1, &s2) / 2.0;
        let noise_a = mse(&a1, &a2) / 2.0;
        let total = (mse(&a1, &s1) + mse(&a2, &s2) + mse(&a1, &s2) + mse(&a2, &s1)) / 4.0;
        let bias2 = total - noise_s - noise_a;
        eprintln!(
            "{name}: stochastic noise {:.2e}, analytic noise {:.2e}, analytic-vs-reference rmse {:.2e}, bias {:.2e}",
            noise_s.sqrt(),
            noise_a.sqrt(),
            total.sqrt(),
            bias2.max(0.0).sqrt()
        );
        // A bias of a third of the reference's own noise would be visible in this
        // estimate (16384 pixels × 3 channels: the noise estimates are good to ~1 %).
        assert!(bias2 < noise_s * (1.0 / 9.0), "{name}: bias² {bias2:.3e} vs stochastic noise² {noise_s:.3e}");
    }
}

/// Watertightness on the meshes the renderer really sees (f32 render-space keys
/// from the loader): a closed sphere and a box, translating, spinning (several
/// segments), sliding (pure translation: rounding-sized higher coefficients) and
/// seen from many rays — at every time, the number of triangles
/// covering a ray is even (0 or 2: entry and exit); the measure of time where it is
/// odd stays below 1e-9 of the shutter.
#[test]
fn closed_f32_meshes_are_watertight_in_time() {
    use staa::coverage::{MovingTriangle, PreparedTriangle};
    let scene = from_text(
        r#"
[camera]
fov = 53.13010235415598
position = [0, 0, 4]
[materials.grey]
albedo = 0.5
[[objects]]
name = "ball"
shape = { sphere = { radius = 1.1, rings = 16, sectors = 32 } }
material = "grey"
motion_segments = 3
[[objects.keys]]
time = 0
translate = [-0.9, 0.1, 0]
rotate = { axis = [0.3, 1, 0.2], angle = 0 }
[[objects.keys]]
time = 1
translate = [0.8, -0.2, 0.5]
rotate = { axis = [0.3, 1, 0.2], angle = 75 }
[[objects]]
name = "slide"
shape = { sphere = { radius = 1, rings = 24, sectors = 48 } }
material = "grey"
[[objects.keys]]
time = 0
translate = [-0.7, 0, 0]
[[objects.keys]]
time = 1
translate = [0.7, 0.2, 0]
[[objects]]
name = "crate"
shape = { box = { min = [-0.6, -0.4, -0.5], max = [0.6, 0.4, 0.5] } }
material = "grey"
motion_segments = 4
[[objects.keys]]
time = 0
translate = [0.5, 0.9, -1]
rotate = { axis = [1, 1, 0], angle = 0 }
[[objects.keys]]
time = 1
translate = [-0.4, -0.8, -0.5]
rotate = { axis = [1, 1, 0], angle = 130 }
"#,
        &[],
    );
    let mut rng = 0x1234_5678_u64;
    let mut next = || {
        rng ^= rng << 13;
        rng ^= rng >> 7;
        rng ^= rng << 17;
        (rng >> 11) as f64 / (1u64 << 53) as f64
    };
    let mut odd_total = 0.0f64;
    let mut hits = 0;
    for obj in &scene.objects {
        let mesh = &obj.mesh;
        assert!(mesh.is_closed());
        let k = mesh.segments();
        for _ in 0..400 {
            // Aimed at a random point of a random triangle at a random time.
            let tri = ((next() * mesh.triangles().len() as f64) as u32).min(mesh.triangles().len() as u32 - 1);
            let p = staa::geometry::triangle_at_f64(mesh, tri, next());
            let (u, v) = (next(), next());
            let (u, v) = if u + v > 1.0 { (1.0 - u, 1.0 - v) } else { (u, v) };
            let dir = (p[0] + (p[1] - p[0]) * u + (p[2] - p[0]) * v).as_vec3().as_dvec3();
            // Coverage intervals of every triangle, in shutter time.
            let mut ends: Vec<(f64, f64)> = Vec::new();
            for tri in 0..mesh.triangles().len() as u32 {
                for seg in 0..k {
                    let v = mesh.segment_vertices(tri, seg);
                    let mt = MovingTriangle { start: v.map(|p| p[0].as_dvec3()), end: v.map(|p| p[1].as_dvec3()), ids: mesh.triangles()[tri as usize] };
                    let mut iv = Vec::new();
                    PreparedTriangle::new(&mt).covered(dir, &mut iv);
                    ends.extend(iv.into_iter().map(|(a, b)| ((seg as f64 + a) / k as f64, (seg as f64 + b) / k as f64)));
                }
            }
            hits += (!ends.is_empty()) as u32;
            let mut cuts: Vec<f64> = ends.iter().flat_map(|e| [e.0, e.1]).chain([0.0, 1.0]).collect();
            cuts.sort_by(f64::total_cmp);
            cuts.dedup();
            for w in cuts.windows(2) {
                let m = 0.5 * (w[0] + w[1]);
                let count = ends.iter().filter(|e| e.0 <= m && m < e.1).count();
                if count % 2 == 1 {
                    odd_total += w[1] - w[0];
                }
            }
        }
    }
    eprintln!("odd-coverage measure {odd_total:.3e} over 1200 rays ({hits} hit)");
    assert!(hits > 1000, "most rays should meet the objects: {hits}");
    assert!(odd_total < 1e-9, "gaps or double coverage in time: {odd_total:.3e}");
}

/// A checkered square turning 120° in its own plane (the view plane z = 0, so the
/// rest point under a pixel follows a rational path) while it slides, lit by a
/// sun and a hard-edged spot, half hidden by a static grey quad in front: its
/// shading is integrated in time in closed form (the checker's steps solved
/// exactly). Fixed counts, no adaptivity.
const TURNING_CHECKER: &str = r#"
[render]
width = 24
height = 24
method = "analytic"
visibility_samples = 4
visibility_adaptive = 0
shading_samples = 1
[camera]
fov = 53.13010235415598
position = [0, 0, 4]
[materials.checker]
albedo = { checker = { cell = 0.3, offset = [0.13, 0.41], even = 0.9, odd = 0.15 } }
[[objects]]
name = "disc"
shape = { quad = { size = [3, 3] } }
material = "checker"
motion_segments = 6
[[objects.keys]]
time = 0
translate = [-0.3, 0.1, 0]
rotate = { axis = [0, 0, 1], angle = 0 }
[[objects.keys]]
time = 1
translate = [0.4, -0.2, 0]
rotate = { axis = [0, 0, 1], angle = 120 }
[[objects]]
name = "shield"
shape = { quad = { size = [1.2, 1.2] } }
translate = [0.9, 0.9, 0.5]
material = { albedo = 0.3 }
[[lights]]
type = "sun"
direction = [0.2, 0.1, 1]
irradiance = 2.0
[[lights]]
type = "spot"
position = [-0.5, 0, 3]
axis = [0, 0, -1]
half_angle = 15
intensity = 6.0
"#;

/// The scene `text` rendered as it is (closed forms on, with the `id` AOV) and with
/// 2048 stratified temporal samples per position instead (`render.closed_form =
/// false`): the first image, its counters, and over the pixels `keep` takes (given
/// the first frame and the pixel index) the largest and the mean absolute
/// difference and the number of values compared.
fn against_dense_sampling(text: &str, keep: impl Fn(&Frame, usize) -> bool) -> (Vec<f32>, AnalyticCounters, f32, f64, usize) {
    let exact = from_text(text, &[]);
    let dense = from_text(text, &[("render.shading_samples", "2048"), ("render.closed_form", "false")]);
    let a = accel::build(&exact, exact.settings.accel).unwrap();
    let opts = RenderOptions { aovs: staa::scene::Aovs { id: true, ..Default::default() }, ..RenderOptions::default() };
    let out = render::render(&exact, a.as_ref(), &opts).unwrap();
    assert!(out.frame.all_finite(), "NaN or Inf in the image");
    let (fe, se) = (out.frame, out.stats);
    let (fd, _) = render_with(&dense, a.as_ref(), true);
    let (e, d) = (rgb(&fe), rgb(&fd));
    let (mut worst, mut sum, mut n) = (0.0f32, 0.0f64, 0usize);
    for i in (0..e.len() / 3).filter(|&i| keep(&fe, i)) {
        for c in 0..3 {
            let diff = (e[3 * i + c] - d[3 * i + c]).abs();
            worst = worst.max(diff);
            sum += diff as f64;
            n += 1;
        }
    }
    let mean = sum / n.max(1) as f64;
    // A closed form takes a few evaluations per position, not one per sample.
    let c = se.counters.analytic().unwrap().clone();
    let per_position = c.nonbg_shading_samples as f64 / c.nonbg_visibility_samples.max(1) as f64;
    assert!(per_position < 40.0, "{per_position} shading evaluations per position");
    (e, c, worst, mean, n)
}

/// The closed form is the limit of the temporal sampler: the same positions with
/// 2048 stratified temporal samples each (`render.closed_form = false`)
/// agree pixel for pixel to the sampler's own error, which a missed or misplaced
/// checker step (contrast 0.75 times the lighting) would exceed many times over.
#[test]
fn closed_form_shading_is_the_limit_of_temporal_sampling() {
    let (e, _, worst, mean, _) = against_dense_sampling(TURNING_CHECKER, |_, _| true);
    assert!(worst < 2e-3 && mean < 2.5e-4, "closed form against 2048 samples: max {worst}, mean {mean}");
    // The scene is not trivial: the checker's steps show in the image.
    let spread = e.iter().fold(0.0f32, |m, &x| m.max(x)) - e.iter().fold(f32::INFINITY, |m, &x| m.min(x));
    assert!(spread > 0.3, "image range {spread}");
}

/// A static backdrop under a sun and a point light, shadowed by a box that turns
/// and slides between them, and a static post casting a fixed shadow: the
/// backdrop's shading changes only where its shadow rays are blocked, so it is
/// integrated in time in closed form (the blocked times solved exactly).
const SHADOWED_BACKDROP: &str = r#"
[render]
width = 24
height = 24
method = "analytic"
visibility_samples = 4
visibility_adaptive = 0
shading_samples = 1
[camera]
fov = 53.13010235415598
position = [0, 0, 4]
[[objects]]
name = "backdrop"
shape = { quad = { size = [5, 5] } }
translate = [0, 0, -1]
material = { albedo = 0.7 }
[[objects]]
name = "post"
shape = { box = { min = [-0.1, -1.5, -0.1], max = [0.1, 1.5, 0.1] } }
translate = [-1.2, 0, -0.5]
material = { albedo = 0.4 }
[[objects]]
name = "door"
shape = { box = { min = [0, -0.8, -0.05], max = [1.2, 0.8, 0.05] } }
material = { albedo = 0.8 }
motion_segments = 7
[[objects.keys]]
time = 0
translate = [-0.6, 0.2, 0.3]
rotate = { axis = [0, 1, 0.2], angle = 0 }
[[objects.keys]]
time = 1
translate = [0.1, -0.1, 0.4]
rotate = { axis = [0, 1, 0.2], angle = 110 }
[[lights]]
type = "sun"
direction = [0.6, 0.2, 1]
irradiance = 2.0
[[lights]]
type = "point"
position = [-1, 1, 2.5]
intensity = 3.0
"#;

/// The blocked times are exact: the backdrop's closed form and 2048 stratified
/// temporal samples per position (`render.closed_form = false`) agree pixel for
/// pixel to the sampler's own error (measured: 4.6e-5 at most, 2.9e-6 on
/// average); leaving out the point light's blocked times puts it 0.0126 off.
#[test]
fn shadowed_closed_form_is_the_limit_of_temporal_sampling() {
    // Only the pixels that see nothing but the backdrop (the door and the post
    // are sampled either way, differently).
    let backdrop = |f: &Frame, i: usize| {
        let id = f.channel("id");
        assert!(id.is_some(), "no id channel");
        id.is_some_and(|c| c[i] == 0.0)
    };
    let (_, _, worst, mean, n) = against_dense_sampling(SHADOWED_BACKDROP, backdrop);
    assert!(n > 600, "only {n} backdrop values");
    assert!(worst < 1e-3 && mean < 1e-4, "shadowed closed form against 2048 samples: max {worst}, mean {mean}");
}

/// A box tumbling (150° about a tilted axis in 5 segments, so 30° per segment)
/// while it slides, under a sun and a near point light, with nothing to shadow
/// it: flat-shaded, one albedo, convex and seen from outside, so its shading in
/// time is smooth between the times a light passes a face's plane, and it is
/// integrated by adaptive quadrature (`ClosedForm::Smooth`).
const TUMBLING_BOX: &str = r#"
[render]
width = 24
height = 24
method = "analytic"
visibility_samples = 4
visibility_adaptive = 0
shading_samples = 1
[camera]
fov = 53.13010235415598
position = [0, 0, 4]
[[objects]]
name = "box"
shape = { box = { min = [-0.6, -0.6, -0.6], max = [0.6, 0.6, 0.6] } }
material = { albedo = 0.8 }
motion_segments = 5
[[objects.keys]]
time = 0
translate = [-0.4, 0, 0]
rotate = { axis = [0.3, 1, 0.2], angle = 0 }
[[objects.keys]]
time = 1
translate = [0.4, 0.1, 0]
rotate = { axis = [0.3, 1, 0.2], angle = 150 }
[[lights]]
type = "sun"
direction = [1, 0.3, 0.5]
irradiance = 2.0
[[lights]]
type = "point"
position = [-1.5, 1, 2]
intensity = 6.0
"#;

/// The quadrature is the limit of temporal sampling: against 2048 stratified
/// temporal samples per position (`render.closed_form = false`), pixel for pixel
/// (measured: max 3.8e-4, mean 1.1e-5, at 22 evaluations per position; with the
/// tolerance a tenth, 1.2e-4 and 5.8e-6 at twice the evaluations, so this is the
/// quadrature's own error, at 30° of turn per segment).
#[test]
fn smooth_closed_form_is_the_limit_of_temporal_sampling() {
    let (e, c, worst, mean, _) = against_dense_sampling(TUMBLING_BOX, |_, _| true);
    let lit = e.iter().filter(|&&v| v > 0.05).count();
    assert!(lit > 300, "only {lit} lit values");
    assert!(worst < 2e-3 && mean < 2e-4, "smooth closed form against 2048 samples: max {worst}, mean {mean}");
    // Nothing can shadow the box: every shadow ray it would cast is skipped.
    assert_eq!(c.shadow_rays_cast, 0, "{c:?}");
}
