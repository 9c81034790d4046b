//! Where things are in a scene file: key paths, their lines, and `--set` overrides.
//!
//! Parsing happens in two stages (see [`super::parse`]): serde reads the text into
//! the typed document, then the loader checks what serde cannot (sorted keys, camera
//! frames, files that must exist, ...). Both stages report errors at a **key path**
//! (`objects.0.keys.1.time`, the same dotted syntax `--set` takes); this module turns
//! a path into the file and line of that key in the original text, or into the name
//! of the `--set` override that put the value there.
//!
//! It reads the original text with `toml_edit` (which keeps byte spans), only when
//! an error needs a line, and touches nothing else.

use crate::error::{Error, Location};
use std::fmt;
use std::ops::Range;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;
use toml_edit::{Item, Table, Value};

/// One step of a key path: a table key or an array index.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Seg {
    Key(String),
    Index(usize),
}

/// A dotted key path into the scene document, e.g. `objects.0.keys.1.time`.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct KeyPath(pub Vec<Seg>);

impl KeyPath {
    pub fn root() -> Self {
        KeyPath(Vec::new())
    }

    /// This path extended by a key.
    pub fn key(&self, k: &str) -> Self {
        let mut p = self.clone();
        p.0.push(Seg::Key(k.to_string()));
        p
    }

    /// This path extended by an array index.
    pub fn index(&self, i: usize) -> Self {
        let mut p = self.clone();
        p.0.push(Seg::Index(i));
        p
    }

    /// Whether `self` is `other` or one of its ancestors.
    pub fn is_prefix_of(&self, other: &KeyPath) -> bool {
        self.0.len() <= other.0.len() && self.0.iter().zip(&other.0).all(|(a, b)| a == b)
    }
}

impl fmt::Display for KeyPath {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.0.is_empty() {
            return write!(f, "(document)");
        }
        for (i, s) in self.0.iter().enumerate() {
            if i > 0 {
                write!(f, ".")?;
            }
            match s {
                Seg::Key(k) if is_bare_key(k) => write!(f, "{k}")?,
                Seg::Key(k) => write!(f, "{k:?}")?,
                Seg::Index(i) => write!(f, "{i}")?,
            }
        }
        Ok(())
    }
}

fn is_bare_key(k: &str) -> bool {
    !k.is_empty() && k.chars().all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
}

/// A value the command line put over the scene file: a `--set key=value` override
/// or a typed flag (`--res`, `--spp`, ...). Where it points, and how to name it.
#[derive(Debug, Clone)]
pub struct Override {
    pub path: KeyPath,
    /// What supplied it, as the user wrote it: `--set key=value`, `--res 64x64`.
    pub origin: String,
}

/// A number for a message: as written for ordinary magnitudes, in exponent form
/// beyond them (`1e308`, not 309 digits).
pub fn fmt_num(x: f64) -> String {
    if x != 0.0 && x.is_finite() && !(1e-4..1e16).contains(&x.abs()) {
        format!("{x:e}")
    } else {
        format!("{x}")
    }
}

/// A vector for a message: `[x, y, z]`, each number as [`fmt_num`] writes it.
pub fn fmt3(v: glam::DVec3) -> String {
    format!("[{}, {}, {}]", fmt_num(v.x), fmt_num(v.y), fmt_num(v.z))
}

/// The UTF-8 byte order mark, which some editors and exporters put before the text.
pub const BOM: char = '\u{feff}';

/// `text` without a leading byte order mark: it is not part of the first line (an
/// OBJ tag, a TOML key). Every text input (the scene file, OBJ files) goes through
/// this before it is read.
pub fn strip_bom(text: &str) -> &str {
    text.strip_prefix(BOM).unwrap_or(text)
}

/// 1-based line of byte `offset` in `text`.
pub fn line_of_offset(text: &str, offset: usize) -> usize {
    let end = offset.min(text.len());
    // Count newlines in the bytes before `offset` (safe for any byte offset).
    text.as_bytes()[..end].iter().filter(|&&b| b == b'\n').count() + 1
}

/// Most characters of a line a message quotes: a longer line (a 30 MB line of
/// generated TOML) is cut to its first [`EXCERPT_CHARS`], marked with `…`.
pub const EXCERPT_CHARS: usize = 160;

/// `s` cut to its first `n` characters, marked with `…` where it was cut: for
/// input quoted in a message (a value, an OBJ word), which may be megabytes long.
pub fn cut(s: &str, n: usize) -> std::borrow::Cow<'_, str> {
    match s.char_indices().nth(n) {
        None => s.into(),
        Some((end, _)) => format!("{} …", &s[..end]).into(),
    }
}

/// The text of 1-based `line`, trimmed and cut to [`EXCERPT_CHARS`] (for quoting
/// bad input in messages).
pub fn line_text(text: &str, line: usize) -> Option<std::borrow::Cow<'_, str>> {
    Some(cut(text.lines().nth(line.checked_sub(1)?)?.trim(), EXCERPT_CHARS))
}

