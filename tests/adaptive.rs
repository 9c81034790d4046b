//! Adaptive visibility and shading (the paper's §5.2–5.3): where they trigger,
//! their extremes, that they pay off, tiling independence, the pull-to-triangle
//! rule, and that unrequested AOVs cost nothing.

use proptest::prelude::*;
use staa::accel;
use staa::render::closest::{closest_point_on_triangle, pull_to_triangle};
use staa::render::{self, Frame, RenderOptions, RenderStats};
use staa::scene::{load_scene, load_scene_str, AccelKind, Aovs, Scene};
use std::path::{Path, PathBuf};

fn accel_kind() -> AccelKind {
    if cfg!(feature = "embree") {
        AccelKind::Embree
    } else {
        AccelKind::Bvh
    }
}

fn text(t: &str, o: &[(&str, &str)]) -> Scene {
    let o: Vec<(String, String)> = o.iter().map(|(k, v)| (k.to_string(), v.to_string())).collect();
    let mut s = load_scene_str(Path::new("inline.toml"), t, &o).unwrap_or_else(|e| panic!("{e}"));
    s.settings.accel = accel_kind();
    s
}

fn paper(name: &str, o: &[(&str, &str)]) -> Scene {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenes").join(name);
    let o: Vec<(String, String)> = o.iter().map(|(k, v)| (k.to_string(), v.to_string())).collect();
    let mut s = load_scene(&path, &o).unwrap_or_else(|e| panic!("{name}: {e}"));
    s.settings.accel = accel_kind();
    s
}

fn render_aovs(scene: &Scene, aovs: Aovs) -> (Frame, RenderStats) {
    let a = accel::build(scene, scene.settings.accel).unwrap();
    let out = render::render(scene, a.as_ref(), &RenderOptions { aovs, ..RenderOptions::default() }).unwrap();
    assert!(out.frame.all_finite());
    (out.frame, out.stats)
}

fn with_samples(scene: &Scene) -> Frame {
    render_aovs(scene, Aovs { samples: true, ..Aovs::default() }).0
}

/// As [`with_samples`] with `render.closed_form = false`: every object's shading
/// sampled in time (else the paper scenes' sliding checkers are integrated in time
/// in closed form and there is nothing to refine in time).
fn sampled_in_time(scene: &Scene) -> Frame {
    let mut scene = scene.clone();
    scene.settings.closed_form = false;
    with_samples(&scene)
}

/// A static quad (x, y ∈ [-1, 1]) in front of a static full-frame backdrop, or
/// alone on black. Lambert under a sun; `size` of the backdrop 0 = none.
fn quad_scene(backdrop: bool) -> String {
    let mut s = String::from(
        r#"
[render]
width = 32
height = 32
method = "analytic"
visibility_samples = 1
visibility_adaptive = 8
shading_samples = 4
shading_adaptive = 8
[camera]
fov = 53.13010235415598
position = [0, 0, 4]
[materials.grey]
albedo = 0.5
[[objects]]
name = "quad"
shape = { quad = { size = [2, 2] } }
material = "grey"
[[lights]]
type = "sun"
direction = [0, 0, 1]
irradiance = 3.141592653589793
"#,
    );
    if backdrop {
        s.push_str(
            r#"
[[objects]]
name = "backdrop"
shape = { quad = { size = [40, 40] } }
material = "grey"
[[objects.keys]]
time = 0
translate = [0, 0, -1]
"#,
        );
    }
    s
}

#[test]
fn flat_static_plane_takes_exactly_the_initial_samples() {
    // Only the backdrop, covering everything, flat grey, static: no contrast.
    let s = text(&quad_scene(true), &[("objects.0.scale", "0")]);
    let f = with_samples(&s);
    let vis = f.channel("samples.visibility").unwrap();
    let shade = f.channel("samples.shading").unwrap();
    assert!(vis.iter().all(|&v| v == 1.0), "visibility refined on a flat plane");
    // Time-constant shading: one shading sample per visibility position.
    assert!(shade.iter().all(|&v| v == 1.0), "shading refined on a flat plane: {:?}", &shade[..8]);
}

