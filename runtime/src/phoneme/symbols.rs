//! Converters from the ASCII phone alphabets of label files and TTS engines to IPA: X-SAMPA
//! (and the SAMPA of MBROLA voices), ARPAbet (CMU and TIMIT) and eSpeak NG's phoneme mnemonics.
//!
//! Each converter returns IPA phone symbols (one label may stand for several phones, as eSpeak's
//! `@L` for /əl/); a symbol it does not know is passed through unchanged, so that the
//! coarticulation stage can fall back by features and report it once.

use super::inventory::{is_pause, lookup, PAUSE};

/// Which alphabet a label is written in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum SymbolSet {
    /// Decide per label: IPA if it is a known IPA phone, then ARPAbet (letters with an optional
    /// stress digit, as `AA1`), then X-SAMPA.
    #[default]
    Auto,
    /// IPA (what `espeak-ng --ipa` prints).
    Ipa,
    /// X-SAMPA, or SAMPA.
    XSampa,
    /// ARPAbet (CMU dictionary, TIMIT).
    Arpabet,
    /// eSpeak NG phoneme mnemonics (`espeak-ng -x`).
    Espeak,
    /// The CSTR "mrpa" phone set of MOCHA-TIMIT and Festival's British voices (`ii`, `uh`,
    /// `@@`, `ou`, `sil`, `breath`).
    Mocha,
}

impl SymbolSet {
    /// Parses `auto`, `ipa`, `x-sampa` (`xsampa`, `sampa`), `arpabet`, `espeak`, `mocha`
    /// (`mrpa`, `cstr`).
    pub fn from_name(name: &str) -> Option<SymbolSet> {
        Some(match name.to_ascii_lowercase().as_str() {
            "auto" => SymbolSet::Auto,
            "ipa" => SymbolSet::Ipa,
            "x-sampa" | "xsampa" | "sampa" => SymbolSet::XSampa,
            "arpabet" => SymbolSet::Arpabet,
            "espeak" => SymbolSet::Espeak,
            "mocha" | "mrpa" | "cstr" => SymbolSet::Mocha,
            _ => return None,
        })
    }

    /// Converts one label to IPA phone symbols (pauses become [`PAUSE`]).
    pub fn to_ipa(self, label: &str) -> Vec<String> {
        let label = label.trim();
        if is_pause(label) {
            return vec![PAUSE.to_string()];
        }
        match self {
            SymbolSet::Ipa => vec![label.to_string()],
            SymbolSet::XSampa => xsampa_to_ipa(label),
            SymbolSet::Arpabet => arpabet_to_ipa(label),
            SymbolSet::Espeak => espeak_to_ipa(label),
            SymbolSet::Mocha => mocha_to_ipa(label),
            SymbolSet::Auto => {
                if lookup(label).is_some() {
                    vec![label.to_string()]
                } else if let Some(ipa) = arpabet_symbol(label) {
                    vec![ipa.to_string()]
                } else {
                    xsampa_to_ipa(label)
                }
            }
        }
    }
}

/// X-SAMPA symbols and their IPA, longest first within each initial.
const XSAMPA: &[(&str, &str)] = &[
    ("r\\`", "ɻ"),
    ("tS", "tʃ"),
    ("dZ", "dʒ"),
    ("ts", "ts"),
    ("dz", "dz"),
    ("@`", "ɚ"),
    ("3`", "ɝ"),
    ("r\\", "ɹ"),
    ("r`", "ɽ"),
    ("s`", "ʂ"),
    ("z`", "ʐ"),
    ("t`", "ʈ"),
    ("d`", "ɖ"),
    ("n`", "ɳ"),
    ("l`", "ɭ"),
    ("x\\", "ɧ"),
    ("s\\", "ɕ"),
    ("z\\", "ʑ"),
    ("j\\", "ʝ"),
    ("h\\", "ɦ"),
    ("v\\", "ʋ"),
    ("M\\", "ɰ"),
    ("L\\", "ʟ"),
    ("N\\", "ɴ"),
    ("R\\", "ʀ"),
    ("G\\", "ɢ"),
    ("X\\", "ħ"),
    ("?\\", "ʕ"),
    ("I\\", "ᵻ"),
    ("a", "a"),
    ("A", "ɑ"),
    ("{", "æ"),
    ("6", "ɐ"),
    ("Q", "ɒ"),
    ("E", "ɛ"),
    ("@", "ə"),
    ("3", "ɜ"),
    ("I", "ɪ"),
    ("O", "ɔ"),
    ("2", "ø"),
    ("9", "œ"),
    ("&", "ɶ"),
    ("U", "ʊ"),
    ("}", "ʉ"),
    ("V", "ʌ"),
    ("Y", "ʏ"),
    ("1", "ɨ"),
    ("8", "ɵ"),
    ("7", "ɤ"),
    ("M", "ɯ"),
    ("B", "β"),
    ("C", "ç"),
    ("D", "ð"),
    ("G", "ɣ"),
    ("H", "ɥ"),
    ("J", "ɲ"),
    ("K", "ɬ"),
    ("L", "ʎ"),
    ("N", "ŋ"),
    ("R", "ʁ"),
    ("S", "ʃ"),
    ("T", "θ"),
    ("W", "ʍ"),
    ("X", "χ"),
    ("Z", "ʒ"),
    ("?", "ʔ"),
    ("4", "ɾ"),
    ("5", "ɫ"),
    ("P", "ʋ"),
    ("F", "ɱ"),
    ("g", "ɡ"),
];

