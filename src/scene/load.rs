//! Loading a parsed scene into render space (DESIGN.md §1).
//!
//! [`load_scene`] reads the file, applies `--set` overrides, deserializes it
//! ([`super::parse`]), checks everything serde cannot, reads the OBJ and PNG files it
//! references (relative to the scene file), and bakes all motion into render space:
//!
//! * Shutter time `t ∈ [0, 1]` is scene time `frame + open + t (close - open)`, with
//!   `frame = render.frame` (default 0; `staa render --frames` sets it per frame), so
//!   the shutter is relative to the frame and keys are in frames.
//! * The camera (`K_cam` segments) and each object (`K_obj`) are sampled at their own
//!   uniform keys; an object's render-space keys are uniform at `t_k = k / K` with
//!   `K = lcm(K_obj if it moves in the world, K_cam if the camera moves)`, and a
//!   vertex at key `k` is `camera_from_world(t_k) · world_from_object(t_k) · local_k`,
//!   each factor interpolated linearly between its own samples where `t_k` falls
//!   between them (see [`super::motion`]). Lights are keyed the same way.
//! * A mesh or light whose render-space keys are all identical keeps a single key.
//!
//! Every problem is an [`Error::Invalid`] at the scene file and line of the value (or
//! naming the `--set` override that supplied it); a scene file that cannot be read is
//! an [`Error::Io`]. This module reads files; it writes nothing.

use super::obj::parse_obj;
use super::parse::{
    read_document, AccelSpec, AlbedoSpec, AovSpec, CameraSpec, LightKindSpec, LightSpec, MaterialRef, MaterialSpec,
    MethodSpec, Num, ObjectSpec, PixelFilterKindSpec, RenderSpec, RotateSpec, SceneFile, ShapeSpec, Splat3,
    TemporalFilterSpec, Vec3Spec,
};
use super::shapes::{self, LocalMesh};
use super::source::{KeyPath, Source};
use super::texture::load_png;
use super::{
    AccelKind, Albedo, Aovs, Camera, Light, LightKey, LightKind, Material, Method, Object, Outputs, PixelFilter,
    PixelFilterKind, RenderSettings, Rgb, Scene, Specular, TemporalFilter, Texture,
};
use crate::geometry::{
    collapse_static, lerp3, locate, normal_matrix, AxisAngle, Bake, CameraKey, CameraKeys, Keyframe, MotionMesh,
    Shutter, TooManyKeys, Track, TransformKey, MAX_TIME_STEPS,
};
use crate::{Error, Result};
use glam::{DAffine3, DVec3, Vec2, Vec3};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Largest image side accepted.
pub const MAX_RESOLUTION: u32 = 32768;
/// Largest image accepted, in pixels.
pub const MAX_PIXELS: u64 = 1 << 28;
/// Largest `motion_segments` (Embree takes at most [`MAX_TIME_STEPS`] keys).
pub const MAX_SEGMENTS: u32 = MAX_TIME_STEPS as u32 - 1;
/// Largest per-pixel sample count (`spp`, `visibility_samples`, `shading_samples`)
/// and largest adaptive budget (`visibility_adaptive`, `shading_adaptive`).
pub const MAX_SAMPLES: u32 = 1 << 16;
/// Bytes per pixel of the frame's five float channels (R, G, B, A, Z): the least an
/// image needs, quoted when a resolution is refused.
pub const FRAME_BYTES_PER_PIXEL: u64 = 5 * 4;
/// The least memory one reconstructed sample takes (`render::film::Sample`: film
/// position, RGB, alpha, depth, id, motion).
pub const SAMPLE_BYTES: u64 = 40;
/// Largest memory the sample lists of one tile (with its filter apron) may take;
/// every rendering thread holds one tile at a time.
pub const MAX_TILE_SAMPLE_BYTES: u64 = 1 << 30;
/// Largest scene file read, in bytes (the geometry lives in OBJ files).
pub const MAX_SCENE_BYTES: u64 = 256 << 20;
/// Largest sphere, in vertices (`(rings + 1) (sectors + 1)`), e.g. 2048 × 2046.
pub const MAX_SPHERE_VERTICES: u64 = 1 << 22;
/// Largest render-space geometry of a scene (vertex positions and normals at every
/// motion key, rest positions, uvs, triangles), in bytes.
pub const MAX_GEOMETRY_BYTES: u64 = 4 << 30;
const GIB: f64 = (1u64 << 30) as f64;

/// The least memory the sample lists of one tile take: the tile (clipped to the
/// image), grown by the pixel filter's apron and the analytic method's two rings of
/// neighbours, times `samples` per pixel.
pub fn tile_sample_bytes(s: &RenderSettings, samples: u64) -> u64 {
    let apron = crate::math::filter::Spatial::new(s.pixel_filter).apron() as u64;
    let ring = if s.method == Method::Analytic { 2 } else { 0 };
    let side = |n: u32| (s.tile_size.min(n) as u64 + 2 * (apron + ring)).min(n as u64);
    side(s.width) * side(s.height) * samples * SAMPLE_BYTES
}

/// Default vertical field of view: `2 atan(1/2)`, the paper scenes' camera.
pub const DEFAULT_FOV_DEGREES: f64 = 53.13010235415598;

/// Reads, parses and loads the scene file at `path`, applying `--set key=value`
/// overrides (dotted keys into the scene document) before validation.
///
/// A missing or unreadable scene file is [`Error::Io`]; everything else wrong with
/// the input is [`Error::Invalid`] with the file and, where there is one, the line.
pub fn load_scene(path: &Path, overrides: &[(String, String)]) -> Result<Scene> {
    let bytes = read_capped(path, MAX_SCENE_BYTES).map_err(|e| Error::io(path, e))?;
    let Some(bytes) = bytes else {
        return Err(Error::invalid_at(
            path,
            None,
            format!("the scene file is larger than {} MiB: is it a scene?", MAX_SCENE_BYTES >> 20),
        ));
    };
    let text = String::from_utf8(bytes).map_err(|e| {
        let line = super::source::line_of_offset(&String::from_utf8_lossy(e.as_bytes()), e.utf8_error().valid_up_to());
        Error::invalid_at(path, Some(line), "the scene file is not valid UTF-8")
    })?;
    load_scene_str(path, &text, overrides)
}

/// Reads at most `limit` bytes of `path`: `None` if it has more. A scene may come
/// from a pipe (`/dev/stdin`), so this does not ask for a regular file, but a
/// device that never ends (`/dev/zero`) stops at the limit.
fn read_capped(path: &Path, limit: u64) -> std::io::Result<Option<Vec<u8>>> {
    use std::io::Read;
    let mut bytes = Vec::new();
    std::fs::File::open(path)?.take(limit + 1).read_to_end(&mut bytes)?;
    Ok((bytes.len() as u64 <= limit).then_some(bytes))
}

/// Reads a file the scene references (OBJ): regular files only, so that a device
/// or a pipe (`/dev/zero`, `/dev/stdin`) is an error instead of a hang or an
/// allocation failure. The error is a sentence without the path.
pub(crate) fn read_regular_file(file: &Path) -> std::result::Result<Vec<u8>, String> {
    let meta = std::fs::metadata(file).map_err(|e| e.to_string())?;
    if !meta.is_file() {
        return Err(if meta.is_dir() { "it is a directory".into() } else { "it is not a regular file".into() });
    }
    std::fs::read(file).map_err(|e| e.to_string())
}

/// Loads scene `text` as if read from `path` (which names it in messages and anchors
/// relative OBJ/PNG paths).
pub fn load_scene_str(path: &Path, text: &str, overrides: &[(String, String)]) -> Result<Scene> {
    let (doc, src) = read_document(path, text, overrides)?;
    Loader { src, geometry_bytes: 0, textures: HashMap::new(), objs: HashMap::new() }.load(&doc)
}

struct Loader {
    src: Source,
    /// Render-space geometry of the objects loaded so far, in bytes.
    geometry_bytes: u64,
    textures: HashMap<PathBuf, Arc<Texture>>,
    objs: HashMap<PathBuf, Arc<LocalMesh>>,
}

/// A light at one key, in world space (unused fields are zero).
#[derive(Debug, Clone, Copy, PartialEq)]
struct LightState {
    position: DVec3,
    /// Sun: towards the light; spot: the cone axis. Not necessarily unit length
    /// between keys; normalised when sampled.
    direction: DVec3,
    intensity: DVec3,
}

impl LightState {
    fn lerp(a: &LightState, b: &LightState, u: f64) -> LightState {
        LightState {
            position: lerp3(a.position, b.position, u),
            direction: lerp3(a.direction, b.direction, u),
            intensity: lerp3(a.intensity, b.intensity, u),
        }
    }
}

/// A light track evaluates to the light's state, every component linear between keys.
impl Keyframe for LightState {
    type Value = LightState;
    fn value(&self) -> LightState {
        *self
    }
    fn lerp(a: &Self, b: &Self, u: f64) -> LightState {
        LightState::lerp(a, b, u)
    }
}

fn v3(a: &Vec3Spec) -> DVec3 {
    DVec3::new(a[0].0, a[1].0, a[2].0)
}

