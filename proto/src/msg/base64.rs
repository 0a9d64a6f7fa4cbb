//! Standard base64 (RFC 4648, with `=` padding): how image bytes travel inside a JSON
//! envelope ([`super::plant::CameraImage::data`]), the same form Foxglove's JSON encoding
//! uses for `bytes` fields.

/// The standard alphabet.
const ALPHABET: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
/// Marks a byte that is not in the alphabet.
const INVALID: u8 = 0xff;

const fn decode_table() -> [u8; 256] {
    let mut t = [INVALID; 256];
    let mut i = 0;
    while i < 64 {
        t[ALPHABET[i] as usize] = i as u8;
        i += 1;
    }
    t
}

static DECODE: [u8; 256] = decode_table();

/// Why a base64 text does not decode.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum Base64Error {
    #[error("base64 length {0} is not a multiple of 4")]
    Length(usize),
    #[error("byte {byte:#04x} at {at} is not base64")]
    Byte { byte: u8, at: usize },
}

/// `bytes` as base64 text.
pub fn encode(bytes: &[u8]) -> String {
    let mut out = Vec::with_capacity(bytes.len().div_ceil(3) * 4);
    let mut chunks = bytes.chunks_exact(3);
    for c in &mut chunks {
        let n = (u32::from(c[0]) << 16) | (u32::from(c[1]) << 8) | u32::from(c[2]);
        out.extend_from_slice(&[
            ALPHABET[(n >> 18) as usize & 63],
            ALPHABET[(n >> 12) as usize & 63],
            ALPHABET[(n >> 6) as usize & 63],
            ALPHABET[n as usize & 63],
        ]);
    }
    let rest = chunks.remainder();
    if !rest.is_empty() {
        let b1 = rest.get(1).copied().unwrap_or(0);
        let n = (u32::from(rest[0]) << 16) | (u32::from(b1) << 8);
        out.push(ALPHABET[(n >> 18) as usize & 63]);
        out.push(ALPHABET[(n >> 12) as usize & 63]);
        out.push(if rest.len() == 2 {
            ALPHABET[(n >> 6) as usize & 63]
        } else {
            b'='
        });
        out.push(b'=');
    }
    // the alphabet and '=' are ASCII
    String::from_utf8(out).unwrap_or_default()
}

/// The bytes of base64 `text`; fails on a length that is not a multiple of 4 or a byte
/// outside the alphabet (padding only at the end).
pub fn decode(text: &str) -> Result<Vec<u8>, Base64Error> {
    let b = text.as_bytes();
    if !b.len().is_multiple_of(4) {
        return Err(Base64Error::Length(b.len()));
    }
    let pad = b.iter().rev().take(2).take_while(|&&c| c == b'=').count();
    let mut out = Vec::with_capacity(b.len() / 4 * 3);
    let bad = |at: usize| Base64Error::Byte { byte: b[at], at };
    for (k, q) in b.chunks_exact(4).enumerate() {
        let last = (k + 1) * 4 == b.len();
        let used = if last { 4 - pad } else { 4 };
        let mut n = 0u32;
        for (j, &c) in q.iter().enumerate() {
            let v = if j < used { DECODE[c as usize] } else { 0 };
            if v == INVALID {
                return Err(bad(k * 4 + j));
            }
            n = (n << 6) | u32::from(v);
        }
        out.push((n >> 16) as u8);
        if used > 2 {
            out.push((n >> 8) as u8);
        }
        if used > 3 {
            out.push(n as u8);
        }
    }
    Ok(out)
}

/// serde `with` module: a `Vec<u8>` as a base64 string.
pub mod serde_bytes {
    use serde::{Deserialize, Deserializer, Serializer};

    pub fn serialize<S: Serializer>(bytes: &[u8], s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(&super::encode(bytes))
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<u8>, D::Error> {
        let text = String::deserialize(d)?;
        super::decode(&text).map_err(serde::de::Error::custom)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rfc4648_vectors() {
        for (raw, b64) in [
            ("", ""),
            ("f", "Zg=="),
            ("fo", "Zm8="),
            ("foo", "Zm9v"),
            ("foob", "Zm9vYg=="),
            ("fooba", "Zm9vYmE="),
            ("foobar", "Zm9vYmFy"),
        ] {
            assert_eq!(encode(raw.as_bytes()), b64);
            assert_eq!(decode(b64).unwrap(), raw.as_bytes());
        }
    }

    #[test]
    fn every_byte_round_trips_and_garbage_is_refused() {
        let all: Vec<u8> = (0..=255u8).cycle().take(1000).collect();
        assert_eq!(decode(&encode(&all)).unwrap(), all);
        assert_eq!(decode("Zm9"), Err(Base64Error::Length(3)));
        assert!(matches!(
            decode("Zm*v"),
            Err(Base64Error::Byte { at: 2, .. })
        ));
        assert!(matches!(
            decode("Z=9v"),
            Err(Base64Error::Byte { at: 1, .. })
        ));
    }
}
