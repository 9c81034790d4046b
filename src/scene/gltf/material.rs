//! glTF materials as plain data (`pbrMetallicRoughness`, `KHR_materials_specular`)
//! and the decoding of their base colour images (PNG or JPEG, from a buffer view,
//! a `data:` URI or a file beside the asset).
//!
//! Base colour images are sRGB-encoded (glTF 2.0 §3.9.2): their RGB is decoded to
//! linear values here, their alpha is linear already. Factors are linear. The
//! mapping of these parameters to staa's own shading model is not made here.

use super::read::{self, Budget, Document};
use crate::error::Result;
use crate::scene::texture::{srgb_to_linear, MAX_TEXELS};
use gltf::json;
use json::validation::Checked;
use std::collections::HashMap;
use std::sync::Arc;

/// The largest compression ratio of deflate (a 258-byte match in two 1-bit codes).
const MAX_DEFLATE_RATIO: u64 = 1032;

/// How texture coordinates outside `[0, 1]` wrap (glTF sampler `wrapS` / `wrapT`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Wrap {
    Repeat,
    ClampToEdge,
    MirroredRepeat,
}

/// A decoded image: linear RGB and linear alpha per texel, row-major, row 0 the top
/// row of the image (texture coordinate `v = 0` in glTF's convention).
#[derive(Debug, Clone, PartialEq)]
pub struct Image {
    /// `image <i>` with its name or file, for messages.
    pub label: String,
    pub width: u32,
    pub height: u32,
    pub texels: Vec<[f32; 4]>,
}

/// A material's reference to a texture.
#[derive(Debug, Clone, PartialEq)]
pub struct TextureRef {
    pub image: Arc<Image>,
    /// Which `TEXCOORD_n` set of the primitive it is sampled with.
    pub texcoord: u32,
    pub wrap_s: Wrap,
    pub wrap_t: Wrap,
    /// The sampler's `magFilter` is `NEAREST` (otherwise, or without a sampler,
    /// staa filters bilinearly).
    pub nearest: bool,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AlphaMode {
    Opaque,
    Mask,
    Blend,
}

/// `KHR_materials_specular`: the strength and colour of the dielectric specular
/// reflection. Without the extension both are 1 (the specification's defaults);
/// `factor = 0` means no specular lobe.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Specular {
    pub factor: f64,
    pub color: [f64; 3],
}

/// A glTF material, as stored (glTF 2.0 §3.9, defaults applied).
#[derive(Debug, Clone, PartialEq)]
pub struct Material {
    pub name: Option<String>,
    /// Linear RGBA multiplier of the base colour (default 1).
    pub base_color_factor: [f64; 4],
    pub base_color_texture: Option<TextureRef>,
    /// Default 1.
    pub metallic: f64,
    /// Default 1.
    pub roughness: f64,
    /// Whether a `metallicRoughnessTexture` is given (it is not decoded: staa
    /// takes the factors).
    pub has_metallic_roughness_texture: bool,
    pub specular: Specular,
    /// Whether the material has the `KHR_materials_specular` extension.
    pub has_specular_extension: bool,
    pub emissive_factor: [f64; 3],
    pub double_sided: bool,
    pub alpha_mode: AlphaMode,
    pub alpha_cutoff: f64,
}

impl Material {
    /// The material of a primitive without one (glTF 2.0 §3.9.6).
    pub fn gltf_default() -> Material {
        Material {
            name: None,
            base_color_factor: [1.0; 4],
            base_color_texture: None,
            metallic: 1.0,
            roughness: 1.0,
            has_metallic_roughness_texture: false,
            specular: Specular { factor: 1.0, color: [1.0; 3] },
            has_specular_extension: false,
            emissive_factor: [0.0; 3],
            double_sided: false,
            alpha_mode: AlphaMode::Opaque,
            alpha_cutoff: 0.5,
        }
    }
}

fn wrap(w: &Checked<json::texture::WrappingMode>) -> Wrap {
    match w {
        Checked::Valid(json::texture::WrappingMode::ClampToEdge) => Wrap::ClampToEdge,
        Checked::Valid(json::texture::WrappingMode::MirroredRepeat) => Wrap::MirroredRepeat,
        _ => Wrap::Repeat,
    }
}

