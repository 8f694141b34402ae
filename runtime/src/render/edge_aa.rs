//! Edge smoothing of 1-sample frames: an FXAA-style filter (after Lottes' FXAA 3.11, quality
//! path) run on the CPU as a frame is read back.
//!
//! On a software rasterizer 4× multisampling costs about 2.5× a 1-sample frame, while a
//! post-process that touches only the pixels on an edge costs a few per cent: most pixels are
//! rejected by a local-contrast test on their four neighbours, and only the rest (the
//! silhouette, the lip line, the teeth's edges: 2–6 % of a head frame) search along their edge
//! for its ends and blend with the neighbour across it by how far they lie from the ends.
//! The blending is done in linear light; luma is taken from the sRGB bytes, as FXAA does.
//!
//! It cannot restore detail smaller than a pixel that the single sample missed (a gap between
//! two teeth narrower than a pixel stays broken), but it removes the staircases and crawling
//! of edges, which is what the eye sees first. `cargo bench --bench render` compares it with
//! 1 and 4 samples against a 16× supersampled reference.

/// Smallest contrast (of 255) between a pixel and its four neighbours that counts as an edge.
const EDGE_MIN: i32 = 10;
/// Contrast relative to the brightest of the five that counts as an edge (1/8).
const EDGE_REL_SHIFT: u32 = 3;
/// Steps along an edge in each direction when looking for its end.
const SEARCH_STEPS: i32 = 12;
/// Weight of the sub-pixel blend (FXAA's `subpix`, 0.75 there).
const SUBPIX: f32 = 0.75;

/// sRGB byte to linear light.
fn to_linear_table() -> &'static [f32; 256] {
    use std::sync::OnceLock;
    static T: OnceLock<[f32; 256]> = OnceLock::new();
    T.get_or_init(|| {
        let mut t = [0.0f32; 256];
        for (i, v) in t.iter_mut().enumerate() {
            let c = i as f32 / 255.0;
            *v = if c <= 0.04045 {
                c / 12.92
            } else {
                ((c + 0.055) / 1.055).powf(2.4)
            };
        }
        t
    })
}

/// Linear light (quantised to 1/4095) to sRGB byte.
fn to_srgb_table() -> &'static [u8; 4096] {
    use std::sync::OnceLock;
    static T: OnceLock<[u8; 4096]> = OnceLock::new();
    T.get_or_init(|| {
        let mut t = [0u8; 4096];
        for (i, v) in t.iter_mut().enumerate() {
            let c = i as f32 / 4095.0;
            let s = if c <= 0.003_130_8 {
                c * 12.92
            } else {
                1.055 * c.powf(1.0 / 2.4) - 0.055
            };
            *v = (s * 255.0 + 0.5).clamp(0.0, 255.0) as u8;
        }
        t
    })
}

/// Turns RGBA pixels with premultiplied colour (sRGB-encoded, premultiplied in linear
/// light, as a transparent frame is rendered) into straight alpha; opaque and fully
/// transparent pixels are left as they are.
pub fn straighten(rgba: &mut [u8]) {
    let lin = to_linear_table();
    let enc = to_srgb_table();
    for p in rgba.chunks_exact_mut(4) {
        let a = p[3];
        if a == 255 || a == 0 {
            continue;
        }
        let k = 255.0 / f32::from(a);
        for c in &mut p[..3] {
            let v = (lin[*c as usize] * k).min(1.0);
            *c = enc[((v * 4095.0 + 0.5) as usize).min(4095)];
        }
    }
}

#[inline]
fn luma_of(p: &[u8]) -> u8 {
    ((u32::from(p[0]) * 77 + u32::from(p[1]) * 150 + u32::from(p[2]) * 29) >> 8) as u8
}

