//! OSC 1.0 encoding and decoding (the subset VMC uses): messages with `i` (int32), `f`
//! (float32) and `s` (string) arguments, and bundles of messages. Big-endian, every item
//! padded to a multiple of 4 bytes (opensoundcontrol.org, "The Open Sound Control 1.0
//! Specification").

/// An OSC argument.
#[derive(Debug, Clone, PartialEq)]
pub enum Arg {
    /// `i`: 32-bit integer.
    Int(i32),
    /// `f`: 32-bit float.
    Float(f32),
    /// `s`: string (no NUL inside).
    Str(String),
}

/// An OSC message: an address pattern and its arguments.
#[derive(Debug, Clone, PartialEq)]
pub struct Message {
    /// Address, starting with `/`.
    pub address: String,
    /// Arguments.
    pub args: Vec<Arg>,
}

fn push_str(out: &mut Vec<u8>, s: &str) {
    out.extend(s.bytes().filter(|b| *b != 0));
    out.push(0);
    while out.len() % 4 != 0 {
        out.push(0);
    }
}

impl Message {
    /// A message.
    pub fn new(address: &str, args: Vec<Arg>) -> Message {
        Message {
            address: address.to_string(),
            args,
        }
    }

    /// Appends the message's bytes to `out`.
    pub fn encode_into(&self, out: &mut Vec<u8>) {
        push_str(out, &self.address);
        let mut tags = String::from(",");
        for a in &self.args {
            tags.push(match a {
                Arg::Int(_) => 'i',
                Arg::Float(_) => 'f',
                Arg::Str(_) => 's',
            });
        }
        push_str(out, &tags);
        for a in &self.args {
            match a {
                Arg::Int(v) => out.extend_from_slice(&v.to_be_bytes()),
                Arg::Float(v) => out.extend_from_slice(&v.to_be_bytes()),
                Arg::Str(s) => push_str(out, s),
            }
        }
    }

    /// The message's bytes.
    pub fn encode(&self) -> Vec<u8> {
        let mut out = Vec::new();
        self.encode_into(&mut out);
        out
    }
}

/// Encodes `messages` as one bundle with the time tag "immediately" (1).
pub fn encode_bundle(messages: &[Message]) -> Vec<u8> {
    let mut out = Vec::new();
    push_str(&mut out, "#bundle");
    out.extend_from_slice(&1u64.to_be_bytes());
    let mut m = Vec::new();
    for msg in messages {
        m.clear();
        msg.encode_into(&mut m);
        out.extend_from_slice(&(m.len() as u32).to_be_bytes());
        out.extend_from_slice(&m);
    }
    out
}

/// Why a packet could not be decoded, with the byte offset.
#[derive(Debug, Clone, PartialEq)]
pub struct DecodeError {
    /// Byte offset in the packet.
    pub offset: usize,
    /// The problem.
    pub problem: String,
}

impl std::fmt::Display for DecodeError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "OSC packet, byte {}: {}", self.offset, self.problem)
    }
}

struct Reader<'a> {
    b: &'a [u8],
    at: usize,
}

impl Reader<'_> {
    fn err<T>(&self, problem: &str) -> Result<T, DecodeError> {
        Err(DecodeError {
            offset: self.at,
            problem: problem.to_string(),
        })
    }
    fn string(&mut self) -> Result<String, DecodeError> {
        let rest = &self.b[self.at.min(self.b.len())..];
        let Some(end) = rest.iter().position(|c| *c == 0) else {
            return self.err("string without a NUL");
        };
        let s = std::str::from_utf8(&rest[..end])
            .map_err(|_| DecodeError {
                offset: self.at,
                problem: "string is not UTF-8".into(),
            })?
            .to_string();
        let padded = (end + 4) & !3;
        if padded > rest.len() {
            return self.err("string padding past the end");
        }
        self.at += padded;
        Ok(s)
    }
    fn word(&mut self) -> Result<[u8; 4], DecodeError> {
        if self.at + 4 > self.b.len() {
            return self.err("argument past the end");
        }
        let w = [
            self.b[self.at],
            self.b[self.at + 1],
            self.b[self.at + 2],
            self.b[self.at + 3],
        ];
        self.at += 4;
        Ok(w)
    }
}

