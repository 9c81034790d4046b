//! Target-error mode (`render.target_error`): the image is a pure function of the
//! pixel (tiles, threads, crops), the `error` AOV is the estimate and refuses to
//! exist without the mode, and the estimate is honest against a converged
//! reference on the paper scenes.

use staa::accel;
use staa::render::film::Rect;
use staa::render::{self, Frame, RenderOptions};
use staa::scene::{load_scene, AccelKind, Aovs, Scene};
use std::path::PathBuf;

fn paper(name: &str, o: &[(&str, &str)]) -> Scene {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenes").join(name);
    let o: Vec<(String, String)> = o.iter().map(|(k, v)| (k.to_string(), v.to_string())).collect();
    let mut s = load_scene(&path, &o).unwrap_or_else(|e| panic!("{name}: {e}"));
    s.settings.accel = if cfg!(feature = "embree") { AccelKind::Embree } else { AccelKind::Bvh };
    s
}

fn render(scene: &Scene, opts: RenderOptions) -> (Frame, render::RenderStats) {
    let a = accel::build(scene, scene.settings.accel).unwrap();
    let out = render::render(scene, a.as_ref(), &opts).unwrap();
    assert!(out.frame.all_finite());
    (out.frame, out.stats)
}

fn rgb(f: &Frame) -> Vec<f32> {
    let (r, g, b) = (f.channel("R").unwrap(), f.channel("G").unwrap(), f.channel("B").unwrap());
    (0..r.len()).flat_map(|i| [r[i], g[i], b[i]]).collect()
}

fn mse(a: &[f32], b: &[f32]) -> f64 {
    a.iter().zip(b).map(|(x, y)| ((x - y) as f64).powi(2)).sum::<f64>() / a.len() as f64
}

const ERROR_AOV: Aovs = Aovs { depth: false, motion: false, id: false, coverage: false, samples: true, error: true, cryptomatte: false, cryptomatte_material: false };

#[test]
fn target_images_do_not_depend_on_tiles_threads_or_crops() {
    let base = [("render.width", "40"), ("render.height", "36"), ("render.target_error", "0.01"), ("render.max_samples", "256")];
    let mut frames = Vec::new();
    for (tile, threads) in [("5", 1), ("16", 2), ("64", 3)] {
        let mut o = base.to_vec();
        o.push(("render.tile_size", tile));
        let s = paper("door_swing.toml", &o);
        frames.push(render(&s, RenderOptions { aovs: ERROR_AOV, threads: Some(threads), ..RenderOptions::default() }).0);
    }
    for f in &frames[1..] {
        for ((n0, d0), (n1, d1)) in frames[0].channels.iter().zip(&f.channels) {
            assert_eq!(n0, n1);
            assert!(d0.iter().zip(d1).all(|(a, b)| a.to_bits() == b.to_bits()), "channel {n0} depends on the tiling");
        }
    }
    // A crop is the same pixels as the full frame.
    let s = paper("door_swing.toml", &base);
    let crop = Rect::new(7, 5, 29, 31);
    let (c, _) = render(&s, RenderOptions { aovs: ERROR_AOV, crop: Some(crop), ..RenderOptions::default() });
    let full = &frames[0];
    for ((name, cd), (_, fd)) in c.channels.iter().zip(&full.channels) {
        for (y, x) in (crop.y0..crop.y1).flat_map(|y| (crop.x0..crop.x1).map(move |x| (y, x))) {
            let a = cd[((y - crop.y0) * crop.width() + (x - crop.x0)) as usize];
            let b = fd[(y * 40 + x) as usize];
            assert_eq!(a.to_bits(), b.to_bits(), "channel {name} at {x},{y}");
        }
    }
    // The estimate is there where something is seen, and never above the target
    // where the budget was not spent.
    let err = full.channel("error").unwrap();
    let (vis, shading) = (full.channel("samples.visibility").unwrap(), full.channel("samples.shading").unwrap());
    assert!(err.iter().any(|&e| e > 0.0));
    for i in 0..err.len() {
        assert!(err[i] <= 0.01 * 1.0001 || 2.0 * shading[i].max(vis[i]) > 256.0, "pixel {i} stopped at {} within budget", err[i]);
    }
}

#[test]
fn the_error_aov_needs_target_error_mode() {
    let res = [("render.width", "8"), ("render.height", "8")];
    // Fixed counts: by `target_error = 0`, or by setting a count.
    for fixed in [("render.target_error", "0"), ("render.visibility_samples", "2")] {
        let s = paper("checker_fall.toml", &[res[0], res[1], fixed]);
        let a = accel::build(&s, s.settings.accel).unwrap();
        let e = render::render(&s, a.as_ref(), &RenderOptions { aovs: ERROR_AOV, ..RenderOptions::default() }).err().unwrap();
        assert!(e.to_string().contains("target_error"), "{fixed:?}: {e}");
    }
    // The paper scenes set no count: the default is target-error mode.
    let s = paper("checker_fall.toml", &res);
    assert!(s.settings.target_error > 0.0);
    let (f, _) = render(&s, RenderOptions { aovs: ERROR_AOV, ..RenderOptions::default() });
    assert!(f.channel("error").is_some_and(|e| e.iter().all(|v| v.is_finite() && *v >= 0.0)));
}

