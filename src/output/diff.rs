//! Image comparison over the R, G, B channels: the numbers the CLI's `diff` and the
//! regression tests report.
//!
//! Rules:
//!
//! * Both images must have the same size and the channels `R`, `G`, `B`; otherwise
//!   [`Error::Invalid`].
//! * **NaN is an error** ([`Error::Invalid`] naming the image, channel and pixel). A
//!   NaN in a beauty channel is a renderer defect, never a value to average; a
//!   number computed over it would be meaningless, and an error that says where the
//!   NaN is can be acted on, where an infinite RMSE cannot.
//! * **Infinities are values.** Two equal infinities differ by 0; an infinity against
//!   anything else differs by `inf`, so `rmse = max_abs = inf` and `psnr = -inf`.
//! * `rmse = sqrt(sum((a - b)^2) / (3 * pixels))`, accumulated in `f64`;
//!   `psnr = 20 log10(1 / rmse)` (peak 1.0), `+inf` for identical images.

use super::image::Image;
use crate::{Error, Result};

/// Differences between two images over R, G and B.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DiffStats {
    /// Root mean square difference over all `3 * pixels` values.
    pub rmse: f64,
    /// `20 log10(1 / rmse)`: peak signal 1.0; `+inf` when identical.
    pub psnr: f64,
    /// Largest absolute difference of any value.
    pub max_abs: f64,
    /// Pixels compared (`width * height`).
    pub pixels: usize,
}

const RGB: [&str; 3] = ["R", "G", "B"];

fn rgb<'a>(im: &'a Image, which: &str) -> Result<Rgb<'a>> {
    let get = |name: &str| {
        im.channel(name)
            .ok_or_else(|| Error::invalid(format!("image {which} has no `{name}` channel")))
    };
    Ok([get("R")?, get("G")?, get("B")?])
}

fn check_nan(chans: &Rgb<'_>, width: usize, which: &str) -> Result<()> {
    for (c, data) in chans.iter().enumerate() {
        if let Some(i) = data.iter().position(|v| v.is_nan()) {
            return Err(Error::invalid(format!(
                "image {which} has a NaN in channel {} at pixel ({}, {})",
                RGB[c],
                i % width,
                i / width
            )));
        }
    }
    Ok(())
}

/// |a - b| with equal infinities differing by 0 (NaN is excluded beforehand).
fn abs_difference(a: f32, b: f32) -> f64 {
    if a == b {
        0.0
    } else {
        (a as f64 - b as f64).abs()
    }
}

/// The R, G, B channels of one image.
type Rgb<'a> = [&'a [f32]; 3];

fn check_pair<'a>(a: &'a Image, b: &'a Image) -> Result<(Rgb<'a>, Rgb<'a>)> {
    if (a.width, a.height) != (b.width, b.height) {
        return Err(Error::invalid(format!(
            "images differ in size: a is {}x{}, b is {}x{}",
            a.width, a.height, b.width, b.height
        )));
    }
    let (ca, cb) = (rgb(a, "a")?, rgb(b, "b")?);
    check_nan(&ca, a.width, "a")?;
    check_nan(&cb, b.width, "b")?;
    Ok((ca, cb))
}

/// Compares `a` and `b` over R, G, B (see the module documentation for the rules).
pub fn diff(a: &Image, b: &Image) -> Result<DiffStats> {
    let (ca, cb) = check_pair(a, b)?;
    let pixels = a.pixel_count();
    let mut sum_sq = 0.0f64;
    let mut max_abs = 0.0f64;
    for c in 0..3 {
        for (&x, &y) in ca[c].iter().zip(cb[c]) {
            let d = abs_difference(x, y);
            sum_sq += d * d;
            max_abs = max_abs.max(d);
        }
    }
    let n = 3 * pixels;
    let rmse = if n == 0 {
        0.0
    } else {
        (sum_sq / n as f64).sqrt()
    };
    let psnr = if rmse == 0.0 {
        f64::INFINITY
    } else {
        20.0 * (1.0 / rmse).log10()
    };
    Ok(DiffStats {
        rmse,
        psnr,
        max_abs,
        pixels,
    })
}

