//! Size (about 900 lines): one test binary for the OpenEXR reference library on
//! purpose: it links the library's C shim once, and every case shares its wrappers.
//!
//! Files written by `staa::output::write_exr` are read back by the OpenEXR reference
//! C++ library (3.0.5, through `openexr-sys`'s C shim): identical channel names,
//! FLOAT pixels with identical bits, a single-part scan-line (not tiled) file in
//! INCREASING_Y line order, ZIP compression, and the custom header attributes with
//! their types and values. This is what guarantees compositing tools (all built on
//! that library) read staa's files as staa meant them.
//!
//! The other direction too: files the reference library writes (HALF and FLOAT,
//! both scan-line orders, tiles, every compression) are read by `read_exr` exactly
//! as the reference library reads them.
//!
//! Needs: `cmake`, a C++ compiler and `python` on PATH to build `openexr-sys`; the
//! test executable finds the bundled shared libraries in `target/<profile>/lib`
//! through an rpath set by `build.rs` (`cargo:rustc-link-arg-tests`). See
//! `.ci/openexr.md`.
//!
//! `unsafe` outside `src/accel/embree/`: this test *is* an FFI check of a C++ library;
//! it is confined to the `reference` module below, each block with a `SAFETY` note.

use std::path::Path;

use exr::prelude::f16;
use staa::output::{read_exr, write_exr, AttrValue, Image};

/// A minimal safe layer over the raw `openexr-sys` API: read a file the way a
/// compositor does (`Imf::InputFile`), write one (`Imf::OutputFile`,
/// `Imf::TiledOutputFile`).
mod reference {
    use std::ffi::{CStr, CString};
    use std::os::raw::{c_char, c_int};
    use std::path::Path;
    use std::ptr;

    use openexr_sys as sys;

    /// Everything the test checks, as the reference library reports it.
    #[derive(Debug)]
    pub struct RefFile {
        pub data_window: ((i32, i32), (i32, i32)),
        pub display_window: ((i32, i32), (i32, i32)),
        pub tiled_flag: bool,
        pub multi_part_flag: bool,
        pub has_tile_description: bool,
        pub line_order: sys::Imf_LineOrder,
        pub compression: sys::Imf_Compression,
        /// (name, pixel type, x sampling, y sampling), in the library's order.
        pub channels: Vec<(String, sys::Imf_PixelType, i32, i32)>,
        /// The pixels of every channel, read as FLOAT.
        pub pixels: Vec<(String, Vec<f32>)>,
        pub complete: bool,
    }

    fn ok(e: sys::Exception, what: &str) {
        if let Err(err) = e.into_result() {
            panic!("OpenEXR {what}: {err}");
        }
    }

    /// Owns an `Imf::InputFile`.
    struct InputFile(*mut sys::Imf_InputFile_t);

    impl Drop for InputFile {
        fn drop(&mut self) {
            // SAFETY: self.0 came from a successful `InputFile_ctor` and is dropped once.
            unsafe {
                let _ = sys::Imf_InputFile_dtor(self.0).into_result();
            }
        }
    }

    /// Owns an `Imf::FrameBuffer`.
    struct FrameBuffer(*mut sys::Imf_FrameBuffer_t);

    impl Drop for FrameBuffer {
        fn drop(&mut self) {
            // SAFETY: self.0 came from a successful `FrameBuffer_ctor` and is dropped once.
            unsafe {
                let _ = sys::Imf_FrameBuffer_dtor(self.0).into_result();
            }
        }
    }

    fn window(b: *const sys::Imath_Box2i_t) -> ((i32, i32), (i32, i32)) {
        assert!(!b.is_null());
        // SAFETY: a non-null pointer to a Box2i owned by the header, which outlives this call.
        let b = unsafe { &*b };
        ((b.min.x, b.min.y), (b.max.x, b.max.y))
    }

    /// Typed header attributes as the reference library sees them.
    #[derive(Debug, PartialEq)]
    pub enum RefAttr {
        Missing,
        Text(String),
        F32(f32),
        F64(f64),
        I32(i32),
    }

