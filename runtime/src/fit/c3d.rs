//! A C3D reader (optical motion capture) for the 3D points, from the C3D specification: a
//! 512-byte header block, the parameter section (groups and parameters; `POINT:LABELS`,
//! `POINT:UNITS`), then per frame `X Y Z residual` per point (int16 times `POINT:SCALE`, or
//! float32 where the scale is negative) followed by the analog samples, which are skipped. Byte
//! order from the processor type (84 Intel, 85 DEC, 86 MIPS). A point whose residual word is
//! negative is a gap. Positions are converted to millimetres (`POINT:UNITS` `m`, `cm`, `mm`).

use glam::DVec3;

use super::formats::{MAX_CHANNELS, MAX_RATE, MAX_SAMPLES};
use super::recording::MarkerRecording;
use crate::error::{Error, Result};

fn err(name: &str, offset: usize, message: impl Into<String>) -> Error {
    Error::Parse {
        path: name.into(),
        message: format!("byte {offset}: {}", message.into()),
    }
}

#[derive(Clone, Copy, PartialEq)]
enum Order {
    Intel,
    Dec,
    Mips,
}

struct Reader<'a> {
    name: &'a str,
    b: &'a [u8],
    order: Order,
}

impl Reader<'_> {
    fn bytes<const N: usize>(&self, o: usize) -> Result<[u8; N]> {
        self.b
            .get(o..o + N)
            .and_then(|s| s.try_into().ok())
            .ok_or_else(|| {
                err(
                    self.name,
                    o,
                    format!("the file ends ({} bytes)", self.b.len()),
                )
            })
    }
    fn i16(&self, o: usize) -> Result<i16> {
        let b = self.bytes::<2>(o)?;
        Ok(match self.order {
            Order::Mips => i16::from_be_bytes(b),
            _ => i16::from_le_bytes(b),
        })
    }
    fn u16(&self, o: usize) -> Result<u16> {
        self.i16(o).map(|v| v as u16)
    }
    fn f32(&self, o: usize) -> Result<f32> {
        let b = self.bytes::<4>(o)?;
        Ok(match self.order {
            Order::Intel => f32::from_le_bytes(b),
            Order::Mips => f32::from_be_bytes(b),
            Order::Dec => {
                // VAX F-float: words swapped, exponent bias 2 more than IEEE's.
                if b[1] & 0x7f == 0 && b[0] & 0x80 == 0 {
                    0.0
                } else {
                    f32::from_le_bytes([b[2], b[3], b[0], b[1]]) / 4.0
                }
            }
        })
    }
}

/// A parameter's value: its type, dimensions and raw bytes.
struct Param {
    group: i8,
    name: String,
    kind: i8,
    dims: Vec<usize>,
    data_at: usize,
}

/// Parses a C3D file's 3D points.
pub fn parse(name: &str, b: &[u8]) -> Result<MarkerRecording> {
    let (r, h) = header(name, b)?;
    let (params, groups) = parameters(&r, h.pstart)?;
    let find = |g: &str, p: &str| {
        let gid = groups.iter().find(|x| x.1 == g).map(|x| x.0)?;
        params.iter().find(|x| x.group == gid && x.name == p)
    };
    let labels = point_labels(name, b, find("POINT", "LABELS"), h.npoints)?;
    let mm = point_units(b, find("POINT", "UNITS"));
    let out = point_data(&r, &h, mm)?;
    Ok(MarkerRecording {
        names: labels,
        rate: h.rate,
        frames: out,
    })
}

/// What the header block says, checked.
struct Header {
    /// Where the parameter section starts.
    pstart: usize,
    npoints: usize,
    analog_per_frame: usize,
    scale: f32,
    data_block: usize,
    rate: f64,
    frames: usize,
}

