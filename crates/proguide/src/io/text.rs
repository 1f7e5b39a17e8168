//! Reading input files: bounded size, UTF-8 with a position, and JSON that
//! rejects duplicate keys.

use crate::error::{Error, Result};
use crate::limits::MAX_FILE_BYTES;
use serde::de::{self, Deserialize, Deserializer, MapAccess, SeqAccess, Visitor};
use serde_json::{Map, Number, Value};
use std::io::Read;
use std::path::Path;

/// Read a whole input file, refusing files larger than
/// [`crate::limits::MAX_FILE_BYTES`] before reading them
/// (and while reading, for pipes and other files without a known size).
pub fn read_bytes(path: &Path) -> Result<Vec<u8>> {
    let file = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    let meta = file.metadata().map_err(|e| Error::io(path, e))?;
    if meta.is_dir() {
        return Err(Error::parse(path, "file", "is a folder, expected a file"));
    }
    let too_big = |n: u64| {
        Error::parse(
            path,
            "file",
            format!(
                "is {n} bytes or more, above the limit of {MAX_FILE_BYTES} bytes \
                 (proguide::limits::MAX_FILE_BYTES)"
            ),
        )
    };
    if meta.is_file() && meta.len() > MAX_FILE_BYTES {
        return Err(too_big(meta.len()));
    }
    let cap = if meta.is_file() {
        meta.len() as usize
    } else {
        0
    };
    let mut bytes = Vec::with_capacity(cap);
    file.take(MAX_FILE_BYTES + 1)
        .read_to_end(&mut bytes)
        .map_err(|e| Error::io(path, e))?;
    if bytes.len() as u64 > MAX_FILE_BYTES {
        return Err(too_big(bytes.len() as u64));
    }
    Ok(bytes)
}

/// 1-based line and column (in bytes) of byte `offset`.
pub fn line_col(bytes: &[u8], offset: usize) -> (usize, usize) {
    let offset = offset.min(bytes.len());
    let before = &bytes[..offset];
    let line = before.iter().filter(|&&b| b == b'\n').count() + 1;
    let col = match before.iter().rposition(|&b| b == b'\n') {
        Some(i) => offset - i,
        None => offset + 1,
    };
    (line, col)
}

/// The bytes as UTF-8 text, or an error giving the line and byte offset of
/// the first invalid byte.
pub fn utf8<'a>(bytes: &'a [u8], path: &Path) -> Result<&'a str> {
    std::str::from_utf8(bytes).map_err(|e| {
        let at = e.valid_up_to();
        let (line, col) = line_col(bytes, at);
        Error::parse(
            path,
            format!("line {line}, column {col}"),
            format!(
                "not valid UTF-8 text: invalid byte 0x{:02X} at byte offset {at}",
                bytes[at]
            ),
        )
    })
}

/// Read a text file (bounded size, UTF-8 checked with a position).
pub fn read_text(path: &Path) -> Result<String> {
    let bytes = read_bytes(path)?;
    utf8(&bytes, path)?;
    Ok(String::from_utf8(bytes).expect("checked just above"))
}

/// The message of a serde_json error without its trailing position (the
/// position goes into the error's location instead).
fn json_message(e: &serde_json::Error) -> String {
    let s = e.to_string();
    match s.rfind(" at line ") {
        Some(i) if e.line() > 0 => s[..i].to_string(),
        _ => s,
    }
}

/// Parse JSON text into a [`Value`], rejecting duplicate keys (serde_json
/// would keep the last one silently). Errors give the line and column.
pub fn parse_json(text: &str, path: &Path) -> Result<Value> {
    let mut de = serde_json::Deserializer::from_str(text);
    let v = StrictValue::deserialize(&mut de)
        .and_then(|v| de.end().map(|()| v))
        .map_err(|e| {
            Error::parse(
                path,
                format!("line {}, column {}", e.line(), e.column()),
                format!("malformed JSON: {}", json_message(&e)),
            )
        })?;
    Ok(v.0)
}

/// A JSON value built like [`Value`], but an object with a repeated key is
/// an error naming the key.
struct StrictValue(Value);

impl<'de> Deserialize<'de> for StrictValue {
    fn deserialize<D: Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        d.deserialize_any(StrictVisitor)
    }
}

