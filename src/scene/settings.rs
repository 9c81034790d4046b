//! The `[render]` and `[output]` tables: their file format, the settings they
//! become, and the limits that keep a render within memory (checked before anything
//! is allocated).

use super::load::{Loader, GIB};
use super::parse::{Num, Splat3};
use super::source::KeyPath;
use crate::error::{Error, Location};
use crate::Result;
use serde::Deserialize;
use std::path::PathBuf;

/// Largest image side accepted.
pub const MAX_RESOLUTION: u32 = 32768;
/// Largest image accepted, in pixels.
pub const MAX_PIXELS: u64 = 1 << 28;
/// Largest per-pixel sample count (`spp`, `visibility_samples`, `shading_samples`)
/// and largest adaptive budget (`visibility_adaptive`, `shading_adaptive`).
pub const MAX_SAMPLES: u32 = 1 << 16;

/// `render.target_error` of an analytic render that sets no sample count. Chosen
/// from the bench (256², docs/BENCHMARKS.md): targets from 0.004 to 0.012 all
/// leave every paper scene under RMSE 0.004 against its converged reference, and
/// 0.005 kept a margin of ~1.5 on the worst one (spot_sweep, 2.68e-3) before its
/// shading was integrated in time in closed form and a pixel started from one pair
/// of positions (now 9.5e-4; door_swing 9.7e-4): kept for the scenes that are still
/// sampled in time.
pub const DEFAULT_TARGET_ERROR: f32 = 0.005;
/// The channels every render has (R, G, B, A, Z).
pub const DEFAULT_CHANNELS: u64 = 5;
/// Bytes per pixel of a render's frame beyond its float channels: the EXR
/// encoder's working memory, with a margin. `benches/memory.sh frame` measured 0
/// to 10 (peak RSS at 2048² less 1024², per pixel: 20.0 to 21.1 bytes with the 5
/// default channels, 148.4 to 153.7 with every AOV, 36 channels, analytic and
/// stochastic).
pub const FRAME_SLACK_BYTES_PER_PIXEL: u64 = 12;
/// Bytes per pixel of the frame that `--heatmap` adds (beyond its two sample-count
/// channels): the two counts scaled, side by side, and its 8-bit PNG rows.
pub const HEATMAP_BYTES_PER_PIXEL: u64 = 16;
/// Bytes per pixel of the frame that `--preview` adds: its 8-bit sRGB rows.
pub const PREVIEW_BYTES_PER_PIXEL: u64 = 4;
/// The memory budget of a frame's pixels ([`frame_bytes`]): [`MAX_PIXELS`] with
/// the default channels fit (8 GiB), an 8K UHD frame (7680 × 4320) with every AOV
/// and both Cryptomatte layers at the default ranks too (5 GiB); a larger frame is
/// rendered in crops (`--crop`, `staa merge`). Refused before anything is
/// allocated; EXR files `merge` and `diff` read are held to it too.
pub const MAX_FRAME_BYTES: u64 = 8 << 30;

/// The memory a frame of `pixels` pixels with `channels` float channels takes
/// while it is rendered and written (the channels are in memory once: the frame's
/// channels move into the EXR encoder), with the working memory of a heat map and a
/// preview where asked for. Saturates instead of overflowing.
pub fn frame_bytes(pixels: u64, channels: u64, heatmap: bool, preview: bool) -> u64 {
    let per_pixel = channels
        .saturating_mul(4)
        .saturating_add(FRAME_SLACK_BYTES_PER_PIXEL)
        .saturating_add(if heatmap { HEATMAP_BYTES_PER_PIXEL } else { 0 })
        .saturating_add(if preview { PREVIEW_BYTES_PER_PIXEL } else { 0 });
    pixels.saturating_mul(per_pixel)
}

