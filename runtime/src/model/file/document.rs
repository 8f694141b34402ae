//! The glTF document of a GLB file: the subset of glTF 2.0 the model reader needs, and typed,
//! bounds-checked accessor readers whose errors name the file, the accessor and the problem.

use std::collections::BTreeMap;

use glam::{Mat4, Vec3};
use serde::Deserialize;

use super::gl::{BYTE, FLOAT, SHORT, UNSIGNED_BYTE, UNSIGNED_INT, UNSIGNED_SHORT};
use super::glb;
use super::schema::{self, Extras};
use crate::error::{Error, Result};

// The subset of glTF 2.0 this reader needs; unknown fields are ignored, as glTF asks.

#[derive(Deserialize)]
pub(crate) struct Document {
    pub asset: Asset,
    #[serde(default)]
    pub nodes: Vec<Node>,
    #[serde(default)]
    pub meshes: Vec<GMesh>,
    #[serde(default)]
    pub accessors: Vec<Accessor>,
    #[serde(default, rename = "bufferViews")]
    pub buffer_views: Vec<BufferView>,
    #[serde(default)]
    pub buffers: Vec<Buffer>,
    #[serde(default)]
    pub skins: Vec<Skin>,
}

#[derive(Deserialize)]
pub(crate) struct Asset {
    pub version: String,
    #[serde(default)]
    pub extras: Option<serde_json::Value>,
}

#[derive(Deserialize)]
#[cfg_attr(not(test), allow(dead_code))] // the transforms are read by the glTF-semantics test
pub(crate) struct Node {
    #[serde(default)]
    pub mesh: Option<usize>,
    #[serde(default)]
    pub skin: Option<usize>,
    #[serde(default)]
    pub children: Vec<usize>,
    #[serde(default)]
    pub translation: Option<[f32; 3]>,
    #[serde(default)]
    pub rotation: Option<[f32; 4]>,
    #[serde(default)]
    pub scale: Option<[f32; 3]>,
    #[serde(default)]
    pub matrix: Option<[f32; 16]>,
}

#[cfg_attr(not(test), allow(dead_code))]
impl Node {
    /// The node's local matrix (TRS or `matrix`).
    pub fn local(&self) -> Mat4 {
        if let Some(m) = self.matrix {
            return Mat4::from_cols_array(&m);
        }
        let t = Vec3::from(self.translation.unwrap_or([0.0; 3]));
        let r = glam::Quat::from_array(self.rotation.unwrap_or([0.0, 0.0, 0.0, 1.0]));
        let s = Vec3::from(self.scale.unwrap_or([1.0; 3]));
        Mat4::from_scale_rotation_translation(s, r, t)
    }
}

#[derive(Deserialize)]
pub(crate) struct GMesh {
    #[serde(default)]
    pub primitives: Vec<Primitive>,
}

#[derive(Deserialize)]
pub(crate) struct Primitive {
    pub attributes: BTreeMap<String, usize>,
    #[serde(default)]
    pub indices: Option<usize>,
    #[serde(default)]
    pub mode: Option<u32>,
    #[serde(default)]
    pub targets: Vec<BTreeMap<String, usize>>,
}

impl Primitive {
    /// The primitive's skin attribute sets, in order: (n, `JOINTS_n` accessor, `WEIGHTS_n`
    /// accessor), up to the first set that lacks either.
    pub fn skin_sets(&self) -> impl Iterator<Item = (usize, usize, usize)> + '_ {
        (0..).map_while(|set| {
            let ja = self.attributes.get(&format!("JOINTS_{set}"))?;
            let wa = self.attributes.get(&format!("WEIGHTS_{set}"))?;
            Some((set, *ja, *wa))
        })
    }
}

#[derive(Deserialize)]
pub(crate) struct Accessor {
    #[serde(default, rename = "bufferView")]
    pub buffer_view: Option<usize>,
    #[serde(default, rename = "byteOffset")]
    pub byte_offset: usize,
    #[serde(rename = "componentType")]
    pub component_type: u32,
    #[serde(default)]
    pub normalized: bool,
    pub count: usize,
    #[serde(rename = "type")]
    pub kind: String,
    #[serde(default)]
    pub sparse: Option<Sparse>,
}

#[derive(Deserialize)]
pub(crate) struct Sparse {
    pub count: usize,
    pub indices: SparseIndices,
    pub values: SparseValues,
}

