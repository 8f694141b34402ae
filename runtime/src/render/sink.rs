//! Frame sinks: where rendered frames go (PNG still or sequence, Y4M, raw RGBA, MP4 through
//! ffmpeg). Every sink takes RGBA rows with an explicit stride, as [`Renderer`] produces them.
//!
//! [`Renderer`]: super::Renderer

use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use super::image::write_png;
use crate::error::{Error, Result};
use crate::pipeline::Staged;

pub use super::ffmpeg::{ffmpeg_program, Container, Mp4Sink, ALPHA_OUTPUTS, SUPPORTED_OUTPUTS};
pub use super::yuv::rgba_to_yuv420;

/// The shape and rate of a frame stream.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VideoFormat {
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// Frames per second, finite and positive.
    pub fps: f64,
}

impl VideoFormat {
    pub(super) fn check(&self, rgba: &[u8], stride: usize) -> Result<()> {
        let row = self.width as usize * 4;
        let need = stride * (self.height as usize).saturating_sub(1) + row;
        if stride < row || rgba.len() < need {
            return Err(Error::Invalid(format!(
                "{}x{} frame: {} bytes with stride {stride} is too short (need {need})",
                self.width,
                self.height,
                rgba.len()
            )));
        }
        Ok(())
    }

    /// The rate as a rational `(numerator, denominator)`: exact for whole numbers and the
    /// NTSC rates (29.97, 59.94, 23.976), else to a thousandth.
    pub fn rate(&self) -> (u64, u64) {
        let f = self.fps;
        if (f - f.round()).abs() < 1e-9 {
            return (f.round() as u64, 1);
        }
        for base in [24.0, 30.0, 60.0] {
            if (f - base * 1000.0 / 1001.0).abs() < 1e-3 {
                return (base as u64 * 1000, 1001);
            }
        }
        ((f * 1000.0).round() as u64, 1000)
    }
}

/// Something that takes a stream of frames. Sinks are `Send`: the frame driver writes them
/// on a thread of its own, beside the one that renders.
pub trait FrameSink: Send {
    /// Takes one frame: RGBA rows of the sink's [`VideoFormat`], `stride` bytes apart.
    fn write_frame(&mut self, rgba: &[u8], stride: usize) -> Result<()>;
    /// Flushes and closes the output (for MP4, waits for ffmpeg). Call once, at the end.
    fn finish(&mut self) -> Result<()>;
    /// Frames taken so far.
    fn frames_written(&self) -> u64;
}

/// One PNG file: takes exactly one frame.
#[derive(Debug)]
pub struct PngStill {
    path: PathBuf,
    format: VideoFormat,
    written: u64,
}

impl PngStill {
    /// A sink that writes `path` (overwritten).
    pub fn new(path: &Path, format: VideoFormat) -> PngStill {
        PngStill {
            path: path.to_path_buf(),
            format,
            written: 0,
        }
    }
}

impl FrameSink for PngStill {
    fn write_frame(&mut self, rgba: &[u8], stride: usize) -> Result<()> {
        self.format.check(rgba, stride)?;
        if self.written > 0 {
            return Err(Error::Invalid(format!(
                "{}: a PNG file holds one frame; give a directory for a sequence",
                self.path.display()
            )));
        }
        write_png_file(&self.path, self.format, rgba, stride)?;
        self.written = 1;
        Ok(())
    }
    fn finish(&mut self) -> Result<()> {
        Ok(())
    }
    fn frames_written(&self) -> u64 {
        self.written
    }
}

fn write_png_file(path: &Path, f: VideoFormat, rgba: &[u8], stride: usize) -> Result<()> {
    let file = std::fs::File::create(path).map_err(|e| Error::io(path, e))?;
    let mut w = BufWriter::new(file);
    write_png(&mut w, f.width, f.height, rgba, stride)?;
    w.flush().map_err(|e| Error::io(path, e))
}

/// A numbered PNG sequence `DIR/frame_00001.png`, `frame_00002.png`, … (first frame is 1).
#[derive(Debug)]
pub struct PngSequence {
    dir: PathBuf,
    format: VideoFormat,
    written: u64,
}

impl PngSequence {
    /// A sink that writes into `dir`, creating it if needed.
    pub fn new(dir: &Path, format: VideoFormat) -> Result<PngSequence> {
        std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
        Ok(PngSequence {
            dir: dir.to_path_buf(),
            format,
            written: 0,
        })
    }

