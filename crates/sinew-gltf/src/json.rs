//! Parsing the glTF JSON without `gltf-json`'s validation, which both panics on some hostile
//! files (an attribute naming an accessor that does not exist indexes out of bounds inside
//! gltf-json 1.4.1) and refuses files the Khronos glTF-Validator calls valid.
//!
//! The text is parsed into a [`serde_json::Value`] first, repaired where the spec allows what
//! gltf-json's types do not, and only then deserialised into [`Root`] — behind `catch_unwind` as
//! a last line, so a panic inside the dependency becomes a [`GltfError`]. Nothing here trusts an
//! index: the builder checks every index it follows (see `import`).
//!
//! Repairs (each one recorded in [`Repairs`] and reported as a warning):
//! - an integer written as a float (`"count": 3.0`) is read as the integer;
//! - a scene without `nodes` has no nodes;
//! - an animation channel whose target has no `node` (KHR_animation_pointer writes them so) is
//!   skipped by the builder; a placeholder node 0 is written for gltf-json's sake.
//!
//! Refusals: an index above `u32::MAX - 1` (gltf-json would silently wrap it to a small one).

use std::collections::HashSet;

use gltf::json::Root;
use serde_json::{Map, Number, Value};

use crate::error::{ErrorKind, GltfError, Result};

/// What [`parse`] repaired, for the builder and for warnings.
#[derive(Debug, Default, Clone)]
pub(crate) struct Repairs {
    /// (animation, channel) pairs whose target had no `node`: the builder skips them.
    pub channels_without_node: HashSet<(usize, usize)>,
    /// Warnings to report, `"<object>: <message>"`.
    pub warnings: Vec<String>,
}

/// Object keys whose value is a single index into a top-level array.
const INDEX_KEYS: &[&str] = &[
    "node",
    "mesh",
    "skin",
    "sampler",
    "input",
    "output",
    "bufferView",
    "buffer",
    "scene",
    "source",
    "index",
    "skeleton",
    "inverseBindMatrices",
    "indices",
    "material",
    "camera",
];

/// Object keys whose value is an array of indices.
const INDEX_ARRAY_KEYS: &[&str] = &["children", "joints", "nodes"];

/// Largest index accepted: gltf-json stores indices as `u32` and truncates larger ones.
const MAX_INDEX: u64 = u32::MAX as u64 - 1;

fn json_err(context: impl Into<String>, message: impl Into<String>) -> GltfError {
    GltfError::new(ErrorKind::Json, context, message)
}

/// Parses and repairs the JSON chunk / `.gltf` text into a gltf-json [`Root`] without running
/// gltf-json's validation.
pub(crate) fn parse(text: &[u8]) -> Result<(Root, Repairs)> {
    let mut value: Value =
        serde_json::from_slice(text).map_err(|e| json_err("json", e.to_string()))?;
    let Value::Object(top) = &mut value else {
        return Err(json_err("json", "the top level is not a JSON object"));
    };
    let mut repairs = Repairs::default();
    let mut floats = 0usize;
    normalise_numbers(top, &mut floats, &mut Vec::new())?;
    if floats > 0 {
        // Valid JSON for an integer (the validator accepts it); not worth a warning.
        tracing::debug!(
            floats,
            "integral numbers written as floats read as integers"
        );
    }
    if let Some(Value::Array(scenes)) = top.get_mut("scenes") {
        for s in scenes.iter_mut() {
            if let Value::Object(s) = s {
                s.entry("nodes").or_insert_with(|| Value::Array(Vec::new()));
            }
        }
    }
    if let Some(Value::Array(anims)) = top.get_mut("animations") {
        for (ai, a) in anims.iter_mut().enumerate() {
            let Some(Value::Array(chans)) = a.get_mut("channels") else {
                continue;
            };
            for (ci, c) in chans.iter_mut().enumerate() {
                if let Some(Value::Object(t)) = c.get_mut("target")
                    && !t.contains_key("node")
                {
                    t.insert("node".into(), Value::from(0u32));
                    repairs.channels_without_node.insert((ai, ci));
                }
            }
        }
    }
    // gltf-json's deserialisers are not known to panic, but a panic there must not take the
    // host down: it becomes an error.
    let root = std::panic::catch_unwind(move || serde_json::from_value::<Root>(value))
        .map_err(|_| {
            json_err(
                "json",
                "gltf-json panicked while deserialising the document",
            )
        })?
        .map_err(|e| json_err("json", e.to_string()))?;
    Ok((root, repairs))
}