#[derive(Deserialize)]
pub(crate) struct SparseIndices {
    #[serde(rename = "bufferView")]
    pub buffer_view: usize,
    #[serde(default, rename = "byteOffset")]
    pub byte_offset: usize,
    #[serde(rename = "componentType")]
    pub component_type: u32,
}

#[derive(Deserialize)]
pub(crate) struct SparseValues {
    #[serde(rename = "bufferView")]
    pub buffer_view: usize,
    #[serde(default, rename = "byteOffset")]
    pub byte_offset: usize,
}

#[derive(Deserialize)]
pub(crate) struct BufferView {
    pub buffer: usize,
    #[serde(default, rename = "byteOffset")]
    pub byte_offset: usize,
    #[serde(rename = "byteLength")]
    pub byte_length: usize,
    #[serde(default, rename = "byteStride")]
    pub byte_stride: Option<usize>,
}

#[derive(Deserialize)]
pub(crate) struct Buffer {
    #[serde(default)]
    pub uri: Option<String>,
}

#[derive(Deserialize)]
#[cfg_attr(not(test), allow(dead_code))]
pub(crate) struct Skin {
    #[serde(default, rename = "inverseBindMatrices")]
    pub inverse_bind_matrices: Option<usize>,
    pub joints: Vec<usize>,
}

/// A parsed GLB: the glTF document and the BIN chunk, with typed accessor readers.
pub(crate) struct Glb<'a> {
    pub doc: Document,
    pub bin: &'a [u8],
    pub file: String,
}

/// The most values an accessor without data may declare (64 Mi), so that garbage cannot
/// allocate gigabytes.
const MAX_VALUES: usize = 1 << 26;

fn components(kind: &str) -> Option<usize> {
    Some(match kind {
        "SCALAR" => 1,
        "VEC2" => 2,
        "VEC3" => 3,
        "VEC4" => 4,
        "MAT2" => 4,
        "MAT3" => 9,
        "MAT4" => 16,
        _ => return None,
    })
}

fn component_size(ct: u32) -> Option<usize> {
    Some(match ct {
        BYTE | UNSIGNED_BYTE => 1,
        SHORT | UNSIGNED_SHORT => 2,
        UNSIGNED_INT | FLOAT => 4,
        _ => return None,
    })
}

impl<'a> Glb<'a> {
    /// Parses the container and the JSON document.
    pub fn parse(bytes: &'a [u8], file: &str) -> Result<Self> {
        let (json, bin) = glb::unpack(bytes).map_err(|m| Error::parse(file, m))?;
        let doc: Document = serde_json::from_str(json).map_err(|e| {
            Error::parse(
                file,
                format!("JSON chunk, line {} column {}: {}", e.line(), e.column(), e),
            )
        })?;
        if !doc.asset.version.starts_with("2.") {
            return Err(Error::parse(
                file,
                format!(
                    "asset.version is `{}`, only glTF 2.x is supported",
                    doc.asset.version
                ),
            ));
        }
        if let Some(uri) = doc.buffers.iter().find_map(|b| b.uri.as_ref()) {
            let shown: String = uri.chars().take(60).collect();
            return Err(Error::parse(
                file,
                format!(
                    "buffers: external buffer `{shown}` is not supported; only the GLB BIN chunk"
                ),
            ));
        }
        Ok(Glb {
            doc,
            bin,
            file: file.to_string(),
        })
    }

    pub fn err(&self, message: String) -> Error {
        Error::parse(&self.file, message)
    }

    /// Bytes of buffer view `v`, checked against the BIN chunk.
    fn view_bytes(&self, v: usize, what: &str) -> Result<(&'a [u8], Option<usize>)> {
        let view = self.doc.buffer_views.get(v).ok_or_else(|| {
            self.err(format!(
                "{what}: bufferView {v} does not exist ({} views)",
                self.doc.buffer_views.len()
            ))
        })?;
        if view.buffer != 0 {
            return Err(self.err(format!(
                "{what}: bufferView {v} uses buffer {}, only buffer 0 (the BIN chunk) exists",
                view.buffer
            )));
        }
        let end = view.byte_offset.checked_add(view.byte_length);
        match end {
            Some(end) if end <= self.bin.len() => {
                Ok((&self.bin[view.byte_offset..end], view.byte_stride))
            }
            _ => Err(self.err(format!(
                "{what}: bufferView {v} spans bytes {}..{} but the BIN chunk has {} bytes (truncated?)",
                view.byte_offset,
                view.byte_offset.saturating_add(view.byte_length),
                self.bin.len()
            ))),
        }
    }