    /// The file name of frame `index` (1-based): `frame_00001.png`.
    pub fn file_name(index: u64) -> String {
        format!("frame_{index:05}.png")
    }
}

impl FrameSink for PngSequence {
    fn write_frame(&mut self, rgba: &[u8], stride: usize) -> Result<()> {
        self.format.check(rgba, stride)?;
        let path = self.dir.join(Self::file_name(self.written + 1));
        write_png_file(&path, self.format, rgba, stride)?;
        self.written += 1;
        Ok(())
    }
    fn finish(&mut self) -> Result<()> {
        Ok(())
    }
    fn frames_written(&self) -> u64 {
        self.written
    }
}

/// YUV4MPEG2 (`C420jpeg`, BT.601 limited range, chroma averaged over 2×2 pixels) to a file
/// or standard output, for piping into ffmpeg or any encoder.
pub struct Y4mSink {
    out: Box<dyn Write + Send>,
    name: PathBuf,
    format: VideoFormat,
    written: u64,
    planes: Vec<u8>,
}

debug_fields!(Y4mSink {
    name,
    format,
    written
});

impl Y4mSink {
    /// A sink writing to `path`, or to standard output when `path` is `-`.
    pub fn create(path: &Path, format: VideoFormat) -> Result<Y4mSink> {
        let (out, name): (Box<dyn Write + Send>, PathBuf) = if path == Path::new("-") {
            (
                Box::new(BufWriter::new(std::io::stdout())),
                PathBuf::from("<stdout>"),
            )
        } else {
            let f = std::fs::File::create(path).map_err(|e| Error::io(path, e))?;
            (Box::new(BufWriter::new(f)), path.to_path_buf())
        };
        Ok(Self::to_writer(out, name, format))
    }

    /// A sink writing to `out`; `name` names it in errors.
    pub fn to_writer(out: Box<dyn Write + Send>, name: PathBuf, format: VideoFormat) -> Y4mSink {
        Y4mSink {
            out,
            name,
            format,
            written: 0,
            planes: Vec::new(),
        }
    }

    /// The stream header line.
    pub fn header(format: VideoFormat) -> String {
        let (n, d) = format.rate();
        format!(
            "YUV4MPEG2 W{} H{} F{n}:{d} Ip A1:1 C420jpeg XCOLORRANGE=LIMITED\n",
            format.width, format.height
        )
    }
}

impl FrameSink for Y4mSink {
    fn write_frame(&mut self, rgba: &[u8], stride: usize) -> Result<()> {
        self.format.check(rgba, stride)?;
        let io = |e| Error::io(&self.name, e);
        if self.written == 0 {
            self.out
                .write_all(Self::header(self.format).as_bytes())
                .map_err(io)?;
        }
        rgba_to_yuv420(
            self.format.width,
            self.format.height,
            rgba,
            stride,
            &mut self.planes,
        );
        self.out.write_all(b"FRAME\n").map_err(io)?;
        self.out.write_all(&self.planes).map_err(io)?;
        self.written += 1;
        Ok(())
    }
    fn finish(&mut self) -> Result<()> {
        self.out.flush().map_err(|e| Error::io(&self.name, e))
    }
    fn frames_written(&self) -> u64 {
        self.written
    }
}

/// Raw RGBA frames, tightly packed, one after another, no header.
pub struct RawSink {
    out: Box<dyn Write + Send>,
    name: PathBuf,
    format: VideoFormat,
    written: u64,
}

debug_fields!(RawSink { name });

impl RawSink {
    /// A sink writing to `path`.
    pub fn create(path: &Path, format: VideoFormat) -> Result<RawSink> {
        let f = std::fs::File::create(path).map_err(|e| Error::io(path, e))?;
        Ok(RawSink {
            out: Box::new(BufWriter::new(f)),
            name: path.to_path_buf(),
            format,
            written: 0,
        })
    }
}

impl FrameSink for RawSink {
    fn write_frame(&mut self, rgba: &[u8], stride: usize) -> Result<()> {
        self.format.check(rgba, stride)?;
        let row = self.format.width as usize * 4;
        for y in 0..self.format.height as usize {
            self.out
                .write_all(&rgba[y * stride..y * stride + row])
                .map_err(|e| Error::io(&self.name, e))?;
        }
        self.written += 1;
        Ok(())
    }
    fn finish(&mut self) -> Result<()> {
        self.out.flush().map_err(|e| Error::io(&self.name, e))
    }
    fn frames_written(&self) -> u64 {
        self.written
    }
}

