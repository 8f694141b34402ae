//! Parsing of the renderer's user-facing options (image size, colours).

use crate::error::{Error, Result};

use super::renderer::MAX_SIZE;

/// Parses `WIDTHxHEIGHT` (`640x480`); each side in 1 ..= [`MAX_SIZE`].
pub fn parse_size(s: &str) -> Result<(u32, u32)> {
    let bad = || {
        Error::Invalid(format!(
            "size `{s}`: expected WIDTHxHEIGHT, each 1..={MAX_SIZE} (e.g. 640x480)"
        ))
    };
    let (w, h) = s.trim().split_once(['x', 'X', '*']).ok_or_else(bad)?;
    let w: u32 = w.trim().parse().map_err(|_| bad())?;
    let h: u32 = h.trim().parse().map_err(|_| bad())?;
    if !(1..=MAX_SIZE).contains(&w) || !(1..=MAX_SIZE).contains(&h) {
        return Err(bad());
    }
    Ok((w, h))
}

/// Parses a colour `#rrggbb` or `rrggbb` (sRGB, hexadecimal) into bytes.
pub fn parse_color(s: &str) -> Result<[u8; 3]> {
    let t = s.trim();
    let hex = t.strip_prefix('#').unwrap_or(t);
    let bad = || Error::Invalid(format!("colour `{s}`: expected #rrggbb (e.g. #eceef2)"));
    if hex.len() != 6 || !hex.bytes().all(|b| b.is_ascii_hexdigit()) {
        return Err(bad());
    }
    let byte = |i: usize| u8::from_str_radix(&hex[i..i + 2], 16).map_err(|_| bad());
    Ok([byte(0)?, byte(2)?, byte(4)?])
}

/// A frame's background: an sRGB colour, or transparent (alpha 0, for the outputs that keep
/// alpha: WebM, PNG, raw RGBA).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Background {
    /// An opaque colour, sRGB bytes.
    Color([u8; 3]),
    /// Alpha 0 (see [`RenderSettings::transparent`](super::RenderSettings::transparent)).
    Transparent,
}

impl Background {
    /// Whether it is transparent.
    pub fn is_transparent(self) -> bool {
        self == Background::Transparent
    }

    /// The colour (the default background's when transparent: it shows nowhere then).
    pub fn rgb(self) -> [u8; 3] {
        match self {
            Background::Color(c) => c,
            Background::Transparent => super::RenderSettings::default().background,
        }
    }
}

/// Parses a background: `transparent` (or `none`), else a colour as [`parse_color`] reads it.
pub fn parse_background(s: &str) -> Result<Background> {
    let t = s.trim().to_ascii_lowercase();
    if t == "transparent" || t == "none" {
        return Ok(Background::Transparent);
    }
    parse_color(s).map(Background::Color).map_err(|_| {
        Error::Invalid(format!(
            "background `{s}`: expected #rrggbb (e.g. #eceef2) or `transparent`"
        ))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes() {
        assert_eq!(parse_size("640x480").unwrap(), (640, 480));
        assert_eq!(parse_size(" 4096X4096 ").unwrap(), (4096, 4096));
        for bad in ["", "640", "0x480", "4097x10", "ax b", "-1x5"] {
            let e = parse_size(bad).unwrap_err().to_string();
            assert!(e.contains("WIDTHxHEIGHT"), "{bad}: {e}");
        }
    }

    #[test]
    fn colours() {
        assert_eq!(parse_color("#eceef2").unwrap(), [0xec, 0xee, 0xf2]);
        assert_eq!(parse_color("FFFFFF").unwrap(), [255, 255, 255]);
        for bad in ["#fff", "#gggggg", "", "#1234567"] {
            assert!(parse_color(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn backgrounds() {
        assert_eq!(
            parse_background("Transparent").unwrap(),
            Background::Transparent
        );
        assert_eq!(
            parse_background("#000000").unwrap(),
            Background::Color([0, 0, 0])
        );
        let e = parse_background("clear").unwrap_err().to_string();
        assert!(e.contains("transparent") && e.contains("#rrggbb"), "{e}");
    }
}
