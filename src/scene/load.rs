//! Loading a scene file into render space (DESIGN.md §1), in two steps:
//!
//! 1. [`SceneDescription::load`]: read the file once, apply the command line's
//!    [`Overrides`] (typed flags on the parsed document; `--set` edits on the text),
//!    deserialize it ([`super::parse`]), check everything serde cannot, read the OBJ
//!    and PNG files it references (relative to the scene file, each once) and keep
//!    every motion in scene time. Each element loads in its own module, next to its
//!    type: [`super::settings`], [`super::camera`], [`super::material`],
//!    [`super::object`], [`super::light`].
//! 2. [`SceneDescription::bake`]: for one frame, the shutter in scene time
//!    (`frame + open + t (close - open)`, `frame = render.frame` unless `--frames`
//!    names it, so the shutter is relative to the frame and keys are in frames), the
//!    camera at its keys, and every object and light through the one bake step of
//!    [`crate::geometry::bake`] into a render-space [`Scene`]. `staa render --frames`
//!    loads once and bakes per frame.
//!
//! Every problem is an [`Error::Invalid`] at the scene file and line of the value (or
//! naming the `--set` override or flag that supplied it); a scene file that cannot be
//! read is an [`Error::Io`]. This module reads files; it writes nothing.

use super::camera::{load_camera, Camera, CameraMotion, RelativeShutter};
use super::gltf::{Asset, LoadOptions};
use super::include::{camera_table_key, load_include};
use super::light::{load_light, LightMotion};
use super::material::load_material;
use super::object::{load_object, ObjectMotion};
use super::parse::{read_document, Num, SceneFile};
use super::settings::{load_outputs, load_settings, AccelKind, Method, Outputs, RenderSettings};
use super::shapes::LocalMesh;
use super::source::{fmt3, fmt_num, KeyPath, Override, Source};
use super::texture::{load_png, Texture};
use super::{obj, Rgb, Scene};
use crate::geometry::{CameraKeys, Shutter, MAX_TIME_STEPS};
use crate::math::unit_vector;
use crate::{Error, Result};
use glam::{DVec3, Vec3};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Largest `motion_segments` (Embree takes at most [`MAX_TIME_STEPS`] keys).
pub const MAX_SEGMENTS: u32 = MAX_TIME_STEPS as u32 - 1;
/// Largest scene file read, in bytes (the geometry lives in OBJ files). Parsing
/// TOML takes about 50 to 80 bytes of memory per input byte (the `toml` crate
/// lexes the whole text into tokens and events before it builds the document),
/// loading small objects up to about 105 (`benches/memory.sh parse`): a scene file
/// at this limit peaks near 3.5 GB.
pub const MAX_SCENE_BYTES: u64 = 32 << 20;
pub(super) const GIB: f64 = (1u64 << 30) as f64;

/// What the command line puts over the scene file. The typed flags are set on the
/// parsed document (and named in messages as the flag); `set`, the generic path, is
/// `--set KEY=VALUE` edits of the text before it is read, applied in order, and
/// wins over a flag for the same key.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Overrides {
    /// `--method`: `render.method`.
    pub method: Option<Method>,
    /// `--spp`: `render.spp` and `render.visibility_samples` (only the effective
    /// method's key is used).
    pub spp: Option<u32>,
    /// `--res WxH`: `render.width`, `render.height`.
    pub resolution: Option<(u32, u32)>,
    /// `--seed`: `render.seed`.
    pub seed: Option<u64>,
    /// `--accel`: `render.accel`.
    pub accel: Option<AccelKind>,
    /// `--target-error`: `render.target_error`.
    pub target_error: Option<f64>,
    /// `--set KEY=VALUE`, in order.
    pub set: Vec<(String, String)>,
}

impl Overrides {
    /// Only `--set`s.
    pub fn set(set: &[(String, String)]) -> Overrides {
        Overrides { set: set.to_vec(), ..Overrides::default() }
    }