/// Refuses a frame over [`MAX_FRAME_BYTES`]: `what` names the frame in the
/// message (`"2048 × 2048 pixels"`), `channels` its float channels.
pub fn check_frame_bytes(what: &str, pixels: u64, channels: u64, heatmap: bool, preview: bool) -> std::result::Result<(), String> {
    let bytes = frame_bytes(pixels, channels, heatmap, preview);
    if bytes <= MAX_FRAME_BYTES {
        return Ok(());
    }
    let extra = match (heatmap, preview) {
        (true, true) => ", a heat map and a preview",
        (true, false) => " and a heat map",
        (false, true) => " and a preview",
        (false, false) => "",
    };
    Err(format!(
        "{what}, {channels} float channels{extra}: {:.1} GiB for the frame ({} bytes per pixel); a frame may \
         take at most {:.0} GiB (fewer pixels, a --crop, or fewer AOVs)",
        bytes as f64 / GIB,
        bytes / pixels.max(1),
        MAX_FRAME_BYTES as f64 / GIB
    ))
}
/// The least memory one reconstructed sample takes (`render::film::Sample`: film
/// position, RGB, alpha, depth, id, motion).
pub const SAMPLE_BYTES: u64 = 40;
/// Largest memory the sample lists of one tile (with its filter apron) may take;
/// every rendering thread holds one tile at a time.
pub const MAX_TILE_SAMPLE_BYTES: u64 = 1 << 30;

// ---------------------------------------------------------------------------
// The settings

/// Rendering method.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    /// Analytic visibility in time, stochastic shading inside it (the paper).
    Analytic,
    /// Distributed ray tracing in `(x, y, t)` (Cook 1984): the reference.
    Stochastic,
    /// No exposure: every sample at `instant_time`.
    Instantaneous,
}

impl Method {
    /// The name in scene files, stats and EXR headers.
    pub fn name(self) -> &'static str {
        match self {
            Method::Analytic => "analytic",
            Method::Stochastic => "stochastic",
            Method::Instantaneous => "instantaneous",
        }
    }
}

/// Spatial reconstruction filter kind (`width` in pixels is in [`PixelFilter`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PixelFilterKind {
    Box,
    Triangle,
    /// Truncated Gaussian with standard deviation `width / 6`... see `math::filter`.
    Gaussian,
    /// Mitchell–Netravali with `B = C = 1/3`.
    Mitchell,
}

