//! PNG textures for `albedo = { texture = "file.png" }`.
//!
//! PNG values are taken as sRGB-encoded (what image editors write) and decoded to
//! linear reflectance; grey images give grey albedo; alpha is ignored; 8- and 16-bit,
//! palette and low-bit-depth images are expanded by the decoder. Row 0 of the image is
//! the top (`v = 1`). Reads the one file it is given.

use glam::Vec3;
use std::path::{Path, PathBuf};

/// A decoded image texture in linear RGB, row 0 at the top (`v = 1`).
#[derive(Debug, Clone)]
pub struct Texture {
    pub path: PathBuf,
    pub width: u32,
    pub height: u32,
    pub texels: Vec<Vec3>,
}

/// Largest texture accepted, in texels (a 16k × 16k image).
pub const MAX_TEXELS: u64 = 1 << 28;

/// Most texels all of a scene's textures may have together (each distinct file
/// counted once): [`MAX_TEXELS`], 3 GiB of decoded texels. Checked from each PNG's
/// header before it is decoded.
pub const MAX_SCENE_TEXELS: u64 = MAX_TEXELS;

/// Bytes of one decoded texel.
pub const TEXEL_BYTES: u64 = std::mem::size_of::<Vec3>() as u64;

/// The largest compression ratio of deflate (a 258-byte match in two 1-bit codes).
const MAX_DEFLATE_RATIO: u64 = 1032;

