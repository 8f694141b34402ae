//! Phone labels of articulography corpora: MOCHA-TIMIT's `.lab` files (`start end label`, seconds,
//! in the CSTR/MRPA phone set: `sil breath dh i s w @ z ii …`) are read with that phone set
//! mapped to IPA; any other label file goes to [`crate::phoneme::read_file`].

use std::path::Path;

use crate::error::{Error, Result};
use crate::phoneme::{read_file, ReadOptions, Segment, Timeline};

/// The CSTR (MRPA) phone set of MOCHA-TIMIT and its IPA equivalents (British English); `breath`
/// and `sil` are pauses.
pub const CSTR_PHONES: [(&str, &str); 48] = [
    ("sil", "_"),
    ("breath", "_"),
    ("p", "p"),
    ("b", "b"),
    ("t", "t"),
    ("d", "d"),
    ("k", "k"),
    ("g", "ɡ"),
    ("ch", "tʃ"),
    ("jh", "dʒ"),
    ("f", "f"),
    ("v", "v"),
    ("th", "θ"),
    ("dh", "ð"),
    ("s", "s"),
    ("z", "z"),
    ("sh", "ʃ"),
    ("zh", "ʒ"),
    ("h", "h"),
    ("m", "m"),
    ("n", "n"),
    ("ng", "ŋ"),
    ("l", "l"),
    ("r", "ɹ"),
    ("w", "w"),
    ("y", "j"),
    ("i", "ɪ"),
    ("ii", "iː"),
    ("iy", "i"),
    ("e", "e"),
    ("a", "æ"),
    ("aa", "ɑː"),
    ("o", "ɒ"),
    ("oo", "ɔː"),
    ("u", "ʊ"),
    ("uu", "uː"),
    ("uh", "ʌ"),
    ("@", "ə"),
    ("@@", "ɜː"),
    ("ei", "eɪ"),
    ("ai", "aɪ"),
    ("oi", "ɔɪ"),
    ("ou", "əʊ"),
    ("au", "aʊ"),
    ("i@", "ɪə"),
    ("e@", "eə"),
    ("u@", "ʊə"),
    ("a@", "ɑː"),
];

/// The IPA of a CSTR phone.
pub fn cstr_to_ipa(label: &str) -> Option<&'static str> {
    CSTR_PHONES
        .iter()
        .find(|(c, _)| *c == label)
        .map(|(_, i)| *i)
}

/// Parses `start end label` lines (seconds) whose labels are all CSTR phones, mapped to IPA;
/// `None` when the text is not of that form (another reader's).
pub fn parse_cstr_lab(name: &str, text: &str) -> Option<Result<Timeline>> {
    let mut rows = Vec::new();
    let mut breath = false;
    for (li, line) in text.lines().enumerate() {
        let f: Vec<&str> = line.split_whitespace().collect();
        if f.is_empty() {
            continue;
        }
        if f.len() != 3 {
            return None;
        }
        let (a, b) = (f[0].parse::<f64>().ok()?, f[1].parse::<f64>().ok()?);
        let ipa = cstr_to_ipa(f[2])?;
        breath |= f[2] == "breath" || f[2].contains('@') || f[2] == "ii" || f[2] == "uh";
        rows.push((li + 1, a, b, ipa));
    }
    // Only a file in this phone set's own symbols (not plain IPA/ARPAbet letters that happen to
    // be in it too).
    if rows.is_empty() || !breath {
        return None;
    }
    let mut t = Timeline::new();
    for (line, a, b, ipa) in rows {
        if let Err(e) = t.push(Segment::new(ipa, a, b)) {
            return Some(Err(Error::Parse {
                path: name.into(),
                message: format!("line {line}: {e}"),
            }));
        }
    }
    Some(Ok(t))
}

/// Reads a label file: a MOCHA/CSTR `.lab` by [`parse_cstr_lab`], anything else by
/// [`read_file`].
pub fn read_labels(path: &Path) -> Result<Timeline> {
    if path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("lab"))
    {
        let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
        if let Ok(text) = std::str::from_utf8(&bytes) {
            if let Some(t) = parse_cstr_lab(&path.display().to_string(), text) {
                return t;
            }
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
        let t = parse_cstr_lab("x.lab", text).unwrap().unwrap();
        for s in t.segments() {
            assert!(
                s.is_pause() || crate::phoneme::lookup(&s.phone).is_some(),
                "{}",
                s.phone
            );
        }
        assert!(t.segments()[0].is_pause());
        assert!(t.segments().iter().any(|s| s.phone == "ð"));
        // Plain ARPAbet-like labels without CSTR-only symbols go to the other readers.
        assert!(parse_cstr_lab("x.lab", "0 1 s\n1 2 t\n").is_none());
        let bad = "0 0.2 sil\n0.5 0.4 @\n";
        let e = parse_cstr_lab("x.lab", bad)
            .unwrap()
            .unwrap_err()
            .to_string();
        assert!(e.contains("x.lab") && e.contains("line 2"), "{e}");
    }
}
