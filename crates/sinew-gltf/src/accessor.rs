//! Accessor validation and decoding, done by hand on raw bytes: every offset, stride, count and
//! component type is checked before a byte is read (the `gltf` crate's readers trust the file).

use gltf::json::Root;
use gltf::json::accessor::{ComponentType, Type};
use gltf::json::validation::Checked;

use crate::error::{ErrorKind, GltfError, Result, invalid};
use crate::import::Buffers;

/// The decoded-bytes budget of one load: every accessor decode is charged before it allocates.
pub(crate) struct Budget<'a> {
    pub used: &'a std::cell::Cell<u64>,
    pub limit: u64,
}

impl Budget<'_> {
    fn charge(&self, index: usize, bytes: u64) -> Result<()> {
        let used = self.used.get().saturating_add(bytes);
        if used > self.limit {
            return Err(GltfError::new(
                ErrorKind::Limit,
                format!("accessor {index}"),
                format!(
                    "resource limit: decoding {bytes} more bytes would bring the total to {used}, over the budget of {} decoded bytes",
                    self.limit
                ),
            ));
        }
        self.used.set(used);
        Ok(())
    }
}

/// What a caller accepts from an accessor: element types and (component type, normalized) pairs.
pub(crate) struct Want {
    pub types: &'static [Type],
    pub components: &'static [(ComponentType, bool)],
    /// For error messages, e.g. "POSITION".
    pub what: &'static str,
}

pub(crate) const F32: (ComponentType, bool) = (ComponentType::F32, false);
pub(crate) const U8N: (ComponentType, bool) = (ComponentType::U8, true);
pub(crate) const U16N: (ComponentType, bool) = (ComponentType::U16, true);
pub(crate) const I8N: (ComponentType, bool) = (ComponentType::I8, true);
pub(crate) const I16N: (ComponentType, bool) = (ComponentType::I16, true);
pub(crate) const U8: (ComponentType, bool) = (ComponentType::U8, false);
pub(crate) const U16: (ComponentType, bool) = (ComponentType::U16, false);
pub(crate) const U32: (ComponentType, bool) = (ComponentType::U32, false);

/// Decoded accessor contents.
pub(crate) struct Decoded<T> {
    /// `count * components` values, element-major.
    pub values: Vec<T>,
    /// Number of elements.
    pub count: usize,
    /// Components per element.
    #[allow(dead_code)]
    pub components: usize,
}

/// Reads a component as f32, applying the glTF normalisation rules.
fn component_f32(ct: ComponentType, normalized: bool, b: &[u8]) -> f32 {
    match ct {
        ComponentType::F32 => f32::from_le_bytes([b[0], b[1], b[2], b[3]]),
        ComponentType::U8 if normalized => b[0] as f32 / 255.0,
        ComponentType::I8 if normalized => (b[0] as i8 as f32 / 127.0).max(-1.0),
        ComponentType::U16 if normalized => u16::from_le_bytes([b[0], b[1]]) as f32 / 65535.0,
        ComponentType::I16 if normalized => {
            (i16::from_le_bytes([b[0], b[1]]) as f32 / 32767.0).max(-1.0)
        }
        _ => component_u32(ct, b) as f32,
    }
}

fn component_u32(ct: ComponentType, b: &[u8]) -> u32 {
    match ct {
        ComponentType::U8 => b[0] as u32,
        ComponentType::I8 => b[0] as i8 as u32,
        ComponentType::U16 => u16::from_le_bytes([b[0], b[1]]) as u32,
        ComponentType::I16 => i16::from_le_bytes([b[0], b[1]]) as u32,
        ComponentType::U32 => u32::from_le_bytes([b[0], b[1], b[2], b[3]]),
        ComponentType::F32 => f32::from_le_bytes([b[0], b[1], b[2], b[3]]) as u32,
    }
}

