//! 8-bit PNG previews of renders and colour-ramp maps of scalar channels.
//!
//! Previews: the linear `R, G, B` channels go through the sRGB transfer function
//! (IEC 61966-2-1: `12.92 c` below `0.0031308`, else `1.055 c^(1/2.4) - 0.055`), are
//! clamped to `[0, 1]` (NaN becomes 0), scaled by 255 and rounded to nearest. Alpha is
//! ignored: the preview shows the colour as rendered, premultiplied over black,
//! which is what the EXR's RGB already is. No exposure or tone mapping: values
//! above 1 clip. The file carries an `sRGB` chunk so viewers do not re-gamma it.
//!
//! Heat maps: values are scaled by the largest finite value (so the top colour is
//! the maximum), clamped to `[0, 1]` and coloured with a 9-stop approximation of
//! matplotlib's *viridis* ramp (dark purple → yellow, perceptually ordered, readable
//! by colour-blind viewers). NaN pixels are magenta. The scale is stored in a
//! `tEXt` chunk `staa:heatmap-max`.
//!
//! Both are written atomically (see `atomic.rs`).

use std::path::Path;

use super::image::Image;
use super::target::{write_one, OutputSet, Target};
use crate::{Error, Result};

/// The sRGB transfer function (linear → encoded), on `[0, 1]` after clamping;
/// NaN maps to 0.
pub fn linear_to_srgb(c: f32) -> f32 {
    let c = if c.is_nan() { 0.0 } else { c.clamp(0.0, 1.0) };
    if c <= 0.003_130_8 {
        12.92 * c
    } else {
        1.055 * c.powf(1.0 / 2.4) - 0.055
    }
}

/// [`linear_to_srgb`] as an 8-bit value, rounded to nearest.
pub fn linear_to_srgb8(c: f32) -> u8 {
    (linear_to_srgb(c) * 255.0 + 0.5).floor().clamp(0.0, 255.0) as u8
}

/// Writes an 8-bit sRGB preview of the `R, G, B` channels of `image` (alpha
/// ignored; see the module documentation).
///
/// Errors: [`Error::Invalid`] if a colour channel is missing, [`Error::Write`] on
/// I/O failure, [`Error::Internal`] for an image that breaks [`Image::validate`].
pub fn write_png_preview(path: &Path, image: &Image) -> Result<()> {
    let png = preview_rgb8(image)?;
    write_one(path, |w| png.encode(path, w))
}

/// Writes `values` (row-major, `width * height`, row 0 at the top) as a colour-ramp
/// PNG, scaled by the largest finite value (see the module documentation). Meant for
/// sample-count maps and [`super::abs_diff_map`].
pub fn write_heatmap_png(path: &Path, values: &[f32], width: usize, height: usize) -> Result<()> {
    let png = heatmap_rgb8(values, width, height)?;
    write_one(path, |w| png.encode(path, w))
}

impl OutputSet {
    /// Stages the preview of `image` at `target` (see [`write_png_preview`]).
    pub fn stage_png_preview(&mut self, target: &Target, image: &Image) -> Result<()> {
        let png = preview_rgb8(image)?;
        let shown = target.shown().to_path_buf();
        self.stage(target, |w| png.encode(&shown, w))
    }

    /// Stages a heat map at `target` (see [`write_heatmap_png`]).
    pub fn stage_heatmap_png(&mut self, target: &Target, values: &[f32], width: usize, height: usize) -> Result<()> {
        let png = heatmap_rgb8(values, width, height)?;
        let shown = target.shown().to_path_buf();
        self.stage(target, |w| png.encode(&shown, w))
    }
}

fn preview_rgb8(image: &Image) -> Result<Rgb8> {
    image.validate()?;
    let get = |name: &str| {
        image.channel(name).ok_or_else(|| {
            Error::invalid(format!(
                "cannot write a preview: the image has no `{name}` channel"
            ))
        })
    };
    let (r, g, b) = (get("R")?, get("G")?, get("B")?);
    let mut rgb = Vec::with_capacity(3 * image.pixel_count());
    for i in 0..image.pixel_count() {
        rgb.extend_from_slice(&[
            linear_to_srgb8(r[i]),
            linear_to_srgb8(g[i]),
            linear_to_srgb8(b[i]),
        ]);
    }
    Rgb8::new(image.width, image.height, rgb, Vec::new())
}

/// The viridis ramp, 9 stops at `t = 0, 1/8, ..., 1`, in sRGB 8-bit.
const VIRIDIS: [[f32; 3]; 9] = [
    [68.0, 1.0, 84.0],
    [71.0, 44.0, 122.0],
    [59.0, 81.0, 139.0],
    [44.0, 113.0, 142.0],
    [33.0, 144.0, 141.0],
    [39.0, 173.0, 129.0],
    [92.0, 200.0, 99.0],
    [170.0, 220.0, 50.0],
    [253.0, 231.0, 37.0],
];