fn s3(a: &Splat3) -> DVec3 {
    DVec3::from_array(a.0)
}

fn rgb(v: DVec3) -> Rgb {
    v.as_vec3()
}

fn fmt3(v: DVec3) -> String {
    format!("[{}, {}, {}]", v.x, v.y, v.z)
}

impl Loader {
    fn err(&self, path: &KeyPath, message: impl std::fmt::Display) -> Error {
        self.src.error(path, message)
    }

    fn load(mut self, doc: &SceneFile) -> Result<Scene> {
        let root = KeyPath::root();
        let settings = self.settings(&doc.render, &root.key("render"))?;
        let shutter = self.shutter(doc)?;
        let (camera, cam) = self.camera(&doc.camera, &shutter)?;

        // Every named material is checked (and its texture read), used or not.
        for (name, spec) in &doc.materials {
            self.material(spec, &root.key("materials").key(name), None, None)?;
        }

        let mut objects = Vec::with_capacity(doc.objects.len());
        let mut names: HashMap<String, usize> = HashMap::new();
        for (i, spec) in doc.objects.iter().enumerate() {
            let obj = self.object(doc, i, spec, &shutter, &cam)?;
            if let Some(first) = names.insert(obj.name.clone(), i) {
                return Err(self.err(
                    &root.key("objects").index(i).key("name"),
                    format!("object name `{}` is already used by object {first}", obj.name),
                ));
            }
            objects.push(obj);
        }

        let mut lights = Vec::with_capacity(doc.lights.len());
        for (i, spec) in doc.lights.iter().enumerate() {
            lights.push(self.light(i, spec, &shutter, &cam)?);
        }

        let background = match &doc.background {
            Some(b) => self.non_negative3(s3(b), &root.key("background"))?,
            None => DVec3::ZERO,
        };
        let outputs = self.outputs(doc);

        Ok(Scene {
            source: self.src.file.clone(),
            camera,
            shutter,
            objects,
            lights,
            background: rgb(background),
            settings,
            outputs,
        })
    }

    // -----------------------------------------------------------------------
    // Small checks

    fn positive(&self, v: Option<u32>, default: u32, path: &KeyPath) -> Result<u32> {
        match v {
            Some(0) => Err(self.err(path, "must be at least 1")),
            Some(v) => Ok(v),
            None => Ok(default),
        }
    }

    fn segments(&self, v: Option<u32>, path: &KeyPath) -> Result<u32> {
        let k = self.positive(v, 1, path)?;
        if k > MAX_SEGMENTS {
            return Err(self.err(
                path,
                format!(
                    "{k} motion segments: at most {MAX_SEGMENTS} (Embree takes at most {MAX_TIME_STEPS} time steps)"
                ),
            ));
        }
        Ok(k)
    }

    fn non_negative(&self, v: f64, path: &KeyPath) -> Result<f64> {
        if v < 0.0 {
            Err(self.err(path, format!("must not be negative, found {v}")))
        } else {
            Ok(v)
        }
    }

    fn non_negative3(&self, v: DVec3, path: &KeyPath) -> Result<DVec3> {
        if v.min_element() < 0.0 {
            Err(self.err(path, format!("must not be negative, found {}", fmt3(v))))
        } else {
            Ok(v)
        }
    }

    fn unit(&self, v: DVec3, path: &KeyPath) -> Result<DVec3> {
        let l = v.length();
        if l == 0.0 || !l.is_finite() {
            Err(self.err(path, format!("must be a non-zero vector, found {}", fmt3(v))))
        } else {
            Ok(v / l)
        }
    }

    /// Key times must increase strictly.
    fn sorted_times(&self, times: &[Num], path: impl Fn(usize) -> KeyPath) -> Result<Vec<f64>> {
        for i in 1..times.len() {
            if times[i].0 <= times[i - 1].0 {
                return Err(self.err(
                    &path(i),
                    format!(
                        "keys must be sorted by strictly increasing time: {} follows {}",
                        times[i].0,
                        times[i - 1].0
                    ),
                ));
            }
        }
        Ok(times.iter().map(|t| t.0).collect())
    }

    // -----------------------------------------------------------------------
    // [render], [shutter], [output]

