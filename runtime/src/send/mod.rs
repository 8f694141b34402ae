//! Live weights over UDP: each frame's standard weights (see [`crate::weights`]) as OSC in
//! the VMC protocol (which VSeeFace, Warudo and the Unity/Unreal VMC plugins read) or as JSON
//! lines, one datagram a frame.
//!
//! VMC, one OSC bundle a frame: `/VMC/Ext/OK 1`, `/VMC/Ext/T t` (the frame's time on the
//! audio clock, seconds), `/VMC/Ext/Blend/Val name value` per channel, `/VMC/Ext/Blend/Apply`,
//! and, when the model has head parameters, `/VMC/Ext/Bone/Pos "Head" 0 0 0 qx qy qz qw`
//! (Unity's left-handed frame: ours with x mirrored; the position is left at 0).
//!
//! JSON lines: `{"t": …, "weights": {"jawOpen": 0.31, …}, "head": [qx, qy, qz, qw]}` and a
//! newline per datagram (`head` only with head parameters; Azure's `azure_viseme` an integer).

pub mod osc;

use std::net::{SocketAddr, ToSocketAddrs, UdpSocket};

use osc::{Arg, Message};

use crate::error::{Error, Result};
use crate::head::Head;
use crate::model::Model;
use crate::weights::{Solver, Standard};

/// The wire format of a [`Sender`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Protocol {
    /// OSC bundles in the VMC protocol (`osc://HOST:PORT`).
    Vmc,
    /// One JSON object and a newline per datagram (`jsonl://HOST:PORT`).
    JsonLines,
}

/// Parses `osc://HOST:PORT` or `jsonl://HOST:PORT` (HOST a name or an address).
pub fn parse_target(url: &str) -> Result<(Protocol, SocketAddr)> {
    let bad = |why: &str| {
        Error::Invalid(format!(
            "send target `{url}`: {why} (expected osc://HOST:PORT or jsonl://HOST:PORT)"
        ))
    };
    let (protocol, rest) = if let Some(r) = url.strip_prefix("osc://") {
        (Protocol::Vmc, r)
    } else if let Some(r) = url.strip_prefix("jsonl://") {
        (Protocol::JsonLines, r)
    } else {
        return Err(bad("unknown scheme"));
    };
    let rest = rest.trim_end_matches('/');
    let addr = rest
        .to_socket_addrs()
        .map_err(|e| bad(&e.to_string()))?
        .next()
        .ok_or_else(|| bad("the host has no address"))?;
    if addr.port() == 0 {
        return Err(bad("port 0"));
    }
    Ok((protocol, addr))
}

/// Sends frames of weights to one UDP target.
#[derive(Debug)]
pub struct Sender {
    socket: UdpSocket,
    target: SocketAddr,
    protocol: Protocol,
    standards: Vec<Standard>,
    solver: Solver,
    params: Vec<f32>,
    values: Vec<f32>,
    sent: u64,
}

impl Sender {
    /// A sender of `standards` (at least one) for `model`'s states to `url`
    /// (`osc://HOST:PORT`, `jsonl://HOST:PORT`).
    pub fn open(url: &str, model: &Model, standards: &[Standard]) -> Result<Sender> {
        let (protocol, target) = parse_target(url)?;
        if standards.is_empty() {
            return Err(Error::Invalid(format!(
                "send target `{url}`: no weights to send"
            )));
        }
        let local = if target.is_ipv4() {
            "0.0.0.0:0"
        } else {
            "[::]:0"
        };
        let socket = UdpSocket::bind(local)
            .map_err(|e| Error::Invalid(format!("send target `{url}`: a UDP socket: {e}")))?;
        Ok(Sender {
            socket,
            target,
            protocol,
            standards: standards.to_vec(),
            solver: Solver::new(model),
            params: vec![0.0; model.parameters.len()],
            values: Vec::new(),
            sent: 0,
        })
    }

