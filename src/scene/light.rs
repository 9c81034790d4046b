//! Lights: the `[[lights]]` tables (a tagged enum per light type, so serde refuses a
//! key the type does not take), the loaded [`LightMotion`] in scene time, and its bake
//! into the render-space [`Light`] of one frame (through the same [`Bake`] step as
//! objects).

use super::gltf::{Light as GltfLight, LightKind as GltfLightKind};
use super::include::AssetLink;
use super::load::{Baker, Loader};
use super::parse::{v3, Num, Splat3, Vec3Spec};
use super::source::KeyPath;
use super::Rgb;
use crate::geometry::{collapse_static, lerp3, value_at, Bake, Keyframe, TooManyKeys, Track, MAX_TIME_STEPS};
use crate::error::printable;
use crate::{Error, Result};
use glam::{DVec3, Vec3};
use serde::Deserialize;

/// The state of a light at one key, in render space.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LightKey {
    /// Position (point, spot). Unused for a sun.
    pub position: Vec3,
    /// Sun: unit direction *towards* the light. Spot: unit axis the cone points
    /// along. Unused for a point light.
    pub direction: Vec3,
    /// Sun: irradiance on a surface facing it. Point, spot: radiant intensity (W/sr).
    pub intensity: Rgb,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LightKind {
    /// A directional light at infinity.
    Sun,
    /// An isotropic point light, `1/r²` falloff.
    Point,
    /// A point light inside a cone of `cos_half_angle` around its axis. Between
    /// the inner cone (`cos_inner >= cos_half_angle`) and the edge its intensity falls
    /// smoothly, by `a²` with `a = (cos θ - cos_half_angle) / (cos_inner -
    /// cos_half_angle)` (the falloff `KHR_lights_punctual` recommends); `cos_inner ==
    /// cos_half_angle` is a hard edge.
    Spot { cos_half_angle: f32, cos_inner: f32 },
}

/// A delta light with uniform keys over the shutter (like a mesh's keys).
#[derive(Debug, Clone)]
pub struct Light {
    pub name: String,
    pub kind: LightKind,
    /// One key: constant. `K + 1` keys: linear on each of `K` uniform segments.
    pub keys: Vec<LightKey>,
    pub casts_shadows: bool,
}

impl Light {
    pub fn is_static(&self) -> bool {
        self.keys.len() <= 1
    }

    /// The light's state at time `t` (directions re-normalised).
    pub fn at(&self, t: f32) -> LightKey {
        if self.is_static() {
            return self.keys[0];
        }
        value_at(&self.keys, t, |a, b, u| LightKey {
            position: a.position + (b.position - a.position) * u,
            direction: (a.direction + (b.direction - a.direction) * u).normalize_or_zero(),
            intensity: a.intensity + (b.intensity - a.intensity) * u,
        })
    }
}

// ---------------------------------------------------------------------------
// The file format

/// A `[[lights]]` table: `type = "sun" | "point" | "spot"` and the keys that type
/// takes. The document reader turns `type` into the variant (see
/// `parse::tag_externally`, which keeps every key's line for messages).
#[derive(Debug, Clone, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum LightSpec {
    Sun(SunSpec),
    Point(PointSpec),
    Spot(SpotSpec),
}

/// The light types, as `type` names them.
pub const LIGHT_TYPES: &[&str] = &["sun", "point", "spot"];

/// A directional light at infinity.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SunSpec {
    pub name: Option<String>,
    /// Towards the light.
    pub direction: Option<Vec3Spec>,
    pub irradiance: Option<Splat3>,
    pub color: Option<Splat3>,
    pub casts_shadows: Option<bool>,
    pub motion_segments: Option<u32>,
    #[serde(default)]
    pub keys: Vec<SunKeySpec>,
}

/// One `[[lights.keys]]` entry of a sun; what it leaves out holds the previous key's value.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SunKeySpec {
    pub time: Num,
    pub direction: Option<Vec3Spec>,
    pub irradiance: Option<Splat3>,
}

