//! A fingerprint of what a render's pixels depend on, for `staa merge` to refuse
//! crops of different scenes or settings (the `staa.fingerprint` header attribute).
//!
//! It hashes the loaded scene, not its text: the render-space geometry of every
//! object at every key (so frames, `--set` overrides and edits that move anything
//! all count), materials (texture texels included), lights, camera, shutter,
//! background, and the settings that change pixels for the scene's method
//! (resolution, samples and adaptivity, seed, filters). Left out: names, file
//! paths, comments, the tile size and the accelerator (which do not change the
//! image, or are compared as attributes of their own), and the AOV selection (the
//! channels are compared).
//!
//! The hash is FNV-1a over 64-bit words with a final mix: fixed, documented and
//! the same on every machine and build, unlike `std`'s `DefaultHasher`. It is a
//! consistency check, not a security measure.

use super::{Albedo, LightKind, Method, PixelFilterKind, Scene, TemporalFilter, TextureFilter};
use glam::{Vec2, Vec3};

/// 64-bit FNV-1a over words.
struct Hasher(u64);

impl Hasher {
    fn word(&mut self, w: u64) {
        self.0 = (self.0 ^ w).wrapping_mul(0x0000_0100_0000_01b3);
    }
    fn f32(&mut self, v: f32) {
        self.word(v.to_bits() as u64);
    }
    fn f64(&mut self, v: f64) {
        self.word(v.to_bits());
    }
    fn vec3(&mut self, v: Vec3) {
        self.word(((v.x.to_bits() as u64) << 32) | v.y.to_bits() as u64);
        self.f32(v.z);
    }
    fn vec2(&mut self, v: Vec2) {
        self.word(((v.x.to_bits() as u64) << 32) | v.y.to_bits() as u64);
    }
    /// A length before a list, so that lists cannot run into each other.
    fn len(&mut self, n: usize) {
        self.word(n as u64 ^ 0x4c45_4e00_0000_0000);
    }
    fn finish(&self) -> u64 {
        // splitmix64's finaliser: every input bit reaches every output bit.
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
}

impl Scene {
    /// The fingerprint of what this scene's pixels depend on (see the module
    /// documentation), as 16 hexadecimal digits.
    pub fn fingerprint(&self) -> String {
        let mut h = Hasher(0xcbf2_9ce4_8422_2325);
        h.len(self.objects.len());
        for o in &self.objects {
            let m = &o.mesh;
            h.len(m.keys().len());
            for key in m.keys() {
                h.len(key.len());
                key.iter().for_each(|p| h.vec3(*p));
            }
            match m.normals() {
                None => h.word(0),
                Some(n) => {
                    h.len(n.len());
                    n.iter().flatten().for_each(|v| h.vec3(*v));
                }
            }
            h.len(m.rest().len());
            m.rest().iter().for_each(|p| h.vec3(*p));
            match m.uvs() {
                None => h.word(0),
                Some(uv) => {
                    h.len(uv.len());
                    uv.iter().for_each(|v| h.vec2(*v));
                }
            }
            h.len(m.triangles().len());
            for t in m.triangles() {
                h.word(((t[0] as u64) << 32) | t[1] as u64);
                h.word(t[2] as u64);
            }
            match &o.material.albedo {
                Albedo::Constant(c) => {
                    h.word(1);
                    h.vec3(*c);
                }
                Albedo::Checker { cell, offset, even, odd } => {
                    h.word(2);
                    h.f32(*cell);
                    h.vec2(*offset);
                    h.vec3(*even);
                    h.vec3(*odd);
                }
                Albedo::Texture(t, filter) => {
                    h.word(3);
                    h.word(match filter {
                        TextureFilter::Nearest => 1,
                        TextureFilter::Bilinear => 2,
                    });
                    h.word(((t.width as u64) << 32) | t.height as u64);
                    h.len(t.texels.len());
                    t.texels.iter().for_each(|v| h.vec3(*v));
                }
            }
            match o.material.specular {
                None => h.word(0),
                Some(s) => {
                    h.vec3(s.color);
                    h.f32(s.exponent);
                }
            }
            h.word(o.casts_shadows as u64);
        }
        h.len(self.lights.len());
        for l in &self.lights {
            match l.kind {
                LightKind::Sun => h.word(1),
                LightKind::Point => h.word(2),
                LightKind::Spot { cos_half_angle, cos_inner } => {
                    h.word(3);
                    h.f32(cos_half_angle);
                    h.f32(cos_inner);
                }
            }
            h.len(l.keys.len());
            for k in &l.keys {
                h.vec3(k.position);
                h.vec3(k.direction);
                h.vec3(k.intensity);
            }
            h.word(l.casts_shadows as u64);
        }
        h.f32(self.camera.fov_y);
        h.f64(self.shutter.open);
        h.f64(self.shutter.close);
        h.vec3(self.background);

        let s = &self.settings;
        h.word(((s.width as u64) << 32) | s.height as u64);
        match s.method {
            Method::Analytic => {
                h.word(1);
                for v in [s.visibility_samples, s.shading_samples, s.visibility_adaptive, s.shading_adaptive, s.shading_samples_adaptive] {
                    h.word(v as u64);
                }
                h.f32(s.visibility_contrast);
                s.shading_contrast.iter().for_each(|c| h.f32(*c));
                h.f32(s.target_error);
                h.word(s.max_samples as u64);
                h.word(s.closed_form as u64);
            }
            Method::Stochastic => {
                h.word(2);
                h.word(s.spp as u64);
            }
            Method::Instantaneous => {
                h.word(3);
                h.word(s.spp as u64);
                h.f32(s.instant_time);
            }
        }
        h.word(s.seed);
        h.word(match s.pixel_filter.kind {
            PixelFilterKind::Box => 1,
            PixelFilterKind::Triangle => 2,
            PixelFilterKind::Gaussian => 3,
            PixelFilterKind::Mitchell => 4,
        });
        h.f32(s.pixel_filter.width);
        match &s.temporal_filter {
            TemporalFilter::Box => h.word(1),
            TemporalFilter::Tent => h.word(2),
            TemporalFilter::Curve(points) => {
                h.word(3);
                h.len(points.len());
                points.iter().for_each(|&(t, w)| h.vec2(Vec2::new(t, w)));
            }
        }
        format!("{:016x}", h.finish())
    }
}

#[cfg(test)]
mod tests {
    use crate::scene::load_scene_str;
    use std::path::Path;

