//! Wavefront OBJ meshes: read by `tobj`, with staa's guarantees as a thin layer on top.
//!
//! What staa reads: `v`, `vt`, `vn` and `f` (polygons fan-triangulated), positive and
//! negative (relative) indices, `#` comments. Everything else (`o`, `g`, `s`,
//! `usemtl`, `mtllib`, lines, points, free-form geometry) is ignored: materials come
//! from the scene file. All groups of a file become one mesh.
//!
//! What the layer adds to `tobj` (which reports errors without a line, accepts `nan`,
//! reads `l` lines as faces, treats one- and two-corner faces as points and lines,
//! divides by a `w` coordinate, fills a missing `vt`/`vn` index with a neighbour's and
//! numbers vertices by first use in faces):
//!
//! * **a checking pass first**, so every problem is an [`ObjError`] naming the OBJ
//!   line (a broken index, a bad or non-finite number, a face of fewer than three
//!   corners) and `tobj` only ever reads text known to be valid — one canonical line
//!   per `v`, `vt`, `vn`, `f` of the file, in the file's order (the numbers and face
//!   corners as written, comments and extra values dropped), nothing else, so no
//!   input can reach a `tobj` panic or a behaviour staa does not document;
//! * **the vertex order the coverage solver relies on**: output vertices are the
//!   distinct `(v, vt, vn)` corners the faces use, **sorted by the file's position
//!   index first**, so that where a position is split for a uv or normal seam, the
//!   index order of two positions is the same for all their copies (edges stay
//!   watertight, see [`super::shapes`]). `tobj`'s own indices are mapped back to the
//!   file's through the corners, which both passes visit in face order;
//! * texture coordinates (normals) only when every face corner has one; unused
//!   vertices are dropped.
//!
//! Reads text only; the caller reads the file.

use super::shapes::LocalMesh;
use glam::{DVec3, Vec2};

/// An OBJ problem: the 1-based line (when there is one) and what is wrong.
#[derive(Debug, Clone, PartialEq)]
pub struct ObjError {
    pub line: Option<usize>,
    pub message: String,
}

/// An OBJ word for a message, cut (a word may be megabytes long).
fn quoted(w: &str) -> std::borrow::Cow<'_, str> {
    super::source::cut(w, 40)
}

fn err(line: usize, message: impl Into<String>) -> ObjError {
    ObjError { line: Some(line), message: message.into() }
}

/// One face corner: 0-based indices into the file's positions, texcoords, normals.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
struct Corner {
    v: u32,
    vt: Option<u32>,
    vn: Option<u32>,
}

/// A face corner as written: 0-based `(v, vt, vn)`, not yet checked against the counts.
type RawCorner = (i64, Option<i64>, Option<i64>);

/// Checks that the next `required..=n` words are finite numbers and appends them, as
/// written, to the canonical line `out` (a missing optional one as `0`).
fn numbers(
    words: &mut std::str::SplitWhitespace<'_>,
    line: usize,
    what: &str,
    required: usize,
    n: usize,
    out: &mut String,
) -> Result<(), ObjError> {
    for i in 0..n {
        match words.next() {
            Some(w) => {
                let x: f64 = w.parse().map_err(|_| err(line, format!("{what}: `{}` is not a number", quoted(w))))?;
                if !x.is_finite() {
                    return Err(err(line, format!("{what}: `{}` is not a finite number", quoted(w))));
                }
                out.push(' ');
                out.push_str(w);
            }
            None if i >= required => out.push_str(" 0"),
            None => return Err(err(line, format!("{what} needs {required} numbers, found {i}"))),
        }
    }
    out.push('\n');
    Ok(())
}


/// Resolves an OBJ index (1-based, or negative = relative to the `count` elements
/// defined so far) to a 0-based index. Positive indices are checked later, against
/// the final count (some exporters write faces before their vertices).
fn resolve(word: &str, count: usize, line: usize, what: &str) -> Result<i64, ObjError> {
    let i: i64 = word.parse().map_err(|_| err(line, format!("face {what} index `{}` is not an integer", quoted(word))))?;
    match i {
        0 => Err(err(line, format!("face {what} index 0 is invalid (OBJ indices start at 1)"))),
        i if i > 0 => Ok(i - 1),
        i => {
            let r = count as i64 + i;
            if r < 0 {
                Err(err(line, format!("face {what} index {i} is out of range ({count} defined before this line)")))
            } else {
                Ok(r)
            }
        }
    }
}