/// The colour of `t` on the heat-map ramp: `t` is clamped to `[0, 1]`; NaN is magenta.
pub fn heatmap_colour(t: f32) -> [u8; 3] {
    if t.is_nan() {
        return [255, 0, 255];
    }
    let x = t.clamp(0.0, 1.0) * (VIRIDIS.len() - 1) as f32;
    let i = (x.floor() as usize).min(VIRIDIS.len() - 2);
    let f = x - i as f32;
    let (a, b) = (VIRIDIS[i], VIRIDIS[i + 1]);
    [0, 1, 2].map(|k| (a[k] + (b[k] - a[k]) * f + 0.5).floor().clamp(0.0, 255.0) as u8)
}

fn heatmap_rgb8(values: &[f32], width: usize, height: usize) -> Result<Rgb8> {
    if width.checked_mul(height) != Some(values.len()) {
        return Err(Error::Internal(format!(
            "heat map of {}x{} pixels given {} values",
            width,
            height,
            values.len()
        )));
    }
    let max = values
        .iter()
        .copied()
        .filter(|v| v.is_finite())
        .fold(0.0f32, f32::max);
    let scale = if max > 0.0 { 1.0 / max } else { 0.0 };
    let mut rgb = Vec::with_capacity(3 * values.len());
    for &v in values {
        let t = if v.is_nan() {
            f32::NAN
        } else if v == f32::INFINITY {
            1.0
        } else {
            v * scale
        };
        rgb.extend_from_slice(&heatmap_colour(t));
    }
    Rgb8::new(width, height, rgb, vec![("staa:heatmap-max", format!("{max}"))])
}

/// An 8-bit RGB PNG ready to encode.
struct Rgb8 {
    width: u32,
    height: u32,
    rgb: Vec<u8>,
    text: Vec<(&'static str, String)>,
}

impl Rgb8 {
    fn new(width: usize, height: usize, rgb: Vec<u8>, text: Vec<(&'static str, String)>) -> Result<Rgb8> {
        let dims = (u32::try_from(width), u32::try_from(height));
        let (Ok(w), Ok(h)) = dims else {
            return Err(Error::Internal(format!(
                "{width}x{height} is too large for a PNG"
            )));
        };
        if w == 0 || h == 0 {
            return Err(Error::Internal(format!(
                "cannot write an empty {width}x{height} PNG"
            )));
        }
        Ok(Rgb8 { width: w, height: h, rgb, text })
    }

    /// Encodes into `out`; `path` names the output in messages.
    fn encode(&self, path: &Path, out: &mut dyn std::io::Write) -> Result<()> {
        let encoding_error = |e: png::EncodingError| match e {
            png::EncodingError::IoError(io) => Error::write(path, io),
            other => Error::Internal(format!("encoding {}: {other}", path.display())),
        };
        let mut enc = png::Encoder::new(out, self.width, self.height);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        enc.set_source_srgb(png::SrgbRenderingIntent::Perceptual);
        for (k, v) in &self.text {
            enc.add_text_chunk((*k).to_string(), v.clone())
                .map_err(encoding_error)?;
        }
        let mut writer = enc.write_header().map_err(encoding_error)?;
        writer.write_image_data(&self.rgb).map_err(encoding_error)?;
        writer.finish().map_err(encoding_error)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::output::atomic::tests::temp_leftovers;
    use proptest::prelude::*;

    /// The sRGB decoding function, written independently of the encoder.
    fn srgb_to_linear(s: f64) -> f64 {
        if s <= 0.04045 {
            s / 12.92
        } else {
            ((s + 0.055) / 1.055).powf(2.4)
        }
    }

    #[test]
    fn srgb_known_values() {
        assert_eq!(linear_to_srgb8(0.0), 0);
        assert_eq!(linear_to_srgb8(1.0), 255);
        assert_eq!(linear_to_srgb8(-1.0), 0);
        assert_eq!(linear_to_srgb8(7.0), 255);
        assert_eq!(linear_to_srgb8(f32::NAN), 0);
        assert_eq!(linear_to_srgb8(f32::INFINITY), 255);
        // Mid grey and 18 % grey, as tabulated for sRGB.
        assert_eq!(linear_to_srgb8(0.5), 188);
        assert_eq!(linear_to_srgb8(0.18), 118);
        assert_eq!(linear_to_srgb8(0.215_860_5), 128);
        // The linear segment and the break point (0.0031308 -> 0.04045).
        assert!((linear_to_srgb(0.001) - 0.012_92).abs() < 1e-7);
        assert!((linear_to_srgb(0.003_130_8) - 0.040_45).abs() < 1e-5);
        assert!((linear_to_srgb(0.003_130_9) - 0.040_45).abs() < 1e-5);
        assert!((linear_to_srgb(0.5) - 0.735_356_6).abs() < 1e-6);
    }

    #[test]
    fn srgb8_inverts_the_decoder_for_every_code() {
        // Decoding code v and encoding it again must give v back, for all 256 codes,
        // and the midpoint between two codes must round to the upper one.
        for v in 0..=255u8 {
            let lin = srgb_to_linear(v as f64 / 255.0) as f32;
            assert_eq!(linear_to_srgb8(lin), v, "code {v}");
        }
        for v in 0..255u8 {
            let lo = srgb_to_linear(v as f64 / 255.0);
            let hi = srgb_to_linear((v as f64 + 1.0) / 255.0);
            let inside = ((lo + hi) / 2.0) as f32;
            let got = linear_to_srgb8(inside);
            assert!(got == v || got == v + 1, "between {v} and {}: {got}", v + 1);
        }
    }

    proptest! {
        #[test]
        fn prop_srgb_monotone(a in -0.5f32..1.5, b in -0.5f32..1.5) {
            let (lo, hi) = if a <= b { (a, b) } else { (b, a) };
            prop_assert!(linear_to_srgb(lo) <= linear_to_srgb(hi));
            prop_assert!(linear_to_srgb8(lo) <= linear_to_srgb8(hi));
        }
    }

    #[test]
    fn ramp_end_points_and_nan() {
        assert_eq!(heatmap_colour(0.0), [68, 1, 84]);
        assert_eq!(heatmap_colour(1.0), [253, 231, 37]);
        assert_eq!(heatmap_colour(0.5), [33, 144, 141]);
        assert_eq!(heatmap_colour(-3.0), heatmap_colour(0.0));
        assert_eq!(heatmap_colour(9.0), heatmap_colour(1.0));
        assert_eq!(heatmap_colour(f32::NAN), [255, 0, 255]);
        // Halfway between the first two stops.
        assert_eq!(heatmap_colour(1.0 / 16.0), [70, 23, 103]);
    }

    fn decode(path: &Path) -> (png::OutputInfo, Vec<u8>, Vec<(String, String)>) {
        let dec = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).unwrap()));
        let mut reader = dec.read_info().unwrap();
        let mut buf = vec![0; reader.output_buffer_size().unwrap()];
        let info = reader.next_frame(&mut buf).unwrap();
        buf.truncate(info.buffer_size());
        let text = reader
            .info()
            .uncompressed_latin1_text
            .iter()
            .map(|t| (t.keyword.clone(), t.text.clone()))
            .collect();
        (info, buf, text)
    }

