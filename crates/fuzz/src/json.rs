//! Grammar-aware mutation of JSON (loop descriptions and `fgdyn solve` cases): the value tree
//! is changed (numbers, types, keys, array lengths), then the text (keys given twice, a
//! byte-order mark, damage, huge keys).

use crate::rng::{Rng, INTERESTING};
use serde_json::{Map, Value};

/// A replacement value of another or the same type.
fn other_value(rng: &mut Rng, old: &Value) -> Value {
    match rng.below(8) {
        0 => Value::Null,
        1 => Value::Bool(rng.chance(0.5)),
        2 => Value::String(
            rng.pick(&[
                "fixed",
                "revolute_y",
                "revolute",
                "nowhere",
                "NaN",
                "inf",
                "",
            ])
            .to_string(),
        ),
        3 => Value::Array(vec![]),
        4 => Value::Object(Map::new()),
        5 => match old {
            Value::Array(a) if !a.is_empty() => {
                let mut a = a.clone();
                a.push(a[0].clone());
                Value::Array(a)
            }
            _ => Value::from(1),
        },
        _ => {
            let t = rng.pick(&INTERESTING);
            match t.parse::<f64>() {
                Ok(x) if x.is_finite() => Value::from(x),
                _ => Value::from(rng.range(-1e3, 1e3)),
            }
        }
    }
}

/// Every value of the tree, as mutable references collected by a walk (paths by index).
fn count(v: &Value) -> usize {
    1 + match v {
        Value::Array(a) => a.iter().map(count).sum(),
        Value::Object(o) => o.values().map(count).sum(),
        _ => 0,
    }
}

fn nth(v: &mut Value, mut k: usize) -> Option<&mut Value> {
    fn go<'a>(v: &'a mut Value, k: &mut usize) -> Option<&'a mut Value> {
        if *k == 0 {
            return Some(v);
        }
        *k -= 1;
        match v {
            Value::Array(a) => a.iter_mut().find_map(|c| go(c, k)),
            Value::Object(o) => o.values_mut().find_map(|c| go(c, k)),
            _ => None,
        }
    }
    go(v, &mut k)
}

/// One mutation of the tree.
fn mutate_once(rng: &mut Rng, root: &mut Value) {
    let k = rng.below(count(root));
    let Some(v) = nth(root, k) else { return };
    match (rng.below(5), v) {
        (0, Value::Object(o)) if !o.is_empty() => {
            let key = o
                .keys()
                .nth(rng.below(o.len()))
                .cloned()
                .unwrap_or_default();
            o.remove(&key);
        }
        (1, Value::Object(o)) => {
            let key = rng
                .pick(&[
                    "q", "qd", "qdd", "tau", "gravity", "closure", "actuated", "axis", "name",
                    "typo",
                ])
                .to_string();
            o.insert(key, Value::from(1));
        }
        (2, Value::Array(a)) if !a.is_empty() => {
            if rng.chance(0.5) {
                a.pop();
            } else {
                a.push(a[0].clone());
            }
        }
        (_, v @ Value::Number(_)) => {
            let x = v.as_f64().unwrap_or(0.0);
            *v = Value::from(x * rng.pick(&[-1.0, 0.0, 1e-300, 1e150, 1e300, 1e-12, 2.0]));
        }
        (_, v) => *v = other_value(rng, v),
    }
}

/// A mutated JSON text (one line, no newline inside).
pub fn mutate(rng: &mut Rng, seed: &Value) -> String {
    let mut v = seed.clone();
    for _ in 0..rng.below(3) {
        mutate_once(rng, &mut v);
    }
    let mut text = serde_json::to_string(&v).expect("values serialise");
    if rng.chance(0.05) {
        // A key given twice: repeat the first member.
        if let Some(Value::Object(o)) = Some(&v) {
            if let Some((key, value)) = o.iter().next() {
                let member = format!("{}:{},", Value::String(key.clone()), value);
                text.insert_str(1, &member);
            }
        }
    }
    if rng.chance(0.02) {
        // Non-JSON numbers, damage.
        let cut = rng.below(text.len().max(1));
        if text.is_char_boundary(cut) {
            let stray = rng.pick(&["NaN", "Infinity", "-", "}", "\"", ",", "1e999"]);
            text.insert_str(cut, stray);
        }
    }
    if rng.chance(0.002) {
        text.insert_str(1, &format!("\"{}\":1,", "k".repeat(1 << 20)));
    }
    text
}