impl PixelFilterKind {
    /// The full width a filter of this kind has when the scene gives none.
    pub fn default_width(self) -> f64 {
        match self {
            PixelFilterKind::Box => 1.0,
            PixelFilterKind::Triangle => 2.0,
            PixelFilterKind::Gaussian => 3.0,
            PixelFilterKind::Mitchell => 4.0,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PixelFilter {
    pub kind: PixelFilterKind,
    /// Full support width in pixels (box 1 = the pixel square).
    pub width: f32,
}

/// Temporal reconstruction filter over normalised shutter time.
#[derive(Debug, Clone, PartialEq)]
pub enum TemporalFilter {
    Box,
    Tent,
    /// A shutter-efficiency curve: piecewise linear through `(t, weight)` points
    /// covering `[0, 1]`, weights `>= 0`, not all zero.
    Curve(Vec<(f32, f32)>),
}

/// Which accelerator answers candidate and ray queries.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum AccelKind {
    Embree,
    Bvh,
    /// Every triangle is a candidate; for tests only.
    #[serde(rename = "brute", alias = "brute_force")]
    BruteForce,
}

impl AccelKind {
    /// Embree when this staa is built with the `embree` feature (the default),
    /// else the pure-Rust BVH.
    pub const DEFAULT: AccelKind = if cfg!(feature = "embree") { AccelKind::Embree } else { AccelKind::Bvh };

    /// The name in scene files.
    pub fn name(self) -> &'static str {
        match self {
            AccelKind::Embree => "embree",
            AccelKind::Bvh => "bvh",
            AccelKind::BruteForce => "brute",
        }
    }
}

/// The `[render]` table.
#[derive(Debug, Clone, PartialEq)]
pub struct RenderSettings {
    pub width: u32,
    pub height: u32,
    pub method: Method,
    /// Samples per pixel of the stochastic and instantaneous methods.
    pub spp: u32,
    /// Initial spatial (visibility) positions per pixel of the analytic method.
    pub visibility_samples: u32,
    /// Temporal shading samples per unit of visible time (`N_l = max(1, round(shading_samples · τ_l))`).
    pub shading_samples: u32,
    /// Extra visibility positions a pixel may take when its contrast is exceeded.
    pub visibility_adaptive: u32,
    pub visibility_contrast: f32,
    /// Extra spatial shading positions a pixel may take.
    pub shading_adaptive: u32,
    /// Temporal shading samples per unit of visible time, at the pixel's own
    /// positions, where shading varies in time but not in space (0: no temporal
    /// refinement; else at least twice `shading_samples`, rounded to a multiple of it).
    pub shading_samples_adaptive: u32,
    /// Per-channel (R, G, B) shading contrast thresholds.
    pub shading_contrast: [f32; 3],
    pub seed: u64,
    pub pixel_filter: PixelFilter,
    pub temporal_filter: TemporalFilter,
    /// Shutter time of the instantaneous method.
    pub instant_time: f32,
    pub accel: AccelKind,
    /// Tile edge in pixels (does not change the image).
    pub tile_size: u32,
    /// Render to an error target (analytic method): each pixel takes samples until
    /// its estimated standard error is below this in every channel (absolute,
    /// linear units; DESIGN.md §5). 0: off (the fixed sample counts above).
    pub target_error: f32,
    /// The most shading evaluations (and positions) a pixel may take in
    /// target-error mode.
    pub max_samples: u32,
    /// Integrate in time in closed form the shading of objects moving in their own
    /// plane under fixed lighting (analytic method, DESIGN.md §5); `false` samples
    /// them in time like every other object.
    pub closed_form: bool,
}

impl Default for RenderSettings {
    fn default() -> Self {
        RenderSettings {
            width: 512,
            height: 512,
            method: Method::Analytic,
            spp: 16,
            visibility_samples: 1,
            shading_samples: 1,
            visibility_adaptive: 8,
            visibility_contrast: 0.1,
            shading_adaptive: 0,
            shading_samples_adaptive: 0,
            shading_contrast: [0.4, 0.3, 0.6],
            seed: 0,
            pixel_filter: PixelFilter { kind: PixelFilterKind::Box, width: 1.0 },
            temporal_filter: TemporalFilter::Box,
            instant_time: 0.5,
            accel: AccelKind::DEFAULT,
            tile_size: 32,
            target_error: 0.0,
            max_samples: 1024,
            closed_form: true,
        }
    }
}

impl RenderSettings {
    /// Samples per pixel of the method that runs: `visibility_samples` for the
    /// analytic method, `spp` for the others (for stats and headers).
    pub fn samples_per_pixel(&self) -> u32 {
        match self.method {
            Method::Analytic => self.visibility_samples,
            Method::Stochastic | Method::Instantaneous => self.spp,
        }
    }
}

/// An arbitrary output variable: extra EXR channels a scene (`[output] aovs`) or the
/// command line (`--aov`) can ask for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
pub enum Aov {
    /// `Z` (always written).
    #[serde(rename = "Z", alias = "z", alias = "depth")]
    Depth,
    #[serde(rename = "motion")]
    Motion,
    #[serde(rename = "id")]
    Id,
    #[serde(rename = "coverage")]
    Coverage,
    #[serde(rename = "samples")]
    Samples,
    /// Cryptomatte ID mattes of object names (`CryptoObject00.R` …).
    #[serde(rename = "cryptomatte")]
    Cryptomatte,
    /// Cryptomatte ID mattes of material names (`CryptoMaterial00.R` …).
    #[serde(rename = "cryptomatte_material")]
    CryptomatteMaterial,
    #[serde(rename = "error")]
    Error,
}

/// Which output variables are asked for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Aovs {
    /// `Z`: camera distance of the front-most surface, `inf` for background.
    pub depth: bool,
    /// `motion.X`, `motion.Y`: screen-space motion over the shutter, in pixels.
    pub motion: bool,
    /// `id`: object index of the front-most surface (`-1` background).
    pub id: bool,
    /// `coverage`: visible fraction of the shutter.
    pub coverage: bool,
    /// `samples.visibility`, `samples.shading`: sample counts per pixel.
    pub samples: bool,
    /// `CryptoObject00.R` …: Cryptomatte ranks of object names.
    pub cryptomatte: bool,
    /// `CryptoMaterial00.R` …: Cryptomatte ranks of material names.
    pub cryptomatte_material: bool,
    /// `error`: the estimated standard error of the pixel (target-error mode).
    pub error: bool,
}

