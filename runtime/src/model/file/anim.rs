//! Animated glTF: a model (the layout of [`super`]) with one animation of parameter frames —
//! the morph weights of every mesh with morph targets and the rotation and translation of
//! every joint node, LINEAR between keys — so that a viewer (Blender, three.js) plays the
//! utterance as the runtime deforms it (morph-then-skin, the same order).

use glam::{Affine3A, Quat};
use serde_json::{json, Value};

use super::write::{document, f32_bytes, finish, joint_pivot, num};
use crate::error::{Error, Result};
use crate::model::Model;

/// Parameter frames at key times: `params[i]` (the model's parameter vector) at `times[i]`
/// seconds; times strictly increasing from 0.
#[derive(Debug, Clone, PartialEq)]
pub struct Keyframes {
    /// Key times, seconds.
    pub times: Vec<f32>,
    /// One parameter vector per key.
    pub params: Vec<Vec<f32>>,
}

impl Keyframes {
    /// Keys at `i / fps` for `i < frames` from `eval(t, out)`, plus one at `duration` when the
    /// last frame falls before it (so the animation lasts exactly `duration`).
    pub fn sample(
        np: usize,
        frames: u64,
        fps: f64,
        duration: f64,
        mut eval: impl FnMut(f64, &mut [f32]) -> Result<()>,
    ) -> Result<Keyframes> {
        if frames == 0 || fps.is_nan() || fps <= 0.0 || duration.is_nan() || duration <= 0.0 {
            return Err(Error::Invalid(
                "an animation needs frames, fps and a duration".into(),
            ));
        }
        let mut times: Vec<f64> = (0..frames).map(|i| i as f64 / fps).collect();
        if duration - times[times.len() - 1] > 1e-4 {
            times.push(duration);
        }
        let mut params = Vec::with_capacity(times.len());
        for &t in &times {
            let mut p = vec![0.0; np];
            eval(t, &mut p)?;
            params.push(p);
        }
        Ok(Keyframes {
            times: times.iter().map(|t| *t as f32).collect(),
            params,
        })
    }
}

/// The GLB bytes of `model` with the animation `name` of `keys`.
pub fn to_glb_animated(model: &Model, keys: &Keyframes, name: &str) -> Result<Vec<u8>> {
    let n = keys.times.len();
    if n == 0 || keys.params.len() != n {
        return Err(Error::Invalid(
            "an animation needs one parameter vector per key".into(),
        ));
    }
    if keys.times.windows(2).any(|w| w[1] <= w[0] || w[1].is_nan())
        || keys.times.iter().any(|t| !t.is_finite())
    {
        return Err(Error::Invalid(
            "animation key times must increase strictly".into(),
        ));
    }
    let (mut doc, mut b) = document(model)?;
    let nj = model.joints.len();
    let clamp = |p: &[f32]| -> Vec<f32> {
        model
            .parameters
            .iter()
            .enumerate()
            .map(|(i, q)| q.clamp_hard(p.get(i).copied().unwrap_or(q.neutral)))
            .collect()
    };
    let clamped: Vec<Vec<f32>> = keys.params.iter().map(|p| clamp(p)).collect();
    let scalar = |b: &mut super::write::Builder,
                  data: Vec<f32>,
                  kind: &str,
                  count: usize,
                  bounds: bool| {
        let view = b.view(&f32_bytes(data.iter().copied()), None);
        let mut a = json!({ "bufferView": view, "componentType": super::gl::FLOAT, "count": count, "type": kind });
        if bounds {
            let lo = data.iter().copied().fold(f32::MAX, f32::min);
            let hi = data.iter().copied().fold(f32::MIN, f32::max);
            a["min"] = json!([num(lo)]);
            a["max"] = json!([num(hi)]);
        }
        b.accessor(a)
    };
    let input = scalar(&mut b, keys.times.clone(), "SCALAR", n, true);
    let mut samplers: Vec<Value> = Vec::new();
    let mut channels: Vec<Value> = Vec::new();
    let mut add = |samplers: &mut Vec<Value>, output: usize, node: usize, path: &str| {
        samplers.push(json!({ "input": input, "output": output, "interpolation": "LINEAR" }));
        channels.push(
            json!({ "sampler": samplers.len() - 1, "target": { "node": node, "path": path } }),
        );
    };
    for (ji, joint) in model.joints.iter().enumerate() {
        let pivot = joint_pivot(model, joint);
        let mut rot: Vec<f32> = Vec::with_capacity(n * 4);
        let mut pos: Vec<f32> = Vec::with_capacity(n * 3);
        let mut prev = Quat::IDENTITY;
        for p in &clamped {
            // The joint's transform A about the rest frame: with the node at its pivot, the
            // node's local TRS is A · T(pivot): rotation R, translation A(pivot).
            let a: Affine3A = joint.transform(p);
            let (_, mut q, _) = a.to_scale_rotation_translation();
            q = q.normalize();
            if q.dot(prev) < 0.0 {
                q = -q;
            }
            prev = q;
            rot.extend_from_slice(&q.to_array());
            pos.extend_from_slice(&a.transform_point3(pivot).to_array());
        }
        let r = scalar(&mut b, rot, "VEC4", n, false);
        add(&mut samplers, r, ji + 1, "rotation");
        let t = scalar(&mut b, pos, "VEC3", n, false);
        add(&mut samplers, t, ji + 1, "translation");
    }
    for mi in 0..model.meshes.len() {
        let fields: Vec<usize> = model
            .displacements
            .iter()
            .filter(|f| f.mesh == mi)
            .map(|f| f.param)
            .collect();
        if fields.is_empty() {
            continue;
        }
        let mut w = Vec::with_capacity(n * fields.len());
        for p in &clamped {
            w.extend(fields.iter().map(|&i| p[i]));
        }
        let o = scalar(&mut b, w, "SCALAR", n * fields.len(), false);
        add(&mut samplers, o, 1 + nj + mi, "weights");
    }
    if channels.is_empty() {
        return Err(Error::Model(format!(
            "model `{}` has no morph targets or joints to animate",
            model.name
        )));
    }
    doc["animations"] = json!([{ "name": name, "samplers": samplers, "channels": channels }]);
    finish(doc, b)
}

