//! `--plot FILE.png`: parameter curves over time, one panel a column, with the phone
//! boundaries drawn through all panels and the phone labels on top. A small hand-written
//! rasteriser (antialiased lines, the built-in bitmap font) and the `png` encoder.

use std::path::Path;

use talkinghead::phoneme::Timeline;
use talkinghead::track::Track;
use talkinghead::{Error, Result};

use crate::font;

struct Canvas {
    w: usize,
    h: usize,
    rgb: Vec<u8>,
}

type Rgb = [u8; 3];

impl Canvas {
    fn new(w: usize, h: usize, bg: Rgb) -> Canvas {
        Canvas {
            w,
            h,
            rgb: bg.iter().copied().cycle().take(w * h * 3).collect(),
        }
    }

    fn blend(&mut self, x: i64, y: i64, c: Rgb, a: f32) {
        if x < 0 || y < 0 || x as usize >= self.w || y as usize >= self.h {
            return;
        }
        let i = (y as usize * self.w + x as usize) * 3;
        let a = a.clamp(0.0, 1.0);
        for (px, ck) in self.rgb[i..i + 3].iter_mut().zip(c) {
            let old = f32::from(*px);
            *px = (old + (f32::from(ck) - old) * a).round() as u8;
        }
    }

    /// Blends `c` with coverage `a` unless the pixel is already at least that close to `c`
    /// (so that overlapping stamps of one line do not accumulate).
    fn cover(&mut self, x: i64, y: i64, c: Rgb, a: f32) {
        if x < 0 || y < 0 || x as usize >= self.w || y as usize >= self.h {
            return;
        }
        let i = (y as usize * self.w + x as usize) * 3;
        for (px, ck) in self.rgb[i..i + 3].iter_mut().zip(c) {
            let old = f32::from(*px);
            let new = old + (f32::from(ck) - old) * a;
            if (new - f32::from(ck)).abs() < (old - f32::from(ck)).abs() {
                *px = new.round() as u8;
            }
        }
    }

    fn rect(&mut self, x0: i64, y0: i64, x1: i64, y1: i64, c: Rgb) {
        for y in y0.max(0)..y1.min(self.h as i64) {
            for x in x0.max(0)..x1.min(self.w as i64) {
                self.blend(x, y, c, 1.0);
            }
        }
    }

    /// An antialiased line about `width` pixels wide: discs stamped along it, coverage by the
    /// distance of each pixel centre from the disc's edge.
    fn line(&mut self, x0: f32, y0: f32, x1: f32, y1: f32, c: Rgb, width: f32) {
        let (dx, dy) = (x1 - x0, y1 - y0);
        let steps = (dx.hypot(dy) * 2.0).ceil() as usize + 1;
        let r = 0.5 * width;
        let reach = (r + 1.5).ceil() as i64;
        for s in 0..=steps {
            let t = s as f32 / steps as f32;
            let (px, py) = (x0 + dx * t, y0 + dy * t);
            let (cx, cy) = (px.floor() as i64, py.floor() as i64);
            for y in cy - reach..=cy + reach {
                for x in cx - reach..=cx + reach {
                    let d = (x as f32 + 0.5 - px).hypot(y as f32 + 0.5 - py) - r;
                    if d < 1.0 {
                        self.cover(x, y, c, (1.0 - d).min(1.0));
                    }
                }
            }
        }
    }

    fn text(&mut self, x: i64, y: i64, s: &str, c: Rgb) {
        font::draw(x, y, s, |px, py| self.blend(px, py, c, 1.0));
    }

    fn text_width(s: &str) -> i64 {
        (s.chars().count() * font::WIDTH) as i64
    }

    fn save(&self, path: &Path) -> Result<()> {
        let file = std::fs::File::create(path).map_err(|e| Error::io(path, e))?;
        let mut enc =
            png::Encoder::new(std::io::BufWriter::new(file), self.w as u32, self.h as u32);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        let fail = |e: png::EncodingError| Error::Invalid(format!("{}: {e}", path.display()));
        let mut w = enc.write_header().map_err(fail)?;
        w.write_image_data(&self.rgb).map_err(fail)?;
        w.finish().map_err(fail)
    }
}

/// A value range for a column's panel.
pub struct Panel {
    /// Track column.
    pub column: usize,
    /// Lowest value shown.
    pub lo: f32,
    /// Highest value shown.
    pub hi: f32,
    /// A second column drawn in the same panel (orange), e.g. a prediction over a measurement.
    pub overlay: Option<usize>,
}