/// Greedy longest-match tokeniser over an ASCII table; letters not in the table pass through
/// one by one (`p`, `t`, `k`, `s` are the same in every alphabet). Length `:` attaches to the
/// preceding phone as `ː`; stress marks are dropped.
fn tokenize(label: &str, table: &[(&str, &str)], stress: &[char]) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    let chars: Vec<char> = label.chars().collect();
    let mut i = 0;
    'outer: while i < chars.len() {
        let ch = chars[i];
        if stress.contains(&ch) || ch.is_whitespace() {
            i += 1;
            continue;
        }
        if ch == ':' {
            if let Some(last) = out.last_mut() {
                last.push('ː');
            }
            i += 1;
            continue;
        }
        for len in (1..=3).rev() {
            if i + len > chars.len() {
                continue;
            }
            let s: String = chars[i..i + len].iter().collect();
            if let Some((_, ipa)) = table.iter().find(|(k, _)| *k == s) {
                out.push(ipa.to_string());
                i += len;
                continue 'outer;
            }
        }
        out.push(ch.to_string());
        i += 1;
    }
    out
}

/// Converts an X-SAMPA (or SAMPA) label to IPA phone symbols.
pub fn xsampa_to_ipa(label: &str) -> Vec<String> {
    tokenize(label, XSAMPA, &['"', '%'])
}

/// ARPAbet symbols (CMU dictionary and TIMIT) and their IPA.
const ARPABET: &[(&str, &str)] = &[
    ("AA", "ɑ"),
    ("AE", "æ"),
    ("AH", "ʌ"),
    ("AO", "ɔ"),
    ("AW", "aʊ"),
    ("AX", "ə"),
    ("AXR", "ɚ"),
    ("AY", "aɪ"),
    ("EH", "ɛ"),
    ("ER", "ɝ"),
    ("EY", "eɪ"),
    ("IH", "ɪ"),
    ("IX", "ɨ"),
    ("IY", "i"),
    ("OW", "oʊ"),
    ("OY", "ɔɪ"),
    ("UH", "ʊ"),
    ("UW", "u"),
    ("UX", "ʉ"),
    ("B", "b"),
    ("CH", "tʃ"),
    ("D", "d"),
    ("DH", "ð"),
    ("DX", "ɾ"),
    ("EL", "l"),
    ("EM", "m"),
    ("EN", "n"),
    ("F", "f"),
    ("G", "ɡ"),
    ("HH", "h"),
    ("H", "h"),
    ("JH", "dʒ"),
    ("K", "k"),
    ("L", "l"),
    ("M", "m"),
    ("N", "n"),
    ("NG", "ŋ"),
    ("NX", "n"),
    ("P", "p"),
    ("Q", "ʔ"),
    ("R", "ɹ"),
    ("S", "s"),
    ("SH", "ʃ"),
    ("T", "t"),
    ("TH", "θ"),
    ("V", "v"),
    ("W", "w"),
    ("WH", "ʍ"),
    ("Y", "j"),
    ("Z", "z"),
    ("ZH", "ʒ"),
];

/// One ARPAbet symbol (case-insensitive, stress digit 0–2 allowed; `AH0` and `ER0` are the
/// reduced /ə ɚ/), or `None`.
pub fn arpabet_symbol(label: &str) -> Option<&'static str> {
    let upper = label.trim().to_ascii_uppercase();
    let (base, digit) = match upper.as_bytes().last() {
        Some(b'0'..=b'2') => (&upper[..upper.len() - 1], upper.as_bytes().last().copied()),
        _ => (upper.as_str(), None),
    };
    match (base, digit) {
        ("AH", Some(b'0')) => return Some("ə"),
        ("ER", Some(b'0')) => return Some("ɚ"),
        _ => {}
    }
    ARPABET.iter().find(|(k, _)| *k == base).map(|(_, v)| *v)
}