    /// Opens `path` with `Imf::InputFile` and reads everything [`RefFile`] holds,
    /// plus the attributes named in `attributes`, each looked up as string, float,
    /// double and int in turn (the first type that matches wins).
    pub fn read(path: &Path, attributes: &[&str]) -> (RefFile, Vec<(String, RefAttr)>) {
        let cpath = CString::new(path.to_str().expect("utf-8 path")).expect("no NUL in path");
        let mut raw: *mut sys::Imf_InputFile_t = ptr::null_mut();
        // SAFETY: `raw` is a valid out-pointer; `cpath` is NUL-terminated and lives
        // across the call; 0 threads means the calling thread does the work.
        ok(
            unsafe { sys::Imf_InputFile_ctor(&mut raw, cpath.as_ptr(), 0) },
            "open",
        );
        assert!(!raw.is_null());
        let file = InputFile(raw);

        let mut header: *const sys::Imf_Header_t = ptr::null();
        let mut version: c_int = 0;
        let (mut tiled_flag, mut multi_part_flag, mut has_tiles) = (false, false, false);
        let mut dw: *const sys::Imath_Box2i_t = ptr::null();
        let mut dispw: *const sys::Imath_Box2i_t = ptr::null();
        let mut lo: *const sys::Imf_LineOrder = ptr::null();
        let mut comp: *const sys::Imf_Compression = ptr::null();
        let mut channel_list: *const sys::Imf_ChannelList_t = ptr::null();
        // SAFETY: `file.0` is an open InputFile; every out-pointer is a valid local.
        // The returned pointers point into the file's header, alive until `file` drops.
        unsafe {
            ok(sys::Imf_InputFile_header(file.0, &mut header), "header");
            ok(sys::Imf_InputFile_version(file.0, &mut version), "version");
            ok(sys::Imf_isTiled(&mut tiled_flag, version), "isTiled");
            ok(
                sys::Imf_isMultiPart(&mut multi_part_flag, version),
                "isMultiPart",
            );
            ok(
                sys::Imf_Header_hasTileDescription(header, &mut has_tiles),
                "hasTileDescription",
            );
            ok(
                sys::Imf_Header_dataWindow_const(header, &mut dw),
                "dataWindow",
            );
            ok(
                sys::Imf_Header_displayWindow_const(header, &mut dispw),
                "displayWindow",
            );
            ok(
                sys::Imf_Header_lineOrder_const(header, &mut lo),
                "lineOrder",
            );
            ok(
                sys::Imf_Header_compression_const(header, &mut comp),
                "compression",
            );
            ok(
                sys::Imf_Header_channels_const(header, &mut channel_list),
                "channels",
            );
        }
        assert!(!header.is_null() && !lo.is_null() && !comp.is_null() && !channel_list.is_null());
        // SAFETY: non-null pointers into the live header (checked above).
        let (line_order, compression) = unsafe { (*lo, *comp) };
        let data_window = window(dw);
        let display_window = window(dispw);

        // Walk the channel list.
        let mut channels = Vec::new();
        let mut it = sys::Imf_ChannelList_ConstIterator_t::default();
        let mut end = sys::Imf_ChannelList_ConstIterator_t::default();
        // SAFETY: `channel_list` is the live header's list; the iterators are
        // plain map iterators the shim constructs in place, valid while the header is.
        unsafe {
            ok(
                sys::Imf_ChannelList_begin_const(channel_list, &mut it),
                "channels.begin",
            );
            ok(
                sys::Imf_ChannelList_end_const(channel_list, &mut end),
                "channels.end",
            );
            loop {
                let mut at_end = false;
                ok(
                    sys::Imf_channel_list_const_iter_eq(&mut at_end, &it, &end),
                    "iter ==",
                );
                if at_end {
                    break;
                }
                let mut name: *const c_char = ptr::null();
                let mut ch: *const sys::Imf_Channel_t = ptr::null();
                ok(
                    sys::Imf_ChannelList_ConstIterator_name(&it, &mut name),
                    "iter.name",
                );
                ok(
                    sys::Imf_ChannelList_ConstIterator_channel(&it, &mut ch),
                    "iter.channel",
                );
                assert!(!name.is_null() && !ch.is_null());
                let name = CStr::from_ptr(name)
                    .to_str()
                    .expect("utf-8 channel name")
                    .to_owned();
                let ch = &*ch;
                channels.push((name, ch.type_, ch.x_sampling, ch.y_sampling));
                let mut next: *mut sys::Imf_ChannelList_ConstIterator_t = ptr::null_mut();
                ok(
                    sys::Imf_ChannelList_ConstIterator__op_inc(&mut it, &mut next),
                    "iter++",
                );
            }
        }

        // Read every channel as FLOAT into its own buffer.
        let ((x0, y0), (x1, y1)) = data_window;
        assert_eq!((x0, y0), (0, 0), "staa writes data windows at the origin");
        let (w, h) = ((x1 - x0 + 1) as usize, (y1 - y0 + 1) as usize);
        // A fill value no test pixel has, so a channel the library skipped shows.
        const FILL: f64 = -12345.0;
        let mut pixels: Vec<(String, Vec<f32>)> = channels
            .iter()
            .map(|c| (c.0.clone(), vec![f32::from_bits(0x7fa5_a5a5); w * h]))
            .collect();
        let mut complete = false;
        let slices: Vec<(&str, sys::Imf_PixelType, *mut c_char, usize)> = pixels
            .iter_mut()
            .map(|(n, buf)| {
                (
                    n.as_str(),
                    sys::Imf_PixelType_FLOAT,
                    buf.as_mut_ptr() as *mut c_char,
                    4,
                )
            })
            .collect();
        let fb = frame_buffer(&slices, w, FILL);
        // SAFETY: the frame buffer's slices point into `pixels`, alive and unmoved
        // until after this block; the file is open.
        unsafe {
            ok(
                sys::Imf_InputFile_setFrameBuffer(file.0, fb.0),
                "setFrameBuffer",
            );
            ok(sys::Imf_InputFile_readPixels(file.0, y0, y1), "readPixels");
            ok(
                sys::Imf_InputFile_isComplete(file.0, &mut complete),
                "isComplete",
            );
        }

        let attrs = attributes
            .iter()
            .map(|&name| {
                let cname = CString::new(name).unwrap();
                (name.to_owned(), attribute(header, &cname))
            })
            .collect();
        drop(fb);
        drop(file);
        (
            RefFile {
                data_window,
                display_window,
                tiled_flag,
                multi_part_flag,
                has_tile_description: has_tiles,
                line_order,
                compression,
                channels,
                pixels,
                complete,
            },
            attrs,
        )
    }

