//! Rendering throughput: frames per second for the default head, deformed every frame,
//! rendered offscreen and read back, with several frames in flight (as a dump runs).
//!
//! `cargo bench -p talkinghead --bench render` prints the adapter and, for 640×480 and
//! 1280×720 with 1 and 4 samples per pixel, the median over batches of frames per second.
//! On a shared machine wall-clock rates vary with the load, so it also prints the process's
//! CPU time per frame (our thread and lavapipe's, from `/proc/self/stat` on Linux) and the
//! rate that would give on two idle cores.

use std::time::Instant;

use talkinghead::render::{Gpu, RenderSettings, Renderer, View};
use talkinghead::Model;

const BATCHES: usize = 7;
const FRAMES_PER_BATCH: usize = 60;

/// CPU time of the whole process (all threads), seconds; `None` off Linux.
fn cpu_seconds() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    let fields: Vec<&str> = stat.rsplit(')').next()?.split_whitespace().collect();
    let ticks: f64 = fields.get(11)?.parse::<f64>().ok()? + fields.get(12)?.parse::<f64>().ok()?;
    Some(ticks / 100.0)
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

fn main() {
    let model = Model::default_head();
    let gpu = match Gpu::new() {
        Ok(g) => g,
        Err(e) => {
            eprintln!("render bench: {e}");
            std::process::exit(1);
        }
    };
    println!("adapter: {}", gpu.adapter_summary());
    println!(
        "model: {} ({} meshes, {} vertices, {} triangles)",
        model.name,
        model.meshes.len(),
        model.vertex_count(),
        model.triangle_count()
    );
    let jaw = model.param_index("jaw_open").ok();
    let mut params = model.neutral_values();
    let mut pose = model.rest_pose();
    for (w, h) in [(640u32, 480u32), (1280, 720)] {
        for samples in [4u32, 1] {
            let settings = RenderSettings {
                width: w,
                height: h,
                samples,
                view: View::Front,
                ..Default::default()
            };
            let mut r = match Renderer::new(&gpu, &model, settings) {
                Ok(r) => r,
                Err(e) => {
                    eprintln!("render bench: {e}");
                    std::process::exit(1);
                }
            };
            let stride = w as usize * 4;
            let mut frame = vec![0u8; r.frame_len()];
            let depth = r.settings().frames_in_flight;
            let mut fps = Vec::new();
            let mut cpu_per_frame = Vec::new();
            let mut i = 0usize;
            for batch in 0..=BATCHES {
                let start = Instant::now();
                let cpu0 = cpu_seconds();
                for _ in 0..FRAMES_PER_BATCH {
                    if let Some(j) = jaw {
                        params[j] = 0.5 + 0.5 * (i as f32 * 0.2).sin();
                    }
                    model.deform(&params, &mut pose);
                    if r.in_flight() >= depth {
                        r.receive(&mut frame, stride).expect("receive");
                    }
                    r.submit(&pose).expect("submit");
                    i += 1;
                }
                while r.receive(&mut frame, stride).expect("receive") {}
                // The first batch warms up (shader compilation, allocation).
                if batch > 0 {
                    fps.push(FRAMES_PER_BATCH as f64 / start.elapsed().as_secs_f64());
                    if let (Some(a), Some(b)) = (cpu0, cpu_seconds()) {
                        cpu_per_frame.push((b - a) / FRAMES_PER_BATCH as f64);
                    }
                }
            }
            println!(
                "{w}x{h} {samples}x MSAA: median {:.1} frames/s (min {:.1}, max {:.1}; {} batches of {} frames, {} in flight, readback included)",
                median(fps.clone()),
                fps.iter().cloned().fold(f64::INFINITY, f64::min),
                fps.iter().cloned().fold(0.0, f64::max),
                BATCHES,
                FRAMES_PER_BATCH,
                depth
            );
            if !cpu_per_frame.is_empty() {
                let c = median(cpu_per_frame);
                println!(
                    "    CPU time {:.2} ms a frame (all threads): {:.0} frames/s on 2 idle cores",
                    c * 1e3,
                    2.0 / c
                );
            }
        }
    }
}