/// An isotropic point light.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PointSpec {
    pub name: Option<String>,
    pub position: Option<Vec3Spec>,
    pub intensity: Option<Splat3>,
    pub color: Option<Splat3>,
    pub casts_shadows: Option<bool>,
    pub motion_segments: Option<u32>,
    #[serde(default)]
    pub keys: Vec<PointKeySpec>,
}

/// One `[[lights.keys]]` entry of a point light.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PointKeySpec {
    pub time: Num,
    pub position: Option<Vec3Spec>,
    pub intensity: Option<Splat3>,
}

/// A point light inside a cone.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpotSpec {
    pub name: Option<String>,
    pub position: Option<Vec3Spec>,
    /// The direction the cone points along.
    pub axis: Option<Vec3Spec>,
    /// Degrees, in (0, 180).
    pub half_angle: Option<Num>,
    /// Degrees, in `[0, half_angle]`: the intensity falls smoothly from here to the
    /// edge. Default `half_angle` (a hard edge).
    pub inner_angle: Option<Num>,
    pub intensity: Option<Splat3>,
    pub color: Option<Splat3>,
    pub casts_shadows: Option<bool>,
    pub motion_segments: Option<u32>,
    #[serde(default)]
    pub keys: Vec<SpotKeySpec>,
}

/// One `[[lights.keys]]` entry of a spot light.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpotKeySpec {
    pub time: Num,
    pub position: Option<Vec3Spec>,
    pub axis: Option<Vec3Spec>,
    pub intensity: Option<Splat3>,
}

/// What a light's table or key sets, whatever its type: position, direction (a sun's
/// `direction`, a spot's `axis`) and power (`irradiance` or `intensity`).
#[derive(Debug, Clone, Copy, Default)]
struct Settable {
    position: Option<DVec3>,
    direction: Option<DVec3>,
    power: Option<DVec3>,
}

/// The keys of one light type, read the same way for every type.
struct Parts<'a> {
    type_name: &'static str,
    name: &'a Option<String>,
    /// Whether the type needs a position (point, spot).
    positioned: bool,
    /// The key of the direction (`direction`, `axis`), when the type has one.
    direction_key: Option<&'static str>,
    /// `irradiance` or `intensity`.
    power_key: &'static str,
    half_angle: Option<Num>,
    color: &'a Option<Splat3>,
    casts_shadows: Option<bool>,
    motion_segments: Option<u32>,
    base: Settable,
    keys: Vec<(Num, Settable)>,
}

impl LightSpec {
    fn parts(&self) -> Parts<'_> {
        let v = |x: &Option<Vec3Spec>| x.as_ref().map(v3);
        let s = |x: &Option<Splat3>| x.as_ref().map(Splat3::dvec3);
        match self {
            LightSpec::Sun(l) => Parts {
                type_name: "sun",
                name: &l.name,
                positioned: false,
                direction_key: Some("direction"),
                power_key: "irradiance",
                half_angle: None,
                color: &l.color,
                casts_shadows: l.casts_shadows,
                motion_segments: l.motion_segments,
                base: Settable { position: None, direction: v(&l.direction), power: s(&l.irradiance) },
                keys: l
                    .keys
                    .iter()
                    .map(|k| (k.time, Settable { position: None, direction: v(&k.direction), power: s(&k.irradiance) }))
                    .collect(),
            },
            LightSpec::Point(l) => Parts {
                type_name: "point",
                name: &l.name,
                positioned: true,
                direction_key: None,
                power_key: "intensity",
                half_angle: None,
                color: &l.color,
                casts_shadows: l.casts_shadows,
                motion_segments: l.motion_segments,
                base: Settable { position: v(&l.position), direction: None, power: s(&l.intensity) },
                keys: l
                    .keys
                    .iter()
                    .map(|k| (k.time, Settable { position: v(&k.position), direction: None, power: s(&k.intensity) }))
                    .collect(),
            },
            LightSpec::Spot(l) => Parts {
                type_name: "spot",
                name: &l.name,
                positioned: true,
                direction_key: Some("axis"),
                power_key: "intensity",
                half_angle: l.half_angle,
                color: &l.color,
                casts_shadows: l.casts_shadows,
                motion_segments: l.motion_segments,
                base: Settable { position: v(&l.position), direction: v(&l.axis), power: s(&l.intensity) },
                keys: l
                    .keys
                    .iter()
                    .map(|k| {
                        (k.time, Settable { position: v(&k.position), direction: v(&k.axis), power: s(&k.intensity) })
                    })
                    .collect(),
            },
        }
    }
}