    /// Builds a frame buffer of one slice per `(name, type, base, element size)`,
    /// each a dense row-major `w`-wide array starting at pixel (0, 0).
    ///
    /// The caller keeps every `base` buffer alive and unmoved while the frame
    /// buffer is used for reading or writing.
    fn frame_buffer(
        slices: &[(&str, sys::Imf_PixelType, *mut c_char, usize)],
        w: usize,
        fill: f64,
    ) -> FrameBuffer {
        let mut fb_raw: *mut sys::Imf_FrameBuffer_t = ptr::null_mut();
        // SAFETY: valid out-pointer.
        ok(
            unsafe { sys::Imf_FrameBuffer_ctor(&mut fb_raw) },
            "FrameBuffer()",
        );
        let fb = FrameBuffer(fb_raw);
        for &(name, ty, base, size) in slices {
            let cname = CString::new(name).expect("no NUL in channel name");
            let mut slice = sys::Imf_Slice_t::default();
            // SAFETY: `slice` is storage of the Slice's size and alignment for the
            // shim's placement new; the strides describe the caller's dense buffer
            // (see the function contract). Insert copies the name and the slice, then
            // the local slice is destroyed.
            unsafe {
                ok(
                    sys::Imf_Slice_ctor(
                        &mut slice,
                        ty,
                        base,
                        size,
                        size * w,
                        1,
                        1,
                        fill,
                        false,
                        false,
                    ),
                    "Slice()",
                );
                ok(
                    sys::Imf_FrameBuffer_insert(fb.0, cname.as_ptr(), &slice),
                    "FrameBuffer.insert",
                );
                ok(sys::Imf_Slice_dtor(&mut slice), "~Slice");
            }
        }
        fb
    }

    /// Pixels for [`write`]: HALF as raw bits, or FLOAT.
    pub enum Pixels {
        Half(Vec<u16>),
        Float(Vec<f32>),
    }

