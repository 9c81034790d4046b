//! The TOML scene format (documented in `scenes/README.md`): the typed document that
//! serde reads ([`SceneFile`]; each element's tables are defined next to the element,
//! in `settings`, `camera`, `material`, `object` and `light`), the value types with
//! their own rules, and the `--set` overrides applied to the text before it is read.
//!
//! The text is parsed once (`toml`'s span-keeping [`DeTable`]; again only after
//! `--set` edits). This stage checks syntax, key names (unknown keys are denied
//! everywhere), types, enum values and that every number is finite; the errors carry
//! the span serde reports, turned into a line of the original file (or the `--set`
//! override that supplied the value) by [`super::source`]. Everything that needs more
//! than one value or a file on disk is checked by [`super::load`] and the element
//! modules. Nothing here touches the disk.

use super::camera::{CameraSpec, ShutterSpec};
use super::light::{LightSpec, LIGHT_TYPES};
use super::material::MaterialSpec;
use super::object::ObjectSpec;
use super::settings::{OutputSpec, RenderSpec};
use super::source::{cut, line_of_offset, line_text, KeyPath, Override, Seg, Source, SourceMap};
use crate::error::{Error, Location};
use glam::DVec3;
use serde::de::{self, Deserializer, MapAccess, SeqAccess, Visitor};
use serde::Deserialize;
use std::collections::BTreeMap;
use std::fmt;
use std::ops::Range;
use std::path::Path;
use toml::de::{DeTable, DeValue};
use toml::Spanned;

// ---------------------------------------------------------------------------
// Value types with their own rules

/// A finite number (TOML integer or float). `nan` and `inf` are rejected here, so
/// the error points at the value.
#[derive(Debug, Clone, Copy, PartialEq, PartialOrd)]
pub struct Num(pub f64);

struct NumVisitor;

impl Visitor<'_> for NumVisitor {
    type Value = Num;
    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        write!(f, "a finite number")
    }
    fn visit_i64<E: de::Error>(self, v: i64) -> Result<Num, E> {
        Ok(Num(v as f64))
    }
    fn visit_u64<E: de::Error>(self, v: u64) -> Result<Num, E> {
        Ok(Num(v as f64))
    }
    fn visit_f64<E: de::Error>(self, v: f64) -> Result<Num, E> {
        if v.is_finite() {
            Ok(Num(v))
        } else {
            Err(E::custom(format!("expected a finite number, found {v}")))
        }
    }
}

impl<'de> Deserialize<'de> for Num {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        d.deserialize_any(NumVisitor)
    }
}

/// Three numbers, written either as one number (all three equal) or as `[a, b, c]`:
/// colours (`0.5` is grey) and scales (`2` is uniform).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Splat3(pub [f64; 3]);

struct Splat3Visitor;

impl<'de> Visitor<'de> for Splat3Visitor {
    type Value = Splat3;
    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        write!(f, "a number or an array of 3 numbers")
    }
    fn visit_i64<E: de::Error>(self, v: i64) -> Result<Splat3, E> {
        Ok(Splat3([v as f64; 3]))
    }
    fn visit_u64<E: de::Error>(self, v: u64) -> Result<Splat3, E> {
        Ok(Splat3([v as f64; 3]))
    }
    fn visit_f64<E: de::Error>(self, v: f64) -> Result<Splat3, E> {
        NumVisitor.visit_f64(v).map(|n| Splat3([n.0; 3]))
    }
    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Splat3, A::Error> {
        let mut out = [0.0; 3];
        for (i, o) in out.iter_mut().enumerate() {
            match seq.next_element::<Num>()? {
                Some(n) => *o = n.0,
                None => return Err(de::Error::invalid_length(i, &self)),
            }
        }
        if seq.next_element::<de::IgnoredAny>()?.is_some() {
            return Err(de::Error::custom("expected a number or an array of 3 numbers, found more than 3"));
        }
        Ok(Splat3(out))
    }
}

impl<'de> Deserialize<'de> for Splat3 {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        d.deserialize_any(Splat3Visitor)
    }
}

impl Splat3 {
    pub fn dvec3(&self) -> DVec3 {
        DVec3::from_array(self.0)
    }

    // The number and array forms, for visitors of values that may be one (an albedo).
    pub(super) fn from_i64<E: de::Error>(v: i64) -> Result<Splat3, E> {
        Splat3Visitor.visit_i64(v)
    }
    pub(super) fn from_u64<E: de::Error>(v: u64) -> Result<Splat3, E> {
        Splat3Visitor.visit_u64(v)
    }
    pub(super) fn from_f64<E: de::Error>(v: f64) -> Result<Splat3, E> {
        Splat3Visitor.visit_f64(v)
    }
    pub(super) fn from_seq<'de, A: SeqAccess<'de>>(seq: A) -> Result<Splat3, A::Error> {
        Splat3Visitor.visit_seq(seq)
    }
}