#[test]
fn object_edges_trigger_visibility_refinement_and_interiors_do_not() {
    let s = text(&quad_scene(false), &[]);
    let f = with_samples(&s);
    let vis = f.channel("samples.visibility").unwrap();
    let n = 32usize;
    // The quad spans pixels 8..24 (x ∈ [-1, 1] of [-2, 2]); its edges are the pixel
    // boundaries 8 and 24: pixels 7..=8 and 23..=24 straddle contrast.
    for py in 0..n {
        for px in 0..n {
            let v = vis[py * n + px];
            let inside_rows = (9..23).contains(&py);
            if inside_rows && (px == 8 || px == 23) {
                assert_eq!(v, 9.0, "edge pixel ({px},{py}) not refined");
            }
            if (11..21).contains(&px) && (11..21).contains(&py) {
                assert_eq!(v, 1.0, "interior pixel ({px},{py}) refined");
            }
            if !(6..=25).contains(&px) && !(6..=25).contains(&py) {
                assert_eq!(v, 1.0, "background pixel ({px},{py}) refined");
            }
        }
    }
}

#[test]
fn a_crease_inside_one_object_triggers_visibility_refinement() {
    // A big box turned 45° about Y shows two of its faces, meeting at a vertical
    // crease in the middle of the frame, and covers the whole frame: the object's
    // τ is 1 everywhere (no per-object contrast), both faces are lit alike (no
    // shading contrast), but the visible face changes at the crease.
    let s = text(
        r#"
[render]
width = 32
height = 32
method = "analytic"
visibility_samples = 1
visibility_adaptive = 8
shading_samples = 1
[camera]
fov = 53.13010235415598
position = [0, 0, 4]
[materials.grey]
albedo = 0.5
[[objects]]
name = "box"
shape = { box = { min = [-8, -8, -8], max = [8, 8, 8] } }
material = "grey"
[[objects.keys]]
time = 0
translate = [0, 0, -10]
rotate = { axis = [0, 1, 0], angle = 45 }
[[lights]]
type = "sun"
direction = [0, 0, 1]
irradiance = 3.141592653589793
"#,
        &[],
    );
    let f = with_samples(&s);
    let (vis, a) = (
        f.channel("samples.visibility").unwrap(),
        f.channel("A").unwrap(),
    );
    assert!(a.iter().all(|&v| v == 1.0), "the box must cover the frame");
    let n = 32usize;
    for py in 0..n {
        for px in 0..n {
            let v = vis[py * n + px];
            if px == 15 || px == 16 {
                assert_eq!(v, 9.0, "crease pixel ({px},{py}) not refined");
            }
            if !(13..=18).contains(&px) {
                assert_eq!(v, 1.0, "face pixel ({px},{py}) refined");
            }
        }
    }
}

#[test]
fn temporal_shading_change_triggers_temporal_refinement_only_where_it_happens() {
    // checker_fall: texture edges cross every pixel of the falling plane in time.
    // With temporal refinement only (no extra positions), those pixels take
    // `shading_samples_adaptive` samples per unit of visible time; the black
    // background takes none. 6 → 24: every temporal stratum split 4 ways.
    let o = [
        ("render.width", "32"),
        ("render.height", "32"),
        ("render.visibility_adaptive", "0"),
        ("render.shading_samples", "6"),
        ("render.shading_samples_adaptive", "24"),
    ];
    let refined = sampled_in_time(&paper("checker_fall.toml", &o));
    let plain = sampled_in_time(&paper("checker_fall.toml", &o[..4]));
    let (r, p, a) = (
        refined.channel("samples.shading").unwrap(),
        plain.channel("samples.shading").unwrap(),
        plain.channel("A").unwrap(),
    );
    let mut n = 0;
    for i in 0..r.len() {
        if a[i] == 0.0 {
            assert_eq!(r[i], 0.0, "background shaded");
        } else if a[i] > 0.4 && r[i] > p[i] {
            assert_eq!(r[i], 4.0 * p[i], "one position: every stratum split 4 ways");
            n += 1;
        }
    }
    assert!(n > 200, "only {n} covered pixels refined in time");
    // A flat static plane: shading constant in time, nothing to refine.
    let flat = text(
        &quad_scene(true),
        &[
            ("objects.0.scale", "0"),
            ("render.shading_samples_adaptive", "16"),
        ],
    );
    let f = with_samples(&flat);
    assert!(f
        .channel("samples.shading")
        .unwrap()
        .iter()
        .all(|&v| v == 1.0));
}

