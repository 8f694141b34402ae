//! Layer files: a JSON timeline of layer events for the CLI's `--layers FILE.json`.
//!
//! ```json
//! { "format": "talkinghead-layers", "version": 1,
//!   "layers": [
//!     { "name": "round", "kind": "offset", "params": { "lip_rounding": 0.3 },
//!       "start": 0.2, "end": 0.9, "fade_in": 0.1, "fade_out": 0.1 },
//!     { "name": "hold-jaw", "kind": "override", "params": { "jaw_open": 0.1 }, "weight": 0.5 }
//!   ] }
//! ```
//!
//! `kind` is `offset` (added) or `override` (pulled towards the values with `weight` in
//! [0, 1], default 1); `start`/`end` default to always, fades to 0 (seconds). Layers apply in
//! file order, after any `--layer`, before the mapping's constraints.

use std::collections::BTreeMap;
use std::path::Path;

use serde::Deserialize;

use super::layer::{Envelope, Layer, Offset, Override};
use crate::error::{Error, Result};
use crate::model::Model;

/// The `format` value of a layer file.
pub const FORMAT: &str = "talkinghead-layers";

/// Most bytes of a layer file.
const MAX_BYTES: u64 = 16 << 20;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct File {
    format: String,
    version: u32,
    layers: Vec<Event>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Event {
    name: String,
    kind: String,
    params: BTreeMap<String, f32>,
    #[serde(default)]
    weight: Option<f32>,
    #[serde(default)]
    start: Option<f64>,
    #[serde(default)]
    end: Option<f64>,
    #[serde(default)]
    fade_in: f64,
    #[serde(default)]
    fade_out: f64,
}

/// Reads the layers of a layer file for `model` (in file order).
pub fn read_layers(path: &Path, model: &Model) -> Result<Vec<Box<dyn Layer>>> {
    let text = crate::json_file::read_small(path, MAX_BYTES, "a layer file")?;
    layers_from_json(path, &text, model)
}

/// Parses a layer file's text (`name` names it in errors).
pub fn layers_from_json(name: &Path, text: &str, model: &Model) -> Result<Vec<Box<dyn Layer>>> {
    let file: File = crate::json_file::parse(name, text)?;
    crate::json_file::check_format(name, &file.format, file.version, FORMAT)?;
    let mut out: Vec<Box<dyn Layer>> = Vec::new();
    for (i, e) in file.layers.iter().enumerate() {
        let at = |m: String| Error::parse(name, format!("layer {} (`{}`): {m}", i + 1, e.name));
        let envelope = Envelope {
            start: e.start.unwrap_or(f64::NEG_INFINITY),
            end: e.end.unwrap_or(f64::INFINITY),
            fade_in: e.fade_in,
            fade_out: e.fade_out,
        };
        let values: Vec<(&str, f32)> = e.params.iter().map(|(k, v)| (k.as_str(), *v)).collect();
        if values.is_empty() || e.name.is_empty() {
            return Err(at("a layer needs a name and at least one parameter".into()));
        }
        let layer: Box<dyn Layer> = match e.kind.as_str() {
            "offset" => {
                if e.weight.is_some() {
                    return Err(at("`weight` belongs to overrides".into()));
                }
                Box::new(
                    Offset::new(&e.name, model, &values, envelope)
                        .map_err(|x| at(x.to_string()))?,
                )
            }
            "override" => Box::new(
                Override::new(&e.name, model, &values, e.weight.unwrap_or(1.0), envelope)
                    .map_err(|x| at(x.to_string()))?,
            ),
            other => return Err(at(format!("kind `{other}`: use `offset` or `override`"))),
        };
        out.push(layer);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn layer_files_parse_and_bad_ones_say_where() {
        let model = Model::default_head();
        let good = r#"{"format":"talkinghead-layers","version":1,"layers":[
            {"name":"r","kind":"offset","params":{"lip_rounding":0.3},"start":0.5,"end":1.0,
             "fade_in":0.1},
            {"name":"j","kind":"override","params":{"jaw_open":0.2},"weight":0.5}]}"#;
        let layers = layers_from_json(Path::new("l.json"), good, &model).unwrap();
        assert_eq!(layers.len(), 2);
        let r = model.param_index("lip_rounding").unwrap();
        let j = model.param_index("jaw_open").unwrap();
        let mut y = model.neutral_values();
        y[j] = 0.6;
        layers[0].apply(0.55, &mut y);
        layers[1].apply(0.55, &mut y);
        assert!((y[r] - 0.15).abs() < 1e-5, "{}", y[r]);
        assert!((y[j] - 0.4).abs() < 1e-5, "{}", y[j]);
        for (bad, word) in [
            (r#"{"format":"x","version":1,"layers":[]}"#, "expected"),
            (
                r#"{"format":"talkinghead-layers","version":1,"layers":[{"name":"a","kind":"blend","params":{"jaw_open":1}}]}"#,
                "kind",
            ),
            (
                r#"{"format":"talkinghead-layers","version":1,"layers":[{"name":"a","kind":"offset","params":{"nope":1}}]}"#,
                "nope",
            ),
            (
                r#"{"format":"talkinghead-layers","version":1,"layers":[{"name":"a","kind":"override","params":{"jaw_open":1},"weight":2}]}"#,
                "weight",
            ),
            ("{\n  \"format\": 3", "line 2"),
        ] {
            let e = layers_from_json(Path::new("l.json"), bad, &model)
                .err()
                .unwrap()
                .to_string();
            assert!(e.contains("l.json") && e.contains(word), "{e}");
        }
    }
}
