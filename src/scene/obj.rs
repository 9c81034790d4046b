//! A small Wavefront OBJ reader: `v`, `vt`, `vn` and `f` (polygons fan-triangulated),
//! positive and negative (relative) indices, `#` comments. Everything else (`o`, `g`,
//! `s`, `usemtl`, `mtllib`, lines, points, free-form geometry) is ignored: materials
//! come from the scene file. All groups of a file become one mesh.
//!
//! Why not `tobj`: staa needs every error to name the OBJ line (a broken index, a bad
//! number), no panic on any input, and a vertex order the coverage solver can rely on:
//! output vertices are the distinct `(v, vt, vn)` corners the faces use, **sorted by
//! position index first**, so that where a position is split for a uv or normal seam,
//! the index order of two positions is the same for all their copies (edges stay
//! watertight, see [`super::shapes`]). Texture coordinates (normals) are kept only
//! when every face corner has one; unused vertices are dropped.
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

fn err(line: usize, message: impl Into<String>) -> ObjError {
    ObjError { line: Some(line), message: message.into() }
}

/// One face corner: 0-based indices into positions, texcoords, normals.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
struct Corner {
    v: u32,
    vt: Option<u32>,
    vn: Option<u32>,
}

/// A face corner as written: 0-based `(v, vt, vn)`, not yet checked against the counts.
type RawCorner = (i64, Option<i64>, Option<i64>);

fn parse_floats<const N: usize>(
    words: &mut std::str::SplitWhitespace<'_>,
    line: usize,
    what: &str,
    required: usize,
) -> Result<[f64; N], ObjError> {
    let mut out = [0.0; N];
    for (i, o) in out.iter_mut().enumerate() {
        match words.next() {
            Some(w) => {
                let x: f64 = w.parse().map_err(|_| err(line, format!("{what}: `{w}` is not a number")))?;
                if !x.is_finite() {
                    return Err(err(line, format!("{what}: `{w}` is not a finite number")));
                }
                *o = x;
            }
            None if i >= required => break,
            None => return Err(err(line, format!("{what} needs {required} numbers, found {i}"))),
        }
    }
    Ok(out)
}

/// Resolves an OBJ index (1-based, or negative = relative to the `count` elements
/// defined so far) to a 0-based index. Positive indices are checked later, against
/// the final count (some exporters write faces before their vertices).
fn resolve(word: &str, count: usize, line: usize, what: &str) -> Result<i64, ObjError> {
    let i: i64 = word.parse().map_err(|_| err(line, format!("face {what} index `{word}` is not an integer")))?;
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

/// Parses OBJ `text` into an object-space mesh.
pub fn parse_obj(text: &str) -> Result<LocalMesh, ObjError> {
    let mut positions: Vec<DVec3> = Vec::new();
    let mut texcoords: Vec<Vec2> = Vec::new();
    let mut normals: Vec<DVec3> = Vec::new();
    // Faces as resolved-but-unchecked corners, with their line for messages.
    let mut faces: Vec<(usize, Vec<RawCorner>)> = Vec::new();

    for (n, raw) in text.lines().enumerate() {
        let line = n + 1;
        let content = raw.split('#').next().unwrap_or("");
        let mut words = content.split_whitespace();
        let Some(tag) = words.next() else { continue };
        match tag {
            "v" => {
                let [x, y, z] = parse_floats::<3>(&mut words, line, "vertex `v`", 3)?;
                positions.push(DVec3::new(x, y, z));
            }
            "vt" => {
                let [u, v] = parse_floats::<2>(&mut words, line, "texture coordinate `vt`", 1)?;
                texcoords.push(Vec2::new(u as f32, v as f32));
            }
            "vn" => {
                let [x, y, z] = parse_floats::<3>(&mut words, line, "normal `vn`", 3)?;
                normals.push(DVec3::new(x, y, z));
            }
            "f" => {
                let mut corners = Vec::new();
                for w in words {
                    let mut parts = w.split('/');
                    let v = resolve(parts.next().unwrap_or(""), positions.len(), line, "vertex")?;
                    let vt = match parts.next() {
                        None | Some("") => None,
                        Some(s) => Some(resolve(s, texcoords.len(), line, "texture coordinate")?),
                    };
                    let vn = match parts.next() {
                        None | Some("") => None,
                        Some(s) => Some(resolve(s, normals.len(), line, "normal")?),
                    };
                    if parts.next().is_some() {
                        return Err(err(line, format!("face corner `{w}` has more than 3 indices")));
                    }
                    corners.push((v, vt, vn));
                }
                if corners.len() < 3 {
                    return Err(err(line, format!("a face needs at least 3 vertices, found {}", corners.len())));
                }
                faces.push((line, corners));
            }
            _ => {}
        }
    }

    if faces.is_empty() {
        return Err(ObjError { line: None, message: "no faces".into() });
    }
    if positions.len() > u32::MAX as usize / 2 {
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
    let mut checked: Vec<(usize, Vec<Corner>)> = Vec::with_capacity(faces.len());
    for (line, corners) in &faces {
        let mut out = Vec::with_capacity(corners.len());
        for &(v, vt, vn) in corners {
            let v = check(v, positions.len(), *line, "vertex")?;
            let vt = vt.map(|i| check(i, texcoords.len(), *line, "texture coordinate")).transpose()?;
            let vn = vn.map(|i| check(i, normals.len(), *line, "normal")).transpose()?;
            has_vt &= vt.is_some();
            has_vn &= vn.is_some();
            out.push(Corner { v, vt, vn });
        }
        checked.push((*line, out));
    }

    // Distinct corners with only the complete attributes, sorted by position index.
    let strip = |c: Corner| Corner { v: c.v, vt: c.vt.filter(|_| has_vt), vn: c.vn.filter(|_| has_vn) };
    let mut distinct: Vec<Corner> = checked.iter().flat_map(|(_, cs)| cs.iter().map(|&c| strip(c))).collect();
    distinct.sort_unstable();
    distinct.dedup();
    let index_of = |c: Corner| distinct.binary_search(&strip(c)).map(|i| i as u32).unwrap_or(0);

    let mut triangles = Vec::new();
    for (_, cs) in &checked {
        let ids: Vec<u32> = cs.iter().map(|&c| index_of(c)).collect();
        for k in 1..ids.len() - 1 {
            triangles.push([ids[0], ids[k], ids[k + 1]]);
        }
    }
    Ok(LocalMesh {
        positions: distinct.iter().map(|c| positions[c.v as usize]).collect(),
        uvs: has_vt.then(|| distinct.iter().map(|c| texcoords[c.vt.unwrap_or(0) as usize]).collect()),
        normals: has_vn.then(|| distinct.iter().map(|c| normals[c.vn.unwrap_or(0) as usize]).collect()),
        triangles,
    })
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

    #[test]
    fn incomplete_attributes_are_dropped_and_corners_merge() {
        let m = parse_obj("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nvt 0 0\nf 1/1 2/1 3/1\nf 2 4 3\n").unwrap();
        assert!(m.uvs.is_none());
        assert_eq!(m.positions.len(), 4);
        assert_eq!(m.triangles, vec![[0, 1, 2], [1, 3, 2]]);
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
        assert!(parse_obj("v 0 0 0\n").unwrap_err().line.is_none());
        assert!(parse_obj("").is_err());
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
        ] {
            let _ = parse_obj(text);
        }
    }
}