/// Draws `panels` of `track` with the phones of `timeline` into a PNG at `path`.
pub fn plot(track: &Track, timeline: &Timeline, panels: &[Panel], path: &Path) -> Result<()> {
    const LEFT: i64 = 170;
    const RIGHT: i64 = 20;
    const TOP: i64 = 30;
    const PANEL: i64 = 54;
    const GAP: i64 = 6;
    const BOTTOM: i64 = 34;
    let t0 = track.start().min(0.0);
    let t1 = track.end().max(timeline.end()).max(t0 + 0.1);
    let width = ((t1 - t0) * 900.0).clamp(700.0, 6000.0) as i64 + LEFT + RIGHT;
    let height = TOP + panels.len() as i64 * (PANEL + GAP) + BOTTOM;
    let mut c = Canvas::new(width as usize, height as usize, [255, 255, 255]);
    let plot_w = (width - LEFT - RIGHT) as f64;
    let x_of = |t: f64| LEFT as f64 + (t - t0) / (t1 - t0) * plot_w;
    let grid = [225, 225, 225];
    let boundary = [150, 150, 190];
    let ink = [30, 30, 30];
    // Panels.
    for (k, p) in panels.iter().enumerate() {
        let y0 = TOP + k as i64 * (PANEL + GAP);
        c.rect(LEFT, y0, width - RIGHT, y0 + PANEL, [246, 246, 250]);
        let name = &track.names()[p.column];
        c.text(6, y0 + PANEL / 2 - 10, name, ink);
        c.text(
            6,
            y0 + PANEL / 2 + 2,
            &format!("[{:.3}, {:.3}]", p.lo, p.hi),
            [120, 120, 120],
        );
        let span = (p.hi - p.lo).max(1e-6);
        let y_of =
            |v: f32| y0 as f32 + PANEL as f32 - 2.0 - (v - p.lo) / span * (PANEL as f32 - 4.0);
        if p.lo < 0.0 && p.hi > 0.0 {
            let yz = y_of(0.0) as i64;
            c.rect(LEFT, yz, width - RIGHT, yz + 1, grid);
        }
    }
    // Phone boundaries and labels.
    for s in timeline.segments() {
        let xb = x_of(s.start) as i64;
        c.rect(xb, TOP - 4, xb + 1, height - BOTTOM, boundary);
        let label = if s.is_pause() { "_" } else { s.phone.as_str() };
        let xm = x_of(s.centre()) as i64 - Canvas::text_width(label) / 2;
        c.text(xm, 8, label, ink);
    }
    if let Some(last) = timeline.segments().last() {
        let xb = x_of(last.end) as i64;
        c.rect(xb, TOP - 4, xb + 1, height - BOTTOM, boundary);
    }
    // Curves.
    for (k, p) in panels.iter().enumerate() {
        let y0 = TOP + k as i64 * (PANEL + GAP);
        let span = (p.hi - p.lo).max(1e-6);
        let y_of = |v: f32| {
            let v = v.clamp(p.lo, p.hi);
            y0 as f32 + PANEL as f32 - 2.0 - (v - p.lo) / span * (PANEL as f32 - 4.0)
        };
        let curves = std::iter::once((p.column, [20, 70, 180]))
            .chain(p.overlay.map(|o| (o, [220, 110, 20])));
        for (column, colour) in curves {
            let mut prev: Option<(f32, f32)> = None;
            for i in 0..track.len() {
                let v = track.frame(i)[column];
                if !v.is_finite() {
                    prev = None;
                    continue;
                }
                let pt = (x_of(track.time(i)) as f32, y_of(v));
                if let Some(q) = prev {
                    c.line(q.0, q.1, pt.0, pt.1, colour, 1.6);
                }
                prev = Some(pt);
            }
        }
    }
    // Time axis.
    let ya = height - BOTTOM + 2;
    c.rect(LEFT, ya, width - RIGHT, ya + 1, ink);
    let mut t = (t0 * 10.0).ceil() / 10.0;
    while t <= t1 + 1e-9 {
        let x = x_of(t) as i64;
        c.rect(x, ya, x + 1, ya + 5, ink);
        let label = format!("{t:.1}");
        c.text(x - Canvas::text_width(&label) / 2, ya + 7, &label, ink);
        t += 0.1;
    }
    c.text(6, ya + 7, "time (s)", ink);
    c.save(path)
}
