//! The phone inventory in IPA, with articulatory features, covering Swedish and English as
//! eSpeak NG 1.51 emits them with its IPA flag (`espeak-ng --ipa`), plus the common IPA symbols
//! of label files.
//!
//! A phone is named by its base IPA symbol (`a`, `tʃ`, `aʊ`); length (`ː`) is a feature of a
//! segment, not a separate phone. [`lookup`] normalises what readers meet (stress marks, tie
//! bars, length marks, diacritics, eSpeak's `sx` for /ɧ/, ASCII `g`).

/// Place of articulation of a consonant.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Place {
    /// Both lips (/p b m/).
    Bilabial,
    /// Lower lip and upper teeth (/f v/).
    Labiodental,
    /// Tongue tip at the teeth (/θ ð/).
    Dental,
    /// Tongue tip or blade at the alveolar ridge (/t d n s z l/).
    Alveolar,
    /// Blade behind the ridge (/ʃ ʒ tʃ dʒ/).
    Postalveolar,
    /// Tip curled back (/ʈ ɖ ɳ ʂ ɭ/).
    Retroflex,
    /// Blade and front of the body at the hard palate (/ɕ ʑ/).
    AlveoloPalatal,
    /// Body at the hard palate (/j ç/).
    Palatal,
    /// Dorsum at the soft palate (/k ɡ ŋ x/).
    Velar,
    /// Lips rounded and dorsum raised (/w ʍ ɧ/).
    LabialVelar,
    /// Dorsum at the uvula (/q ʁ χ/).
    Uvular,
    /// Root at the pharynx wall (/ħ ʕ/).
    Pharyngeal,
    /// Glottis (/h ʔ/).
    Glottal,
}

impl Place {
    /// Position along the vocal tract, 0 at the lips, 1 at the glottis (for feature distances).
    pub fn position(self) -> f32 {
        match self {
            Place::Bilabial => 0.0,
            Place::Labiodental => 0.1,
            Place::Dental => 0.2,
            Place::Alveolar => 0.3,
            Place::Postalveolar => 0.4,
            Place::Retroflex => 0.42,
            Place::AlveoloPalatal => 0.5,
            Place::Palatal => 0.6,
            Place::Velar => 0.75,
            Place::LabialVelar => 0.7,
            Place::Uvular => 0.85,
            Place::Pharyngeal => 0.95,
            Place::Glottal => 1.0,
        }
    }
}

/// Manner of articulation of a consonant.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Manner {
    /// Oral stop.
    Plosive,
    /// Nasal stop.
    Nasal,
    /// Trill.
    Trill,
    /// Tap or flap.
    Tap,
    /// Central fricative.
    Fricative,
    /// Lateral fricative.
    LateralFricative,
    /// Affricate.
    Affricate,
    /// Central approximant.
    Approximant,
    /// Lateral approximant.
    Lateral,
}

impl Manner {
    fn group(self) -> u8 {
        match self {
            Manner::Plosive | Manner::Nasal | Manner::Affricate => 0,
            Manner::Fricative | Manner::LateralFricative => 1,
            Manner::Trill | Manner::Tap => 2,
            Manner::Approximant | Manner::Lateral => 3,
        }
    }
}

/// The articulatory features of a phone.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Features {
    /// A vowel. `height` in [0, 1] (0 open, 1 close); `backness` in [0, 1] (0 front, 1 back).
    Vowel {
        /// 0 open … 1 close.
        height: f32,
        /// 0 front … 1 back.
        backness: f32,
        /// Lips rounded.
        rounded: bool,
        /// Rhotic colouring (/ɚ ɝ/).
        rhotic: bool,
    },
    /// A diphthong: a glide from the first vowel to the second (both in the inventory).
    Diphthong {
        /// First element's IPA symbol.
        from: &'static str,
        /// Second element's IPA symbol.
        to: &'static str,
    },
    /// A consonant.
    Consonant {
        /// Place of articulation.
        place: Place,
        /// Manner of articulation.
        manner: Manner,
        /// Voiced.
        voiced: bool,
    },
    /// Silence (a pause, the start or end of an utterance).
    Pause,
}