pub type Vec3Spec = [Num; 3];

pub fn v3(a: &Vec3Spec) -> DVec3 {
    DVec3::new(a[0].0, a[1].0, a[2].0)
}

/// The key of a table that must have exactly one (`{ KIND = ... }`, a variant).
pub(super) fn first_key<'de, A: MapAccess<'de>>(
    map: &mut A,
    what: &str,
    kinds: &'static [&'static str],
) -> Result<String, A::Error> {
    match map.next_key::<String>()? {
        Some(k) => Ok(k),
        None => Err(de::Error::custom(format!(
            "`{what}` takes a table with one key (`{}`), found an empty table",
            kinds.join("`, `")
        ))),
    }
}

/// Fails if a one-key table has a second key (serde's derived enums would ignore it).
pub(super) fn no_second_key<'de, A: MapAccess<'de>>(map: &mut A, what: &str, first: &str) -> Result<(), A::Error> {
    match map.next_key::<String>()? {
        Some(k) => {
            Err(de::Error::custom(format!("`{what}` takes a table with one key, found both `{first}` and `{k}`")))
        }
        None => Ok(()),
    }
}


// ---------------------------------------------------------------------------
// The document

/// The whole scene file.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneFile {
    /// Radiance of rays that hit nothing.
    pub background: Option<Splat3>,
    #[serde(default)]
    pub render: RenderSpec,
    #[serde(default)]
    pub shutter: ShutterSpec,
    #[serde(default)]
    pub camera: CameraSpec,
    #[serde(default)]
    pub materials: BTreeMap<String, MaterialSpec>,
    #[serde(default)]
    pub objects: Vec<ObjectSpec>,
    #[serde(default)]
    pub lights: Vec<LightSpec>,
    #[serde(default)]
    pub output: OutputSpec,
    /// A glTF asset whose default scene joins this one.
    pub include: Option<super::include::IncludeSpec>,
}

// ---------------------------------------------------------------------------
// Reading the text

/// Parses `--set` overrides (`key=value`, dotted TOML keys) into key paths.
/// Numeric segments index arrays; where they meet a table they are keys.
pub fn parse_overrides(overrides: &[(String, String)]) -> crate::Result<Vec<Override>> {
    overrides
        .iter()
        .map(|(k, v)| {
            let text = format!("{k}={v}");
            // `toml` checks the key first (see `read_document`).
            if let Err(e) = toml::from_str::<toml::Table>(&format!("{} = 0", k.trim())) {
                return Err(Error::invalid(format!(
                    "--set {text}: `{k}` is not a dotted TOML key: {}",
                    e.message().trim()
                )));
            }
            let keys = toml_edit::Key::parse(k.trim()).map_err(|e| {
                Error::invalid(format!("--set {text}: `{k}` is not a dotted TOML key: {}", e.message()))
            })?;
            let path = KeyPath(
                keys.iter()
                    .map(|key| match key.get().parse::<usize>() {
                        Ok(i) if key.get().bytes().all(|b| b.is_ascii_digit()) => Seg::Index(i),
                        _ => Seg::Key(key.get().to_string()),
                    })
                    .collect(),
            );
            if path.0.is_empty() {
                return Err(Error::invalid(format!("--set {text}: empty key")));
            }
            Ok(Override { path, origin: format!("--set {text}") })
        })
        .collect()
}

/// The value of an override: a TOML value if it parses as one, else the string.
/// (`toml` checks it before toml_edit sees it, as in [`read_document`].)
fn override_value(v: &str) -> toml_edit::Value {
    let v = v.trim();
    match v.parse::<toml::Value>() {
        Ok(_) => v.parse::<toml_edit::Value>().unwrap_or_else(|_| toml_edit::Value::from(v)),
        Err(_) => toml_edit::Value::from(v),
    }
}

fn seg_key(seg: &Seg) -> String {
    match seg {
        Seg::Key(k) => k.clone(),
        Seg::Index(i) => i.to_string(),
    }
}

/// Applies one override to the document: walks the path (creating missing tables
/// on the way) and sets the value at its end.
fn apply_override(doc: &mut toml_edit::DocumentMut, o: &Override, value: &str) -> Result<(), String> {
    set_in_item(doc.as_item_mut(), &o.path.0, value, &o.path, 0)
}