impl Aovs {
    /// Asks for `aov` too.
    pub fn add(&mut self, aov: Aov) {
        match aov {
            Aov::Depth => self.depth = true,
            Aov::Motion => self.motion = true,
            Aov::Id => self.id = true,
            Aov::Coverage => self.coverage = true,
            Aov::Samples => self.samples = true,
            Aov::Cryptomatte => self.cryptomatte = true,
            Aov::CryptomatteMaterial => self.cryptomatte_material = true,
            Aov::Error => self.error = true,
        }
    }

    /// Whether a Cryptomatte layer is asked for (the methods then keep each
    /// sample's per-object coverage).
    pub fn any_cryptomatte(&self) -> bool {
        self.cryptomatte || self.cryptomatte_material
    }
}

/// The `[output]` table.
#[derive(Debug, Clone, PartialEq)]
pub struct Outputs {
    /// Default EXR path (the command line's `-o` wins), resolved against the
    /// scene's folder.
    pub path: Option<PathBuf>,
    /// Where `path` was written, for messages about it found after loading (the
    /// CLI checks output paths before rendering).
    pub path_origin: ValueOrigin,
    pub aovs: Aovs,
    /// Ranks of each Cryptomatte layer (`output.cryptomatte_ranks`, default 6).
    pub cryptomatte_ranks: usize,
    /// Per object of the scene, its material's name (the `CryptoMaterial` layer's
    /// names): a `[materials]` name, `<object>.material` for an inline material,
    /// the glTF material's name, `default` for an object without one.
    pub material_names: Vec<String>,
}

impl Default for Outputs {
    fn default() -> Self {
        Outputs {
            path: None,
            path_origin: ValueOrigin::default(),
            aovs: Aovs::default(),
            cryptomatte_ranks: crate::output::cryptomatte::DEFAULT_RANKS,
            material_names: Vec::new(),
        }
    }
}

/// Where a value of the scene came from: the scene file and line, or the `--set`
/// override that supplied it. For errors about a value that only the caller can
/// check (an output path), in the loader's format.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ValueOrigin {
    /// The scene file and the value's line (no line when a `--set` supplied it).
    pub at: Option<Location>,
    /// The dotted key, e.g. `output.path`.
    pub key: String,
    /// The command-line override that supplied it, as written (`--set key=value`),
    /// if one did.
    pub set: Option<String>,
    /// The value as written (a string value's text), for quoting it.
    pub text: String,
}

impl ValueOrigin {
    /// An [`Error::Invalid`] about the value: at its line, or naming the override.
    pub fn error(&self, message: impl std::fmt::Display) -> Error {
        let message = match &self.set {
            Some(o) => format!("{o}: {}: {message}", self.key),
            None => format!("{}: {message}", self.key),
        };
        Error::Invalid { at: self.at.clone(), message }
    }
}

// ---------------------------------------------------------------------------
// The file format

/// `pixel_filter = { type = "gaussian", width = 3 }`.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PixelFilterSpec {
    /// Default: box.
    #[serde(rename = "type")]
    pub kind: Option<PixelFilterKind>,
    /// Full support in pixels; defaults per kind (see the README).
    pub width: Option<Num>,
}

/// `temporal_filter = "box" | "tent" | { curve = [[t, w], ...] }`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TemporalFilterSpec {
    Box,
    Tent,
    Curve(Vec<[Num; 2]>),
}

/// The message for an integer beyond TOML's `i64`, which names the string form of
/// a larger seed.
pub(super) const INTEGER_RANGE: &str = "an integer beyond TOML's signed 64-bit range (at most 9223372036854775807); \
     a larger `seed` is written as a string of its digits, e.g. seed = \"18446744073709551615\"";

/// `render.seed`: any unsigned 64-bit integer. TOML integers are signed 64-bit, so a
/// seed of 2⁶³ or more is written as a string of its decimal digits
/// (`seed = "18446744073709551615"`); `--seed` takes any as a number.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Seed(pub u64);