    /// The channel names of one frame, in order.
    pub fn channels(&self) -> Vec<&'static str> {
        self.standards
            .iter()
            .flat_map(|s| s.channels().iter().copied())
            .collect()
    }

    /// Frames sent so far.
    pub fn sent(&self) -> u64 {
        self.sent
    }

    /// Computes the weights of `head` at `t` (seconds on its clock) and sends them. A target
    /// that refuses (nobody listening yet) is not an error; other socket errors are.
    pub fn send_at(&mut self, head: &mut Head, t: f64) -> Result<()> {
        head.params_at(t, &mut self.params)?;
        let params = std::mem::take(&mut self.params);
        let pose = head.pose_at(t)?;
        let f = self.solver.features(&params, pose);
        self.values.clear();
        let mut w = [0.0f32; 52];
        for s in &self.standards {
            let n = s.channels().len();
            self.solver.weights_of(*s, &f, &params, &mut w[..n]);
            self.values.extend_from_slice(&w[..n]);
        }
        let rot = self.solver.head_rotation(&params);
        self.params = params;
        let names = self.channels();
        let packet = match self.protocol {
            Protocol::Vmc => vmc_packet(t, &names, &self.values, rot),
            Protocol::JsonLines => json_line(t, &names, &self.values, rot),
        };
        self.send_packet(&packet)
    }

    fn send_packet(&mut self, packet: &[u8]) -> Result<()> {
        match self.socket.send_to(packet, self.target) {
            Ok(_) => {
                self.sent += 1;
                Ok(())
            }
            Err(e) if e.kind() == std::io::ErrorKind::ConnectionRefused => Ok(()),
            Err(e) => Err(Error::Invalid(format!("sending to {}: {e}", self.target))),
        }
    }
}

/// One frame as a VMC bundle.
pub fn vmc_packet(t: f64, names: &[&str], values: &[f32], head: Option<glam::Quat>) -> Vec<u8> {
    let mut m = Vec::with_capacity(names.len() + 4);
    m.push(Message::new("/VMC/Ext/OK", vec![Arg::Int(1)]));
    m.push(Message::new("/VMC/Ext/T", vec![Arg::Float(t as f32)]));
    for (n, v) in names.iter().zip(values) {
        m.push(Message::new(
            "/VMC/Ext/Blend/Val",
            vec![Arg::Str(n.to_string()), Arg::Float(*v)],
        ));
    }
    m.push(Message::new("/VMC/Ext/Blend/Apply", vec![]));
    if let Some(q) = head {
        // Unity is left-handed with x to the right: mirror x (negate y and z of the axis).
        m.push(Message::new(
            "/VMC/Ext/Bone/Pos",
            vec![
                Arg::Str("Head".into()),
                Arg::Float(0.0),
                Arg::Float(0.0),
                Arg::Float(0.0),
                Arg::Float(q.x),
                Arg::Float(-q.y),
                Arg::Float(-q.z),
                Arg::Float(q.w),
            ],
        ));
    }
    osc::encode_bundle(&m)
}

