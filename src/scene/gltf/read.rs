//! Reading a glTF file: the `.glb` container or `.gltf` text, the JSON document and
//! its validation, and the buffers (the GLB `BIN` chunk, `data:` URIs, files beside
//! the asset). Every length a file declares is checked against the bytes that are
//! really there, and against the [`Budget`], before anything of that size is
//! allocated.

use super::{MAX_ASSET_BYTES, SUPPORTED_EXTENSIONS};
use crate::error::{Error, Result};
use base64::Engine as _;
use gltf::json;
use std::io::Read as _;
use std::path::{Path, PathBuf};

/// What one asset may take in memory: the file, its buffers and images, and
/// everything decoded from them. Checked before each allocation whose size comes
/// from the file.
#[derive(Debug)]
pub(super) struct Budget {
    left: u64,
}

impl Budget {
    pub(super) fn new() -> Self {
        Budget { left: MAX_ASSET_BYTES }
    }

    /// Takes `bytes` for `what`, or says why not.
    pub(super) fn take(&mut self, bytes: u64, what: &dyn Fn() -> String) -> std::result::Result<(), String> {
        if bytes > self.left {
            return Err(format!(
                "{} needs {bytes} bytes; an asset may use at most {} MiB in all (file, buffers, images and \
                 decoded data), {} bytes are left",
                what(),
                MAX_ASSET_BYTES >> 20,
                self.left
            ));
        }
        self.left -= bytes;
        Ok(())
    }
}

/// A parsed, validated glTF document and its buffers.
pub(super) struct Document {
    pub path: PathBuf,
    pub root: json::Root,
    /// Buffer `i`'s bytes: exactly its declared `byteLength`.
    pub buffers: Vec<Vec<u8>>,
}

impl Document {
    pub(super) fn bad(&self, message: impl Into<String>) -> Error {
        Error::invalid_at(&self.path, None, message)
    }

    pub(super) fn unsupported(&self, message: impl std::fmt::Display) -> Error {
        Error::NotSupported(format!("{}: {message}", self.path.display()))
    }

    /// The folder that relative URIs start from.
    pub(super) fn base(&self) -> &Path {
        self.path.parent().unwrap_or(Path::new("."))
    }
}

const GLB_MAGIC: &[u8; 4] = b"glTF";
const CHUNK_JSON: u32 = 0x4E4F_534A;
const CHUNK_BIN: u32 = 0x004E_4942;

/// Reads and validates the glTF file at `path`. A missing or unreadable file is
/// [`Error::Io`]; anything wrong inside it, or in the files it names, is
/// [`Error::Invalid`] at `path`; valid input staa cannot use is
/// [`Error::NotSupported`] naming `path`.
pub(super) fn read(path: &Path, budget: &mut Budget) -> Result<Document> {
    let bad = |m: String| Error::invalid_at(path, None, m);
    if let Ok(meta) = std::fs::metadata(path) {
        if meta.is_file() && meta.len() > MAX_ASSET_BYTES {
            return Err(bad(format!("{} bytes: an asset may use at most {} MiB", meta.len(), MAX_ASSET_BYTES >> 20)));
        }
    }
    let mut bytes = Vec::new();
    std::fs::File::open(path)
        .and_then(|f| f.take(MAX_ASSET_BYTES + 1).read_to_end(&mut bytes))
        .map_err(|e| Error::io(path, e))?;
    budget.take(bytes.len() as u64, &|| "the file".to_string()).map_err(bad)?;

    let (json_bytes, bin, is_glb) = if bytes.starts_with(GLB_MAGIC) {
        let (j, b) = split_glb(&bytes).map_err(bad)?;
        (j, b, true)
    } else {
        // A UTF-8 byte order mark is not allowed by the specification, but harmless.
        (bytes.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(&bytes), None, false)
    };

    let root = json::Root::from_slice(json_bytes).map_err(|e| {
        if is_glb {
            bad(format!("the JSON chunk is not a glTF document (chunk line {}, column {}): {e}", e.line(), e.column()))
        } else if e.line() > 0 {
            Error::invalid_at(path, Some(e.line()), format!("not a glTF document: {e}"))
        } else {
            bad(format!("not a glTF document: {e}"))
        }
    })?;
    if let Some(m) = unknown_required_extensions(&root) {
        return Err(Error::NotSupported(format!("{}: {m}", path.display())));
    }
    validate(&root).map_err(bad)?;
    let mut doc = Document { path: path.to_path_buf(), root, buffers: Vec::new() };
    doc.buffers = read_buffers(&doc, bin, budget)?;
    Ok(doc)
}