/// The checking pass: the file's face corners, checked (face `f` is
/// `corners[starts[f]..starts[f + 1]]`), which attributes every corner has, and the
/// canonical text `tobj` reads.
struct Checked {
    corners: Vec<Corner>,
    starts: Vec<usize>,
    has_vt: bool,
    has_vn: bool,
    text: String,
}

impl Checked {
    fn faces(&self) -> impl Iterator<Item = &[Corner]> + '_ {
        self.starts.windows(2).map(|w| &self.corners[w[0]..w[1]])
    }
}

fn check(text: &str) -> Result<Checked, ObjError> {
    let (mut positions, mut texcoords, mut normals) = (0usize, 0usize, 0usize);
    // Face corners as resolved-but-unchecked indices; each face's first corner and line.
    let mut raw: Vec<RawCorner> = Vec::new();
    let mut faces: Vec<(usize, usize)> = Vec::new();
    let mut canonical = String::with_capacity(text.len());

    for (n, line_text) in text.lines().enumerate() {
        let line = n + 1;
        let content = line_text.split('#').next().unwrap_or("");
        let mut words = content.split_whitespace();
        let Some(tag) = words.next() else { continue };
        match tag {
            "v" => {
                canonical.push('v');
                numbers(&mut words, line, "vertex `v`", 3, 3, &mut canonical)?;
                positions += 1;
            }
            "vt" => {
                canonical.push_str("vt");
                numbers(&mut words, line, "texture coordinate `vt`", 1, 2, &mut canonical)?;
                texcoords += 1;
            }
            "vn" => {
                canonical.push_str("vn");
                numbers(&mut words, line, "normal `vn`", 3, 3, &mut canonical)?;
                normals += 1;
            }
            "f" => {
                let start = raw.len();
                // The corners as written: tobj resolves relative indices against the
                // same counts (every `v`, `vt`, `vn` line before this one is kept).
                canonical.push('f');
                for w in words {
                    let mut parts = w.split('/');
                    let v = resolve(parts.next().unwrap_or(""), positions, line, "vertex")?;
                    let vt = match parts.next() {
                        None | Some("") => None,
                        Some(s) => Some(resolve(s, texcoords, line, "texture coordinate")?),
                    };
                    let vn = match parts.next() {
                        None | Some("") => None,
                        Some(s) => Some(resolve(s, normals, line, "normal")?),
                    };
                    if parts.next().is_some() {
                        return Err(err(line, format!("face corner `{}` has more than 3 indices", quoted(w))));
                    }
                    canonical.push(' ');
                    canonical.push_str(w);
                    raw.push((v, vt, vn));
                }
                canonical.push('\n');
                if raw.len() - start < 3 {
                    return Err(err(line, format!("a face needs at least 3 vertices, found {}", raw.len() - start)));
                }
                faces.push((line, start));
            }
            _ => {}
        }
    }

    if faces.is_empty() {
        return Err(ObjError { line: None, message: "no faces".into() });
    }
    if positions > u32::MAX as usize / 2 {
        return Err(ObjError { line: None, message: "too many vertices".into() });
    }

    // Check ranges and decide which attributes are complete.
    let check = |i: i64, count: usize, line: usize, what: &str| -> Result<u32, ObjError> {
        if i < 0 || i as usize >= count {
            Err(err(line, format!("face {what} index {} is out of range (the file has {count})", i + 1)))
        } else {
            Ok(i as u32)
        }
    };
    let mut has_vt = true;
    let mut has_vn = true;
    let mut corners: Vec<Corner> = Vec::with_capacity(raw.len());
    let mut starts: Vec<usize> = faces.iter().map(|f| f.1).collect();
    starts.push(raw.len());
    for (f, &(line, _)) in faces.iter().enumerate() {
        for &(v, vt, vn) in &raw[starts[f]..starts[f + 1]] {
            let v = check(v, positions, line, "vertex")?;
            let vt = vt.map(|i| check(i, texcoords, line, "texture coordinate")).transpose()?;
            let vn = vn.map(|i| check(i, normals, line, "normal")).transpose()?;
            has_vt &= vt.is_some();
            has_vn &= vn.is_some();
            corners.push(Corner { v, vt, vn });
        }
    }
    Ok(Checked { corners, starts, has_vt, has_vn, text: canonical })
}

/// What `tobj` is asked for: faces as written (no triangulation), one index per
/// attribute, no points or lines.
fn options() -> tobj::LoadOptions {
    tobj::LoadOptions { single_index: false, triangulate: false, ignore_points: true, ignore_lines: true }
}