fn decode_message(b: &[u8], base: usize) -> Result<Message, DecodeError> {
    let mut r = Reader { b, at: 0 };
    let fix = |mut e: DecodeError| {
        e.offset += base;
        e
    };
    let address = r.string().map_err(fix)?;
    if !address.starts_with('/') {
        return Err(fix(DecodeError {
            offset: 0,
            problem: format!("address `{address}` does not start with /"),
        }));
    }
    let tags = r.string().map_err(fix)?;
    let Some(tags) = tags.strip_prefix(',') else {
        return Err(fix(DecodeError {
            offset: r.at,
            problem: "type tags do not start with ,".into(),
        }));
    };
    let mut args = Vec::new();
    for t in tags.chars() {
        args.push(match t {
            'i' => Arg::Int(i32::from_be_bytes(r.word().map_err(fix)?)),
            'f' => Arg::Float(f32::from_be_bytes(r.word().map_err(fix)?)),
            's' => Arg::Str(r.string().map_err(fix)?),
            other => {
                return Err(fix(DecodeError {
                    offset: r.at,
                    problem: format!("unsupported type tag `{other}`"),
                }))
            }
        });
    }
    Ok(Message { address, args })
}

/// Decodes a packet (a message or a bundle, nested bundles flattened) into its messages.
pub fn decode(packet: &[u8]) -> Result<Vec<Message>, DecodeError> {
    let mut out = Vec::new();
    decode_into(packet, 0, &mut out, 0)?;
    Ok(out)
}

fn decode_into(
    b: &[u8],
    base: usize,
    out: &mut Vec<Message>,
    depth: usize,
) -> Result<(), DecodeError> {
    if !b.starts_with(b"#bundle\0") {
        out.push(decode_message(b, base)?);
        return Ok(());
    }
    if depth > 8 {
        return Err(DecodeError {
            offset: base,
            problem: "bundles nested deeper than 8".into(),
        });
    }
    let mut at = 16;
    if b.len() < at {
        return Err(DecodeError {
            offset: base,
            problem: "bundle shorter than its header".into(),
        });
    }
    while at < b.len() {
        if at + 4 > b.len() {
            return Err(DecodeError {
                offset: base + at,
                problem: "element size past the end".into(),
            });
        }
        let n = u32::from_be_bytes([b[at], b[at + 1], b[at + 2], b[at + 3]]) as usize;
        at += 4;
        if n % 4 != 0 || at + n > b.len() {
            return Err(DecodeError {
                offset: base + at - 4,
                problem: format!("element size {n} is not a multiple of 4 or runs past the end"),
            });
        }
        decode_into(&b[at..at + n], base + at, out, depth + 1)?;
        at += n;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn message_bytes_follow_the_spec() {
        // The spec's example: "/oscillator/4/frequency" ,f 440.0.
        let m = Message::new("/oscillator/4/frequency", vec![Arg::Float(440.0)]);
        let b = m.encode();
        assert_eq!(b.len(), 32);
        assert_eq!(&b[..24], b"/oscillator/4/frequency\0");
        assert_eq!(&b[24..28], b",f\0\0");
        assert_eq!(&b[28..], &[0x43, 0xdc, 0x00, 0x00]);
        assert_eq!(decode(&b).unwrap(), vec![m]);
    }

    #[test]
    fn bundles_round_trip_and_bad_packets_are_errors() {
        let ms = vec![
            Message::new(
                "/VMC/Ext/Blend/Val",
                vec![Arg::Str("jawOpen".into()), Arg::Float(0.25)],
            ),
            Message::new("/VMC/Ext/Blend/Apply", vec![]),
            Message::new("/x", vec![Arg::Int(-3)]),
        ];
        let b = encode_bundle(&ms);
        assert_eq!(decode(&b).unwrap(), ms);
        for n in 0..b.len() {
            // Every truncation is an error or a shorter valid bundle, never a panic.
            let _ = decode(&b[..n]);
        }
        assert!(decode(b"nope\0\0\0\0")
            .unwrap_err()
            .to_string()
            .contains("byte 0"));
    }
}