impl<'de> Deserialize<'de> for Seed {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Seed, D::Error> {
        struct V;
        impl serde::de::Visitor<'_> for V {
            type Value = Seed;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("an unsigned 64-bit integer (a number, or its decimal digits as a string beyond 2^63 - 1)")
            }
            fn visit_u64<E: serde::de::Error>(self, v: u64) -> std::result::Result<Seed, E> {
                // `toml` reads integers up to u64::MAX, toml_edit (the `--set` path)
                // only TOML's i64: one rule for both, the string form beyond.
                if i64::try_from(v).is_err() {
                    return Err(E::custom(INTEGER_RANGE));
                }
                Ok(Seed(v))
            }
            fn visit_u128<E: serde::de::Error>(self, _: u128) -> std::result::Result<Seed, E> {
                Err(E::custom(INTEGER_RANGE))
            }
            fn visit_i128<E: serde::de::Error>(self, _: i128) -> std::result::Result<Seed, E> {
                Err(E::custom(INTEGER_RANGE))
            }
            fn visit_i64<E: serde::de::Error>(self, v: i64) -> std::result::Result<Seed, E> {
                u64::try_from(v).map(Seed).map_err(|_| E::invalid_value(serde::de::Unexpected::Signed(v), &self))
            }
            fn visit_str<E: serde::de::Error>(self, v: &str) -> std::result::Result<Seed, E> {
                // Digits only (no sign, no spaces): what u64's FromStr takes but `+`.
                if v.is_empty() || !v.bytes().all(|b| b.is_ascii_digit()) {
                    return Err(E::invalid_value(serde::de::Unexpected::Str(v), &self));
                }
                v.parse().map(Seed).map_err(|_| {
                    E::custom(format!("seed {v} is beyond the largest unsigned 64-bit integer, {}", u64::MAX))
                })
            }
        }
        d.deserialize_any(V)
    }
}

/// The `[render]` table; every key optional.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RenderSpec {
    pub width: Option<u32>,
    pub height: Option<u32>,
    pub method: Option<Method>,
    pub spp: Option<u32>,
    pub visibility_samples: Option<u32>,
    pub shading_samples: Option<u32>,
    pub visibility_adaptive: Option<u32>,
    pub visibility_contrast: Option<Num>,
    pub shading_adaptive: Option<u32>,
    pub shading_samples_adaptive: Option<u32>,
    pub shading_contrast: Option<Splat3>,
    pub seed: Option<Seed>,
    pub pixel_filter: Option<PixelFilterSpec>,
    pub temporal_filter: Option<TemporalFilterSpec>,
    pub instant_time: Option<Num>,
    pub accel: Option<AccelKind>,
    pub tile_size: Option<u32>,
    pub target_error: Option<Num>,
    pub max_samples: Option<u32>,
    pub closed_form: Option<bool>,
    /// The frame being rendered (scene time of its start); the shutter is relative
    /// to it. `staa render --frames` renders other frames of the same loaded scene.
    pub frame: Option<Num>,
    /// Scene frames per second of glTF time (default 24): glTF time `τ` is scene
    /// time `τ · fps`.
    pub fps: Option<Num>,
}

#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutputSpec {
    pub path: Option<String>,
    pub aovs: Option<Vec<Aov>>,
    /// Ranks per Cryptomatte layer, 1 to 128 (default 6).
    pub cryptomatte_ranks: Option<u32>,
}

// ---------------------------------------------------------------------------
// Loading

/// The least memory the sample lists of one tile take: the tile (clipped to the
/// image), grown by the pixel filter's apron and the analytic method's two rings of
/// neighbours, times `samples` per pixel.
pub fn tile_sample_bytes(s: &RenderSettings, samples: u64) -> u64 {
    let apron = crate::math::filter::Spatial::new(s.pixel_filter).apron() as u64;
    let ring = if s.method == Method::Analytic { 2 } else { 0 };
    let side = |n: u32| (s.tile_size.min(n) as u64 + 2 * (apron + ring)).min(n as u64);
    side(s.width) * side(s.height) * samples * SAMPLE_BYTES
}

