//! Typed, bounds-checked reading of glTF accessors (glTF 2.0 §3.6.2), sparse ones
//! included, with the component types of the core specification and of
//! `KHR_mesh_quantization` (8- and 16-bit integers, normalised or not).
//!
//! Every range is checked with overflow-free arithmetic before a byte is read: the
//! accessor inside its buffer view, the view inside its buffer, the sparse indices
//! and values inside theirs. The size of what is decoded is charged to the asset's
//! budget before it is allocated. Floats that are not finite are refused.

use super::read::{Budget, Document};
use super::MAX_ELEMENTS;
use crate::error::Result;
use gltf::json;
use json::accessor::{ComponentType, GenericComponentType, IndexComponentType, Type};
use json::validation::Checked;

/// The component types one use of an accessor accepts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Use {
    /// `FLOAT` only (animation times and translations/scales, inverse bind matrices).
    Float,
    /// `FLOAT` or a normalised 8/16-bit integer (rotations, weights, `WEIGHTS_n`).
    Normalized,
    /// `FLOAT` or an 8/16-bit integer, normalised or not (`KHR_mesh_quantization`:
    /// positions, normals, texture coordinates and their morph targets).
    Quantized,
    /// An unsigned integer, not normalised (vertex indices, sparse indices).
    Index,
    /// An unsigned 8/16-bit integer, not normalised (`JOINTS_n`).
    Joint,
}

impl Use {
    fn accepts(self, c: ComponentType, normalized: bool) -> bool {
        use ComponentType::*;
        match self {
            Use::Float => c == F32 && !normalized,
            Use::Normalized => (c == F32 && !normalized) || (normalized && matches!(c, I8 | U8 | I16 | U16)),
            Use::Quantized => (c == F32 && !normalized) || matches!(c, I8 | U8 | I16 | U16),
            Use::Index => matches!(c, U8 | U16 | U32) && !normalized,
            Use::Joint => matches!(c, U8 | U16) && !normalized,
        }
    }

    fn describe(self) -> &'static str {
        match self {
            Use::Float => "FLOAT",
            Use::Normalized => "FLOAT or a normalized 8/16-bit integer",
            Use::Quantized => "FLOAT or an 8/16-bit integer",
            Use::Index => "UNSIGNED_BYTE, UNSIGNED_SHORT or UNSIGNED_INT",
            Use::Joint => "UNSIGNED_BYTE or UNSIGNED_SHORT",
        }
    }
}

fn type_name(t: Type) -> &'static str {
    match t {
        Type::Scalar => "SCALAR",
        Type::Vec2 => "VEC2",
        Type::Vec3 => "VEC3",
        Type::Vec4 => "VEC4",
        Type::Mat2 => "MAT2",
        Type::Mat3 => "MAT3",
        Type::Mat4 => "MAT4",
    }
}

fn component_name(c: ComponentType) -> &'static str {
    match c {
        ComponentType::I8 => "BYTE",
        ComponentType::U8 => "UNSIGNED_BYTE",
        ComponentType::I16 => "SHORT",
        ComponentType::U16 => "UNSIGNED_SHORT",
        ComponentType::U32 => "UNSIGNED_INT",
        ComponentType::F32 => "FLOAT",
    }
}

/// One component as a float: normalised integers map to `[0, 1]` / `[-1, 1]`
/// (glTF 2.0 §3.11, `max(c / 127, -1)` for signed bytes), others keep their value.
/// `b` holds exactly the component's bytes.
fn to_f32(b: &[u8], c: ComponentType, normalized: bool) -> f32 {
    match c {
        ComponentType::F32 => f32::from_le_bytes([b[0], b[1], b[2], b[3]]),
        ComponentType::U32 => u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f32,
        ComponentType::I8 => {
            let v = b[0] as i8 as f32;
            if normalized {
                (v / 127.0).max(-1.0)
            } else {
                v
            }
        }
        ComponentType::U8 => {
            let v = b[0] as f32;
            if normalized {
                v / 255.0
            } else {
                v
            }
        }
        ComponentType::I16 => {
            let v = i16::from_le_bytes([b[0], b[1]]) as f32;
            if normalized {
                (v / 32767.0).max(-1.0)
            } else {
                v
            }
        }
        ComponentType::U16 => {
            let v = u16::from_le_bytes([b[0], b[1]]) as f32;
            if normalized {
                v / 65535.0
            } else {
                v
            }
        }
    }
}

