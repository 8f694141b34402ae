//! SSML input: telling SSML from plain text, and a well-formedness check before eSpeak NG
//! reads it (eSpeak NG itself is lenient: it skips what it cannot parse, so that a broken tag
//! would otherwise pass unnoticed).

use crate::error::{Error, Result};

/// Whether a text is SSML.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Markup {
    /// SSML when the text's root element is `<speak` (after an optional `<?xml …?>`
    /// declaration, comments and white space), else plain text.
    #[default]
    Auto,
    /// Plain text: `<` and `>` are read as characters.
    Text,
    /// SSML, whatever the text starts with (eSpeak NG accepts SSML elements without a
    /// `<speak>` root).
    Ssml,
}

impl Markup {
    /// Whether `text` is to be read as SSML under this setting.
    pub fn is_ssml(self, text: &str) -> bool {
        match self {
            Markup::Auto => is_ssml(text),
            Markup::Text => false,
            Markup::Ssml => true,
        }
    }
}

/// Whether `text`'s root element is `<speak` (an optional BOM, `<?xml …?>` declaration,
/// comments and white space before it).
pub fn is_ssml(text: &str) -> bool {
    let mut s = text.trim_start_matches('\u{feff}').trim_start();
    loop {
        if let Some(rest) = s.strip_prefix("<?") {
            match rest.find("?>") {
                Some(k) => s = rest[k + 2..].trim_start(),
                None => return false,
            }
        } else if let Some(rest) = s.strip_prefix("<!--") {
            match rest.find("-->") {
                Some(k) => s = rest[k + 3..].trim_start(),
                None => return false,
            }
        } else {
            break;
        }
    }
    s.strip_prefix("<speak")
        .is_some_and(|r| r.starts_with(|c: char| c == '>' || c == '/' || c.is_whitespace()))
}

/// The most elements open at once (a deeper nesting is refused, not followed).
const MAX_DEPTH: usize = 256;

