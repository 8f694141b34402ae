//! glTF accessors read by our own bounded reader: every offset, stride and count is checked
//! against its buffer view and buffer before anything is allocated, so that a file declaring
//! more data than it holds is an error naming the accessor, not a panic or a huge allocation.
//! Reads floats (`FLOAT`, and normalised or plain integers converted as glTF defines) and
//! unsigned integers (indices, joints), dense or sparse.

use gltf::accessor::{DataType, Dimensions};
use gltf::Accessor;

fn components(d: Dimensions) -> usize {
    match d {
        Dimensions::Scalar => 1,
        Dimensions::Vec2 => 2,
        Dimensions::Vec3 => 3,
        Dimensions::Vec4 => 4,
        Dimensions::Mat2 => 4,
        Dimensions::Mat3 => 9,
        Dimensions::Mat4 => 16,
    }
}

fn size_of(t: DataType) -> usize {
    match t {
        DataType::I8 | DataType::U8 => 1,
        DataType::I16 | DataType::U16 => 2,
        DataType::U32 | DataType::F32 => 4,
    }
}

/// One component at `b` as f32 (normalised integers to [0, 1] or [−1, 1]).
fn component(t: DataType, normalized: bool, b: &[u8]) -> f32 {
    match (t, normalized) {
        (DataType::F32, _) => f32::from_le_bytes([b[0], b[1], b[2], b[3]]),
        (DataType::U8, true) => b[0] as f32 / 255.0,
        (DataType::I8, true) => (b[0] as i8 as f32 / 127.0).max(-1.0),
        (DataType::U16, true) => u16::from_le_bytes([b[0], b[1]]) as f32 / 65535.0,
        (DataType::I16, true) => (i16::from_le_bytes([b[0], b[1]]) as f32 / 32767.0).max(-1.0),
        (DataType::U8, false) => b[0] as f32,
        (DataType::I8, false) => b[0] as i8 as f32,
        (DataType::U16, false) => u16::from_le_bytes([b[0], b[1]]) as f32,
        (DataType::I16, false) => i16::from_le_bytes([b[0], b[1]]) as f32,
        (DataType::U32, _) => u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f32,
    }
}

fn uint(t: DataType, b: &[u8]) -> Option<u32> {
    match t {
        DataType::U8 => Some(b[0] as u32),
        DataType::U16 => Some(u16::from_le_bytes([b[0], b[1]]) as u32),
        DataType::U32 => Some(u32::from_le_bytes([b[0], b[1], b[2], b[3]])),
        _ => None,
    }
}

/// The bytes of `count` elements of `elem` bytes at `offset` into `view`, `stride` apart.
fn elements<'b>(
    view: &gltf::buffer::View<'_>,
    offset: usize,
    count: usize,
    elem: usize,
    buffers: &'b [Vec<u8>],
    place: &str,
) -> Result<(&'b [u8], usize), String> {
    let buffer = buffers
        .get(view.buffer().index())
        .ok_or_else(|| format!("{place}: buffer {} is missing", view.buffer().index()))?;
    let stride = view.stride().unwrap_or(elem);
    if stride < elem {
        return Err(format!(
            "{place}: bufferViews[{}].byteStride {stride} is less than the element's {elem} bytes",
            view.index()
        ));
    }
    let vend = view
        .offset()
        .checked_add(view.length())
        .filter(|&e| e <= buffer.len())
        .ok_or_else(|| {
            format!(
                "{place}: bufferViews[{}] (bytes {}..+{}) goes past the end of buffer {} ({} bytes)",
                view.index(),
                view.offset(),
                view.length(),
                view.buffer().index(),
                buffer.len()
            )
        })?;
    let data = &buffer[view.offset()..vend];
    if count == 0 {
        return Ok((&data[..0], stride));
    }
    let need = (count - 1)
        .checked_mul(stride)
        .and_then(|n| n.checked_add(elem))
        .and_then(|n| n.checked_add(offset))
        .filter(|&n| n <= data.len())
        .ok_or_else(|| {
            format!(
                "{place}: {count} elements of {elem} bytes, {stride} apart from byte {offset}, do not fit in bufferViews[{}] ({} bytes)",
                view.index(),
                data.len()
            )
        })?;
    Ok((&data[offset..need], stride))
}

