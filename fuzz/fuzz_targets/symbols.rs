//! The alphabet converters and the IPA splitter on arbitrary text.
#![no_main]

use libfuzzer_sys::fuzz_target;
use talkinghead::phoneme::{lookup, split_ipa, SymbolSet};

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    for set in [
        SymbolSet::Auto,
        SymbolSet::Ipa,
        SymbolSet::XSampa,
        SymbolSet::Arpabet,
        SymbolSet::Espeak,
    ] {
        for s in set.to_ipa(text) {
            let _ = lookup(&s);
        }
    }
    let _ = split_ipa(text);
});