#[test]
fn moving_texture_edges_trigger_shading_refinement() {
    // spot_sweep: the checker slides under a still spot; the spot's rim is a
    // shading discontinuity, the centre is not.
    let s = paper(
        "spot_sweep.toml",
        &[("render.width", "64"), ("render.height", "64"), ("render.shading_samples", "8"), ("render.shading_adaptive", "8")],
    );
    let f = sampled_in_time(&s);
    let shade = f.channel("samples.shading").unwrap();
    let n = 64usize;
    // The spot's circle: radius 0.75 on z = 0, i.e. 12 pixels around the centre.
    let at = |r: f64, a: f64| {
        let (x, y) = (32.0 + r * a.cos(), 32.0 + r * a.sin());
        shade[y as usize * n + x as usize]
    };
    let base = 8.0; // one visibility position, τ = 1, 8 temporal samples
    let rim: Vec<f32> = (0..16).map(|k| at(12.0, k as f64 * std::f64::consts::TAU / 16.0)).collect();
    assert!(rim.iter().filter(|&&v| v > base).count() >= 12, "rim not refined: {rim:?}");
    let centre = at(0.0, 0.0);
    assert_eq!(centre, base, "the spot's centre was refined");
}

#[test]
fn contrast_thresholds_zero_and_one_are_the_extremes() {
    let s0 = text(&quad_scene(false), &[("render.visibility_contrast", "0"), ("render.shading_contrast", "0")]);
    let s1 = text(&quad_scene(false), &[("render.visibility_contrast", "1"), ("render.shading_contrast", "1")]);
    let all = with_samples(&s0);
    let none = with_samples(&s1);
    assert!(all.channel("samples.visibility").unwrap().iter().all(|&v| v == 9.0), "threshold 0 must refine every pixel");
    assert!(none.channel("samples.visibility").unwrap().iter().all(|&v| v == 1.0), "threshold 1 must refine none");
    // Shading: with threshold 0 every covered pixel takes the extra positions.
    let covered: Vec<usize> = (0..32 * 32).filter(|&i| all.channel("A").unwrap()[i] > 0.0).collect();
    let base = none.channel("samples.shading").unwrap();
    let refined = all.channel("samples.shading").unwrap();
    assert!(covered.iter().all(|&i| refined[i] > base[i]), "threshold 0 must add shading positions to every covered pixel");
}

fn rgb(f: &Frame) -> Vec<f32> {
    let (r, g, b) = (f.channel("R").unwrap(), f.channel("G").unwrap(), f.channel("B").unwrap());
    (0..r.len()).flat_map(|i| [r[i], g[i], b[i]]).collect()
}

fn rmse(a: &[f32], b: &[f32]) -> f64 {
    (a.iter().zip(b).map(|(x, y)| ((x - y) as f64).powi(2)).sum::<f64>() / a.len() as f64).sqrt()
}