// ---------------------------------------------------------------------------
// Loading: the light in scene time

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

/// A light loaded and checked, its motion still in scene time: baked per frame.
#[derive(Debug, Clone)]
pub(super) struct LightMotion {
    /// `lights.<i>`, for messages.
    path: KeyPath,
    name: String,
    kind: LightKind,
    source: LightSource,
    casts_shadows: bool,
}

/// Where a light's motion comes from.
#[derive(Debug, Clone)]
enum LightSource {
    /// The scene file: a track in scene time sampled at `segments` keys;
    /// `direction_key` is the key of its direction (`direction`, `axis`), when it
    /// has one.
    Toml { direction_key: Option<&'static str>, track: Track<LightState>, segments: u32 },
    /// A `KHR_lights_punctual` light on a node of a glTF asset.
    Gltf { link: AssetLink, node: usize },
}

impl LightMotion {
    /// The light on `node` of an included glTF asset (`light` = its
    /// `KHR_lights_punctual` entry), see [`super::include`] for the mapping.
    pub(super) fn from_gltf(path: KeyPath, name: String, link: AssetLink, node: usize, light: &GltfLight, casts_shadows: bool) -> LightMotion {
        let kind = match light.kind {
            GltfLightKind::Directional => LightKind::Sun,
            GltfLightKind::Point => LightKind::Point,
            GltfLightKind::Spot { inner_cone_angle, outer_cone_angle } => {
                let cos_half_angle = outer_cone_angle.cos() as f32;
                LightKind::Spot { cos_half_angle, cos_inner: (inner_cone_angle.cos() as f32).max(cos_half_angle) }
            }
        };
        LightMotion { path, name, kind, source: LightSource::Gltf { link, node }, casts_shadows }
    }
}

/// Loads light `i`: every key's state complete and checked.
pub(super) fn load_light(ld: &Loader, i: usize, spec: &LightSpec) -> Result<LightMotion> {
    let p = spec.parts();
    let path = KeyPath::root().key("lights").index(i);
    let name = p.name.clone().unwrap_or_else(|| format!("light{i}"));
    let type_name = p.type_name;
    let color = match p.color {
        Some(c) => ld.non_negative3(c.dvec3(), &path.key("color"))?,
        None => DVec3::ONE,
    };
    let kind = match spec {
        LightSpec::Sun(_) => LightKind::Sun,
        LightSpec::Point(_) => LightKind::Point,
        LightSpec::Spot(_) => {
            let Some(h) = p.half_angle else {
                return Err(ld.err(&path, "a spot light needs `half_angle` (degrees)"));
            };
            if !(h.0 > 0.0 && h.0 < 180.0) {
                return Err(ld.err(&path.key("half_angle"), format!("{}°: must be in (0, 180)", h.0)));
            }
            let cos_half_angle = h.0.to_radians().cos() as f32;
            let cos_inner = match spec {
                LightSpec::Spot(SpotSpec { inner_angle: Some(i), .. }) => {
                    if !(i.0 >= 0.0 && i.0 <= h.0) {
                        return Err(ld.err(
                            &path.key("inner_angle"),
                            format!("{}°: must be in [0, half_angle = {}]", i.0, h.0),
                        ));
                    }
                    (i.0.to_radians().cos() as f32).max(cos_half_angle)
                }
                _ => cos_half_angle,
            };
            LightKind::Spot { cos_half_angle, cos_inner }
        }
    };

    let kp = path.key("keys");
    let times = ld.sorted_times(&p.keys.iter().map(|k| k.0).collect::<Vec<_>>(), |i| kp.index(i).key("time"))?;
    let check_state = |s: Settable, at: &KeyPath| -> Result<LightState> {
        if p.positioned && s.position.is_none() {
            return Err(ld.err(at, format!("a {type_name} light needs `position`")));
        }
        let direction = match (s.direction, p.direction_key) {
            (Some(d), Some(key)) => ld.unit(d, &at.key(key))?,
            (None, Some(key)) => return Err(ld.err(at, format!("a {type_name} light needs `{key}`"))),
            (_, None) => DVec3::ZERO,
        };
        let power = ld.non_negative3(s.power.unwrap_or(DVec3::ONE), &at.key(p.power_key))?;
        Ok(LightState { position: s.position.unwrap_or(DVec3::ZERO), direction, intensity: power * color })
    };
    // The state before the first key, with what is unset left as None.
    let mut state = p.base;
    let mut states = Vec::with_capacity(p.keys.len().max(1));
    if p.keys.is_empty() {
        states.push(check_state(state, &path)?);
    }
    for (k, (_, key)) in p.keys.iter().enumerate() {
        state = Settable {
            position: key.position.or(state.position),
            direction: key.direction.or(state.direction),
            power: key.power.or(state.power),
        };
        states.push(check_state(state, &kp.index(k))?);
    }
    let track = Track::new(if p.keys.is_empty() { vec![0.0] } else { times }, states)
        .ok_or_else(|| Error::Internal("a light track without keys".into()))?;
    let segments = ld.segments(p.motion_segments, &path.key("motion_segments"))?;
    let (direction_key, casts_shadows) = (p.direction_key, p.casts_shadows.unwrap_or(true));
    Ok(LightMotion { path, name, kind, source: LightSource::Toml { direction_key, track, segments }, casts_shadows })
}

// ---------------------------------------------------------------------------
// Baking: the light in render space at one frame

impl LightMotion {
    /// The render-space light over `bk`'s shutter, seen by its camera.
    pub(super) fn bake(&self, bk: &Baker<'_>) -> Result<Light> {
        let (path, name) = (&self.path, &self.name);
        let shown = printable(name);
        let kp = path.key("keys");
        let (segments, mut samples) = match &self.source {
            LightSource::Toml { direction_key, track, segments } => {
                let mut samples = Vec::with_capacity(*segments as usize + 1);
                for s in bk.shutter.key_times(*segments) {
                    let mut st = track.at(s);
                    if let Some(key) = direction_key {
                        let l = st.direction.length();
                        if l < 1e-12 {
                            return Err(bk.ld.err(&kp, format!("the {key} interpolates to zero at scene time {s}")));
                        }
                        st.direction /= l;
                    }
                    samples.push(st);
                }
                (*segments, samples)
            }
            LightSource::Gltf { link, node } => {
                let segments = link.segments(*node, &bk.shutter)?;
                let mut samples = Vec::with_capacity(segments as usize + 1);
                for s in bk.shutter.key_times(segments) {
                    let pose = link.asset.pose(link.tau(s));
                    let lights = link.asset.lights_at(&pose)?;
                    let Some(l) = lights.iter().find(|l| l.node == *node) else {
                        return Err(Error::Internal(format!("light `{name}`: its node holds no light")));
                    };
                    let color = DVec3::from_array(l.color) * l.intensity;
                    samples.push(LightState {
                        position: if self.kind == LightKind::Sun { DVec3::ZERO } else { l.position },
                        // A sun's direction is towards the light; a spot's, its axis.
                        direction: match self.kind {
                            LightKind::Sun => -l.direction,
                            LightKind::Point => DVec3::ZERO,
                            LightKind::Spot { .. } => l.direction,
                        },
                        intensity: color,
                    });
                }
                (segments, samples)
            }
        };
        let light_moving = samples.iter().any(|s| *s != samples[0]);
        if !light_moving {
            samples.truncate(1);
        }
        let cam = bk.camera;
        let bake = Bake::new(segments, light_moving, cam).map_err(|TooManyKeys { own, camera, segments: k }| {
            bk.ld.err(
                &path.key("motion_segments"),
                format!(
                    "light `{shown}`: {own} light segments seen by a camera with {camera} segments need \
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
            return Err(bk.ld.err(path, format!("light `{shown}`: values are not finite (too large for f32)")));
        }
        collapse_static(&mut keys);
        Ok(Light { name: name.clone(), kind: self.kind, keys, casts_shadows: self.casts_shadows })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::load::tests::load;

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
        assert!(matches!(spot.kind, LightKind::Spot { cos_half_angle, cos_inner } if (cos_half_angle - 0.5).abs() < 1e-7 && cos_inner == cos_half_angle));
        let sun = &s.lights[1];
        assert_eq!(sun.keys.len(), 3);
        assert_eq!(sun.keys[1].intensity, Vec3::splat(2.0));
        assert_eq!(sun.keys[2].direction, Vec3::Z);
    }

    /// serde refuses what a light type does not take, at the key's line; what the
    /// type needs is checked after, at the light's (or key's) line.
    #[test]
    fn light_types_deny_foreign_keys() {
        let e =
            load("[[lights]]\ntype = \"sun\"\ndirection = [0, 0, 1]\nposition = [0, 0, 0]\n").unwrap_err().to_string();
        assert!(e.contains(":4:") && e.contains("unknown field `position`"), "{e}");
        let e = load("[[lights]]\ntype = \"sun\"\ndirection = [0, 0, 1]\n[[lights.keys]]\ntime = 0\naxis = [0, 0, 1]\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains(":6:") && e.contains("unknown field `axis`"), "{e}");
        let e = load("[[lights]]\nname = \"lamp\"\nhalf_angle = 30\ntype = \"point\"\nposition = [0, 0, 0]\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains(":3:") && e.contains("unknown field `half_angle`"), "{e}");
        let e = load("[[lights]]\ntype = \"point\"\n").unwrap_err().to_string();
        assert!(e.contains(":1:") && e.contains("needs `position`"), "{e}");
        let e = load("[[lights]]\ntype = \"spot\"\nposition = [0, 0, 0]\naxis = [0, 0, 0]\nhalf_angle = 10\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains(":4:") && e.contains("non-zero"), "{e}");
        let e = load("[[lights]]\ntype = \"area\"\n").unwrap_err().to_string();
        assert!(e.contains(":2:") && e.contains("unknown variant `area`") && e.contains("spot"), "{e}");
        let e = load("[[lights]]\nposition = [0, 0, 0]\n").unwrap_err().to_string();
        assert!(e.contains(":1:") && e.contains("`type`") && e.contains("sun, point or spot"), "{e}");
        let e = load("[[lights]]\ntype = 3\n").unwrap_err().to_string();
        assert!(e.contains(":2:") && e.contains("`type`"), "{e}");
        // A foreign key put there by --set names the override.
        let set = [("lights.0.position".to_string(), "[0, 0, 0]".to_string())];
        let e = crate::scene::load_scene_str(std::path::Path::new("/x/s.toml"), "[[lights]]\ntype = \"sun\"\ndirection = [0, 0, 1]\n", &set)
            .unwrap_err()
            .to_string();
        assert!(e.contains("--set lights.0.position=[0, 0, 0]") && e.contains("unknown field `position`"), "{e}");
    }
}
