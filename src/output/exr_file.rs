//! OpenEXR writing and reading through the `exr` crate.
//!
//! What staa writes, and why:
//!
//! * **One part, one unnamed layer, dotted channel names** (`R,G,B,A,Z`, `motion.X`,
//!   `samples.shading`, ...). This is the classic layout every compositor reads; the
//!   `exr` crate would turn *named* layers into a multi-part file, which tools built
//!   on OpenEXR 1.x cannot open and many others show only the first part of.
//! * **Scan lines, increasing line order.** The crate's default encoding writes 64×64
//!   tiles in unspecified order; scan lines in increasing order stream well and are
//!   the most widely supported block layout.
//! * **All channels `FLOAT` (32-bit)**: depth, motion and sample counts need it, and
//!   the bits written are the bits read back (including `inf`, which `Z` uses for the
//!   background, and NaN payloads).
//! * **ZIP compression (16 scan lines per block)**, lossless. Chosen over PIZ because
//!   every OpenEXR reader implements it (small readers and viewers often lack PIZ's
//!   wavelet/Huffman code), and it did better on what staa writes. Measured with the
//!   `exr` crate (release build, shared 2-core machine) on a 640×480 render-like
//!   frame (9 channels: noisy RGB on a disc, flat background, `Z = inf` outside,
//!   constant motion, integer sample counts; 11.1 MB raw): ZIP 1.05 MB, written in
//!   167 ms and read in 44 ms; PIZ 1.45 MB, 249 ms and 104 ms. PIZ won only on RGB
//!   that is noise everywhere, by 5 % (3.37 vs 3.53 MB of 3.69 MB raw).
//! * **Data and display window** from [`Image::origin`] and [`Image::display`]: a
//!   full frame has both at `(0, 0)` and equal; a crop's data window is the crop
//!   rectangle and its display window the full frame, the standard way for
//!   compositors (and `staa merge`) to know where a crop's pixels go.
//! * **Header attributes** from [`Image::attributes`] (`Text` as UTF-8 bytes, `F32`,
//!   `F64`, `I32`), plus the standard `software` attribute (`staa <version>`). Names
//!   that OpenEXR reserves for standard attributes (`owner`, `comments`, ...) are
//!   refused so an attribute never changes meaning on the way through.

use std::path::Path;

use ::exr::meta::attribute::Text as ExrText;
use ::exr::meta::header::standard_names;
use ::exr::prelude::{
    AnyChannel, AnyChannels, AttributeValue, Blocks, Compression, Encoding, FlatSamples,
    Image as ExrImage, ImageAttributes, IntegerBounds, Layer, LayerAttributes, LineOrder,
    ReadChannels, ReadLayers, SmallVec, Vec2, WritableImage,
};

use super::atomic::WriteSeek;
use super::image::{AttrValue, Channel, Image, Window};
use super::target::{write_one, OutputSet, Target};
use crate::scene::settings::{frame_bytes, MAX_FRAME_BYTES, MAX_PIXELS, MAX_RESOLUTION};
use crate::{Error, Result};

/// The encoding every staa EXR uses (see the module documentation).
const ENCODING: Encoding = Encoding {
    compression: Compression::ZIP16,
    blocks: Blocks::ScanLines,
    line_order: LineOrder::Increasing,
};

fn text(s: &str) -> ExrText {
    // OpenEXR strings are byte strings; store UTF-8 so any Rust string survives.
    ExrText::from_bytes_unchecked(SmallVec::from_slice(s.as_bytes()))
}

fn untext(t: &ExrText) -> String {
    String::from_utf8_lossy(t.as_slice()).into_owned()
}