/// What an output name asks for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kind {
    Stdout,
    Y4m,
    Raw,
    Still,
    Sequence,
    Video(Container),
}

fn kind_of(out: &Path) -> Result<Kind> {
    if out == Path::new("-") {
        return Ok(Kind::Stdout);
    }
    if out.is_dir() {
        return Ok(Kind::Sequence);
    }
    let ext = out
        .extension()
        .and_then(|e| e.to_str())
        .map(|e| e.to_ascii_lowercase());
    Ok(match ext.as_deref() {
        None => Kind::Sequence,
        Some("y4m") => Kind::Y4m,
        Some("rgba") | Some("raw") => Kind::Raw,
        Some("png") => Kind::Still,
        Some(e) => match Container::from_extension(e) {
            Some(c) => Kind::Video(c),
            None => {
                return Err(Error::Invalid(format!(
                "{}: `.{e}` is not an output this program writes; it writes {SUPPORTED_OUTPUTS}",
                out.display()
            )))
            }
        },
    })
}

/// Whether `out` names a folder of PNG frames (an existing folder, or a name without an
/// extension).
pub fn is_frame_folder(out: &Path) -> bool {
    kind_of(out).is_ok_and(|k| k == Kind::Sequence)
}

/// Whether an output of `kind` keeps alpha.
fn keeps_alpha(kind: Kind) -> bool {
    match kind {
        Kind::Raw | Kind::Still | Kind::Sequence => true,
        Kind::Video(c) => c.keeps_alpha(),
        Kind::Stdout | Kind::Y4m => false,
    }
}

fn sink_at(
    kind: Kind,
    path: &Path,
    format: VideoFormat,
    audio: Option<&Path>,
    alpha: bool,
) -> Result<Box<dyn FrameSink>> {
    Ok(match kind {
        Kind::Stdout => Box::new(Y4mSink::create(Path::new("-"), format)?),
        Kind::Y4m => Box::new(Y4mSink::create(path, format)?),
        Kind::Raw => Box::new(RawSink::create(path, format)?),
        Kind::Still => Box::new(PngStill::new(path, format)),
        Kind::Sequence => Box::new(PngSequence::new(path, format)?),
        Kind::Video(c) => Box::new(Mp4Sink::with_alpha(
            &ffmpeg_program(),
            path,
            format,
            audio,
            c,
            alpha,
        )?),
    })
}

/// Opens the sink an output name asks for, writing under a temporary name (see
/// [`crate::pipeline::output`]) and returning that [`Staged`] output for the caller to
/// commit with its companions (a video and its WAV as a pair) after [`FrameSink::finish`].
/// `None` for standard output. Names: `-` is Y4M on standard output; `.y4m` a Y4M file;
/// `.mp4`, `.mov`, `.mkv`, `.webm`, `.avi`, `.gif` a video through ffmpeg (with `audio`
/// muxed in where the container takes audio); `.rgba`/`.raw` raw frames; `.png` one still; an
/// existing folder or a name without an extension a PNG sequence; any other extension is
/// refused with the list of supported outputs.
///
/// When `alpha` (frames with a transparent background,
/// [`RenderSettings::transparent`](super::RenderSettings::transparent)) the output must keep
/// it (WebM as VP9 `yuva420p`, PNG, raw RGBA); any other is an error that names
/// `--background` and the outputs that keep alpha.
pub fn open_staged_sink_with_alpha(
    out: &Path,
    format: VideoFormat,
    audio: Option<&Path>,
    alpha: bool,
) -> Result<(Box<dyn FrameSink>, Option<Staged>)> {
    if !(format.fps.is_finite() && format.fps > 0.0) {
        return Err(Error::Invalid(format!(
            "frame rate {} must be a positive number",
            format.fps
        )));
    }
    let kind = kind_of(out)?;
    if alpha && !keeps_alpha(kind) {
        return Err(Error::Invalid(format!(
            "{}: {ALPHA_OUTPUTS}",
            out.display()
        )));
    }
    let staged = match kind {
        Kind::Stdout => None,
        Kind::Sequence => Some(Staged::folder(out)?),
        _ => Some(Staged::file(out)?),
    };
    let path = staged.as_ref().map_or(out, |s| s.path());
    let sink = sink_at(kind, path, format, audio, alpha)?;
    Ok((sink, staged))
}