    /// Writes a file with the reference library: `Imf::OutputFile`, or
    /// `Imf::TiledOutputFile` (one level) when `tiles` is given.
    pub fn write(
        path: &Path,
        (w, h): (usize, usize),
        channels: &mut [(String, Pixels)],
        line_order: sys::Imf_LineOrder,
        compression: sys::Imf_Compression,
        tiles: Option<(u32, u32)>,
    ) {
        let cpath = CString::new(path.to_str().expect("utf-8 path")).expect("no NUL in path");
        let mut header = sys::Imf_Header_t::default();
        let centre = sys::Imath_V2f_t { x: 0.0, y: 0.0 };
        // SAFETY: `header` is storage of the Header's size and alignment for the
        // shim's placement new; it is destroyed at the end of this function. The
        // channel list pointer points into it.
        unsafe {
            ok(
                sys::Imf_Header_with_dimensions(
                    &mut header,
                    w as c_int,
                    h as c_int,
                    1.0,
                    &centre,
                    1.0,
                    line_order,
                    compression,
                ),
                "Header()",
            );
            if let Some((tx, ty)) = tiles {
                let td = sys::Imf_TileDescription_t {
                    x_size: tx,
                    y_size: ty,
                    mode: sys::Imf_LevelMode_ONE_LEVEL,
                    rounding_mode: sys::Imf_LevelRoundingMode_ROUND_DOWN,
                };
                ok(
                    sys::Imf_Header_setTileDescription(&mut header, &td),
                    "setTileDescription",
                );
            }
            let mut list: *mut sys::Imf_ChannelList_t = ptr::null_mut();
            ok(sys::Imf_Header_channels(&mut header, &mut list), "channels");
            for (name, px) in channels.iter() {
                let ty = match px {
                    Pixels::Half(_) => sys::Imf_PixelType_HALF,
                    Pixels::Float(_) => sys::Imf_PixelType_FLOAT,
                };
                let ch = sys::Imf_Channel_t {
                    type_: ty,
                    x_sampling: 1,
                    y_sampling: 1,
                    p_linear: false,
                };
                let cname = CString::new(name.as_str()).unwrap();
                ok(
                    sys::Imf_ChannelList_insert(list, cname.as_ptr(), &ch),
                    "ChannelList.insert",
                );
            }
        }

        let slices: Vec<(&str, sys::Imf_PixelType, *mut c_char, usize)> = channels
            .iter_mut()
            .map(|(n, px)| match px {
                Pixels::Half(v) => (
                    n.as_str(),
                    sys::Imf_PixelType_HALF,
                    v.as_mut_ptr() as *mut c_char,
                    2,
                ),
                Pixels::Float(v) => (
                    n.as_str(),
                    sys::Imf_PixelType_FLOAT,
                    v.as_mut_ptr() as *mut c_char,
                    4,
                ),
            })
            .collect();
        let fb = frame_buffer(&slices, w, 0.0);

        // SAFETY: the header is alive; the frame buffer's slices point into
        // `channels`, borrowed mutably for this whole function; each file handle is
        // created, used and destroyed (which finishes the file) in this block.
        unsafe {
            if tiles.is_some() {
                let mut out: *mut sys::Imf_TiledOutputFile_t = ptr::null_mut();
                ok(
                    sys::Imf_TiledOutputFile_ctor(&mut out, cpath.as_ptr(), &header, 0),
                    "TiledOutputFile()",
                );
                ok(
                    sys::Imf_TiledOutputFile_setFrameBuffer(out, fb.0),
                    "setFrameBuffer",
                );
                let (mut nx, mut ny) = (0, 0);
                ok(
                    sys::Imf_TiledOutputFile_numXTiles(out, &mut nx, 0),
                    "numXTiles",
                );
                ok(
                    sys::Imf_TiledOutputFile_numYTiles(out, &mut ny, 0),
                    "numYTiles",
                );
                ok(
                    sys::Imf_TiledOutputFile_writeTiles(out, 0, nx - 1, 0, ny - 1, 0, 0),
                    "writeTiles",
                );
                ok(sys::Imf_TiledOutputFile_dtor(out), "~TiledOutputFile");
            } else {
                let mut out: *mut sys::Imf_OutputFile_t = ptr::null_mut();
                ok(
                    sys::Imf_OutputFile_ctor(&mut out, cpath.as_ptr(), &header, 0),
                    "OutputFile()",
                );
                ok(
                    sys::Imf_OutputFile_setFrameBuffer(out, fb.0),
                    "setFrameBuffer",
                );
                ok(
                    sys::Imf_OutputFile_writePixels(out, h as c_int),
                    "writePixels",
                );
                ok(sys::Imf_OutputFile_dtor(out), "~OutputFile");
            }
            drop(fb);
            ok(sys::Imf_Header_dtor(&mut header), "~Header");
        }
    }