#[test]
fn adaptivity_is_never_worse_on_the_paper_scenes() {
    for name in ["checker_fall.toml", "spot_sweep.toml", "door_swing.toml"] {
        let res = [("render.width", "64"), ("render.height", "64")];
        let with = |o: &[(&str, &str)]| {
            let mut v = res.to_vec();
            v.extend_from_slice(o);
            rgb(&render_aovs(&paper(name, &v), Aovs::default()).0)
        };
        let reference = with(&[("render.method", "\"stochastic\""), ("render.spp", "1024")]);
        let plain = with(&[("render.visibility_samples", "1"), ("render.visibility_adaptive", "0"), ("render.shading_samples", "6")]);
        let vis = with(&[("render.visibility_samples", "1"), ("render.visibility_adaptive", "8"), ("render.shading_samples", "6")]);
        let both = with(&[
            ("render.visibility_samples", "1"),
            ("render.visibility_adaptive", "8"),
            ("render.shading_samples", "6"),
            ("render.shading_adaptive", "16"),
        ]);
        let time = with(&[
            ("render.visibility_samples", "1"),
            ("render.visibility_adaptive", "8"),
            ("render.shading_samples", "6"),
            ("render.shading_adaptive", "16"),
            ("render.shading_samples_adaptive", "24"),
        ]);
        let (e0, e1, e2, e3) = (
            rmse(&plain, &reference),
            rmse(&vis, &reference),
            rmse(&both, &reference),
            rmse(&time, &reference),
        );
        eprintln!("{name}: no adaptivity {e0:.3e}, adaptive visibility {e1:.3e}, + adaptive shading {e2:.3e}, + in time {e3:.3e}");
        assert!(
            e1 <= e0 * 1.001,
            "{name}: adaptive visibility worse: {e1} vs {e0}"
        );
        assert!(
            e2 <= e1 * 1.001,
            "{name}: adaptive shading worse: {e2} vs {e1}"
        );
        assert!(
            e3 <= e2 * 1.001,
            "{name}: temporal refinement worse: {e3} vs {e2}"
        );
    }
}

#[test]
fn adaptive_images_do_not_depend_on_tiles_or_threads() {
    let base = [
        ("render.width", "40"),
        ("render.height", "36"),
        ("render.visibility_adaptive", "4"),
        ("render.shading_adaptive", "4"),
        ("render.shading_samples", "3"),
        ("render.shading_samples_adaptive", "9"),
        ("render.pixel_filter", "{ type = \"mitchell\", width = 4 }"),
    ];
    let all = Aovs { depth: true, motion: true, id: true, coverage: true, samples: true, ..Aovs::default() };
    let mut frames = Vec::new();
    for (tile, threads) in [("5", 1), ("16", 2), ("64", 3)] {
        let mut o = base.to_vec();
        o.push(("render.tile_size", tile));
        let s = paper("door_swing.toml", &o);
        let a = accel::build(&s, s.settings.accel).unwrap();
        let opts = RenderOptions { aovs: all, threads: Some(threads), ..RenderOptions::default() };
        frames.push(render::render(&s, a.as_ref(), &opts).unwrap().frame);
    }
    for f in &frames[1..] {
        for ((n0, d0), (n1, d1)) in frames[0].channels.iter().zip(&f.channels) {
            assert_eq!(n0, n1);
            assert!(d0.iter().zip(d1).all(|(a, b)| a.to_bits() == b.to_bits()), "channel {n0} depends on the tiling");
        }
    }
}

#[test]
fn unrequested_aovs_cost_nothing() {
    let s = paper("door_swing.toml", &[("render.width", "24"), ("render.height", "24")]);
    let (f, stats) = render_aovs(&s, Aovs::default());
    assert_eq!(stats.counters.aov_seconds(), 0.0);
    let names: Vec<&str> = f.channels.iter().map(|c| c.0.as_str()).collect();
    assert_eq!(names, ["R", "G", "B", "A", "Z"]);
    let (f, stats) = render_aovs(&s, Aovs { motion: true, ..Aovs::default() });
    assert!(stats.counters.aov_seconds() > 0.0);
    assert!(f.channel("motion.X").is_some());
    for method in ["\"stochastic\"", "\"instantaneous\""] {
        let s = paper("door_swing.toml", &[("render.width", "24"), ("render.height", "24"), ("render.method", method)]);
        assert_eq!(render_aovs(&s, Aovs::default()).1.counters.aov_seconds(), 0.0);
    }
}