/// Every material of the document, with its base colour image decoded.
pub(super) fn materials(doc: &Document, budget: &mut Budget) -> Result<Vec<Material>> {
    let mut images: HashMap<usize, Arc<Image>> = HashMap::new();
    let mut out = Vec::with_capacity(doc.root.materials.len());
    for (i, m) in doc.root.materials.iter().enumerate() {
        let label = match &m.name {
            Some(n) => format!("material {i} (`{n}`)"),
            None => format!("material {i}"),
        };
        let finite = |name: &str, v: &[f32]| -> Result<Vec<f64>> {
            if v.iter().any(|x| !x.is_finite() || *x < 0.0) {
                return Err(doc.bad(format!("{label}: `{name}` must be finite and not negative, found {v:?}")));
            }
            Ok(v.iter().map(|&x| x as f64).collect())
        };
        let pbr = &m.pbr_metallic_roughness;
        let bc = finite("baseColorFactor", &pbr.base_color_factor.0)?;
        let metallic = finite("metallicFactor", &[pbr.metallic_factor.0])?[0];
        let roughness = finite("roughnessFactor", &[pbr.roughness_factor.0])?[0];
        let emissive = finite("emissiveFactor", &m.emissive_factor.0)?;
        let alpha_cutoff = finite("alphaCutoff", &[m.alpha_cutoff.map_or(0.5, |c| c.0)])?[0];
        let base_color_texture = match &pbr.base_color_texture {
            None => None,
            Some(info) => {
                let t = info.index.value();
                let tex = doc
                    .root
                    .textures
                    .get(t)
                    .ok_or_else(|| doc.bad(format!("{label}: texture {t} does not exist")))?;
                let src = tex.source.value();
                let image = match images.get(&src) {
                    Some(img) => img.clone(),
                    None => {
                        let img = Arc::new(image(doc, src, budget, &label)?);
                        images.insert(src, img.clone());
                        img
                    }
                };
                let sampler = tex.sampler.and_then(|s| doc.root.samplers.get(s.value()));
                Some(TextureRef {
                    image,
                    texcoord: info.tex_coord,
                    wrap_s: sampler.map_or(Wrap::Repeat, |s| wrap(&s.wrap_s)),
                    wrap_t: sampler.map_or(Wrap::Repeat, |s| wrap(&s.wrap_t)),
                    nearest: sampler.is_some_and(|s| {
                        matches!(s.mag_filter, Some(Checked::Valid(json::texture::MagFilter::Nearest)))
                    }),
                })
            }
        };
        let spec_ext = m.extensions.as_ref().and_then(|e| e.specular.as_ref());
        let specular = match spec_ext {
            Some(s) => {
                let f = finite("KHR_materials_specular.specularFactor", &[s.specular_factor.0])?[0];
                let c = finite("KHR_materials_specular.specularColorFactor", &s.specular_color_factor.0)?;
                Specular { factor: f, color: [c[0], c[1], c[2]] }
            }
            None => Specular { factor: 1.0, color: [1.0; 3] },
        };
        out.push(Material {
            name: m.name.clone(),
            base_color_factor: [bc[0], bc[1], bc[2], bc[3]],
            base_color_texture,
            metallic,
            roughness,
            has_metallic_roughness_texture: pbr.metallic_roughness_texture.is_some(),
            specular,
            has_specular_extension: spec_ext.is_some(),
            emissive_factor: [emissive[0], emissive[1], emissive[2]],
            double_sided: m.double_sided,
            alpha_mode: match m.alpha_mode {
                Checked::Valid(json::material::AlphaMode::Mask) => AlphaMode::Mask,
                Checked::Valid(json::material::AlphaMode::Blend) => AlphaMode::Blend,
                _ => AlphaMode::Opaque,
            },
            alpha_cutoff,
        });
    }
    Ok(out)
}