/// `[render]` checked and defaulted.
pub(super) fn load_settings(ld: &Loader, r: &RenderSpec, path: &KeyPath) -> Result<RenderSettings> {
    let d = RenderSettings::default();
    let width = ld.positive(r.width, d.width, &path.key("width"))?;
    let height = ld.positive(r.height, d.height, &path.key("height"))?;
    let frame_gib = |w: u32, h: u32| frame_bytes(w as u64 * h as u64, DEFAULT_CHANNELS, false, false) as f64 / GIB;
    let least = frame_bytes(1, DEFAULT_CHANNELS, false, false);
    for (v, k) in [(width, "width"), (height, "height")] {
        if v > MAX_RESOLUTION {
            return Err(ld.err(
                &path.key(k),
                format!(
                    "{v} pixels: at most {MAX_RESOLUTION} per side ({width} × {height} would need {:.1} GiB \
                     for the frame with the 5 default channels alone, {least} bytes per pixel)",
                    frame_gib(width, height)
                ),
            ));
        }
    }
    let pixels = width as u64 * height as u64;
    let key = path.key(if r.height.is_some() { "height" } else { "width" });
    if pixels > MAX_PIXELS {
        return Err(ld.err(
            &key,
            format!(
                "{width} × {height} = {pixels} pixels would need {:.1} GiB for the frame with the 5 default \
                 channels alone ({least} bytes per pixel); at most {MAX_PIXELS} pixels",
                frame_gib(width, height)
            ),
        ));
    }
    check_frame_bytes(&format!("{width} × {height} pixels"), pixels, DEFAULT_CHANNELS, false, false)
        .map_err(|m| ld.err(&key, m))?;
    let count = |v: Option<u32>, default: u32, min: u32, max: u32, k: &str| -> Result<u32> {
        match v {
            Some(v) if v < min => Err(ld.err(&path.key(k), format!("must be at least {min}"))),
            Some(v) if v > max => Err(ld.err(&path.key(k), format!("{v}: at most {max}"))),
            Some(v) => Ok(v),
            None => Ok(default),
        }
    };
    let spp = count(r.spp, d.spp, 1, MAX_SAMPLES, "spp")?;
    let visibility_samples = count(r.visibility_samples, d.visibility_samples, 1, MAX_SAMPLES, "visibility_samples")?;
    let shading_samples = count(r.shading_samples, d.shading_samples, 1, MAX_SAMPLES, "shading_samples")?;
    let shading_adaptive = count(r.shading_adaptive, d.shading_adaptive, 0, MAX_SAMPLES, "shading_adaptive")?;
    let shading_samples_adaptive =
        count(r.shading_samples_adaptive, d.shading_samples_adaptive, 0, MAX_SAMPLES, "shading_samples_adaptive")?;
    let tile_size = count(r.tile_size, d.tile_size, 1, MAX_RESOLUTION, "tile_size")?;
    let max_samples = count(r.max_samples, d.max_samples, 1, MAX_SAMPLES, "max_samples")?;
    let target_error = match r.target_error {
        Some(n) if !(n.0.is_finite() && n.0 >= 0.0) => {
            return Err(ld.err(&path.key("target_error"), format!("{}: must be a finite number >= 0 (0: off)", n.0)))
        }
        Some(n) => n.0 as f32,
        // The clean default (DESIGN.md §5): target-error mode, unless the scene
        // or the command line fixes a sample count of the analytic method.
        None if r.method.unwrap_or(d.method) == Method::Analytic && !fixes_counts(r) => DEFAULT_TARGET_ERROR,
        None => d.target_error,
    };
    // Target-error mode refines where its estimate asks, at object edges too (the
    // missed-edge floor reads the neighbours): the contrast-driven extra positions
    // are only taken there when the scene asks for them.
    let adaptive_default = if target_error > 0.0 && r.method.unwrap_or(d.method) == Method::Analytic { 0 } else { d.visibility_adaptive };
    let visibility_adaptive = count(r.visibility_adaptive, adaptive_default, 0, MAX_SAMPLES, "visibility_adaptive")?;
    let contrast = |v: Option<Num>, def: f32, k: &str| -> Result<f32> {
        match v {
            Some(n) => Ok(ld.non_negative(n.0, &path.key(k))? as f32),
            None => Ok(def),
        }
    };
    let shading_contrast = match &r.shading_contrast {
        Some(c) => ld.non_negative3(c.dvec3(), &path.key("shading_contrast"))?.as_vec3().to_array(),
        None => d.shading_contrast,
    };
    let pixel_filter = match &r.pixel_filter {
        None => d.pixel_filter,
        Some(p) => {
            let kind = p.kind.unwrap_or(PixelFilterKind::Box);
            let width = p.width.map_or(kind.default_width(), |w| w.0);
            if !(width > 0.0 && width <= 64.0) {
                return Err(ld.err(
                    &path.key("pixel_filter").key("width"),
                    format!("filter width {width}: must be in (0, 64] pixels"),
                ));
            }
            PixelFilter { kind, width: width as f32 }
        }
    };
    let temporal_filter = match &r.temporal_filter {
        None => d.temporal_filter.clone(),
        Some(TemporalFilterSpec::Box) => TemporalFilter::Box,
        Some(TemporalFilterSpec::Tent) => TemporalFilter::Tent,
        Some(TemporalFilterSpec::Curve(points)) => {
            TemporalFilter::Curve(curve(ld, points, &path.key("temporal_filter").key("curve"))?)
        }
    };
    let instant_time = match r.instant_time {
        Some(n) if !(0.0..=1.0).contains(&n.0) => {
            return Err(ld.err(&path.key("instant_time"), format!("{}: must be in [0, 1]", n.0)))
        }
        Some(n) => n.0 as f32,
        None => d.instant_time,
    };
    let settings = RenderSettings {
        width,
        height,
        method: r.method.unwrap_or(d.method),
        spp,
        visibility_samples,
        shading_samples,
        visibility_adaptive,
        visibility_contrast: contrast(r.visibility_contrast, d.visibility_contrast, "visibility_contrast")?,
        shading_adaptive,
        shading_samples_adaptive,
        shading_contrast,
        seed: r.seed.map_or(d.seed, |s| s.0),
        pixel_filter,
        temporal_filter,
        instant_time,
        accel: r.accel.unwrap_or(d.accel),
        tile_size,
        target_error,
        max_samples,
        closed_form: r.closed_form.unwrap_or(d.closed_form),
    };
    tile_memory(ld, &settings, r, path)?;
    Ok(settings)
}