/// Converts an ARPAbet label (one symbol, or several separated by spaces) to IPA.
pub fn arpabet_to_ipa(label: &str) -> Vec<String> {
    label
        .split_whitespace()
        .map(|s| {
            if is_pause(s) {
                PAUSE.to_string()
            } else {
                arpabet_symbol(s).map_or_else(|| s.to_string(), str::to_string)
            }
        })
        .collect()
}

/// eSpeak NG phoneme mnemonics (as `espeak-ng -x` prints them and as its phoneme tables name
/// them, for English and Swedish) and their IPA.
const ESPEAK: &[(&str, &str)] = &[
    ("aI@", "aɪ"),
    ("aU@", "aʊ"),
    ("i@3", "ɪə"),
    ("@L", "əl"),
    ("@2", "ə"),
    ("@5", "ə"),
    ("3:", "ɜː"),
    ("A:", "ɑː"),
    ("A@", "ɑː"),
    ("A#", "ɑ"),
    ("a#", "ɐ"),
    ("a2", "a"),
    ("aa", "a"),
    ("E2", "ɛ"),
    ("E3", "æ"),
    ("E-", "ə"),
    ("E#", "ɛ"),
    ("e@", "eə"),
    ("I2", "ɪ"),
    ("I#", "ᵻ"),
    ("i@", "ɪə"),
    ("O:", "ɔː"),
    ("O@", "ɔː"),
    ("o@", "ɔː"),
    ("O2", "ɔ"),
    ("02", "ɒ"),
    ("U@", "ʊə"),
    ("u-", "ʉ"),
    ("aI", "aɪ"),
    ("aU", "aʊ"),
    ("eI", "eɪ"),
    ("OI", "ɔɪ"),
    ("oU", "oʊ"),
    ("IR", "ɪ"),
    ("VR", "ʌ"),
    ("tS", "tʃ"),
    ("dZ", "dʒ"),
    ("t#", "ɾ"),
    ("t.", "ʈ"),
    ("d.", "ɖ"),
    ("n.", "ɳ"),
    ("s.", "ʂ"),
    ("l.", "ɭ"),
    ("r.", "ɽ"),
    ("sx", "ɧ"),
    ("s;", "ɕ"),
    ("l/", "l"),
    ("r/", "ɹ"),
    ("r-", "ɹ"),
    ("n-", "n"),
    ("m-", "m"),
    ("@", "ə"),
    ("3", "ɜ"),
    ("a", "a"),
    ("A", "ɑ"),
    ("E", "ɛ"),
    ("I", "ɪ"),
    ("0", "ɒ"),
    ("O", "ɔ"),
    ("U", "ʊ"),
    ("V", "ʌ"),
    ("Y", "ø"),
    ("W", "œ"),
    ("8", "ɵ"),
    ("&", "æ"),
    ("T", "θ"),
    ("D", "ð"),
    ("S", "ʃ"),
    ("Z", "ʒ"),
    ("N", "ŋ"),
    ("C", "ç"),
    ("J", "ɲ"),
    ("?", "ʔ"),
    ("g", "ɡ"),
];

/// Converts an eSpeak NG mnemonic string (`k'at@n`, `S'3:tS`) to IPA phone symbols. Stress
/// marks (`'` `,` `=`) and word/syllable marks are dropped; `:` marks length.
pub fn espeak_to_ipa(label: &str) -> Vec<String> {
    let mut out = Vec::new();
    for tok in tokenize(label, ESPEAK, &['\'', ',', '=', '%', '_', '|']) {
        // Table entries may stand for two phones (`@L` → /ə l/).
        if tok == "əl" {
            out.push("ə".to_string());
            out.push("l".to_string());
        } else {
            out.push(tok);
        }
    }
    out
}

/// The CSTR "mrpa" phone set (MOCHA-TIMIT's labels, Festival's British English voices) and its
/// IPA. `iy` is MOCHA's unstressed final /i/ ("easy"); `breath` is silence for articulation.
const MOCHA: &[(&str, &str)] = &[
    ("uh", "ʌ"),
    ("e", "ɛ"),
    ("a", "æ"),
    ("o", "ɒ"),
    ("u", "ʊ"),
    ("aa", "ɑː"),
    ("ii", "iː"),
    ("iy", "i"),
    ("oo", "ɔː"),
    ("@@", "ɜː"),
    ("i", "ɪ"),
    ("uu", "uː"),
    ("@", "ə"),
    ("ei", "eɪ"),
    ("ai", "aɪ"),
    ("oi", "ɔɪ"),
    ("ou", "əʊ"),
    ("au", "aʊ"),
    ("i@", "ɪə"),
    ("e@", "eə"),
    ("u@", "ʊə"),
    ("p", "p"),
    ("t", "t"),
    ("k", "k"),
    ("b", "b"),
    ("d", "d"),
    ("g", "ɡ"),
    ("s", "s"),
    ("z", "z"),
    ("sh", "ʃ"),
    ("zh", "ʒ"),
    ("f", "f"),
    ("v", "v"),
    ("th", "θ"),
    ("dh", "ð"),
    ("ch", "tʃ"),
    ("jh", "dʒ"),
    ("h", "h"),
    ("m", "m"),
    ("n", "n"),
    ("ng", "ŋ"),
    ("l", "l"),
    ("r", "ɹ"),
    ("w", "w"),
    ("y", "j"),
    ("breath", PAUSE),
];