    #[test]
    fn preview_png_contents() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("prev.png");
        let mut im = Image::new(3, 2);
        im.set_channel("R", vec![0.0, 0.5, 1.0, 2.0, -1.0, f32::NAN])
            .unwrap();
        im.set_channel("G", vec![0.18; 6]).unwrap();
        im.set_channel("B", vec![1.0, 0.0, 0.0, 0.0, 0.0, 0.0])
            .unwrap();
        im.set_channel("A", vec![0.0; 6]).unwrap(); // ignored
        write_png_preview(&p, &im).unwrap();
        let (info, buf, _) = decode(&p);
        assert_eq!((info.width, info.height), (3, 2));
        assert_eq!(info.color_type, png::ColorType::Rgb);
        assert_eq!(info.bit_depth, png::BitDepth::Eight);
        #[rustfmt::skip]
        let expect = [0, 118, 255,   188, 118, 0,   255, 118, 0,
                      255, 118, 0,   0, 118, 0,     0, 118, 0];
        assert_eq!(buf, expect);
        assert!(temp_leftovers(dir.path()).is_empty());

        let mut no_g = im.clone();
        no_g.channels.retain(|c| c.name != "G");
        assert!(matches!(
            write_png_preview(&dir.path().join("x.png"), &no_g),
            Err(Error::Invalid { .. })
        ));
        assert!(matches!(
            write_png_preview(&dir.path().join("no/dir.png"), &im),
            Err(Error::Write { .. })
        ));
    }

    #[test]
    fn heatmap_png_contents() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("heat.png");
        let vals = [0.0, 2.0, 4.0, f32::NAN, f32::INFINITY, -1.0];
        write_heatmap_png(&p, &vals, 2, 3).unwrap();
        let (info, buf, text) = decode(&p);
        assert_eq!((info.width, info.height), (2, 3));
        let px: Vec<[u8; 3]> = buf.chunks(3).map(|c| [c[0], c[1], c[2]]).collect();
        assert_eq!(
            px,
            vec![
                heatmap_colour(0.0),
                heatmap_colour(0.5),
                heatmap_colour(1.0),
                [255, 0, 255],
                heatmap_colour(1.0),
                heatmap_colour(0.0)
            ]
        );
        assert!(
            text.contains(&("staa:heatmap-max".to_string(), "4".to_string())),
            "{text:?}"
        );

        // All zero: no division by zero, all the bottom colour.
        write_heatmap_png(&p, &[0.0; 4], 2, 2).unwrap();
        let (_, buf, _) = decode(&p);
        assert!(buf.chunks(3).all(|c| c == heatmap_colour(0.0)));

        assert!(matches!(
            write_heatmap_png(&p, &[0.0; 5], 2, 2),
            Err(Error::Internal(_))
        ));
        assert!(matches!(
            write_heatmap_png(&p, &[], 0, 0),
            Err(Error::Internal(_))
        ));
    }
}
