//! The standards' channel names, and the phone classes of the viseme sets (for fitting and
//! scoring the viseme classifiers against phone labels).

/// ARKit's 52 blendshape names (`ARFaceAnchor.BlendShapeLocation`), in Apple's order.
/// "Left" is the subject's left (+x in the head frame).
pub const ARKIT: [&str; 52] = [
    "eyeBlinkLeft",
    "eyeLookDownLeft",
    "eyeLookInLeft",
    "eyeLookOutLeft",
    "eyeLookUpLeft",
    "eyeSquintLeft",
    "eyeWideLeft",
    "eyeBlinkRight",
    "eyeLookDownRight",
    "eyeLookInRight",
    "eyeLookOutRight",
    "eyeLookUpRight",
    "eyeSquintRight",
    "eyeWideRight",
    "jawForward",
    "jawLeft",
    "jawRight",
    "jawOpen",
    "mouthClose",
    "mouthFunnel",
    "mouthPucker",
    "mouthLeft",
    "mouthRight",
    "mouthSmileLeft",
    "mouthSmileRight",
    "mouthFrownLeft",
    "mouthFrownRight",
    "mouthDimpleLeft",
    "mouthDimpleRight",
    "mouthStretchLeft",
    "mouthStretchRight",
    "mouthRollLower",
    "mouthRollUpper",
    "mouthShrugLower",
    "mouthShrugUpper",
    "mouthPressLeft",
    "mouthPressRight",
    "mouthLowerDownLeft",
    "mouthLowerDownRight",
    "mouthUpperUpLeft",
    "mouthUpperUpRight",
    "browDownLeft",
    "browDownRight",
    "browInnerUp",
    "browOuterUpLeft",
    "browOuterUpRight",
    "cheekPuff",
    "cheekSquintLeft",
    "cheekSquintRight",
    "noseSneerLeft",
    "noseSneerRight",
    "tongueOut",
];

/// The Oculus/Meta OVRLipSync visemes, in its order.
pub const OCULUS: [&str; 15] = [
    "sil", "PP", "FF", "TH", "DD", "kk", "CH", "SS", "nn", "RR", "aa", "E", "ih", "oh", "ou",
];

/// Azure Speech's 22 viseme IDs (0–21), named by their phones (Microsoft's table for en-US).
pub const AZURE: [&str; 22] = [
    "silence",
    "ae_ax_ah",
    "aa",
    "ao",
    "ey_eh_uh",
    "er",
    "y_iy_ih_ix",
    "w_uw",
    "ow",
    "aw",
    "oy",
    "ay",
    "h",
    "r",
    "l",
    "s_z",
    "sh_ch_jh_zh",
    "th_dh",
    "f_v",
    "d_t_n",
    "k_g_ng",
    "p_b_m",
];

/// The phone's base symbol: the first IPA letter with length marks, stress and diacritics
/// dropped, affricates and diphthongs kept as their first two letters where they matter.
fn base(ipa: &str) -> String {
    ipa.chars()
        .filter(|c| {
            !matches!(
                c,
                'ː' | 'ˑ' | 'ˈ' | 'ˌ' | '\u{0303}' | '\u{0329}' | '\u{032F}'
            )
        })
        .collect()
}