impl Features {
    /// Whether these are a vowel's or a diphthong's.
    pub fn is_vowel(&self) -> bool {
        matches!(self, Features::Vowel { .. } | Features::Diphthong { .. })
    }

    /// A consonant's manner of articulation; `None` for a vowel, a diphthong or a pause.
    pub fn manner(&self) -> Option<Manner> {
        match self {
            Features::Consonant { manner, .. } => Some(*manner),
            _ => None,
        }
    }
}

/// One phone of the inventory.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Phone {
    /// Base IPA symbol (no length mark, no stress).
    pub ipa: &'static str,
    /// Articulatory features.
    pub features: Features,
}

/// The IPA symbol of silence.
pub const PAUSE: &str = "_";

const CLOSE: f32 = 1.0;
const NEAR_CLOSE: f32 = 0.83;
const CLOSE_MID: f32 = 0.67;
const MID: f32 = 0.5;
const OPEN_MID: f32 = 0.33;
const NEAR_OPEN: f32 = 0.17;
const OPEN: f32 = 0.0;
const FRONT: f32 = 0.0;
const NEAR_FRONT: f32 = 0.25;
const CENTRAL: f32 = 0.5;
const NEAR_BACK: f32 = 0.75;
const BACK: f32 = 1.0;

const fn v(ipa: &'static str, height: f32, backness: f32, rounded: bool) -> Phone {
    Phone {
        ipa,
        features: Features::Vowel {
            height,
            backness,
            rounded,
            rhotic: false,
        },
    }
}

const fn r(ipa: &'static str, height: f32, backness: f32) -> Phone {
    Phone {
        ipa,
        features: Features::Vowel {
            height,
            backness,
            rounded: false,
            rhotic: true,
        },
    }
}

const fn d(ipa: &'static str, from: &'static str, to: &'static str) -> Phone {
    Phone {
        ipa,
        features: Features::Diphthong { from, to },
    }
}

const fn c(ipa: &'static str, place: Place, manner: Manner, voiced: bool) -> Phone {
    Phone {
        ipa,
        features: Features::Consonant {
            place,
            manner,
            voiced,
        },
    }
}

use super::symbols::{espeak_to_ipa, xsampa_to_ipa};
use Manner::*;
use Place::*;