/// Rewrites integral floats as integers and refuses indices gltf-json would truncate. `path`
/// holds the keys above `obj` (joined only for an error message, so a large document costs
/// no allocation per key); `extras` are left alone.
fn normalise_numbers<'a>(
    obj: &'a mut Map<String, Value>,
    floats: &mut usize,
    path: &mut Vec<&'a str>,
) -> Result<()> {
    // The parser caps nesting at 128 levels, so this recursion is bounded.
    for (k, v) in obj.iter_mut() {
        if k == "extras" {
            continue;
        }
        path.push(k.as_str());
        if INDEX_KEYS.contains(&k.as_str()) {
            check_index(v, path)?;
        } else if INDEX_ARRAY_KEYS.contains(&k.as_str())
            && let Value::Array(a) = &*v
        {
            for x in a {
                check_index(x, path)?;
            }
        }
        normalise_value(v, floats, path)?;
        path.pop();
    }
    Ok(())
}

fn normalise_value<'a>(
    v: &'a mut Value,
    floats: &mut usize,
    path: &mut Vec<&'a str>,
) -> Result<()> {
    match v {
        Value::Number(n) => {
            if let Some(f) = n.as_f64()
                && !n.is_u64()
                && !n.is_i64()
                && f.fract() == 0.0
                && f.abs() <= 9_007_199_254_740_992.0
            {
                *floats += 1;
                *n = if f >= 0.0 {
                    Number::from(f as u64)
                } else {
                    Number::from(f as i64)
                };
            }
        }
        Value::Array(a) => {
            for x in a.iter_mut() {
                normalise_value(x, floats, path)?;
            }
        }
        Value::Object(o) => normalise_numbers(o, floats, path)?,
        _ => {}
    }
    Ok(())
}

/// Refuses an index above [`MAX_INDEX`], written as an integer or as an integral float (which
/// [`normalise_value`] turns into an integer afterwards).
fn check_index(v: &Value, path: &[&str]) -> Result<()> {
    let index = v.as_u64().or_else(|| {
        v.as_f64()
            .filter(|f| f.fract() == 0.0 && *f >= 0.0)
            .map(|f| f as u64)
    });
    if let Some(i) = index
        && i > MAX_INDEX
    {
        return Err(json_err(
            path.join("."),
            format!("index {i} is larger than {MAX_INDEX}"),
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn huge_indices_are_refused_as_integers_and_as_floats_naming_the_keys() {
        for mesh in ["5000000000000", "5000000000000.0", "5e12"] {
            let doc = format!(r#"{{"asset":{{"version":"2.0"}},"nodes":[{{"mesh":{mesh}}}]}}"#);
            let Err(e) = parse(doc.as_bytes()) else {
                panic!("{mesh}: accepted");
            };
            let e = e.to_string();
            assert!(
                e.contains("nodes.mesh") && e.contains("index 5000000000000 is larger"),
                "{mesh}: {e}"
            );
        }
    }

    #[test]
    fn integral_floats_become_integers() {
        let (root, rep) = parse(
            br#"{"asset":{"version":"2.0"},"accessors":[{"count":3.0,"componentType":5126.0,"type":"VEC3"}],
                "nodes":[{"translation":[1.0,2.5,3.0]}]}"#,
        )
        .unwrap();
        assert_eq!(root.accessors[0].count.0, 3);
        assert_eq!(root.nodes[0].translation, Some([1.0, 2.5, 3.0]));
        assert!(rep.warnings.is_empty());
    }

    #[test]
    fn huge_indices_are_refused() {
        let e = parse(br#"{"asset":{"version":"2.0"},"nodes":[{"mesh":4294967296}]}"#).unwrap_err();
        assert_eq!(e.kind, ErrorKind::Json);
        assert!(e.to_string().contains("nodes.mesh"), "{e}");
    }

    #[test]
    fn channel_without_node_is_recorded() {
        let (root, rep) = parse(
            br#"{"asset":{"version":"2.0"},"scenes":[{}],"animations":[{"samplers":[],"channels":[{"sampler":0,"target":{"path":"rotation"}}]}]}"#,
        )
        .unwrap();
        assert!(root.scenes[0].nodes.is_empty());
        assert!(rep.channels_without_node.contains(&(0, 0)));
    }
}
