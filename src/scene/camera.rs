//! The camera and its shutter: the `[camera]` and `[shutter]` tables, the pinhole
//! [`Camera`] they become, and the camera's motion baked into [`CameraKeys`] (render
//! space is camera space, so every other motion is baked through these keys).

use super::include::AssetLink;
use super::load::Loader;
use super::parse::{v3, Num, Vec3Spec};
use super::source::KeyPath;
use crate::geometry::{locate, CameraKey, CameraKeys, Shutter, Track};
use crate::{Error, Result};
use glam::DVec3;
use serde::Deserialize;

/// Default vertical field of view: `2 atan(1/2)`, the paper scenes' camera.
pub const DEFAULT_FOV_DEGREES: f64 = 53.13010235415598;

/// The pinhole camera. Its position and orientation are baked into render space;
/// what remains is the projection.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    /// Vertical field of view in radians.
    pub fov_y: f32,
}

/// `[shutter]`: scene times (frames) at `t = 0` and `t = 1`, relative to
/// `render.frame`.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ShutterSpec {
    pub open: Option<Num>,
    pub close: Option<Num>,
}

/// One `[[camera.keys]]` entry; what it leaves out holds the previous key's value.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraKeySpec {
    pub time: Num,
    pub position: Option<Vec3Spec>,
    pub look_at: Option<Vec3Spec>,
    pub up: Option<Vec3Spec>,
}

/// `[camera]`. The top-level `position`/`look_at`/`up` are the camera's state
/// before its first key (or always, without keys).
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraSpec {
    /// Vertical field of view in degrees.
    pub fov: Option<Num>,
    pub position: Option<Vec3Spec>,
    pub look_at: Option<Vec3Spec>,
    pub up: Option<Vec3Spec>,
    pub motion_segments: Option<u32>,
    #[serde(default)]
    pub keys: Vec<CameraKeySpec>,
}

/// The shutter relative to the frame, checked: `close >= open`, a finite length.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct RelativeShutter {
    open: f64,
    close: f64,
}

impl RelativeShutter {
    pub(super) fn load(ld: &Loader, s: &ShutterSpec) -> Result<RelativeShutter> {
        let open = s.open.map_or(0.0, |n| n.0);
        let close = s.close.map_or(1.0, |n| n.0);
        let at = KeyPath::root().key("shutter").key("close");
        if close < open {
            return Err(ld.err(&at, format!("the shutter closes ({close}) before it opens ({open})")));
        }
        if !(close - open).is_finite() {
            return Err(ld.err(&at, format!("the shutter length {close} - {open} is too large")));
        }
        Ok(RelativeShutter { open, close })
    }

    /// The shutter in absolute scene time at `frame`. `Err` names the scene times
    /// when they are out of range.
    pub(super) fn at_frame(&self, frame: f64) -> std::result::Result<Shutter, String> {
        if frame == 0.0 {
            // Exactly the file's numbers (also for a `-0.0` frame).
            return Ok(Shutter { open: self.open, close: self.close });
        }
        let (open, close) = (frame + self.open, frame + self.close);
        if !(open.is_finite() && close.is_finite() && (close - open).is_finite()) {
            return Err(format!("frame {frame}: the shutter's scene times {open} .. {close} are out of range"));
        }
        Ok(Shutter { open, close })
    }
}

/// The camera's motion in scene time, checked; baked per frame.
#[derive(Debug, Clone)]
pub(super) struct CameraMotion {
    track: Track<CameraKey>,
    segments: u32,
    /// Where a camera that looks nowhere at some time is named: the key in effect
    /// then, else `look_at` when written, else the table.
    keyed: bool,
    look_at_written: bool,
    /// The camera on a node of an included glTF asset, in place of the track.
    gltf: Option<(AssetLink, usize)>,
}

impl CameraMotion {
    /// The camera on `node` of an included asset (its own keys chosen by the
    /// asset's motion, or the include's `motion_segments`).
    pub(super) fn from_gltf(link: AssetLink, node: usize) -> CameraMotion {
        CameraMotion {
            track: Track::constant(CameraKey { position: DVec3::ZERO, look_at: DVec3::NEG_Z, up: DVec3::Y }),
            segments: 1,
            keyed: false,
            look_at_written: false,
            gltf: Some((link, node)),
        }
    }
}

/// `[camera]` checked: the projection, and the motion to bake.
pub(super) fn load_camera(ld: &Loader, c: &CameraSpec) -> Result<(Camera, CameraMotion)> {
    let path = KeyPath::root().key("camera");
    let fov = c.fov.map_or(DEFAULT_FOV_DEGREES, |n| n.0);
    // Checked as the renderer will use it: in f32 radians, tan(fov/2) > 0 and finite
    // (a fov that rounds to 0 or to π would give a degenerate or flipped image).
    let fov_y = fov.to_radians() as f32;
    let tan_half = (fov_y as f64 * 0.5).tan();
    if !(fov > 0.0 && fov < 180.0 && fov_y > 0.0 && tan_half > 0.0 && tan_half.is_finite()) {
        return Err(ld.err(&path.key("fov"), format!("{fov}°: the vertical field of view must be in (0, 180)")));
    }
    let position = c.position.as_ref().map_or(DVec3::ZERO, v3);
    let base = CameraKey {
        position,
        look_at: c.look_at.as_ref().map_or(position - DVec3::Z, v3),
        up: c.up.as_ref().map_or(DVec3::Y, v3),
    };
    let keys_path = path.key("keys");
    let times = ld.sorted_times(&c.keys.iter().map(|k| k.time).collect::<Vec<_>>(), |i| keys_path.index(i).key("time"))?;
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
    let track = Track::new(times, keys).unwrap_or_else(|| Track::constant(base));
    let segments = ld.segments(c.motion_segments, &path.key("motion_segments"))?;
    let motion =
        CameraMotion { track, segments, keyed: !c.keys.is_empty(), look_at_written: c.look_at.is_some(), gltf: None };
    Ok((Camera { fov_y }, motion))
}

impl CameraMotion {
    /// `camera_from_world` at the camera's own keys over `shutter`.
    pub(super) fn bake(&self, ld: &Loader, shutter: &Shutter) -> Result<CameraKeys> {
        let path = KeyPath::root().key("camera");
        if let Some((link, node)) = &self.gltf {
            let segments = link.segments(*node, shutter)?;
            let mut samples = Vec::with_capacity(segments as usize + 1);
            for s in shutter.key_times(segments) {
                let pose = link.asset.pose(link.tau(s));
                samples.push(link.asset.camera_at(&pose, *node)?.camera_from_world());
            }
            return CameraKeys::new(samples).ok_or_else(|| Error::Internal("a camera without keys".into()));
        }
        let mut samples = Vec::with_capacity(self.segments as usize + 1);
        for s in shutter.key_times(self.segments) {
            let m = self.track.at(s).camera_from_world().map_err(|reason| {
                let at = if !self.keyed {
                    if self.look_at_written {
                        path.key("look_at")
                    } else {
                        path.clone()
                    }
                } else {
                    path.key("keys").index(locate(self.track.times(), s).0)
                };
                ld.err(&at, format!("at scene time {s}: {reason}"))
            })?;
            samples.push(m);
        }
        CameraKeys::new(samples).ok_or_else(|| Error::Internal("a camera without keys".into()))
    }
}