/// Every phone of the inventory. Multi-character symbols (affricates, diphthongs) come first so
/// that greedy tokenisation finds them.
pub const INVENTORY: &[Phone] = &[
    // Diphthongs (English, and Swedish /a‿ʊ/ written `aʊ`).
    d("aɪ", "a", "ɪ"),
    d("aʊ", "a", "ʊ"),
    d("eɪ", "e", "ɪ"),
    d("ɔɪ", "ɔ", "ɪ"),
    d("əʊ", "ə", "ʊ"),
    d("oʊ", "o", "ʊ"),
    d("ɪə", "ɪ", "ə"),
    d("iə", "i", "ə"),
    d("eə", "e", "ə"),
    d("ɛə", "ɛ", "ə"),
    d("ʊə", "ʊ", "ə"),
    // Affricates.
    c("tʃ", Postalveolar, Affricate, false),
    c("dʒ", Postalveolar, Affricate, true),
    c("ts", Alveolar, Affricate, false),
    c("dz", Alveolar, Affricate, true),
    c("tɕ", AlveoloPalatal, Affricate, false),
    c("dʑ", AlveoloPalatal, Affricate, true),
    c("tʂ", Retroflex, Affricate, false),
    c("dʐ", Retroflex, Affricate, true),
    // eSpeak's Swedish sj-sound, printed as `sx` by 1.51 (see `lookup`).
    c("ɧ", LabialVelar, Fricative, false),
    // Vowels.
    v("i", CLOSE, FRONT, false),
    v("y", CLOSE, FRONT, true),
    v("ɨ", CLOSE, CENTRAL, false),
    v("ʉ", CLOSE, CENTRAL, true),
    v("ɯ", CLOSE, BACK, false),
    v("u", CLOSE, BACK, true),
    v("ɪ", NEAR_CLOSE, NEAR_FRONT, false),
    v("ᵻ", NEAR_CLOSE, CENTRAL, false),
    v("ʏ", NEAR_CLOSE, NEAR_FRONT, true),
    v("ʊ", NEAR_CLOSE, NEAR_BACK, true),
    v("e", CLOSE_MID, FRONT, false),
    v("ø", CLOSE_MID, FRONT, true),
    v("ɘ", CLOSE_MID, CENTRAL, false),
    v("ɵ", CLOSE_MID, CENTRAL, true),
    v("ɤ", CLOSE_MID, BACK, false),
    v("o", CLOSE_MID, BACK, true),
    v("ə", MID, CENTRAL, false),
    r("ɚ", MID, CENTRAL),
    v("ɛ", OPEN_MID, FRONT, false),
    v("œ", OPEN_MID, FRONT, true),
    v("ɜ", OPEN_MID, CENTRAL, false),
    r("ɝ", OPEN_MID, CENTRAL),
    v("ɞ", OPEN_MID, CENTRAL, true),
    v("ʌ", OPEN_MID, BACK, false),
    v("ɔ", OPEN_MID, BACK, true),
    v("æ", NEAR_OPEN, FRONT, false),
    v("ɐ", NEAR_OPEN, CENTRAL, false),
    v("a", OPEN, FRONT, false),
    v("ɶ", OPEN, FRONT, true),
    v("ɑ", OPEN, BACK, false),
    v("ɒ", OPEN, BACK, true),
    // Plosives.
    c("p", Bilabial, Plosive, false),
    c("b", Bilabial, Plosive, true),
    c("t", Alveolar, Plosive, false),
    c("d", Alveolar, Plosive, true),
    c("ʈ", Retroflex, Plosive, false),
    c("ɖ", Retroflex, Plosive, true),
    c("c", Palatal, Plosive, false),
    c("ɟ", Palatal, Plosive, true),
    c("k", Velar, Plosive, false),
    c("ɡ", Velar, Plosive, true),
    c("q", Uvular, Plosive, false),
    c("ɢ", Uvular, Plosive, true),
    c("ʔ", Glottal, Plosive, false),
    // Nasals.
    c("m", Bilabial, Nasal, true),
    c("ɱ", Labiodental, Nasal, true),
    c("n", Alveolar, Nasal, true),
    c("ɳ", Retroflex, Nasal, true),
    c("ɲ", Palatal, Nasal, true),
    c("ŋ", Velar, Nasal, true),
    c("ɴ", Uvular, Nasal, true),
    // Trills and taps.
    c("r", Alveolar, Trill, true),
    c("ʀ", Uvular, Trill, true),
    c("ɾ", Alveolar, Tap, true),
    c("ɽ", Retroflex, Tap, true),
    // Fricatives.
    c("ɸ", Bilabial, Fricative, false),
    c("β", Bilabial, Fricative, true),
    c("f", Labiodental, Fricative, false),
    c("v", Labiodental, Fricative, true),
    c("θ", Dental, Fricative, false),
    c("ð", Dental, Fricative, true),
    c("s", Alveolar, Fricative, false),
    c("z", Alveolar, Fricative, true),
    c("ʃ", Postalveolar, Fricative, false),
    c("ʒ", Postalveolar, Fricative, true),
    c("ʂ", Retroflex, Fricative, false),
    c("ʐ", Retroflex, Fricative, true),
    c("ɕ", AlveoloPalatal, Fricative, false),
    c("ʑ", AlveoloPalatal, Fricative, true),
    c("ç", Palatal, Fricative, false),
    c("ʝ", Palatal, Fricative, true),
    c("x", Velar, Fricative, false),
    c("ɣ", Velar, Fricative, true),
    c("χ", Uvular, Fricative, false),
    c("ʁ", Uvular, Fricative, true),
    c("ħ", Pharyngeal, Fricative, false),
    c("ʕ", Pharyngeal, Fricative, true),
    c("h", Glottal, Fricative, false),
    c("ɦ", Glottal, Fricative, true),
    c("ɬ", Alveolar, LateralFricative, false),
    c("ɮ", Alveolar, LateralFricative, true),
    // Approximants.
    c("ʋ", Labiodental, Approximant, true),
    c("ɹ", Alveolar, Approximant, true),
    c("ɻ", Retroflex, Approximant, true),
    c("j", Palatal, Approximant, true),
    c("ɰ", Velar, Approximant, true),
    c("w", LabialVelar, Approximant, true),
    c("ʍ", LabialVelar, Approximant, false),
    c("ɥ", Palatal, Approximant, true),
    c("l", Alveolar, Lateral, true),
    c("ɫ", Alveolar, Lateral, true),
    c("ɭ", Retroflex, Lateral, true),
    c("ʎ", Palatal, Lateral, true),
    c("ʟ", Velar, Lateral, true),
    Phone {
        ipa: PAUSE,
        features: Features::Pause,
    },
];