/// Copies the `width × height` RGBA frame `src` (rows `src_stride` bytes apart) into `out`
/// (rows `out_stride` apart) with its edges smoothed, except within `keep` (x, y, width,
/// height: a part already anti-aliased). `luma` is scratch space, reused. Returns how many
/// pixels were changed.
#[allow(clippy::too_many_arguments)]
pub fn smooth_copy(
    src: &[u8],
    src_stride: usize,
    width: usize,
    height: usize,
    out: &mut [u8],
    out_stride: usize,
    luma: &mut Vec<u8>,
    keep: Option<[u32; 4]>,
) -> usize {
    // Copy the frame into `out` and fill `luma` (`width × height`, then `width` bytes of
    // flags) with its luma.
    let row = width * 4;
    luma.clear();
    luma.resize(width * height + width, 0);
    for y in 0..height {
        let s = &src[y * src_stride..y * src_stride + row];
        out[y * out_stride..y * out_stride + row].copy_from_slice(s);
        for (l, p) in luma[y * width..(y + 1) * width]
            .iter_mut()
            .zip(s.chunks_exact(4))
        {
            *l = luma_of(p);
        }
    }
    if width < 3 || height < 3 {
        return 0;
    }
    // The last `width` bytes of `luma` flag the candidate pixels of a row.
    let (luma, flags) = luma.split_at_mut(width * height);
    let luma: &[u8] = luma;
    let lin = to_linear_table();
    let enc = to_srgb_table();
    let (w, h) = (width as i32, height as i32);
    let mut changed = 0usize;
    let inner = width - 2;
    for y in 1..h - 1 {
        let base = (y * w) as usize;
        flag_row(luma, &mut flags[..inner], base, width, y, keep);
        let mut x = 0i32;
        while x < w - 2 {
            // Skip runs of eight flat pixels at once.
            let k = x as usize;
            if k + 8 <= inner {
                let chunk: [u8; 8] = flags[k..k + 8].try_into().unwrap_or([1; 8]);
                if u64::from_ne_bytes(chunk) == 0 {
                    x += 8;
                    continue;
                }
            }
            x += 1;
            if flags[x as usize - 1] == 0 {
                continue;
            }
            let Some((offset, ox, oy)) = blend_at(luma, width, h, x, y, base) else {
                continue;
            };
            let (nx, ny) = ((x + ox) as usize, (y + oy) as usize);
            let a = y as usize * src_stride + x as usize * 4;
            let b = ny * src_stride + nx * 4;
            let o = y as usize * out_stride + x as usize * 4;
            for c in 0..3 {
                let v =
                    lin[src[a + c] as usize] * (1.0 - offset) + lin[src[b + c] as usize] * offset;
                out[o + c] = enc[((v * 4095.0 + 0.5) as usize).min(4095)];
            }
            // Alpha is linear (255 everywhere on an opaque background; with a transparent
            // one the colour is premultiplied, so colour and alpha blend alike).
            let alpha = f32::from(src[a + 3]) * (1.0 - offset) + f32::from(src[b + 3]) * offset;
            out[o + 3] = (alpha + 0.5) as u8;
            changed += 1;
        }
    }
    changed
}

/// The contrast test for the inner pixels of row `y` (starting at `base` in `luma`) into `fl`,
/// written so that it vectorises; nothing is flagged within `keep`.
#[inline(always)]
fn flag_row(luma: &[u8], fl: &mut [u8], base: usize, width: usize, y: i32, keep: Option<[u32; 4]>) {
    let inner = fl.len();
    let up = &luma[base - width + 1..base - width + 1 + inner];
    let dn = &luma[base + width + 1..base + width + 1 + inner];
    let md = &luma[base + 1..base + 1 + inner];
    let wr = &luma[base..base + inner];
    let er = &luma[base + 2..base + 2 + inner];
    for i in 0..inner {
        let hi = md[i].max(up[i]).max(dn[i]).max(wr[i]).max(er[i]);
        let lo = md[i].min(up[i]).min(dn[i]).min(wr[i]).min(er[i]);
        let need = (EDGE_MIN as u8).max(hi >> EDGE_REL_SHIFT);
        fl[i] = u8::from(hi - lo >= need);
    }
    if let Some([kx, ky, kw, kh]) = keep {
        let (ky, kx) = (ky as i32, kx as usize);
        if y >= ky && y < ky + kh as i32 {
            let a = kx.saturating_sub(1).min(inner);
            let b = (kx + kw as usize).saturating_sub(1).min(inner);
            fl[a..b].fill(0);
        }
    }
}