/// The measured RMSE of a target-error render against a converged reference
/// (two stochastic seeds; their own noise subtracted), at 64²: never more than
/// twice the estimated RMSE (the estimate does not flatter), and at most the
/// target where the estimate says the target was reached. (The estimate is
/// conservative, DESIGN §5: at 64² about 2× the measured error on checker_fall
/// and spot_sweep, 2.6× on door_swing; that is reported, not asserted.)
#[test]
fn the_measured_error_of_a_target_render_is_near_its_estimate() {
    let e = 0.004;
    let mut failures = Vec::new();
    for name in ["checker_fall.toml", "spot_sweep.toml", "door_swing.toml"] {
        let res = [("render.width", "64"), ("render.height", "64")];
        let stoch = |seed: &'static str| {
            let mut o = vec![("render.method", "\"stochastic\""), ("render.spp", "1024"), ("render.seed", seed)];
            o.extend(res);
            rgb(&render(&paper(name, &o), RenderOptions::default()).0)
        };
        let (s1, s2) = (stoch("1"), stoch("2"));
        let reference: Vec<f32> = s1.iter().zip(&s2).map(|(a, b)| 0.5 * (a + b)).collect();
        let noise = mse(&s1, &s2) / 4.0;
        let mut o = vec![("render.target_error", "0.004")];
        o.extend(res);
        let (f, stats) = render(&paper(name, &o), RenderOptions::default());
        let measured = (mse(&rgb(&f), &reference) - noise).max(0.0).sqrt();
        let c = stats.counters.analytic().unwrap();
        let estimated = (c.target_variance_sum / (64.0 * 64.0)).sqrt();
        eprintln!("{name}: target {e}, estimated {estimated:.2e}, measured {measured:.2e} (reference noise {:.1e})", noise.sqrt());
        if measured > 2.0 * estimated || (estimated <= e && measured > e) {
            failures.push(format!("{name}: measured {measured:.3e}, estimated {estimated:.3e}, target {e}"));
        }
    }
    assert!(failures.is_empty(), "{failures:?}");
}

/// Target-error mode reports every visibility counter the plain analytic path
/// does: the empty solves, quick rejects and (with `count_ideal`) the ideal
/// candidates were once left at zero there.
#[test]
fn target_mode_reports_the_visibility_counters() {
    let s = paper("door_swing.toml", &[("render.width", "32"), ("render.height", "32"), ("render.target_error", "0.02"), ("render.max_samples", "64")]);
    let (_, stats) = render(&s, RenderOptions { count_ideal: true, ..RenderOptions::default() });
    let c = stats.counters.analytic().expect("analytic counters");
    assert!(c.visibility_samples > 0 && c.candidates > 0);
    assert!(c.ideal_candidates > 0 && c.ideal_candidates <= c.candidates, "ideal {} of {}", c.ideal_candidates, c.candidates);
    assert!(c.empty_coverage_solves + c.quick_rejects > 0, "empty {} quick {}", c.empty_coverage_solves, c.quick_rejects);
}

/// A sharp edge that lies between all of a pixel's initial positions is found:
/// the rim of spot_sweep's spot (a static circle of contrast ~2 over the sliding
/// checker) along the top of the circle, at 256², against analytic 1024
/// positions. Reading only the pixel's own positions, 4 of them often all fell
/// outside a pixel the rim cuts and the pixel stopped (errors up to 0.5, RMS
/// 0.017–0.029 over this crop for seeds 0–2); the neighbours' floor finds them
/// (max 0.05–0.06, RMS ~0.004).
#[test]
fn an_edge_the_initial_positions_miss_is_refined() {
    let res = [("render.width", "256"), ("render.height", "256")];
    let crop = Some(Rect::new(78, 76, 180, 84));
    let mut o = vec![("render.visibility_samples", "1024"), ("render.shading_samples", "4"), ("render.visibility_adaptive", "0")];
    o.extend(res);
    let reference = rgb(&render(&paper("spot_sweep.toml", &o), RenderOptions { crop, ..RenderOptions::default() }).0);
    for seed in ["0", "1"] {
        let mut o = vec![("render.target_error", "0.004"), ("render.seed", seed)];
        o.extend(res);
        let img = rgb(&render(&paper("spot_sweep.toml", &o), RenderOptions { crop, ..RenderOptions::default() }).0);
        let rms = mse(&img, &reference).sqrt();
        let max = img.iter().zip(&reference).map(|(a, b)| (a - b).abs()).fold(0.0f32, f32::max);
        eprintln!("seed {seed}: RMS {rms:.4} max {max:.3}");
        assert!(rms <= 0.01 && max <= 0.15, "seed {seed}: RMS {rms:.4}, max {max:.3} against the converged rim");
    }
}