/// Symbols written for silence in label files (MBROLA `_`, HTK `sil`, `pau`, `sp`, TIMIT `h#`,
/// Praat's empty interval, IPA `|`, `‖`). Compared case-insensitively.
pub const PAUSE_SYMBOLS: &[&str] = &[
    "", "_", "#", "sil", "pau", "sp", "spn", "h#", "<p:>", "<sil>", "|", "‖", "%", "silence",
    "breath",
];

/// Whether `label` denotes silence.
pub fn is_pause(label: &str) -> bool {
    let l = label.trim();
    PAUSE_SYMBOLS.iter().any(|p| p.eq_ignore_ascii_case(l))
}

/// Whether `symbol` ([`lookup`]) names a vowel or a diphthong.
pub fn is_vowel(symbol: &str) -> bool {
    lookup(symbol).is_some_and(|l| l.phone.features.is_vowel())
}

/// The manner of articulation of the consonant `symbol` ([`lookup`]) names, if it names one.
pub fn manner_of(symbol: &str) -> Option<Manner> {
    lookup(symbol).and_then(|l| l.phone.features.manner())
}

/// The inventory phone with base symbol `ipa` exactly (no normalisation).
pub fn phone(ipa: &str) -> Option<&'static Phone> {
    INVENTORY.iter().find(|p| p.ipa == ipa)
}

/// A phone symbol after normalisation: its inventory phone and whether it was marked long.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Lookup {
    /// The phone.
    pub phone: &'static Phone,
    /// A length mark (`ː`, `ˑ`, ASCII `:`) followed the symbol.
    pub long: bool,
}

/// Strips stress marks, tie bars, syllabicity and other diacritics, and maps aliases (ASCII `g`,
/// eSpeak's `sx`, ligatures `ʧ ʤ ʦ ʣ`), returning the cleaned base symbol and the length flag.
pub fn normalise(symbol: &str) -> (String, bool) {
    let mut out = String::new();
    let mut long = false;
    for ch in symbol.trim().chars() {
        match ch {
            'ˈ' | 'ˌ' | '\'' | ',' | '"' | '.' | '‿' | '\u{0361}' | '\u{035C}' => {}
            'ː' | 'ˑ' | ':' => long = true,
            // Combining diacritics (syllabic, nasal, voiceless, dental, …) and modifier letters
            // for aspiration, labialisation, palatalisation.
            '\u{0300}'..='\u{036F}' | 'ʰ' | 'ʷ' | 'ʲ' | 'ˠ' | 'ˤ' | 'ⁿ' | 'ˡ' => {}
            'g' => out.push('ɡ'),
            'ʧ' => out.push_str("tʃ"),
            'ʤ' => out.push_str("dʒ"),
            'ʦ' => out.push_str("ts"),
            'ʣ' => out.push_str("dz"),
            _ => out.push(ch),
        }
    }
    if out == "sx" {
        out = "ɧ".to_string();
    }
    (out, long)
}

/// Looks `symbol` up after [`normalise`]. Pause symbols give the pause phone.
pub fn lookup(symbol: &str) -> Option<Lookup> {
    if is_pause(symbol) {
        return Some(Lookup {
            phone: phone(PAUSE)?,
            long: false,
        });
    }
    let (base, long) = normalise(symbol);
    phone(&base).map(|phone| Lookup { phone, long })
}