    fn attribute(header: *const sys::Imf_Header_t, name: &CStr) -> RefAttr {
        // SAFETY: `header` is the live header of an open file; `name` is
        // NUL-terminated. `findTypedAttribute` returns null when the name is absent
        // or has another type; non-null results point into the header.
        unsafe {
            let mut s: *const sys::Imf_CppStringAttribute_t = ptr::null();
            ok(
                sys::Imf_Header_findTypedAttribute_CppString_const(header, &mut s, name.as_ptr()),
                "find string",
            );
            if !s.is_null() {
                let mut v: *const sys::std_string_t = ptr::null();
                ok(
                    sys::Imf_CppStringAttribute_value_const(s, &mut v),
                    "string value",
                );
                let mut c: *const c_char = ptr::null();
                ok(sys::std_string_c_str(v, &mut c), "c_str");
                return RefAttr::Text(CStr::from_ptr(c).to_string_lossy().into_owned());
            }
            let mut f: *const sys::Imf_FloatAttribute_t = ptr::null();
            ok(
                sys::Imf_Header_findTypedAttribute_Float_const(header, &mut f, name.as_ptr()),
                "find float",
            );
            if !f.is_null() {
                let mut v: *const f32 = ptr::null();
                ok(
                    sys::Imf_FloatAttribute_value_const(f, &mut v),
                    "float value",
                );
                return RefAttr::F32(*v);
            }
            let mut d: *const sys::Imf_DoubleAttribute_t = ptr::null();
            ok(
                sys::Imf_Header_findTypedAttribute_Double_const(header, &mut d, name.as_ptr()),
                "find double",
            );
            if !d.is_null() {
                let mut v: *const f64 = ptr::null();
                ok(
                    sys::Imf_DoubleAttribute_value_const(d, &mut v),
                    "double value",
                );
                return RefAttr::F64(*v);
            }
            let mut i: *const sys::Imf_IntAttribute_t = ptr::null();
            ok(
                sys::Imf_Header_findTypedAttribute_Int_const(header, &mut i, name.as_ptr()),
                "find int",
            );
            if !i.is_null() {
                let mut v: *const c_int = ptr::null();
                ok(sys::Imf_IntAttribute_value_const(i, &mut v), "int value");
                return RefAttr::I32(*v);
            }
            RefAttr::Missing
        }
    }
}

use openexr_sys as sys;
use reference::RefAttr;

/// Deterministic xorshift64, so a failure reproduces.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
    }
}

/// A render-like image: the channels staa writes, with the values that break
/// careless writers (inf background depth, NaNs with payloads, denormals, -0).
fn render_like(width: usize, height: usize, seed: u64) -> Image {
    let mut rng = Rng(seed.wrapping_mul(0x9e37_79b9_7f4a_7c15) | 1);
    let mut im = Image::new(width, height);
    let names = [
        "R",
        "G",
        "B",
        "A",
        "Z",
        "motion.X",
        "motion.Y",
        "id",
        "coverage",
        "samples.visibility",
        "samples.shading",
    ];
    for name in names {
        let data = (0..width * height)
            .map(|i| match (name, rng.next() % 11) {
                ("Z", 0..=2) => f32::INFINITY,
                (_, 3) => f32::from_bits(rng.next() as u32), // any bits at all
                (_, 4) => f32::from_bits(0x7fc0_0000 | (rng.next() as u32 & 0x3f_ffff)), // quiet NaN payload
                (_, 5) => f32::from_bits(0xff80_0001), // signalling NaN, sign set
                (_, 6) => f32::from_bits(1),           // smallest denormal
                (_, 7) => -0.0,
                (_, 8) => f32::NEG_INFINITY,
                _ => (i as f32 * 0.37).sin() * 3.0,
            })
            .collect();
        im.set_channel(name, data).unwrap();
    }
    im.set_attribute("staa.method", AttrValue::Text("analytic".into()));
    im.set_attribute("staa.spp", AttrValue::I32(64));
    im.set_attribute("staa.seed", AttrValue::I32(-123_456));
    im.set_attribute("staa.shutter", AttrValue::F32(0.75));
    im.set_attribute("staa.renderSeconds", AttrValue::F64(1.0 / 3.0));
    im.set_attribute(
        "staa.scene",
        AttrValue::Text("scenes/fan — ünïcode.toml".into()),
    );
    im
}