/// sRGB electro-optical transfer: encoded `[0, 1]` to linear.
pub fn srgb_to_linear(c: f32) -> f32 {
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

/// Decodes the PNG at `path`, the scene's other textures having `others` texels.
/// The error is a sentence without the path.
pub fn load_png(path: &Path, others: u64) -> Result<Texture, String> {
    let file = std::fs::File::open(path).map_err(|e| format!("cannot open: {e}"))?;
    let meta = file.metadata().map_err(|e| format!("cannot open: {e}"))?;
    if !meta.is_file() {
        return Err(format!(
            "cannot open: {}",
            if meta.is_dir() { "it is a directory" } else { "it is not a regular file" }
        ));
    }
    let mut decoder = png::Decoder::new(std::io::BufReader::new(file));
    decoder.set_transformations(png::Transformations::EXPAND);
    let mut reader = decoder.read_info().map_err(|e| format!("not a readable PNG: {e}"))?;
    let (w, h) = reader.info().size();
    if w == 0 || h == 0 || w as u64 * h as u64 > MAX_TEXELS {
        return Err(format!("{w} × {h} texels: textures may have at most {MAX_TEXELS} texels"));
    }
    let texels = w as u64 * h as u64;
    if texels + others > MAX_SCENE_TEXELS {
        let gib = |t: u64| (t * TEXEL_BYTES) as f64 / (1u64 << 30) as f64;
        return Err(format!(
            "{w} × {h} texels ({:.2} GiB decoded) and the scene's other textures' {others} texels ({:.2} GiB) \
             are more than the {MAX_SCENE_TEXELS} texels ({:.0} GiB) all textures of a scene may have",
            gib(texels),
            gib(others),
            gib(MAX_SCENE_TEXELS)
        ));
    }
    // A file too small to hold its image (deflate compresses at most 1032 : 1) is
    // refused before its declared size is allocated.
    let info = reader.info();
    let raw_bytes = h as u64 * (w as u64 * info.color_type.samples() as u64 * info.bit_depth as u64).div_ceil(8);
    if raw_bytes > meta.len().saturating_mul(MAX_DEFLATE_RATIO) {
        return Err(format!(
            "not a readable PNG: {w} × {h} texels need at least {} bytes of image data, the file has {}",
            raw_bytes.div_ceil(MAX_DEFLATE_RATIO),
            meta.len()
        ));
    }
    let size = reader.output_buffer_size().ok_or("image too large")?;
    let mut buf = vec![0u8; size];
    let info = reader.next_frame(&mut buf).map_err(|e| format!("not a readable PNG: {e}"))?;
    let channels = match info.color_type {
        png::ColorType::Grayscale => 1,
        png::ColorType::GrayscaleAlpha => 2,
        png::ColorType::Rgb => 3,
        png::ColorType::Rgba => 4,
        png::ColorType::Indexed => return Err("palette image was not expanded".into()),
    };
    let bytes = match info.bit_depth {
        png::BitDepth::Eight => 1,
        png::BitDepth::Sixteen => 2,
        other => return Err(format!("unsupported bit depth {other:?} after expansion")),
    };
    let lut: Vec<f32> = (0..256).map(|i| srgb_to_linear(i as f32 / 255.0)).collect();
    let sample = |row: &[u8], x: usize, c: usize| -> f32 {
        let o = (x * channels + c) * bytes;
        if bytes == 1 {
            lut[row[o] as usize]
        } else {
            srgb_to_linear(u16::from_be_bytes([row[o], row[o + 1]]) as f32 / 65535.0)
        }
    };
    let mut texels = Vec::with_capacity(w as usize * h as usize);
    for y in 0..h as usize {
        let row = &buf[y * info.line_size..(y + 1) * info.line_size];
        for x in 0..w as usize {
            texels.push(if channels < 3 {
                Vec3::splat(sample(row, x, 0))
            } else {
                Vec3::new(sample(row, x, 0), sample(row, x, 1), sample(row, x, 2))
            });
        }
    }
    Ok(Texture { path: path.to_path_buf(), width: w, height: h, texels })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn srgb_curve_endpoints() {
        assert_eq!(srgb_to_linear(0.0), 0.0);
        assert!((srgb_to_linear(1.0) - 1.0).abs() < 1e-6);
        assert!((srgb_to_linear(0.5) - 0.21404).abs() < 1e-4);
    }

    #[test]
    fn decodes_rgb_and_grey() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("t.png");
        {
            let f = std::fs::File::create(&p).unwrap();
            let mut enc = png::Encoder::new(std::io::BufWriter::new(f), 2, 1);
            enc.set_color(png::ColorType::Rgb);
            enc.set_depth(png::BitDepth::Eight);
            let mut w = enc.write_header().unwrap();
            w.write_image_data(&[255, 0, 0, 0, 255, 255]).unwrap();
        }
        let t = load_png(&p, 0).unwrap();
        assert_eq!((t.width, t.height), (2, 1));
        assert_eq!(t.texels[0], Vec3::new(1.0, 0.0, 0.0));
        assert!((t.texels[1] - Vec3::new(0.0, 1.0, 1.0)).abs().max_element() < 1e-6);

        let g = dir.path().join("g.png");
        {
            let f = std::fs::File::create(&g).unwrap();
            let mut enc = png::Encoder::new(std::io::BufWriter::new(f), 1, 2);
            enc.set_color(png::ColorType::Grayscale);
            enc.set_depth(png::BitDepth::Sixteen);
            let mut w = enc.write_header().unwrap();
            w.write_image_data(&[0xff, 0xff, 0, 0]).unwrap();
        }
        let t = load_png(&g, 0).unwrap();
        assert!((t.texels[0] - Vec3::ONE).abs().max_element() < 1e-6);
        assert_eq!(t.texels[1], Vec3::ZERO);

        let junk = dir.path().join("j.png");
        std::fs::write(&junk, b"not a png").unwrap();
        assert!(load_png(&junk, 0).is_err());
        assert!(load_png(&dir.path().join("missing.png"), 0).is_err());
        // The scene's budget counts the other textures.
        assert!(load_png(&p, MAX_SCENE_TEXELS - 2).is_ok());
        assert!(load_png(&p, MAX_SCENE_TEXELS - 1).unwrap_err().contains("all textures of a scene"));
    }
}