/// The inventory phones an IPA symbol from a TTS engine or a label stands for, in order: the
/// symbol itself when the inventory knows it; nothing for a language-switch marker such as
/// eSpeak NG's `(en)` or a lone stress or length mark; otherwise the symbol cleaned of markers
/// (`-`, `.`, a `.h` aspiration, `ᵝ`, stress and length marks) and of centralisation
/// (`ä` → `a`), a lone palatalisation `ʲ` as /j/, a doubled consonant as one long one
/// (`ss` → `sː`), and a sequence of known phones split into them (`əl` → /ə l/, `ʊɹ` → /ʊ ɹ/,
/// Finnish `yø` → /y ø/). A symbol that stays unknown is returned cleaned, for the caller's
/// fallback by features.
pub fn phones_of(symbol: &str) -> Vec<String> {
    if lookup(symbol).is_some() {
        return vec![symbol.trim().to_string()];
    }
    let mut cleaned = String::new();
    let mut depth = 0usize;
    for ch in symbol.replace(".h", "ʰ").chars() {
        match ch {
            '(' => depth += 1,
            ')' => depth = depth.saturating_sub(1),
            _ if depth > 0 => {}
            '-' | '.' | 'ᵝ' | '^' | '!' | '=' | '%' | '|' | 'ˈ' | 'ˌ' | 'ː' | 'ˑ' | '\'' | ',' =>
                {}
            'ä' => cleaned.push('a'),
            'ë' => cleaned.push('e'),
            'ï' => cleaned.push('i'),
            'ö' => cleaned.push('o'),
            'ü' => cleaned.push('u'),
            _ => cleaned.push(ch),
        }
    }
    let cleaned = cleaned.trim().to_string();
    if cleaned.is_empty() {
        return Vec::new();
    }
    if cleaned == "ʲ" {
        return vec!["j".to_string()];
    }
    if lookup(&cleaned).is_some() {
        return vec![cleaned];
    }
    let chars: Vec<char> = cleaned.chars().collect();
    if chars.len() == 2 && chars[0] == chars[1] && lookup(&chars[0].to_string()).is_some() {
        return vec![format!("{}ː", chars[0])];
    }
    let parts = split_ipa(&cleaned);
    if parts.len() > 1 && parts.iter().all(|p| lookup(p).is_some()) {
        return parts;
    }
    // A lone aspiration or ejective mark (Latin's `t ʰ`: eSpeak NG's aspiration is a phoneme of
    // its own) is no gesture of its own: the stop before it goes on.
    if matches!(cleaned.as_str(), "ʰ" | "ʼ") {
        return Vec::new();
    }
    // eSpeak NG names a phoneme that its tables give no IPA by its ASCII mnemonic
    // (Kirshenbaum-like: `tS`, `dZ`, `N`, `A`, `?`, X-SAMPA's `1`), with a backtick for an
    // ejective and `[` for a dental (`k``, `tʃ``, `t[`): the oral gesture of the plain one.
    let plain: String = cleaned
        .chars()
        .filter(|c| !matches!(c, '`' | '[' | 'ʼ'))
        .collect();
    if !plain.is_empty() && lookup(&plain).is_some() {
        return vec![plain];
    }
    for parts in [espeak_to_ipa(&plain), xsampa_to_ipa(&plain)] {
        if !parts.is_empty() && parts.iter().all(|p| !is_pause(p) && lookup(p).is_some()) {
            return parts;
        }
    }
    vec![cleaned]
}

