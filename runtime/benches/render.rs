//! Rendering throughput and anti-aliasing quality for the default head.
//!
//! `cargo bench -p talkinghead --bench render` prints the adapter, then:
//!
//! 1. **Speed**: frames per second at 640×480 in the front view with the face framing (what
//!    `say` renders by default), deformed every frame, rendered offscreen and read back with
//!    3 frames in flight, per method: 1 sample as the video commands rendered before
//!    (everything drawn), 1 sample with the mouth's inside culled to the mouth opening,
//!    1 sample culled and edge-smoothed (today's default on a software rasterizer), the same
//!    with the lip box multisampled (`lip_msaa`), and 4× multisampling (culled). Medians over batches, and the process's CPU time per frame (our
//!    thread and lavapipe's, from `/proc/self/stat`): on a shared machine the wall clock
//!    varies with the load, the ratios between methods much less.
//! 2. **Quality**: the difference of each method's frame from a 16× supersampled reference
//!    (the same view rendered at 4 × 4 the size with 1 sample and averaged in linear light),
//!    as the mean absolute difference in 8-bit sRGB units over the whole frame and over the
//!    box of the lips, and the share of the lip box's pixels that are more than 24 off, for
//!    three mouth shapes. It also writes the lip crops (4× enlarged) of the open mouth per
//!    method into `target/tmp/render-bench/` (`lips-*.png`): docs/gallery has copies.

use std::time::Instant;

use talkinghead::render::{Camera, CutSide, Framing, Gpu, Image, RenderSettings, Renderer, View};
use talkinghead::{Model, Pose};

const BATCHES: usize = 7;
const FRAMES_PER_BATCH: usize = 60;
const W: u32 = 640;
const H: u32 = 480;
/// Supersampling factor per axis of the reference.
const SS: u32 = 4;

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

#[derive(Clone, Copy)]
struct Method {
    name: &'static str,
    samples: u32,
    smooth: bool,
    cull: bool,
    lips: bool,
}

const METHODS: [Method; 5] = [
    Method {
        name: "1x (before)",
        samples: 1,
        smooth: false,
        cull: false,
        lips: false,
    },
    Method {
        name: "1x culled",
        samples: 1,
        smooth: false,
        cull: true,
        lips: false,
    },
    Method {
        name: "default: 1x culled, edge smoothing",
        samples: 1,
        smooth: true,
        cull: true,
        lips: false,
    },
    Method {
        name: "1x culled, smoothing, 4x lip box",
        samples: 1,
        smooth: true,
        cull: true,
        lips: true,
    },
    Method {
        name: "4x MSAA culled",
        samples: 4,
        smooth: false,
        cull: true,
        lips: false,
    },
];

fn face_camera() -> Camera {
    Camera {
        framing: Framing::Face,
        ..Camera::for_view(View::Front, CutSide::Right)
    }
}

fn settings(w: u32, h: u32, m: Method) -> RenderSettings {
    RenderSettings {
        width: w,
        height: h,
        samples: m.samples,
        smooth_edges: m.smooth,
        cull_hidden: m.cull,
        lip_msaa: m.lips,
        view: View::Front,
        camera: Some(face_camera()),
        ..Default::default()
    }
}

fn fail(e: impl std::fmt::Display) -> ! {
    eprintln!("render bench: {e}");
    std::process::exit(1);
}

/// Renders through submit/receive (the path video takes, where edge smoothing runs).
fn frame(r: &mut Renderer, pose: &Pose) -> Image {
    let mut rgba = vec![0u8; r.frame_len()];
    let w = r.settings().width;
    r.submit(pose).unwrap_or_else(|e| fail(e));
    r.receive(&mut rgba, w as usize * 4)
        .unwrap_or_else(|e| fail(e));
    Image {
        width: w,
        height: r.settings().height,
        rgba,
    }
}