/// Continues an override inside a `[table]` (reached through an array of tables).
fn set_in_table(
    t: &mut toml_edit::Table,
    rest: &[Seg],
    value: &str,
    full: &KeyPath,
    depth: usize,
) -> Result<(), String> {
    use toml_edit::Item;
    let Some((first, tail)) = rest.split_first() else {
        return Err(format!("`{full}` is a table entry; set its keys instead"));
    };
    let k = seg_key(first);
    if tail.is_empty() {
        t.insert(&k, Item::Value(override_value(value)));
        return Ok(());
    }
    if !t.contains_key(&k) {
        let mut sub = toml_edit::Table::new();
        sub.set_implicit(true);
        t.insert(&k, Item::Table(sub));
    }
    let item = t.get_mut(&k).ok_or_else(|| format!("cannot set `{full}`"))?;
    set_in_item(item, tail, value, full, depth + 1)
}

fn set_in_item(
    item: &mut toml_edit::Item,
    rest: &[Seg],
    value: &str,
    full: &KeyPath,
    depth: usize,
) -> Result<(), String> {
    use toml_edit::Item;
    match item {
        Item::Table(t) => set_in_table(t, rest, value, full, depth),
        Item::Value(v) => set_in_value(v, rest, value, full, depth),
        Item::ArrayOfTables(a) => {
            let Some((Seg::Index(i), tail)) = rest.split_first() else {
                return Err(format!("`{}` is an array: index it with a number", KeyPath(full.0[..depth].to_vec())));
            };
            let len = a.len();
            match a.get_mut(*i) {
                Some(t) => set_in_table(t, tail, value, full, depth + 1),
                None => Err(format!(
                    "`{}` has {len} entries, so index {i} is out of range",
                    KeyPath(full.0[..depth].to_vec())
                )),
            }
        }
        Item::None => Err(format!("cannot set `{full}`")),
    }
}

/// Continues an override inside a value (inline table or array).
fn set_in_value(
    v: &mut toml_edit::Value,
    rest: &[Seg],
    value: &str,
    full: &KeyPath,
    depth: usize,
) -> Result<(), String> {
    use toml_edit::Value;
    let Some((first, tail)) = rest.split_first() else {
        *v = override_value(value);
        return Ok(());
    };
    let here = KeyPath(full.0[..depth].to_vec());
    match v {
        Value::InlineTable(t) => {
            let k = seg_key(first);
            if tail.is_empty() {
                t.insert(&k, override_value(value));
                return Ok(());
            }
            if !t.contains_key(&k) {
                t.insert(&k, Value::InlineTable(toml_edit::InlineTable::new()));
            }
            match t.get_mut(&k) {
                Some(inner) => set_in_value(inner, tail, value, full, depth + 1),
                None => Err(format!("cannot set `{full}`")),
            }
        }
        Value::Array(a) => {
            let Seg::Index(i) = first else {
                return Err(format!("`{here}` is an array: index it with a number"));
            };
            let len = a.len();
            match a.get_mut(*i) {
                Some(inner) => set_in_value(inner, tail, value, full, depth + 1),
                None => Err(format!("`{here}` has {len} entries, so index {i} is out of range")),
            }
        }
        _ => Err(format!("`{here}` is a plain value, so `{full}` cannot be set")),
    }
}

/// The typed document of a scene text, with `--set` overrides applied.
///
/// Syntax and deserialization errors are [`Error::Invalid`] at the file and line
/// (quoting the line), or naming the `--set` override responsible.
pub fn read_document(file: &Path, text: &str, overrides: &[(String, String)]) -> crate::Result<(SceneFile, Source)> {
    let parsed = parse_overrides(overrides)?;

    // Syntax first, on the original text, by `toml` (the parser that reads the
    // document below). Only text it accepts goes to toml_edit (the source map, the
    // overrides): toml_edit's document builder panics on some invalid input
    // (fuzz/README.md, Findings).
    let original = DeTable::parse(text).map_err(|e| {
        let line = e.span().map(|s| line_of_offset(text, s.start));
        syntax_error(file, text, line, e.message())
    })?;
    let source = Source::new(file, text, parsed.clone());
    if parsed.is_empty() {
        return match document(original) {
            Ok(doc) => Ok((doc, source)),
            Err(e) => Err(deserialize_error(&source, text, &e)),
        };
    }

    let mut doc = text.parse::<toml_edit::DocumentMut>().map_err(|e| {
        let line = e.span().map(|s| line_of_offset(text, s.start));
        syntax_error(file, text, line, e.message())
    })?;
    for (o, (_, v)) in parsed.iter().zip(overrides) {
        apply_override(&mut doc, o, v).map_err(|m| Error::Invalid {
            at: Some(Location { file: file.to_path_buf(), line: None }),
            message: format!("{}: {m}", o.origin),
        })?;
    }
    let effective = doc.to_string();
    let result = DeTable::parse(&effective).map_err(|e| Failure { message: e.message().to_string(), span: e.span() });
    match result.and_then(document) {
        Ok(doc) => Ok((doc, source)),
        Err(e) => Err(deserialize_error(&source, &effective, &e)),
    }
}

