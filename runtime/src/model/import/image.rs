//! Texture images of imported heads: PNG (the `png` crate) and baseline/progressive JPEG
//! (`zune-jpeg`) into RGBA8, with the declared size checked against
//! [`MAX_TEXTURE_SIDE`](crate::model::surface::MAX_TEXTURE_SIDE) before anything is allocated.

use std::io::Cursor;

use crate::model::surface::{Texture, MAX_TEXTURE_SIDE, MAX_TEXTURE_TEXELS};

const PNG_MAGIC: &[u8] = b"\x89PNG\r\n\x1a\n";

/// Decodes PNG or JPEG bytes; `source` names the image in errors (which say what is wrong:
/// an unknown format, an absurd size, a corrupt stream).
pub fn decode_image(bytes: &[u8], source: &str) -> Result<Texture, String> {
    if bytes.starts_with(PNG_MAGIC) {
        decode_png(bytes, source)
    } else if bytes.starts_with(&[0xFF, 0xD8, 0xFF]) {
        decode_jpeg(bytes, source)
    } else {
        Err(format!(
            "image {source}: not a PNG or JPEG image (first bytes {:02x?})",
            &bytes[..bytes.len().min(8)]
        ))
    }
}

fn check_size(source: &str, w: u64, h: u64) -> Result<(), String> {
    if w == 0 || h == 0 {
        return Err(format!("image {source}: declares an empty {w} × {h} image"));
    }
    if w > MAX_TEXTURE_SIDE as u64 || h > MAX_TEXTURE_SIDE as u64 || w * h > MAX_TEXTURE_TEXELS {
        return Err(format!(
            "image {source}: declares {w} × {h} texels; a texture may have at most {MAX_TEXTURE_SIDE} a side"
        ));
    }
    Ok(())
}

fn decode_png(bytes: &[u8], source: &str) -> Result<Texture, String> {
    // The size first, from the IHDR chunk, before the decoder reads further.
    if bytes.len() >= 24 && &bytes[12..16] == b"IHDR" {
        let be = |b: &[u8]| u32::from_be_bytes([b[0], b[1], b[2], b[3]]) as u64;
        check_size(source, be(&bytes[16..20]), be(&bytes[20..24]))?;
    }
    // The decoder's own allocation limit (64 MiB by default) raised to the largest texture we
    // take, at 16 bits per channel before stripping.
    let limits = png::Limits {
        bytes: (MAX_TEXTURE_TEXELS * 8) as usize,
    };
    let mut decoder = png::Decoder::new_with_limits(Cursor::new(bytes), limits);
    decoder.set_transformations(png::Transformations::EXPAND | png::Transformations::STRIP_16);
    let bad = |e: png::DecodingError| format!("image {source}: PNG: {e}");
    let mut reader = decoder.read_info().map_err(bad)?;
    let (w, h) = (reader.info().width, reader.info().height);
    check_size(source, w as u64, h as u64)?;
    let size = reader
        .output_buffer_size()
        .ok_or_else(|| format!("image {source}: PNG too large"))?;
    let mut buf = vec![0; size];
    let info = reader.next_frame(&mut buf).map_err(bad)?;
    let px = w as usize * h as usize;
    let rgba: Vec<u8> = match info.color_type {
        png::ColorType::Rgba => buf.get(..px * 4).map(<[u8]>::to_vec),
        png::ColorType::Rgb => buf.get(..px * 3).map(|b| {
            b.chunks_exact(3)
                .flat_map(|c| [c[0], c[1], c[2], 255])
                .collect()
        }),
        png::ColorType::Grayscale => buf
            .get(..px)
            .map(|b| b.iter().flat_map(|&g| [g, g, g, 255]).collect()),
        png::ColorType::GrayscaleAlpha => buf.get(..px * 2).map(|b| {
            b.chunks_exact(2)
                .flat_map(|c| [c[0], c[0], c[0], c[1]])
                .collect()
        }),
        png::ColorType::Indexed => None,
    }
    .ok_or_else(|| format!("image {source}: PNG frame shorter than {w} × {h} texels"))?;
    Ok(Texture {
        source: source.to_string(),
        width: w,
        height: h,
        rgba,
    })
}

fn decode_jpeg(bytes: &[u8], source: &str) -> Result<Texture, String> {
    use zune_jpeg::zune_core::colorspace::ColorSpace;
    use zune_jpeg::zune_core::options::DecoderOptions;
    let options = DecoderOptions::default()
        .set_max_width(MAX_TEXTURE_SIDE as usize)
        .set_max_height(MAX_TEXTURE_SIDE as usize)
        .jpeg_set_out_colorspace(ColorSpace::RGBA);
    let mut decoder = zune_jpeg::JpegDecoder::new_with_options(bytes, options);
    let bad = |e: zune_jpeg::errors::DecodeErrors| format!("image {source}: JPEG: {e:?}");
    decoder.decode_headers().map_err(bad)?;
    let info = decoder
        .info()
        .ok_or_else(|| format!("image {source}: JPEG without a frame header"))?;
    let (w, h) = (info.width as u64, info.height as u64);
    check_size(source, w, h)?;
    let rgba = decoder.decode().map_err(bad)?;
    if rgba.len() as u64 != w * h * 4 {
        return Err(format!(
            "image {source}: JPEG decoded to {} bytes, not {w} × {h} RGBA texels",
            rgba.len()
        ));
    }
    Ok(Texture {
        source: source.to_string(),
        width: w as u32,
        height: h as u32,
        rgba,
    })
}

/// Encodes RGBA8 texels as PNG bytes (the test avatar's and the tests' textures).
pub fn encode_png(width: u32, height: u32, rgba: &[u8]) -> Vec<u8> {
    let mut out = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut out, width, height);
        enc.set_color(png::ColorType::Rgba);
        enc.set_depth(png::BitDepth::Eight);
        // Writing into memory fails only on a size mismatch, which the callers rule out.
        if let Ok(mut w) = enc.write_header() {
            let _ = w.write_image_data(rgba);
        }
    }
    out
}