/// A sink whose [`FrameSink::finish`] renames its staged output into place.
struct Committing {
    inner: Box<dyn FrameSink>,
    staged: Option<Staged>,
}

impl FrameSink for Committing {
    fn write_frame(&mut self, rgba: &[u8], stride: usize) -> Result<()> {
        self.inner.write_frame(rgba, stride)
    }
    fn finish(&mut self) -> Result<()> {
        self.inner.finish()?;
        match self.staged.take() {
            Some(s) => s.commit(),
            None => Ok(()),
        }
    }
    fn frames_written(&self) -> u64 {
        self.inner.frames_written()
    }
}

/// Opens the sink an output name asks for (the names of [`open_staged_sink_with_alpha`]); the output
/// appears under its name only when [`FrameSink::finish`] succeeds (a failed or dropped sink
/// leaves the previous file as it was).
pub fn open_sink(
    out: &Path,
    format: VideoFormat,
    audio: Option<&Path>,
) -> Result<Box<dyn FrameSink>> {
    open_sink_with_alpha(out, format, audio, false)
}

/// [`open_sink`] keeping alpha when `alpha` (see [`open_staged_sink_with_alpha`]).
pub fn open_sink_with_alpha(
    out: &Path,
    format: VideoFormat,
    audio: Option<&Path>,
    alpha: bool,
) -> Result<Box<dyn FrameSink>> {
    let (inner, staged) = open_staged_sink_with_alpha(out, format, audio, alpha)?;
    Ok(Box::new(Committing { inner, staged }))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fmt(w: u32, h: u32) -> VideoFormat {
        VideoFormat {
            width: w,
            height: h,
            fps: 25.0,
        }
    }

    #[test]
    fn y4m_stream_has_header_and_frames() {
        let dir = std::env::temp_dir().join(format!("th_y4m_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("a.y4m");
        let f = fmt(4, 2);
        let mut s = Y4mSink::create(&path, f).unwrap();
        let frame = vec![200u8; 4 * 2 * 4];
        for _ in 0..3 {
            s.write_frame(&frame, 16).unwrap();
        }
        s.finish().unwrap();
        drop(s);
        let bytes = std::fs::read(&path).unwrap();
        let header = Y4mSink::header(f);
        assert!(bytes.starts_with(header.as_bytes()));
        assert!(header.contains("W4 H2 F25:1"));
        assert_eq!(bytes.len(), header.len() + 3 * (6 + 8 + 2 + 2));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn short_frames_and_bad_rates_are_errors() {
        let mut s = PngStill::new(Path::new("/nonexistent/x.png"), fmt(4, 4));
        assert!(s.write_frame(&[0; 10], 16).is_err());
        let e = open_sink(
            Path::new("x.y4m"),
            VideoFormat {
                fps: 0.0,
                ..fmt(4, 4)
            },
            None,
        );
        assert!(e.is_err());
    }

    #[test]
    fn transparent_frames_need_an_output_that_keeps_alpha() {
        for out in ["x.mp4", "x.y4m", "-", "x.gif", "x.mov"] {
            let e = open_staged_sink_with_alpha(Path::new(out), fmt(4, 4), None, true)
                .err()
                .unwrap_or_else(|| panic!("{out} accepted"))
                .to_string();
            assert!(
                e.contains("--background") && e.contains("webm"),
                "{out}: {e}"
            );
        }
    }

    #[test]
    fn rates_are_rational() {
        assert_eq!(fmt(1, 1).rate(), (25, 1));
        let ntsc = VideoFormat {
            fps: 30000.0 / 1001.0,
            ..fmt(1, 1)
        };
        assert_eq!(ntsc.rate(), (30000, 1001));
    }

    #[test]
    fn missing_ffmpeg_is_a_clear_error() {
        let program = Path::new("/nonexistent/ffmpeg-for-test");
        let e = Mp4Sink::with_program(program, Path::new("/tmp/th_never.mp4"), fmt(4, 4), None)
            .unwrap_err();
        let msg = e.to_string();
        assert!(msg.contains("ffmpeg") && msg.contains("install"), "{msg}");
    }
}
