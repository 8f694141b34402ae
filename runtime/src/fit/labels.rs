//! Phone labels of articulography corpora: MOCHA-TIMIT's `.lab` files (`start end label`, seconds,
//! in the CSTR/MRPA phone set: `sil breath dh i s w @ z ii …`) are read with that phone set
//! mapped to IPA; any other label file goes to [`crate::phoneme::read_file`].

use std::path::Path;

use crate::error::Result;
use crate::phoneme::symbols::is_mocha_symbol;
use crate::phoneme::{read_bytes, read_file, Format, ReadOptions, SymbolSet, Timeline};

/// Whether `text` is a MOCHA/CSTR `.lab`: `start end label` lines (seconds), or an xlabel file
/// as the original MOCHA-TIMIT distribution has them (`END COLOUR LABEL` after a `#` line),
/// whose labels are all of the CSTR phone set, with at least one symbol only that set has
/// (`breath`, `@`, `ii`, `uh`), so that plain IPA or ARPAbet labels that happen to be in it too go
/// to the other readers.
pub fn is_cstr_lab(text: &str) -> bool {
    if crate::phoneme::lab::xlabel_body(text).is_some() {
        return crate::phoneme::lab::parse(text).is_ok_and(|l| {
            l.labels.iter().all(|r| is_mocha_symbol(&r.label))
                && l.labels.iter().any(|r| cstr_only(&r.label))
        });
    }
    let mut own = false;
    for line in text.lines() {
        let f: Vec<&str> = line.split_whitespace().collect();
        if f.is_empty() {
            continue;
        }
        if f.len() != 3
            || f[0].parse::<f64>().is_err()
            || f[1].parse::<f64>().is_err()
            || !is_mocha_symbol(f[2])
        {
            return false;
        }
        own |= cstr_only(f[2]);
    }
    own
}

/// A symbol only the CSTR phone set has among the alphabets read.
fn cstr_only(s: &str) -> bool {
    s == "breath" || s.contains('@') || s == "ii" || s == "uh"
}

/// Reads a label file: a MOCHA/CSTR `.lab` (see [`is_cstr_lab`]) with the CSTR phone set
/// ([`SymbolSet::Mocha`]), anything else by [`read_file`] with the format's own alphabet.
pub fn read_labels(path: &Path) -> Result<Timeline> {
    if path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("lab"))
    {
        let bytes = crate::limits::read_text_file(path)?;
        if std::str::from_utf8(&bytes).is_ok_and(is_cstr_lab) {
            let options = ReadOptions {
                symbols: Some(SymbolSet::Mocha),
                ..Default::default()
            };
            return read_bytes(&path.display().to_string(), &bytes, Format::Lab, &options);
        }
    }
    read_file(path, None, &ReadOptions::default())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mocha_labels_map_to_known_phones() {
        let text = "0 0.25 sil\n0.25 0.28 breath\n0.28 0.35 sil\n0.35 0.42 dh\n0.42 0.5 i\n0.5 0.61 s\n0.61 0.64 w\n0.64 0.68 @\n0.68 0.75 z\n0.75 0.92 ii\n1.35 1.42 uh\n1.42 1.67 s\n1.67 2.2 sil\n";
        assert!(is_cstr_lab(text));
        let dir = std::env::temp_dir().join(format!("th-cstr-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("x.lab");
        std::fs::write(&p, text).unwrap();
        let t = read_labels(&p).unwrap();
        for s in t.segments() {
            assert!(
                s.is_pause() || crate::phoneme::lookup(&s.phone).is_some(),
                "{}",
                s.phone
            );
        }
        assert!(t.segments()[0].is_pause());
        assert!(t.segments().iter().any(|s| s.phone == "ð"));
        assert!(t.segments().iter().any(|s| s.phone == "ʌ"));
        // Plain ARPAbet-like labels without CSTR-only symbols go to the other readers.
        assert!(!is_cstr_lab("0 1 s\n1 2 t\n"));
        std::fs::write(&p, "0 0.2 sil\n0.5 0.4 @\n").unwrap();
        let e = read_labels(&p).unwrap_err().to_string();
        assert!(e.contains("x.lab") && e.contains("line 2"), "{e}");
        // The original distribution's xlabel files: the same phones, end times.
        let xlabel = "signal fsew0_001\ntype 0\ncolor 121\nseparator ;\nnfields 1\n#\n  0.25 26 sil\n  0.35 26 dh\n  0.42 26 @\n  0.5 26 ii\n  0.9 26 breath\n";
        assert!(is_cstr_lab(xlabel));
        std::fs::write(&p, xlabel).unwrap();
        let t = read_labels(&p).unwrap();
        let phones: Vec<&str> = t.segments().iter().map(|s| s.phone.as_str()).collect();
        assert_eq!(phones[1..4], ["ð", "ə", "iː"], "{phones:?}");
        assert!(t.segments()[0].is_pause() && t.segments()[4].is_pause());
        assert!((t.segments()[2].start - 0.35).abs() < 1e-12);
        std::fs::remove_dir_all(&dir).ok();
    }
}