/// Whether `label` is a symbol of the MOCHA/CSTR (mrpa) phone set (pauses count).
pub fn is_mocha_symbol(label: &str) -> bool {
    let l = label.trim().to_ascii_lowercase();
    is_pause(&l) || MOCHA.iter().any(|(k, _)| *k == l)
}

/// Converts one MOCHA/CSTR (mrpa) label to IPA; a symbol it does not know passes through.
pub fn mocha_to_ipa(label: &str) -> Vec<String> {
    let l = label.trim().to_ascii_lowercase();
    if is_pause(&l) {
        return vec![PAUSE.to_string()];
    }
    match MOCHA.iter().find(|(k, _)| *k == l) {
        Some((_, ipa)) => vec![ipa.to_string()],
        None => vec![label.trim().to_string()],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn xsampa_examples() {
        assert_eq!(xsampa_to_ipa("tS"), ["tʃ"]);
        assert_eq!(xsampa_to_ipa("A:"), ["ɑː"]);
        assert_eq!(xsampa_to_ipa("\"{bI"), ["æ", "b", "ɪ"]);
        assert_eq!(xsampa_to_ipa("x\\"), ["ɧ"]);
        assert_eq!(xsampa_to_ipa("s`"), ["ʂ"]);
        assert_eq!(xsampa_to_ipa("r\\"), ["ɹ"]);
    }

    #[test]
    fn arpabet_examples() {
        assert_eq!(arpabet_symbol("AA1"), Some("ɑ"));
        assert_eq!(arpabet_symbol("ah0"), Some("ə"));
        assert_eq!(arpabet_symbol("AH1"), Some("ʌ"));
        assert_eq!(arpabet_to_ipa("HH AH0 L OW1"), ["h", "ə", "l", "oʊ"]);
        assert_eq!(arpabet_symbol("XX"), None);
    }

    #[test]
    fn espeak_examples() {
        assert_eq!(espeak_to_ipa("k'at@n"), ["k", "a", "t", "ə", "n"]);
        assert_eq!(espeak_to_ipa("tS'3:tS"), ["tʃ", "ɜː", "tʃ"]);
        assert_eq!(espeak_to_ipa("b'aUn"), ["b", "aʊ", "n"]);
        assert_eq!(espeak_to_ipa("sx'u-"), ["ɧ", "ʉ"]);
        assert_eq!(espeak_to_ipa("b'0t@L"), ["b", "ɒ", "t", "ə", "l"]);
    }

    #[test]
    fn mocha_examples() {
        let seq: Vec<String> = "dh i s w @ z ii z iy f @ r uh s sil breath @@ ou"
            .split(' ')
            .flat_map(mocha_to_ipa)
            .collect();
        assert_eq!(
            seq,
            [
                "ð", "ɪ", "s", "w", "ə", "z", "iː", "z", "i", "f", "ə", "ɹ", "ʌ", "s", PAUSE,
                PAUSE, "ɜː", "əʊ"
            ]
        );
        assert_eq!(SymbolSet::from_name("mocha"), Some(SymbolSet::Mocha));
        for (_, ipa) in MOCHA {
            assert!(lookup(ipa).is_some(), "{ipa}");
        }
    }

    #[test]
    fn auto_prefers_ipa_then_arpabet_then_xsampa() {
        assert_eq!(SymbolSet::Auto.to_ipa("ɑː"), ["ɑː"]);
        assert_eq!(SymbolSet::Auto.to_ipa("AA1"), ["ɑ"]);
        assert_eq!(SymbolSet::Auto.to_ipa("SH"), ["ʃ"]);
        assert_eq!(SymbolSet::Auto.to_ipa("{"), ["æ"]);
        assert_eq!(SymbolSet::Auto.to_ipa("sil"), [PAUSE]);
        // Every converted symbol of the tables is in the inventory.
        for (_, ipa) in XSAMPA.iter().chain(ARPABET).chain(ESPEAK) {
            for s in crate::phoneme::split_ipa(ipa) {
                assert!(lookup(&s).is_some(), "{ipa}");
            }
        }
    }
}