/// Reads accessor `a` as `count × n` floats, checking that it has `n` components per element.
pub(super) fn read_floats(
    a: &Accessor<'_>,
    n: usize,
    buffers: &[Vec<u8>],
    place: &str,
) -> Result<Vec<f32>, String> {
    let place = format!("{place} (accessors[{}])", a.index());
    let comps = components(a.dimensions());
    if comps != n {
        return Err(format!(
            "{place}: {:?} elements, expected {n} components",
            a.dimensions()
        ));
    }
    let t = a.data_type();
    let csize = size_of(t);
    let elem = csize * n;
    let count = a.count();
    let mut out = match a.view() {
        Some(view) => {
            let (data, stride) = elements(&view, a.offset(), count, elem, buffers, &place)?;
            let mut out = Vec::with_capacity(count * n);
            for e in 0..count {
                let at = e * stride;
                for c in 0..n {
                    out.push(component(t, a.normalized(), &data[at + c * csize..]));
                }
            }
            out
        }
        None => {
            // Without a view the base is zeros; a sparse accessor must say what moves.
            if a.sparse().is_none() {
                return Err(format!("{place}: no bufferView and no sparse values"));
            }
            // Bounded: zeros for `count` elements only when the sparse part is in range,
            // checked below before writing; the allocation is bounded by the file size times
            // the ratio of count to sparse count, so cap it explicitly.
            if count > crate::model::import::avatar::MAX_ELEMENTS {
                return Err(format!(
                    "{place}: count {count} is more than the {} elements an accessor may have",
                    crate::model::import::avatar::MAX_ELEMENTS
                ));
            }
            vec![0.0; count * n]
        }
    };
    if let Some(sparse) = a.sparse() {
        let k = sparse.count();
        if k > count {
            return Err(format!(
                "{place}: sparse count {k} is more than the accessor's {count}"
            ));
        }
        let iv = sparse.indices();
        let it = match iv.index_type() {
            gltf::accessor::sparse::IndexType::U8 => DataType::U8,
            gltf::accessor::sparse::IndexType::U16 => DataType::U16,
            gltf::accessor::sparse::IndexType::U32 => DataType::U32,
        };
        let (idx, istride) = elements(
            &iv.view(),
            iv.offset(),
            k,
            size_of(it),
            buffers,
            &format!("{place} sparse indices"),
        )?;
        let vv = sparse.values();
        let (vals, vstride) = elements(
            &vv.view(),
            vv.offset(),
            k,
            elem,
            buffers,
            &format!("{place} sparse values"),
        )?;
        for s in 0..k {
            let i = uint(it, &idx[s * istride..]).unwrap_or(u32::MAX) as usize;
            if i >= count {
                return Err(format!(
                    "{place}: sparse index {s} is {i}, past the accessor's {count} elements"
                ));
            }
            for c in 0..n {
                out[i * n + c] = component(t, a.normalized(), &vals[s * vstride + c * csize..]);
            }
        }
    }
    Ok(out)
}

/// Reads a scalar or vector accessor of unsigned integers (indices, joints) as `count × n`.
pub(super) fn read_uints(
    a: &Accessor<'_>,
    n: usize,
    buffers: &[Vec<u8>],
    place: &str,
) -> Result<Vec<u32>, String> {
    let place = format!("{place} (accessors[{}])", a.index());
    let t = a.data_type();
    if !matches!(t, DataType::U8 | DataType::U16 | DataType::U32) {
        return Err(format!(
            "{place}: {t:?} components, expected unsigned integers"
        ));
    }
    if components(a.dimensions()) != n {
        return Err(format!(
            "{place}: {:?} elements, expected {n} components",
            a.dimensions()
        ));
    }
    if a.sparse().is_some() {
        return Err(format!(
            "{place}: sparse integer accessors are not supported"
        ));
    }
    let view = a.view().ok_or_else(|| format!("{place}: no bufferView"))?;
    let csize = size_of(t);
    let (data, stride) = elements(&view, a.offset(), a.count(), csize * n, buffers, &place)?;
    let mut out = Vec::with_capacity(a.count() * n);
    for e in 0..a.count() {
        for c in 0..n {
            out.push(uint(t, &data[e * stride + c * csize..]).unwrap_or(0));
        }
    }
    Ok(out)
}