/// Spans of the keys and values of a parsed TOML text.
#[derive(Debug)]
pub struct SourceMap {
    text: String,
    doc: Option<toml_edit::Document<String>>,
}

/// A node of the span-preserving document.
#[derive(Clone, Copy)]
enum Node<'a> {
    Item(&'a Item),
    Table(&'a Table),
    Value(&'a Value),
}

impl<'a> Node<'a> {
    fn child(self, seg: &Seg) -> Option<(Option<Range<usize>>, Node<'a>)> {
        match (self, seg) {
            (Node::Item(Item::Table(t)) | Node::Table(t), Seg::Key(k)) => {
                let (key, item) = t.get_key_value(k)?;
                Some((key.span().or_else(|| item.span()), Node::Item(item)))
            }
            (Node::Item(Item::Value(v)) | Node::Value(v), _) => match (v, seg) {
                (Value::InlineTable(t), Seg::Key(k)) => {
                    let (key, item) = t.get_key_value(k)?;
                    Some((key.span().or_else(|| item.span()), Node::Item(item)))
                }
                (Value::Array(a), Seg::Index(i)) => {
                    let v = a.get(*i)?;
                    Some((v.span(), Node::Value(v)))
                }
                _ => None,
            },
            (Node::Item(Item::ArrayOfTables(a)), Seg::Index(i)) => {
                let t = a.get(*i)?;
                Some((t.span(), Node::Table(t)))
            }
            _ => None,
        }
    }
}

impl SourceMap {
    /// Indexes `text`. A text that does not parse gives a map without lines.
    pub fn new(text: &str) -> Self {
        SourceMap { text: text.to_string(), doc: toml_edit::Document::parse(text.to_string()).ok() }
    }

    pub fn text(&self) -> &str {
        &self.text
    }

    /// Whether `path` names something written in the text.
    pub fn contains(&self, path: &KeyPath) -> bool {
        let Some(doc) = &self.doc else { return false };
        let mut node = Node::Item(doc.as_item());
        for seg in &path.0 {
            match node.child(seg) {
                Some((_, n)) => node = n,
                None => return false,
            }
        }
        true
    }

    /// The line of `path`, or of its deepest ancestor written in the text (the
    /// table a defaulted key would belong to).
    pub fn line(&self, path: &KeyPath) -> Option<usize> {
        let doc = self.doc.as_ref()?;
        let mut node = Node::Item(doc.as_item());
        let mut best: Option<Range<usize>> = None;
        for seg in &path.0 {
            match node.child(seg) {
                Some((span, n)) => {
                    if span.is_some() {
                        best = span;
                    }
                    node = n;
                }
                None => break,
            }
        }
        best.map(|s| line_of_offset(&self.text, s.start))
    }

    /// The deepest key path whose key or value span contains byte `offset`.
    pub fn path_at(&self, offset: usize) -> Option<KeyPath> {
        let doc = self.doc.as_ref()?;
        let mut best = None;
        let mut path = KeyPath::root();
        search_table(doc.as_table(), offset, &mut path, &mut best);
        best
    }
}

fn contains(span: Option<Range<usize>>, offset: usize) -> bool {
    span.is_some_and(|s| s.start <= offset && (offset < s.end || offset == s.start))
}

fn record(path: &KeyPath, best: &mut Option<KeyPath>) {
    if best.as_ref().is_none_or(|b| path.0.len() > b.0.len()) {
        *best = Some(path.clone());
    }
}

fn search_table(t: &Table, offset: usize, path: &mut KeyPath, best: &mut Option<KeyPath>) {
    if contains(t.span(), offset) {
        record(path, best);
    }
    for (k, item) in t.iter() {
        path.0.push(Seg::Key(k.to_string()));
        if contains(t.key(k).and_then(|key| key.span()), offset) {
            record(path, best);
        }
        search_item(item, offset, path, best);
        path.0.pop();
    }
}

fn search_item(item: &Item, offset: usize, path: &mut KeyPath, best: &mut Option<KeyPath>) {
    match item {
        Item::None => {}
        Item::Value(v) => search_value(v, offset, path, best),
        Item::Table(t) => search_table(t, offset, path, best),
        Item::ArrayOfTables(a) => {
            for (i, t) in a.iter().enumerate() {
                path.0.push(Seg::Index(i));
                search_table(t, offset, path, best);
                path.0.pop();
            }
        }
    }
}

fn search_value(v: &Value, offset: usize, path: &mut KeyPath, best: &mut Option<KeyPath>) {
    if !contains(v.span(), offset) {
        return;
    }
    record(path, best);
    match v {
        Value::Array(a) => {
            for (i, e) in a.iter().enumerate() {
                path.0.push(Seg::Index(i));
                search_value(e, offset, path, best);
                path.0.pop();
            }
        }
        Value::InlineTable(t) => {
            for (k, e) in t.iter() {
                path.0.push(Seg::Key(k.to_string()));
                if contains(t.key(k).and_then(|key| key.span()), offset) {
                    record(path, best);
                }
                search_value(e, offset, path, best);
                path.0.pop();
            }
        }
        _ => {}
    }
}

/// The scene file being loaded: turns key paths into error locations.
#[derive(Debug)]
pub struct Source {
    pub file: PathBuf,
    pub dir: PathBuf,
    /// The original text (a TOML document the parser accepted).
    text: String,
    /// Its spans, indexed on the first error that needs a line.
    map: OnceLock<SourceMap>,
    /// What the command line put over the file, in increasing precedence.
    pub overrides: Vec<Override>,
}

impl Source {
    /// The source of `text`, read from `file`: a document `toml` accepted (so that
    /// `toml_edit`, which panics on some invalid input, may index it).
    pub fn new(file: &Path, text: &str, overrides: Vec<Override>) -> Self {
        let dir = file.parent().map(Path::to_path_buf).unwrap_or_default();
        Source { file: file.to_path_buf(), dir, text: text.to_string(), map: OnceLock::new(), overrides }
    }

    /// The spans of the original text.
    pub fn map(&self) -> &SourceMap {
        self.map.get_or_init(|| SourceMap::new(&self.text))
    }

    /// The override responsible for the value at `path`, if any: one that set
    /// `path` or an ancestor of it, or one that created `path` as a new table.
    pub fn override_for(&self, path: &KeyPath) -> Option<&Override> {
        self.overrides.iter().rev().find(|o| {
            o.path.is_prefix_of(path) || (path.is_prefix_of(&o.path) && !path.0.is_empty() && !self.map().contains(path))
        })
    }

    /// Where the value at `path` came from.
    pub fn location(&self, path: &KeyPath) -> (Location, Option<&Override>) {
        match self.override_for(path) {
            Some(o) => (Location { file: self.file.clone(), line: None }, Some(o)),
            None => (Location { file: self.file.clone(), line: self.map().line(path) }, None),
        }
    }

    /// An [`Error::Invalid`] about the value at `path`: at its line in the file, or
    /// naming the `--set` override that supplied it.
    pub fn error(&self, path: &KeyPath, message: impl fmt::Display) -> Error {
        let (at, o) = self.location(path);
        let message = match o {
            Some(o) => format!("{}: {path}: {message}", o.origin),
            None => format!("{path}: {message}"),
        };
        Error::Invalid { at: Some(at), message }
    }

    /// Resolves a file name written in the scene relative to the scene's folder.
    pub fn resolve(&self, name: &str) -> PathBuf {
        let p = Path::new(name);
        if p.is_absolute() {
            p.to_path_buf()
        } else {
            self.dir.join(p)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const TEXT: &str = r#"background = 0.5
[render]
spp = 4
pixel_filter = { type = "box", width = 2 }

[[objects]]
name = "a"
[[objects.keys]]
time = 0
translate = [
  1,
  2,
  3,
]
[[objects]]
name = "b"
"#;

    fn p(s: &str) -> KeyPath {
        KeyPath(s.split('.').map(|x| x.parse().map(Seg::Index).unwrap_or_else(|_| Seg::Key(x.to_string()))).collect())
    }

    #[test]
    fn lines_of_paths() {
        let m = SourceMap::new(TEXT);
        assert_eq!(m.line(&p("background")), Some(1));
        assert_eq!(m.line(&p("render.spp")), Some(3));
        assert_eq!(m.line(&p("render.pixel_filter.width")), Some(4));
        assert_eq!(m.line(&p("objects.0")), Some(6));
        assert_eq!(m.line(&p("objects.0.keys.0.time")), Some(9));
        assert_eq!(m.line(&p("objects.0.keys.0.translate.2")), Some(13));
        assert_eq!(m.line(&p("objects.1.name")), Some(16));
        // A defaulted key: the line of its table.
        assert_eq!(m.line(&p("objects.1.motion_segments")), Some(15));
        assert!(m.contains(&p("render.pixel_filter")));
        assert!(!m.contains(&p("render.seed")));
    }

    #[test]
    fn paths_at_offsets() {
        let m = SourceMap::new(TEXT);
        let at = |needle: &str| {
            let off = TEXT.find(needle).unwrap();
            m.path_at(off).map(|p| p.to_string())
        };
        assert_eq!(at("spp").as_deref(), Some("render.spp"));
        assert_eq!(at("4\n").as_deref(), Some("render.spp"));
        assert_eq!(at("width").as_deref(), Some("render.pixel_filter.width"));
        assert_eq!(at("3,").as_deref(), Some("objects.0.keys.0.translate.2"));
        assert_eq!(at("\"b\"").as_deref(), Some("objects.1.name"));
    }

    #[test]
    fn display_quotes_odd_keys() {
        let path = KeyPath::root().key("materials").key("my mat").key("albedo").index(0);
        assert_eq!(path.to_string(), "materials.\"my mat\".albedo.0");
    }

    #[test]
    fn line_of_offset_counts_newlines() {
        assert_eq!(line_of_offset("a\nb\nc", 0), 1);
        assert_eq!(line_of_offset("a\nb\nc", 2), 2);
        assert_eq!(line_of_offset("a\nb\nc", 100), 3);
    }
}