/// Whether `[render]` sets one of the analytic method's fixed sample counts
/// (then `target_error` defaults to 0: those counts, as written).
fn fixes_counts(r: &RenderSpec) -> bool {
    [r.visibility_samples, r.shading_samples, r.visibility_adaptive, r.shading_adaptive, r.shading_samples_adaptive]
        .iter()
        .any(Option::is_some)
}

/// Refuses sample counts whose per-tile sample lists would not fit in
/// [`MAX_TILE_SAMPLE_BYTES`], before anything is allocated.
fn tile_memory(ld: &Loader, s: &RenderSettings, r: &RenderSpec, path: &KeyPath) -> Result<()> {
    let (samples, keys): (u64, &[&str]) = match s.method {
        Method::Stochastic | Method::Instantaneous => (s.spp as u64, &["spp"]),
        // Target-error mode: at most `max_samples` positions beyond the initial ones.
        Method::Analytic if s.target_error > 0.0 => (
            s.visibility_samples.max(2) as u64 + s.visibility_adaptive as u64 + s.max_samples as u64,
            &["visibility_samples", "visibility_adaptive", "max_samples"],
        ),
        Method::Analytic => (
            s.visibility_samples as u64 + s.visibility_adaptive as u64 + s.shading_adaptive as u64,
            &["visibility_samples", "visibility_adaptive", "shading_adaptive"],
        ),
    };
    let bytes = tile_sample_bytes(s, samples);
    if bytes <= MAX_TILE_SAMPLE_BYTES {
        return Ok(());
    }
    // Name the key the user wrote (the last one, if several), else the table.
    let written = [&["tile_size"][..], keys].concat();
    let key = written.iter().rev().find(|k| match **k {
        "tile_size" => r.tile_size.is_some(),
        "spp" => r.spp.is_some(),
        "visibility_samples" => r.visibility_samples.is_some(),
        "visibility_adaptive" => r.visibility_adaptive.is_some(),
        "max_samples" => r.max_samples.is_some(),
        _ => r.shading_adaptive.is_some(),
    });
    let at = key.map_or(path.clone(), |k| path.key(k));
    let (tw, th) = (s.tile_size.min(s.width), s.tile_size.min(s.height));
    Err(ld.err(
        &at,
        format!(
            "{samples} samples per pixel in tiles of {tw} × {th} pixels would need {:.1} GiB of samples \
             per tile being rendered (at least {SAMPLE_BYTES} bytes each, filter apron included); at most \
             {:.0} GiB: lower render.tile_size or the sample counts",
            bytes as f64 / GIB,
            MAX_TILE_SAMPLE_BYTES as f64 / GIB
        ),
    ))
}