/// Why a document could not be read: a message and where (a byte span of the text read).
struct Failure {
    message: String,
    span: Option<Range<usize>>,
}

impl From<toml::de::Error> for Failure {
    fn from(e: toml::de::Error) -> Self {
        Failure { message: e.message().trim().to_string(), span: e.span() }
    }
}

/// The typed document of a parsed table.
fn document(mut root: Spanned<DeTable<'_>>) -> Result<SceneFile, Failure> {
    if let Some(lights) = root.get_mut().get_mut("lights") {
        if let DeValue::Array(items) = lights.get_mut() {
            for item in items.iter_mut() {
                tag_externally(item, "light", LIGHT_TYPES)?;
            }
        }
    }
    Ok(SceneFile::deserialize(toml::de::Deserializer::from(root))?)
}

/// Rewrites an internally tagged table `{ type = "KIND", k = v, ... }` into the
/// externally tagged `{ KIND = { k = v, ... } }` that a derived serde enum reads,
/// keeping every span (the new key gets the span of the `type` value, the inner
/// table that of the table), so that an unknown variant is reported at `type` and
/// an unknown or mistyped key at its own line. serde's internally tagged enums
/// buffer the table and lose those spans. Anything that is not a table is left for
/// serde to refuse.
fn tag_externally(item: &mut Spanned<DeValue<'_>>, what: &str, kinds: &[&str]) -> Result<(), Failure> {
    let span = item.span();
    let DeValue::Table(table) = item.get_mut() else { return Ok(()) };
    let names = match kinds.split_last() {
        Some((last, init)) if !init.is_empty() => format!("{} or {last}", init.join(", ")),
        _ => kinds.join(", "),
    };
    let Some(kind) = table.remove("type") else {
        return Err(Failure { message: format!("a {what} needs a `type`: {names}"), span: Some(span) });
    };
    let kind_span = kind.span();
    let DeValue::String(name) = kind.into_inner() else {
        return Err(Failure { message: format!("`type` must be a string: {names}"), span: Some(kind_span) });
    };
    let inner = std::mem::take(table);
    table.insert(Spanned::new(kind_span, name), Spanned::new(span, DeValue::Table(inner)));
    Ok(())
}

fn syntax_error(file: &Path, text: &str, line: Option<usize>, message: &str) -> Error {
    // `toml`'s words for an integer beyond i64 (it names the wrong type).
    let message = if message.contains("u64 value was too large") || message.contains("integer number overflowed") {
        super::settings::INTEGER_RANGE
    } else {
        message
    };
    // The parser's message may quote the input: cut like the excerpt.
    let message = cut(message, 2 * super::source::EXCERPT_CHARS);
    let quoted = line.and_then(|l| line_text(text, l)).filter(|s| !s.is_empty());
    let message = match quoted {
        Some(q) => format!("TOML syntax error: {}\n    {q}", message.trim()),
        None => format!("TOML syntax error: {}", message.trim()),
    };
    Error::invalid_at(file, line, message)
}

/// Maps a failure on the effective text (the file, or the file with `--set` edits)
/// back to the original file.
fn deserialize_error(source: &Source, effective: &str, e: &Failure) -> Error {
    // serde's message quotes the value (`invalid type: string "..."`): cut it.
    let message = cut(e.message.trim(), 2 * super::source::EXCERPT_CHARS).into_owned();
    let Some(span) = e.span.clone() else {
        return Error::invalid_at(&source.file, None, message);
    };
    if source.overrides.is_empty() {
        let line = line_of_offset(effective, span.start);
        let message = match line_text(effective, line).filter(|s| !s.is_empty()) {
            Some(q) => format!("{message}\n    {q}"),
            None => message,
        };
        return Error::invalid_at(&source.file, Some(line), message);
    }
    match SourceMap::new(effective).path_at(span.start) {
        Some(path) => {
            let (at, o) = source.location(&path);
            let message = match o {
                Some(o) => format!("{}: {message}", o.origin),
                None => match at.line.and_then(|l| line_text(source.map().text(), l)).filter(|s| !s.is_empty()) {
                    Some(q) => format!("{message}\n    {q}"),
                    None => message,
                },
            };
            Error::Invalid { at: Some(at), message }
        }
        None => Error::invalid_at(&source.file, None, message),
    }
}