/// Byte layout of one element: offsets of each component inside the element, element size.
fn element_layout(ty: Type, ct: ComponentType) -> (Vec<usize>, usize) {
    let cs = ct.size();
    let (cols, rows) = match ty {
        Type::Mat2 => (2, 2),
        Type::Mat3 => (3, 3),
        Type::Mat4 => (4, 4),
        t => (1, t.multiplicity()),
    };
    // Matrix columns start on 4-byte boundaries (glTF 2.0 §3.6.2.4 data alignment).
    let col_stride = if cols > 1 {
        (rows * cs).div_ceil(4) * 4
    } else {
        rows * cs
    };
    let mut offs = Vec::with_capacity(cols * rows);
    for c in 0..cols {
        for r in 0..rows {
            offs.push(c * col_stride + r * cs);
        }
    }
    (offs, cols * col_stride)
}

/// Byte range of a buffer view, checked against the loaded buffer.
pub(crate) fn view_bytes<'a>(
    root: &Root,
    buffers: &'a Buffers<'_>,
    view: usize,
) -> Result<(&'a [u8], Option<usize>)> {
    let v = root
        .buffer_views
        .get(view)
        .ok_or_else(|| invalid("buffer view", view, "does not exist"))?;
    let buf = v.buffer.value();
    if buf >= root.buffers.len() {
        return Err(invalid(
            "buffer view",
            view,
            format!("buffer {buf} does not exist"),
        ));
    }
    let off = v.byte_offset.map_or(0, |o| o.0);
    let len = v.byte_length.0;
    let declared = root.buffers[buf].byte_length.0;
    if off.checked_add(len).is_none_or(|e| e > declared) {
        return Err(invalid(
            "buffer view",
            view,
            format!("offset {off} + length {len} exceeds buffer {buf} byteLength {declared}"),
        ));
    }
    let data = buffers.get(buf)?;
    let (off, len) = (off as usize, len as usize);
    let end = off
        .checked_add(len)
        .filter(|&e| e <= data.len())
        .ok_or_else(|| {
            invalid(
                "buffer view",
                view,
                format!(
                    "offset {off} + length {len} exceeds buffer {buf} length {}",
                    data.len()
                ),
            )
        })?;
    let stride = v.byte_stride.map(|s| s.0);
    if let Some(s) = stride
        && (!(4..=252).contains(&s) || s % 4 != 0)
    {
        return Err(invalid(
            "buffer view",
            view,
            format!("byteStride {s} is not a multiple of 4 in 4..=252"),
        ));
    }
    Ok((&data[off..end], stride))
}

/// Checks an accessor against `want` and returns (type, component type, normalized, count).
fn header(
    root: &Root,
    index: usize,
    want: &Want,
    max_bytes: u64,
) -> Result<(Type, ComponentType, bool, usize)> {
    let a = root
        .accessors
        .get(index)
        .ok_or_else(|| invalid("accessor", index, "does not exist"))?;
    let (Checked::Valid(ty), Checked::Valid(ct)) = (a.type_, a.component_type) else {
        return Err(invalid("accessor", index, "invalid type or componentType"));
    };
    let ct = ct.0;
    if !want.types.contains(&ty) {
        return Err(invalid(
            "accessor",
            index,
            format!(
                "{} must be one of {:?}, found {ty:?}",
                want.what, want.types
            ),
        ));
    }
    if !want.components.contains(&(ct, a.normalized)) {
        return Err(invalid(
            "accessor",
            index,
            format!(
                "{} does not allow componentType {ct:?} with normalized={}",
                want.what, a.normalized
            ),
        ));
    }
    let count = a.count.0 as usize;
    if count == 0 {
        return Err(invalid("accessor", index, "count is 0"));
    }
    let total = (count as u64)
        .saturating_mul(ty.multiplicity() as u64)
        .saturating_mul(4);
    if total > max_bytes {
        return Err(GltfError::new(
            ErrorKind::Limit,
            format!("accessor {index}"),
            format!("count {count} decodes to {total} bytes, over the limit of {max_bytes}"),
        ));
    }
    Ok((ty, ct, a.normalized, count))
}