/// Reads and decodes image `index` (used by `user`, for messages).
fn image(doc: &Document, index: usize, budget: &mut Budget, user: &str) -> Result<Image> {
    let img = doc.root.images.get(index).ok_or_else(|| doc.bad(format!("{user}: image {index} does not exist")))?;
    let label = match (&img.name, &img.uri) {
        (Some(n), _) => format!("image {index} (`{n}`)"),
        (None, Some(u)) => format!("image {index} (`{}`)", read::short_uri(u)),
        (None, None) => format!("image {index}"),
    };
    let what = || format!("{user}: {label}");
    let bytes: std::borrow::Cow<[u8]> = match (&img.buffer_view, &img.uri) {
        (Some(v), _) => {
            let view = doc
                .root
                .buffer_views
                .get(v.value())
                .ok_or_else(|| doc.bad(format!("{}: buffer view {} does not exist", what(), v.value())))?;
            let b = view.buffer.value();
            let buffer = doc.buffers.get(b).map(Vec::as_slice).unwrap_or(&[]);
            let start = view.byte_offset.map_or(0, |o| o.0);
            let end = start.checked_add(view.byte_length.0).filter(|&e| e <= buffer.len() as u64).ok_or_else(|| {
                doc.bad(format!("{}: buffer view {} lies outside buffer {b} ({} bytes)", what(), v.value(), buffer.len()))
            })?;
            std::borrow::Cow::Borrowed(&buffer[start as usize..end as usize])
        }
        (None, Some(uri)) => std::borrow::Cow::Owned(read::read_uri(doc, uri, None, budget, &what)?),
        (None, None) => return Err(doc.bad(format!("{}: neither `uri` nor `bufferView`", what()))),
    };
    decode(&bytes, label.clone(), budget).map_err(|m| {
        if m.starts_with("unsupported") {
            doc.unsupported(format!("{}: {m}", what()))
        } else {
            doc.bad(format!("{}: {m}", what()))
        }
    })
}

