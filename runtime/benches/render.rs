//! Rendering throughput and anti-aliasing quality for the default head.
//!
//! `cargo bench -p talkinghead --bench render` prints the adapter, then:
//!
//! 1. **Speed**: frames per second at 640×480 in the front view with the face framing (what
//!    `say` renders by default), deformed every frame, rendered offscreen and read back with
//!    3 frames in flight, per method: 1 sample as the video commands rendered before
//!    (everything drawn), 1 sample with the mouth's inside culled to the mouth opening,
//!    1 sample culled and edge-smoothed, the same with the mouth box supersampled at 2 × 2
//!    (`supersample_mouth`, the default), and 4× multisampling (culled). The methods take turns batch by batch, so
//!    that a change in the machine's load falls on all of them alike. Medians over batches of
//!    the frame rate and of the process's CPU time per frame (our thread and lavapipe's, from
//!    `/proc/self/stat`): on a shared machine the wall clock varies with the load, the ratios
//!    between methods much less.
//! 2. **Quality**: the difference of each method's frame from a 16× supersampled reference
//!    (the same view rendered at 4 × 4 the size with 1 sample and averaged in linear light),
//!    as the mean absolute difference in 8-bit sRGB units over the whole frame, over the box
//!    of the lips, over the mouth opening (the teeth) and over the head's outline (the pixels
//!    the supersampled head covers in part), and the share of the lip box's pixels that are
//!    more than 24 off, for three mouth shapes. It also writes the lip crops (4× enlarged) of
//!    the open mouth per method into `target/tmp/render-bench/` (`lips-*.png`): docs/gallery
//!    has copies.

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
        name: "1x culled, edge smoothing",
        samples: 1,
        smooth: true,
        cull: true,
        lips: false,
    },
    Method {
        name: "default: + 2x2 mouth box",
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
        supersample_mouth: m.lips,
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

/// (mean absolute difference, share of pixels more than 24 off) over the pixels `at`
/// (indices into the frame).
fn difference(a: &Image, b: &Image, at: &[usize]) -> (f64, f64) {
    let (mut sum, mut bad) = (0.0, 0usize);
    for &p in at {
        let i = p * 4;
        let d: Vec<u8> = (0..3)
            .map(|c| a.rgba[i + c].abs_diff(b.rgba[i + c]))
            .collect();
        sum += d.iter().map(|&v| f64::from(v)).sum::<f64>() / 3.0;
        bad += usize::from(d.iter().any(|&v| v > 24));
    }
    let n = at.len().max(1) as f64;
    (sum / n, bad as f64 / n)
}

/// The pixels of a box (x0, y0, x1, y1).
fn pixels_of(bx: [u32; 4]) -> Vec<usize> {
    (bx[1]..bx[3])
        .flat_map(|y| (bx[0]..bx[2]).map(move |x| (y * W + x) as usize))
        .collect()
}

/// The screen box of `landmarks`, padded by `pad` pixels (x0, y0, x1, y1).
fn landmark_box(
    model: &Model,
    pose: &Pose,
    r: &Renderer,
    landmarks: &[&str],
    pad: f32,
) -> [u32; 4] {
    let (mut lo, mut hi) = (glam::Vec2::splat(f32::MAX), glam::Vec2::splat(f32::MIN));
    for name in landmarks {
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
        (lo.x - pad).max(0.0) as u32,
        (lo.y - pad).max(0.0) as u32,
        ((hi.x + pad) as u32).min(W),
        ((hi.y + pad) as u32).min(H),
    ]
}

/// The box of the mouth corners and the lip midpoints of one `side` (`"outer"`: the lips,
/// padded by 12 pixels; `"inner"`: the opening where the teeth show, padded by 2).
fn mouth_box(model: &Model, pose: &Pose, r: &Renderer, side: &str) -> [u32; 4] {
    let upper = format!("upper_lip_{side}_mid");
    let lower = format!("lower_lip_{side}_mid");
    let marks = ["mouth_corner_left", "mouth_corner_right", &upper, &lower];
    let pad = if side == "outer" { 12.0 } else { 2.0 };
    landmark_box(model, pose, r, &marks, pad)
}

/// The pixels on the head's outline: where a `SS × SS` block of the supersampled frame
/// `big` (rendered over a transparent background) is partly covered.
fn silhouette(big: &Image) -> Vec<usize> {
    let mut at = Vec::new();
    for y in 0..H {
        for x in 0..W {
            let mut covered = 0;
            for dy in 0..SS {
                for dx in 0..SS {
                    let i = (((y * SS + dy) * big.width + x * SS + dx) * 4 + 3) as usize;
                    covered += u32::from(big.rgba[i] >= 128);
                }
            }
            if covered > 0 && covered < SS * SS {
                at.push((y * W + x) as usize);
            }
        }
    }
    at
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
    println!(
        "speed, {W}x{H}, front view, face framing, jaw and lips moving; {BATCHES} batches of \
         {FRAMES_PER_BATCH} frames per method, the methods interleaved batch by batch:"
    );
    let mut renderers: Vec<Renderer> = METHODS
        .iter()
        .map(|&m| Renderer::new(gpu, model, settings(W, H, m)).unwrap_or_else(|e| fail(e)))
        .collect();
    let stride = W as usize * 4;
    let mut frame = vec![0u8; W as usize * H as usize * 4];
    let mut fps = vec![Vec::new(); METHODS.len()];
    let mut cpu_per_frame = vec![Vec::new(); METHODS.len()];
    for batch in 0..=BATCHES {
        for (k, r) in renderers.iter_mut().enumerate() {
            let depth = r.settings().frames_in_flight;
            let start = Instant::now();
            let cpu0 = cpu_seconds();
            for f in 0..FRAMES_PER_BATCH {
                // Closed about a third of the time, as in speech; the same poses per method.
                let i = batch * FRAMES_PER_BATCH + f;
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
            }
            while r.receive(&mut frame, stride).unwrap_or_else(|e| fail(e)) {}
            // The first batch warms up (shader compilation, allocation).
            if batch > 0 {
                fps[k].push(FRAMES_PER_BATCH as f64 / start.elapsed().as_secs_f64());
                if let (Some(a), Some(b)) = (cpu0, cpu_seconds()) {
                    cpu_per_frame[k].push((b - a) / FRAMES_PER_BATCH as f64);
                }
            }
        }
    }
    let cpu: Vec<Option<f64>> = cpu_per_frame
        .into_iter()
        .map(|c| (!c.is_empty()).then(|| median(c)))
        .collect();
    for (k, m) in METHODS.iter().enumerate() {
        let rel = match (cpu[k], cpu[0]) {
            (Some(c), Some(b)) if k > 0 => format!(", {:.2}x the CPU time of 1x (before)", c / b),
            _ => String::new(),
        };
        let f = &fps[k];
        println!(
            "  {:<38} median {:6.1} frames/s (min {:.1}, max {:.1}); CPU {:.2} ms a frame{rel}",
            m.name,
            median(f.clone()),
            f.iter().cloned().fold(f64::INFINITY, f64::min),
            f.iter().cloned().fold(0.0, f64::max),
            cpu[k].unwrap_or(f64::NAN) * 1e3,
        );
    }
}

fn quality(gpu: &Gpu, model: &Model) {
    println!(
        "difference from a {}x supersampled reference ({W}x{H}, front view, face framing): mean |d| \
         (8-bit sRGB units) over the frame, the lips' box, the mouth opening (teeth) and the \
         head's outline, and the share of lip pixels off by > 24",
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
    let big_settings = settings(W * SS, H * SS, reference_method);
    let mut big = Renderer::new(gpu, model, big_settings.clone()).unwrap_or_else(|e| fail(e));
    let transparent = RenderSettings {
        transparent: true,
        ..big_settings
    };
    let mut outline = Renderer::new(gpu, model, transparent).unwrap_or_else(|e| fail(e));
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
        let lips = mouth_box(model, &pose, &renderers[0], "outer");
        let regions = [
            pixels_of([0, 0, W, H]),
            pixels_of(lips),
            pixels_of(mouth_box(model, &pose, &renderers[0], "inner")),
            silhouette(&frame(&mut outline, &pose)),
        ];
        if shape == "open" {
            let _ = crop(&reference, lips, 4).save_png(&dir.join("lips-reference-16x.png"));
        }
        for (m, r) in METHODS.iter().filter(|m| m.cull).zip(&mut renderers) {
            let img = frame(r, &pose);
            let d: Vec<(f64, f64)> = regions
                .iter()
                .map(|at| difference(&img, &reference, at))
                .collect();
            println!(
                "  {shape:<8} {:<38} frame {:5.2}  lips {:5.2}  teeth {:5.2}  outline {:5.2}  \
                 lips off {:5.1} %",
                m.name,
                d[0].0,
                d[1].0,
                d[2].0,
                d[3].0,
                d[1].1 * 100.0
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