fn check_against_reference(path: &Path, im: &Image) {
    write_exr(path, im).unwrap();
    let names: Vec<&str> = im.attributes.iter().map(|(n, _)| n.as_str()).collect();
    let mut query = names.clone();
    query.push("software");
    query.push("staa.noSuchAttribute");
    let (f, attrs) = reference::read(path, &query);

    // Layout: single part, scan lines, increasing y, ZIP, origin-zero windows.
    assert!(!f.tiled_flag, "the version field says tiled");
    assert!(!f.has_tile_description, "the header has a tile description");
    assert!(!f.multi_part_flag, "the version field says multi-part");
    assert_eq!(f.line_order, sys::Imf_LineOrder_INCREASING_Y);
    assert_eq!(f.compression, sys::Imf_Compression_ZIP_COMPRESSION);
    let max = ((im.width - 1) as i32, (im.height - 1) as i32);
    assert_eq!(f.data_window, ((0, 0), max));
    assert_eq!(f.display_window, ((0, 0), max));
    assert!(f.complete);

    // Channels: the same names, all FLOAT, not subsampled.
    let mut expected: Vec<&str> = im.channel_names().collect();
    expected.sort_unstable();
    let got: Vec<&str> = f.channels.iter().map(|c| c.0.as_str()).collect();
    assert_eq!(got, expected);
    for (name, ty, xs, ys) in &f.channels {
        assert_eq!(*ty, sys::Imf_PixelType_FLOAT, "channel {name}");
        assert_eq!((*xs, *ys), (1, 1), "channel {name}");
    }

    // Pixels: the same bits, every value.
    for (name, data) in &f.pixels {
        let ours = im.channel(name).unwrap();
        assert_eq!(data.len(), ours.len());
        for (i, (a, b)) in ours.iter().zip(data).enumerate() {
            assert_eq!(
                a.to_bits(),
                b.to_bits(),
                "channel {name}, pixel ({}, {}): wrote {a:?} ({:#010x}), OpenEXR read {b:?} ({:#010x})",
                i % im.width,
                i / im.width,
                a.to_bits(),
                b.to_bits()
            );
        }
    }

    // Attributes: each with its type and exact value.
    for (name, value) in &im.attributes {
        let want = match value {
            AttrValue::Text(s) => RefAttr::Text(s.clone()),
            AttrValue::F32(v) => RefAttr::F32(*v),
            AttrValue::F64(v) => RefAttr::F64(*v),
            AttrValue::I32(v) => RefAttr::I32(*v),
        };
        let got = &attrs.iter().find(|(n, _)| n == name).unwrap().1;
        assert_eq!(got, &want, "attribute {name}");
    }
    let software = &attrs.iter().find(|(n, _)| n == "software").unwrap().1;
    assert!(
        matches!(software, RefAttr::Text(s) if s.starts_with("staa ")),
        "{software:?}"
    );
    assert_eq!(
        attrs
            .iter()
            .find(|(n, _)| n == "staa.noSuchAttribute")
            .unwrap()
            .1,
        RefAttr::Missing
    );

    // And our own reader agrees with the reference on every bit.
    let back = read_exr(path).unwrap();
    for (name, data) in &f.pixels {
        let ours = back.channel(name).unwrap();
        assert!(
            ours.iter()
                .zip(data)
                .all(|(a, b)| a.to_bits() == b.to_bits()),
            "read_exr, channel {name}"
        );
    }
}

#[test]
fn reference_library_reads_staa_exr_files() {
    let dir = tempfile::tempdir().unwrap();
    // Sizes: one pixel; one row; one column; a partial last ZIP block (16 lines);
    // several full blocks; a wide odd size.
    for (i, &(w, h)) in [(1, 1), (17, 1), (1, 33), (64, 48), (13, 100), (301, 19)]
        .iter()
        .enumerate()
    {
        let path = dir.path().join(format!("ref_{w}x{h}.exr"));
        check_against_reference(&path, &render_like(w, h, i as u64 + 1));
    }
}