/// Splits a `.glb` file into its JSON chunk and its optional `BIN` chunk.
fn split_glb(bytes: &[u8]) -> std::result::Result<(&[u8], Option<&[u8]>), String> {
    let u32_at = |o: usize| -> Option<u32> {
        let b = bytes.get(o..o + 4)?;
        Some(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    };
    let (Some(version), Some(length)) = (u32_at(4), u32_at(8)) else {
        return Err(format!("truncated binary glTF: {} bytes, the header alone takes 12", bytes.len()));
    };
    if version != 2 {
        return Err(format!("binary glTF version {version}: staa reads version 2"));
    }
    let length = length as usize;
    if length > bytes.len() {
        return Err(format!("truncated binary glTF: the header declares {length} bytes, the file has {}", bytes.len()));
    }
    let bytes = &bytes[..length];
    // (type, data, end) of the chunk starting at `at`; `None` at the end of the file.
    type Chunk<'a> = Option<(u32, &'a [u8], usize)>;
    let chunk = |at: usize, what: &str| -> std::result::Result<Chunk, String> {
        if at == bytes.len() {
            return Ok(None);
        }
        let (Some(len), Some(kind)) = (u32_at(at), u32_at(at + 4)) else {
            return Err(format!("truncated binary glTF: the {what} chunk header at byte {at} is cut off"));
        };
        let start = at + 8;
        let end = start.checked_add(len as usize).filter(|&e| e <= bytes.len()).ok_or_else(|| {
            format!(
                "truncated binary glTF: the {what} chunk declares {len} bytes, {} remain in the file",
                bytes.len().saturating_sub(start)
            )
        })?;
        Ok(Some((kind, &bytes[start..end], end)))
    };
    let Some((kind, json_chunk, mut at)) = chunk(12, "first")? else {
        return Err("binary glTF without a JSON chunk".into());
    };
    if kind != CHUNK_JSON {
        return Err(format!("binary glTF: the first chunk is of type {kind:#010x}, not JSON"));
    }
    // Chunks start at multiples of 4; a writer that pads the JSON chunk's length
    // itself leaves `at` aligned already.
    let mut bin = None;
    while let Some((kind, data, end)) = chunk(at, "second")? {
        if kind == CHUNK_BIN {
            if bin.is_some() {
                return Err("binary glTF with two BIN chunks".into());
            }
            bin = Some(data);
        } else if kind == CHUNK_JSON {
            return Err("binary glTF with two JSON chunks".into());
        }
        // Other chunk types are to be ignored (glTF 2.0 §4.4.3.1).
        at = end;
    }
    Ok((json_chunk, bin))
}

/// The `extensionsRequired` entries staa does not support, as a sentence.
fn unknown_required_extensions(root: &json::Root) -> Option<String> {
    let unknown: Vec<&str> = root
        .extensions_required
        .iter()
        .map(String::as_str)
        .filter(|e| !SUPPORTED_EXTENSIONS.contains(e))
        .collect();
    (!unknown.is_empty()).then(|| {
        format!(
            "the asset requires extension{} {} that staa does not support (it supports {})",
            if unknown.len() > 1 { "s" } else { "" },
            unknown.iter().map(|e| format!("`{e}`")).collect::<Vec<_>>().join(", "),
            SUPPORTED_EXTENSIONS.join(", ")
        )
    })
}

/// The checks of the `gltf` crate (indices in range, required fields, enum values)
/// minus the two staa does its own way, plus the version.
fn validate(root: &json::Root) -> std::result::Result<(), String> {
    let version = root.asset.min_version.as_deref().unwrap_or(&root.asset.version);
    if version.split('.').next() != Some("2") {
        return Err(format!("glTF version {version}: staa reads glTF 2.x"));
    }
    // The crate's own check of a primitive's POSITION bounds indexes the accessor
    // list without a bounds check (gltf-json 1.4.1, `primitive_validate_hook`):
    // a POSITION naming a missing accessor would panic there.
    for (m, mesh) in root.meshes.iter().enumerate() {
        for (p, prim) in mesh.primitives.iter().enumerate() {
            let position = json::validation::Checked::Valid(json::mesh::Semantic::Positions);
            if let Some(a) = prim.attributes.get(&position) {
                if a.value() >= root.accessors.len() {
                    return Err(format!(
                        "invalid glTF: meshes[{m}].primitives[{p}].attributes[\"POSITION\"]: accessor {} does not exist",
                        a.value()
                    ));
                }
            }
        }
    }
    use json::validation::Validate as _;
    let mut problems = Vec::new();
    root.validate(root, json::Path::new, &mut |path, error| {
        let path = path().as_str().to_string();
        // `extensionsRequired` was checked above against staa's list (the crate's
        // list lacks extensions staa reads itself); POSITION bounds are not needed.
        let ignored = path.starts_with("extensionsRequired")
            || path.ends_with("attributes[\"POSITION\"].min")
            || path.ends_with("attributes[\"POSITION\"].max");
        if !ignored && problems.len() < 8 {
            problems.push(format!("{path}: {error}"));
        }
    });
    if problems.is_empty() {
        Ok(())
    } else {
        Err(format!("invalid glTF: {}", problems.join("; ")))
    }
}

