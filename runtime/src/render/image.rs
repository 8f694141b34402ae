//! RGBA images and PNG files.

use std::io::{BufWriter, Write};
use std::path::Path;

use crate::error::{Error, Result};

/// An RGBA image, 8 bits per channel, sRGB-encoded, rows top to bottom, tightly packed
/// (`rgba.len() == width * height * 4`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Image {
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// Pixels, row-major.
    pub rgba: Vec<u8>,
}

impl Image {
    /// The pixel at (`x`, `y`), or `None` outside the image.
    pub fn pixel(&self, x: u32, y: u32) -> Option<[u8; 4]> {
        if x >= self.width || y >= self.height {
            return None;
        }
        let i = (y as usize * self.width as usize + x as usize) * 4;
        self.rgba.get(i..i + 4).map(|p| [p[0], p[1], p[2], p[3]])
    }

    /// Writes the image as a PNG file.
    pub fn save_png(&self, path: &Path) -> Result<()> {
        let file = std::fs::File::create(path).map_err(|e| Error::io(path, e))?;
        let mut w = BufWriter::new(file);
        write_png(
            &mut w,
            self.width,
            self.height,
            &self.rgba,
            self.width as usize * 4,
        )
        .map_err(|e| match e {
            Error::Invalid(m) => Error::Invalid(format!("{}: {m}", path.display())),
            e => e,
        })?;
        w.flush().map_err(|e| Error::io(path, e))
    }

    /// Reads an 8-bit RGB or RGBA PNG file.
    pub fn load_png(path: &Path) -> Result<Image> {
        let file = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
        let mut decoder = png::Decoder::new(std::io::BufReader::new(file));
        decoder.set_transformations(png::Transformations::EXPAND);
        let mut reader = decoder
            .read_info()
            .map_err(|e| Error::parse(path, e.to_string()))?;
        let size = reader
            .output_buffer_size()
            .ok_or_else(|| Error::parse(path, "image too large"))?;
        let mut buf = vec![0; size];
        let info = reader
            .next_frame(&mut buf)
            .map_err(|e| Error::parse(path, e.to_string()))?;
        if info.bit_depth != png::BitDepth::Eight {
            return Err(Error::parse(path, "only 8-bit PNG images are read"));
        }
        let px = (info.width * info.height) as usize;
        let rgba = match info.color_type {
            png::ColorType::Rgba => buf[..px * 4].to_vec(),
            png::ColorType::Rgb => buf[..px * 3]
                .chunks_exact(3)
                .flat_map(|c| [c[0], c[1], c[2], 255])
                .collect(),
            png::ColorType::Grayscale => buf[..px].iter().flat_map(|&g| [g, g, g, 255]).collect(),
            png::ColorType::GrayscaleAlpha => buf[..px * 2]
                .chunks_exact(2)
                .flat_map(|c| [c[0], c[0], c[0], c[1]])
                .collect(),
            png::ColorType::Indexed => {
                return Err(Error::parse(path, "indexed PNG was not expanded"))
            }
        };
        Ok(Image {
            width: info.width,
            height: info.height,
            rgba,
        })
    }
}

/// Writes RGBA rows (`stride` bytes apart) as an sRGB PNG to `w`.
pub fn write_png(
    w: &mut impl Write,
    width: u32,
    height: u32,
    rgba: &[u8],
    stride: usize,
) -> Result<()> {
    let row = width as usize * 4;
    if stride < row || rgba.len() < stride * (height as usize).saturating_sub(1) + row {
        return Err(Error::Invalid(format!(
            "{width}x{height} frame: {} bytes with stride {stride} is too short",
            rgba.len()
        )));
    }
    let mut enc = png::Encoder::new(w, width, height);
    enc.set_color(png::ColorType::Rgba);
    enc.set_depth(png::BitDepth::Eight);
    enc.set_source_srgb(png::SrgbRenderingIntent::Perceptual);
    enc.set_compression(png::Compression::Fast);
    let io = |e: png::EncodingError| Error::Invalid(format!("encoding PNG: {e}"));
    let mut writer = enc.write_header().map_err(io)?;
    if stride == row {
        writer
            .write_image_data(&rgba[..row * height as usize])
            .map_err(io)?;
    } else {
        let mut packed = Vec::with_capacity(row * height as usize);
        for y in 0..height as usize {
            packed.extend_from_slice(&rgba[y * stride..y * stride + row]);
        }
        writer.write_image_data(&packed).map_err(io)?;
    }
    writer.finish().map_err(io)
}