#[test]
fn reference_library_reads_long_names() {
    // Names of 32 bytes or more need the "long names" version flag.
    let dir = tempfile::tempdir().unwrap();
    let mut im = Image::new(5, 4);
    im.set_channel(
        format!("samples.{}", "x".repeat(60)),
        (0..20).map(|i| i as f32).collect(),
    )
    .unwrap();
    im.set_channel("R", vec![f32::INFINITY; 20]).unwrap();
    im.set_attribute(format!("staa.{}", "long".repeat(20)), AttrValue::F32(-0.0));
    check_against_reference(&dir.path().join("long.exr"), &im);
}

/// The other direction: files the reference library writes, in every layout and
/// compression staa might be handed (HALF and FLOAT, scan lines in each line order,
/// tiles), are read by `read_exr` exactly as the reference library reads them.
/// For the lossy codecs (PXR24, B44, B44A, DWAA, DWAB) the oracle is the reference
/// decoder, not the input; only DWA on HALF data may differ, by up to two half-ULPs.
#[test]
fn read_exr_agrees_with_reference_library() {
    use reference::Pixels;
    let dir = tempfile::tempdir().unwrap();
    let (w, h) = (45, 37); // not a multiple of any block or tile size
    let mut rng = Rng(99);
    type Layout = (&'static str, sys::Imf_LineOrder, Option<(u32, u32)>);
    let layouts: &[Layout] = &[
        ("increasing", sys::Imf_LineOrder_INCREASING_Y, None),
        ("decreasing", sys::Imf_LineOrder_DECREASING_Y, None),
        ("tiled", sys::Imf_LineOrder_INCREASING_Y, Some((16, 8))),
        ("tiled-random", sys::Imf_LineOrder_RANDOM_Y, Some((32, 32))),
    ];
    let compressions: &[(&str, sys::Imf_Compression, bool)] = &[
        ("none", sys::Imf_Compression_NO_COMPRESSION, true),
        ("rle", sys::Imf_Compression_RLE_COMPRESSION, true),
        ("zips", sys::Imf_Compression_ZIPS_COMPRESSION, true),
        ("zip", sys::Imf_Compression_ZIP_COMPRESSION, true),
        ("piz", sys::Imf_Compression_PIZ_COMPRESSION, true),
        ("pxr24", sys::Imf_Compression_PXR24_COMPRESSION, false),
        ("b44", sys::Imf_Compression_B44_COMPRESSION, false),
        ("b44a", sys::Imf_Compression_B44A_COMPRESSION, false),
        ("dwaa", sys::Imf_Compression_DWAA_COMPRESSION, false),
        ("dwab", sys::Imf_Compression_DWAB_COMPRESSION, false),
    ];
    for &(lname, order, tiles) in layouts {
        for &(cname, comp, lossless) in compressions {
            // Smooth data (what lossy codecs are made for) plus special values.
            let half: Vec<u16> = (0..w * h)
                .map(|i| match rng.next() % 13 {
                    0 => 0x7c00, // +inf
                    1 => 0x8001, // negative denormal
                    2 => rng.next() as u16,
                    _ => f16::from_f32(((i % w) as f32 * 0.1).sin() + (i / w) as f32 * 0.01)
                        .to_bits(),
                })
                .collect();
            let float: Vec<f32> = (0..w * h)
                .map(|i| match rng.next() % 13 {
                    0 => f32::INFINITY,
                    1 => f32::from_bits(rng.next() as u32),
                    _ => (i as f32 * 0.013).cos() * 100.0,
                })
                .collect();
            let mut channels = vec![
                ("R".to_string(), Pixels::Half(half.clone())),
                ("Z".to_string(), Pixels::Float(float.clone())),
                (
                    "motion.X".to_string(),
                    Pixels::Float(float.iter().map(|v| -v).collect()),
                ),
            ];
            let path = dir.path().join(format!("cpp_{lname}_{cname}.exr"));
            reference::write(&path, (w, h), &mut channels, order, comp, tiles);

            let (reference, _) = reference::read(&path, &[]);
            assert_eq!(reference.channels.len(), 3);
            let ours = read_exr(&path).unwrap_or_else(|e| panic!("{lname}/{cname}: {e}"));
            assert_eq!((ours.width, ours.height), (w, h));
            for (name, data) in &reference.pixels {
                let got = ours
                    .channel(name)
                    .unwrap_or_else(|| panic!("{lname}/{cname}: no {name}"));
                if cname.starts_with("dwa") && name == "R" {
                    // The `exr` crate's DWA decoder (a float DCT) is not bit-exact
                    // with the reference one on HALF data: a few values in a
                    // thousand come out up to two half-ULPs away. FLOAT channels, which DWA
                    // stores losslessly, must still match exactly (below).
                    let half_ulps = |a: f32, b: f32| {
                        let (x, y) = (
                            f16::from_f32(a).to_bits() as i32,
                            f16::from_f32(b).to_bits() as i32,
                        );
                        if (x ^ y) & 0x8000 != 0 {
                            i32::MAX
                        } else {
                            (x - y).abs()
                        }
                    };
                    let off: Vec<usize> = (0..got.len())
                        .filter(|&i| got[i].to_bits() != data[i].to_bits())
                        .collect();
                    for &i in &off {
                        assert!(
                            half_ulps(got[i], data[i]) <= 2,
                            "{lname}/{cname} R pixel {i}: {} vs {}",
                            got[i],
                            data[i]
                        );
                    }
                    assert!(
                        off.len() * 100 <= got.len(),
                        "{lname}/{cname}: {} of {} values differ",
                        off.len(),
                        got.len()
                    );
                    continue;
                }
                for (i, (a, b)) in got.iter().zip(data).enumerate() {
                    assert!(
                        a.to_bits() == b.to_bits(),
                        "{lname}/{cname} channel {name} pixel ({}, {}): read_exr {a:?} {:#010x}, OpenEXR {b:?} {:#010x}",
                        i % w,
                        i / w,
                        a.to_bits(),
                        b.to_bits()
                    );
                }
            }
            if lossless {
                // And both equal what was written.
                let r = ours.channel("R").unwrap();
                assert!(
                    r.iter().zip(&half).all(|(a, b)| is_half_bits(*a, *b)),
                    "{lname}/{cname}"
                );
                let z = ours.channel("Z").unwrap();
                assert!(
                    z.iter()
                        .zip(&float)
                        .all(|(a, b)| a.to_bits() == b.to_bits()),
                    "{lname}/{cname}"
                );
            }
        }
    }
}

/// Whether `f` is exactly the half with bits `h` widened (NaNs: sign and all
/// mantissa bits kept, as OpenEXR widens them).
fn is_half_bits(f: f32, h: u16) -> bool {
    let hf = f16::from_bits(h);
    if hf.is_nan() {
        let b = h as u32;
        f.to_bits() == ((b & 0x8000) << 16) | 0x7f80_0000 | ((b & 0x03ff) << 13)
    } else {
        f.to_bits() == hf.to_f32().to_bits()
    }
}

/// A render with every AOV: the OpenEXR reference library reads the documented
/// channel names (README, scenes/README.md) and the same pixels `read_exr` reads.
#[test]
fn rendered_aov_channels_read_back_by_the_reference_library() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("aov.exr");
    let scene = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/door_swing.toml");
    let status = std::process::Command::new(env!("CARGO_BIN_EXE_staa"))
        .arg("render")
        .arg(&scene)
        .args(["--res", "24x16", "--aov", "motion,id,coverage,samples", "--quiet", "-o"])
        .arg(&out)
        .status()
        .unwrap();
    assert!(status.success());
    let (f, _) = reference::read(&out, &[]);
    let names: Vec<&str> = f.channels.iter().map(|c| c.0.as_str()).collect();
    assert_eq!(
        names,
        ["A", "B", "G", "R", "Z", "coverage", "id", "motion.X", "motion.Y", "samples.shading", "samples.visibility"]
    );
    assert_eq!(f.line_order, sys::Imf_LineOrder_INCREASING_Y);
    assert!(!f.tiled_flag);
    let ours = read_exr(&out).unwrap();
    for (name, data) in &f.pixels {
        let mine = ours.channel(name).unwrap();
        assert!(mine.iter().zip(data).all(|(a, b)| a.to_bits() == b.to_bits()), "channel {name}");
    }
    // The values make sense: the door moves (non-zero motion somewhere), ids are
    // -1 (background), 0 (backdrop) or 1 (door), sample counts are at least 1.
    let ch = |n: &str| ours.channel(n).unwrap();
    assert!(ch("motion.X").iter().any(|v| *v != 0.0));
    assert!(ch("id").iter().all(|v| [-1.0, 0.0, 1.0].contains(v)));
    assert!(ch("samples.visibility").iter().all(|v| *v >= 1.0));
    assert!(ch("coverage").iter().all(|v| (0.0..=1.0).contains(v)));
}