struct StrictVisitor;

impl<'de> Visitor<'de> for StrictVisitor {
    type Value = StrictValue;

    fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        f.write_str("any JSON value")
    }
    fn visit_bool<E>(self, v: bool) -> std::result::Result<StrictValue, E> {
        Ok(StrictValue(Value::Bool(v)))
    }
    fn visit_i64<E>(self, v: i64) -> std::result::Result<StrictValue, E> {
        Ok(StrictValue(Value::from(v)))
    }
    fn visit_u64<E>(self, v: u64) -> std::result::Result<StrictValue, E> {
        Ok(StrictValue(Value::from(v)))
    }
    fn visit_f64<E: de::Error>(self, v: f64) -> std::result::Result<StrictValue, E> {
        Number::from_f64(v)
            .map(|n| StrictValue(Value::Number(n)))
            .ok_or_else(|| E::custom(format!("number {v} is not finite")))
    }
    fn visit_str<E>(self, v: &str) -> std::result::Result<StrictValue, E> {
        Ok(StrictValue(Value::String(v.to_string())))
    }
    fn visit_string<E>(self, v: String) -> std::result::Result<StrictValue, E> {
        Ok(StrictValue(Value::String(v)))
    }
    fn visit_unit<E>(self) -> std::result::Result<StrictValue, E> {
        Ok(StrictValue(Value::Null))
    }
    fn visit_none<E>(self) -> std::result::Result<StrictValue, E> {
        Ok(StrictValue(Value::Null))
    }
    fn visit_some<D: Deserializer<'de>>(self, d: D) -> std::result::Result<StrictValue, D::Error> {
        StrictValue::deserialize(d)
    }
    fn visit_seq<A: SeqAccess<'de>>(
        self,
        mut seq: A,
    ) -> std::result::Result<StrictValue, A::Error> {
        let mut out = Vec::new();
        while let Some(StrictValue(v)) = seq.next_element()? {
            out.push(v);
        }
        Ok(StrictValue(Value::Array(out)))
    }
    fn visit_map<A: MapAccess<'de>>(
        self,
        mut map: A,
    ) -> std::result::Result<StrictValue, A::Error> {
        let mut out = Map::new();
        while let Some(key) = map.next_key::<String>()? {
            if out.contains_key(&key) {
                return Err(de::Error::custom(format!(
                    "duplicate key {key:?} (each key may appear only once in an object)"
                )));
            }
            let StrictValue(v) = map.next_value()?;
            out.insert(key, v);
        }
        Ok(StrictValue(Value::Object(out)))
    }
}

/// What a file looks like, for readers that are given the wrong kind of file.
pub(crate) fn sniff(bytes: &[u8]) -> Option<&'static str> {
    if bytes.starts_with(b"\x93NUMPY") {
        return Some("an NPY array");
    }
    if bytes.starts_with(b"PK\x03\x04") {
        return Some("a ZIP archive (e.g. an .npz file)");
    }
    let head = &bytes[..bytes.len().min(64)];
    let head = head.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(head);
    let lower: Vec<u8> = head
        .iter()
        .filter(|b| !b.is_ascii_whitespace())
        .map(|b| b.to_ascii_lowercase())
        .collect();
    if lower.starts_with(b"demo,t") {
        return Some("a demonstration CSV");
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn duplicate_keys_are_rejected_with_position() {
        let p = Path::new("x.json");
        let e = parse_json("{\"a\": 1,\n \"a\": 2}", p)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("duplicate key \"a\"") && e.contains("line 2"),
            "{e}"
        );
        let v = parse_json("{\"a\": [1, 2.5, \"s\", null, true, {\"b\": {}}]}", p).unwrap();
        assert_eq!(v["a"][1], 2.5);
        assert_eq!(v["a"][0].as_u64(), Some(1));
        assert!(parse_json("{} x", p).is_err());
        let deep = "[".repeat(10_000);
        assert!(parse_json(&deep, p).is_err());
    }

    #[test]
    fn utf8_errors_give_line_and_offset() {
        let e = utf8(b"ab\ncd\xFFe", Path::new("x.csv"))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("line 2, column 3") && e.contains("byte offset 5"),
            "{e}"
        );
    }
}
