//! Bounds on sizes that come from input files, checked before anything is allocated, so that
//! no file (or `/dev/zero` given as one) makes a command grow without bound or run for days.
//! docs/formats.md ("Bounds") lists them with the reasons.

use std::io::Read;
use std::path::Path;

use crate::error::{Error, Result};

/// The most bytes a text input file (labels, tracks, mappings, layouts) may have: 256 MiB,
/// several hours of the densest track a user writes.
pub const MAX_TEXT_FILE_BYTES: u64 = 256 << 20;
/// The most bytes a marker or EMA recording (text) may have: 2 GiB, about 1.5 h of 60 markers
/// at 200 Hz.
pub const MAX_RECORDING_FILE_BYTES: u64 = 2 << 30;
/// The most bytes a binary input file (WAV, .glb, .obj, .obj.xz, and an .xz's decompressed
/// contents) may have: 2 GiB (6 h of 48 kHz 16-bit mono audio).
pub const MAX_BINARY_FILE_BYTES: u64 = 2 << 30;
/// The latest time an input file may name (a label's end, a track's last frame, a WAV's
/// duration), seconds: 24 h.
pub const MAX_TIME_S: f64 = 86_400.0;
/// The highest WAV sample rate, Hz.
pub const MAX_SAMPLE_RATE: u32 = 1_000_000;

/// Reads at most `limit` bytes of `path`; a longer file (or an endless one such as
/// `/dev/zero`) is an error naming the file and the limit, found after reading `limit + 1`
/// bytes at most.
pub fn read_file(path: &Path, limit: u64) -> Result<Vec<u8>> {
    let file = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    let hint = file.metadata().map(|m| m.len()).unwrap_or(0);
    if hint > limit {
        return Err(too_long(path, limit));
    }
    let mut bytes = Vec::with_capacity(hint as usize);
    file.take(limit + 1)
        .read_to_end(&mut bytes)
        .map_err(|e| Error::io(path, e))?;
    if bytes.len() as u64 > limit {
        return Err(too_long(path, limit));
    }
    Ok(bytes)
}

/// Reads a text input file (at most [`MAX_TEXT_FILE_BYTES`]).
pub fn read_text_file(path: &Path) -> Result<Vec<u8>> {
    read_file(path, MAX_TEXT_FILE_BYTES)
}

/// Reads a binary input file (at most [`MAX_BINARY_FILE_BYTES`]).
pub fn read_binary_file(path: &Path) -> Result<Vec<u8>> {
    read_file(path, MAX_BINARY_FILE_BYTES)
}

fn too_long(path: &Path, limit: u64) -> Error {
    Error::parse(
        path,
        format!(
            "the file is longer than {} MiB, the most an input file of this kind may have",
            limit >> 20
        ),
    )
}

/// Checks that a time `t` (seconds) read from an input is at most [`MAX_TIME_S`]; `what`
/// says what it is (`"end time"`).
pub fn check_time(t: f64, what: &str) -> std::result::Result<(), String> {
    if t > MAX_TIME_S {
        return Err(format!(
            "{what} {t} s is past {MAX_TIME_S} s (24 h), the latest time an input may name"
        ));
    }
    Ok(())
}

/// A growing buffer that refuses to hold more than a limit (for decompressed data): a write
/// past it fails with an error naming the limit.
#[derive(Debug, Default)]
pub struct Bounded {
    /// The bytes written so far.
    pub bytes: Vec<u8>,
    limit: u64,
}

impl Bounded {
    /// An empty buffer holding at most `limit` bytes.
    pub fn new(limit: u64) -> Bounded {
        Bounded {
            bytes: Vec::new(),
            limit,
        }
    }
}

impl std::io::Write for Bounded {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        if (self.bytes.len() + buf.len()) as u64 > self.limit {
            return Err(std::io::Error::other(format!(
                "the decompressed data is longer than {} MiB",
                self.limit >> 20
            )));
        }
        self.bytes.extend_from_slice(buf);
        Ok(buf.len())
    }

    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn endless_and_long_files_stop_at_the_limit() {
        let e = read_file(Path::new("/dev/zero"), 1 << 20)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("/dev/zero") && e.contains("longer than 1 MiB"),
            "{e}"
        );
        let e = read_text_file(Path::new("/dev/zero"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("longer than 256 MiB"), "{e}");
        let p = std::env::temp_dir().join(format!("th-limits-{}", std::process::id()));
        std::fs::write(&p, vec![b'a'; 1000]).unwrap();
        assert_eq!(read_file(&p, 1000).unwrap().len(), 1000);
        assert!(read_file(&p, 999).is_err());
        let _ = std::fs::remove_file(&p);
        assert!(check_time(86_400.0, "t").is_ok());
        assert!(check_time(1e9, "end time")
            .unwrap_err()
            .contains("end time 1000000000 s"));
    }

    /// Label files and tracks naming times past 24 h are errors naming the line, in every
    /// label format; a 1e300 ms phone is one, not a 0-frame track.
    #[test]
    fn hostile_times_in_labels_and_tracks_are_errors() {
        use crate::phoneme::{read_bytes, Format, ReadOptions};
        let o = ReadOptions::default();
        let tg = |xmax: &str, end: &str| {
            format!(
                "File type = \"ooTextFile\"\nObject class = \"TextGrid\"\n\nxmin = 0\nxmax = {xmax}\n\
                 tiers? <exists>\nsize = 1\nitem []:\n    item [1]:\n        class = \"IntervalTier\"\n\
                 name = \"phones\"\n        xmin = 0\n        xmax = {xmax}\n        intervals: size = 1\n\
                 intervals [1]:\n            xmin = 0\n            xmax = {end}\n            text = \"a\"\n"
            )
        };
        for (name, text, format, line) in [
            ("a.pho", "_ 50\na 1e12\n".to_string(), Format::Pho, "line 2"),
            ("b.pho", "a 1e300\n".to_string(), Format::Pho, "line 1"),
            ("c.lab", "0 0.1 a\n0.1 1000000000 b\n".to_string(), Format::Lab, "line 2"),
            ("d.TextGrid", tg("1e9", "1e9"), Format::TextGrid, "line "),
            (
                "e.json",
                r#"{"format":"talkinghead-timeline","version":1,"segments":[{"phone":"a","start":0,"end":1e9}]}"#
                    .to_string(),
                Format::Json,
                "segment 1",
            ),
        ] {
            let e = read_bytes(name, text.as_bytes(), format, &o).unwrap_err().to_string();
            assert!(
                e.starts_with(&format!("{name}: {line}")) && e.contains("24 h"),
                "{e}"
            );
        }
        // A header claiming 1e9 s over short intervals is harmless: the timeline ends with them.
        let t = read_bytes(
            "f.TextGrid",
            tg("1e9", "0.5").as_bytes(),
            Format::TextGrid,
            &o,
        )
        .unwrap();
        assert!((t.end() - 0.5).abs() < 1e-9);
        let e = crate::track::read_tsv("t.tsv", "time\tjaw_open\n1e9\t0.5\n")
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("t.tsv: line 2: time 1000000000 s") && e.contains("24 h"),
            "{e}"
        );
        let e = crate::track::read_tsv("r.tsv", "# rate_hz 1e-6\ntime\tjaw_open\n0\t0.5\n")
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("r.tsv: line 3: the track's end") && e.contains("24 h"),
            "{e}"
        );
    }
}