    /// Sets the typed flags on `doc`, except where a `--set` (already in `src`)
    /// covers the key, and records each for messages (below the `--set`s).
    fn apply(&self, doc: &mut SceneFile, src: &mut Source) {
        let render = KeyPath::root().key("render");
        let mut flags: Vec<Override> = Vec::new();
        let mut flag = |key: &str, origin: String, set: &mut dyn FnMut(&mut SceneFile)| {
            let path = render.key(key);
            if src.overrides.iter().any(|o| o.path.is_prefix_of(&path)) {
                return;
            }
            set(doc);
            flags.push(Override { path, origin });
        };
        if let Some(m) = self.method {
            flag("method", format!("--method {}", m.name()), &mut |d| d.render.method = Some(m));
        }
        if let Some(n) = self.spp {
            flag("spp", format!("--spp {n}"), &mut |d| d.render.spp = Some(n));
            flag("visibility_samples", format!("--spp {n}"), &mut |d| d.render.visibility_samples = Some(n));
        }
        if let Some((w, h)) = self.resolution {
            flag("width", format!("--res {w}x{h}"), &mut |d| d.render.width = Some(w));
            flag("height", format!("--res {w}x{h}"), &mut |d| d.render.height = Some(h));
        }
        if let Some(s) = self.seed {
            flag("seed", format!("--seed {s}"), &mut |d| d.render.seed = Some(super::settings::Seed(s)));
        }
        if let Some(a) = self.accel {
            flag("accel", format!("--accel {}", a.name()), &mut |d| d.render.accel = Some(a));
        }
        if let Some(e) = self.target_error {
            flag("target_error", format!("--target-error {e}"), &mut |d| d.render.target_error = Some(super::parse::Num(e)));
        }
        src.overrides.splice(0..0, flags);
    }
}

/// Reads, parses, loads and bakes the scene file at `path` at its own frame,
/// applying `--set key=value` overrides (dotted keys into the scene document)
/// before validation.
///
/// A missing or unreadable scene file is [`Error::Io`]; everything else wrong with
/// the input is [`Error::Invalid`] with the file and, where there is one, the line.
pub fn load_scene(path: &Path, overrides: &[(String, String)]) -> Result<Scene> {
    SceneDescription::load(path, &Overrides::set(overrides))?.bake(None)
}

/// Loads and bakes scene `text` as if read from `path` (which names it in messages
/// and anchors relative OBJ/PNG paths).
pub fn load_scene_str(path: &Path, text: &str, overrides: &[(String, String)]) -> Result<Scene> {
    SceneDescription::from_str(path, text, &Overrides::set(overrides))?.bake(None)
}