/// Visits each (element, component, bytes) of the accessor's dense data and sparse substitution.
fn visit(
    root: &Root,
    buffers: &Buffers<'_>,
    index: usize,
    want: &Want,
    max_bytes: u64,
    mut put: impl FnMut(usize, &[u8]),
) -> Result<(usize, usize, ComponentType, bool)> {
    let (ty, ct, normalized, count) = header(root, index, want, max_bytes)?;
    let a = &root.accessors[index];
    let (offs, elem) = element_layout(ty, ct);
    let ncomp = offs.len();
    let cs = ct.size();
    let zero = [0u8; 4];
    if let Some(view) = a.buffer_view {
        let view = view.value();
        let (bytes, stride) = view_bytes(root, buffers, view)?;
        let stride = stride.unwrap_or(elem);
        if stride < elem {
            return Err(invalid(
                "accessor",
                index,
                format!(
                    "buffer view {view} byteStride {stride} is smaller than the element size {elem}"
                ),
            ));
        }
        let off = a.byte_offset.map_or(0, |o| o.0) as usize;
        let need = (count - 1)
            .checked_mul(stride)
            .and_then(|x| x.checked_add(off))
            .and_then(|x| x.checked_add(elem));
        if need.is_none_or(|n| n > bytes.len()) {
            return Err(invalid(
                "accessor",
                index,
                format!(
                    "count {count} (offset {off}, stride {stride}, element {elem} bytes) exceeds buffer view {view} length {}",
                    bytes.len()
                ),
            ));
        }
        for e in 0..count {
            let base = off + e * stride;
            for (c, &o) in offs.iter().enumerate() {
                put(e * ncomp + c, &bytes[base + o..base + o + cs]);
            }
        }
    } else {
        if a.byte_offset.is_some_and(|o| o.0 != 0) {
            return Err(invalid(
                "accessor",
                index,
                "byteOffset without a bufferView",
            ));
        }
        if a.sparse.is_none() {
            tracing::debug!(
                accessor = index,
                "accessor without bufferView or sparse: zeros"
            );
        }
        for i in 0..count * ncomp {
            put(i, &zero[..cs]);
        }
    }
    if let Some(sp) = &a.sparse {
        let n = sp.count.0 as usize;
        if n == 0 || n > count {
            return Err(invalid(
                "accessor",
                index,
                format!("sparse count {n} must be in 1..={count}"),
            ));
        }
        let ict = match sp.indices.component_type {
            Checked::Valid(c) => c.0,
            Checked::Invalid => {
                return Err(invalid(
                    "accessor",
                    index,
                    "sparse indices componentType invalid",
                ));
            }
        };
        if !matches!(
            ict,
            ComponentType::U8 | ComponentType::U16 | ComponentType::U32
        ) {
            return Err(invalid(
                "accessor",
                index,
                format!("sparse indices componentType {ict:?}"),
            ));
        }
        let iv = sp.indices.buffer_view.value();
        let (ib, _) = view_bytes(root, buffers, iv)?;
        let ioff = sp.indices.byte_offset.0 as usize;
        let isz = ict.size();
        if ioff.checked_add(n * isz).is_none_or(|e| e > ib.len()) {
            return Err(invalid(
                "accessor",
                index,
                format!(
                    "sparse indices ({n} x {isz} bytes at {ioff}) exceed buffer view {iv} length {}",
                    ib.len()
                ),
            ));
        }
        let vv = sp.values.buffer_view.value();
        let (vb, _) = view_bytes(root, buffers, vv)?;
        let voff = sp.values.byte_offset.0 as usize;
        if voff.checked_add(n * elem).is_none_or(|e| e > vb.len()) {
            return Err(invalid(
                "accessor",
                index,
                format!(
                    "sparse values ({n} x {elem} bytes at {voff}) exceed buffer view {vv} length {}",
                    vb.len()
                ),
            ));
        }
        let mut prev: Option<usize> = None;
        for k in 0..n {
            let at = ioff + k * isz;
            let target = component_u32(ict, &ib[at..at + isz]) as usize;
            if target >= count {
                return Err(invalid(
                    "accessor",
                    index,
                    format!("sparse index {k} = {target} out of range (count {count})"),
                ));
            }
            if prev.is_some_and(|p| target <= p) {
                return Err(invalid(
                    "accessor",
                    index,
                    format!("sparse indices not strictly increasing at {k}"),
                ));
            }
            prev = Some(target);
            let base = voff + k * elem;
            for (c, &o) in offs.iter().enumerate() {
                put(target * ncomp + c, &vb[base + o..base + o + cs]);
            }
        }
    }
    Ok((count, ncomp, ct, normalized))
}

