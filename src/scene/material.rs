//! Materials: the `[materials]` table and an object's `material`, their file format,
//! and the [`Material`] they become (textures read once per file).

use super::load::Loader;
use super::parse::{first_key, Num, Splat3};
use super::source::{fmt_num, KeyPath};
use super::texture::Texture;
use super::Rgb;
use crate::Result;
use glam::{Vec2, Vec3};
use serde::de::{self, Deserializer, MapAccess, SeqAccess, Visitor};
use serde::Deserialize;
use std::fmt;
use std::sync::Arc;

/// Reflectance of a Lambertian surface.
#[derive(Debug, Clone)]
pub enum Albedo {
    Constant(Rgb),
    /// Object-space checker on the local `(x, y)` plane (PAPER_SCENES.md):
    /// `i = floor((x + offset.x) / cell)`, `j = floor((y + offset.y) / cell)`;
    /// `even` where `i + j` is even.
    Checker { cell: f32, offset: Vec2, even: Rgb, odd: Rgb },
    /// An image looked up by the mesh's texture coordinates (repeating), linear
    /// values, filtered as the second field says.
    Texture(Arc<Texture>, TextureFilter),
}

/// How an image texture is looked up (`albedo = { texture = "…", filter = "…" }`).
/// Texel `(i, j)` covers `[i, i + 1) × [j, j + 1)` of the image scaled to texels,
/// its centre at `(i + ½, j + ½)`; both filters repeat the image beyond `[0, 1)`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TextureFilter {
    /// The texel the point falls in.
    Nearest,
    /// The four texels whose centres surround the point, weighted by the
    /// point's fractional distances to them (in linear values; the taps repeat).
    #[default]
    Bilinear,
}

/// Blinn-Phong specular lobe (energy-normalised: `ks · (n + 8)/(8π) · (n·h)^e`).
#[derive(Debug, Clone, Copy)]
pub struct Specular {
    pub color: Rgb,
    pub exponent: f32,
}

#[derive(Debug, Clone)]
pub struct Material {
    pub albedo: Albedo,
    pub specular: Option<Specular>,
}

impl Default for Material {
    /// Grey 0.5, no specular: an object without `material`.
    fn default() -> Self {
        Material { albedo: Albedo::Constant(Vec3::splat(0.5)), specular: None }
    }
}

// ---------------------------------------------------------------------------
// The file format

/// `{ cell = 0.25, offset = [1, 1], even = 0.8, odd = 0.2 }`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CheckerSpec {
    pub cell: Num,
    pub offset: Option<[Num; 2]>,
    pub even: Splat3,
    pub odd: Splat3,
}

/// The table forms of an albedo: `{ checker = {...} }` or `{ texture = "file.png" }`
/// (with `filter` beside `texture`).
const ALBEDO_TABLES: &[&str] = &["checker", "texture"];

/// The keys an albedo table may have.
const ALBEDO_KEYS: &[&str] = &["checker", "texture", "filter"];

/// A material's albedo: a number (grey), `[r, g, b]`, a checker or a texture
/// (its file and its filter).
#[derive(Debug, Clone)]
pub enum AlbedoSpec {
    Constant(Splat3),
    Checker(CheckerSpec),
    Texture(String, TextureFilter),
}

struct AlbedoVisitor;

impl<'de> Visitor<'de> for AlbedoVisitor {
    type Value = AlbedoSpec;
    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        write!(f, "a number, [r, g, b], {{ checker = {{ ... }} }} or {{ texture = \"file.png\" }}")
    }
    fn visit_i64<E: de::Error>(self, v: i64) -> Result<AlbedoSpec, E> {
        Splat3::from_i64(v).map(AlbedoSpec::Constant)
    }
    fn visit_u64<E: de::Error>(self, v: u64) -> Result<AlbedoSpec, E> {
        Splat3::from_u64(v).map(AlbedoSpec::Constant)
    }
    fn visit_f64<E: de::Error>(self, v: f64) -> Result<AlbedoSpec, E> {
        Splat3::from_f64(v).map(AlbedoSpec::Constant)
    }
    fn visit_seq<A: SeqAccess<'de>>(self, seq: A) -> Result<AlbedoSpec, A::Error> {
        Splat3::from_seq(seq).map(AlbedoSpec::Constant)
    }
    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<AlbedoSpec, A::Error> {
        // One of `checker` and `texture`; `filter` only beside `texture`, in either order.
        let mut kind: Option<(String, AlbedoSpec)> = None;
        let mut filter: Option<TextureFilter> = None;
        let mut next = Some(first_key(&mut map, "albedo", ALBEDO_TABLES)?);
        while let Some(key) = next {
            match key.as_str() {
                "checker" | "texture" => {
                    if let Some((k, _)) = &kind {
                        return Err(de::Error::custom(format!(
                            "`albedo` takes one of `checker` and `texture`, found both `{k}` and `{key}`"
                        )));
                    }
                    let value = if key == "checker" {
                        AlbedoSpec::Checker(map.next_value()?)
                    } else {
                        AlbedoSpec::Texture(map.next_value()?, TextureFilter::default())
                    };
                    kind = Some((key, value));
                }
                "filter" => filter = Some(map.next_value()?),
                other => return Err(de::Error::unknown_variant(other, ALBEDO_KEYS)),
            }
            next = map.next_key::<String>()?;
        }
        match (kind, filter) {
            (Some((_, AlbedoSpec::Texture(file, _))), Some(f)) => Ok(AlbedoSpec::Texture(file, f)),
            (Some((k, _)), Some(_)) => Err(de::Error::custom(format!(
                "`filter` is a texture's setting (`{{ texture = \"file.png\", filter = \"nearest\" }}`), not a {k}'s"
            ))),
            (Some((_, albedo)), None) => Ok(albedo),
            (None, _) => Err(de::Error::custom(
                "`albedo` takes `checker` or `texture` (`filter` is a texture's setting, beside `texture`)",
            )),
        }
    }
}