/// One frame as a JSON line.
pub fn json_line(t: f64, names: &[&str], values: &[f32], head: Option<glam::Quat>) -> Vec<u8> {
    let mut w = serde_json::Map::new();
    for (n, v) in names.iter().zip(values) {
        let v = if *n == "azure_viseme" {
            serde_json::json!(*v as i64)
        } else {
            serde_json::json!((*v * 1e5).round() / 1e5)
        };
        w.insert(n.to_string(), v);
    }
    let mut doc = serde_json::json!({ "t": t, "weights": w });
    if let Some(q) = head {
        doc["head"] = serde_json::json!([q.x, q.y, q.z, q.w]);
    }
    let mut s = doc.to_string();
    s.push('\n');
    s.into_bytes()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::audio::{Clock, VirtualClock};
    use std::time::Duration;

    /// A model with head parameters (here without geometry) sends the Head bone.
    #[test]
    fn head_parameters_send_the_head_bone() {
        let mut m = Model::default_head();
        if m.param_index("head_yaw").is_err() {
            let mut p = m.parameters[0].clone();
            p.name = "head_yaw".into();
            p.neutral = 0.0;
            m.parameters.push(p);
        }
        let solver = Solver::new(&m);
        let mut params = m.neutral_values();
        params[m.param_index("head_yaw").unwrap()] = 1.0;
        let q = solver.head_rotation(&params).unwrap();
        // 30° to the subject's left: +z (forward) turns towards +x.
        let f = q * glam::Vec3::Z;
        assert!(
            (f.x - 0.5).abs() < 1e-4 && (f.z - 0.866).abs() < 1e-3,
            "{f}"
        );
        let msgs = osc::decode(&vmc_packet(0.0, &["jawOpen"], &[0.1], Some(q))).unwrap();
        let bone = msgs.last().unwrap();
        assert_eq!(bone.address, "/VMC/Ext/Bone/Pos");
        assert_eq!(bone.args[0], Arg::Str("Head".into()));
        assert_eq!(bone.args.len(), 8);
    }

    #[test]
    fn targets_parse() {
        assert_eq!(
            parse_target("osc://127.0.0.1:39539").unwrap().0,
            Protocol::Vmc
        );
        assert_eq!(
            parse_target("jsonl://localhost:9000").unwrap().0,
            Protocol::JsonLines
        );
        for bad in [
            "udp://1.2.3.4:5",
            "osc://127.0.0.1",
            "osc://127.0.0.1:0",
            "osc://:x",
        ] {
            let e = parse_target(bad).unwrap_err().to_string();
            assert!(e.contains(bad), "{e}");
        }
    }

    /// Frames sent on a virtual clock arrive on localhost with their content and times.
    #[test]
    fn frames_arrive_decoded_and_on_time() {
        let rx = UdpSocket::bind("127.0.0.1:0").unwrap();
        rx.set_read_timeout(Some(Duration::from_secs(2))).unwrap();
        let port = rx.local_addr().unwrap().port();
        let model = Model::default_head();
        let mut head = Head::new(model.clone()).unwrap();
        head.push_phoneme("a", 0.0, 0.2).unwrap();
        head.push_phoneme("p", 0.2, 0.1).unwrap();
        head.push_phoneme("a", 0.3, 0.2).unwrap();
        head.finish(0.5).unwrap();
        let url = format!("osc://127.0.0.1:{port}");
        let mut s = Sender::open(&url, &model, &[Standard::Arkit, Standard::Oculus]).unwrap();
        let clock = VirtualClock::start(0.0);
        let mut got = Vec::new();
        for i in 0..10 {
            let due = i as f64 * 0.05;
            while clock.time() < due {
                std::thread::sleep(Duration::from_millis(1));
            }
            s.send_at(&mut head, clock.time()).unwrap();
            let mut buf = [0u8; 65536];
            let n = rx.recv(&mut buf).unwrap();
            got.push((clock.time(), osc::decode(&buf[..n]).unwrap()));
        }
        assert_eq!(s.sent(), 10);
        let mut jaw = Vec::new();
        for (arrived, msgs) in &got {
            let t = match msgs[1].args[..] {
                [Arg::Float(t)] if msgs[1].address == "/VMC/Ext/T" => t as f64,
                _ => panic!("{:?}", msgs[1]),
            };
            assert!(arrived - t >= 0.0 && arrived - t < 0.05, "{arrived} {t}");
            let vals: Vec<_> = msgs
                .iter()
                .filter(|m| m.address == "/VMC/Ext/Blend/Val")
                .collect();
            assert_eq!(vals.len(), 52 + 15);
            // Apply follows every blend value (a head bone, when the model has head
            // parameters, comes after it).
            let apply = msgs
                .iter()
                .position(|m| m.address == "/VMC/Ext/Blend/Apply")
                .expect("Apply");
            let last_val = msgs
                .iter()
                .rposition(|m| m.address == "/VMC/Ext/Blend/Val")
                .unwrap();
            assert!(apply > last_val);
            assert!(msgs[apply + 1..]
                .iter()
                .all(|m| m.address == "/VMC/Ext/Bone/Pos"));
            let mut visemes = 0.0;
            for v in &vals {
                let [Arg::Str(name), Arg::Float(x)] = &v.args[..] else {
                    panic!("{v:?}")
                };
                assert!((0.0..=1.0).contains(x), "{name} {x}");
                if crate::weights::OCULUS.contains(&name.as_str()) {
                    visemes += x;
                }
                if name == "jawOpen" {
                    jaw.push((t, *x));
                }
            }
            assert!((visemes - 1.0).abs() < 1e-3);
        }
        // The jaw is open in the /a/s and closing for the /p/.
        let at = |t0: f64| {
            jaw.iter()
                .min_by(|a, b| (a.0 - t0).abs().total_cmp(&(b.0 - t0).abs()))
                .unwrap()
                .1
        };
        assert!(at(0.1) > at(0.25), "{jaw:?}");
        let line = json_line(0.5, &["jawOpen", "azure_viseme"], &[0.25, 3.0], None);
        let v: serde_json::Value = serde_json::from_slice(&line).unwrap();
        assert_eq!(v["weights"]["azure_viseme"], 3);
        assert!(line.ends_with(b"\n"));
    }
}