/// The header block: the byte order (from the parameter section's processor type) and the
/// sizes, each bounded.
fn header<'a>(name: &'a str, b: &'a [u8]) -> Result<(Reader<'a>, Header)> {
    if b.len() < 512 {
        return Err(err(name, b.len(), "shorter than the 512-byte header"));
    }
    if b[1] != 0x50 {
        return Err(err(name, 1, "not a C3D file (the second byte is not 0x50)"));
    }
    let pblock = usize::from(b[0]);
    if pblock == 0 {
        return Err(err(name, 0, "the parameter section starts at block 0"));
    }
    let pstart = (pblock - 1) * 512;
    let ptype = *b
        .get(pstart + 3)
        .ok_or_else(|| err(name, pstart, "the parameter section is past the end"))?;
    let order = match ptype {
        84 => Order::Intel,
        85 => Order::Dec,
        86 => Order::Mips,
        p => {
            return Err(err(
                name,
                pstart + 3,
                format!("processor type {p} (84, 85 or 86 expected)"),
            ))
        }
    };
    let r = Reader { name, b, order };
    let npoints = usize::from(r.u16(2)?);
    let analog_per_frame = usize::from(r.u16(4)?);
    let first = usize::from(r.u16(6)?);
    let last = usize::from(r.u16(8)?);
    let scale = r.f32(12)?;
    let data_block = usize::from(r.u16(16)?);
    let rate = f64::from(r.f32(20)?);
    if npoints > MAX_CHANNELS {
        return Err(err(
            name,
            2,
            format!("{npoints} points (at most {MAX_CHANNELS})"),
        ));
    }
    if !(rate.is_finite() && rate > 0.0 && rate <= MAX_RATE) {
        return Err(err(
            name,
            20,
            format!("frame rate {rate} Hz is not in (0, {MAX_RATE}]"),
        ));
    }
    if !scale.is_finite() || scale == 0.0 {
        return Err(err(name, 12, format!("scale factor {scale}")));
    }
    if last < first || first == 0 {
        return Err(err(name, 6, format!("frames {first}..{last}")));
    }
    let frames = last - first + 1;
    if frames > MAX_SAMPLES {
        return Err(err(
            name,
            8,
            format!("{frames} frames (at most {MAX_SAMPLES})"),
        ));
    }
    Ok((
        r,
        Header {
            pstart,
            npoints,
            analog_per_frame,
            scale,
            data_block,
            rate,
            frames,
        },
    ))
}

/// A parameter group's id and name.
type Group = (i8, String);

/// The parameter section from `pstart`: its parameters and groups.
fn parameters(r: &Reader, pstart: usize) -> Result<(Vec<Param>, Vec<Group>)> {
    let (name, b) = (r.name, r.b);
    let nblocks = usize::from(b[pstart + 2]);
    let pend = (pstart + nblocks.max(1) * 512).min(b.len());
    let mut params: Vec<Param> = Vec::new();
    let mut groups: Vec<Group> = Vec::new();
    let mut o = pstart + 4;
    while o + 2 <= pend {
        let nlen = (b[o] as i8).unsigned_abs() as usize;
        let id = b[o + 1] as i8;
        if nlen == 0 || id == 0 {
            break;
        }
        let nm = b
            .get(o + 2..o + 2 + nlen)
            .ok_or_else(|| err(name, o, "a parameter name runs past the end"))?;
        let pname = String::from_utf8_lossy(nm).trim().to_ascii_uppercase();
        let off_at = o + 2 + nlen;
        let next = usize::from(r.u16(off_at)?);
        if id < 0 {
            groups.push((-id, pname));
        } else {
            let kind = *b
                .get(off_at + 2)
                .ok_or_else(|| err(name, off_at + 2, "the file ends in a parameter"))?
                as i8;
            let nd = usize::from(
                *b.get(off_at + 3)
                    .ok_or_else(|| err(name, off_at + 3, "the file ends in a parameter"))?,
            );
            let mut dims = Vec::with_capacity(nd.min(8));
            for k in 0..nd {
                dims.push(usize::from(*b.get(off_at + 4 + k).ok_or_else(|| {
                    err(
                        name,
                        off_at + 4 + k,
                        "the file ends in a parameter's dimensions",
                    )
                })?));
            }
            if !matches!(kind, -1 | 1 | 2 | 4) {
                return Err(err(
                    name,
                    off_at + 2,
                    format!("parameter `{pname}`: type {kind}"),
                ));
            }
            params.push(Param {
                group: id,
                name: pname,
                kind,
                dims,
                data_at: off_at + 4 + nd,
            });
        }
        if next == 0 {
            break;
        }
        o = off_at + next;
    }
    Ok((params, groups))
}

