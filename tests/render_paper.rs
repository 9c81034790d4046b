//! The paper scenes rendered end to end, against closed forms and against each
//! other (stochastic reference vs analytic method).

use staa::accel;
use staa::render::{self, RenderOptions};
use staa::scene::{load_scene, AccelKind, Scene};
use std::path::PathBuf;

fn scene(name: &str, overrides: &[(&str, &str)]) -> Scene {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenes").join(name);
    let o: Vec<(String, String)> = overrides.iter().map(|(k, v)| (k.to_string(), v.to_string())).collect();
    let mut s = load_scene(&path, &o).unwrap_or_else(|e| panic!("{name}: {e}"));
    s.settings.accel = if cfg!(feature = "embree") { AccelKind::Embree } else { AccelKind::Bvh };
    s
}

fn render_rgb(scene: &Scene) -> (Vec<f32>, Vec<f32>, Vec<f32>) {
    let a = accel::build(scene, scene.settings.accel).unwrap();
    let out = render::render(scene, a.as_ref(), &RenderOptions::default()).unwrap();
    assert!(out.frame.all_finite(), "NaN or Inf in the image");
    let ch = |n| out.frame.channel(n).unwrap().to_vec();
    (ch("R"), ch("G"), ch("B"))
}

/// Fraction of the shutter during which checker_fall's plane (local y ∈ [-1, 1],
/// centre 0.8 → -0.8) covers height `y`: `|y - c(t)| <= 1`.
fn coverage_fraction(y: f64) -> f64 {
    let t_lo = ((-0.2 - y) / 1.6).clamp(0.0, 1.0);
    let t_hi = ((1.8 - y) / 1.6).clamp(0.0, 1.0);
    t_hi - t_lo
}

/// Mean of `coverage_fraction` over the pixel row `py` of an `n`-row image.
fn row_coverage(py: usize, n: usize) -> f64 {
    let steps = 2000;
    (0..steps)
        .map(|i| {
            let fy = py as f64 + (i as f64 + 0.5) / steps as f64;
            coverage_fraction(2.0 - fy / n as f64 * 4.0)
        })
        .sum::<f64>()
        / steps as f64
}

/// PAPER_SCENES.md: the mean over x ∈ [-1, 1] of the row at height y is
/// `0.5 · f(y)` (0.5 = the checker's mean albedo). Note: the file gives f as 0.5
/// for |y| <= 0.2, 0.25 at ±1 and 0.031 at ±1.7, which is half of the plane's
/// actual coverage fraction (1, 0.5, 0.0625: the plane spans 2 units and moves
/// 1.6); those numbers are the mean over the whole row x ∈ [-2, 2]. We test the
/// derivation, not the misprint.
fn check_row_profile(r: &[f32], n: usize, tol: f64) {
    // x ∈ [-1, 1] is exactly the columns n/4 .. 3n/4.
    let (c0, c1) = (n / 4, 3 * n / 4);
    let mut worst: f64 = 0.0;
    for py in 0..n {
        let mean: f64 = (c0..c1).map(|px| r[py * n + px] as f64).sum::<f64>() / (c1 - c0) as f64;
        let expected = 0.5 * row_coverage(py, n);
        worst = worst.max((mean - expected).abs());
        assert!((mean - expected).abs() < tol, "row {py}: mean {mean:.5}, expected {expected:.5}");
    }
    eprintln!("worst row error {worst:.2e} (tolerance {tol:.1e})");
    // The whole row outside the plane's columns is background (black).
    for py in 0..n {
        for px in (0..c0).chain(c1..n) {
            assert_eq!(r[py * n + px], 0.0, "pixel ({px},{py}) outside the plane");
        }
    }
}

#[test]
fn closed_form_coverage_profile_values() {
    assert_eq!(coverage_fraction(0.0), 1.0);
    assert!((coverage_fraction(1.0) - 0.5).abs() < 1e-15);
    assert!((coverage_fraction(1.7) - 0.0625).abs() < 1e-15);
    assert!((coverage_fraction(-1.7) - 0.0625).abs() < 1e-15);
    assert_eq!(coverage_fraction(1.9), 0.0);
}

#[test]
fn checker_fall_stochastic_matches_the_closed_form_row_profile() {
    let n = 128;
    let s = scene("checker_fall.toml", &[("render.method", "\"stochastic\""), ("render.spp", "64"), ("render.width", "128"), ("render.height", "128")]);
    let (r, g, b) = render_rgb(&s);
    assert_eq!(r, g);
    assert_eq!(r, b);
    // Each row mean averages 64 × 64 = 4096 samples of values in [0, 0.8]; with
    // stratified samples the error is far below the iid bound 0.4/64 ≈ 0.006.
    check_row_profile(&r, n, 0.006);
}

#[test]
fn checker_fall_analytic_matches_the_closed_form_row_profile() {
    let n = 128;
    let s = scene(
        "checker_fall.toml",
        &[("render.method", "\"analytic\""), ("render.visibility_samples", "4"), ("render.shading_samples", "16"), ("render.width", "128"), ("render.height", "128")],
    );
    let (r, _, _) = render_rgb(&s);
    check_row_profile(&r, n, 0.006);
}