/// Every buffer's bytes, checked against its declared `byteLength`.
fn read_buffers(doc: &Document, bin: Option<&[u8]>, budget: &mut Budget) -> Result<Vec<Vec<u8>>> {
    let mut out = Vec::with_capacity(doc.root.buffers.len());
    for (i, b) in doc.root.buffers.iter().enumerate() {
        let declared = b.byte_length.0;
        let what = || format!("buffer {i} ({declared} bytes declared)");
        let data = match &b.uri {
            None => {
                let Some(bin) = bin.filter(|_| i == 0) else {
                    return Err(doc.bad(if i == 0 {
                        "buffer 0 has no `uri` and the file has no BIN chunk".to_string()
                    } else {
                        format!("buffer {i} has no `uri` (only buffer 0 of a .glb file may live in the BIN chunk)")
                    }));
                };
                // The chunk may be padded by up to 3 bytes past the buffer.
                if (bin.len() as u64) < declared || bin.len() as u64 > declared + 3 {
                    return Err(doc.bad(format!(
                        "buffer 0 declares {declared} bytes but the BIN chunk has {}",
                        bin.len()
                    )));
                }
                budget.take(declared, &what).map_err(|m| doc.bad(m))?;
                bin[..declared as usize].to_vec()
            }
            Some(uri) => {
                let data = read_uri(doc, uri, Some(declared), budget, &what)?;
                if (data.len() as u64) < declared {
                    return Err(doc.bad(format!(
                        "buffer {i} declares {declared} bytes but `{}` holds {}",
                        short_uri(uri),
                        data.len()
                    )));
                }
                data
            }
        };
        out.push(data);
    }
    Ok(out)
}

/// A URI as messages quote it (a `data:` URI without its payload).
pub(super) fn short_uri(uri: &str) -> String {
    match uri.split_once(',') {
        Some((head, _)) if uri.starts_with("data:") => format!("{head},…"),
        _ => uri.to_string(),
    }
}

/// The bytes a URI names: a base64 `data:` URI, or a file relative to the asset.
/// With `limit`, at most that many bytes are read (a buffer's `byteLength`); the
/// budget is charged for what is read.
pub(super) fn read_uri(
    doc: &Document,
    uri: &str,
    limit: Option<u64>,
    budget: &mut Budget,
    what: &dyn Fn() -> String,
) -> Result<Vec<u8>> {
    if let Some(rest) = uri.strip_prefix("data:") {
        let Some((head, payload)) = rest.split_once(',') else {
            return Err(doc.bad(format!("{}: a `data:` URI without a comma", what())));
        };
        if !head.ends_with(";base64") {
            return Err(doc.bad(format!("{}: `data:{head},…` is not base64-encoded", what())));
        }
        let decoded_len = (payload.len() as u64 / 4) * 3;
        budget.take(decoded_len, what).map_err(|m| doc.bad(m))?;
        let mut data = base64::engine::general_purpose::STANDARD
            .decode(payload.trim_end())
            .map_err(|e| doc.bad(format!("{}: bad base64 in its `data:` URI: {e}", what())))?;
        if let Some(l) = limit {
            data.truncate(l.min(data.len() as u64) as usize);
        }
        return Ok(data);
    }
    let file = file_of_uri(doc, uri).map_err(|m| doc.bad(format!("{}: {m}", what())))?;
    let cannot = |e: String| doc.bad(format!("{}: cannot read `{}` ({}): {e}", what(), uri, file.display()));
    let meta = std::fs::metadata(&file).map_err(|e| cannot(e.to_string()))?;
    if !meta.is_file() {
        return Err(cannot(if meta.is_dir() { "it is a directory".into() } else { "it is not a regular file".into() }));
    }
    let n = limit.map_or(meta.len(), |l| l.min(meta.len()));
    budget.take(n, what).map_err(|m| doc.bad(m))?;
    let mut data = Vec::with_capacity(n as usize);
    std::fs::File::open(&file)
        .and_then(|f| f.take(n).read_to_end(&mut data))
        .map_err(|e| cannot(e.to_string()))?;
    Ok(data)
}

