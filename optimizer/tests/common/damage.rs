//! Damage for the property tests of the readers (shared by `optimizer/tests/proptest_readers.rs` and
//! `tests/proptest_settings.rs`): truncations, byte flips, numbers replaced by huge, tiny or non-finite ones,
//! hostile names, repeated slices.

#![allow(dead_code)]

use proptest::prelude::*;

/// Replacements for a number of the file: values a reader must survive.
const HOSTILE_NUMBERS: &[&str] = &[
    "1e309",
    "-1e309",
    "NaN",
    "inf",
    "-inf",
    "1e-400",
    "-0",
    "18446744073709551616",
    "-9223372036854775809",
    "4294967296",
    "1.7976931348623157e308",
    "0x10",
    "",
];

/// Replacements for a name (a quoted string or an XML name attribute).
const HOSTILE_NAMES: &[&str] = &[
    "",
    " ",
    "../../etc/passwd",
    "a\u{0}b",
    "\u{202e}evil",
    "名前",
    "\\",
    "\"",
    "<",
    "&amp;",
    "x,y",
];

/// One way of damaging a text.
#[derive(Clone, Debug)]
pub enum Damage {
    /// Keep the first fraction of the bytes.
    Truncate(f64),
    /// Set the byte at a fraction of the length.
    Flip(f64, u8),
    /// Replace the k-th number-like token.
    Number(usize, usize),
    /// Replace the k-th quoted string (or the text between a `name="` and its `"`).
    Name(usize, usize),
    /// Repeat a slice of the text (a duplicated table, element or row).
    Repeat(f64, f64),
}

pub fn damage() -> impl Strategy<Value = Damage> {
    prop_oneof![
        (0.0..1.0f64).prop_map(Damage::Truncate),
        (0.0..1.0f64, any::<u8>()).prop_map(|(f, b)| Damage::Flip(f, b)),
        (0..400usize, 0..HOSTILE_NUMBERS.len()).prop_map(|(k, h)| Damage::Number(k, h)),
        (0..200usize, 0..HOSTILE_NAMES.len()).prop_map(|(k, h)| Damage::Name(k, h)),
        (0.0..1.0f64, 0.0..0.2f64).prop_map(|(a, l)| Damage::Repeat(a, l)),
    ]
}

/// Spans of number-like tokens (digits with sign, point and exponent).
fn number_spans(s: &[u8]) -> Vec<(usize, usize)> {
    let mut out = vec![];
    let mut i = 0;
    while i < s.len() {
        if s[i].is_ascii_digit() {
            let mut a = i;
            if a > 0 && (s[a - 1] == b'-' || s[a - 1] == b'.') {
                a -= 1;
            }
            let mut b = i;
            while b < s.len() && (s[b].is_ascii_digit() || b".eE-+".contains(&s[b])) {
                b += 1;
            }
            out.push((a, b));
            i = b;
        } else {
            i += 1;
        }
    }
    out
}

/// Spans between pairs of double quotes.
fn quoted_spans(s: &[u8]) -> Vec<(usize, usize)> {
    let q: Vec<usize> = (0..s.len()).filter(|&i| s[i] == b'"').collect();
    q.chunks_exact(2).map(|p| (p[0] + 1, p[1])).collect()
}

fn splice(s: &[u8], (a, b): (usize, usize), with: &str) -> Vec<u8> {
    let mut out = s[..a].to_vec();
    out.extend_from_slice(with.as_bytes());
    out.extend_from_slice(&s[b..]);
    out
}

fn apply(s: &[u8], d: &Damage) -> Vec<u8> {
    let at = |f: f64| ((s.len() as f64 * f) as usize).min(s.len().saturating_sub(1));
    match *d {
        Damage::Truncate(f) => s[..at(f)].to_vec(),
        Damage::Flip(f, b) => {
            let mut out = s.to_vec();
            if !out.is_empty() {
                out[at(f)] = b;
            }
            out
        }
        Damage::Number(k, h) => {
            let spans = number_spans(s);
            match spans.get(k % spans.len().max(1)) {
                Some(&span) => splice(s, span, HOSTILE_NUMBERS[h]),
                None => s.to_vec(),
            }
        }
        Damage::Name(k, h) => {
            let spans = quoted_spans(s);
            match spans.get(k % spans.len().max(1)) {
                Some(&span) => splice(s, span, HOSTILE_NAMES[h]),
                None => s.to_vec(),
            }
        }
        Damage::Repeat(a, l) => {
            let (a, b) = (at(a), at((a + l).min(1.0)));
            let mut out = s[..b].to_vec();
            out.extend_from_slice(&s[a..]);
            out
        }
    }
}

/// The damaged text as the readers get it (they take `&str`: invalid UTF-8 is replaced, as a caller's
/// `from_utf8_lossy` would, or refused earlier by `read_to_string`).
pub fn damaged_text(s: &str, ds: &[Damage]) -> String {
    let mut b = s.as_bytes().to_vec();
    for d in ds {
        b = apply(&b, d);
    }
    String::from_utf8_lossy(&b).into_owned()
}

pub fn config() -> ProptestConfig {
    ProptestConfig {
        cases: 96,
        failure_persistence: None,
        ..ProptestConfig::default()
    }
}