/// Writes `image` as a single-part scan-line OpenEXR file (see the module
/// documentation for the exact layout), atomically: on any error no file, or the
/// previous file, is left at `path`. What `path` may be (a symlink is followed, a
/// character device or FIFO written through) is `target.rs`'s rule.
///
/// Errors: [`Error::Write`] for I/O failures and paths that cannot be an output,
/// [`Error::Internal`] for an image that breaks [`Image::validate`], a reserved
/// attribute name, or an encoder failure.
pub fn write_exr(path: &Path, image: &Image) -> Result<()> {
    write_one(path, |w| encode_exr(image.clone(), path, w))
}

impl OutputSet {
    /// Stages `image` as an OpenEXR file at `target` (see [`write_exr`]). The
    /// image is consumed: its channels become the encoder's without a copy (the
    /// pixels are in memory once while the file is written).
    pub fn stage_exr(&mut self, target: &Target, image: Image) -> Result<()> {
        let shown = target.shown().to_path_buf();
        self.stage(target, |w| encode_exr(image, &shown, w))
    }
}

/// Encodes `image` into `w`; `path` names the output in messages. The channels
/// move into the encoder (no copy of the pixels).
fn encode_exr(image: Image, path: &Path, w: &mut dyn WriteSeek) -> Result<()> {
    image.validate()?;
    if image.channels.is_empty() {
        return Err(Error::Internal(format!(
            "cannot write {}: the image has no channels",
            path.display()
        )));
    }

    let mut attributes = LayerAttributes {
        software_name: Some(text(&format!("staa {}", env!("CARGO_PKG_VERSION")))),
        layer_position: Vec2(image.origin.0, image.origin.1),
        ..LayerAttributes::default()
    };
    for (name, value) in &image.attributes {
        if standard_names::ALL.contains(&name.as_bytes()) {
            return Err(Error::Internal(format!(
                "attribute name `{name}` is reserved by OpenEXR for a standard attribute"
            )));
        }
        let value = match value {
            AttrValue::Text(s) => AttributeValue::Text(text(s)),
            AttrValue::F32(v) => AttributeValue::F32(*v),
            AttrValue::F64(v) => AttributeValue::F64(*v),
            AttrValue::I32(v) => AttributeValue::I32(*v),
        };
        attributes.other.insert(text(name), value);
    }

    let display = image.display_window();
    let (width, height) = (image.width, image.height);
    let channels: SmallVec<[AnyChannel<FlatSamples>; 4]> = image
        .channels
        .into_iter()
        .map(|c| AnyChannel::new(text(&c.name), FlatSamples::F32(c.data)))
        .collect();
    // `sort` orders channels by name, as the file format requires.
    let layer = Layer::new(
        Vec2(width, height),
        attributes,
        ENCODING,
        AnyChannels::sort(channels),
    );
    // For a full frame this is what `ExrImage::from_layer` does: the display window
    // is the data window.
    let exr_image = ExrImage::new(
        ImageAttributes::new(IntegerBounds::new(
            Vec2(display.x, display.y),
            Vec2(display.width, display.height),
        )),
        layer,
    );

    exr_image.write().to_buffered(w).map_err(|e| match e {
        ::exr::error::Error::Io(io) => Error::write(path, io),
        other => Error::Internal(format!("encoding {}: {other}", path.display())),
    })
}