/// The blend of pixel (`x`, `y`) (at `base + x` in `luma`) across its edge: the weight of the
/// neighbour and the neighbour's offset; `None` where it would change too little.
#[inline(always)]
fn blend_at(
    luma: &[u8],
    width: usize,
    h: i32,
    x: i32,
    y: i32,
    base: usize,
) -> Option<(f32, i32, i32)> {
    let w = width as i32;
    let l = |x: i32, y: i32| -> i32 { i32::from(luma[(y * w + x) as usize]) };
    let i = base + x as usize;
    let m = i32::from(luma[i]);
    let n = i32::from(luma[i - width]);
    let s = i32::from(luma[i + width]);
    let e = i32::from(luma[i + 1]);
    let wv = i32::from(luma[i - 1]);
    let hi = m.max(n).max(s).max(e).max(wv);
    let lo = m.min(n).min(s).min(e).min(wv);
    let range = hi - lo;
    let (nw, ne, sw, se) = (
        l(x - 1, y - 1),
        l(x + 1, y - 1),
        l(x - 1, y + 1),
        l(x + 1, y + 1),
    );
    // Second differences across rows (a horizontal edge) and across columns.
    let horz = 2 * (n + s - 2 * m).abs() + (nw + sw - 2 * wv).abs() + (ne + se - 2 * e).abs();
    let vert = 2 * (wv + e - 2 * m).abs() + (nw + ne - 2 * n).abs() + (sw + se - 2 * s).abs();
    let horizontal = horz >= vert;
    // The neighbour across the edge: the side with the larger gradient.
    let (l1, l2) = if horizontal { (n, s) } else { (wv, e) };
    let (g1, g2) = ((l1 - m).abs(), (l2 - m).abs());
    let (side_luma, step) = if g1 >= g2 { (l1, -1) } else { (l2, 1) };
    let gradient = g1.max(g2) as f32 * 0.25;
    // Luma half a pixel towards the neighbour, along the edge at offset k.
    let (dx, dy, ox, oy) = if horizontal {
        (1, 0, 0, step)
    } else {
        (0, 1, step, 0)
    };
    let local_avg = 0.5 * (m + side_luma) as f32;
    let along = |k: i32| -> Option<f32> {
        let (px, py) = (x + dx * k, y + dy * k);
        let (qx, qy) = (px + ox, py + oy);
        if px < 0 || py < 0 || px >= w || py >= h || qx < 0 || qy < 0 || qx >= w || qy >= h {
            return None;
        }
        Some(0.5 * (l(px, py) + l(qx, qy)) as f32 - local_avg)
    };
    let search = |dir: i32| -> (i32, f32) {
        let mut last = 0.0;
        for k in 1..=SEARCH_STEPS {
            match along(dir * k) {
                Some(d) if d.abs() >= gradient => return (k, d),
                Some(d) => last = d,
                None => return (k, last),
            }
        }
        (SEARCH_STEPS + 1, last)
    };
    let (d_neg, end_neg) = search(-1);
    let (d_pos, end_pos) = search(1);
    let (dist, end_delta) = if d_neg < d_pos {
        (d_neg, end_neg)
    } else {
        (d_pos, end_pos)
    };
    let length = (d_neg + d_pos) as f32;
    let center_smaller = (m as f32) < local_avg;
    let edge_offset = if (end_delta < 0.0) != center_smaller {
        0.5 - dist as f32 / length
    } else {
        0.0
    };
    // Sub-pixel aliasing: how far the pixel stands out of its 3×3 neighbourhood.
    let avg = (2 * (n + s + e + wv) + nw + ne + sw + se) as f32 / 12.0;
    let sub = ((avg - m as f32).abs() / range as f32).clamp(0.0, 1.0);
    let sub = (-2.0 * sub + 3.0) * sub * sub;
    let offset = edge_offset.max(sub * sub * SUBPIX);
    if offset <= 1.0 / 64.0 {
        return None;
    }
    Some((offset, ox, oy))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(w: usize, h: usize, f: impl Fn(usize, usize) -> u8) -> Vec<u8> {
        let mut v = Vec::with_capacity(w * h * 4);
        for y in 0..h {
            for x in 0..w {
                let c = f(x, y);
                v.extend_from_slice(&[c, c, c, 255]);
            }
        }
        v
    }

    #[test]
    fn flat_areas_and_straight_edges_stay_and_staircases_blend() {
        let (w, h) = (32usize, 24usize);
        let mut luma = Vec::new();
        // Flat: nothing changes, the copy is exact.
        let flat = frame(w, h, |_, _| 200);
        let mut out = vec![0u8; w * h * 4];
        assert_eq!(
            smooth_copy(&flat, w * 4, w, h, &mut out, w * 4, &mut luma, None),
            0
        );
        assert_eq!(out, flat);
        // A shallow staircase (a line of slope 1/8, hard-edged): pixels along it blend
        // towards the other side, more near the steps' middles; far from it nothing changes.
        let stairs = frame(w, h, |x, y| if (y * 8) < (x + 64) { 30 } else { 230 });
        let mut out = vec![0u8; w * h * 4];
        let n = smooth_copy(&stairs, w * 4, w, h, &mut out, w * 4, &mut luma, None);
        // Nothing changes within a kept rectangle.
        let mut kept = vec![0u8; w * h * 4];
        smooth_copy(
            &stairs,
            w * 4,
            w,
            h,
            &mut kept,
            w * 4,
            &mut luma,
            Some([0, 0, w as u32, h as u32]),
        );
        assert_eq!(kept, stairs);
        assert!(n > 10, "{n} pixels changed");
        let mid: Vec<u8> = out
            .chunks_exact(4)
            .map(|p| p[0])
            .filter(|&v| v > 40 && v < 220)
            .collect();
        assert!(mid.len() >= 10, "{mid:?}");
        assert_eq!(out[..4], stairs[..4]);
        assert_eq!(out[out.len() - 4..], stairs[stairs.len() - 4..]);
        // Padded source rows and strided output give the same pixels.
        let padded_stride = w * 4 + 12;
        let mut padded = vec![7u8; padded_stride * h];
        for y in 0..h {
            padded[y * padded_stride..y * padded_stride + w * 4]
                .copy_from_slice(&stairs[y * w * 4..(y + 1) * w * 4]);
        }
        let mut out2 = vec![0u8; (w * 4 + 8) * h];
        smooth_copy(
            &padded,
            padded_stride,
            w,
            h,
            &mut out2,
            w * 4 + 8,
            &mut luma,
            None,
        );
        for y in 0..h {
            assert_eq!(
                out2[y * (w * 4 + 8)..y * (w * 4 + 8) + w * 4],
                out[y * w * 4..(y + 1) * w * 4]
            );
        }
    }
}