fn to_linear(c: u8) -> f64 {
    let c = f64::from(c) / 255.0;
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

fn to_srgb(v: f64) -> u8 {
    let s = if v <= 0.003_130_8 {
        v * 12.92
    } else {
        1.055 * v.powf(1.0 / 2.4) - 0.055
    };
    (s * 255.0 + 0.5).clamp(0.0, 255.0) as u8
}

/// Averages `SS × SS` blocks of `big` in linear light.
fn downsample(big: &Image) -> Image {
    let (w, h) = (big.width / SS, big.height / SS);
    let mut rgba = Vec::with_capacity((w * h * 4) as usize);
    for y in 0..h {
        for x in 0..w {
            let mut acc = [0.0f64; 3];
            for dy in 0..SS {
                for dx in 0..SS {
                    let i = (((y * SS + dy) * big.width + x * SS + dx) * 4) as usize;
                    for (c, a) in acc.iter_mut().enumerate() {
                        *a += to_linear(big.rgba[i + c]);
                    }
                }
            }
            let n = f64::from(SS * SS);
            rgba.extend_from_slice(&[
                to_srgb(acc[0] / n),
                to_srgb(acc[1] / n),
                to_srgb(acc[2] / n),
                255,
            ]);
        }
    }
    Image {
        width: w,
        height: h,
        rgba,
    }
}

/// (mean absolute difference, share of pixels more than 24 off) over the box.
fn difference(a: &Image, b: &Image, bx: [u32; 4]) -> (f64, f64) {
    let (mut sum, mut bad, mut n) = (0.0, 0usize, 0usize);
    for y in bx[1]..bx[3] {
        for x in bx[0]..bx[2] {
            let i = ((y * a.width + x) * 4) as usize;
            let d: Vec<u8> = (0..3)
                .map(|c| a.rgba[i + c].abs_diff(b.rgba[i + c]))
                .collect();
            sum += d.iter().map(|&v| f64::from(v)).sum::<f64>() / 3.0;
            bad += usize::from(d.iter().any(|&v| v > 24));
            n += 1;
        }
    }
    (sum / n.max(1) as f64, bad as f64 / n.max(1) as f64)
}

/// The box of the lips (mouth corners and outer lip midpoints, padded by 12 pixels).
fn lip_box(model: &Model, pose: &Pose, r: &Renderer) -> [u32; 4] {
    let (mut lo, mut hi) = (glam::Vec2::splat(f32::MAX), glam::Vec2::splat(f32::MIN));
    for name in [
        "mouth_corner_left",
        "mouth_corner_right",
        "upper_lip_outer_mid",
        "lower_lip_outer_mid",
    ] {
        let Some(v) = model.landmark(name) else {
            continue;
        };
        if let Some(p) = r.project(pose.positions[v.mesh][v.vertex as usize]) {
            lo = lo.min(p);
            hi = hi.max(p);
        }
    }
    if lo.x > hi.x {
        return [0, 0, W, H];
    }
    [
        (lo.x - 12.0).max(0.0) as u32,
        (lo.y - 12.0).max(0.0) as u32,
        ((hi.x + 12.0) as u32).min(W),
        ((hi.y + 12.0) as u32).min(H),
    ]
}

fn crop(img: &Image, bx: [u32; 4], scale: u32) -> Image {
    let (w, h) = ((bx[2] - bx[0]) * scale, (bx[3] - bx[1]) * scale);
    let mut rgba = Vec::with_capacity((w * h * 4) as usize);
    for y in 0..h {
        for x in 0..w {
            let i = (((bx[1] + y / scale) * img.width + bx[0] + x / scale) * 4) as usize;
            rgba.extend_from_slice(&img.rgba[i..i + 4]);
        }
    }
    Image {
        width: w,
        height: h,
        rgba,
    }
}

fn posed(model: &Model, set: &[&str]) -> Pose {
    let params = model.params_from_settings(set).unwrap_or_else(|e| fail(e));
    let mut pose = model.rest_pose();
    model.deform(&params, &mut pose);
    pose
}

fn speed(gpu: &Gpu, model: &Model) {
    let jaw = model.param_index("jaw_open").ok();
    let round = model.param_index("lip_rounding").ok();
    let mut params = model.neutral_values();
    let mut pose = model.rest_pose();
    println!("speed, {W}x{H}, front view, face framing, jaw and lips moving:");
    let mut base_cpu = None;
    for m in METHODS {
        let mut r = Renderer::new(gpu, model, settings(W, H, m)).unwrap_or_else(|e| fail(e));
        let stride = W as usize * 4;
        let mut frame = vec![0u8; r.frame_len()];
        let depth = r.settings().frames_in_flight;
        let mut fps = Vec::new();
        let mut cpu_per_frame = Vec::new();
        let mut i = 0usize;
        for batch in 0..=BATCHES {
            let start = Instant::now();
            let cpu0 = cpu_seconds();
            for _ in 0..FRAMES_PER_BATCH {
                // Closed about a third of the time, as in speech.
                let s = (i as f32 * 0.2).sin();
                if let Some(j) = jaw {
                    params[j] = (0.6 * s).max(0.0);
                }
                if let Some(j) = round {
                    params[j] = 0.5 + 0.5 * (i as f32 * 0.07).cos();
                }
                model.deform(&params, &mut pose);
                if r.in_flight() >= depth {
                    r.receive(&mut frame, stride).unwrap_or_else(|e| fail(e));
                }
                r.submit(&pose).unwrap_or_else(|e| fail(e));
                i += 1;
            }
            while r.receive(&mut frame, stride).unwrap_or_else(|e| fail(e)) {}
            // The first batch warms up (shader compilation, allocation).
            if batch > 0 {
                fps.push(FRAMES_PER_BATCH as f64 / start.elapsed().as_secs_f64());
                if let (Some(a), Some(b)) = (cpu0, cpu_seconds()) {
                    cpu_per_frame.push((b - a) / FRAMES_PER_BATCH as f64);
                }
            }
        }
        let cpu = (!cpu_per_frame.is_empty()).then(|| median(cpu_per_frame));
        let rel = match (cpu, base_cpu) {
            (Some(c), Some(b)) => format!(", {:.2}x the CPU time of 1x (before)", c / b),
            _ => String::new(),
        };
        if base_cpu.is_none() {
            base_cpu = cpu;
        }
        println!(
            "  {:<38} median {:6.1} frames/s (min {:.1}, max {:.1}); CPU {:.2} ms a frame{rel}",
            m.name,
            median(fps.clone()),
            fps.iter().cloned().fold(f64::INFINITY, f64::min),
            fps.iter().cloned().fold(0.0, f64::max),
            cpu.unwrap_or(f64::NAN) * 1e3,
        );
    }
}

fn quality(gpu: &Gpu, model: &Model) {
    println!(
        "difference from a {}x supersampled reference ({W}x{H}, front view, face framing): mean |d| \
         over the frame / over the lips (8-bit sRGB units), share of lip pixels off by > 24",
        SS * SS
    );
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("render-bench");
    let _ = std::fs::create_dir_all(&dir);
    let reference_method = Method {
        name: "reference",
        samples: 1,
        smooth: false,
        cull: true,
        lips: false,
    };
    let mut big = Renderer::new(gpu, model, settings(W * SS, H * SS, reference_method))
        .unwrap_or_else(|e| fail(e));
    let mut renderers: Vec<Renderer> = METHODS
        .iter()
        .filter(|m| m.cull)
        .map(|&m| Renderer::new(gpu, model, settings(W, H, m)).unwrap_or_else(|e| fail(e)))
        .collect();
    let shapes: [(&str, &[&str]); 3] = [
        ("closed", &[]),
        ("open", &["jaw_open=0.5", "upper_lip_raise=0.4"]),
        ("rounded", &["jaw_open=0.25", "lip_rounding=1"]),
    ];
    for (shape, set) in shapes {
        let pose = posed(model, set);
        let reference = downsample(&frame(&mut big, &pose));
        let lips = lip_box(model, &pose, &renderers[0]);
        if shape == "open" {
            let _ = crop(&reference, lips, 4).save_png(&dir.join("lips-reference-16x.png"));
        }
        for (m, r) in METHODS.iter().filter(|m| m.cull).zip(&mut renderers) {
            let img = frame(r, &pose);
            let (all, _) = difference(&img, &reference, [0, 0, W, H]);
            let (lip, off) = difference(&img, &reference, lips);
            println!(
                "  {shape:<8} {:<38} frame {all:5.2}  lips {lip:5.2}  off {:5.1} %",
                m.name,
                off * 100.0
            );
            if shape == "open" {
                let tag = match (m.samples, m.smooth, m.lips) {
                    (4, _, _) => "msaa4",
                    (_, true, true) => "1x-smoothed-lipbox",
                    (_, true, false) => "1x-smoothed",
                    _ => "1x",
                };
                let _ = crop(&img, lips, 4).save_png(&dir.join(format!("lips-{tag}.png")));
            }
        }
    }
    println!("  lip crops of the open mouth: {}", dir.display());
}

fn main() {
    let model = Model::default_head();
    let gpu = Gpu::new().unwrap_or_else(|e| fail(e));
    println!("adapter: {}", gpu.adapter_summary());
    println!(
        "model: {} ({} meshes, {} vertices, {} triangles)",
        model.name,
        model.meshes.len(),
        model.vertex_count(),
        model.triangle_count()
    );
    let only = std::env::args().skip(1).find(|a| !a.starts_with('-'));
    if only.as_deref() != Some("quality") {
        speed(&gpu, &model);
    }
    if only.as_deref() != Some("speed") {
        quality(&gpu, &model);
    }
}