impl<'de> Deserialize<'de> for AlbedoSpec {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        d.deserialize_any(AlbedoVisitor)
    }
}

/// `specular = { color = 0.04, exponent = 64 }`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpecularSpec {
    pub color: Splat3,
    pub exponent: Num,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MaterialSpec {
    /// Default: grey 0.5.
    pub albedo: Option<AlbedoSpec>,
    pub specular: Option<SpecularSpec>,
}

/// An object's `material`: the name of a `[materials]` entry, or an inline table.
#[derive(Debug, Clone)]
pub enum MaterialRef {
    Named(String),
    Inline(MaterialSpec),
}

struct MaterialRefVisitor;

impl<'de> Visitor<'de> for MaterialRefVisitor {
    type Value = MaterialRef;
    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        write!(f, "a material name or a material table")
    }
    fn visit_str<E: de::Error>(self, v: &str) -> Result<MaterialRef, E> {
        Ok(MaterialRef::Named(v.to_string()))
    }
    fn visit_map<A: MapAccess<'de>>(self, map: A) -> Result<MaterialRef, A::Error> {
        MaterialSpec::deserialize(de::value::MapAccessDeserializer::new(map)).map(MaterialRef::Inline)
    }
}

impl<'de> Deserialize<'de> for MaterialRef {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        d.deserialize_any(MaterialRefVisitor)
    }
}

// ---------------------------------------------------------------------------
// Loading

/// The object a material is resolved for: its path, name and whether its mesh has
/// texture coordinates (a texture needs them).
pub(super) struct ForObject<'a> {
    pub(super) path: &'a KeyPath,
    pub(super) name: &'a str,
    pub(super) has_uvs: bool,
}

/// Resolves a material at `path` (`quad_half` = the quad's half extents, the
/// checker's default offset), for `object` when resolving one object's material.
pub(super) fn load_material(
    ld: &mut Loader,
    spec: &MaterialSpec,
    path: &KeyPath,
    quad_half: Option<[f64; 2]>,
    object: Option<ForObject<'_>>,
) -> Result<Material> {
    let apath = path.key("albedo");
    let albedo = match &spec.albedo {
        None => Albedo::Constant(Vec3::splat(0.5)),
        Some(AlbedoSpec::Constant(c)) => Albedo::Constant(ld.colour(c.dvec3(), &apath)?),
        Some(AlbedoSpec::Checker(ch)) => {
            let cpath = apath.key("checker");
            let cell = ld.positive_f32(ch.cell.0, "cell size", &cpath.key("cell"))?;
            let offset = match &ch.offset {
                Some(o) => {
                    let o = [o[0].0, o[1].0];
                    if !Vec2::new(o[0] as f32, o[1] as f32).is_finite() {
                        return Err(ld.err(
                            &cpath.key("offset"),
                            format!(
                                "[{}, {}] is beyond the largest f32 ({:e}): staa shades in f32",
                                fmt_num(o[0]),
                                fmt_num(o[1]),
                                f32::MAX
                            ),
                        ));
                    }
                    o
                }
                None => quad_half.unwrap_or([0.0, 0.0]),
            };
            Albedo::Checker {
                cell,
                offset: Vec2::new(offset[0] as f32, offset[1] as f32),
                even: ld.colour(ch.even.dvec3(), &cpath.key("even"))?,
                odd: ld.colour(ch.odd.dvec3(), &cpath.key("odd"))?,
            }
        }
        Some(AlbedoSpec::Texture(name, filter)) => {
            let tex = ld.texture(name, &apath.key("texture"))?;
            if let Some(ForObject { path: opath, name: oname, has_uvs: false }) = object {
                return Err(ld.err(
                    &opath.key("material"),
                    format!(
                        "object `{}` has no texture coordinates for its texture \
                         (a box needs `face_uvs = true`, an OBJ needs `vt`)",
                        crate::error::printable(oname)
                    ),
                ));
            }
            Albedo::Texture(tex, *filter)
        }
    };
    let specular = match &spec.specular {
        None => None,
        Some(s) => {
            let spath = path.key("specular");
            let color = ld.colour(s.color.dvec3(), &spath.key("color"))?;
            let exponent = ld.positive_f32(s.exponent.0, "exponent", &spath.key("exponent"))?;
            Some(Specular { color, exponent })
        }
    };
    Ok(Material { albedo, specular })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::load::tests::load;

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
    fn one_key_albedo_tables_deny_a_second_key() {
        // serde's derived enums read from a table took the first key and ignored the rest.
        let e = load("[materials.m]\nalbedo = { checker = { cell = 1, even = 1, odd = 0 }, texture = \"x.png\" }\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains(":2:") && e.contains("found both `checker` and `texture`"), "{e}");
        let e = load("[materials.m]\nalbedo = { wood = 1 }\n").unwrap_err().to_string();
        assert!(e.contains("unknown variant `wood`"), "{e}");
    }
}