    /// Reads accessor `a` as f32 values, `n` components per element, converting normalized
    /// integers. Applies sparse substitution.
    pub fn read_f32(&self, a: usize, kind: &str, what: &str) -> Result<Vec<f32>> {
        let acc = self.accessor(a, kind, what)?;
        let n = components(kind).unwrap_or(1);
        let what = format!("{what} (accessor {a})");
        let total = acc
            .count
            .checked_mul(n)
            .filter(|&t| t <= MAX_VALUES)
            .ok_or_else(|| self.err(format!("{what}: count {} is too large", acc.count)))?;
        let convert = |bytes: &[u8], ct: u32| -> f32 {
            match ct {
                FLOAT => f32::from_le_bytes([bytes[0], bytes[1], bytes[2], bytes[3]]),
                UNSIGNED_BYTE => bytes[0] as f32 / 255.0,
                UNSIGNED_SHORT => u16::from_le_bytes([bytes[0], bytes[1]]) as f32 / 65535.0,
                _ => f32::NAN,
            }
        };
        let ct = acc.component_type;
        if !(ct == FLOAT || (acc.normalized && (ct == UNSIGNED_BYTE || ct == UNSIGNED_SHORT))) {
            return Err(self.err(format!(
                "{what}: componentType {ct}{}, expected FLOAT (5126) or normalized unsigned byte/short",
                if acc.normalized { " (normalized)" } else { "" }
            )));
        }
        let dense = match acc.buffer_view {
            Some(v) => Some(self.elements(v, acc.byte_offset, acc.count, n, ct, &what)?),
            None => None,
        };
        let mut out = vec![0f32; total];
        if let Some(elems) = dense {
            let cs = component_size(ct).unwrap_or(4);
            for (i, e) in elems.enumerate() {
                for c in 0..n {
                    out[i * n + c] = convert(&e[c * cs..], ct);
                }
            }
        }
        if let Some(sp) = &acc.sparse {
            let idx = self.sparse_indices(sp, acc.count, &what)?;
            let vals = self.elements(
                sp.values.buffer_view,
                sp.values.byte_offset,
                sp.count,
                n,
                ct,
                &format!("{what} sparse values"),
            )?;
            let cs = component_size(ct).unwrap_or(4);
            for (&i, e) in idx.iter().zip(vals) {
                for c in 0..n {
                    out[i as usize * n + c] = convert(&e[c * cs..], ct);
                }
            }
        }
        if out.iter().any(|x| !x.is_finite()) {
            return Err(self.err(format!("{what}: contains a non-finite number")));
        }
        Ok(out)
    }

    /// The sparse indices of an accessor (validated ascending and in range).
    pub fn sparse_indices(&self, sp: &Sparse, count: usize, what: &str) -> Result<Vec<u32>> {
        let ct = sp.indices.component_type;
        if !matches!(ct, UNSIGNED_BYTE | UNSIGNED_SHORT | UNSIGNED_INT) {
            return Err(self.err(format!(
                "{what}: sparse indices componentType {ct} is not an unsigned integer type"
            )));
        }
        let elems = self.elements(
            sp.indices.buffer_view,
            sp.indices.byte_offset,
            sp.count,
            1,
            ct,
            &format!("{what} sparse indices"),
        )?;
        let idx: Vec<u32> = elems.map(|e| read_uint(e, ct)).collect();
        for (k, w) in idx.windows(2).enumerate() {
            if w[0] >= w[1] {
                return Err(self.err(format!(
                    "{what}: sparse indices are not strictly ascending at entry {}",
                    k + 1
                )));
            }
        }
        if let Some(&last) = idx.last() {
            if last as usize >= count {
                return Err(self.err(format!(
                    "{what}: sparse index {last} is out of range (count {count})"
                )));
            }
        }
        Ok(idx)
    }