/// Decodes PNG or JPEG bytes (told apart by their signature) to linear texels.
fn decode(bytes: &[u8], label: String, budget: &mut Budget) -> std::result::Result<Image, String> {
    let lut: Vec<f32> = (0..256).map(|i| srgb_to_linear(i as f32 / 255.0)).collect();
    let check_size = |w: u32, h: u32, budget: &mut Budget| -> std::result::Result<(), String> {
        let n = w as u64 * h as u64;
        if w == 0 || h == 0 || n > MAX_TEXELS {
            return Err(format!("{w} × {h} texels: images may have at most {MAX_TEXELS} texels"));
        }
        budget.take(n * 16, &|| format!("{w} × {h} texels"))
    };
    if bytes.starts_with(b"\x89PNG\r\n\x1a\n") {
        let mut decoder = png::Decoder::new(std::io::Cursor::new(bytes));
        decoder.set_transformations(png::Transformations::EXPAND);
        let mut reader = decoder.read_info().map_err(|e| format!("not a readable PNG: {e}"))?;
        let (w, h) = reader.info().size();
        check_size(w, h, budget)?;
        let info = reader.info();
        let raw = h as u64 * (w as u64 * info.color_type.samples() as u64 * info.bit_depth as u64).div_ceil(8);
        if raw > (bytes.len() as u64).saturating_mul(MAX_DEFLATE_RATIO) {
            return Err(format!(
                "not a readable PNG: {w} × {h} texels need at least {} bytes of image data, it has {}",
                raw.div_ceil(MAX_DEFLATE_RATIO),
                bytes.len()
            ));
        }
        let size = reader.output_buffer_size().ok_or("image too large")?;
        budget.take(size as u64, &|| "the decoded PNG".to_string())?;
        let mut buf = vec![0u8; size];
        let frame = reader.next_frame(&mut buf).map_err(|e| format!("not a readable PNG: {e}"))?;
        let channels = match frame.color_type {
            png::ColorType::Grayscale => 1,
            png::ColorType::GrayscaleAlpha => 2,
            png::ColorType::Rgb => 3,
            png::ColorType::Rgba => 4,
            png::ColorType::Indexed => return Err("palette image was not expanded".into()),
        };
        let sixteen = match frame.bit_depth {
            png::BitDepth::Eight => false,
            png::BitDepth::Sixteen => true,
            other => return Err(format!("bit depth {other:?} after expansion")),
        };
        let value = |row: &[u8], i: usize| -> f32 {
            if sixteen {
                u16::from_be_bytes([row[2 * i], row[2 * i + 1]]) as f32 / 65535.0
            } else {
                row[i] as f32 / 255.0
            }
        };
        let colour = |row: &[u8], i: usize| -> f32 {
            if sixteen {
                srgb_to_linear(value(row, i))
            } else {
                lut[row[i] as usize]
            }
        };
        let mut texels = Vec::with_capacity(w as usize * h as usize);
        for y in 0..h as usize {
            let row = &buf[y * frame.line_size..(y + 1) * frame.line_size];
            for x in 0..w as usize {
                let o = x * channels;
                texels.push(match channels {
                    1 => [colour(row, o), colour(row, o), colour(row, o), 1.0],
                    2 => [colour(row, o), colour(row, o), colour(row, o), value(row, o + 1)],
                    3 => [colour(row, o), colour(row, o + 1), colour(row, o + 2), 1.0],
                    _ => [colour(row, o), colour(row, o + 1), colour(row, o + 2), value(row, o + 3)],
                });
            }
        }
        return Ok(Image { label, width: w, height: h, texels });
    }
    if bytes.starts_with(&[0xFF, 0xD8, 0xFF]) {
        let mut decoder = jpeg_decoder::Decoder::new(std::io::Cursor::new(bytes));
        decoder.read_info().map_err(|e| format!("not a readable JPEG: {e}"))?;
        let info = decoder.info().ok_or("not a readable JPEG: no image information")?;
        let (w, h) = (info.width as u32, info.height as u32);
        check_size(w, h, budget)?;
        let channels = match info.pixel_format {
            jpeg_decoder::PixelFormat::L8 => 1,
            jpeg_decoder::PixelFormat::RGB24 => 3,
            other => return Err(format!("unsupported JPEG pixel format {other:?} (staa reads grey and RGB)")),
        };
        budget.take(w as u64 * h as u64 * channels as u64, &|| "the decoded JPEG".to_string())?;
        let pixels = decoder.decode().map_err(|e| format!("not a readable JPEG: {e}"))?;
        if pixels.len() < w as usize * h as usize * channels {
            return Err("not a readable JPEG: fewer pixels than its size".into());
        }
        let texels = pixels
            .chunks_exact(channels)
            .take(w as usize * h as usize)
            .map(|p| {
                if channels == 1 {
                    let g = lut[p[0] as usize];
                    [g, g, g, 1.0]
                } else {
                    [lut[p[0] as usize], lut[p[1] as usize], lut[p[2] as usize], 1.0]
                }
            })
            .collect();
        return Ok(Image { label, width: w, height: h, texels });
    }
    Err("unsupported image format (staa reads PNG and JPEG images)".into())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn png_bytes(w: u32, h: u32, color: png::ColorType, depth: png::BitDepth, data: &[u8]) -> Vec<u8> {
        let mut out = Vec::new();
        {
            let mut enc = png::Encoder::new(&mut out, w, h);
            enc.set_color(color);
            enc.set_depth(depth);
            let mut wr = enc.write_header().unwrap();
            wr.write_image_data(data).unwrap();
        }
        out
    }

    #[test]
    fn png_rgba_decodes_srgb_colour_and_linear_alpha() {
        let bytes = png_bytes(2, 1, png::ColorType::Rgba, png::BitDepth::Eight, &[255, 128, 0, 128, 0, 0, 255, 255]);
        let img = decode(&bytes, "t".into(), &mut Budget::new()).unwrap();
        assert_eq!((img.width, img.height), (2, 1));
        let t = img.texels[0];
        assert_eq!(t[0], 1.0);
        assert!((t[1] - srgb_to_linear(128.0 / 255.0)).abs() < 1e-7);
        assert!((t[1] - 0.2158605).abs() < 1e-6);
        assert_eq!(t[2], 0.0);
        assert!((t[3] - 128.0 / 255.0).abs() < 1e-7, "alpha is linear");
        assert_eq!(img.texels[1], [0.0, 0.0, 1.0, 1.0]);

        let grey = png_bytes(1, 2, png::ColorType::Grayscale, png::BitDepth::Sixteen, &[0xff, 0xff, 0, 0]);
        let img = decode(&grey, "g".into(), &mut Budget::new()).unwrap();
        assert!((img.texels[0][0] - 1.0).abs() < 1e-6 && img.texels[1] == [0.0, 0.0, 0.0, 1.0]);
    }

    #[test]
    fn bad_images_are_errors() {
        assert!(decode(b"GIF89a....", "x".into(), &mut Budget::new()).unwrap_err().starts_with("unsupported"));
        assert!(decode(b"\x89PNG\r\n\x1a\nxxxx", "x".into(), &mut Budget::new()).is_err());
        assert!(decode(&[0xFF, 0xD8, 0xFF, 0xE0, 0, 0], "x".into(), &mut Budget::new()).is_err());
        // A PNG that declares more texels than its bytes can hold is refused before
        // its size is allocated.
        let mut big = png_bytes(1, 1, png::ColorType::Rgb, png::BitDepth::Eight, &[1, 2, 3]);
        // IHDR width and height live at bytes 16..24; the CRC then fails, but the
        // size check comes first or the decoder refuses: either way an error.
        big[16..20].copy_from_slice(&16000u32.to_be_bytes());
        big[20..24].copy_from_slice(&16000u32.to_be_bytes());
        assert!(decode(&big, "x".into(), &mut Budget::new()).is_err());
    }
}