/// Reads a single-part, flat (not deep) OpenEXR file, scan-line or tiled, with
/// `HALF`, `FLOAT` or `UINT` channels, into `f32` channels.
///
/// * Channels come back in file order, which OpenEXR sorts by name.
/// * `HALF` converts exactly; `UINT` converts with `as f32` (exact below 2^24).
/// * Of a mip- or rip-mapped file the full-resolution level is read.
/// * The pixels are the data window: [`Image::origin`] is its minimum corner and
///   [`Image::display`] the display window, `None` when the two are equal.
/// * Attributes: the custom (non-standard) header attributes of type string, float,
///   double and int, sorted by name. Other attribute types are skipped.
///
/// * Size: the header is read first, and an image larger than `staa render` may
///   write (see [`check_size`]) is refused before any pixel memory is allocated.
///
/// Errors: [`Error::Io`] when the file cannot be opened or read,
/// [`Error::Invalid`] naming the file when it is not a valid OpenEXR file or is
/// too large, [`Error::NotSupported`] for multi-part, deep or subsampled files.
pub fn read_exr(path: &Path) -> Result<Image> {
    let meta = ::exr::meta::MetaData::read_from_file(path, false).map_err(|e| read_error(path, e))?;
    check_size(path, &meta)?;
    let exr_image = ::exr::prelude::read()
        .no_deep_data()
        .largest_resolution_level()
        .all_channels()
        .all_layers()
        .all_attributes()
        .from_file(path)
        .map_err(|e| read_error(path, e))?;

    let layers = exr_image.layer_data;
    if layers.len() != 1 {
        return Err(Error::NotSupported(format!(
            "{}: a multi-part OpenEXR file with {} parts; staa reads single-part files",
            path.display(),
            layers.len()
        )));
    }
    let layer = layers
        .into_iter()
        .next()
        .ok_or_else(|| Error::invalid_at(path, None, "the OpenEXR file has no image part"))?;

    let (width, height) = (layer.size.0, layer.size.1);
    let mut image = Image::new(width, height);
    let position = layer.attributes.layer_position;
    image.origin = (position.0, position.1);
    let dw = exr_image.attributes.display_window;
    let display = Window::new(dw.position.0, dw.position.1, dw.size.0, dw.size.1);
    if display != image.data_window() {
        image.display = Some(display);
    }
    for c in layer.channel_data.list {
        let name = untext(&c.name);
        if c.sampling != Vec2(1, 1) {
            return Err(Error::NotSupported(format!(
                "{}: channel `{name}` is subsampled ({}x{})",
                path.display(),
                c.sampling.0,
                c.sampling.1
            )));
        }
        let data: Vec<f32> = match c.sample_data {
            FlatSamples::F32(v) => v,
            FlatSamples::F16(v) => v.into_iter().map(half_to_f32).collect(),
            FlatSamples::U32(v) => v.into_iter().map(|u| u as f32).collect(),
        };
        if data.len() != image.pixel_count() {
            return Err(Error::invalid_at(
                path,
                None,
                format!(
                    "channel `{name}` has {} samples for {width}x{height} pixels",
                    data.len()
                ),
            ));
        }
        image.channels.push(Channel { name, data });
    }

    let mut attributes: Vec<(String, AttrValue)> = layer
        .attributes
        .other
        .iter()
        .chain(exr_image.attributes.other.iter())
        .filter_map(|(name, value)| {
            let v = match value {
                AttributeValue::Text(t) => AttrValue::Text(untext(t)),
                AttributeValue::F32(v) => AttrValue::F32(*v),
                AttributeValue::F64(v) => AttrValue::F64(*v),
                AttributeValue::I32(v) => AttrValue::I32(*v),
                _ => return None,
            };
            Some((untext(name), v))
        })
        .collect();
    attributes.sort_by(|a, b| a.0.cmp(&b.0));
    image.attributes = attributes;
    Ok(image)
}