    /// Reads accessor `a` as unsigned integers (indices, joints).
    pub fn read_uint(&self, a: usize, kind: &str, what: &str) -> Result<Vec<u32>> {
        let acc = self.accessor(a, kind, what)?;
        let what = format!("{what} (accessor {a})");
        let n = components(kind).unwrap_or(1);
        let ct = acc.component_type;
        if !matches!(ct, UNSIGNED_BYTE | UNSIGNED_SHORT | UNSIGNED_INT) || acc.normalized {
            return Err(self.err(format!(
                "{what}: componentType {ct}, expected an unsigned integer type"
            )));
        }
        if acc.sparse.is_some() {
            return Err(self.err(format!(
                "{what}: sparse integer accessors are not supported"
            )));
        }
        let Some(v) = acc.buffer_view else {
            let total = acc.count.saturating_mul(n);
            if total > MAX_VALUES {
                return Err(self.err(format!("{what}: count {} is too large", acc.count)));
            }
            return Ok(vec![0; total]);
        };
        let cs = component_size(ct).unwrap_or(4);
        let elems = self.elements(v, acc.byte_offset, acc.count, n, ct, &what)?;
        let mut out = Vec::with_capacity(acc.count * n);
        for e in elems {
            for c in 0..n {
                out.push(read_uint(&e[c * cs..], ct));
            }
        }
        Ok(out)
    }

    pub fn accessor(&self, a: usize, kind: &str, what: &str) -> Result<&Accessor> {
        let acc = self.doc.accessors.get(a).ok_or_else(|| {
            self.err(format!(
                "{what}: accessor {a} does not exist ({} accessors)",
                self.doc.accessors.len()
            ))
        })?;
        if acc.kind != kind {
            return Err(self.err(format!(
                "{what} (accessor {a}): type `{}`, expected `{kind}`",
                acc.kind
            )));
        }
        Ok(acc)
    }

    /// Iterates the elements (`n` components of type `ct`) of a strided range of a view.
    fn elements(
        &self,
        view: usize,
        offset: usize,
        count: usize,
        n: usize,
        ct: u32,
        what: &str,
    ) -> Result<impl Iterator<Item = &'a [u8]> + 'a> {
        let cs = component_size(ct)
            .ok_or_else(|| self.err(format!("{what}: unknown componentType {ct}")))?;
        let elem = cs * n;
        let (bytes, stride) = self.view_bytes(view, what)?;
        let stride = stride.unwrap_or(elem);
        if stride < elem {
            return Err(self.err(format!(
                "{what}: byteStride {stride} is smaller than an element ({elem} bytes)"
            )));
        }
        let needed = if count == 0 {
            Some(0)
        } else {
            (count - 1)
                .checked_mul(stride)
                .and_then(|x| x.checked_add(elem))
                .and_then(|x| x.checked_add(offset))
        };
        match needed {
            Some(need) if need <= bytes.len() => {}
            _ => {
                return Err(self.err(format!(
                    "{what}: {count} elements of {elem} bytes from byte {offset} do not fit in bufferView {view} ({} bytes)",
                    bytes.len()
                )))
            }
        }
        Ok((0..count).map(move |i| &bytes[offset + i * stride..offset + i * stride + elem]))
    }

    /// The talkinghead extras object.
    pub fn extras(&self) -> Result<Extras> {
        let value = self
            .doc
            .asset
            .extras
            .as_ref()
            .and_then(|e| e.get("talkinghead"))
            .ok_or_else(|| {
                self.err("asset.extras.talkinghead is missing: not a talkinghead model file (import other glTF heads with `model import`)".into())
            })?;
        let version = value.get("version").and_then(|v| v.as_u64());
        if version != Some(schema::VERSION as u64) {
            return Err(self.err(format!(
                "asset.extras.talkinghead.version is {}, this runtime reads version {}",
                version.map_or("missing".to_string(), |v| v.to_string()),
                schema::VERSION
            )));
        }
        let extras = Extras::deserialize(value)
            .map_err(|e| self.err(format!("asset.extras.talkinghead: {e}")))?;
        if extras.schema != schema::SCHEMA {
            return Err(self.err(format!(
                "asset.extras.talkinghead.schema is `{}`, expected `{}`",
                extras.schema,
                schema::SCHEMA
            )));
        }
        Ok(extras)
    }
}

fn read_uint(e: &[u8], ct: u32) -> u32 {
    match ct {
        UNSIGNED_BYTE => e[0] as u32,
        UNSIGNED_SHORT => u16::from_le_bytes([e[0], e[1]]) as u32,
        _ => u32::from_le_bytes([e[0], e[1], e[2], e[3]]),
    }
}