/// The file a relative URI names (percent-decoded, relative to the asset's folder).
fn file_of_uri(doc: &Document, uri: &str) -> std::result::Result<PathBuf, String> {
    if uri.is_empty() {
        return Err("an empty URI".into());
    }
    if let Some((scheme, _)) = uri.split_once(':') {
        let is_scheme = scheme.len() > 1
            && scheme.chars().next().is_some_and(|c| c.is_ascii_alphabetic())
            && scheme.chars().all(|c| c.is_ascii_alphanumeric() || "+-.".contains(c));
        if is_scheme {
            return Err(format!("`{uri}`: staa reads only `data:` URIs and files relative to the asset"));
        }
    }
    let decoded = percent_decode(uri).ok_or_else(|| format!("`{uri}` is not a valid percent-encoded path"))?;
    let rel = Path::new(&decoded);
    if decoded.starts_with('/') || decoded.starts_with('\\') || rel.is_absolute() {
        return Err(format!("`{uri}` is an absolute path; glTF files name their files relative to the asset"));
    }
    Ok(doc.base().join(rel))
}

/// `%XX` escapes decoded; `None` for a bad escape or a result that is not UTF-8.
fn percent_decode(s: &str) -> Option<String> {
    let b = s.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'%' {
            let hex = b.get(i + 1..i + 3)?;
            let v = u8::from_str_radix(std::str::from_utf8(hex).ok()?, 16).ok()?;
            out.push(v);
            i += 3;
        } else {
            out.push(b[i]);
            i += 1;
        }
    }
    String::from_utf8(out).ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percent_decoding() {
        assert_eq!(percent_decode("a%20b.bin").as_deref(), Some("a b.bin"));
        assert_eq!(percent_decode("plain/path.png").as_deref(), Some("plain/path.png"));
        assert_eq!(percent_decode("bad%2"), None);
        assert_eq!(percent_decode("bad%zz"), None);
        assert_eq!(percent_decode("%FF"), None);
    }

    #[test]
    fn glb_chunks() {
        let mut glb = Vec::new();
        let json = b"{\"asset\":{\"version\":\"2.0\"}}";
        let jlen = json.len().div_ceil(4) * 4;
        let bin = [1u8, 2, 3, 4];
        let total = 12 + 8 + jlen + 8 + bin.len();
        glb.extend_from_slice(b"glTF");
        glb.extend_from_slice(&2u32.to_le_bytes());
        glb.extend_from_slice(&(total as u32).to_le_bytes());
        glb.extend_from_slice(&(jlen as u32).to_le_bytes());
        glb.extend_from_slice(&CHUNK_JSON.to_le_bytes());
        glb.extend_from_slice(json);
        glb.resize(20 + jlen, b' ');
        glb.extend_from_slice(&(bin.len() as u32).to_le_bytes());
        glb.extend_from_slice(&CHUNK_BIN.to_le_bytes());
        glb.extend_from_slice(&bin);
        let (j, b) = split_glb(&glb).unwrap();
        assert_eq!(&j[..json.len()], json);
        assert_eq!(b, Some(&bin[..]));

        // Every truncation is an error, never a panic.
        for cut in 0..glb.len() {
            let mut t = glb[..cut].to_vec();
            if t.len() >= 12 {
                t[8..12].copy_from_slice(&(cut as u32).to_le_bytes());
            }
            let r = split_glb(&t);
            if cut == 20 + jlen {
                assert_eq!(r.unwrap().1, None, "a file that ends after the JSON chunk has no BIN");
            } else {
                assert!(r.is_err(), "cut at {cut}");
            }
        }
        // The header's length longer than the file.
        let mut long = glb.clone();
        long[8..12].copy_from_slice(&(total as u32 + 1).to_le_bytes());
        assert!(split_glb(&long).unwrap_err().contains("declares"));
        let mut v1 = glb.clone();
        v1[4] = 1;
        assert!(split_glb(&v1).unwrap_err().contains("version 1"));
    }
}