/// Per-pixel RMS difference over R, G, B, `sqrt(((dR)^2 + (dG)^2 + (dB)^2) / 3)`,
/// row-major: feed it to [`super::write_heatmap_png`] to see where images differ.
/// Same rules and errors as [`diff`].
pub fn abs_diff_map(a: &Image, b: &Image) -> Result<Vec<f32>> {
    let (ca, cb) = check_pair(a, b)?;
    Ok((0..a.pixel_count())
        .map(|i| {
            let s: f64 = (0..3)
                .map(|c| abs_difference(ca[c][i], cb[c][i]).powi(2))
                .sum();
            (s / 3.0).sqrt() as f32
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn rgb_image(w: usize, h: usize, r: Vec<f32>, g: Vec<f32>, b: Vec<f32>) -> Image {
        let mut im = Image::new(w, h);
        im.set_channel("R", r).unwrap();
        im.set_channel("G", g).unwrap();
        im.set_channel("B", b).unwrap();
        im
    }

    fn flat(w: usize, h: usize, v: f32) -> Image {
        let n = w * h;
        rgb_image(w, h, vec![v; n], vec![v; n], vec![v; n])
    }

    #[test]
    fn identical_images() {
        let a = rgb_image(
            2,
            1,
            vec![0.1, 5.0],
            vec![f32::INFINITY, 0.0],
            vec![-3.0, 1e-30],
        );
        let s = diff(&a, &a.clone()).unwrap();
        assert_eq!(s.rmse, 0.0);
        assert_eq!(s.max_abs, 0.0);
        assert_eq!(s.psnr, f64::INFINITY);
        assert_eq!(s.pixels, 2);
    }

    #[test]
    fn known_numbers() {
        // Constant offset 0.1 everywhere: rmse = 0.1 (to f32 rounding), psnr = 20 dB.
        let s = diff(&flat(4, 3, 0.5), &flat(4, 3, 0.6)).unwrap();
        let d = 0.6f32 as f64 - 0.5f32 as f64;
        assert!((s.rmse - d).abs() < 1e-15, "{}", s.rmse);
        assert!((s.psnr - 20.0 * (1.0 / d).log10()).abs() < 1e-12);
        assert!((s.psnr - 20.0).abs() < 1e-5);
        assert_eq!(s.max_abs, d);
        assert_eq!(s.pixels, 12);

        // One value off by 1 among 2x2x3 = 12: rmse = sqrt(1/12), max 1.
        let a = flat(2, 2, 0.0);
        let mut b = a.clone();
        b.channel_mut("G").unwrap()[3] = 1.0;
        let s = diff(&a, &b).unwrap();
        assert!((s.rmse - (1.0f64 / 12.0).sqrt()).abs() < 1e-15);
        assert!((s.psnr - 10.0 * 12f64.log10()).abs() < 1e-12);
        assert_eq!(s.max_abs, 1.0);

        // Symmetric, sign-independent.
        let s2 = diff(&b, &a).unwrap();
        assert_eq!(s, s2);

        // Alpha and other channels are ignored.
        let mut c = a.clone();
        c.set_channel_filled("A", 7.0).unwrap();
        assert_eq!(diff(&a, &c).unwrap().rmse, 0.0);
    }

    #[test]
    fn infinities() {
        let a = flat(1, 1, f32::INFINITY);
        assert_eq!(diff(&a, &a).unwrap().rmse, 0.0);
        let b = flat(1, 1, 1.0);
        let s = diff(&a, &b).unwrap();
        assert_eq!(s.rmse, f64::INFINITY);
        assert_eq!(s.max_abs, f64::INFINITY);
        assert_eq!(s.psnr, f64::NEG_INFINITY);
        let c = flat(1, 1, f32::NEG_INFINITY);
        assert_eq!(diff(&a, &c).unwrap().max_abs, f64::INFINITY);
    }

    #[test]
    fn errors() {
        assert!(matches!(
            diff(&flat(2, 2, 0.0), &flat(2, 3, 0.0)),
            Err(Error::Invalid { .. })
        ));
        let mut no_b = flat(2, 2, 0.0);
        no_b.channels.retain(|c| c.name != "B");
        match diff(&flat(2, 2, 0.0), &no_b) {
            Err(e @ Error::Invalid { .. }) => assert!(e.to_string().contains("`B`"), "{e}"),
            other => panic!("{other:?}"),
        }
        let mut nan = flat(3, 2, 0.0);
        nan.channel_mut("G").unwrap()[4] = f32::NAN;
        match diff(&flat(3, 2, 0.0), &nan) {
            Err(e) => assert!(
                e.to_string()
                    .contains("image b has a NaN in channel G at pixel (1, 1)"),
                "{e}"
            ),
            Ok(s) => panic!("{s:?}"),
        }
        assert!(abs_diff_map(&nan, &nan).is_err());
    }

    #[test]
    fn diff_map() {
        let a = rgb_image(2, 1, vec![0.0, 0.0], vec![0.0, 0.0], vec![0.0, 0.0]);
        let b = rgb_image(2, 1, vec![0.0, 1.0], vec![0.0, 1.0], vec![0.0, 1.0]);
        assert_eq!(abs_diff_map(&a, &b).unwrap(), vec![0.0, 1.0]);
    }

    proptest! {
        #![proptest_config(ProptestConfig {
            cases: std::env::var("STAA_PROPTEST_CASES").ok().and_then(|s| s.parse().ok()).unwrap_or(64),
            .. ProptestConfig::default()
        })]

        /// Against a brute-force definition: mean over every value of the squared
        /// difference, computed independently, per value in f64.
        #[test]
        fn prop_matches_brute_force(
            vals in proptest::collection::vec((-1e3f32..1e3, -1e3f32..1e3), 3..60),
        ) {
            let n = vals.len() / 3;
            let (xa, xb): (Vec<f32>, Vec<f32>) = vals[..3 * n].iter().copied().unzip();
            let a = rgb_image(n, 1, xa[..n].to_vec(), xa[n..2 * n].to_vec(), xa[2 * n..].to_vec());
            let b = rgb_image(n, 1, xb[..n].to_vec(), xb[n..2 * n].to_vec(), xb[2 * n..].to_vec());
            let s = diff(&a, &b).unwrap();
            let sq: Vec<f64> = xa.iter().zip(&xb).map(|(x, y)| (*x as f64 - *y as f64).powi(2)).collect();
            let mse = sq.iter().sum::<f64>() / sq.len() as f64;
            let max = sq.iter().cloned().fold(0.0, f64::max).sqrt();
            prop_assert!((s.rmse - mse.sqrt()).abs() <= 1e-12 * (1.0 + mse.sqrt()));
            prop_assert!((s.max_abs - max).abs() <= 1e-12 * (1.0 + max));
            if mse > 0.0 {
                prop_assert!((s.psnr - (-10.0 * mse.log10())).abs() < 1e-9);
            } else {
                prop_assert_eq!(s.psnr, f64::INFINITY);
            }
            // The per-pixel map agrees with the totals: mean of squares is the MSE.
            let m = abs_diff_map(&a, &b).unwrap();
            let mse_map = m.iter().map(|v| (*v as f64).powi(2)).sum::<f64>() / n as f64;
            prop_assert!((mse_map - mse).abs() <= 1e-5 * (1.0 + mse));
        }
    }
}
