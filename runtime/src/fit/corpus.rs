//! The paper's corpora (section 3.3): VCV/VCCV words with its consonants and clusters in
//! [a ɪ u] context, the CVC words, and short everyday Swedish sentences written for this
//! project, phonemised by eSpeak NG.
//!
//! Phonemisation runs the `espeak-ng` command line (`espeak-ng -v sv -q --ipa --sep=' '`) through
//! `std::process`: a documented fallback until the TTS module (`tts/`, eSpeak NG through
//! libloading) is available on this branch.

use crate::error::{Error, Result};
use crate::phoneme::split_ipa;

/// Which corpus.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Corpus {
    /// VCV and VCCV nonsense words.
    Vcv,
    /// CVC nonsense words.
    Cvc,
    /// Everyday sentences.
    Sentences,
}

impl Corpus {
    /// The corpus's name (`vcv`, `cvc`, `sentences`).
    pub fn name(self) -> &'static str {
        match self {
            Corpus::Vcv => "vcv",
            Corpus::Cvc => "cvc",
            Corpus::Sentences => "sentences",
        }
    }
}

/// One utterance: a name, its corpus, and its phones (IPA, length marks kept).
#[derive(Debug, Clone, PartialEq)]
pub struct Utterance {
    /// File-name-safe name.
    pub name: String,
    /// Corpus.
    pub corpus: Corpus,
    /// Phones, IPA.
    pub phones: Vec<String>,
    /// Orthographic text (sentences) or the phones joined.
    pub text: String,
}

/// The consonants of the VCV corpus.
pub const VCV_CONSONANTS: [&str; 21] = [
    "p", "t", "k", "ʈ", "b", "d", "g", "ɖ", "m", "n", "ŋ", "l", "ɭ", "f", "s", "ʃ", "ç", "j", "r",
    "v", "h",
];

/// The clusters of the VCCV corpus.
pub const VCV_CLUSTERS: [&str; 24] = [
    "jk", "rk", "pl", "bl", "kl", "gl", "pr", "br", "kr", "gr", "kt", "nt", "tr", "dr", "st", "sp",
    "str", "spr", "sk", "fl", "fr", "sl", "skl", "skr",
];

/// Everyday Swedish sentences written for this project (4–5 words, 7–9 syllables).
pub const SENTENCES: [&str; 52] = [
    "Katten sover på mattan",
    "Vi åker hem i morgon",
    "Bussen kommer klockan tre",
    "Hon dricker kaffe varje dag",
    "Barnen leker i parken",
    "Det regnar hela dagen",
    "Pappa lagar god mat",
    "Vi ses på torget sen",
    "Han läser en tjock bok",
    "Mormor bakar bullar idag",
    "Hunden springer efter bollen",
    "Solen skiner över sjön",
    "Jag köpte mjölk och bröd",
    "Tåget går från perrongen",
    "Hon cyklar till jobbet",
    "Blommorna växer i trädgården",
    "Vi målade huset blått",
    "Fisken simmar i dammen",
    "Min bror spelar gitarr",
    "Fönstret står på glänt",
    "De bor i ett rött hus",
    "Kalle tappade sin nyckel",
    "Vinden blåser från havet",
    "Maten står på bordet",
    "Lampan lyser i hallen",
    "Vi badade i sjön igår",
    "Flickan ritar en häst",
    "Bilen är parkerad utanför",
    "Han sjunger i kören",
    "Det luktar nybakat bröd",
    "Vi plockar svamp i skogen",
    "Mamma ringer i kväll",
    "Tidningen ligger på golvet",
    "Pojken klättrar i trädet",
    "Vi väntar på bussen",
    "Hon tvättar sina kläder",
    "Glaset är fullt med saft",
    "Gröten är varm och god",
    "Pennan ligger i lådan",
    "Skorna står i hallen",
    "Vi går en promenad",
    "Båten guppar på vågorna",
    "Läraren skriver på tavlan",
    "Kaninen äter en morot",
    "Jag tappade min mössa",
    "Snön faller tyst ikväll",
    "Han borstar sina tänder",
    "Vi dansar hela natten",
    "Koppen är full med te",
    "Klockan ringer vid sju",
    "Fåglarna sjunger i gryningen",
    "Hon öppnar dörren försiktigt",
];