/// Refuses a header whose data or display window exceeds `staa render`'s limits
/// ([`MAX_RESOLUTION`] per side, [`MAX_PIXELS`] in all) or whose channels would
/// take more memory than a render's frame may ([`MAX_FRAME_BYTES`], by
/// [`frame_bytes`]): a crafted header must not make `merge` or `diff` allocate
/// what it claims.
fn check_size(path: &Path, meta: &::exr::meta::MetaData) -> Result<()> {
    for h in meta.headers.iter() {
        let dw = h.shared_attributes.display_window;
        for (what, w, hh) in [("data window", h.layer_size.0, h.layer_size.1), ("display window", dw.size.0, dw.size.1)] {
            let (w, hh) = (w as u64, hh as u64);
            if w > MAX_RESOLUTION as u64 || hh > MAX_RESOLUTION as u64 || w * hh > MAX_PIXELS {
                return Err(Error::invalid_at(
                    path,
                    None,
                    format!(
                        "its {what} is {w} × {hh} pixels; staa reads images of at most {MAX_RESOLUTION} pixels per \
                         side and {MAX_PIXELS} pixels in all (the limits of staa render)"
                    ),
                ));
            }
        }
        let (w, hh) = (h.layer_size.0 as u64, h.layer_size.1 as u64);
        let channels = h.channels.list.len() as u64;
        let bytes = frame_bytes(w * hh, channels, false, false);
        if bytes > MAX_FRAME_BYTES {
            let gib = |b: u64| b as f64 / (1u64 << 30) as f64;
            return Err(Error::invalid_at(
                path,
                None,
                format!(
                    "its {channels} channels of {w} × {hh} pixels would take {:.1} GiB; staa reads images of at most \
                     {:.0} GiB of pixels (the frame memory budget, one of the limits of staa render)",
                    gib(bytes),
                    gib(MAX_FRAME_BYTES)
                ),
            ));
        }
    }
    Ok(())
}

/// HALF to FLOAT as the OpenEXR library converts: exact for numbers; a NaN keeps
/// its sign and payload bits *and* its signalling/quiet state. (`half::f16::to_f32`
/// uses the CPU's F16C conversion where available, which quiets signalling NaNs, so
/// its bits would differ from what compositors read.)
fn half_to_f32(h: ::exr::prelude::f16) -> f32 {
    let b = h.to_bits() as u32;
    if b & 0x7c00 == 0x7c00 && b & 0x03ff != 0 {
        f32::from_bits(((b & 0x8000) << 16) | 0x7f80_0000 | ((b & 0x03ff) << 13))
    } else {
        h.to_f32()
    }
}

