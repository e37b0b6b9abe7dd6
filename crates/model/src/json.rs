//! JSON as fgdyn reads it: like `serde_json::from_str::<Value>`, but an object that names a
//! key twice is an error (serde_json keeps the last value without notice, so a second `"qdd"`
//! could silently turn a case into another problem). Used for loop descriptions and by the
//! `fgdyn solve` cases.

use crate::excerpt;
use serde::de::{self, Deserialize, Deserializer, MapAccess, SeqAccess, Visitor};
use serde_json::{Map, Value};
use std::fmt;

/// Parses JSON text; a key given twice in one object is an error (a data error of serde_json,
/// `e.is_data()`, with the line and column after the second key).
///
/// ```
/// let v = fgdyn_model::json::parse_strict(r#"{"q": [1, 2], "qd": [0, 0]}"#).unwrap();
/// assert_eq!(v["q"][1], 2.0);
/// let e = fgdyn_model::json::parse_strict(r#"{"q": [1], "q": [2]}"#).unwrap_err();
/// assert!(e.is_data());
/// assert_eq!(e.to_string(), "field \"q\" is given twice at line 1 column 14");
/// ```
pub fn parse_strict(text: &str) -> Result<Value, serde_json::Error> {
    let mut de = serde_json::Deserializer::from_str(text);
    let v = Strict::deserialize(&mut de)?;
    de.end()?;
    Ok(v.0)
}

/// The kind of a JSON value with its article, for messages (`"must be an array, got a
/// string"`): shared by the contacts form and the CLI's cases.
///
/// ```
/// use serde_json::json;
/// assert_eq!(fgdyn_model::json::type_name(&json!([1])), "an array");
/// assert_eq!(fgdyn_model::json::type_name(&json!(null)), "null");
/// ```
pub fn type_name(v: &Value) -> &'static str {
    match v {
        Value::Null => "null",
        Value::Bool(_) => "a boolean",
        Value::Number(_) => "a number",
        Value::String(_) => "a string",
        Value::Array(_) => "an array",
        Value::Object(_) => "an object",
    }
}

/// A [`Value`] deserialised with the duplicate-key check.
struct Strict(Value);

impl<'de> Deserialize<'de> for Strict {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Strict, D::Error> {
        d.deserialize_any(StrictVisitor)
    }
}

struct StrictVisitor;

impl<'de> Visitor<'de> for StrictVisitor {
    type Value = Strict;

    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("any JSON value")
    }
    fn visit_bool<E>(self, v: bool) -> Result<Strict, E> {
        Ok(Strict(Value::Bool(v)))
    }
    fn visit_i64<E>(self, v: i64) -> Result<Strict, E> {
        Ok(Strict(Value::from(v)))
    }
    fn visit_u64<E>(self, v: u64) -> Result<Strict, E> {
        Ok(Strict(Value::from(v)))
    }
    fn visit_f64<E>(self, v: f64) -> Result<Strict, E> {
        // serde_json never hands out a non-finite number; `from` would make it null.
        Ok(Strict(Value::from(v)))
    }
    fn visit_str<E>(self, v: &str) -> Result<Strict, E> {
        Ok(Strict(Value::String(v.to_string())))
    }
    fn visit_string<E>(self, v: String) -> Result<Strict, E> {
        Ok(Strict(Value::String(v)))
    }
    fn visit_unit<E>(self) -> Result<Strict, E> {
        Ok(Strict(Value::Null))
    }
    fn visit_none<E>(self) -> Result<Strict, E> {
        Ok(Strict(Value::Null))
    }
    fn visit_some<D: Deserializer<'de>>(self, d: D) -> Result<Strict, D::Error> {
        Strict::deserialize(d)
    }
    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Strict, A::Error> {
        let mut items = Vec::new();
        while let Some(Strict(v)) = seq.next_element()? {
            items.push(v);
        }
        Ok(Strict(Value::Array(items)))
    }
    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Strict, A::Error> {
        let mut obj = Map::new();
        while let Some(key) = map.next_key::<String>()? {
            if obj.contains_key(&key) {
                return Err(de::Error::custom(format_args!(
                    "field \"{}\" is given twice",
                    excerpt(&key)
                )));
            }
            let Strict(v) = map.next_value()?;
            obj.insert(key, v);
        }
        Ok(Strict(Value::Object(obj)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn same_values_as_serde_json() {
        for text in [
            r#"{"a": [1, -2, 3.5e-7, 18446744073709551615, true, null, "x\u0041"], "b": {}}"#,
            "[]",
            "  0.1 ",
            r#"{"nested": {"a": {"b": [[], {}]}}}"#,
        ] {
            let want: Value = serde_json::from_str(text).unwrap();
            assert_eq!(parse_strict(text).unwrap(), want, "{text}");
        }
    }

    #[test]
    fn duplicates_and_garbage() {
        // Duplicates at any depth, also when spelt with an escape.
        for text in [
            r#"{"q": 1, "q": 2}"#,
            r#"{"a": {"b": 1, "b": 1}}"#,
            r#"[{"x": 0}, {"q": 1, "\u0071": 2}]"#,
        ] {
            let e = parse_strict(text).unwrap_err();
            assert!(
                e.is_data() && e.to_string().contains("is given twice"),
                "{text}: {e}"
            );
        }
        // The key is quoted bounded.
        let key = "k".repeat(1 << 20);
        let e = parse_strict(&format!(r#"{{"{key}": 1, "{key}": 2}}"#)).unwrap_err();
        assert!(e.to_string().len() < 200, "{}", e.to_string().len());
        // Not JSON, trailing text, too deep: serde_json's errors.
        for text in ["{", "[1] x", &"[".repeat(100_000)] {
            let e = parse_strict(text).unwrap_err();
            assert!(e.is_syntax() || e.is_eof(), "{text:.20}: {e}");
        }
    }
}