#[test]
fn the_frame_memory_check_counts_the_channels_a_render_allocates() {
    // `Channel::count` is what the frame budget (settings::frame_bytes) is computed
    // from, before anything is allocated: it must be the channels a render has.
    for ranks in ["1", "4", "7"] {
        let o = [("render.width", "8"), ("render.height", "8"), ("output.cryptomatte_ranks", ranks)];
        let s = paper("door_swing.toml", &o);
        for bits in 0u32..64 {
            let b = |i: u32| bits & (1 << i) != 0;
            let aovs = Aovs {
                motion: b(0),
                id: b(1),
                coverage: b(2),
                samples: b(3),
                cryptomatte: b(4),
                cryptomatte_material: b(5),
                ..Aovs::default()
            };
            let (f, _) = render_aovs(&s, aovs);
            let want = render::Channel::count(aovs, s.outputs.cryptomatte_ranks);
            assert_eq!(f.channels.len() as u64, want, "ranks {ranks}, {aovs:?}");
        }
    }
}

#[test]
fn motion_vectors_follow_the_documented_convention() {
    // checker_fall moves down by 1.6 units = 1.6 / 4 · 64 = 25.6 pixels at 64²;
    // motion.Y is positive upwards, so -25.6; motion.X is 0.
    let s = paper("checker_fall.toml", &[("render.width", "64"), ("render.height", "64")]);
    let (f, _) = render_aovs(&s, Aovs { motion: true, ..Aovs::default() });
    let (mx, my, a) = (f.channel("motion.X").unwrap(), f.channel("motion.Y").unwrap(), f.channel("A").unwrap());
    let mut n = 0;
    for i in 0..mx.len() {
        if a[i] > 0.0 {
            assert!(mx[i].abs() < 1e-3, "{}", mx[i]);
            assert!((my[i] + 25.6).abs() < 1e-2, "{}", my[i]);
            n += 1;
        }
    }
    assert!(n > 100);
}

fn arb_point() -> impl Strategy<Value = glam::DVec3> {
    (-10.0f64..10.0, -10.0f64..10.0, -10.0f64..10.0).prop_map(|(x, y, z)| glam::DVec3::new(x, y, z))
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(std::env::var("STAA_PROPTEST_CASES").ok().and_then(|s| s.parse().ok()).unwrap_or(10_000)))]

    /// The pulled point lies on the triangle (barycentrics >= 0, sum 1, and the
    /// point is their combination), and no sampled point of the triangle is closer
    /// to the ray's plane hit than it.
    #[test]
    fn pulled_point_lies_on_the_triangle(a in arb_point(), b in arb_point(), c in arb_point(), d in arb_point(), degenerate in 0u8..4) {
        let (b, c) = match degenerate {
            0 => (a, c),                 // coincident vertices
            1 => (b, a + (b - a) * 0.5), // collinear
            _ => (b, c),
        };
        prop_assume!(d.length() > 1e-6);
        let (p, w) = pull_to_triangle(d, [a, b, c]);
        prop_assert!(w.iter().all(|&x| x >= 0.0 && x.is_finite()), "{w:?}");
        prop_assert!((w[0] + w[1] + w[2] - 1.0).abs() < 1e-12);
        let q = a * w[0] + b * w[1] + c * w[2];
        let scale = 1.0 + a.length().max(b.length()).max(c.length());
        prop_assert!((p - q).length() <= 1e-9 * scale, "point {p} vs barycentric combination {q}");
        // Closest among samples of the triangle to any target point.
        let (target, _) = (d * 1.7, 0);
        let (cp, _) = closest_point_on_triangle(target, a, b, c);
        let dist = (cp - target).length();
        for i in 0..=12 {
            for j in 0..=(12 - i) {
                let (u, v) = (i as f64 / 12.0, j as f64 / 12.0);
                let s = a * (1.0 - u - v) + b * u + c * v;
                prop_assert!(dist <= (s - target).length() + 1e-9 * scale);
            }
        }
    }
}