/// Checks that SSML `text` is well-formed enough for eSpeak NG to act on it as written:
/// every `<` starts a tag that ends with `>` (quotes respected), every element opened is
/// closed in order, `<!-- -->` comments and `<?…?>` declarations are closed, and `&` starts
/// an entity ending in `;`. Errors name the byte offset and the problem.
pub fn check_ssml(text: &str) -> Result<()> {
    let bad = |at: usize, what: String| Err(Error::Invalid(format!("SSML, byte {at}: {what}")));
    let b = text.as_bytes();
    let mut open: Vec<(String, usize)> = Vec::new();
    let mut i = 0;
    while i < b.len() {
        match b[i] {
            b'&' => {
                let end = b[i..].iter().take(12).position(|&c| c == b';');
                let ok = end.is_some_and(|k| {
                    k > 1
                        && b[i + 1..i + k]
                            .iter()
                            .all(|c| c.is_ascii_alphanumeric() || *c == b'#')
                });
                if !ok {
                    return bad(
                        i,
                        "`&` that does not start an entity (write `&amp;`)".into(),
                    );
                }
                i += 1;
            }
            b'<' => {
                let start = i;
                if text[i..].starts_with("<!--") {
                    match text[i + 4..].find("-->") {
                        Some(k) => i += 4 + k + 3,
                        None => return bad(start, "comment `<!--` is never closed".into()),
                    }
                    continue;
                }
                if text[i..].starts_with("<?") {
                    match text[i + 2..].find("?>") {
                        Some(k) => i += 2 + k + 2,
                        None => return bad(start, "declaration `<?` is never closed".into()),
                    }
                    continue;
                }
                // Find the tag's `>`, outside quoted attribute values.
                let mut quote = None;
                let mut j = i + 1;
                let end = loop {
                    let Some(&c) = b.get(j) else {
                        return bad(start, "tag never ends (no `>`)".into());
                    };
                    match (quote, c) {
                        (None, b'"' | b'\'') => quote = Some(c),
                        (Some(q), _) if c == q => quote = None,
                        (None, b'<') => {
                            return bad(start, format!("tag never ends (`<` at byte {j} first)"))
                        }
                        (None, b'>') => break j,
                        _ => {}
                    }
                    j += 1;
                };
                let inner = &text[i + 1..end];
                let (closing, body) = match inner.strip_prefix('/') {
                    Some(r) => (true, r),
                    None => (false, inner),
                };
                let self_closing = !closing && body.ends_with('/');
                let name: String = body
                    .trim_end_matches('/')
                    .chars()
                    .take_while(|c| !c.is_whitespace())
                    .collect();
                if name.is_empty()
                    || !name
                        .chars()
                        .all(|c| c.is_alphanumeric() || matches!(c, '-' | '_' | ':' | '.'))
                {
                    return bad(start, format!("`<{inner}>` is not a tag"));
                }
                if closing {
                    match open.pop() {
                        Some((n, _)) if n == name => {}
                        Some((n, at)) => {
                            return bad(
                                start,
                                format!("`</{name}>` closes `<{n}>` opened at byte {at}"),
                            )
                        }
                        None => return bad(start, format!("`</{name}>` closes nothing")),
                    }
                } else if !self_closing {
                    if open.len() >= MAX_DEPTH {
                        return bad(start, format!("elements nested deeper than {MAX_DEPTH}"));
                    }
                    open.push((name, start));
                }
                i = end + 1;
            }
            _ => i += 1,
        }
    }
    match open.pop() {
        Some((n, at)) => bad(at, format!("`<{n}>` is never closed")),
        None => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn detects_a_speak_root() {
        assert!(is_ssml("<speak>hi</speak>"));
        assert!(is_ssml(
            "\u{feff}<?xml version=\"1.0\"?>\n<!-- x --> <speak version=\"1.1\">hi</speak>"
        ));
        assert!(!is_ssml("speak <speak>"));
        assert!(!is_ssml("<speaker>"));
        assert!(!is_ssml("a < b"));
        assert!(!is_ssml("<?xml"));
        assert!(Markup::Ssml.is_ssml("hello <break/>"));
        assert!(!Markup::Text.is_ssml("<speak>hi</speak>"));
    }

    #[test]
    fn well_formed_ssml_passes_and_malformed_names_the_byte() {
        check_ssml(
            "<?xml version=\"1.0\"?><speak>Hello <break time=\"500ms\"/> <prosody rate=\"slow\" \
             pitch='+10%'>w&amp;orld</prosody> <!-- c --><say-as interpret-as=\"characters\">abc</say-as></speak>",
        )
        .unwrap();
        let cases = [
            (
                "<speak>Hello <break time=\"500ms\" world</speak>",
                "byte 13",
            ),
            ("<speak>Hello", "byte 0: `<speak>` is never closed"),
            ("<speak><prosody>x</speak>", "closes `<prosody>`"),
            ("<speak>x</speak></speak>", "closes nothing"),
            ("<speak>a & b</speak>", "byte 9"),
            ("<speak><!-- x</speak>", "comment"),
            ("<speak>< b</speak>", "byte 7: tag never ends"),
            ("<speak><  ></speak>", "not a tag"),
            ("<speak><break time=\"5></speak>", "never ends"),
        ];
        for (text, want) in cases {
            let e = check_ssml(text).unwrap_err().to_string();
            assert!(e.contains(want), "{text}: {e}");
        }
        // Hostile input: deep nesting and long garbage end with an error, not a crash.
        let deep = "<a>".repeat(10_000);
        assert!(check_ssml(&deep).is_err());
        let junk: String = (0..20_000u32)
            .map(|i| char::from_u32(32 + (i * 7919) % 95).unwrap_or('x'))
            .collect();
        let _ = check_ssml(&junk);
        let _ = check_ssml("<ä\u{1F600}>&#;<");
    }
}