/// Splits an IPA transcription (as `espeak-ng --ipa` prints a word, `kˈatːən`) into phone
/// symbols, longest match first, keeping length marks with their phone (`tː`). Characters that
/// start no known phone become one-character unknown symbols, so nothing is lost.
pub fn split_ipa(text: &str) -> Vec<String> {
    let cleaned: Vec<char> = text
        .chars()
        .filter(|c| !matches!(c, 'ˈ' | 'ˌ' | '\u{0361}' | '\u{035C}' | '‿'))
        .collect();
    let mut out: Vec<String> = Vec::new();
    let mut i = 0;
    while i < cleaned.len() {
        let ch = cleaned[i];
        if ch.is_whitespace() {
            i += 1;
            continue;
        }
        if matches!(ch, 'ː' | 'ˑ') || ('\u{0300}'..='\u{036F}').contains(&ch) {
            if let Some(last) = out.last_mut() {
                last.push(ch);
            }
            i += 1;
            continue;
        }
        let mut taken = 1;
        for len in (2..=3).rev() {
            if i + len <= cleaned.len() {
                let s: String = cleaned[i..i + len].iter().collect();
                // `ts` and `dz` are clusters in eSpeak's output, not affricates.
                if s != "ts" && s != "dz" && lookup(&s).is_some() && !is_pause(&s) {
                    taken = len;
                    break;
                }
            }
        }
        out.push(cleaned[i..i + taken].iter().collect());
        i += taken;
    }
    out
}