/// The duration of the first animation of a GLB (the largest key time of its samplers, read
/// from the key data and checked against the accessor's `max`), seconds.
pub fn animation_duration(bytes: &[u8], file: &str) -> Result<f64> {
    let (json, bin) = super::glb::unpack(bytes).map_err(|m| Error::parse(file, m))?;
    let doc: Value = serde_json::from_str(json)
        .map_err(|e| Error::parse(file, format!("JSON chunk, line {}: {e}", e.line())))?;
    let bad = |m: &str| Error::parse(file, m.to_string());
    let samplers = doc["animations"][0]["samplers"]
        .as_array()
        .ok_or_else(|| bad("no animations[0].samplers"))?;
    let mut longest = 0.0f64;
    for s in samplers {
        let a = &doc["accessors"][s["input"]
            .as_u64()
            .ok_or_else(|| bad("sampler without input"))?
            as usize];
        let v = &doc["bufferViews"][a["bufferView"]
            .as_u64()
            .ok_or_else(|| bad("input without bufferView"))?
            as usize];
        let off = v["byteOffset"].as_u64().unwrap_or(0) as usize
            + a["byteOffset"].as_u64().unwrap_or(0) as usize;
        let count = a["count"]
            .as_u64()
            .ok_or_else(|| bad("input without count"))? as usize;
        let end = off.checked_add(count.checked_mul(4).ok_or_else(|| bad("count overflows"))?);
        let data = end
            .and_then(|e| bin.get(off..e))
            .ok_or_else(|| bad("input accessor past the BIN chunk"))?;
        let last = data
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .fold(f32::MIN, f32::max);
        let max = a["max"][0]
            .as_f64()
            .ok_or_else(|| bad("input accessor without max"))?;
        if (max - last as f64).abs() > 1e-6 {
            return Err(bad("input accessor's max is not its largest key"));
        }
        longest = longest.max(last as f64);
    }
    Ok(longest)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_animation_lasts_its_duration_and_keys_the_parameters() {
        let m = Model::default_head();
        let jaw = m.param_index("jaw_open").unwrap();
        let keys = Keyframes::sample(m.parameters.len(), 25, 50.0, 0.49, |t, p| {
            p.iter_mut().for_each(|x| *x = 0.0);
            p[jaw] = t as f32;
            Ok(())
        })
        .unwrap();
        assert_eq!(keys.times.len(), 26);
        assert_eq!(*keys.times.last().unwrap(), 0.49);
        let bytes = to_glb_animated(&m, &keys, "test").unwrap();
        assert!((animation_duration(&bytes, "x.glb").unwrap() - 0.49).abs() < 1e-6);
        // The model still reads back, animation or not.
        let back = super::super::from_glb(&bytes, "x.glb").unwrap();
        assert_eq!(back.parameters.len(), m.parameters.len());
        let bad = Keyframes {
            times: vec![0.0, 0.0],
            params: vec![vec![0.0; m.parameters.len()]; 2],
        };
        assert!(to_glb_animated(&m, &bad, "x").is_err());
        assert!(animation_duration(&super::super::to_glb(&m).unwrap(), "y.glb").is_err());
        let report = super::super::tests::validate_with_khronos(&bytes, "animated");
        assert!(report.contains(" 0 errors"), "{report}");
    }

    /// The keys are the model's own motion: each joint node's TRS at a key is the joint's
    /// transform about its pivot, each morph weight the clamped parameter.
    #[test]
    fn keys_are_the_joint_transforms_and_parameters() {
        let m = Model::default_head();
        let np = m.parameters.len();
        let keys = Keyframes::sample(np, 3, 1.0, 3.0, |t, p| {
            for (i, x) in p.iter_mut().enumerate() {
                *x = ((i as f64 + 1.0) * (t + 0.3)).sin() as f32 * 1.5;
            }
            Ok(())
        })
        .unwrap();
        let bytes = to_glb_animated(&m, &keys, "k").unwrap();
        let (json, bin) = super::super::glb::unpack(&bytes).unwrap();
        let doc: Value = serde_json::from_str(json).unwrap();
        let read = |a: u64| -> Vec<f32> {
            let a = &doc["accessors"][a as usize];
            let v = &doc["bufferViews"][a["bufferView"].as_u64().unwrap() as usize];
            let off = v["byteOffset"].as_u64().unwrap() as usize;
            let len = v["byteLength"].as_u64().unwrap() as usize;
            bin[off..off + len]
                .chunks_exact(4)
                .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
                .collect()
        };
        let anim = &doc["animations"][0];
        let k = 2;
        let clamped: Vec<f32> = m
            .parameters
            .iter()
            .zip(&keys.params[k])
            .map(|(q, v)| q.clamp_hard(*v))
            .collect();
        let mut checked = 0;
        for ch in anim["channels"].as_array().unwrap() {
            let node = ch["target"]["node"].as_u64().unwrap() as usize;
            let path = ch["target"]["path"].as_str().unwrap();
            let s = &anim["samplers"][ch["sampler"].as_u64().unwrap() as usize];
            let out = read(s["output"].as_u64().unwrap());
            if path == "rotation" {
                let joint = &m.joints[node - 1];
                let pivot = joint_pivot(&m, joint);
                let q = Quat::from_slice(&out[4 * k..4 * k + 4]);
                let tr_ch = anim["channels"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .find(|c| c["target"]["node"] == node && c["target"]["path"] == "translation")
                    .unwrap();
                let tr = read(
                    anim["samplers"][tr_ch["sampler"].as_u64().unwrap() as usize]["output"]
                        .as_u64()
                        .unwrap(),
                );
                let t = glam::Vec3::from_slice(&tr[3 * k..3 * k + 3]);
                let local = glam::Mat4::from_rotation_translation(q, t);
                let want = glam::Mat4::from(joint.transform(&clamped))
                    * glam::Mat4::from_translation(pivot);
                assert!(
                    local.abs_diff_eq(want, 1e-3),
                    "{}: {local} vs {want}",
                    joint.name
                );
                checked += 1;
            } else if path == "weights" {
                let mi = node - 1 - m.joints.len();
                let fields: Vec<_> = m.displacements.iter().filter(|f| f.mesh == mi).collect();
                for (j, f) in fields.iter().enumerate() {
                    assert_eq!(out[k * fields.len() + j], clamped[f.param]);
                }
                checked += 1;
            }
        }
        assert!(checked > m.joints.len(), "{checked}");
    }
}
