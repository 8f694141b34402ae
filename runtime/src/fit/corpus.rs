//! The paper's corpora (section 3.3): VCV/VCCV words with its consonants and clusters in
//! [a ɪ u] context, the CVC words, and short everyday Swedish sentences written for this
//! project, phonemised by eSpeak NG (the library, through [`crate::tts::Espeak`]); and,
//! beyond the paper, everyday English sentences written for this project, so that a simulated
//! session also holds connected English speech (its /ɹ/, its diphthongs, its reduced vowels)
//! as the real English corpora do.
//!
//! Every utterance can be spoken by eSpeak NG in its corpus's voice ([`Corpus::voice`],
//! [`Utterance::speech_input`]): sentences as text, the nonsense words as eSpeak phoneme
//! mnemonics (`[['apa]]`), so that eSpeak says exactly the corpus's phones.

use crate::error::{Error, Result};
use crate::phoneme::split_ipa;
use crate::tts::Espeak;

/// Which corpus.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Corpus {
    /// VCV and VCCV nonsense words.
    Vcv,
    /// CVC nonsense words.
    Cvc,
    /// Everyday sentences.
    Sentences,
    /// Everyday English sentences.
    English,
}

impl Corpus {
    /// The corpus's name (`vcv`, `cvc`, `sentences`, `english`).
    pub fn name(self) -> &'static str {
        match self {
            Corpus::Vcv => "vcv",
            Corpus::Cvc => "cvc",
            Corpus::Sentences => "sentences",
            Corpus::English => "english",
        }
    }

    /// The eSpeak NG voice that speaks it (`sv`, or `en` for the English sentences).
    pub fn voice(self) -> &'static str {
        match self {
            Corpus::English => "en",
            _ => "sv",
        }
    }

    /// Whether its utterances are sentences spoken from text (not words from phones).
    pub fn is_text(self) -> bool {
        matches!(self, Corpus::Sentences | Corpus::English)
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

/// Everyday English sentences written for this project (4–7 words). A third have no
/// bilabial (/p b m w/), so that a session's reference cannot always come from a closure.
pub const ENGLISH_SENTENCES: [&str; 24] = [
    "The kettle is on the stove",
    "We walked along the river",
    "She reads the news at night",
    "Could you close the door",
    "The children are late for school",
    "It rained all day on Sunday",
    "Her sister lives in the city",
    "The cat sat near the fire",
    "I forgot to call my mother",
    "They played cards after dinner",
    "The shop sells fresh bread",
    "He likes his tea with sugar",
    "Turn left at the traffic lights",
    "Our garden needs a lot of rain",
    "The dog chased a red ball",
    "I think the train is late",
    "Nobody knew the answer",
    "Pour the juice into the glass",
    "Her flight lands at seven",
    "The teacher wrote on the board",
    "Lunch is ready in the kitchen",
    "A light was left on all night",
    "Tell Sarah the car is ready",
    "His jacket hangs in the hall",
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

/// Phonemises `text` with `engine`'s current voice: the phones of its phoneme events (IPA,
/// stress marks dropped, length marks kept), pauses left out.
pub fn phonemise(engine: &mut Espeak, text: &str) -> Result<Vec<String>> {
    let synth = engine.synthesize(text)?;
    let phones: Vec<String> = synth
        .events
        .iter()
        .map(|e| {
            e.ipa
                .chars()
                .filter(|c| !"ˈˌ".contains(*c))
                .collect::<String>()
        })
        .filter(|p| !p.is_empty() && !crate::phoneme::inventory::is_pause(p))
        .collect();
    if phones.is_empty() {
        return Err(Error::Tts(format!("eSpeak NG gave no phones for `{text}`")));
    }
    Ok(phones)
}

/// eSpeak NG's Swedish phoneme mnemonic for an IPA phone of the word corpora (a length mark
/// becomes `:`). eSpeak's Swedish has no retroflex stops, so /ʈ ɖ/ are spoken as /t d/ (their
/// labels keep the corpus's symbols). `None` for a phone it cannot say.
pub fn espeak_mnemonic(ipa: &str) -> Option<String> {
    let long = ipa.ends_with('ː');
    let base = ipa.trim_end_matches('ː');
    let m = match base {
        "a" => "a",
        "ɑ" => "A",
        "ɪ" => "I",
        "i" => "i",
        "u" => "u",
        "ʊ" => "U",
        "o" => "o",
        "ɔ" => "O",
        "e" => "e",
        "ɛ" => "E",
        "y" | "ʏ" => "y",
        "ø" if long => "Y",
        "ø" | "œ" => "W",
        "æ" => "&",
        "ʉ" => "u-",
        "ɵ" => "8",
        "p" | "t" | "k" | "b" | "d" | "m" | "n" | "l" | "f" | "s" | "v" | "h" | "j" => base,
        "g" | "ɡ" => "g",
        "r" => "R",
        "ŋ" => "N",
        "ʃ" => "S",
        "ç" => "C",
        "ʈ" => "t",
        "ɖ" => "d",
        "ɭ" => "l.",
        "ɳ" => "n.",
        _ => return None,
    };
    Some(if long { format!("{m}:") } else { m.to_string() })
}

impl Utterance {
    /// What eSpeak NG is given to say this utterance: a sentence's text, or a word's phones as
    /// mnemonics with the stress on the first vowel (`[['apa]]`). `None` when a phone has no
    /// mnemonic.
    pub fn speech_input(&self) -> Option<String> {
        if self.corpus.is_text() {
            return Some(self.text.clone());
        }
        let mut s = String::from("[[");
        let mut stressed = false;
        for p in &self.phones {
            let vowel = crate::phoneme::lookup(p).is_some_and(|l| {
                matches!(
                    l.phone.features,
                    crate::phoneme::Features::Vowel { .. }
                        | crate::phoneme::Features::Diphthong { .. }
                )
            });
            if vowel && !stressed {
                s.push('\'');
                stressed = true;
            }
            s.push_str(&espeak_mnemonic(p)?);
        }
        s.push_str("]]");
        Some(s)
    }
}

/// The sentence corpus, phonemised by `engine` (which should have a Swedish voice set).
pub fn sentences(engine: &mut Espeak) -> Result<Vec<Utterance>> {
    text_corpus(engine, Corpus::Sentences, &SENTENCES, "sent")
}

/// The English sentence corpus, phonemised by `engine` (which should have an English voice
/// set, [`Corpus::voice`]).
pub fn english_sentences(engine: &mut Espeak) -> Result<Vec<Utterance>> {
    text_corpus(engine, Corpus::English, &ENGLISH_SENTENCES, "eng")
}

/// The utterances of `texts`, named `{prefix}_00`, … and phonemised by `engine`.
fn text_corpus(
    engine: &mut Espeak,
    corpus: Corpus,
    texts: &[&str],
    prefix: &str,
) -> Result<Vec<Utterance>> {
    texts
        .iter()
        .enumerate()
        .map(|(i, s)| {
            Ok(Utterance {
                name: format!("{prefix}_{i:02}"),
                corpus,
                phones: phonemise(engine, s)?,
                text: s.to_string(),
            })
        })
        .collect()
}
