//! The buffers of a glTF file: the GLB's BIN chunk, `data:` URIs and files beside a `.gltf`.

use std::path::Path;

use base64::Engine as _;

use crate::error::{Error, Result};

/// Buffer data by index: the GLB's BIN chunk, `data:` URIs, or files beside the `.gltf`.
pub(in crate::model::import) fn load_buffers(
    doc: &gltf::Document,
    bin: Option<&[u8]>,
    dir: Option<&Path>,
    source: &str,
) -> Result<Vec<Vec<u8>>> {
    let mut out = Vec::new();
    for b in doc.buffers() {
        let place = format!("buffers[{}]", b.index());
        let data = match b.source() {
            gltf::buffer::Source::Bin => bin
                .ok_or_else(|| {
                    Error::parse(
                        source,
                        format!("{place}: refers to the GLB's BIN chunk, which the file lacks"),
                    )
                })?
                .to_vec(),
            gltf::buffer::Source::Uri(uri) => read_uri(uri, dir, source, &place)?,
        };
        if data.len() < b.length() {
            return Err(Error::parse(
                source,
                format!(
                    "{place}: declares {} bytes but holds {} (truncated)",
                    b.length(),
                    data.len()
                ),
            ));
        }
        out.push(data);
    }
    Ok(out)
}

/// The bytes of a `data:` URI or of a file relative to `dir`.
pub(super) fn read_uri(
    uri: &str,
    dir: Option<&Path>,
    source: &str,
    place: &str,
) -> Result<Vec<u8>> {
    if let Some(rest) = uri.strip_prefix("data:") {
        let (_, payload) = rest.split_once(";base64,").ok_or_else(|| {
            Error::parse(source, format!("{place}: a data: URI that is not base64"))
        })?;
        return base64::engine::general_purpose::STANDARD
            .decode(payload)
            .map_err(|e| Error::parse(source, format!("{place}: data: URI: {e}")));
    }
    if uri.contains("://") {
        return Err(Error::parse(
            source,
            format!("{place}: URI `{uri}` is not a file beside the glTF (no network access)"),
        ));
    }
    let dir = dir.ok_or_else(|| {
        Error::parse(
            source,
            format!("{place}: refers to the file `{uri}` but the glTF was not read from a folder"),
        )
    })?;
    let name = percent_decode(uri);
    crate::limits::read_binary_file(&dir.join(name))
}

fn percent_decode(s: &str) -> String {
    let b = s.as_bytes();
    let hex = |c: u8| (c as char).to_digit(16);
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'%' && i + 2 < b.len() {
            if let (Some(h), Some(l)) = (hex(b[i + 1]), hex(b[i + 2])) {
                out.push((h * 16 + l) as u8);
                i += 3;
                continue;
            }
        }
        out.push(b[i]);
        i += 1;
    }
    String::from_utf8_lossy(&out).into_owned()
}