/// Whether `path` names a glTF asset (`.glb`, `.gltf`, any case).
pub fn is_gltf(path: &Path) -> bool {
    path.extension().and_then(|e| e.to_str()).is_some_and(|e| e.eq_ignore_ascii_case("glb") || e.eq_ignore_ascii_case("gltf"))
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

/// What loading shares: where errors point, and the files read so far (each once).
pub(super) struct Loader {
    pub(super) src: Source,
    textures: HashMap<PathBuf, Arc<Texture>>,
    objs: HashMap<PathBuf, Arc<LocalMesh>>,
    /// glTF assets by file and the animation chosen.
    assets: HashMap<(PathBuf, Option<String>), Arc<Asset>>,
    /// The scene is a `.glb`/`.gltf` rendered directly: its errors name the asset
    /// alone (the `[include]` around it is staa's, not the user's).
    direct: bool,
}

impl Loader {
    pub(super) fn err(&self, path: &KeyPath, message: impl std::fmt::Display) -> Error {
        self.src.error(path, message)
    }

    pub(super) fn positive(&self, v: Option<u32>, default: u32, path: &KeyPath) -> Result<u32> {
        match v {
            Some(0) => Err(self.err(path, "must be at least 1")),
            Some(v) => Ok(v),
            None => Ok(default),
        }
    }

    /// A `motion_segments` value (default 1, at most [`MAX_SEGMENTS`]).
    pub(super) fn segments(&self, v: Option<u32>, path: &KeyPath) -> Result<u32> {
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

    pub(super) fn non_negative(&self, v: f64, path: &KeyPath) -> Result<f64> {
        if v < 0.0 {
            Err(self.err(path, format!("must not be negative, found {v}")))
        } else {
            Ok(v)
        }
    }

    pub(super) fn non_negative3(&self, v: DVec3, path: &KeyPath) -> Result<DVec3> {
        if v.min_element() < 0.0 {
            Err(self.err(path, format!("must not be negative, found {}", fmt3(v))))
        } else {
            Ok(v)
        }
    }

    /// A colour the renderer shades with in `f32` (an albedo, a specular colour, the
    /// background radiance): not negative, and within `f32` (a value beyond
    /// `f32::MAX` would be `inf` in every pixel it reaches), like the lights.
    pub(super) fn colour(&self, v: DVec3, path: &KeyPath) -> Result<Vec3> {
        let v = self.non_negative3(v, path)?;
        if !v.as_vec3().is_finite() {
            return Err(self.err(
                path,
                format!("{} is beyond the largest f32 ({:e}): staa shades in f32", fmt3(v), f32::MAX),
            ));
        }
        Ok(v.as_vec3())
    }

    /// A positive number the renderer uses in `f32` (a specular exponent, a checker
    /// cell): above zero and within `f32` after rounding (`what` names it).
    pub(super) fn positive_f32(&self, v: f64, what: &str, path: &KeyPath) -> Result<f32> {
        let x = v as f32;
        if !(v > 0.0) {
            return Err(self.err(path, format!("{what} {} must be positive", fmt_num(v))));
        }
        if !(x > 0.0 && x.is_finite()) {
            return Err(self.err(
                path,
                format!(
                    "{what} {} is {} in f32: it must be within [{:e}, {:e}]",
                    fmt_num(v),
                    if x == 0.0 { "0" } else { "inf" },
                    f32::from_bits(1),
                    f32::MAX
                ),
            ));
        }
        Ok(x)
    }

    /// `v` as a unit vector; refused (at `path`) only when it is the zero vector.
    /// Huge or tiny finite vectors are normalised without overflow or underflow.
    pub(super) fn unit(&self, v: DVec3, path: &KeyPath) -> Result<DVec3> {
        unit_vector(v).ok_or_else(|| self.err(path, format!("must be a non-zero vector, found {}", fmt3(v))))
    }

    /// Key times must increase strictly.
    pub(super) fn sorted_times(&self, times: &[Num], path: impl Fn(usize) -> KeyPath) -> Result<Vec<f64>> {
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

    /// The PNG texture `name` (relative to the scene), read once.
    pub(super) fn texture(&mut self, name: &str, path: &KeyPath) -> Result<Arc<Texture>> {
        let file = self.src.resolve(name);
        if let Some(t) = self.textures.get(&file) {
            return Ok(t.clone());
        }
        let others: u64 = self.textures.values().map(|t| t.width as u64 * t.height as u64).sum();
        let t = Arc::new(
            load_png(&file, others).map_err(|reason| self.err(path, format!("texture {}: {reason}", file.display())))?,
        );
        self.textures.insert(file, t.clone());
        Ok(t)
    }

    /// The glTF asset `name` (relative to the scene) with `animation` chosen, read once.
    pub(super) fn gltf(&mut self, name: &str, animation: Option<&str>, path: &KeyPath) -> Result<Arc<Asset>> {
        let file = self.src.resolve(name);
        let key = (file.clone(), animation.map(str::to_string));
        if let Some(a) = self.assets.get(&key) {
            return Ok(a.clone());
        }
        let options = LoadOptions { animation: animation.map(str::to_string) };
        let asset = Asset::load(&file, &options).map_err(|e| if self.direct { e } else { self.err(path, e) })?;
        let asset = Arc::new(asset);
        self.assets.insert(key, asset.clone());
        Ok(asset)
    }

    /// The OBJ mesh `name` (relative to the scene), read once.
    pub(super) fn obj(&mut self, name: &str, path: &KeyPath) -> Result<Arc<LocalMesh>> {
        let file = self.src.resolve(name);
        if let Some(m) = self.objs.get(&file) {
            return Ok(m.clone());
        }
        let bytes =
            read_regular_file(&file).map_err(|e| self.err(path, format!("cannot read OBJ {}: {e}", file.display())))?;
        let text = String::from_utf8_lossy(&bytes);
        let mesh = obj::parse_obj(&text).map_err(|e| match e.line {
            Some(l) => self.err(path, format!("OBJ {}:{l}: {}", file.display(), e.message)),
            None => self.err(path, format!("OBJ {}: {}", file.display(), e.message)),
        })?;
        let mesh = Arc::new(mesh);
        self.objs.insert(file, mesh.clone());
        Ok(mesh)
    }
}

/// What baking one frame shares: the shutter, the camera at its keys, and the
/// render-space geometry baked so far (against [`super::object::MAX_GEOMETRY_BYTES`]).
pub(super) struct Baker<'a> {
    pub(super) ld: &'a Loader,
    pub(super) shutter: Shutter,
    pub(super) camera: &'a CameraKeys,
    pub(super) geometry_bytes: u64,
}

/// A scene file read, checked and loaded — files read, every motion in scene time —
/// for any frame: [`bake`](SceneDescription::bake) it into the render-space
/// [`Scene`] of one.
pub struct SceneDescription {
    ld: Loader,
    settings: RenderSettings,
    outputs: Outputs,
    /// `render.frame`: the frame baked when none is named.
    frame: f64,
    shutter: RelativeShutter,
    camera: Camera,
    camera_motion: CameraMotion,
    objects: Vec<ObjectMotion>,
    lights: Vec<LightMotion>,
    background: Rgb,
}

impl SceneDescription {
    /// Reads and loads the scene file at `path` with the command line's `overrides`.
    pub fn load(path: &Path, overrides: &Overrides) -> Result<SceneDescription> {
        if is_gltf(path) {
            // A glTF asset alone: the scene `[include] file = "<it>"` (so every
            // `--set` works on it), with the asset's own messages.
            let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
            let text = format!("[include]\nfile = {}\n", toml_edit::Value::from(name));
            return SceneDescription::from_text(path, &text, overrides, true);
        }
        let bytes = read_capped(path, MAX_SCENE_BYTES).map_err(|e| Error::io(path, e))?;
        let Some(bytes) = bytes else {
            return Err(Error::invalid_at(
                path,
                None,
                format!(
                    "the scene file is larger than {} MiB, the most staa reads (reading TOML takes up to about \
                     100 bytes of memory per byte of text): put large geometry in OBJ or glTF files",
                    MAX_SCENE_BYTES >> 20
                ),
            ));
        };
        let text = String::from_utf8(bytes).map_err(|e| {
            let line =
                super::source::line_of_offset(&String::from_utf8_lossy(e.as_bytes()), e.utf8_error().valid_up_to());
            Error::invalid_at(path, Some(line), "the scene file is not valid UTF-8")
        })?;
        SceneDescription::from_str(path, &text, overrides)
    }

    /// Loads scene `text` as if read from `path` (which names it in messages and
    /// anchors relative OBJ/PNG paths). A leading byte order mark is not part of the
    /// text.
    pub fn from_str(path: &Path, text: &str, overrides: &Overrides) -> Result<SceneDescription> {
        SceneDescription::from_text(path, text, overrides, false)
    }

    fn from_text(path: &Path, text: &str, overrides: &Overrides, direct: bool) -> Result<SceneDescription> {
        let text = super::source::strip_bom(text);
        let (mut doc, mut src) = read_document(path, text, &overrides.set)?;
        overrides.apply(&mut doc, &mut src);
        let mut ld = Loader { src, textures: HashMap::new(), objs: HashMap::new(), assets: HashMap::new(), direct };
        let root = KeyPath::root();
        let settings = load_settings(&ld, &doc.render, &root.key("render"))?;
        let shutter = RelativeShutter::load(&ld, &doc.shutter)?;
        super::include::fps(&ld, &doc)?;
        let included = match &doc.include {
            Some(inc) => Some(load_include(&mut ld, &doc, inc)?),
            None => None,
        };
        let (camera, camera_motion) = match included.as_ref().and_then(|i| i.camera.clone()) {
            Some(c) => {
                if let Some(key) = camera_table_key(&doc) {
                    return Err(ld.err(
                        &root.key("camera").key(key),
                        "the scene renders through the included glTF camera: `[camera]` must be empty \
                         (or set `include.use_camera = false`)",
                    ));
                }
                c
            }
            None => load_camera(&ld, &doc.camera)?,
        };
        let (inc_objects, inc_lights) = match included {
            Some(i) => (i.objects, i.lights),
            None => (Vec::new(), Vec::new()),
        };

        // Every named material is checked (and its texture read), used or not.
        for (name, spec) in &doc.materials {
            load_material(&mut ld, spec, &root.key("materials").key(name), None, None)?;
        }

        // The included asset's objects first (in its scene order), then the file's.
        let mut names: HashMap<String, String> = HashMap::new();
        for o in &inc_objects {
            names.insert(o.name().to_string(), "the included asset".into());
        }
        let mut objects = inc_objects;
        for (i, spec) in doc.objects.iter().enumerate() {
            let obj = load_object(&mut ld, &doc, i, spec)?;
            if let Some(first) = names.insert(obj.name().to_string(), format!("object {i}")) {
                return Err(ld.err(
                    &root.key("objects").index(i).key("name"),
                    format!("object name `{}` is already used by {first}", crate::error::printable(obj.name())),
                ));
            }
            objects.push(obj);
        }

        let mut lights = inc_lights;
        for (i, spec) in doc.lights.iter().enumerate() {
            lights.push(load_light(&ld, i, spec)?);
        }

        let background = match &doc.background {
            Some(b) => ld.colour(b.dvec3(), &root.key("background"))?,
            None => Vec3::ZERO,
        };
        let mut outputs = load_outputs(&ld, &doc.output)?;
        // The frame with the scene's own AOVs (the command line's are checked
        // before rendering): refused at `[output] aovs`.
        let channels = crate::render::Channel::count(outputs.aovs, outputs.cryptomatte_ranks);
        super::settings::check_frame_bytes(
            &format!("{} × {} pixels", settings.width, settings.height),
            settings.width as u64 * settings.height as u64,
            channels,
            false,
            false,
        )
        .map_err(|m| ld.err(&root.key("output").key("aovs"), m))?;
        outputs.material_names = objects.iter().map(|o| o.material_name().to_string()).collect();
        let frame = doc.render.frame.map_or(0.0, |n| n.0);
        Ok(SceneDescription {
            ld,
            settings,
            outputs,
            frame,
            shutter,
            camera,
            camera_motion,
            objects,
            lights,
            background,
        })
    }

    /// The `[render]` settings (the same for every frame).
    pub fn settings(&self) -> &RenderSettings {
        &self.settings
    }

    /// The `[output]` table (the same for every frame).
    pub fn outputs(&self) -> &Outputs {
        &self.outputs
    }

    /// The scene file (for messages).
    pub fn source(&self) -> &Path {
        &self.ld.src.file
    }

    /// The render-space scene of `frame` (`None`: the scene's `render.frame`).
    pub fn bake(&self, frame: Option<u32>) -> Result<Scene> {
        let ld = &self.ld;
        let shutter = match frame {
            None => self.shutter.at_frame(self.frame).map_err(|m| ld.err(&KeyPath::root().key("render").key("frame"), m)),
            Some(f) => self.shutter.at_frame(f as f64).map_err(|m| Error::invalid_at(&ld.src.file, None, m)),
        }?;
        let camera_keys = self.camera_motion.bake(ld, &shutter)?;
        let mut bk = Baker { ld, shutter, camera: &camera_keys, geometry_bytes: 0 };
        let objects = self.objects.iter().map(|o| o.bake(&mut bk)).collect::<Result<Vec<_>>>()?;
        let lights = self.lights.iter().map(|l| l.bake(&bk)).collect::<Result<Vec<_>>>()?;
        Ok(Scene {
            source: ld.src.file.clone(),
            camera: self.camera,
            shutter,
            objects,
            lights,
            background: self.background,
            settings: self.settings.clone(),
            outputs: self.outputs.clone(),
            inputs: self.inputs(),
        })
    }

    /// The files the scene read besides the scene file (OBJ meshes, textures,
    /// glTF assets), sorted: an output must not replace one.
    pub fn inputs(&self) -> Vec<PathBuf> {
        let mut inputs: Vec<PathBuf> =
            self.ld.objs.keys().chain(self.ld.textures.keys()).chain(self.ld.assets.keys().map(|k| &k.0)).cloned().collect();
        inputs.sort();
        inputs.dedup();
        inputs
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::scene::{AccelKind, Albedo, Method, PixelFilter, PixelFilterKind};
    use glam::Vec3;

    pub(crate) fn load(text: &str) -> Result<Scene> {
        load_scene_str(Path::new("/nonexistent/test.toml"), text, &[])
    }

    pub(crate) fn close(a: Vec3, b: Vec3, eps: f32) -> bool {
        (a - b).abs().max_element() <= eps
    }

    #[test]
    fn typed_flags_set_the_document_and_name_themselves() {
        let p = Path::new("/x/s.toml");
        let text = "[render]\nwidth = 64\n[[objects]]\nshape = { quad = { size = [1, 1] } }\n";
        let o = Overrides { resolution: Some((40000, 4)), ..Overrides::default() };
        let e = SceneDescription::from_str(p, text, &o).err().expect("too wide").to_string();
        assert!(e.starts_with("/x/s.toml: --res 40000x4: render.width:"), "{e}");
        // A --set of the same key wins over the flag (and only over that key).
        let o = Overrides { resolution: Some((4, 4)), set: vec![("render.width".into(), "8".into())], ..Overrides::default() };
        let d = SceneDescription::from_str(p, text, &o).unwrap();
        assert_eq!((d.settings().width, d.settings().height), (8, 4));
        // --spp sets both sample counts; --method, --seed and --accel their keys.
        let o = Overrides {
            spp: Some(3),
            method: Some(Method::Stochastic),
            seed: Some(9),
            accel: Some(AccelKind::BruteForce),
            ..Overrides::default()
        };
        let s = SceneDescription::from_str(p, text, &o).unwrap().settings().clone();
        assert_eq!((s.spp, s.visibility_samples, s.method, s.seed, s.accel), (3, 3, Method::Stochastic, 9, AccelKind::BruteForce));
        let e = SceneDescription::from_str(p, text, &Overrides { spp: Some(70000), ..Overrides::default() })
            .err()
            .expect("too many samples")
            .to_string();
        assert!(e.contains("--spp 70000: render.spp: 70000: at most 65536"), "{e}");
    }

    /// Loaded once, baked per frame: each frame is exactly what loading the file at
    /// that frame gives (what `staa render --frames` relies on).
    #[test]
    fn a_description_bakes_any_frame_as_the_file_at_that_frame() {
        let p = Path::new("/x/s.toml");
        let text = "[shutter]\nopen = 0\nclose = 0.5\n[camera]\nmotion_segments = 2\n\
                    [[camera.keys]]\ntime = 0\nposition = [0, 0, 4]\n[[camera.keys]]\ntime = 30\nposition = [3, 0, 4]\n\
                    [[objects]]\nshape = { sphere = { radius = 1, rings = 4, sectors = 6 } }\nmotion_segments = 3\n\
                    [[objects.keys]]\ntime = 10\ntranslate = [0, 0, -5]\n\
                    [[objects.keys]]\ntime = 20\ntranslate = [10, 0, -5]\nrotate = { axis = [0, 1, 0], angle = 90 }\n\
                    [[lights]]\ntype = \"spot\"\nposition = [0, 2, 0]\naxis = [0, -1, 0]\nhalf_angle = 30\n\
                    [[lights.keys]]\ntime = 0\n[[lights.keys]]\ntime = 15\nposition = [5, 2, 0]\n";
        let d = SceneDescription::from_str(p, text, &Overrides::default()).unwrap();
        for f in [0u32, 3, 12, 25, 40] {
            let baked = d.bake(Some(f)).unwrap();
            let direct = load_scene_str(p, text, &[("render.frame".into(), f.to_string())]).unwrap();
            assert_eq!(baked.shutter, direct.shutter, "frame {f}");
            assert_eq!(baked.objects.len(), direct.objects.len());
            for (a, b) in baked.objects.iter().zip(&direct.objects) {
                assert_eq!(a.mesh, b.mesh, "frame {f}");
            }
            for (a, b) in baked.lights.iter().zip(&direct.lights) {
                assert_eq!(a.keys, b.keys, "frame {f}");
            }
        }
        assert!(d.bake(Some(12)).unwrap().objects[0].mesh.segments() == 6, "lcm of 3 and 2");
        assert!(d.bake(Some(25)).unwrap().objects[0].mesh.segments() == 2, "after its keys: the camera's only");
        assert!(d.bake(Some(40)).unwrap().objects[0].mesh.is_static(), "after every key: nothing moves");
    }

    /// `target_error` defaults to the clean default only for an analytic render
    /// that fixes no sample count (in the scene, by `--set` or by `--spp`).
    #[test]
    fn the_target_error_default_gives_way_to_fixed_counts() {
        use crate::scene::settings::DEFAULT_TARGET_ERROR;
        let p = Path::new("/x/s.toml");
        let target = |text: &str, o: &Overrides| SceneDescription::from_str(p, text, o).and_then(|d| d.bake(None)).unwrap().settings.target_error;
        let none = Overrides::default();
        assert_eq!(target("", &none), DEFAULT_TARGET_ERROR);
        assert_eq!(target("[render]\nmax_samples = 64\nvisibility_contrast = 0.2\n", &none), DEFAULT_TARGET_ERROR);
        for key in ["visibility_samples", "shading_samples", "visibility_adaptive", "shading_adaptive", "shading_samples_adaptive"] {
            assert_eq!(target(&format!("[render]\n{key} = 2\n"), &none), 0.0, "{key}");
            let set = Overrides { set: vec![(format!("render.{key}"), "2".into())], ..Overrides::default() };
            assert_eq!(target("", &set), 0.0, "--set render.{key}");
        }
        assert_eq!(target("", &Overrides { spp: Some(4), ..Overrides::default() }), 0.0, "--spp");
        assert_eq!(target("[render]\nmethod = \"stochastic\"\n", &none), 0.0);
        assert_eq!(target("[render]\nvisibility_samples = 8\ntarget_error = 0.01\n", &none), 0.01);
        assert_eq!(target("[render]\ntarget_error = 0\n", &none), 0.0);
        // The contrast-driven extra positions: off in target-error mode unless asked for.
        let adaptive = |text: &str, o: &Overrides| SceneDescription::from_str(p, text, o).and_then(|d| d.bake(None)).unwrap().settings.visibility_adaptive;
        let default = RenderSettings::default().visibility_adaptive;
        assert_eq!(adaptive("", &none), 0);
        assert_eq!(adaptive("", &Overrides { target_error: Some(0.01), ..Overrides::default() }), 0);
        assert_eq!(adaptive("[render]\ntarget_error = 0.01\nvisibility_adaptive = 3\n", &none), 3);
        assert_eq!(adaptive("[render]\nvisibility_samples = 2\n", &none), default);
        assert_eq!(adaptive("[render]\ntarget_error = 0\n", &none), default);
        assert_eq!(adaptive("[render]\nmethod = \"stochastic\"\ntarget_error = 0.01\n", &none), default);
    }

    #[test]
    fn empty_scene_is_valid_and_defaulted() {
        let s = load("").unwrap();
        assert!(s.objects.is_empty() && s.lights.is_empty());
        // The clean default: target-error mode (no sample count set).
        // (whose refinement is its estimate's: no contrast-driven extra positions).
        let target = RenderSettings { target_error: crate::scene::settings::DEFAULT_TARGET_ERROR, visibility_adaptive: 0, ..RenderSettings::default() };
        assert_eq!(s.settings, target);
        assert_eq!(s.shutter, Shutter { open: 0.0, close: 1.0 });
        assert_eq!(s.background, Vec3::ZERO);
        assert!((s.camera.fov_y as f64 - 2.0 * 0.5f64.atan()).abs() < 1e-6);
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
    fn fov_is_checked_as_the_renderer_uses_it() {
        for bad in ["0", "180", "179.99999999", "1e-300", "-1"] {
            let e = load(&format!("[camera]\nfov = {bad}\n")).unwrap_err().to_string();
            assert!(e.contains(":2:") && e.contains("camera.fov"), "{bad}: {e}");
        }
        let s = load("[camera]\nfov = 179.9\n").unwrap();
        assert!((s.camera.fov_y as f64 * 0.5).tan() > 0.0);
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
}