/// Decodes an accessor into f32 (normalised integers mapped per the spec), rejecting non-finite
/// values.
pub(crate) fn read_f32(
    root: &Root,
    buffers: &Buffers<'_>,
    index: usize,
    want: &Want,
    max_bytes: u64,
    budget: &Budget<'_>,
) -> Result<Decoded<f32>> {
    let (ty, ct, normalized, count) = header(root, index, want, max_bytes)?;
    budget.charge(index, (count * ty.multiplicity() * 4) as u64)?;
    let mut values = vec![0f32; count * ty.multiplicity()];
    let (count, components, _, _) = visit(root, buffers, index, want, max_bytes, |i, b| {
        if let Some(v) = values.get_mut(i) {
            *v = component_f32(ct, normalized, b);
        }
    })?;
    if let Some(bad) = values.iter().position(|v| !v.is_finite()) {
        return Err(invalid(
            "accessor",
            index,
            format!(
                "{} element {} component {} is not finite ({})",
                want.what,
                bad / components,
                bad % components,
                values[bad]
            ),
        ));
    }
    Ok(Decoded {
        values,
        count,
        components,
    })
}

/// Decodes an integer accessor (indices, joints) into u32.
pub(crate) fn read_u32(
    root: &Root,
    buffers: &Buffers<'_>,
    index: usize,
    want: &Want,
    max_bytes: u64,
    budget: &Budget<'_>,
) -> Result<Decoded<u32>> {
    let (ty, ct, _, count) = header(root, index, want, max_bytes)?;
    budget.charge(index, (count * ty.multiplicity() * 4) as u64)?;
    let mut values = vec![0u32; count * ty.multiplicity()];
    let (count, components, _, _) = visit(root, buffers, index, want, max_bytes, |i, b| {
        if let Some(v) = values.get_mut(i) {
            *v = component_u32(ct, b);
        }
    })?;
    Ok(Decoded {
        values,
        count,
        components,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normalisation_follows_the_spec() {
        assert_eq!(component_f32(ComponentType::U8, true, &[255]), 1.0);
        assert_eq!(component_f32(ComponentType::I8, true, &[0x80]), -1.0);
        assert_eq!(component_f32(ComponentType::I8, true, &[127]), 1.0);
        assert_eq!(
            component_f32(ComponentType::I16, true, &(-32768i16).to_le_bytes()),
            -1.0
        );
        assert_eq!(component_f32(ComponentType::U16, true, &[0xff, 0xff]), 1.0);
        assert_eq!(component_f32(ComponentType::U8, false, &[7]), 7.0);
    }

    #[test]
    fn matrix_columns_are_padded() {
        let (offs, size) = element_layout(Type::Mat3, ComponentType::U8);
        assert_eq!(size, 12);
        assert_eq!(&offs[..4], &[0, 1, 2, 4]);
        let (_, size) = element_layout(Type::Mat4, ComponentType::F32);
        assert_eq!(size, 64);
    }
}
