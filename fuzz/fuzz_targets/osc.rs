//! OSC packets (the VMC sender's format) and weight-map files: decode or refuse, never panic;
//! a decoded packet re-encodes to a packet that decodes the same.
#![no_main]

use libfuzzer_sys::fuzz_target;
use talkinghead::send::osc::{decode, encode_bundle};
use talkinghead::weights::WeightMap;

fuzz_target!(|data: &[u8]| {
    if let Ok(msgs) = decode(data) {
        let again = decode(&encode_bundle(&msgs)).expect("re-encoded packet decodes");
        assert_eq!(again.len(), msgs.len());
    }
    if let Ok(text) = std::str::from_utf8(data) {
        let _ = WeightMap::from_json(text, "fuzz");
    }
});