    const SCENE: &str = "[render]\nwidth = 8\nheight = 6\n# a comment\n[[objects]]\nname = \"a\"\n\
                         shape = { quad = { size = [1, 1] } }\n[[lights]]\ntype = \"sun\"\ndirection = [0, 0, 1]\n";

    fn print(text: &str, set: &[(&str, &str)]) -> String {
        let o: Vec<(String, String)> = set.iter().map(|(k, v)| (k.to_string(), v.to_string())).collect();
        load_scene_str(Path::new("s.toml"), text, &o).unwrap().fingerprint()
    }

    #[test]
    fn what_changes_pixels_changes_the_fingerprint() {
        let base = print(SCENE, &[]);
        assert_eq!(base.len(), 16);
        assert_eq!(base, print(SCENE, &[]), "deterministic");
        // Irrelevant to the pixels: names, comments, tile size, accelerator.
        let renamed = SCENE.replace("name = \"a\"", "name = \"b\"").replace("# a comment", "");
        assert_eq!(base, print(&renamed, &[]));
        assert_eq!(base, print(SCENE, &[("render.tile_size", "7"), ("render.accel", "\"brute\"")]));
        // spp does not matter to the analytic method.
        assert_eq!(base, print(SCENE, &[("render.spp", "3")]));
        for set in [
            ("render.seed", "1"),
            ("render.width", "9"),
            ("render.visibility_samples", "2"),
            ("render.method", "\"stochastic\""),
            ("render.pixel_filter.width", "2"),
            ("render.frame", "1"),
            ("background", "0.5"),
            ("objects.0.translate", "[0, 0, 1e-6]"),
            ("objects.0.material", "{ albedo = 0.25 }"),
            ("lights.0.irradiance", "2"),
            ("camera.fov", "40"),
            ("shutter.close", "0.5"),
        ] {
            assert_ne!(base, print(SCENE, &[set]), "{set:?}");
        }
    }
}