fn vowel_name(v: &str) -> &'static str {
    match v {
        "a" => "a",
        "ɪ" => "I",
        "u" => "u",
        _ => "x",
    }
}

/// The VCV and VCCV words: every consonant and cluster between two equal vowels [a ɪ u].
pub fn vcv_words() -> Vec<Utterance> {
    let mut out = Vec::new();
    for v in ["a", "ɪ", "u"] {
        for c in VCV_CONSONANTS.iter().chain(VCV_CLUSTERS.iter()) {
            let mut phones = vec![v.to_string()];
            phones.extend(split_ipa(c));
            phones.push(v.to_string());
            let cname: String = c
                .chars()
                .map(|ch| match ch {
                    'ʈ' => 'T',
                    'ɖ' => 'D',
                    'ŋ' => 'N',
                    'ɭ' => 'L',
                    'ʃ' => 'S',
                    'ç' => 'C',
                    o => o,
                })
                .collect();
            out.push(Utterance {
                name: format!("vcv_{}{}{}", vowel_name(v), cname, vowel_name(v)),
                corpus: Corpus::Vcv,
                text: phones.concat(),
                phones,
            });
        }
    }
    out
}

/// The CVC words: long vowels in [k_p] and [p_k], short vowels in [k_pː] and [p_kː], and the
/// [r] allophones in [k_r].
pub fn cvc_words() -> Vec<Utterance> {
    let mut out = Vec::new();
    let mut push = |c1: &str, v: &str, c2: &str| {
        let phones = vec![c1.to_string(), v.to_string(), c2.to_string()];
        let n = out.len();
        out.push(Utterance {
            name: format!("cvc_{n:02}"),
            corpus: Corpus::Cvc,
            text: phones.concat(),
            phones,
        });
    };
    for v in ["uː", "oː", "ɑː", "iː", "eː", "ɛː", "øː"] {
        push("k", v, "p");
        push("p", v, "k");
    }
    for v in ["ʊ", "ɔ", "a", "ɪ", "e", "ɛ", "ʏ", "ø"] {
        push("k", v, "pː");
        push("p", v, "kː");
    }
    for v in ["æː", "œː", "æ", "œ"] {
        push("k", v, "r");
    }
    out
}

/// Phonemises Swedish `text` with the `espeak-ng` command line (IPA, one phone per token;
/// stress marks dropped, length marks kept).
pub fn phonemise(text: &str) -> Result<Vec<String>> {
    let out = std::process::Command::new("espeak-ng")
        .args(["-v", "sv", "-q", "--ipa", "--sep= "])
        .arg(text)
        .output()
        .map_err(|e| Error::Invalid(format!("running espeak-ng for `{text}`: {e}")))?;
    if !out.status.success() {
        return Err(Error::Invalid(format!(
            "espeak-ng failed for `{text}`: {}",
            String::from_utf8_lossy(&out.stderr)
        )));
    }
    let s = String::from_utf8_lossy(&out.stdout);
    let mut phones = Vec::new();
    for tok in s.split_whitespace() {
        let t: String = tok.chars().filter(|c| !"ˈˌ".contains(*c)).collect();
        if !t.is_empty() {
            phones.push(t);
        }
    }
    if phones.is_empty() {
        return Err(Error::Invalid(format!(
            "espeak-ng gave no phones for `{text}`"
        )));
    }
    Ok(phones)
}

/// The sentence corpus, phonemised.
pub fn sentences() -> Result<Vec<Utterance>> {
    SENTENCES
        .iter()
        .enumerate()
        .map(|(i, s)| {
            Ok(Utterance {
                name: format!("sent_{i:02}"),
                corpus: Corpus::Sentences,
                phones: phonemise(s)?,
                text: s.to_string(),
            })
        })
        .collect()
}