    fn settings(&self, r: &RenderSpec, path: &KeyPath) -> Result<RenderSettings> {
        let d = RenderSettings::default();
        let width = self.positive(r.width, d.width, &path.key("width"))?;
        let height = self.positive(r.height, d.height, &path.key("height"))?;
        let frame_gib = |w: u32, h: u32| w as f64 * h as f64 * FRAME_BYTES_PER_PIXEL as f64 / GIB;
        for (v, k) in [(width, "width"), (height, "height")] {
            if v > MAX_RESOLUTION {
                return Err(self.err(
                    &path.key(k),
                    format!(
                        "{v} pixels: at most {MAX_RESOLUTION} per side ({width} × {height} would need {:.1} GiB \
                         for the frame's 5 float channels alone)",
                        frame_gib(width, height)
                    ),
                ));
            }
        }
        let pixels = width as u64 * height as u64;
        if pixels > MAX_PIXELS {
            return Err(self.err(
                &path.key(if r.height.is_some() { "height" } else { "width" }),
                format!(
                    "{width} × {height} = {pixels} pixels would need {:.1} GiB for the frame's 5 float channels \
                     alone; at most {MAX_PIXELS} pixels",
                    frame_gib(width, height)
                ),
            ));
        }
        let method = match r.method {
            None => d.method,
            Some(MethodSpec::Analytic) => Method::Analytic,
            Some(MethodSpec::Stochastic) => Method::Stochastic,
            Some(MethodSpec::Instantaneous) => Method::Instantaneous,
        };
        let count = |v: Option<u32>, default: u32, min: u32, max: u32, k: &str| -> Result<u32> {
            match v {
                Some(v) if v < min => Err(self.err(&path.key(k), format!("must be at least {min}"))),
                Some(v) if v > max => Err(self.err(&path.key(k), format!("{v}: at most {max}"))),
                Some(v) => Ok(v),
                None => Ok(default),
            }
        };
        let spp = count(r.spp, d.spp, 1, MAX_SAMPLES, "spp")?;
        let visibility_samples =
            count(r.visibility_samples, d.visibility_samples, 1, MAX_SAMPLES, "visibility_samples")?;
        let shading_samples = count(r.shading_samples, d.shading_samples, 1, MAX_SAMPLES, "shading_samples")?;
        let visibility_adaptive =
            count(r.visibility_adaptive, d.visibility_adaptive, 0, MAX_SAMPLES, "visibility_adaptive")?;
        let shading_adaptive = count(r.shading_adaptive, d.shading_adaptive, 0, MAX_SAMPLES, "shading_adaptive")?;
        let shading_samples_adaptive =
            count(r.shading_samples_adaptive, d.shading_samples_adaptive, 0, MAX_SAMPLES, "shading_samples_adaptive")?;
        let tile_size = count(r.tile_size, d.tile_size, 1, MAX_RESOLUTION, "tile_size")?;
        let contrast = |v: Option<Num>, def: f32, k: &str| -> Result<f32> {
            match v {
                Some(n) => Ok(self.non_negative(n.0, &path.key(k))? as f32),
                None => Ok(def),
            }
        };
        let shading_contrast = match &r.shading_contrast {
            Some(c) => self.non_negative3(s3(c), &path.key("shading_contrast"))?.as_vec3().to_array(),
            None => d.shading_contrast,
        };
        let pixel_filter = match &r.pixel_filter {
            None => d.pixel_filter,
            Some(p) => {
                let (kind, default_width) = match p.kind.unwrap_or(PixelFilterKindSpec::Box) {
                    PixelFilterKindSpec::Box => (PixelFilterKind::Box, 1.0),
                    PixelFilterKindSpec::Triangle => (PixelFilterKind::Triangle, 2.0),
                    PixelFilterKindSpec::Gaussian => (PixelFilterKind::Gaussian, 3.0),
                    PixelFilterKindSpec::Mitchell => (PixelFilterKind::Mitchell, 4.0),
                };
                let width = p.width.map_or(default_width, |w| w.0);
                if !(width > 0.0 && width <= 64.0) {
                    return Err(self.err(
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
                TemporalFilter::Curve(self.curve(points, &path.key("temporal_filter").key("curve"))?)
            }
        };
        let instant_time = match r.instant_time {
            Some(n) if !(0.0..=1.0).contains(&n.0) => {
                return Err(self.err(&path.key("instant_time"), format!("{}: must be in [0, 1]", n.0)))
            }
            Some(n) => n.0 as f32,
            None => d.instant_time,
        };
        let settings = RenderSettings {
            width,
            height,
            method,
            spp,
            visibility_samples,
            shading_samples,
            visibility_adaptive,
            visibility_contrast: contrast(r.visibility_contrast, d.visibility_contrast, "visibility_contrast")?,
            shading_adaptive,
            shading_samples_adaptive,
            shading_contrast,
            seed: r.seed.unwrap_or(d.seed),
            pixel_filter,
            temporal_filter,
            instant_time,
            accel: match r.accel {
                None => d.accel,
                Some(AccelSpec::Embree) => AccelKind::Embree,
                Some(AccelSpec::Bvh) => AccelKind::Bvh,
                Some(AccelSpec::Brute) => AccelKind::BruteForce,
            },
            tile_size,
        };
        self.tile_memory(&settings, r, path)?;
        Ok(settings)
    }

    /// Refuses sample counts whose per-tile sample lists would not fit in
    /// [`MAX_TILE_SAMPLE_BYTES`], before anything is allocated.
    fn tile_memory(&self, s: &RenderSettings, r: &RenderSpec, path: &KeyPath) -> Result<()> {
        let (samples, keys): (u64, &[&str]) = match s.method {
            Method::Stochastic | Method::Instantaneous => (s.spp as u64, &["spp"]),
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
            _ => r.shading_adaptive.is_some(),
        });
        let at = key.map_or(path.clone(), |k| path.key(k));
        let (tw, th) = (s.tile_size.min(s.width), s.tile_size.min(s.height));
        Err(self.err(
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
    fn curve(&self, points: &[[Num; 2]], path: &KeyPath) -> Result<Vec<(f32, f32)>> {
        if points.len() < 2 {
            return Err(self.err(path, "a shutter curve needs at least 2 points [t, weight]"));
        }
        for (i, p) in points.iter().enumerate() {
            let (t, w) = (p[0].0, p[1].0);
            if !(0.0..=1.0).contains(&t) {
                return Err(self.err(&path.index(i), format!("t = {t}: must be in [0, 1]")));
            }
            if w < 0.0 {
                return Err(self.err(&path.index(i), format!("weight {w} must not be negative")));
            }
            if i > 0 && t < points[i - 1][0].0 {
                return Err(self.err(&path.index(i), "points must be sorted by t"));
            }
        }
        if points[0][0].0 != 0.0 || points[points.len() - 1][0].0 != 1.0 {
            return Err(self.err(path, "a shutter curve must start at t = 0 and end at t = 1"));
        }
        if points.iter().all(|p| p[1].0 == 0.0) {
            return Err(self.err(path, "a shutter curve needs a positive weight somewhere"));
        }
        Ok(points.iter().map(|p| (p[0].0 as f32, p[1].0 as f32)).collect())
    }

    /// The shutter in absolute scene time: `[shutter]` is relative to `render.frame`.
    fn shutter(&self, doc: &SceneFile) -> Result<Shutter> {
        let frame = doc.render.frame.map_or(0.0, |n| n.0);
        let open = doc.shutter.open.map_or(0.0, |n| n.0);
        let close = doc.shutter.close.map_or(1.0, |n| n.0);
        if close < open {
            return Err(self.err(
                &KeyPath::root().key("shutter").key("close"),
                format!("the shutter closes ({close}) before it opens ({open})"),
            ));
        }
        if !(close - open).is_finite() {
            return Err(self.err(
                &KeyPath::root().key("shutter").key("close"),
                format!("the shutter length {close} - {open} is too large"),
            ));
        }
        if frame == 0.0 {
            // Exactly the file's numbers (also for a `-0.0` frame).
            return Ok(Shutter { open, close });
        }
        let (open, close) = (frame + open, frame + close);
        if !(open.is_finite() && close.is_finite() && (close - open).is_finite()) {
            return Err(self.err(
                &KeyPath::root().key("render").key("frame"),
                format!("frame {frame}: the shutter's scene times {open} .. {close} are out of range"),
            ));
        }
        Ok(Shutter { open, close })
    }

    fn outputs(&self, doc: &SceneFile) -> Outputs {
        let mut aovs = Aovs::default();
        for a in doc.output.aovs.iter().flatten() {
            match a {
                AovSpec::Depth => aovs.depth = true,
                AovSpec::Motion => aovs.motion = true,
                AovSpec::Id => aovs.id = true,
                AovSpec::Coverage => aovs.coverage = true,
                AovSpec::Samples => aovs.samples = true,
            }
        }
        Outputs { path: doc.output.path.as_deref().map(|p| self.src.resolve(p)), aovs }
    }

    // -----------------------------------------------------------------------
    // Camera

    fn camera(&self, c: &CameraSpec, shutter: &Shutter) -> Result<(Camera, CameraKeys)> {
        let path = KeyPath::root().key("camera");
        let fov = c.fov.map_or(DEFAULT_FOV_DEGREES, |n| n.0);
        // Checked as the renderer will use it: in f32 radians, tan(fov/2) > 0 and finite
        // (a fov that rounds to 0 or to π would give a degenerate or flipped image).
        let fov_y = fov.to_radians() as f32;
        let tan_half = (fov_y as f64 * 0.5).tan();
        if !(fov > 0.0 && fov < 180.0 && fov_y > 0.0 && tan_half > 0.0 && tan_half.is_finite()) {
            return Err(self.err(&path.key("fov"), format!("{fov}°: the vertical field of view must be in (0, 180)")));
        }
        let position = c.position.as_ref().map_or(DVec3::ZERO, v3);
        let base = CameraKey {
            position,
            look_at: c.look_at.as_ref().map_or(position - DVec3::Z, v3),
            up: c.up.as_ref().map_or(DVec3::Y, v3),
        };
        let keys_path = path.key("keys");
        let times =
            self.sorted_times(&c.keys.iter().map(|k| k.time).collect::<Vec<_>>(), |i| keys_path.index(i).key("time"))?;
        let mut keys = Vec::with_capacity(c.keys.len());
        let mut prev = base;
        for k in &c.keys {
            let key = CameraKey {
                position: k.position.as_ref().map_or(prev.position, v3),
                look_at: k.look_at.as_ref().map_or(prev.look_at, v3),
                up: k.up.as_ref().map_or(prev.up, v3),
            };
            keys.push(key);
            prev = key;
        }
        let track = Track::new(times.clone(), keys).unwrap_or_else(|| Track::constant(base));
        let segments = self.segments(c.motion_segments, &path.key("motion_segments"))?;
        let mut samples = Vec::with_capacity(segments as usize + 1);
        for s in shutter.key_times(segments) {
            let m = track.at(s).camera_from_world().map_err(|reason| {
                let at = if c.keys.is_empty() {
                    if c.look_at.is_some() {
                        path.key("look_at")
                    } else {
                        path.clone()
                    }
                } else {
                    keys_path.index(locate(&times, s).0)
                };
                self.err(&at, format!("at scene time {s}: {reason}"))
            })?;
            samples.push(m);
        }
        let keys = CameraKeys::new(samples).ok_or_else(|| Error::Internal("a camera without keys".into()))?;
        Ok((Camera { fov_y }, keys))
    }

    // -----------------------------------------------------------------------
    // Materials

    /// Resolves a material for an object (`object` = its path, when resolving for
    /// one; `quad_half` = the quad's half extents for the checker's default offset).
    fn material(
        &mut self,
        spec: &MaterialSpec,
        path: &KeyPath,
        quad_half: Option<[f64; 2]>,
        object: Option<(&KeyPath, &str, bool)>,
    ) -> Result<Material> {
        let apath = path.key("albedo");
        let albedo = match &spec.albedo {
            None => Albedo::Constant(Vec3::splat(0.5)),
            Some(AlbedoSpec::Constant(c)) => Albedo::Constant(rgb(self.non_negative3(s3(c), &apath)?)),
            Some(AlbedoSpec::Checker(ch)) => {
                let cpath = apath.key("checker");
                if ch.cell.0 <= 0.0 {
                    return Err(self.err(&cpath.key("cell"), format!("cell size {} must be positive", ch.cell.0)));
                }
                let offset = match &ch.offset {
                    Some(o) => [o[0].0, o[1].0],
                    None => quad_half.unwrap_or([0.0, 0.0]),
                };
                Albedo::Checker {
                    cell: ch.cell.0 as f32,
                    offset: Vec2::new(offset[0] as f32, offset[1] as f32),
                    even: rgb(self.non_negative3(s3(&ch.even), &cpath.key("even"))?),
                    odd: rgb(self.non_negative3(s3(&ch.odd), &cpath.key("odd"))?),
                }
            }
            Some(AlbedoSpec::Texture(name)) => {
                let file = self.src.resolve(name);
                let tex = match self.textures.get(&file) {
                    Some(t) => t.clone(),
                    None => {
                        let t = Arc::new(load_png(&file).map_err(|reason| {
                            self.err(&apath.key("texture"), format!("texture {}: {reason}", file.display()))
                        })?);
                        self.textures.insert(file, t.clone());
                        t
                    }
                };
                if let Some((opath, oname, false)) = object {
                    return Err(self.err(
                        &opath.key("material"),
                        format!(
                            "object `{oname}` has no texture coordinates for its texture \
                             (a box needs `face_uvs = true`, an OBJ needs `vt`)"
                        ),
                    ));
                }
                Albedo::Texture(tex)
            }
        };
        let specular = match &spec.specular {
            None => None,
            Some(s) => {
                let spath = path.key("specular");
                let color = self.non_negative3(s3(&s.color), &spath.key("color"))?;
                if s.exponent.0 <= 0.0 {
                    return Err(self.err(&spath.key("exponent"), format!("exponent {} must be positive", s.exponent.0)));
                }
                Some(Specular { color: rgb(color), exponent: s.exponent.0 as f32 })
            }
        };
        Ok(Material { albedo, specular })
    }

    // -----------------------------------------------------------------------
    // Geometry

    fn read_obj(&mut self, name: &str, path: &KeyPath) -> Result<Arc<LocalMesh>> {
        let file = self.src.resolve(name);
        if let Some(m) = self.objs.get(&file) {
            return Ok(m.clone());
        }
        let bytes =
            read_regular_file(&file).map_err(|e| self.err(path, format!("cannot read OBJ {}: {e}", file.display())))?;
        let text = String::from_utf8_lossy(&bytes);
        let mesh = parse_obj(&text).map_err(|e| match e.line {
            Some(l) => self.err(path, format!("OBJ {}:{l}: {}", file.display(), e.message)),
            None => self.err(path, format!("OBJ {}: {}", file.display(), e.message)),
        })?;
        let mesh = Arc::new(mesh);
        self.objs.insert(file, mesh.clone());
        Ok(mesh)
    }

    /// A built-in shape or OBJ; also the quad's half extents.
    fn shape(&mut self, shape: &ShapeSpec, path: &KeyPath) -> Result<(Arc<LocalMesh>, Option<[f64; 2]>)> {
        Ok(match shape {
            ShapeSpec::Quad(q) => {
                let (sx, sy) = (q.size[0].0, q.size[1].0);
                if sx < 0.0 || sy < 0.0 {
                    return Err(
                        self.err(&path.key("quad").key("size"), format!("size [{sx}, {sy}] must not be negative"))
                    );
                }
                (Arc::new(shapes::quad(sx, sy)), Some([sx / 2.0, sy / 2.0]))
            }
            ShapeSpec::Box(b) => {
                let (min, max) = (v3(&b.min), v3(&b.max));
                if min.cmpgt(max).any() {
                    return Err(self.err(
                        &path.key("box").key("max"),
                        format!("max {} is below min {} on some axis", fmt3(max), fmt3(min)),
                    ));
                }
                (Arc::new(shapes::cuboid(min, max, b.face_uvs.unwrap_or(false))), None)
            }
            ShapeSpec::Sphere(s) => {
                let sp = path.key("sphere");
                if s.radius.0 <= 0.0 {
                    return Err(self.err(&sp.key("radius"), format!("radius {} must be positive", s.radius.0)));
                }
                let rings = s.rings.unwrap_or(32);
                let sectors = s.sectors.unwrap_or(64);
                if rings < 2 {
                    return Err(self.err(&sp.key("rings"), "a sphere needs at least 2 rings"));
                }
                if sectors < 3 {
                    return Err(self.err(&sp.key("sectors"), "a sphere needs at least 3 sectors"));
                }
                let vertices = (rings as u64 + 1) * (sectors as u64 + 1);
                if vertices > MAX_SPHERE_VERTICES {
                    // Positions, normals (f64) and uvs, plus 2 triangles per quad.
                    let bytes = vertices * 56 + 2 * rings as u64 * sectors as u64 * 12;
                    return Err(self.err(
                        &sp,
                        format!(
                            "{rings} rings × {sectors} sectors = {vertices} vertices would need {:.1} GiB before \
                             motion; at most {MAX_SPHERE_VERTICES} vertices",
                            bytes as f64 / GIB
                        ),
                    ));
                }
                (Arc::new(shapes::sphere(s.radius.0, rings, sectors)), None)
            }
            ShapeSpec::Mesh(name) => (self.read_obj(name, &path.key("mesh"))?, None),
        })
    }

    /// The object's local mesh keys in scene time: one shape, or OBJ deformation
    /// keys with the same topology.
    fn geometry(&mut self, spec: &ObjectSpec, path: &KeyPath) -> Result<Geometry> {
        match (&spec.shape, &spec.deform) {
            (Some(_), Some(_)) => {
                Err(self.err(&path.key("deform"), "an object has either `shape` or `deform`, not both"))
            }
            (None, None) => Err(self.err(path, "an object needs a `shape` (or `deform` keys)")),
            (Some(shape), None) => {
                let (m, half) = self.shape(shape, &path.key("shape"))?;
                Ok(Geometry { times: vec![0.0], meshes: vec![m], quad_half: half })
            }
            (None, Some(keys)) => {
                let dpath = path.key("deform");
                if keys.is_empty() {
                    return Err(self.err(&dpath, "`deform` needs at least one key { time, mesh }"));
                }
                let times = self
                    .sorted_times(&keys.iter().map(|k| k.time).collect::<Vec<_>>(), |i| dpath.index(i).key("time"))?;
                let mut meshes: Vec<Arc<LocalMesh>> = Vec::with_capacity(keys.len());
                for (k, key) in keys.iter().enumerate() {
                    let kpath = dpath.index(k).key("mesh");
                    let m = self.read_obj(&key.mesh, &kpath)?;
                    if let Some(first) = meshes.first() {
                        let what = topology_difference(first, &m);
                        if let Some(what) = what {
                            return Err(self.err(
                                &kpath,
                                format!(
                                    "deformation key {k} ({}) does not match key 0 ({}): {what}; \
                                     every key needs the same vertices and triangles",
                                    key.mesh, keys[0].mesh
                                ),
                            ));
                        }
                    }
                    meshes.push(m);
                }
                Ok(Geometry { times, meshes, quad_half: None })
            }
        }
    }

    fn rotation(&self, r: &RotateSpec, path: &KeyPath) -> Result<AxisAngle> {
        let axis = self.unit(v3(&r.axis), &path.key("axis"))?;
        Ok(AxisAngle { axis, angle: r.angle.0.to_radians() })
    }

    fn transform_track(&self, spec: &ObjectSpec, path: &KeyPath) -> Result<Track<TransformKey>> {
        let base = TransformKey {
            translate: spec.translate.as_ref().map_or(DVec3::ZERO, v3),
            rotate: match &spec.rotate {
                Some(r) => self.rotation(r, &path.key("rotate"))?,
                None => AxisAngle::IDENTITY,
            },
            scale: spec.scale.as_ref().map_or(DVec3::ONE, s3),
        };
        if spec.keys.is_empty() {
            return Ok(Track::constant(base));
        }
        let kp = path.key("keys");
        let times =
            self.sorted_times(&spec.keys.iter().map(|k| k.time).collect::<Vec<_>>(), |i| kp.index(i).key("time"))?;
        let mut keys = Vec::with_capacity(spec.keys.len());
        let mut prev = base;
        for (i, k) in spec.keys.iter().enumerate() {
            let key = TransformKey {
                translate: k.translate.as_ref().map_or(prev.translate, v3),
                rotate: match &k.rotate {
                    Some(r) => self.rotation(r, &kp.index(i).key("rotate"))?,
                    None => prev.rotate,
                },
                scale: k.scale.as_ref().map_or(prev.scale, s3),
            };
            keys.push(key);
            prev = key;
        }
        Track::new(times, keys).ok_or_else(|| Error::Internal("a transform track without keys".into()))
    }

    fn object(
        &mut self,
        doc: &SceneFile,
        i: usize,
        spec: &ObjectSpec,
        shutter: &Shutter,
        cam: &CameraKeys,
    ) -> Result<Object> {
        let path = KeyPath::root().key("objects").index(i);
        let name = spec.name.clone().unwrap_or_else(|| format!("object{i}"));
        let Geometry { times: deform_times, meshes, quad_half } = self.geometry(spec, &path)?;
        let track = self.transform_track(spec, &path)?;
        let segments = self.segments(spec.motion_segments, &path.key("motion_segments"))?;
        let first = meshes[0].clone();

        let material = match &spec.material {
            None => Material { albedo: Albedo::Constant(Vec3::splat(0.5)), specular: None },
            Some(MaterialRef::Named(m)) => match doc.materials.get(m) {
                Some(ms) => self.material(
                    ms,
                    &KeyPath::root().key("materials").key(m),
                    quad_half,
                    Some((&path, &name, first.uvs.is_some())),
                )?,
                None => {
                    let known: Vec<&str> = doc.materials.keys().map(String::as_str).collect();
                    return Err(self.err(
                        &path.key("material"),
                        if known.is_empty() {
                            format!("unknown material `{m}`: the scene defines no [materials]")
                        } else {
                            format!("unknown material `{m}` (defined: {})", known.join(", "))
                        },
                    ));
                }
            },
            Some(MaterialRef::Inline(ms)) => {
                self.material(ms, &path.key("material"), quad_half, Some((&path, &name, first.uvs.is_some())))?
            }
        };

        // The object sampled at its own keys: world_from_object and the local pose.
        let local_at = |s: f64| -> (usize, f64) { locate(&deform_times, s) };
        let world_at = |j: u32| -> (DAffine3, (usize, f64)) {
            let s = shutter.scene_time(j as f64 / segments as f64);
            (track.at(s), local_at(s))
        };
        let obj_samples: Vec<(DAffine3, (usize, f64))> = (0..=segments).map(world_at).collect();
        let local_positions = |(a, u): (usize, f64), v: usize| -> DVec3 {
            if u == 0.0 {
                meshes[a].positions[v]
            } else {
                lerp3(meshes[a].positions[v], meshes[a + 1].positions[v], u)
            }
        };
        let local_normal = |(a, u): (usize, f64), v: usize| -> Option<DVec3> {
            let n0 = meshes[a].normals.as_ref()?[v];
            if u == 0.0 {
                Some(n0)
            } else {
                Some(lerp3(n0, meshes[a + 1].normals.as_ref()?[v], u))
            }
        };
        let nv = first.positions.len();
        let world_pos = |j: usize, v: usize| obj_samples[j].0.transform_point3(local_positions(obj_samples[j].1, v));
        let world_nrm = |j: usize, v: usize| -> Option<DVec3> {
            let n = local_normal(obj_samples[j].1, v)?;
            Some((normal_matrix(&obj_samples[j].0.matrix3) * n).normalize_or_zero())
        };
        let obj_moving = (1..obj_samples.len()).any(|j| {
            obj_samples[j].0 != obj_samples[0].0
                || (obj_samples[j].1 != obj_samples[0].1
                    && (0..nv).any(|v| {
                        local_positions(obj_samples[j].1, v) != local_positions(obj_samples[0].1, v)
                            || local_normal(obj_samples[j].1, v) != local_normal(obj_samples[0].1, v)
                    }))
        });

        let bake = Bake::new(segments, obj_moving, cam).map_err(|TooManyKeys { own, camera, segments: k }| {
            self.err(
                &path.key("motion_segments"),
                format!(
                    "object `{name}`: {own} object segments seen by a camera with {camera} segments need \
                     lcm = {k} render-space segments, {} keys; Embree takes at most {MAX_TIME_STEPS} \
                     (make one count divide the other)",
                    k as u64 + 1
                ),
            )
        })?;
        let k = bake.segments();

        // What the render-space mesh will take, checked before it is built.
        let per_vertex = (k as u64 + 1) * if first.normals.is_some() { 24 } else { 12 }
            + 12
            + if first.uvs.is_some() { 8 } else { 0 };
        let bytes = nv as u64 * per_vertex + first.triangles.len() as u64 * 12;
        let before = self.geometry_bytes;
        self.geometry_bytes = before.saturating_add(bytes);
        if self.geometry_bytes > MAX_GEOMETRY_BYTES {
            let others = if before > 0 {
                format!(", {:.2} GiB with the objects before it", self.geometry_bytes as f64 / GIB)
            } else {
                String::new()
            };
            return Err(self.err(
                &path,
                format!(
                    "object `{name}`: {nv} vertices × {} motion keys and {} triangles need {:.2} GiB of render-space \
                     geometry{others}; at most {:.0} GiB per scene",
                    k + 1,
                    first.triangles.len(),
                    bytes as f64 / GIB,
                    MAX_GEOMETRY_BYTES as f64 / GIB
                ),
            ));
        }

        // Render-space keys.
        let mut keys: Vec<Vec<Vec3>> = Vec::with_capacity(k as usize + 1);
        let mut normals: Option<Vec<Vec<Vec3>>> = first.normals.as_ref().map(|_| Vec::with_capacity(k as usize + 1));
        for key in bake.keys() {
            let (j, u) = bake.own(key);
            let c = bake.camera_from_world(cam, key);
            let cn = normal_matrix(&c.matrix3);
            let pos: Vec<Vec3> = (0..nv)
                .map(|v| {
                    let w = if u == 0.0 { world_pos(j, v) } else { lerp3(world_pos(j, v), world_pos(j + 1, v), u) };
                    c.transform_point3(w).as_vec3()
                })
                .collect();
            keys.push(pos);
            if let Some(ns) = normals.as_mut() {
                let nk: Vec<Vec3> = (0..nv)
                    .map(|v| {
                        let a = world_nrm(j, v).unwrap_or(DVec3::ZERO);
                        let w = if u == 0.0 { a } else { lerp3(a, world_nrm(j + 1, v).unwrap_or(DVec3::ZERO), u) };
                        (cn * w).normalize_or_zero().as_vec3()
                    })
                    .collect();
                ns.push(nk);
            }
        }
        if keys.len() > 1
            && keys.iter().all(|kk| *kk == keys[0])
            && normals.as_ref().is_none_or(|ns| ns.iter().all(|n| *n == ns[0]))
        {
            keys.truncate(1);
            if let Some(ns) = normals.as_mut() {
                ns.truncate(1);
            }
        }

        if keys.iter().flatten().any(|p| !p.is_finite()) {
            return Err(self.err(
                &path,
                format!("object `{name}`: render-space positions are not finite (coordinates too large for f32)"),
            ));
        }

        // A mirroring transform flips the winding: restore counter-clockwise fronts.
        let mirrored = obj_samples[0].0.matrix3.determinant() < 0.0;
        let triangles = if mirrored {
            first.triangles.iter().map(|t| [t[0], t[2], t[1]]).collect()
        } else {
            first.triangles.clone()
        };

        let mut mesh =
            MotionMesh::new(keys, triangles)?.with_rest(first.positions.iter().map(|p| p.as_vec3()).collect())?;
        if let Some(normals) = normals {
            mesh = mesh.with_normals(normals)?;
        }
        if let Some(uvs) = &first.uvs {
            mesh = mesh.with_uvs(uvs.clone())?;
        }
        Ok(Object {
            name,
            mesh: Arc::new(mesh),
            material,
            casts_shadows: spec.casts_shadows.unwrap_or(true),
        })
    }

    // -----------------------------------------------------------------------
    // Lights

    fn light(&self, i: usize, spec: &LightSpec, shutter: &Shutter, cam: &CameraKeys) -> Result<Light> {
        let path = KeyPath::root().key("lights").index(i);
        let name = spec.name.clone().unwrap_or_else(|| format!("light{i}"));
        let kind_name = match spec.kind {
            LightKindSpec::Sun => "sun",
            LightKindSpec::Point => "point",
            LightKindSpec::Spot => "spot",
        };
        // Which keys each kind takes.
        let (uses_position, uses_direction, uses_axis, uses_half, power_key) = match spec.kind {
            LightKindSpec::Sun => (false, true, false, false, "irradiance"),
            LightKindSpec::Point => (true, false, false, false, "intensity"),
            LightKindSpec::Spot => (true, false, true, true, "intensity"),
        };
        let takes = match spec.kind {
            LightKindSpec::Sun => "direction, irradiance",
            LightKindSpec::Point => "position, intensity",
            LightKindSpec::Spot => "position, axis, half_angle, intensity",
        };
        let deny = |present: bool, used: bool, key: &str, at: &KeyPath| -> Result<()> {
            if present && !used {
                Err(self.err(
                    &at.key(key),
                    format!("a {kind_name} light has no `{key}` (it takes {takes}, color, casts_shadows, motion_segments, keys)"),
                ))
            } else {
                Ok(())
            }
        };
        deny(spec.position.is_some(), uses_position, "position", &path)?;
        deny(spec.direction.is_some(), uses_direction, "direction", &path)?;
        deny(spec.axis.is_some(), uses_axis, "axis", &path)?;
        deny(spec.half_angle.is_some(), uses_half, "half_angle", &path)?;
        deny(spec.intensity.is_some(), power_key == "intensity", "intensity", &path)?;
        deny(spec.irradiance.is_some(), power_key == "irradiance", "irradiance", &path)?;
        for (k, key) in spec.keys.iter().enumerate() {
            let kp = path.key("keys").index(k);
            deny(key.position.is_some(), uses_position, "position", &kp)?;
            deny(key.direction.is_some(), uses_direction, "direction", &kp)?;
            deny(key.axis.is_some(), uses_axis, "axis", &kp)?;
            deny(key.intensity.is_some(), power_key == "intensity", "intensity", &kp)?;
            deny(key.irradiance.is_some(), power_key == "irradiance", "irradiance", &kp)?;
        }

        let color = match &spec.color {
            Some(c) => self.non_negative3(s3(c), &path.key("color"))?,
            None => DVec3::ONE,
        };
        let kind = match spec.kind {
            LightKindSpec::Sun => LightKind::Sun,
            LightKindSpec::Point => LightKind::Point,
            LightKindSpec::Spot => {
                let Some(h) = spec.half_angle else {
                    return Err(self.err(&path, "a spot light needs `half_angle` (degrees)"));
                };
                if !(h.0 > 0.0 && h.0 < 180.0) {
                    return Err(self.err(&path.key("half_angle"), format!("{}°: must be in (0, 180)", h.0)));
                }
                LightKind::Spot { cos_half_angle: h.0.to_radians().cos() as f32 }
            }
        };

        // The state before the first key, with what is unset left as None.
        let direction_of = |d: &Option<Vec3Spec>, a: &Option<Vec3Spec>| {
            if uses_axis {
                a.as_ref().map(v3)
            } else {
                d.as_ref().map(v3)
            }
        };
        let power_of = |int: &Option<Splat3>, irr: &Option<Splat3>| {
            if power_key == "intensity" {
                int.as_ref().map(s3)
            } else {
                irr.as_ref().map(s3)
            }
        };
        let mut position = spec.position.as_ref().map(v3);
        let mut direction = direction_of(&spec.direction, &spec.axis);
        let mut power = power_of(&spec.intensity, &spec.irradiance);

        let dir_key = if uses_axis { "axis" } else { "direction" };
        let kp = path.key("keys");
        let times =
            self.sorted_times(&spec.keys.iter().map(|k| k.time).collect::<Vec<_>>(), |i| kp.index(i).key("time"))?;
        let mut states = Vec::new();
        let check_state = |position: Option<DVec3>,
                           direction: Option<DVec3>,
                           power: Option<DVec3>,
                           at: &KeyPath|
         -> Result<LightState> {
            if uses_position && position.is_none() {
                return Err(self.err(at, format!("a {kind_name} light needs `position`")));
            }
            let direction = match direction {
                Some(d) => self.unit(d, &at.key(dir_key))?,
                None if uses_direction || uses_axis => {
                    return Err(self.err(at, format!("a {kind_name} light needs `{dir_key}`")));
                }
                None => DVec3::ZERO,
            };
            let power = self.non_negative3(power.unwrap_or(DVec3::ONE), &at.key(power_key))?;
            Ok(LightState { position: position.unwrap_or(DVec3::ZERO), direction, intensity: power * color })
        };
        if spec.keys.is_empty() {
            states.push(check_state(position, direction, power, &path)?);
        }
        for (k, key) in spec.keys.iter().enumerate() {
            position = key.position.as_ref().map(v3).or(position);
            direction = direction_of(&key.direction, &key.axis).or(direction);
            power = power_of(&key.intensity, &key.irradiance).or(power);
            states.push(check_state(position, direction, power, &kp.index(k))?);
        }
        let track = Track::new(if spec.keys.is_empty() { vec![0.0] } else { times }, states)
            .ok_or_else(|| Error::Internal("a light track without keys".into()))?;

        let segments = self.segments(spec.motion_segments, &path.key("motion_segments"))?;
        let mut samples = Vec::with_capacity(segments as usize + 1);
        for s in shutter.key_times(segments) {
            let mut st = track.at(s);
            if uses_direction || uses_axis {
                let l = st.direction.length();
                if l < 1e-12 {
                    return Err(self.err(&kp, format!("the {dir_key} interpolates to zero at scene time {s}")));
                }
                st.direction /= l;
            }
            samples.push(st);
        }
        let light_moving = samples.iter().any(|s| *s != samples[0]);
        if !light_moving {
            samples.truncate(1);
        }
        let bake = Bake::new(segments, light_moving, cam).map_err(|TooManyKeys { own, camera, segments: k }| {
            self.err(
                &path.key("motion_segments"),
                format!(
                    "light `{name}`: {own} light segments seen by a camera with {camera} segments need \
                     lcm = {k} segments, {} keys; at most {MAX_TIME_STEPS}",
                    k as u64 + 1
                ),
            )
        })?;
        let mut keys: Vec<LightKey> = bake
            .keys()
            .map(|key| {
                let st = bake.own_value(&samples, key, LightState::lerp);
                let c = bake.camera_from_world(cam, key);
                LightKey {
                    position: c.transform_point3(st.position).as_vec3(),
                    direction: c.transform_vector3(st.direction).normalize_or_zero().as_vec3(),
                    intensity: st.intensity.as_vec3(),
                }
            })
            .collect();
        if keys.iter().any(|k| !(k.position.is_finite() && k.direction.is_finite() && k.intensity.is_finite())) {
            return Err(self.err(&path, format!("light `{name}`: values are not finite (too large for f32)")));
        }
        collapse_static(&mut keys);
        Ok(Light { name, kind, keys, casts_shadows: spec.casts_shadows.unwrap_or(true) })
    }
}

/// An object's local mesh keys in scene time (one for a rigid shape).
struct Geometry {
    times: Vec<f64>,
    meshes: Vec<Arc<LocalMesh>>,
    /// The quad's half extents (the checker's default offset).
    quad_half: Option<[f64; 2]>,
}

/// What differs between the topology of deformation key 0 and another key.
fn topology_difference(a: &LocalMesh, b: &LocalMesh) -> Option<String> {
    if a.positions.len() != b.positions.len() {
        return Some(format!("{} vertices instead of {}", b.positions.len(), a.positions.len()));
    }
    if a.triangles.len() != b.triangles.len() {
        return Some(format!("{} triangles instead of {}", b.triangles.len(), a.triangles.len()));
    }
    if let Some(t) = (0..a.triangles.len()).find(|&t| a.triangles[t] != b.triangles[t]) {
        return Some(format!("triangle {t} has vertices {:?} instead of {:?}", b.triangles[t], a.triangles[t]));
    }
    if a.normals.is_some() != b.normals.is_some() {
        return Some(if b.normals.is_some() {
            "it has normals, key 0 has none".into()
        } else {
            "it has no normals, key 0 has".into()
        });
    }
    if a.uvs.is_some() != b.uvs.is_some() {
        return Some(if b.uvs.is_some() {
            "it has texture coordinates, key 0 has none".into()
        } else {
            "it has no texture coordinates, key 0 has".into()
        });
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    fn load(text: &str) -> Result<Scene> {
        load_scene_str(Path::new("/nonexistent/test.toml"), text, &[])
    }

    fn close(a: Vec3, b: Vec3, eps: f32) -> bool {
        (a - b).abs().max_element() <= eps
    }

    #[test]
    fn empty_scene_is_valid_and_defaulted() {
        let s = load("").unwrap();
        assert!(s.objects.is_empty() && s.lights.is_empty());
        assert_eq!(s.settings, RenderSettings::default());
        assert_eq!(s.shutter, Shutter { open: 0.0, close: 1.0 });
        assert_eq!(s.background, Vec3::ZERO);
        assert!((s.camera.fov_y as f64 - 2.0 * 0.5f64.atan()).abs() < 1e-6);
    }

    #[test]
    fn static_object_has_one_key_in_camera_space() {
        let s = load(
            "[camera]\nposition = [0, 0, 4]\nlook_at = [0, 0, 0]\n\
             [[objects]]\nshape = { quad = { size = [2, 2] } }\ntranslate = [0, 0, -2]\n",
        )
        .unwrap();
        let m = &s.objects[0].mesh;
        assert!(m.is_static());
        assert_eq!(m.keys()[0][0], Vec3::new(-1.0, -1.0, -6.0));
        assert_eq!(m.rest()[0], Vec3::new(-1.0, -1.0, 0.0));
        assert!(m.normals().is_none());
    }

    #[test]
    fn moving_camera_and_object_use_the_lcm() {
        let text = "[camera]\nmotion_segments = 2\n[[camera.keys]]\ntime = 0\nposition = [0, 0, 0]\n\
                    [[camera.keys]]\ntime = 1\nposition = [1, 0, 0]\nlook_at = [1, 0, -1]\n\
                    [[objects]]\nshape = { quad = { size = [1, 1] } }\nmotion_segments = 3\n\
                    [[objects.keys]]\ntime = 0\ntranslate = [0, 0, -5]\n[[objects.keys]]\ntime = 1\ntranslate = [0, 3, -5]\n\
                    [[objects]]\nname = \"still\"\nshape = { quad = { size = [1, 1] } }\nmotion_segments = 5\ntranslate = [0, 0, -5]\n";
        let s = load(text).unwrap();
        let a = &s.objects[0].mesh;
        assert_eq!(a.segments(), 6);
        // Render-space centre at key k: world (0, 3t, -5) minus camera (t, 0, 0).
        for k in 0..=6 {
            let t = k as f32 / 6.0;
            let c = (a.keys()[k][0] + a.keys()[k][2]) / 2.0;
            assert!(close(c, Vec3::new(-t, 3.0 * t, -5.0), 1e-6), "key {k}: {c}");
        }
        // The static object follows only the camera: its own 5 segments do not count.
        assert_eq!(s.objects[1].mesh.segments(), 2);
    }

    #[test]
    fn frame_shifts_the_shutter_and_keys_are_in_frames() {
        // Keys at frames 10 and 20: x = 0 at frame 10, x = 10 at frame 20. Shutter
        // [0, 0.5] relative to the frame (a 180° shutter).
        let text = "[shutter]\nopen = 0\nclose = 0.5\n\
                    [[objects]]\nshape = { quad = { size = [2, 2] } }\n\
                    [[objects.keys]]\ntime = 10\ntranslate = [0, 0, -5]\n\
                    [[objects.keys]]\ntime = 20\ntranslate = [10, 0, -5]\n";
        let p = Path::new("/x/s.toml");
        let at = |frame: &str| load_scene_str(p, text, &[("render.frame".into(), frame.into())]).unwrap();
        let centre = |s: &Scene, k: usize| (s.objects[0].mesh.keys()[k][0] + s.objects[0].mesh.keys()[k][2]) / 2.0;

        let s = at("13");
        assert_eq!(s.shutter, Shutter { open: 13.0, close: 13.5 });
        assert!(close(centre(&s, 0), Vec3::new(3.0, 0.0, -5.0), 1e-6), "{}", centre(&s, 0));
        assert!(close(centre(&s, 1), Vec3::new(3.5, 0.0, -5.0), 1e-6), "{}", centre(&s, 1));
        // Before the first key and after the last, the end keys hold (static).
        assert!(at("2").objects[0].mesh.is_static());
        assert!(close(centre(&at("25"), 0), Vec3::new(10.0, 0.0, -5.0), 1e-6));
        // A fractional frame, and the same scene through [shutter] alone: equal.
        let s = at("12.25");
        assert_eq!(s.shutter, Shutter { open: 12.25, close: 12.75 });
        let direct = load_scene_str(
            p,
            text,
            &[("shutter.open".into(), "12.25".into()), ("shutter.close".into(), "12.75".into())],
        )
        .unwrap();
        assert_eq!(direct.objects[0].mesh.keys(), s.objects[0].mesh.keys());
        // No frame (or frame 0) is the file's shutter exactly.
        assert_eq!(load_scene_str(p, text, &[]).unwrap().shutter, Shutter { open: 0.0, close: 0.5 });
        assert_eq!(at("0").shutter, Shutter { open: 0.0, close: 0.5 });
        // In the file itself, and bad values name the key.
        let s = load("[render]\nframe = 4\n").unwrap();
        assert_eq!(s.shutter, Shutter { open: 4.0, close: 5.0 });
        let e = load("[render]\nframe = \"x\"\n").unwrap_err().to_string();
        assert!(e.contains("test.toml:2"), "{e}");
        let e = load("[render]\nframe = 1.7e308\n[shutter]\nopen = 1.7e308\nclose = 1.7e308\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("render.frame") || e.contains("test.toml:2"), "{e}");
    }

    #[test]
    fn too_many_keys_names_the_object() {
        let text = "[camera]\nmotion_segments = 100\n[[camera.keys]]\ntime = 0\n[[camera.keys]]\ntime = 1\nposition = [1, 0, 0]\n\
                    [[objects]]\nname = \"spinner\"\nshape = { quad = { size = [1, 1] } }\nmotion_segments = 3\n\
                    [[objects.keys]]\ntime = 0\n[[objects.keys]]\ntime = 1\ntranslate = [1, 0, 0]\n";
        let e = load(text).unwrap_err().to_string();
        assert!(e.contains("spinner") && e.contains("300"), "{e}");
        assert!(e.contains("test.toml:11:"), "{e}");
    }

    #[test]
    fn rotation_keys_spin_by_angle() {
        // 270° about Z over the shutter with 4 segments: key 2 is at 135°.
        let text = "[[objects]]\nshape = { quad = { size = [2, 2] } }\nmotion_segments = 4\ntranslate = [0, 0, -3]\n\
                    [[objects.keys]]\ntime = 0\nrotate = { axis = [0, 0, 1], angle = 0 }\n\
                    [[objects.keys]]\ntime = 1\nrotate = { axis = [0, 0, 2], angle = 270 }\n";
        let s = load(text).unwrap();
        let m = &s.objects[0].mesh;
        assert_eq!(m.segments(), 4);
        let v = m.keys()[2][1]; // local (1, -1, 0)
        let a = 135f32.to_radians();
        let want = Vec3::new(a.cos() + a.sin(), a.sin() - a.cos(), -3.0);
        assert!(close(v, want, 1e-6), "{v} vs {want}");
    }

    #[test]
    fn mirrored_objects_keep_front_faces_counter_clockwise() {
        let s = load("[[objects]]\nshape = { quad = { size = [2, 2] } }\nscale = [-1, 1, 1]\ntranslate = [0, 0, -3]\n")
            .unwrap();
        let m = &s.objects[0].mesh;
        let [a, b, c] = m.triangles()[0].map(|i| m.keys()[0][i as usize]);
        // Still front-facing (+Z, towards the eye).
        assert!((b - a).cross(c - a).z > 0.0);
    }

    #[test]
    fn smooth_normals_follow_the_transform() {
        let s = load(
            "[[objects]]\nshape = { sphere = { radius = 1, rings = 4, sectors = 4 } }\nscale = [2, 1, 1]\n\
             translate = [0, 0, -5]\nrotate = { axis = [0, 1, 0], angle = 90 }\n",
        )
        .unwrap();
        let m = &s.objects[0].mesh;
        let n = m.normals().unwrap();
        for (v, nv) in n[0].iter().enumerate() {
            // The normal is perpendicular to the surface's tangents: check against the
            // gradient of the implicit ellipsoid in render space.
            let p = m.keys()[0][v] - Vec3::new(0.0, 0.0, -5.0);
            // Rotated 90° about Y: world x = local z, world z = -local x (scaled by 2).
            let grad = Vec3::new(p.x, p.y, p.z / 4.0).normalize();
            assert!(close(*nv, grad, 1e-5), "vertex {v}: {nv} vs {grad}");
        }
    }

    #[test]
    fn light_keys_in_render_space() {
        let text = "[camera]\nposition = [0, 0, 4]\nlook_at = [0, 0, 0]\n\
                    [[lights]]\ntype = \"spot\"\nposition = [0, 0, 3]\naxis = [0, 0, -2]\nhalf_angle = 60\nintensity = 2\ncolor = [1, 0.5, 0]\n\
                    [[lights]]\ntype = \"sun\"\ndirection = [0, 0, 1]\nmotion_segments = 2\n\
                    [[lights.keys]]\ntime = 0\nirradiance = 1\n[[lights.keys]]\ntime = 1\nirradiance = 3\n";
        let s = load(text).unwrap();
        let spot = &s.lights[0];
        assert!(spot.is_static());
        assert_eq!(spot.keys[0].position, Vec3::new(0.0, 0.0, -1.0));
        assert_eq!(spot.keys[0].direction, Vec3::new(0.0, 0.0, -1.0));
        assert_eq!(spot.keys[0].intensity, Vec3::new(2.0, 1.0, 0.0));
        assert!(matches!(spot.kind, LightKind::Spot { cos_half_angle } if (cos_half_angle - 0.5).abs() < 1e-7));
        let sun = &s.lights[1];
        assert_eq!(sun.keys.len(), 3);
        assert_eq!(sun.keys[1].intensity, Vec3::splat(2.0));
        assert_eq!(sun.keys[2].direction, Vec3::Z);
    }

    #[test]
    fn light_kinds_deny_foreign_keys() {
        let e =
            load("[[lights]]\ntype = \"sun\"\ndirection = [0, 0, 1]\nposition = [0, 0, 0]\n").unwrap_err().to_string();
        assert!(e.contains(":4:") && e.contains("no `position`"), "{e}");
        let e = load("[[lights]]\ntype = \"point\"\n").unwrap_err().to_string();
        assert!(e.contains(":1:") && e.contains("needs `position`"), "{e}");
        let e = load("[[lights]]\ntype = \"spot\"\nposition = [0, 0, 0]\naxis = [0, 0, 0]\nhalf_angle = 10\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains(":4:") && e.contains("non-zero"), "{e}");
    }

    #[test]
    fn checker_offset_defaults_to_quad_half_extents() {
        let s = load(
            "[materials.c]\nalbedo = { checker = { cell = 0.25, even = 0.8, odd = 0.2 } }\n\
             [[objects]]\nshape = { quad = { size = [2, 3] } }\nmaterial = \"c\"\n\
             [[objects]]\nname = \"b\"\nshape = { box = { min = [0, 0, 0], max = [1, 1, 1] } }\nmaterial = \"c\"\n",
        )
        .unwrap();
        match &s.objects[0].material.albedo {
            Albedo::Checker { offset, cell, .. } => {
                assert_eq!(*offset, Vec2::new(1.0, 1.5));
                assert_eq!(*cell, 0.25);
            }
            other => panic!("{other:?}"),
        }
        match &s.objects[1].material.albedo {
            Albedo::Checker { offset, .. } => assert_eq!(*offset, Vec2::ZERO),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn overrides_apply_and_are_named() {
        let p = Path::new("/x/s.toml");
        let text = "[render]\nspp = 4\n[[objects]]\nshape = { quad = { size = [1, 1] } }\n";
        let set = |k: &str, v: &str| vec![(k.to_string(), v.to_string())];
        let s = load_scene_str(p, text, &set("render.spp", "64")).unwrap();
        assert_eq!(s.settings.spp, 64);
        let s = load_scene_str(p, text, &set("render.pixel_filter.type", "gaussian")).unwrap();
        assert_eq!(s.settings.pixel_filter, PixelFilter { kind: PixelFilterKind::Gaussian, width: 3.0 });
        let s = load_scene_str(p, text, &set("render.pixel_filter.width", "2")).unwrap();
        assert_eq!(s.settings.pixel_filter, PixelFilter { kind: PixelFilterKind::Box, width: 2.0 });
        let with_filter = "[render]\npixel_filter = { type = \"mitchell\" }\n";
        let s = load_scene_str(p, with_filter, &set("render.pixel_filter.width", "6")).unwrap();
        assert_eq!(s.settings.pixel_filter, PixelFilter { kind: PixelFilterKind::Mitchell, width: 6.0 });
        let s = load_scene_str(p, with_filter, &[]).unwrap();
        assert_eq!(s.settings.pixel_filter, PixelFilter { kind: PixelFilterKind::Mitchell, width: 4.0 });
        let s = load_scene_str(p, text, &set("objects.0.shape.quad.size", "[4, 2]")).unwrap();
        assert_eq!(s.objects[0].mesh.rest()[2], Vec3::new(2.0, 1.0, 0.0));
        let s = load_scene_str(p, text, &set("render.method", "stochastic")).unwrap();
        assert_eq!(s.settings.method, Method::Stochastic);
        let s = load_scene_str(p, text, &set("objects.0.name", "floor")).unwrap();
        assert_eq!(s.objects[0].name, "floor");
        let s = load_scene_str(p, text, &set("shutter.close", "0.5")).unwrap();
        assert_eq!(s.shutter.close, 0.5);

        let rich = "[materials.\"my mat\"]\nalbedo = 0.1\n[[objects]]\nshape = { quad = { size = [1, 1] } }\n\
                    material = \"my mat\"\n[[objects.keys]]\ntime = 0\n[[objects.keys]]\ntime = 1\n\
                    rotate = { axis = [0, 0, 1], angle = 90 }\n[[lights]]\ntype = \"sun\"\ndirection = [0, 0, 1]\n";
        let many = vec![
            ("materials.\"my mat\".albedo".to_string(), "0.3".to_string()),
            ("objects.0.keys.1.rotate.angle".to_string(), "180".to_string()),
            ("lights.0.color".to_string(), "[1, 0.5, 0.5]".to_string()),
            ("render.spp".to_string(), "8".to_string()),
            ("render.spp".to_string(), "9".to_string()),
        ];
        let s = load_scene_str(p, rich, &many).unwrap();
        assert!(matches!(s.objects[0].material.albedo, Albedo::Constant(c) if c == Vec3::splat(0.3)));
        let m = &s.objects[0].mesh;
        assert!(close(m.keys()[1][0], -m.keys()[0][0], 1e-6), "180° about Z at t = 1");
        assert_eq!(s.lights[0].keys[0].intensity, Vec3::new(1.0, 0.5, 0.5));
        assert_eq!(s.settings.spp, 9, "later overrides win");
        let e = load_scene_str(p, text, &set("render.spp", "0")).unwrap_err().to_string();
        assert!(e.contains("--set render.spp=0") && e.starts_with("/x/s.toml: "), "{e}");
        let e = load_scene_str(p, text, &set("render.spp", "many")).unwrap_err().to_string();
        assert!(e.contains("--set render.spp=many"), "{e}");
        let e = load_scene_str(p, text, &set("render.sppp", "4")).unwrap_err().to_string();
        assert!(e.contains("--set render.sppp=4") && e.contains("unknown field"), "{e}");
        let e = load_scene_str(p, text, &set("objects.3.name", "x")).unwrap_err().to_string();
        assert!(e.contains("out of range"), "{e}");
        let e = load_scene_str(p, text, &set("render.spp.x", "1")).unwrap_err().to_string();
        assert!(e.contains("render.spp"), "{e}");
        // An error elsewhere still gets its line in the file.
        let bad = "[render]\nspp = 4\nwidth = 0\n";
        let e = load_scene_str(p, bad, &set("render.spp", "8")).unwrap_err().to_string();
        assert!(e.starts_with("/x/s.toml:3: "), "{e}");
        let bad = "[render]\nspp = 4\nwidth = -1\n";
        let e = load_scene_str(p, bad, &set("render.height", "8")).unwrap_err().to_string();
        assert!(e.starts_with("/x/s.toml:3: "), "{e}");
    }

    #[test]
    fn overflowing_numbers_are_errors_not_panics() {
        let e = load("[shutter]\nopen = -1e308\nclose = 1e308\n").unwrap_err().to_string();
        assert!(e.contains(":3:") && e.contains("too large"), "{e}");
        let e = load("[[objects]]\nshape = { quad = { size = [1, 1] } }\nscale = 1e300\n").unwrap_err().to_string();
        assert!(e.contains(":1:") && e.contains("not finite"), "{e}");
        let e = load("[[lights]]\ntype = \"point\"\nposition = [1e300, 0, 0]\n").unwrap_err().to_string();
        assert!(e.contains(":1:") && e.contains("not finite"), "{e}");
        let e =
            load("[[lights]]\ntype = \"point\"\nposition = [0, 0, 0]\nintensity = 1e300\n").unwrap_err().to_string();
        assert!(e.contains("not finite"), "{e}");
        // Keys 2e308 apart: the interval length overflows; no panic, no NaN (the first key holds).
        let s = load(
            "[[objects]]\nshape = { quad = { size = [1, 1] } }\n[[objects.keys]]\ntime = -1e308\n\
             [[objects.keys]]\ntime = 1e308\ntranslate = [1, 0, 0]\n",
        )
        .unwrap();
        assert!(s.objects[0].mesh.keys().iter().flatten().all(|p| p.is_finite()));
    }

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

    #[test]
    fn fov_is_checked_as_the_renderer_uses_it() {
        for bad in ["0", "180", "179.99999999", "1e-300", "-1"] {
            let e = load(&format!("[camera]\nfov = {bad}\n")).unwrap_err().to_string();
            assert!(e.contains(":2:") && e.contains("camera.fov"), "{bad}: {e}");
        }
        let s = load("[camera]\nfov = 179.9\n").unwrap();
        assert!((s.camera.fov_y as f64 * 0.5).tan() > 0.0);
    }

    #[test]
    fn one_key_tables_deny_a_second_key() {
        // serde's derived enums read from a table took the first key and ignored the rest.
        let e = load("[materials.m]\nalbedo = { checker = { cell = 1, even = 1, odd = 0 }, texture = \"x.png\" }\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains(":2:") && e.contains("found both `checker` and `texture`"), "{e}");
        let e = load("[[objects]]\nshape = { quad = { size = [1, 1] }, sphere = { radius = 1 } }\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains(":2:") && e.contains("found both `quad` and `sphere`"), "{e}");
        let e = load("[[objects]]\nshape = {}\n").unwrap_err().to_string();
        assert!(e.contains(":2:") && e.contains("empty table"), "{e}");
        let e = load("[[objects]]\nshape = \"quad\"\n").unwrap_err().to_string();
        assert!(e.contains("expected a shape table"), "{e}");
        let e = load("[materials.m]\nalbedo = { wood = 1 }\n").unwrap_err().to_string();
        assert!(e.contains("unknown variant `wood`"), "{e}");
    }

    #[test]
    fn geometry_is_refused_before_it_is_built() {
        let e = load("[[objects]]\nshape = { sphere = { radius = 1, rings = 3000, sectors = 3000 } }\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains(":2:") && e.contains("9006001 vertices") && e.contains("GiB"), "{e}");
        // 2^21 vertices are fine as a sphere, not with 129 keys (6 GiB); the message
        // counts what the objects before it took.
        let text = "[[objects]]\nshape = { quad = { size = [1, 1] } }\n\
                    [[objects]]\nname = \"ball\"\nshape = { sphere = { radius = 1, rings = 1023, sectors = 2047 } }\n\
                    motion_segments = 128\n[[objects.keys]]\ntime = 0\n[[objects.keys]]\ntime = 1\ntranslate = [1, 0, 0]\n";
        let e = load(text).unwrap_err().to_string();
        assert!(e.contains(":3:") && e.contains("object `ball`: 2097152 vertices × 129 motion keys"), "{e}");
        assert!(
            e.contains("6.13 GiB") && e.contains("with the objects before it") && e.contains("at most 4 GiB"),
            "{e}"
        );
    }

    #[test]
    fn referenced_files_must_be_regular() {
        assert!(read_regular_file(Path::new("/dev/zero")).unwrap_err().contains("not a regular file"));
        assert!(read_regular_file(Path::new("/")).unwrap_err().contains("directory"));
        assert!(read_capped(Path::new("/dev/zero"), 1000).unwrap().is_none());
        let dir = tempfile::tempdir().unwrap();
        let f = dir.path().join("s.toml");
        std::fs::write(&f, "spp = 1").unwrap();
        assert_eq!(read_capped(&f, 7).unwrap().as_deref(), Some(&b"spp = 1"[..]));
        assert!(read_capped(&f, 6).unwrap().is_none());
    }

    #[test]
    fn deformation_topology_difference_is_described() {
        let a = shapes::quad(1.0, 1.0);
        let mut b = a.clone();
        assert_eq!(topology_difference(&a, &b), None);
        b.triangles[1] = [0, 3, 2];
        assert!(topology_difference(&a, &b).unwrap().contains("triangle 1"));
        let c = shapes::cuboid(DVec3::ZERO, DVec3::ONE, false);
        assert!(topology_difference(&a, &c).unwrap().contains("8 vertices instead of 4"));
    }
}