/// One unsigned integer component (the types [`Use::Index`] and [`Use::Joint`] admit).
fn to_u32(b: &[u8], c: ComponentType) -> u32 {
    match c {
        ComponentType::U8 => b[0] as u32,
        ComponentType::U16 => u16::from_le_bytes([b[0], b[1]]) as u32,
        _ => u32::from_le_bytes([b[0], b[1], b[2], b[3]]),
    }
}

/// Reads accessor `index` as `count` elements of `N` floats (`expected` says the
/// element type, e.g. `VEC3`). `what` names the use in messages ("mesh `Cube`
/// primitive 0 POSITION").
pub(super) fn floats<const N: usize>(
    doc: &Document,
    budget: &mut Budget,
    index: usize,
    expected: Type,
    allowed: Use,
    what: &dyn Fn() -> String,
) -> Result<Vec<[f32; N]>> {
    let out = read::<f32, N>(doc, budget, index, expected, allowed, what, to_f32)?;
    if let Some((i, _)) = out.iter().enumerate().find(|(_, e)| e.iter().any(|v| !v.is_finite())) {
        return Err(doc.bad(format!("{} (accessor {index}): element {i} is not finite: {:?}", what(), out[i])));
    }
    Ok(out)
}

/// Reads accessor `index` as `count` elements of `N` unsigned integers.
pub(super) fn uints<const N: usize>(
    doc: &Document,
    budget: &mut Budget,
    index: usize,
    expected: Type,
    allowed: Use,
    what: &dyn Fn() -> String,
) -> Result<Vec<[u32; N]>> {
    debug_assert!(matches!(allowed, Use::Index | Use::Joint));
    read::<u32, N>(doc, budget, index, expected, allowed, what, |b, c, _| to_u32(b, c))
}

/// The bytes of buffer view `v` and its stride.
fn view<'d>(doc: &'d Document, v: usize, err: &dyn Fn(String) -> crate::Error) -> Result<(&'d [u8], Option<usize>)> {
    let view = doc.root.buffer_views.get(v).ok_or_else(|| err(format!("buffer view {v} does not exist")))?;
    let b = view.buffer.value();
    let buffer = doc.buffers.get(b).ok_or_else(|| err(format!("buffer view {v} names buffer {b}, which does not exist")))?;
    let start = view.byte_offset.map_or(0, |o| o.0);
    let len = view.byte_length.0;
    let end = start.checked_add(len).filter(|&e| e <= buffer.len() as u64).ok_or_else(|| {
        err(format!("buffer view {v} (bytes {start}..{start}+{len}) lies outside buffer {b}, which has {} bytes", buffer.len()))
    })?;
    Ok((&buffer[start as usize..end as usize], view.byte_stride.map(|s| s.0)))
}