/// A shutter curve: `(t, weight)` points from `t = 0` to `t = 1`, `t` not
/// decreasing, weights `>= 0` and not all zero.
fn curve(ld: &Loader, points: &[[Num; 2]], path: &KeyPath) -> Result<Vec<(f32, f32)>> {
    if points.len() < 2 {
        return Err(ld.err(path, "a shutter curve needs at least 2 points [t, weight]"));
    }
    for (i, p) in points.iter().enumerate() {
        let (t, w) = (p[0].0, p[1].0);
        if !(0.0..=1.0).contains(&t) {
            return Err(ld.err(&path.index(i), format!("t = {t}: must be in [0, 1]")));
        }
        if w < 0.0 {
            return Err(ld.err(&path.index(i), format!("weight {w} must not be negative")));
        }
        if i > 0 && t < points[i - 1][0].0 {
            return Err(ld.err(&path.index(i), "points must be sorted by t"));
        }
    }
    if points[0][0].0 != 0.0 || points[points.len() - 1][0].0 != 1.0 {
        return Err(ld.err(path, "a shutter curve must start at t = 0 and end at t = 1"));
    }
    if points.iter().all(|p| p[1].0 == 0.0) {
        return Err(ld.err(path, "a shutter curve needs a positive weight somewhere"));
    }
    Ok(points.iter().map(|p| (p[0].0 as f32, p[1].0 as f32)).collect())
}

/// `[output]`: the default path (relative to the scene file) and the AOVs.
pub(super) fn load_outputs(ld: &Loader, o: &OutputSpec) -> Result<Outputs> {
    use crate::output::cryptomatte::{DEFAULT_RANKS, MAX_RANKS};
    let mut aovs = Aovs::default();
    for a in o.aovs.iter().flatten() {
        aovs.add(*a);
    }
    let key = KeyPath::root().key("output").key("path");
    let (at, set) = ld.src.location(&key);
    let path_origin = ValueOrigin {
        at: Some(at),
        key: key.to_string(),
        set: set.map(|o| o.origin.clone()),
        text: o.path.clone().unwrap_or_default(),
    };
    let cryptomatte_ranks = match o.cryptomatte_ranks {
        None => DEFAULT_RANKS,
        Some(n) if n >= 1 && n as usize <= MAX_RANKS => n as usize,
        Some(n) => {
            return Err(ld.err(
                &KeyPath::root().key("output").key("cryptomatte_ranks"),
                format!("{n} ranks: a Cryptomatte layer has 1 to {MAX_RANKS}"),
            ))
        }
    };
    Ok(Outputs {
        path: o.path.as_deref().map(|p| ld.src.resolve(p)),
        path_origin,
        aovs,
        cryptomatte_ranks,
        material_names: Vec::new(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::load::tests::load;

    #[test]
    fn documented_tile_limits_hold() {
        // scenes/README.md, Limits: with the box filter, spp = 65536 fits 20 × 20 tiles,
        // the largest analytic counts together fit 7 × 7; one pixel more does not.
        let fits = |method, tile_size, samples| {
            let s = RenderSettings { method, tile_size, ..RenderSettings::default() };
            tile_sample_bytes(&s, samples) <= MAX_TILE_SAMPLE_BYTES
        };
        assert!(fits(Method::Stochastic, 20, 65536) && !fits(Method::Stochastic, 21, 65536));
        assert!(fits(Method::Analytic, 7, 3 * 65536) && !fits(Method::Analytic, 8, 3 * 65536));
        // A tile larger than the image is the image.
        let s = RenderSettings { width: 4, height: 2, tile_size: 32768, ..RenderSettings::default() };
        assert_eq!(tile_sample_bytes(&s, 1), 8 * SAMPLE_BYTES);
        // Each count alone, and the sum, are checked; the error names the key.
        let e = load("[render]\nvisibility_adaptive = 65536\n").unwrap_err().to_string();
        assert!(e.contains(":2:") && e.contains("render.visibility_adaptive") && e.contains("GiB"), "{e}");
        assert!(load("[render]\nwidth = 4\nheight = 4\nvisibility_adaptive = 65536\n").is_ok());
        let e = load("[render]\nshading_samples = 65537\n").unwrap_err().to_string();
        assert!(e.contains("at most 65536"), "{e}");
    }
}