/// The points' names: `POINT:LABELS` (`point_N` where it has none), made unique.
fn point_labels(
    name: &str,
    b: &[u8],
    param: Option<&Param>,
    npoints: usize,
) -> Result<Vec<String>> {
    let mut labels: Vec<String> = Vec::new();
    if let Some(p) = param.filter(|p| p.kind == -1 && p.dims.len() == 2) {
        let (len, n) = (p.dims[0], p.dims[1]);
        for k in 0..n.min(npoints) {
            let at = p.data_at + k * len;
            let s = b
                .get(at..at + len)
                .ok_or_else(|| err(name, at, "POINT:LABELS runs past the end"))?;
            labels.push(String::from_utf8_lossy(s).trim().to_string());
        }
    }
    for k in labels.len()..npoints {
        labels.push(format!("point_{}", k + 1));
    }
    for i in 0..labels.len() {
        if labels[..i].contains(&labels[i]) {
            labels[i] = format!("{}_{}", labels[i], i + 1);
        }
    }
    Ok(labels)
}

/// Millimetres per unit from `POINT:UNITS` (`m`, `cm`; else mm).
fn point_units(b: &[u8], param: Option<&Param>) -> f64 {
    let mut mm = 1.0;
    if let Some(p) = param.filter(|p| p.kind == -1) {
        let len = p.dims.first().copied().unwrap_or(0);
        if let Some(s) = b.get(p.data_at..p.data_at + len) {
            mm = match String::from_utf8_lossy(s)
                .trim()
                .to_ascii_lowercase()
                .as_str()
            {
                "m" => 1000.0,
                "cm" => 10.0,
                _ => 1.0,
            };
        }
    }
    mm
}

/// The frames of 3D points (int16 times the scale or float32), in millimetres; a negative
/// residual word is a gap.
fn point_data(r: &Reader, h: &Header, mm: f64) -> Result<Vec<Vec<Option<DVec3>>>> {
    let (name, b) = (r.name, r.b);
    let (npoints, frames, scale) = (h.npoints, h.frames, h.scale);
    if h.data_block == 0 {
        return Err(err(name, 16, "the data start at block 0"));
    }
    let dstart = (h.data_block - 1) * 512;
    let float = scale < 0.0;
    let w = if float { 4 } else { 2 };
    let per_frame = (npoints * 4 + h.analog_per_frame) * w;
    let need = frames
        .checked_mul(per_frame)
        .and_then(|n| n.checked_add(dstart))
        .ok_or_else(|| err(name, 8, "the data size overflows"))?;
    if need > b.len() {
        return Err(err(
            name,
            b.len(),
            format!(
                "the data end before frame {} of {frames} ({per_frame} bytes a frame from byte {dstart})",
                (b.len().saturating_sub(dstart)) / per_frame.max(1) + 1
            ),
        ));
    }
    let s = f64::from(scale.abs());
    let mut out = Vec::with_capacity(frames);
    for i in 0..frames {
        let fo = dstart + i * per_frame;
        let mut row = Vec::with_capacity(npoints);
        for k in 0..npoints {
            let po = fo + k * 4 * w;
            let (p, res) = if float {
                (
                    DVec3::new(
                        f64::from(r.f32(po)?),
                        f64::from(r.f32(po + 4)?),
                        f64::from(r.f32(po + 8)?),
                    ),
                    f64::from(r.f32(po + 12)?),
                )
            } else {
                (
                    DVec3::new(
                        f64::from(r.i16(po)?) * s,
                        f64::from(r.i16(po + 2)?) * s,
                        f64::from(r.i16(po + 4)?) * s,
                    ),
                    f64::from(r.i16(po + 6)?),
                )
            };
            row.push((res >= 0.0 && p.is_finite()).then_some(p * mm));
        }
        out.push(row);
    }
    Ok(out)
}
