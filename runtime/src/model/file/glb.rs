//! The GLB container: a 12-byte header and a JSON chunk, optionally followed by a BIN chunk.

const MAGIC: u32 = 0x4654_6C67; // "glTF"
const CHUNK_JSON: u32 = 0x4E4F_534A; // "JSON"
const CHUNK_BIN: u32 = 0x004E_4942; // "BIN\0"

/// Packs a JSON document and a binary buffer into GLB bytes (chunks padded to 4 bytes).
pub(crate) fn pack(json: &[u8], bin: &[u8]) -> Vec<u8> {
    let pad = |n: usize| (4 - n % 4) % 4;
    let json_len = json.len() + pad(json.len());
    let bin_len = bin.len() + pad(bin.len());
    let total = 12 + 8 + json_len + if bin.is_empty() { 0 } else { 8 + bin_len };
    let mut out = Vec::with_capacity(total);
    let u32le = |out: &mut Vec<u8>, v: usize| out.extend_from_slice(&(v as u32).to_le_bytes());
    u32le(&mut out, MAGIC as usize);
    u32le(&mut out, 2);
    u32le(&mut out, total);
    u32le(&mut out, json_len);
    u32le(&mut out, CHUNK_JSON as usize);
    out.extend_from_slice(json);
    out.resize(out.len() + pad(json.len()), b' ');
    if !bin.is_empty() {
        u32le(&mut out, bin_len);
        u32le(&mut out, CHUNK_BIN as usize);
        out.extend_from_slice(bin);
        out.resize(out.len() + pad(bin.len()), 0);
    }
    out
}

/// Splits GLB bytes into the JSON text and the BIN chunk (empty when absent). Errors say which
/// part of the container is wrong, with byte offsets.
pub(crate) fn unpack(bytes: &[u8]) -> Result<(&str, &[u8]), String> {
    let word = |at: usize| -> Option<u32> {
        bytes
            .get(at..at + 4)
            .map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    };
    if bytes.len() < 12 {
        return Err(format!(
            "GLB header: the file has {} bytes, a GLB header needs 12 (truncated or not a .glb file)",
            bytes.len()
        ));
    }
    let magic = word(0).unwrap_or(0);
    if magic != MAGIC {
        return Err(format!(
            "GLB header: bytes 0..4 are {:02x?}, not the magic `glTF` (not a .glb file)",
            &bytes[..4]
        ));
    }
    let version = word(4).unwrap_or(0);
    if version != 2 {
        return Err(format!(
            "GLB header: container version {version}, only version 2 is supported"
        ));
    }
    let declared = word(8).unwrap_or(0) as usize;
    if declared != bytes.len() {
        return Err(format!(
            "GLB header: declares {declared} bytes but the file has {}{}",
            bytes.len(),
            if declared > bytes.len() {
                " (truncated)"
            } else {
                ""
            }
        ));
    }
    let mut at = 12usize;
    let mut json: Option<&str> = None;
    let mut bin: &[u8] = &[];
    let mut index = 0;
    while at < bytes.len() {
        let (Some(len), Some(kind)) = (word(at), word(at + 4)) else {
            return Err(format!(
                "chunk {index} at byte {at}: truncated chunk header ({} bytes left, 8 needed)",
                bytes.len() - at
            ));
        };
        let start = at + 8;
        let end = start
            .checked_add(len as usize)
            .filter(|&e| e <= bytes.len())
            .ok_or_else(|| {
                format!(
                    "chunk {index} at byte {at}: declares {len} bytes but only {} follow (truncated)",
                    bytes.len() - start
                )
            })?;
        let data = &bytes[start..end];
        match (index, kind) {
            (0, CHUNK_JSON) => {
                let text = std::str::from_utf8(data).map_err(|e| {
                    format!(
                        "JSON chunk: not UTF-8 at byte {} of the chunk",
                        e.valid_up_to()
                    )
                })?;
                json = Some(text);
            }
            (0, _) => {
                return Err(format!(
                    "chunk 0 at byte {at}: type 0x{kind:08x}, the first chunk must be JSON"
                ))
            }
            (1, CHUNK_BIN) => bin = data,
            _ => {} // Unknown chunks are ignored, as the specification asks.
        }
        at = end;
        index += 1;
    }
    let json = json.ok_or("GLB: no JSON chunk")?;
    Ok((json, bin))
}