/// Parses OBJ `text` into an object-space mesh. A leading UTF-8 byte order mark
/// (some Windows exporters write one) is not part of the first line.
pub fn parse_obj(text: &str) -> Result<LocalMesh, ObjError> {
    let checked = check(super::source::strip_bom(text))?;
    let (has_vt, has_vn) = (checked.has_vt, checked.has_vn);
    let internal = |what: &str| ObjError { line: None, message: format!("the OBJ reader disagrees with staa's check: {what}") };
    let (models, _materials) = tobj::load_obj_buf(&mut checked.text.as_bytes(), &options(), |_| {
        Err(tobj::LoadError::OpenFileFailed)
    })
    .map_err(|e| internal(&e.to_string()))?;

    // Distinct corners with only the complete attributes, sorted by position index.
    let strip = |c: Corner| Corner { v: c.v, vt: c.vt.filter(|_| has_vt), vn: c.vn.filter(|_| has_vn) };
    let mut distinct: Vec<Corner> = checked.corners.iter().map(|&c| strip(c)).collect();
    distinct.sort_unstable();
    distinct.dedup();
    let index_of = |c: Corner| distinct.binary_search(&strip(c)).map(|i| i as u32).unwrap_or(0);

    // The values of each distinct corner, from tobj's arrays, through the corners
    // both passes list in face order.
    let mut positions = vec![DVec3::ZERO; distinct.len()];
    let mut uvs = vec![Vec2::ZERO; if has_vt { distinct.len() } else { 0 }];
    let mut normals = vec![DVec3::ZERO; if has_vn { distinct.len() } else { 0 }];
    let mut corners = checked.corners.iter();
    for model in &models {
        let m = &model.mesh;
        for (i, &p) in m.indices.iter().enumerate() {
            let c = *corners.next().ok_or_else(|| internal("more face corners"))?;
            let at = index_of(c) as usize;
            let p = p as usize;
            let xyz = m.positions.get(3 * p..3 * p + 3).ok_or_else(|| internal("a position index"))?;
            positions[at] = DVec3::new(xyz[0], xyz[1], xyz[2]);
            if has_vt {
                let t = *m.texcoord_indices.get(i).ok_or_else(|| internal("texture coordinate indices"))? as usize;
                let uv = m.texcoords.get(2 * t..2 * t + 2).ok_or_else(|| internal("a texture coordinate index"))?;
                uvs[at] = Vec2::new(uv[0] as f32, uv[1] as f32);
            }
            if has_vn {
                let n = *m.normal_indices.get(i).ok_or_else(|| internal("normal indices"))? as usize;
                let xyz = m.normals.get(3 * n..3 * n + 3).ok_or_else(|| internal("a normal index"))?;
                normals[at] = DVec3::new(xyz[0], xyz[1], xyz[2]);
            }
        }
    }
    if corners.next().is_some() {
        return Err(internal("fewer face corners"));
    }

    let mut triangles = Vec::with_capacity(checked.corners.len());
    for cs in checked.faces() {
        let first = index_of(cs[0]);
        for k in 1..cs.len() - 1 {
            triangles.push([first, index_of(cs[k]), index_of(cs[k + 1])]);
        }
    }
    Ok(LocalMesh { positions, uvs: has_vt.then_some(uvs), normals: has_vn.then_some(normals), triangles })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn triangle_and_quad_faces() {
        let m = parse_obj("# a square\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\n").unwrap();
        assert_eq!(m.positions.len(), 4);
        assert_eq!(m.triangles, vec![[0, 1, 2], [0, 2, 3]]);
        assert!(m.uvs.is_none() && m.normals.is_none());
    }

    #[test]
    fn attributes_negative_indices_and_seams() {
        let text = "v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 0 1\nvt 0.5 0.5\nvn 0 0 1\n\
                    f -3/1/1 -2/2/1 -1/3/1\nf 1/4/1 3/3/1 2/2/1\n";
        let m = parse_obj(text).unwrap();
        // Position 0 is split by two texcoords: 4 distinct corners, sorted by position.
        assert_eq!(m.positions.len(), 4);
        assert_eq!(m.positions[0], m.positions[1]);
        assert_eq!(m.uvs.as_ref().unwrap()[0], Vec2::new(0.0, 0.0));
        assert_eq!(m.uvs.as_ref().unwrap()[1], Vec2::new(0.5, 0.5));
        assert_eq!(m.normals.as_ref().unwrap()[3], DVec3::Z);
        assert_eq!(m.triangles, vec![[0, 2, 3], [1, 3, 2]]);
    }

    /// The vertex order is the file's position order, not the order of first use
    /// (what tobj numbers by), also across groups: the two triangles of the quad in
    /// two groups still share vertices 0 and 2.
    #[test]
    fn vertices_keep_the_file_order_across_groups() {
        let text = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\ng b\nf 3 4 1\ng a\nusemtl x\nf 1 2 3\n";
        let m = parse_obj(text).unwrap();
        assert_eq!(m.positions, vec![DVec3::ZERO, DVec3::X, DVec3::new(1.0, 1.0, 0.0), DVec3::Y]);
        assert_eq!(m.triangles, vec![[2, 3, 0], [0, 1, 2]]);
    }

    #[test]
    fn incomplete_attributes_are_dropped_and_corners_merge() {
        let m = parse_obj("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nvt 0 0\nf 1/1 2/1 3/1\nf 2 4 3\n").unwrap();
        assert!(m.uvs.is_none());
        assert_eq!(m.positions.len(), 4);
        assert_eq!(m.triangles, vec![[0, 1, 2], [1, 3, 2]]);
    }

    /// What tobj alone would read differently: comments after data, a `w`
    /// coordinate, one-number texture coordinates, `l` lines, `usemtl` without a name.
    #[test]
    fn the_documented_subset_is_read_as_documented() {
        let text = "v 0 0 0 # origin\nv 2 0 0 0.5\nv 0 1 0\nvt 0.25\nvt 1 0\nvt 0 1\nl 1 2\nusemtl\n\
                    f 1/1 2/2 3/3 # a face\n";
        let m = parse_obj(text).unwrap();
        assert_eq!(m.positions[1], DVec3::new(2.0, 0.0, 0.0), "the w coordinate is ignored");
        assert_eq!(m.uvs.as_ref().unwrap()[0], Vec2::new(0.25, 0.0));
        assert_eq!(m.triangles, vec![[0, 1, 2]], "the line is not a face");
    }

    #[test]
    fn errors_name_the_line() {
        let e = parse_obj("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n").unwrap_err();
        assert_eq!(e.line, Some(4));
        assert!(e.message.contains("out of range"), "{}", e.message);
        let e = parse_obj("v 0 0 0\nv 1 x 0\n").unwrap_err();
        assert_eq!(e.line, Some(2));
        let e = parse_obj("v 0 0 0\nv 1 0\n").unwrap_err();
        assert_eq!(e.line, Some(2));
        let e = parse_obj("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n").unwrap_err();
        assert_eq!(e.line, Some(4));
        let e = parse_obj("v 0 0 0\nf -2 1 1\n").unwrap_err();
        assert_eq!(e.line, Some(2));
        let e = parse_obj("v 0 0 0\nv 1 0 0\nf 1 2\n").unwrap_err();
        assert_eq!(e.line, Some(3));
        let e = parse_obj("v nan 0 0\n").unwrap_err();
        assert_eq!(e.line, Some(1));
        let e = parse_obj("v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nf 1/0 2/1 3/1\n").unwrap_err();
        assert_eq!(e.line, Some(5));
        assert!(parse_obj("v 0 0 0\n").unwrap_err().line.is_none());
        assert!(parse_obj("").is_err());
    }

    /// A byte order mark is not part of the first line's tag (it was read as an
    /// unknown tag `\u{feff}v` and the line dropped), whatever the first line is.
    #[test]
    fn a_byte_order_mark_keeps_the_first_line() {
        let plain = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n";
        let m = parse_obj(&format!("\u{feff}{plain}")).unwrap();
        assert_eq!(m.positions, parse_obj(plain).unwrap().positions);
        let faces_first = "f 1 2 3\nv 0 0 0\nv 1 0 0\nv 0 1 0\n";
        assert_eq!(parse_obj(&format!("\u{feff}{faces_first}")).unwrap().triangles, vec![[0, 1, 2]]);
        // Errors keep their lines.
        let e = parse_obj("\u{feff}v 0 x 0\n").unwrap_err();
        assert_eq!(e.line, Some(1), "{}", e.message);
        // Only a leading mark is one: elsewhere it is text.
        assert!(parse_obj(&format!("{plain}\u{feff}")).is_ok());
    }

    #[test]
    fn never_panics_on_junk() {
        for text in [
            "f",
            "f / / /",
            "f 1//",
            "f //1 //2 //3",
            "v 1 2 3\nf 1/2/3/4 1 1",
            "vt\nvn 1\n",
            "f -0 1 1",
            "\u{0}\u{ffff}",
            "v 1 2 3\nv 1 2 3\nv 1 2 3\nf 1 2 3\ng\no\nusemtl\nmtllib\nf 1 2 3 # x\n",
            "v 1e400 0 0\nf 1 1 1\n",
        ] {
            let _ = parse_obj(text);
        }
    }
}