/// A distance between two phones' features: 0 for equal features, small for phones of one
/// class, large between vowels and consonants (approximants are nearest to vowels).
pub fn feature_distance(a: &Features, b: &Features) -> f32 {
    use Features as F;
    let vowelish = |f: &Features| -> Option<(f32, f32, bool)> {
        match *f {
            F::Vowel {
                height,
                backness,
                rounded,
                ..
            } => Some((height, backness, rounded)),
            F::Diphthong { from, .. } => match phone(from).map(|p| p.features) {
                Some(F::Vowel {
                    height,
                    backness,
                    rounded,
                    ..
                }) => Some((height, backness, rounded)),
                _ => None,
            },
            _ => None,
        }
    };
    match (a, b) {
        (F::Pause, F::Pause) => 0.0,
        (F::Pause, _) | (_, F::Pause) => 20.0,
        (
            F::Consonant {
                place: p1,
                manner: m1,
                voiced: v1,
            },
            F::Consonant {
                place: p2,
                manner: m2,
                voiced: v2,
            },
        ) => {
            let mut d = 3.0 * (p1.position() - p2.position()).abs();
            if m1 != m2 {
                d += if m1.group() == m2.group() { 0.3 } else { 0.8 };
            }
            if v1 != v2 {
                d += 0.1;
            }
            d
        }
        _ => match (vowelish(a), vowelish(b)) {
            (Some((h1, b1, r1)), Some((h2, b2, r2))) => {
                let diph = matches!(a, F::Diphthong { .. }) != matches!(b, F::Diphthong { .. });
                (h1 - h2).abs()
                    + (b1 - b2).abs()
                    + if r1 != r2 { 0.4 } else { 0.0 }
                    + if diph { 0.2 } else { 0.0 }
            }
            _ => 10.0,
        },
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn phones_of_parses_markers_and_sequences() {
        let v = |s: &str| phones_of(s);
        assert_eq!(v("a"), ["a"]);
        assert!(v("(en)").is_empty());
        assert!(v("ˈ").is_empty() && v("ˌ").is_empty() && v("ː").is_empty());
        assert_eq!(v("ˈəl"), ["ə", "l"]);
        assert_eq!(v("əl"), ["ə", "l"]);
        assert_eq!(v("ʊɹ"), ["ʊ", "ɹ"]);
        assert_eq!(v("ə-"), ["ə"]);
        assert_eq!(v("ss"), ["sː"]);
        assert_eq!(v("ʲ"), ["j"]);
        assert_eq!(v("ä"), ["a"]);
        assert_eq!(v("ts.h"), ["tsʰ"]);
        assert_eq!(v("tɕ"), ["tɕ"]);
        assert_eq!(v("(sv)ɧ"), ["ɧ"]);
        assert_eq!(v("yø"), ["y", "ø"]);
        // eSpeak NG's mnemonics for phonemes its tables give no IPA (Uzbek, Kyrgyz, Oromo,
        // Amharic, Persian, Latin, German voices).
        let mnemonics: [(&str, &[&str]); 10] = [
            ("tS", &["tʃ"]),
            ("dZ", &["dʒ"]),
            ("N", &["ŋ"]),
            ("A", &["ɑ"]),
            ("1", &["ɨ"]),
            ("t[", &["t"]),
            ("k`", &["k"]),
            ("tʃ`", &["tʃ"]),
            ("kʼ", &["k"]),
            ("??", &["ʔ", "ʔ"]),
        ];
        for (symbol, want) in mnemonics {
            assert_eq!(v(symbol), want, "`{symbol}`");
        }
        assert!(v("ʰ").is_empty());
        // Something that stays unknown comes back cleaned, for the fallback by features.
        assert_eq!(v("Q#-"), ["Q#"]);
    }

    use super::*;

    #[test]
    fn espeak_swedish_and_english_output_is_covered() {
        // Output of eSpeak NG 1.51 (`espeak-ng -v sv --ipa -q`, `-v en`, `-v en-us`).
        let lines = [
            "kˈatːən lˈeːktə meːd ˈɛt nˈystan",
            "sxˈʉ sxˈœsxʉkˌa sxˈøːmɛːn poː ˈɛt sxˈɛp ɕˈʉɡuː kˈuːr jˈøːra ˈɛrlɪɡ ˈɵŋn fˈyːra",
            "bˈɑːrn bˈuːrd kˈɔʂ kˈarl hˈʉs ˈɛŋəl sprˈaŋ ɕˈɔk",
            "ðə kwˈɪk bɹˈaʊn fˈɒks dʒˈʌmps ˌəʊvə ðə lˈeɪzi dˈɒɡ θˈɪn mˈɛʒə tʃˈɜːtʃ",
            "sˈɪŋ jˈɛs wˈɔːtə həlˈəʊ bˈɜːd bˈɔɪ hˈaʊs ˈiə ˈeə tˈʊə kjˈʊə fˈɑːðə ɐbˌaʊt",
            "ˌoʊvɚ fˈɑːks wˈɔːɾɚ ɹˈɪðəm bˈʌtən",
        ];
        for line in lines {
            for sym in split_ipa(line) {
                assert!(lookup(&sym).is_some(), "`{sym}` of `{line}` is not covered");
            }
        }
    }

    #[test]
    fn splitting_keeps_length_and_finds_multichar_phones() {
        assert_eq!(split_ipa("kˈatːən"), ["k", "a", "tː", "ə", "n"]);
        assert_eq!(split_ipa("tʃˈɜːtʃ"), ["tʃ", "ɜː", "tʃ"]);
        assert_eq!(split_ipa("bɹˈaʊn"), ["b", "ɹ", "aʊ", "n"]);
        assert_eq!(split_ipa("sxˈʉ"), ["sx", "ʉ"]);
        let l = lookup("tː").unwrap();
        assert_eq!((l.phone.ipa, l.long), ("t", true));
        assert_eq!(lookup("sx").unwrap().phone.ipa, "ɧ");
        assert_eq!(lookup("g").unwrap().phone.ipa, "ɡ");
        assert_eq!(lookup("t͡ʃ").unwrap().phone.ipa, "tʃ");
        assert_eq!(lookup("SIL").unwrap().phone.ipa, PAUSE);
    }

    #[test]
    fn symbols_are_unique_and_diphthongs_resolve() {
        for (i, p) in INVENTORY.iter().enumerate() {
            assert!(INVENTORY[..i].iter().all(|q| q.ipa != p.ipa), "{}", p.ipa);
            if let Features::Diphthong { from, to } = p.features {
                assert!(phone(from).is_some() && phone(to).is_some(), "{}", p.ipa);
            }
        }
    }

    #[test]
    fn feature_distance_orders_neighbours() {
        let f = |s: &str| phone(s).unwrap().features;
        assert_eq!(feature_distance(&f("p"), &f("p")), 0.0);
        assert!(feature_distance(&f("p"), &f("b")) < feature_distance(&f("p"), &f("t")));
        assert!(feature_distance(&f("i"), &f("ɪ")) < feature_distance(&f("i"), &f("a")));
        assert!(feature_distance(&f("i"), &f("t")) > 5.0);
    }
}