fn read_error(path: &Path, e: ::exr::error::Error) -> Error {
    use ::exr::error::Error as E;
    match e {
        E::Io(io) => Error::io(path, io),
        E::Invalid(m) => Error::invalid_at(path, None, format!("not a valid OpenEXR file: {m}")),
        E::NotSupported(m) => Error::NotSupported(format!("{}: {m}", path.display())),
        E::Aborted => Error::Aborted(format!("reading {}", path.display())),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::output::atomic::tests::temp_leftovers;
    use ::exr::block::chunk::CompressedBlock;
    use ::exr::meta::attribute::SampleType;
    use ::exr::meta::BlockDescription;
    use ::exr::prelude::f16;
    use proptest::prelude::*;
    use std::fs;

    /// A test image with the channels a real render has, and awkward values.
    pub(crate) fn sample_image(width: usize, height: usize, seed: u32) -> Image {
        let mut im = Image::new(width, height);
        let n = width * height;
        let mut state = seed.wrapping_mul(2_654_435_761).wrapping_add(1);
        let mut next = move || {
            // xorshift32: deterministic, any bit pattern is possible.
            state ^= state << 13;
            state ^= state >> 17;
            state ^= state << 5;
            state
        };
        for name in [
            "R", "G", "B", "A", "Z", "motion.X", "motion.Y", "id", "coverage",
        ] {
            let data = (0..n)
                .map(|i| match (name, i % 7) {
                    ("Z", 0) => f32::INFINITY,
                    (_, 1) => f32::from_bits(next()), // any bits: NaNs, denormals, inf
                    (_, 2) => -0.0,
                    _ => (next() as f32 / u32::MAX as f32) * 4.0 - 1.0,
                })
                .collect();
            im.set_channel(name, data).unwrap();
        }
        im.set_attribute("staa.method", AttrValue::Text("analytic — ünïcode".into()));
        im.set_attribute("staa.spp", AttrValue::I32(16));
        im.set_attribute("staa.seed", AttrValue::I32(-7));
        im.set_attribute("staa.shutter", AttrValue::F32(0.5));
        im.set_attribute("staa.renderSeconds", AttrValue::F64(12.345_678_901_234));
        im.set_attribute("staa.emptyText", AttrValue::Text(String::new()));
        im
    }

    /// Bit-exact comparison; channel order may differ (the file sorts by name).
    pub(crate) fn assert_same_bits(a: &Image, b: &Image) {
        assert_eq!((a.width, a.height), (b.width, b.height));
        let mut an: Vec<&str> = a.channel_names().collect();
        let mut bn: Vec<&str> = b.channel_names().collect();
        an.sort_unstable();
        bn.sort_unstable();
        assert_eq!(an, bn);
        for c in &a.channels {
            let other = b.channel(&c.name).unwrap();
            for (i, (x, y)) in c.data.iter().zip(other).enumerate() {
                assert_eq!(
                    x.to_bits(),
                    y.to_bits(),
                    "channel {} value {i}: {x} vs {y}",
                    c.name
                );
            }
        }
    }

    fn sorted_attributes(im: &Image) -> Vec<(String, AttrValue)> {
        let mut v = im.attributes.clone();
        v.sort_by(|a, b| a.0.cmp(&b.0));
        v
    }

    #[test]
    fn round_trip_is_bit_exact() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("rt.exr");
        let im = sample_image(37, 23, 1);
        write_exr(&p, &im).unwrap();
        let back = read_exr(&p).unwrap();
        assert_same_bits(&im, &back);
        // F64 bits survive too (compare by bits: no NaN here, but be exact).
        assert_eq!(back.attributes, sorted_attributes(&im));
        // File order is sorted by name.
        let names: Vec<&str> = back.channel_names().collect();
        let mut sorted = names.clone();
        sorted.sort_unstable();
        assert_eq!(names, sorted);
        assert!(temp_leftovers(dir.path()).is_empty());
    }

    #[test]
    fn header_is_single_part_scanline_increasing_zip_float() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("h.exr");
        // Tall enough for several 16-line ZIP blocks, so the block order means something.
        write_exr(&p, &sample_image(5, 100, 2)).unwrap();

        let meta = ::exr::meta::MetaData::read_from_file(&p, true).unwrap();
        assert!(!meta.requirements.is_multilayer());
        assert!(!meta.requirements.has_deep_data);
        assert_eq!(meta.headers.len(), 1);
        let h = &meta.headers[0];
        assert_eq!(h.blocks, BlockDescription::ScanLines);
        assert_eq!(h.line_order, LineOrder::Increasing);
        assert_eq!(h.compression, Compression::ZIP16);
        assert!(h.own_attributes.layer_name.is_none());
        assert!(h
            .channels
            .list
            .iter()
            .all(|c| c.sample_type == SampleType::F32));
        assert_eq!(h.chunk_count, 7); // ceil(100 / 16)
        let sw = h
            .own_attributes
            .software_name
            .as_ref()
            .map(untext)
            .unwrap_or_default();
        assert!(sw.starts_with("staa "), "{sw}");

        // The blocks are physically stored top to bottom, not just labelled so.
        let reader = ::exr::block::read(fs::File::open(&p).unwrap(), true).unwrap();
        let ys: Vec<usize> = reader
            .all_chunks(true)
            .unwrap()
            .map(|c| match c.unwrap().compressed_block {
                CompressedBlock::ScanLine(b) => b.y_coordinate as usize,
                other => panic!("not a scan-line block: {other:?}"),
            })
            .collect();
        assert_eq!(ys, (0..7).map(|i| i * 16).collect::<Vec<_>>());
    }

    #[test]
    fn reads_tiled_half_files_from_other_writers() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("tiled.exr");
        let (w, h) = (70, 33); // not multiples of the tile size
        let vals: Vec<f16> = (0..w * h)
            .map(|i| f16::from_f32(i as f32 * 0.25 - 100.0))
            .collect();
        let z: Vec<f32> = (0..w * h)
            .map(|i| if i % 3 == 0 { f32::INFINITY } else { i as f32 })
            .collect();
        let chans = AnyChannels::sort(SmallVec::from_vec(vec![
            AnyChannel::new("R", FlatSamples::F16(vals.clone())),
            AnyChannel::new("Z", FlatSamples::F32(z.clone())),
            AnyChannel::new("id", FlatSamples::U32((0..(w * h) as u32).collect())),
        ]));
        let enc = Encoding {
            compression: Compression::PIZ,
            blocks: Blocks::Tiles(Vec2(16, 16)),
            line_order: LineOrder::Unspecified,
        };
        let mut attrs = LayerAttributes::default();
        attrs
            .other
            .insert(text("note"), AttributeValue::Text(text("from exr")));
        ExrImage::from_layer(Layer::new(Vec2(w, h), attrs, enc, chans))
            .write()
            .to_file(&p)
            .unwrap();

        let im = read_exr(&p).unwrap();
        assert_eq!((im.width, im.height), (w, h));
        let r = im.channel("R").unwrap();
        for (a, b) in r.iter().zip(&vals) {
            assert_eq!(a.to_bits(), b.to_f32().to_bits());
        }
        assert_eq!(im.channel("Z").unwrap(), z.as_slice());
        assert_eq!(im.channel("id").unwrap()[1234], 1234.0);
        assert_eq!(
            im.attribute("note"),
            Some(&AttrValue::Text("from exr".into()))
        );
    }

    #[test]
    fn half_conversion_is_exact_and_keeps_nan_bits() {
        for b in 0..=u16::MAX {
            let h = f16::from_bits(b);
            let f = half_to_f32(h);
            if h.is_nan() {
                // Sign, signalling/quiet bit and payload all carried over.
                assert!(f.is_nan());
                assert_eq!(f.to_bits() >> 31, (b >> 15) as u32);
                assert_eq!((f.to_bits() >> 13) & 0x3ff, (b & 0x3ff) as u32, "{b:#06x}");
                assert_eq!(f.to_bits() & 0x1fff, 0);
            } else {
                // Numbers and infinities: exact, and back to the same half.
                assert_eq!(f16::from_f32(f).to_bits(), b, "{b:#06x}");
                assert_eq!(f, h.to_f32());
            }
        }
    }

    #[test]
    fn rejects_multi_part_files() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("mp.exr");
        let mk = |name: &str| {
            Layer::new(
                Vec2(4, 4),
                LayerAttributes::named(name),
                ENCODING,
                AnyChannels::sort(SmallVec::from_vec(vec![AnyChannel::new(
                    "Y",
                    FlatSamples::F32(vec![0.0; 16]),
                )])),
            )
        };
        let layers: SmallVec<[_; 2]> = SmallVec::from_vec(vec![mk("a"), mk("b")]);
        ExrImage::from_layers(
            ::exr::prelude::ImageAttributes::new(::exr::prelude::IntegerBounds::from_dimensions(
                Vec2(4, 4),
            )),
            layers,
        )
        .write()
        .to_file(&p)
        .unwrap();
        match read_exr(&p) {
            Err(Error::NotSupported(m)) => assert!(m.contains("2 parts"), "{m}"),
            other => panic!("expected NotSupported, got {other:?}"),
        }
    }

    #[test]
    fn read_errors_name_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let missing = dir.path().join("missing.exr");
        match read_exr(&missing) {
            Err(Error::Io { path, .. }) => assert_eq!(path, missing),
            other => panic!("expected Io, got {other:?}"),
        }

        let junk = dir.path().join("junk.exr");
        fs::write(&junk, b"this is not an exr file at all").unwrap();
        match read_exr(&junk) {
            Err(e @ Error::Invalid { .. }) => assert!(e.to_string().contains("junk.exr"), "{e}"),
            other => panic!("expected Invalid, got {other:?}"),
        }

        // A truncated staa file.
        let good = dir.path().join("good.exr");
        write_exr(&good, &sample_image(16, 40, 3)).unwrap();
        let bytes = fs::read(&good).unwrap();
        let cut = dir.path().join("cut.exr");
        fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
        match read_exr(&cut) {
            Err(e @ (Error::Invalid { .. } | Error::Io { .. })) => {
                assert!(e.to_string().contains("cut.exr"), "{e}")
            }
            other => panic!("expected Invalid, got {other:?}"),
        }
    }

    #[test]
    fn write_failures() {
        let dir = tempfile::tempdir().unwrap();
        let im = sample_image(4, 4, 4);

        let p = dir.path().join("nodir/x.exr");
        assert!(matches!(write_exr(&p, &im), Err(Error::Write { .. })));

        // Target is a directory: the encoder runs, the rename fails, no temp remains.
        let p = dir.path().join("isdir.exr");
        fs::create_dir(&p).unwrap();
        fs::write(p.join("x"), b"x").unwrap();
        assert!(matches!(write_exr(&p, &im), Err(Error::Write { .. })));
        assert!(temp_leftovers(dir.path()).is_empty());

        // Programming errors are Internal and create no file.
        let p = dir.path().join("bad.exr");
        let mut bad = im.clone();
        bad.set_attribute("owner", AttrValue::Text("me".into()));
        assert!(matches!(write_exr(&p, &bad), Err(Error::Internal(m)) if m.contains("reserved")));
        let mut bad = im.clone();
        bad.channels[1].data.truncate(3);
        assert!(matches!(write_exr(&p, &bad), Err(Error::Internal(_))));
        assert!(matches!(
            write_exr(&p, &Image::new(4, 4)),
            Err(Error::Internal(_))
        ));
        assert!(!p.exists());
        assert!(temp_leftovers(dir.path()).is_empty());
    }

    #[test]
    fn crop_windows_round_trip() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("crop.exr");
        let mut im = sample_image(7, 5, 9);
        im.origin = (3, 11);
        im.display = Some(Window::new(0, 0, 20, 30));
        write_exr(&p, &im).unwrap();

        // The header says where the pixels go, as OpenEXR readers see it.
        let meta = ::exr::meta::MetaData::read_from_file(&p, true).unwrap();
        let h = &meta.headers[0];
        assert_eq!(h.own_attributes.layer_position, Vec2(3, 11));
        assert_eq!(h.layer_size, Vec2(7, 5));
        assert_eq!(
            h.shared_attributes.display_window,
            IntegerBounds::new(Vec2(0, 0), Vec2(20, 30))
        );
        // Scan-line blocks are labelled with frame rows: 11, then 11 + 16 would be
        // past the 5 rows, so one block at y = 11.
        assert_eq!(h.chunk_count, 1);

        let back = read_exr(&p).unwrap();
        assert_same_bits(&im, &back);
        assert_eq!(back.origin, (3, 11));
        assert_eq!(back.display, Some(Window::new(0, 0, 20, 30)));
        assert!(back.is_crop());

        // A full frame reads back with no display window of its own, and a display
        // window equal to the data window is written as a full frame.
        let full = sample_image(7, 5, 9);
        write_exr(&p, &full).unwrap();
        let back = read_exr(&p).unwrap();
        assert_eq!((back.origin, back.display), ((0, 0), None));
        let mut same = full.clone();
        same.display = Some(same.data_window());
        let q = dir.path().join("same.exr");
        write_exr(&q, &same).unwrap();
        // (Not byte for byte: the crate keeps custom attributes in a hash map, so
        // their order in the header varies from write to write.)
        let windows = |path: &std::path::Path| {
            let meta = ::exr::meta::MetaData::read_from_file(path, true).unwrap();
            let h = &meta.headers[0];
            (h.own_attributes.layer_position, h.layer_size, h.shared_attributes.display_window)
        };
        assert_eq!(windows(&p), windows(&q));
        assert_eq!(windows(&q), (Vec2(0, 0), Vec2(7, 5), IntegerBounds::new(Vec2(0, 0), Vec2(7, 5))));
        let back = read_exr(&q).unwrap();
        assert_same_bits(&full, &back);
        assert_eq!((back.origin, back.display), ((0, 0), None));

        // Negative and offset display windows (other writers make them) survive.
        let mut odd = sample_image(4, 3, 2);
        odd.origin = (-5, -2);
        odd.display = Some(Window::new(-10, -4, 40, 9));
        write_exr(&p, &odd).unwrap();
        let back = read_exr(&p).unwrap();
        assert_eq!((back.origin, back.display), (odd.origin, odd.display));
        assert_same_bits(&odd, &back);

        // A window outside OpenEXR's range is refused before anything is written.
        let mut bad = sample_image(4, 3, 2);
        bad.origin = (i32::MAX - 1, 0);
        let r = dir.path().join("bad.exr");
        assert!(matches!(write_exr(&r, &bad), Err(Error::Internal(_))));
        assert!(!r.exists());
    }

    #[test]
    fn long_names_round_trip() {
        // Names of 32+ bytes need the "long names" flag in the version field.
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("long.exr");
        let mut im = Image::new(3, 3);
        let long = format!("samples.{}", "v".repeat(200));
        im.set_channel(long.clone(), vec![1.5; 9]).unwrap();
        im.set_attribute(format!("staa.{}", "a".repeat(100)), AttrValue::F32(2.0));
        write_exr(&p, &im).unwrap();
        let back = read_exr(&p).unwrap();
        assert_same_bits(&im, &back);
        assert_eq!(back.attributes, im.attributes);
    }

    proptest! {
        #![proptest_config(ProptestConfig {
            cases: std::env::var("STAA_PROPTEST_CASES").ok().and_then(|s| s.parse().ok()).unwrap_or(24),
            .. ProptestConfig::default()
        })]

        /// Any bit pattern in any channel, any size, survives write + read.
        #[test]
        fn prop_round_trip_bits(
            w in 1usize..40,
            h in 1usize..40,
            nchan in 1usize..5,
            seed in any::<u64>(),
            f in any::<f32>(),
            i in any::<i32>(),
            d in any::<f64>(),
        ) {
            let dir = tempfile::tempdir().unwrap();
            let p = dir.path().join("p.exr");
            let mut im = Image::new(w, h);
            let mut s = seed | 1;
            for c in 0..nchan {
                let data = (0..w * h).map(|_| {
                    s ^= s << 13; s ^= s >> 7; s ^= s << 17;
                    f32::from_bits((s >> 16) as u32)
                }).collect();
                im.set_channel(["R", "G", "B", "samples.visibility", "motion.X"][c], data).unwrap();
            }
            im.set_attribute("f", AttrValue::F32(f));
            im.set_attribute("i", AttrValue::I32(i));
            im.set_attribute("d", AttrValue::F64(d));
            // Half the cases are crops somewhere inside a larger frame.
            if seed % 2 == 1 {
                let (x, y) = ((seed >> 8) as i32 % 50 - 10, (seed >> 20) as i32 % 50 - 10);
                im.origin = (x, y);
                im.display = Some(Window::new(x - 3, y - 1, w + 5, h + 2));
            }
            write_exr(&p, &im).unwrap();
            let back = read_exr(&p).unwrap();
            assert_same_bits(&im, &back);
            prop_assert_eq!(back.origin, im.origin);
            prop_assert_eq!(back.display, im.display);
            let bits = |v: Option<&AttrValue>| match v {
                Some(AttrValue::F32(x)) => x.to_bits() as u64,
                Some(AttrValue::F64(x)) => x.to_bits(),
                Some(AttrValue::I32(x)) => *x as u32 as u64,
                _ => panic!("missing attribute"),
            };
            prop_assert_eq!(bits(back.attribute("f")), f.to_bits() as u64);
            prop_assert_eq!(bits(back.attribute("d")), d.to_bits());
            prop_assert_eq!(bits(back.attribute("i")), i as u32 as u64);
        }
    }
}