fn read<T: Copy + Default, const N: usize>(
    doc: &Document,
    budget: &mut Budget,
    index: usize,
    expected: Type,
    allowed: Use,
    what: &dyn Fn() -> String,
    decode: impl Fn(&[u8], ComponentType, bool) -> T,
) -> Result<Vec<[T; N]>> {
    let err = |m: String| doc.bad(format!("{} (accessor {index}): {m}", what()));
    let a = doc.root.accessors.get(index).ok_or_else(|| err("no such accessor".into()))?;
    let Checked::Valid(ty) = a.type_ else { return Err(err("invalid `type`".into())) };
    if ty != expected {
        return Err(err(format!("is {}, expected {}", type_name(ty), type_name(expected))));
    }
    let Checked::Valid(GenericComponentType(c)) = a.component_type else {
        return Err(err("invalid `componentType`".into()));
    };
    if !allowed.accepts(c, a.normalized) {
        return Err(err(format!(
            "has components of type {}{}; this use takes {}",
            if a.normalized { "normalized " } else { "" },
            component_name(c),
            allowed.describe()
        )));
    }
    let count = a.count.0;
    if count == 0 {
        return Err(err("`count` is 0".into()));
    }
    if count > MAX_ELEMENTS {
        return Err(err(format!("{count} elements: staa reads at most {MAX_ELEMENTS} per accessor")));
    }
    let comp = c.size() as u64;
    let elem = comp * N as u64;
    budget.take(count * N as u64 * std::mem::size_of::<T>() as u64, what).map_err(&err)?;
    let element = |bytes: &[u8]| -> [T; N] {
        std::array::from_fn(|k| decode(&bytes[k * comp as usize..(k + 1) * comp as usize], c, a.normalized))
    };

    let mut out: Vec<[T; N]> = Vec::with_capacity(count as usize);
    match a.buffer_view {
        Some(v) => {
            let (data, stride) = view(doc, v.value(), &err)?;
            let stride = stride.map_or(elem, |s| s as u64);
            if stride < elem {
                return Err(err(format!("byte stride {stride} is smaller than its {elem}-byte elements")));
            }
            let offset = a.byte_offset.map_or(0, |o| o.0);
            (count - 1)
                .checked_mul(stride)
                .and_then(|x| x.checked_add(offset))
                .and_then(|x| x.checked_add(elem))
                .filter(|&e| e <= data.len() as u64)
                .ok_or_else(|| {
                    err(format!(
                        "{count} elements of {elem} bytes (stride {stride}) from byte {offset} do not fit in buffer \
                         view {} ({} bytes)",
                        v.value(),
                        data.len()
                    ))
                })?;
            for i in 0..count {
                let at = (offset + i * stride) as usize;
                out.push(element(&data[at..at + elem as usize]));
            }
        }
        None => out.resize(count as usize, [T::default(); N]),
    }

    if let Some(sparse) = &a.sparse {
        let n = sparse.count.0;
        if n == 0 || n > count {
            return Err(err(format!("sparse `count` {n} is not in 1..={count}")));
        }
        budget.take(n * 4, what).map_err(&err)?;
        let Checked::Valid(IndexComponentType(ic)) = sparse.indices.component_type else {
            return Err(err("invalid sparse indices `componentType`".into()));
        };
        if !Use::Index.accepts(ic, false) {
            return Err(err(format!("sparse indices of type {}", component_name(ic))));
        }
        let isize = ic.size() as u64;
        let slice = |v: usize, offset: u64, len: u64, part: &str| -> Result<&[u8]> {
            let (data, _) = view(doc, v, &err)?;
            let end = offset.checked_add(len).filter(|&e| e <= data.len() as u64).ok_or_else(|| {
                err(format!(
                    "sparse {part}: {len} bytes from byte {offset} do not fit in buffer view {v} ({} bytes)",
                    data.len()
                ))
            })?;
            Ok(&data[offset as usize..end as usize])
        };
        let idx = slice(sparse.indices.buffer_view.value(), sparse.indices.byte_offset.0, n * isize, "indices")?;
        let vals = slice(sparse.values.buffer_view.value(), sparse.values.byte_offset.0, n * elem, "values")?;
        let mut previous: Option<u32> = None;
        for k in 0..n as usize {
            let i = to_u32(&idx[k * isize as usize..(k + 1) * isize as usize], ic);
            if previous.is_some_and(|p| i <= p) || i as u64 >= count {
                return Err(err(format!(
                    "sparse index {k} is {i}: indices must increase strictly and stay below the count {count}"
                )));
            }
            previous = Some(i);
            out[i as usize] = element(&vals[k * elem as usize..(k + 1) * elem as usize]);
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normalized_components() {
        assert_eq!(to_f32(&[127], ComponentType::I8, true), 1.0);
        assert_eq!(to_f32(&[0x80], ComponentType::I8, true), -1.0);
        assert_eq!(to_f32(&[0x81], ComponentType::I8, true), -1.0);
        assert_eq!(to_f32(&[0x80], ComponentType::I8, false), -128.0);
        assert_eq!(to_f32(&[255], ComponentType::U8, true), 1.0);
        assert_eq!(to_f32(&[0xff, 0x7f], ComponentType::I16, true), 1.0);
        assert_eq!(to_f32(&[0x00, 0x80], ComponentType::I16, true), -1.0);
        assert_eq!(to_f32(&[0xff, 0xff], ComponentType::U16, true), 1.0);
        assert_eq!(to_f32(&[0xff, 0xff], ComponentType::U16, false), 65535.0);
        assert_eq!(to_f32(&1.5f32.to_le_bytes(), ComponentType::F32, false), 1.5);
        assert_eq!(to_u32(&[7, 1], ComponentType::U16), 263);
    }

    #[test]
    fn uses() {
        use ComponentType::*;
        assert!(Use::Float.accepts(F32, false) && !Use::Float.accepts(U16, true));
        assert!(Use::Normalized.accepts(U16, true) && !Use::Normalized.accepts(U16, false));
        assert!(Use::Quantized.accepts(I16, false) && !Use::Quantized.accepts(U32, false));
        assert!(Use::Index.accepts(U32, false) && !Use::Index.accepts(F32, false));
        assert!(Use::Joint.accepts(U8, false) && !Use::Joint.accepts(U32, false));
    }
}