/// The Oculus viseme (index into [`OCULUS`]) of an IPA phone, or `None` for phones the set
/// does not name (/h ʔ/). `_` and the empty label are silence.
pub fn oculus_class(ipa: &str) -> Option<usize> {
    let b = base(ipa);
    if b.is_empty() || b == "_" {
        return Some(0);
    }
    if b.starts_with("tʃ") || b.starts_with("dʒ") || b.starts_with("ʧ") || b.starts_with("ʤ") {
        return Some(6);
    }
    let c = b.chars().next()?;
    Some(match c {
        'p' | 'b' | 'm' => 1,
        'f' | 'v' | 'ɱ' => 2,
        'θ' | 'ð' => 3,
        't' | 'd' | 'ɖ' | 'ʈ' => 4,
        'k' | 'g' | 'ɡ' | 'ŋ' | 'x' | 'ɣ' | 'q' | 'ɕ' | 'ç' => 5,
        'ʃ' | 'ʒ' | 'ɧ' | 'ʂ' => 6,
        's' | 'z' => 7,
        'n' | 'l' | 'ɲ' | 'ɳ' | 'ɭ' | 'ɫ' => 8,
        'r' | 'ɹ' | 'ɾ' | 'ʁ' | 'ɻ' | 'ʀ' | 'ɚ' | 'ɝ' => 9,
        'a' | 'ɑ' | 'æ' | 'ʌ' | 'ɐ' | 'ɒ' => 10,
        'e' | 'ɛ' | 'ə' | 'ɜ' | 'œ' | 'ø' | 'ɵ' => 11,
        'i' | 'ɪ' | 'j' | 'y' | 'ʏ' | 'ɨ' => 12,
        'o' | 'ɔ' => 13,
        'u' | 'ʊ' | 'w' | 'ʉ' | 'ɯ' => 14,
        _ => return None,
    })
}

/// The Azure viseme ID (index into [`AZURE`]) of an IPA phone, or `None` for phones outside
/// its table.
pub fn azure_class(ipa: &str) -> Option<usize> {
    let b = base(ipa);
    if b.is_empty() || b == "_" {
        return Some(0);
    }
    for (prefix, id) in [
        ("aʊ", 9),
        ("aɪ", 11),
        ("ɔɪ", 10),
        ("oʊ", 8),
        ("əʊ", 8),
        ("eɪ", 4),
        ("tʃ", 16),
        ("dʒ", 16),
    ] {
        if b.starts_with(prefix) {
            return Some(id);
        }
    }
    let c = b.chars().next()?;
    Some(match c {
        'æ' | 'ə' | 'ʌ' | 'ɐ' => 1,
        'a' | 'ɑ' | 'ɒ' => 2,
        'ɔ' => 3,
        'e' | 'ɛ' | 'ʊ' | 'œ' | 'ø' | 'ɵ' => 4,
        'ɜ' | 'ɝ' | 'ɚ' => 5,
        'j' | 'i' | 'ɪ' | 'y' | 'ʏ' | 'ɨ' => 6,
        'w' | 'u' | 'ʉ' | 'ɯ' => 7,
        'o' => 8,
        'h' | 'ɦ' => 12,
        'r' | 'ɹ' | 'ɾ' | 'ʁ' | 'ɻ' | 'ʀ' => 13,
        'l' | 'ɫ' | 'ɭ' => 14,
        's' | 'z' => 15,
        'ʃ' | 'ʒ' | 'ɧ' | 'ʂ' | 'ɕ' => 16,
        'θ' | 'ð' => 17,
        'f' | 'v' | 'ɱ' => 18,
        't' | 'd' | 'n' | 'ɖ' | 'ʈ' | 'ɳ' | 'ɲ' => 19,
        'k' | 'g' | 'ɡ' | 'ŋ' | 'x' | 'ɣ' | 'q' | 'ç' => 20,
        'p' | 'b' | 'm' => 21,
        _ => return None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn classes_of_phones() {
        assert_eq!(ARKIT.len(), 52);
        assert_eq!(OCULUS[oculus_class("p").unwrap()], "PP");
        assert_eq!(OCULUS[oculus_class("tʃ").unwrap()], "CH");
        assert_eq!(OCULUS[oculus_class("uː").unwrap()], "ou");
        assert_eq!(OCULUS[oculus_class("_").unwrap()], "sil");
        assert_eq!(oculus_class("h"), None);
        assert_eq!(AZURE[azure_class("aɪ").unwrap()], "ay");
        assert_eq!(AZURE[azure_class("m").unwrap()], "p_b_m");
        assert_eq!(AZURE[azure_class("ð").unwrap()], "th_dh");
    }
}
