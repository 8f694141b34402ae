//! Rendering tests on the software Vulkan adapter (lavapipe): golden images of the default
//! head, pixels that must (and must not) change, readback strides, frames in flight, sinks.
//!
//! Golden images live in `runtime/tests/golden/*.png`. A comparison passes when fewer than
//! [`MAX_DIFFERENT_FRACTION`] of the pixels differ by more than [`CHANNEL_TOLERANCE`] in any
//! channel. A missing reference fails, unless `TALKINGHEAD_UPDATE_GOLDEN=1`, which writes it
//! (and rewrites any that differ). A failing comparison writes `NAME.actual.png` and
//! `NAME.diff.png` into `target/golden-failures/`.

use std::path::{Path, PathBuf};

use glam::Vec3;
use talkinghead::model::{Joint, JointWeights, Motion};
use talkinghead::render::{
    dump, open_sink, CutSide, Gpu, Image, RenderSettings, Renderer, VideoFormat, View,
};
use talkinghead::{Material, Mesh, Model, Pose};

/// Per-channel difference (of 255) that counts a pixel as different.
const CHANNEL_TOLERANCE: u8 = 24;
/// Largest fraction of different pixels a golden comparison accepts (0.5 %).
const MAX_DIFFERENT_FRACTION: f64 = 0.005;

fn gpu() -> Gpu {
    Gpu::new().unwrap_or_else(|e| panic!("the render tests need a Vulkan adapter: {e}"))
}

fn manifest() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

// ---------------------------------------------------------------------------------------------
// A small synthetic head: an ellipsoid of skin, a tongue, a block of teeth and a jaw joint.

fn ellipsoid(name: &str, material: Material, c: Vec3, r: Vec3, n: u32) -> Mesh {
    let (rings, segs) = (n, 2 * n);
    let mut positions = Vec::new();
    for i in 0..=rings {
        let th = std::f32::consts::PI * i as f32 / rings as f32;
        for j in 0..segs {
            let ph = std::f32::consts::TAU * j as f32 / segs as f32;
            let d = Vec3::new(th.sin() * ph.sin(), th.cos(), th.sin() * ph.cos());
            positions.push(c + d * r);
        }
    }
    let mut triangles = Vec::new();
    for i in 0..rings {
        for j in 0..segs {
            let a = i * segs + j;
            let b = i * segs + (j + 1) % segs;
            let (c2, d2) = (a + segs, b + segs);
            if i > 0 {
                triangles.push([a, c2, b]);
            }
            if i + 1 < rings {
                triangles.push([b, c2, d2]);
            }
        }
    }
    Mesh::new(name, material, positions, triangles)
}

fn synthetic_head() -> Model {
    let mut model = Model {
        name: "synthetic".into(),
        parameters: talkinghead::model::standard_parameters(),
        meshes: Vec::new(),
        displacements: Vec::new(),
        joints: Vec::new(),
        landmarks: Vec::new(),
        regions: Vec::new(),
        markers: Vec::new(),
        tongue: None,
    };
    model.meshes = vec![
        ellipsoid(
            "skin",
            Material::Skin,
            Vec3::ZERO,
            Vec3::new(75.0, 100.0, 85.0),
            32,
        ),
        ellipsoid(
            "tongue",
            Material::Tongue,
            Vec3::new(0.0, -35.0, 30.0),
            Vec3::new(22.0, 12.0, 35.0),
            16,
        ),
        ellipsoid(
            "teeth",
            Material::Teeth,
            Vec3::new(0.0, -20.0, 62.0),
            Vec3::new(25.0, 6.0, 8.0),
            12,
        ),
        ellipsoid(
            "lip",
            Material::Lips,
            Vec3::new(0.0, -40.0, 82.0),
            Vec3::new(22.0, 6.0, 6.0),
            12,
        ),
    ];
    // The jaw carries everything below y = -25 (lower face, tongue, lip) when `jaw_open` rises.
    let jaw = model.param_index("jaw_open").unwrap();
    let mut weights = Vec::new();
    for (mi, mesh) in model.meshes.iter().enumerate() {
        let vertices: Vec<u32> = (0..mesh.positions.len() as u32)
            .filter(|&v| mesh.positions[v as usize].y < -25.0 || mi == 1)
            .collect();
        let w = vec![1.0; vertices.len()];
        weights.push(JointWeights {
            mesh: mi,
            vertices,
            weights: w,
        });
    }
    model.joints = vec![Joint {
        name: "jaw".into(),
        parent: None,
        motions: vec![Motion::Rotation {
            param: jaw,
            pivot: Vec3::new(0.0, -10.0, -30.0),
            axis: Vec3::X,
            radians_per_unit: 0.3,
        }],
        weights,
    }];
    model.validate().unwrap();
    model
}

fn posed(model: &Model, settings: &[&str]) -> Pose {
    let params = model.params_from_settings(settings).unwrap();
    let mut pose = model.rest_pose();
    model.deform(&params, &mut pose);
    pose
}

fn settings(view: View, w: u32, h: u32) -> RenderSettings {
    RenderSettings {
        width: w,
        height: h,
        view,
        ..Default::default()
    }
}

fn out_dir() -> PathBuf {
    let d = manifest().join("../target/render-test");
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn synthetic_views_show_the_head_on_the_background() {
    let gpu = gpu();
    let model = synthetic_head();
    let pose = posed(&model, &["jaw_open=0.5"]);
    let mut r = Renderer::new(&gpu, &model, settings(View::Front, 160, 120)).unwrap();
    let mut images = Vec::new();
    for view in View::ALL {
        r.set_view(view, None).unwrap();
        let img = r.render_image(&pose).unwrap();
        img.save_png(&out_dir().join(format!("synthetic-{view}.png")))
            .unwrap();
        let bg = [236, 238, 242, 255];
        assert_eq!(img.pixel(0, 0).unwrap(), bg, "{view}: corner");
        assert_ne!(img.pixel(80, 60).unwrap(), bg, "{view}: centre");
        images.push(img);
    }
    for i in 0..images.len() {
        for j in i + 1..images.len() {
            assert_ne!(
                images[i],
                images[j],
                "{} and {}",
                View::ALL[i],
                View::ALL[j]
            );
        }
    }
}

#[test]
fn padded_strides_and_frames_in_flight_give_the_same_pixels() {
    let gpu = gpu();
    let model = synthetic_head();
    let (w, h) = (101u32, 37u32); // a row of 404 bytes: padded to 512 on the device
    let mut r = Renderer::new(&gpu, &model, settings(View::ThreeQuarter, w, h)).unwrap();
    let poses: Vec<Pose> = (0..5)
        .map(|i| posed(&model, &[&format!("jaw_open={}", i as f32 * 0.25)]))
        .collect();
    let reference: Vec<Image> = poses.iter().map(|p| r.render_image(p).unwrap()).collect();
    assert_ne!(reference[0], reference[4]);
    // A caller buffer with 16 spare bytes a row, filled with a marker that must survive.
    let stride = w as usize * 4 + 16;
    let mut buf = vec![0xABu8; stride * h as usize];
    let mut got = Vec::new();
    let mut next = 0;
    for p in &poses {
        if r.in_flight() == r.settings().frames_in_flight {
            assert!(r.receive(&mut buf, stride).unwrap());
            got.push(buf.clone());
        }
        r.submit(p).unwrap();
        next += 1;
    }
    assert_eq!(next, 5);
    while r.receive(&mut buf, stride).unwrap() {
        got.push(buf.clone());
    }
    assert_eq!(got.len(), 5);
    for (g, want) in got.iter().zip(&reference) {
        for y in 0..h as usize {
            let row = &g[y * stride..y * stride + w as usize * 4];
            assert_eq!(
                row,
                &want.rgba[y * w as usize * 4..(y + 1) * w as usize * 4]
            );
            assert!(g[y * stride + w as usize * 4..(y + 1) * stride]
                .iter()
                .all(|&b| b == 0xAB));
        }
    }
}

#[test]
fn bad_sizes_buffers_and_poses_are_errors() {
    let gpu = gpu();
    let model = synthetic_head();
    for (w, h, s) in [(0, 10, 4), (4097, 10, 4), (10, 10, 2)] {
        let e = Renderer::new(
            &gpu,
            &model,
            RenderSettings {
                width: w,
                height: h,
                samples: s,
                ..Default::default()
            },
        );
        assert!(e.is_err(), "{w}x{h}x{s}");
    }
    let mut r = Renderer::new(&gpu, &model, settings(View::Front, 16, 16)).unwrap();
    let pose = posed(&model, &[]);
    assert!(r.render(&pose, &mut [0u8; 100], 64).is_err());
    assert!(r.render(&pose, &mut vec![0u8; 16 * 64], 60).is_err());
    let other = Model {
        meshes: Vec::new(),
        joints: Vec::new(),
        ..model.clone()
    }
    .rest_pose();
    assert!(r.submit(&other).unwrap_err().to_string().contains("pose"));
    for _ in 0..r.settings().frames_in_flight {
        r.submit(&pose).unwrap();
    }
    assert!(r.submit(&pose).is_err(), "the ring is full");
}

#[test]
fn the_largest_size_renders() {
    let gpu = gpu();
    let model = synthetic_head();
    let s = RenderSettings {
        width: 4096,
        height: 4096,
        samples: 1,
        ..Default::default()
    };
    let mut r = Renderer::new(&gpu, &model, s).unwrap();
    let img = r.render_image(&posed(&model, &[])).unwrap();
    assert_eq!(img.rgba.len(), 4096 * 4096 * 4);
    assert_ne!(img.pixel(2048, 2048), img.pixel(0, 0));
}

#[test]
fn no_adapter_says_what_to_install() {
    let e = Gpu::with_backends(wgpu::Backends::empty())
        .unwrap_err()
        .to_string();
    assert!(e.contains("mesa-vulkan-drivers"), "{e}");
}

fn y4m_frames(bytes: &[u8]) -> usize {
    bytes.windows(6).filter(|w| w == b"FRAME\n").count()
}

#[test]
fn dumps_write_every_frame_at_its_time() {
    let gpu = gpu();
    let model = synthetic_head();
    let (w, h) = (64u32, 48u32);
    let mut r = Renderer::new(&gpu, &model, settings(View::Profile, w, h)).unwrap();
    let fmt = VideoFormat {
        width: w,
        height: h,
        fps: 25.0,
    };
    let dir = out_dir().join("dump");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let jaw = model.param_index("jaw_open").unwrap();
    let mut times = Vec::new();
    let mut progress = Vec::new();

    // Y4M: 10 frames, the jaw following t.
    let y4m = dir.join("a.y4m");
    let mut sink = open_sink(&y4m, fmt, None).unwrap();
    let stats = dump(
        &mut r,
        &model,
        10,
        25.0,
        |t, p| {
            times.push(t);
            p[jaw] = (t * 2.0) as f32;
        },
        sink.as_mut(),
        &mut |n| progress.push(n),
    )
    .unwrap();
    assert_eq!(stats.frames, 10);
    assert_eq!(sink.frames_written(), 10);
    assert_eq!(times, (0..10).map(|i| i as f64 / 25.0).collect::<Vec<_>>());
    assert_eq!(progress, (1..=10).collect::<Vec<u64>>());
    let bytes = std::fs::read(&y4m).unwrap();
    assert!(bytes.starts_with(b"YUV4MPEG2 W64 H48 F25:1"));
    assert_eq!(y4m_frames(&bytes), 10);

    // PNG sequence: numbered from 1; frames differ as the jaw opens.
    let seq = dir.join("seq");
    let mut sink = open_sink(&seq, fmt, None).unwrap();
    dump(
        &mut r,
        &model,
        3,
        25.0,
        |t, p| p[jaw] = (t * 10.0) as f32,
        sink.as_mut(),
        &mut |_| {},
    )
    .unwrap();
    let a = Image::load_png(&seq.join("frame_00001.png")).unwrap();
    let c = Image::load_png(&seq.join("frame_00003.png")).unwrap();
    assert!(!seq.join("frame_00004.png").exists());
    assert_eq!((a.width, a.height), (w, h));
    assert_ne!(a, c);

    // Raw RGBA: exactly frames × w × h × 4 bytes.
    let raw = dir.join("a.rgba");
    let mut sink = open_sink(&raw, fmt, None).unwrap();
    dump(
        &mut r,
        &model,
        4,
        25.0,
        |_, _| {},
        sink.as_mut(),
        &mut |_| {},
    )
    .unwrap();
    assert_eq!(std::fs::metadata(&raw).unwrap().len(), 4 * 64 * 48 * 4);

    // A PNG still takes one frame and refuses a second.
    let still = dir.join("one.png");
    let mut sink = open_sink(&still, fmt, None).unwrap();
    assert!(dump(
        &mut r,
        &model,
        2,
        25.0,
        |_, _| {},
        sink.as_mut(),
        &mut |_| {}
    )
    .is_err());
}

fn ffprobe_frames(path: &Path) -> Option<(u64, bool)> {
    let out = std::process::Command::new("ffprobe")
        .args([
            "-v",
            "error",
            "-count_frames",
            "-show_entries",
            "stream=codec_type,nb_read_frames",
            "-of",
            "csv=p=0",
        ])
        .arg(path)
        .output()
        .ok()?;
    let text = String::from_utf8_lossy(&out.stdout).to_string();
    let mut frames = None;
    let mut audio = false;
    for line in text.lines() {
        let mut f = line.split(',');
        match (f.next(), f.next()) {
            (Some("video"), Some(n)) => frames = n.trim().parse().ok(),
            (Some("audio"), _) => audio = true,
            _ => {}
        }
    }
    Some((frames?, audio))
}

fn write_wav(path: &Path, seconds: f64) {
    let rate = 16000u32;
    let n = (seconds * rate as f64) as u32;
    let mut b = Vec::new();
    b.extend_from_slice(b"RIFF");
    b.extend_from_slice(&(36 + n * 2).to_le_bytes());
    b.extend_from_slice(b"WAVEfmt ");
    b.extend_from_slice(&16u32.to_le_bytes());
    b.extend_from_slice(&1u16.to_le_bytes());
    b.extend_from_slice(&1u16.to_le_bytes());
    b.extend_from_slice(&rate.to_le_bytes());
    b.extend_from_slice(&(rate * 2).to_le_bytes());
    b.extend_from_slice(&2u16.to_le_bytes());
    b.extend_from_slice(&16u16.to_le_bytes());
    b.extend_from_slice(b"data");
    b.extend_from_slice(&(n * 2).to_le_bytes());
    for i in 0..n {
        let s = ((i as f64 * 440.0 * std::f64::consts::TAU / rate as f64).sin() * 8000.0) as i16;
        b.extend_from_slice(&s.to_le_bytes());
    }
    std::fs::write(path, b).unwrap();
}

#[test]
fn mp4_through_ffmpeg_has_every_frame_and_the_audio() {
    let gpu = gpu();
    let model = synthetic_head();
    let (w, h) = (65u32, 47u32); // odd: ffmpeg pads to even for yuv420p
    let mut r = Renderer::new(&gpu, &model, settings(View::Front, w, h)).unwrap();
    let fmt = VideoFormat {
        width: w,
        height: h,
        fps: 30.0,
    };
    let dir = out_dir().join("mp4");
    std::fs::create_dir_all(&dir).unwrap();
    let wav = dir.join("tone.wav");
    write_wav(&wav, 1.0);
    let mp4 = dir.join("a.mp4");
    let _ = std::fs::remove_file(&mp4);
    let mut sink = open_sink(&mp4, fmt, Some(&wav)).unwrap();
    dump(
        &mut r,
        &model,
        30,
        30.0,
        |_, _| {},
        sink.as_mut(),
        &mut |_| {},
    )
    .unwrap();
    let (frames, audio) = ffprobe_frames(&mp4).expect("ffprobe reads the MP4");
    assert_eq!(frames, 30);
    assert!(audio, "the MP4 has an audio stream");
    let e = open_sink(&dir.join("b.mp4"), fmt, Some(&dir.join("missing.wav")))
        .err()
        .unwrap();
    assert!(e.to_string().contains("missing.wav"), "{e}");
}

#[test]
fn cut_side_chooses_the_half() {
    let gpu = gpu();
    let model = synthetic_head();
    let pose = posed(&model, &[]);
    let mut right = Renderer::new(&gpu, &model, settings(View::Cutaway, 96, 96)).unwrap();
    let s = RenderSettings {
        cut: CutSide::Left,
        ..settings(View::Cutaway, 96, 96)
    };
    let mut left = Renderer::new(&gpu, &model, s).unwrap();
    let a = right.render_image(&pose).unwrap();
    let b = left.render_image(&pose).unwrap();
    // The synthetic head is symmetric: the two cuts are mirror images.
    let mut mismatched = 0;
    for y in 0..96 {
        for x in 0..96 {
            let (p, q) = (a.pixel(x, y).unwrap(), b.pixel(95 - x, y).unwrap());
            if p.iter().zip(&q).any(|(u, v)| u.abs_diff(*v) > 40) {
                mismatched += 1;
            }
        }
    }
    assert!(mismatched < 96 * 96 / 50, "{mismatched} pixels differ");
}

// ---------------------------------------------------------------------------------------------
// Golden images of the default head.

fn diff_image(a: &Image, b: &Image) -> (usize, Image) {
    let mut diff = Image {
        width: a.width,
        height: a.height,
        rgba: vec![0; a.rgba.len()],
    };
    let mut different = 0;
    for (i, (p, q)) in a
        .rgba
        .chunks_exact(4)
        .zip(b.rgba.chunks_exact(4))
        .enumerate()
    {
        let d = p
            .iter()
            .zip(q)
            .map(|(u, v)| u.abs_diff(*v))
            .max()
            .unwrap_or(0);
        let out = &mut diff.rgba[i * 4..i * 4 + 4];
        if d > CHANNEL_TOLERANCE {
            different += 1;
            out.copy_from_slice(&[255, 0, 255, 255]);
        } else {
            let g = 255 - d * 8;
            out.copy_from_slice(&[g / 2 + 64, g / 2 + 64, g / 2 + 64, 255]);
        }
    }
    (different, diff)
}

/// Compares `actual` with `runtime/tests/golden/NAME.png` (see the module's doc for the rule).
fn check_golden(name: &str, actual: &Image) {
    let golden = manifest()
        .join("../runtime/tests/golden")
        .join(format!("{name}.png"));
    let update = std::env::var("TALKINGHEAD_UPDATE_GOLDEN").is_ok_and(|v| v == "1");
    let failures = manifest().join("../target/golden-failures");
    let reference = match Image::load_png(&golden) {
        Ok(r) => r,
        Err(e) => {
            if update {
                std::fs::create_dir_all(golden.parent().unwrap()).unwrap();
                actual.save_png(&golden).unwrap();
                eprintln!("wrote {}", golden.display());
                return;
            }
            std::fs::create_dir_all(&failures).unwrap();
            actual
                .save_png(&failures.join(format!("{name}.actual.png")))
                .unwrap();
            panic!(
                "golden image {} is missing ({e}); the rendered image is in {}; \
                 run with TALKINGHEAD_UPDATE_GOLDEN=1 to write it",
                golden.display(),
                failures.display()
            );
        }
    };
    let same_size = (reference.width, reference.height) == (actual.width, actual.height);
    let (different, diff) = if same_size {
        diff_image(&reference, actual)
    } else {
        (actual.rgba.len() / 4, actual.clone())
    };
    let total = (actual.width * actual.height) as usize;
    let fraction = different as f64 / total as f64;
    if fraction < MAX_DIFFERENT_FRACTION {
        return;
    }
    if update {
        actual.save_png(&golden).unwrap();
        eprintln!(
            "rewrote {} ({:.2} % of pixels differed)",
            golden.display(),
            fraction * 100.0
        );
        return;
    }
    std::fs::create_dir_all(&failures).unwrap();
    actual
        .save_png(&failures.join(format!("{name}.actual.png")))
        .unwrap();
    diff.save_png(&failures.join(format!("{name}.diff.png")))
        .unwrap();
    panic!(
        "{name}: {different} of {total} pixels ({:.2} %) differ by more than {CHANNEL_TOLERANCE} \
         from {} (at most {:.2} % may); actual and diff images are in {}",
        fraction * 100.0,
        golden.display(),
        MAX_DIFFERENT_FRACTION * 100.0,
        failures.display()
    );
}

const GOLDEN_W: u32 = 320;
const GOLDEN_H: u32 = 320;

fn render_default(view: View, set: &[&str]) -> Image {
    let model = Model::default_head();
    assert!(!model.meshes.is_empty(), "the default head has no meshes");
    let mut r = Renderer::new(&gpu(), &model, settings(view, GOLDEN_W, GOLDEN_H)).unwrap();
    r.render_image(&posed(&model, set)).unwrap()
}

#[test]
fn golden_neutral_front() {
    check_golden("neutral_front", &render_default(View::Front, &[]));
}

#[test]
fn golden_jaw_open_front() {
    check_golden(
        "jaw_open_front",
        &render_default(View::Front, &["jaw_open=1"]),
    );
}

#[test]
fn golden_rounded_u_front() {
    check_golden(
        "rounding_u_front",
        &render_default(View::Front, &["lip_rounding=1"]),
    );
}

#[test]
fn golden_neutral_profile() {
    check_golden("neutral_profile", &render_default(View::Profile, &[]));
}

#[test]
fn golden_xray() {
    check_golden(
        "xray_jaw_half_open",
        &render_default(View::Xray, &["jaw_open=0.5"]),
    );
}

#[test]
fn golden_cutaway() {
    check_golden(
        "cutaway_tongue_raised",
        &render_default(View::Cutaway, &["jaw_open=0.4", "tongue_dorsum_raise=0.8"]),
    );
}

/// Fraction of pixels in the box around `center` (half-size `half`, pixels) that differ.
fn changed_fraction(a: &Image, b: &Image, center: glam::Vec2, half: glam::Vec2) -> f64 {
    let x0 = (center.x - half.x).max(0.0) as u32;
    let x1 = ((center.x + half.x) as u32).min(a.width - 1);
    let y0 = (center.y - half.y).max(0.0) as u32;
    let y1 = ((center.y + half.y) as u32).min(a.height - 1);
    let (mut n, mut changed) = (0, 0);
    for y in y0..=y1 {
        for x in x0..=x1 {
            n += 1;
            let (p, q) = (a.pixel(x, y).unwrap(), b.pixel(x, y).unwrap());
            if p.iter()
                .zip(&q)
                .any(|(u, v)| u.abs_diff(*v) > CHANNEL_TOLERANCE)
            {
                changed += 1;
            }
        }
    }
    changed as f64 / n.max(1) as f64
}

#[test]
fn opening_the_jaw_changes_the_mouth_and_not_the_forehead() {
    let model = Model::default_head();
    let gpu = gpu();
    let mut r = Renderer::new(&gpu, &model, settings(View::Front, 256, 256)).unwrap();
    let closed = r.render_image(&posed(&model, &["jaw_open=0"])).unwrap();
    let open = r.render_image(&posed(&model, &["jaw_open=1"])).unwrap();
    let rest = model.rest_pose();
    let at = |name: &str| {
        let v = model
            .landmark(name)
            .unwrap_or_else(|| panic!("landmark {name}"));
        model.position(&rest, v)
    };
    // The mouth: between the lips at the midline, as wide as the mouth corners.
    let upper = r.project(at("upper_lip_outer_mid")).unwrap();
    let lower = r.project(at("lower_lip_outer_mid")).unwrap();
    let left = r.project(at("mouth_corner_left")).unwrap();
    let right = r.project(at("mouth_corner_right")).unwrap();
    let mouth = (upper + lower) * 0.5;
    let half_w = (left.x - right.x).abs() * 0.5;
    let mouth_change =
        changed_fraction(&closed, &open, mouth, glam::Vec2::new(half_w, half_w * 0.5));
    // The forehead: well above the bridge of the nose.
    let nasion = at("nasion");
    let nose = at("nose_tip");
    let forehead = r.project(nasion + Vec3::Y * (nasion.y - nose.y)).unwrap();
    let forehead_change = changed_fraction(
        &closed,
        &open,
        forehead,
        glam::Vec2::new(half_w, half_w * 0.4),
    );
    assert!(
        mouth_change > 0.3,
        "only {:.1} % of the mouth changed",
        mouth_change * 100.0
    );
    assert_eq!(
        forehead_change,
        0.0,
        "{:.2} % of the forehead changed",
        forehead_change * 100.0
    );
}

/// Each expression channel at its extreme changes the picture where it acts and not where it
/// does not (front view): the eyelids and gaze the eyes, the brows the brows, smile and frown the
/// mouth, the head's rotation almost everything. Also writes the channel grid's frames into
/// `target/render-test/expression-*.png` to look at.
#[test]
fn expression_channels_change_the_picture_where_they_act() {
    use talkinghead::model::default_head::EYE_CENTRE;
    let model = Model::default_head();
    let gpu = gpu();
    let mut r = Renderer::new(&gpu, &model, settings(View::Front, 256, 256)).unwrap();
    let rest_img = r.render_image(&posed(&model, &[])).unwrap();
    let rest = model.rest_pose();
    let at = |name: &str| model.position(&rest, model.landmark(name).unwrap());
    let eye_l = Vec3::from(EYE_CENTRE) + Vec3::Z * 12.0;
    let eye_r = eye_l * Vec3::new(-1.0, 1.0, 1.0);
    let brow_l = Vec3::new(28.0, 86.0, 2.0);
    let mouth = (at("upper_lip_outer_mid") + at("lower_lip_outer_mid")) * 0.5;
    let corner_l = at("mouth_corner_left");
    // (setting, where it must change at least this fraction, where nothing may change)
    type Case<'a> = (&'a str, &'a [(Vec3, f32)], &'a [Vec3]);
    let cases: [Case; 9] = [
        ("eye_blink_left=1", &[(eye_l, 0.3)], &[eye_r, mouth]),
        ("eye_yaw=1", &[(eye_l, 0.1), (eye_r, 0.1)], &[mouth]),
        ("eye_pitch=-1", &[(eye_l, 0.1), (eye_r, 0.1)], &[mouth]),
        ("brow_inner_raise=1", &[(brow_l, 0.1)], &[mouth]),
        ("brow_lower=1", &[(brow_l, 0.1)], &[mouth]),
        ("smile=1", &[(corner_l, 0.1)], &[eye_l]),
        ("frown=1", &[(corner_l, 0.1)], &[eye_l]),
        ("head_yaw=1", &[(mouth, 0.3), (eye_l, 0.3)], &[]),
        ("head_pitch=1", &[(mouth, 0.3), (eye_l, 0.3)], &[]),
    ];
    let dir = out_dir();
    let images: Vec<Image> = cases
        .iter()
        .map(|(set, ..)| r.render_image(&posed(&model, &[set])).unwrap())
        .collect();
    let px = |p: Vec3| r.project(p).unwrap();
    let unit = (px(eye_l).x - px(eye_r).x).abs() / 64.0; // pixels per millimetre
    let boxed = |mm: f32, ratio: f32| glam::Vec2::new(mm * unit, mm * unit * ratio);
    for ((set, acts, still), img) in cases.into_iter().zip(images) {
        img.save_png(&dir.join(format!("expression-{}.png", set.replace('=', "-"))))
            .unwrap();
        for &(c, least) in acts {
            let f = changed_fraction(&rest_img, &img, px(c), boxed(8.0, 0.6));
            assert!(
                f >= least as f64,
                "{set}: only {:.1} % changed around {c}",
                f * 100.0
            );
        }
        for &c in still {
            let f = changed_fraction(&rest_img, &img, px(c), boxed(6.0, 0.5));
            assert!(f < 0.01, "{set}: {:.1} % changed around {c}", f * 100.0);
        }
    }
}

#[test]
fn the_still_command_writes_a_png_and_rejects_bad_input() {
    let exe = env!("CARGO_BIN_EXE_talkinghead");
    let out = out_dir().join("cli-still.png");
    let _ = std::fs::remove_file(&out);
    let run = |args: &[&str]| std::process::Command::new(exe).args(args).output().unwrap();
    let o = run(&[
        "still",
        "--set",
        "jaw_open=0.5",
        "--view",
        "profile",
        "--size",
        "64x48",
        "--background",
        "#102030",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let img = Image::load_png(&out).unwrap();
    assert_eq!((img.width, img.height), (64, 48));
    assert_eq!(img.pixel(0, 0).unwrap(), [0x10, 0x20, 0x30, 255]);
    for (args, needle) in [
        (
            &["still", "--view", "top", "--out", "x.png"][..],
            "unknown view `top`",
        ),
        (
            &["still", "--size", "0x10", "--out", "x.png"][..],
            "WIDTHxHEIGHT",
        ),
        (
            &["still", "--set", "nope=1", "--out", "x.png"][..],
            "unknown parameter `nope`",
        ),
        (
            &["still", "--background", "#12", "--out", "x.png"][..],
            "#rrggbb",
        ),
    ] {
        let o = run(args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: {err}");
    }
    // No adapter for the backend asked for: a clear error that says what to install.
    let o = std::process::Command::new(exe)
        .args(["still", "--out", "x.png"])
        .env("WGPU_BACKEND", "metal")
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("mesa-vulkan-drivers"), "{err}");
}

#[test]
fn the_render_command_renders_labels_and_tracks_for_as_long_as_they_last() {
    let exe = env!("CARGO_BIN_EXE_talkinghead");
    let dir = out_dir().join("cli-render");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let run = |args: &[&str]| {
        let o = std::process::Command::new(exe).args(args).output().unwrap();
        assert!(
            o.status.success(),
            "{args:?}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
    };
    let s = |p: &Path| p.to_str().unwrap().to_string();
    // "apa" as MBROLA labels: 0.7 s, so 18 frames at 25 fps (t = 0, 0.04, …, 0.68).
    let pho = dir.join("apa.pho");
    std::fs::write(&pho, "_ 100\na 200\np 100\na 200\n_ 100\n").unwrap();
    let y4m = dir.join("apa.y4m");
    run(&[
        "render",
        "--no-idle",
        "--phonemes",
        &s(&pho),
        "--fps",
        "25",
        "--size",
        "48x32",
        "--out",
        &s(&y4m),
    ]);
    assert_eq!(y4m_frames(&std::fs::read(&y4m).unwrap()), 18);
    // A track of 12 frames at 30 fps lasts 0.4 s: 10 frames at 25 fps.
    let names = vec!["jaw_open".to_string(), "lip_rounding".to_string()];
    let mut track = talkinghead::Track::new(names, 30.0, 0.0).unwrap();
    for i in 0..12 {
        track.push_frame(&[i as f32 / 11.0, 0.5]).unwrap();
    }
    let tsv = dir.join("t.tsv");
    track.write(&tsv).unwrap();
    let seq = dir.join("seq");
    run(&[
        "render",
        "--no-idle",
        "--track",
        &s(&tsv),
        "--fps",
        "25",
        "--size",
        "48x32",
        "--view",
        "profile",
        "--out",
        &s(&seq),
    ]);
    assert!(seq.join("frame_00010.png").exists() && !seq.join("frame_00011.png").exists());
    let first = Image::load_png(&seq.join("frame_00001.png")).unwrap();
    let last = Image::load_png(&seq.join("frame_00010.png")).unwrap();
    assert_ne!(first, last, "the jaw opens along the track");
    // With a 1.2 s WAV the video lasts as long as the audio: 30 frames at 25 fps, with sound.
    let wav = dir.join("a.wav");
    write_wav(&wav, 1.2);
    let mp4 = dir.join("apa.mp4");
    run(&[
        "render",
        "--no-idle",
        "--phonemes",
        &s(&pho),
        "--audio",
        &s(&wav),
        "--fps",
        "25",
        "--size",
        "48x32",
        "--view",
        "cutaway",
        "--out",
        &s(&mp4),
    ]);
    assert_eq!(ffprobe_frames(&mp4), Some((30, true)));
    // A file that is not a WAV is named in a clear error.
    let o = std::process::Command::new(exe)
        .args([
            "render",
            "--phonemes",
            &s(&pho),
            "--audio",
            &s(&pho),
            "--out",
            &s(&y4m),
        ])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("apa.pho") && err.contains("WAV"), "{err}");
}

// ---------------------------------------------------------------------------------------------
// The one frame pipeline through the CLI: frame counts, identity with the library's dump (and
// so with the C ABI's, see ffi/tests/c_abi.rs), layers, and outputs that are never lost.

fn pipe_dir(name: &str) -> PathBuf {
    let d = out_dir().join("pipeline").join(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn ramp_track(path: &Path, frames: usize, rate: f64, rounding: f32) {
    let names = vec!["jaw_open".to_string(), "lip_rounding".to_string()];
    let mut track = talkinghead::Track::new(names, rate, 0.0).unwrap();
    for i in 0..frames {
        let x = (i % 50) as f32 / 49.0;
        track.push_frame(&[x, rounding]).unwrap();
    }
    track.write(path).unwrap();
}

fn cli(args: &[&str]) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_talkinghead"))
        .args(args)
        .output()
        .unwrap()
}

fn cli_ok(args: &[&str]) {
    let o = cli(args);
    assert!(
        o.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
}

#[test]
fn culling_the_hidden_inside_of_the_mouth_changes_no_pixel() {
    // The opaque views draw the cavity, tongue, teeth and gums only within the screen box of
    // the mouth opening: the frames must be the same as drawing everything everywhere.
    let model = Model::default_head();
    let gpu = gpu();
    let poses: [&[&str]; 5] = [
        &[],
        &["jaw_open=1"],
        &["jaw_open=0.3", "lip_rounding=1"],
        &[
            "upper_lip_raise=1",
            "lower_lip_depress=1",
            "tongue_tip_raise=1",
        ],
        &["jaw_open=0.6", "jaw_shift=1", "tongue_dorsum_raise=1"],
    ];
    for view in [View::Front, View::Profile, View::ThreeQuarter] {
        let base = RenderSettings {
            width: 320,
            height: 240,
            samples: 1,
            smooth_edges: false,
            view,
            ..Default::default()
        };
        let mut culled = Renderer::new(&gpu, &model, base.clone()).unwrap();
        let mut full = Renderer::new(
            &gpu,
            &model,
            RenderSettings {
                cull_hidden: false,
                ..base
            },
        )
        .unwrap();
        for set in poses {
            let pose = posed(&model, set);
            let (a, b) = (
                culled.render_image(&pose).unwrap(),
                full.render_image(&pose).unwrap(),
            );
            let differ = a
                .rgba
                .chunks_exact(4)
                .zip(b.rgba.chunks_exact(4))
                .filter(|(p, q)| p != q)
                .count();
            assert_eq!(differ, 0, "{view} {set:?}: {differ} pixels differ");
        }
    }
}

#[test]
fn edge_smoothing_blends_edges_and_leaves_flat_areas() {
    let model = Model::default_head();
    let gpu = gpu();
    let s = RenderSettings {
        width: 320,
        height: 240,
        samples: 1,
        smooth_edges: false,
        ..Default::default()
    };
    let pose = posed(&model, &["jaw_open=0.5"]);
    let plain = Renderer::new(&gpu, &model, s.clone())
        .unwrap()
        .render_image(&pose)
        .unwrap();
    let mut r = Renderer::new(
        &gpu,
        &model,
        RenderSettings {
            smooth_edges: true,
            ..s
        },
    )
    .unwrap();
    // Through the frames-in-flight path (the one video uses), not only `render`.
    let mut smooth = vec![0u8; r.frame_len()];
    r.submit(&pose).unwrap();
    assert!(r.receive(&mut smooth, 320 * 4).unwrap());
    let changed = plain
        .rgba
        .chunks_exact(4)
        .zip(smooth.chunks_exact(4))
        .filter(|(p, q)| p != q)
        .count();
    let total = (320 * 240) as usize;
    // Some edge pixels change, most pixels (background, smooth skin) do not.
    assert!(
        changed > 100 && changed * 10 < total,
        "{changed} of {total}"
    );
    assert_eq!(
        plain.pixel(2, 2).unwrap(),
        [smooth[8], smooth[9], smooth[10], smooth[11]]
    );
}

/// Run by [`no_wayland_error_on_stderr_without_a_session`] in a child process.
#[test]
fn child_opens_a_renderer() {
    if std::env::var_os("TALKINGHEAD_TEST_CHILD").is_none() {
        return;
    }
    let model = Model::default_head();
    let mut r = Renderer::new(&gpu(), &model, settings(View::Front, 64, 48)).unwrap();
    r.render_image(&model.rest_pose()).unwrap();
}

#[test]
fn no_wayland_error_on_stderr_without_a_session() {
    // Mesa's device-select layer made libwayland print "error: XDG_RUNTIME_DIR is invalid or
    // not set" into the output of every program with a renderer (C programs included).
    let out = std::process::Command::new(std::env::current_exe().unwrap())
        .args([
            "--exact",
            "child_opens_a_renderer",
            "--nocapture",
            "--test-threads=1",
        ])
        .env("TALKINGHEAD_TEST_CHILD", "1")
        .env_remove("XDG_RUNTIME_DIR")
        .env_remove("NODEVICE_SELECT")
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{text}\n{err}");
    assert!(text.contains("1 passed"), "{text}");
    assert!(
        !err.contains("XDG_RUNTIME_DIR") && !text.contains("XDG_RUNTIME_DIR"),
        "{err}"
    );
}

fn listing(d: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(d)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

#[test]
fn cli_render_equals_the_library_dump_and_a_track_gives_its_own_frame_count() {
    let dir = pipe_dir("identity");
    let tsv = dir.join("t.tsv");
    ramp_track(&tsv, 20, 25.0, 0.2);
    let s = |p: &Path| p.to_str().unwrap().to_string();
    let out = dir.join("cli.rgba");
    cli_ok(&[
        "render",
        "--no-idle",
        "--track",
        &s(&tsv),
        "--fps",
        "25",
        "--size",
        "48x32",
        "--samples",
        "1",
        // The library's default framing (the CLI's video default is the face).
        "--framing",
        "head",
        "--layer",
        "lip_rounding=0.3",
        "--out",
        &s(&out),
    ]);
    let from_cli = std::fs::read(&out).unwrap();
    // The same offset as a JSON layer file gives the same frames.
    let layers = dir.join("layers.json");
    std::fs::write(
        &layers,
        r#"{"format":"talkinghead-layers","version":1,"layers":[
            {"name":"round","kind":"offset","params":{"lip_rounding":0.3}}]}"#,
    )
    .unwrap();
    let out2 = dir.join("cli2.rgba");
    cli_ok(&[
        "render",
        "--no-idle",
        "--track",
        &s(&tsv),
        "--fps",
        "25",
        "--size",
        "48x32",
        "--samples",
        "1",
        "--framing",
        "head",
        "--layers",
        &s(&layers),
        "--out",
        &s(&out2),
    ]);
    assert!(
        std::fs::read(&out2).unwrap() == from_cli,
        "--layers differs from --layer"
    );
    // 20 frames at 25 fps: the track's span is start + 20 / 25 (the rule of every front end).
    assert_eq!(from_cli.len(), 20 * 48 * 32 * 4);
    let mut head = talkinghead::Head::new(Model::default_head()).unwrap();
    head.load_track(&tsv).unwrap();
    head.set_source(talkinghead::Source::Track).unwrap();
    assert_eq!(head.frame_count(25.0, None, None).unwrap(), 20);
    let offset = talkinghead::pipeline::Offset::new(
        "layer1",
        head.model(),
        &[("lip_rounding", 0.3)],
        talkinghead::pipeline::Envelope::ALWAYS,
    )
    .unwrap();
    head.push_layer(Box::new(offset)).unwrap();
    let settings = RenderSettings {
        width: 48,
        height: 32,
        samples: 1,
        ..Default::default()
    };
    let lib = dir.join("lib.rgba");
    assert_eq!(
        head.dump(settings.clone(), 25.0, None, &lib, None)
            .unwrap()
            .frames,
        20
    );
    assert!(
        std::fs::read(&lib).unwrap() == from_cli,
        "CLI and library frames differ"
    );
    // The layer shows in the frames.
    head.clear_layers();
    head.dump(settings, 25.0, None, &lib, None).unwrap();
    assert!(
        std::fs::read(&lib).unwrap() != from_cli,
        "--layer changed nothing"
    );
    // Unsupported outputs are refused with the list, never silently a folder.
    let o = cli(&[
        "render",
        "--track",
        &s(&tsv),
        "--out",
        &s(&dir.join("x.mpg")),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains(".mpg") && err.contains("FILE.webm"), "{err}");
    assert!(!dir.join("x.mpg").exists());
    for bad in ["lip_rounding", "nope=1", "jaw_open=x"] {
        let o = cli(&[
            "render",
            "--track",
            &s(&tsv),
            "--layer",
            bad,
            "--out",
            &s(&out),
        ]);
        assert_eq!(o.status.code(), Some(1), "--layer {bad}");
    }
}

#[test]
fn containers_through_ffmpeg_have_every_frame() {
    let dir = pipe_dir("containers");
    let tsv = dir.join("t.tsv");
    ramp_track(&tsv, 12, 25.0, 0.0);
    let s = |p: &Path| p.to_str().unwrap().to_string();
    let wav = dir.join("a.wav");
    write_wav(&wav, 0.4);
    for (ext, audio) in [
        ("avi", true),
        ("mov", true),
        ("mkv", true),
        ("webm", true),
        ("gif", false),
    ] {
        let out = dir.join(format!("t.{ext}"));
        cli_ok(&[
            "render",
            "--no-idle",
            "--track",
            &s(&tsv),
            "--audio",
            &s(&wav),
            "--fps",
            "25",
            "--size",
            "48x32",
            "--samples",
            "1",
            "--out",
            &s(&out),
        ]);
        assert_eq!(ffprobe_frames(&out), Some((12, audio)), "{ext}");
    }
}

#[test]
fn outputs_are_never_lost_or_mixed() {
    let dir = pipe_dir("safety");
    let s = |p: &Path| p.to_str().unwrap().to_string();
    let tsv = dir.join("t.tsv");
    ramp_track(&tsv, 12, 25.0, 0.0);
    // Output over input is refused and the input stays.
    let o = cli(&["params", "--phonemes", &s(&tsv), "--out", &s(&tsv)]);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("also an input"));
    let glb = dir.join("m.glb");
    cli_ok(&["model", "export", "--out", &s(&glb)]);
    let model_bytes = std::fs::read(&glb).unwrap();
    let o = cli(&[
        "model",
        "pose",
        "--model",
        &s(&glb),
        "--out",
        &s(&dir.join(".").join("m.glb")),
    ]);
    assert_eq!(o.status.code(), Some(1));
    let o = cli(&["still", "--model", &s(&glb), "--out", &s(&glb)]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        std::fs::read(&glb).unwrap() == model_bytes,
        "the model was overwritten"
    );
    // A failed run (ffmpeg fails) keeps the previous good file and leaves no new one.
    let mp4 = dir.join("good.mp4");
    std::fs::write(&mp4, b"previous good video").unwrap();
    for out in [&mp4, &dir.join("new.mp4")] {
        let o = std::process::Command::new(env!("CARGO_BIN_EXE_talkinghead"))
            .args([
                "render",
                "--track",
                &s(&tsv),
                "--size",
                "48x32",
                "--out",
                &s(out),
            ])
            .env("TALKINGHEAD_FFMPEG", "/bin/false")
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(1));
    }
    assert_eq!(std::fs::read(&mp4).unwrap(), b"previous good video");
    assert!(!dir.join("new.mp4").exists());
    // A folder that is not a frame folder is not replaced.
    let mine = dir.join("mine");
    std::fs::create_dir_all(&mine).unwrap();
    std::fs::write(mine.join("notes.txt"), "keep").unwrap();
    let o = cli(&[
        "render",
        "--track",
        &s(&tsv),
        "--size",
        "48x32",
        "--out",
        &s(&mine),
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(mine.join("notes.txt").exists());
    std::fs::remove_dir_all(&mine).unwrap();
    // A second render into a frame folder replaces it whole (no frames of the first left).
    let seq = dir.join("seq");
    let long = dir.join("long.tsv");
    ramp_track(&long, 30, 25.0, 0.0);
    for t in [&long, &tsv] {
        cli_ok(&[
            "render",
            "--no-idle",
            "--track",
            &s(t),
            "--fps",
            "25",
            "--size",
            "48x32",
            "--samples",
            "1",
            "--out",
            &s(&seq),
        ]);
    }
    assert_eq!(listing(&seq).len(), 12);
    // Two concurrent renders to one output: each exits 0 and the file is one of them whole.
    let (a, b) = (dir.join("a.tsv"), dir.join("b.tsv"));
    ramp_track(&a, 60, 25.0, 0.0);
    ramp_track(&b, 60, 25.0, 0.8);
    let (ra, rb) = (dir.join("ref_a.y4m"), dir.join("ref_b.y4m"));
    let shared = dir.join("shared.y4m");
    let args = |t: &Path, out: &Path| {
        vec![
            "render".to_string(),
            "--no-idle".into(),
            "--track".into(),
            s(t),
            "--fps".into(),
            "25".into(),
            "--size".into(),
            "64x48".into(),
            "--samples".into(),
            "1".into(),
            "--out".into(),
            s(out),
        ]
    };
    for (t, r) in [(&a, &ra), (&b, &rb)] {
        let v = args(t, r);
        cli_ok(&v.iter().map(String::as_str).collect::<Vec<_>>());
    }
    let spawn = |t: &Path| {
        std::process::Command::new(env!("CARGO_BIN_EXE_talkinghead"))
            .args(args(t, &shared))
            .stderr(std::process::Stdio::null())
            .spawn()
            .unwrap()
    };
    for _ in 0..3 {
        let (mut pa, mut pb) = (spawn(&a), spawn(&b));
        assert!(pa.wait().unwrap().success() && pb.wait().unwrap().success());
        let got = std::fs::read(&shared).unwrap();
        assert!(
            got == std::fs::read(&ra).unwrap() || got == std::fs::read(&rb).unwrap(),
            "the concurrent runs left a mixed file"
        );
    }
    let hidden: Vec<String> = listing(&dir)
        .into_iter()
        .filter(|n| n.starts_with('.'))
        .collect();
    assert!(hidden.is_empty(), "temporaries left: {hidden:?}");
}

/// Starts a long render to `out`, waits until its temporary output exists, sends `signal`,
/// and returns the exit status.
fn interrupt_render(
    dir: &Path,
    track: &Path,
    out: &Path,
    signal: &str,
) -> std::process::ExitStatus {
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_talkinghead"))
        .args([
            "render",
            "--track",
            track.to_str().unwrap(),
            "--fps",
            "60",
            "--size",
            "96x72",
        ])
        .args(["--samples", "1", "--out", out.to_str().unwrap()])
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let name = format!(".{}.tmp-", out.file_name().unwrap().to_string_lossy());
    let start = std::time::Instant::now();
    loop {
        let started = listing(dir).iter().any(|n| n.starts_with(&name));
        if started || start.elapsed().as_secs() > 60 {
            break;
        }
        if let Ok(Some(st)) = child.try_wait() {
            panic!("the render ended before it was interrupted: {st}");
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    // Let it write some frames.
    std::thread::sleep(std::time::Duration::from_millis(300));
    let k = std::process::Command::new("kill")
        .args([signal, &child.id().to_string()])
        .status()
        .unwrap();
    assert!(k.success());
    child.wait().unwrap()
}

#[test]
fn interrupted_renders_leave_no_partial_file_under_the_final_name() {
    use std::os::unix::process::ExitStatusExt;
    let dir = pipe_dir("signals");
    // 100 s at 60 fps: far longer than the test waits.
    let tsv = dir.join("long.tsv");
    ramp_track(&tsv, 6000, 60.0, 0.0);
    let y4m = dir.join("out.y4m");
    let st = interrupt_render(&dir, &tsv, &y4m, "-TERM");
    assert_eq!(st.code(), Some(143));
    assert!(!y4m.exists(), "a partial file under the final name");
    let seq = dir.join("frames");
    let st = interrupt_render(&dir, &tsv, &seq, "-INT");
    assert_eq!(st.code(), Some(130));
    assert!(!seq.exists());
    // Through ffmpeg: the encoder is stopped and its temporary removed too.
    let mp4 = dir.join("out.mp4");
    let st = interrupt_render(&dir, &tsv, &mp4, "-TERM");
    assert_eq!(st.code(), Some(143));
    std::thread::sleep(std::time::Duration::from_millis(300));
    assert!(!mp4.exists());
    assert_eq!(
        listing(&dir),
        ["long.tsv"],
        "temporaries left after SIGTERM/SIGINT"
    );
    // kill -9 cannot be caught: the previous file stays whole under its name (a hidden
    // temporary may remain).
    std::fs::write(&y4m, b"previous").unwrap();
    let st = interrupt_render(&dir, &tsv, &y4m, "-KILL");
    assert_eq!(st.signal(), Some(9));
    assert_eq!(std::fs::read(&y4m).unwrap(), b"previous");
}

#[test]
fn concurrent_says_to_one_output_leave_a_matching_video_and_wav() {
    let dir = pipe_dir("say-pair");
    let out = dir.join("s.y4m");
    let s = out.to_str().unwrap().to_string();
    let spawn = |text: &str| {
        std::process::Command::new(env!("CARGO_BIN_EXE_talkinghead"))
            .args([
                "say", text, "--voice", "en", "--size", "32x24", "--fps", "25",
            ])
            .args(["--samples", "1", "--out", &s])
            .stderr(std::process::Stdio::null())
            .spawn()
            .unwrap()
    };
    for _ in 0..3 {
        let (mut a, mut b) = (spawn("yes"), spawn("good morning to everyone here"));
        assert!(a.wait().unwrap().success() && b.wait().unwrap().success());
        let wav = talkinghead::audio::Audio::read(&dir.join("s.wav")).unwrap();
        let frames = y4m_frames(&std::fs::read(&out).unwrap()) as u64;
        assert_eq!(
            frames,
            talkinghead::pipeline::frame_count(wav.duration(), 25.0),
            "the video is not the WAV's pair"
        );
    }
    assert_eq!(listing(&dir), ["s.wav", "s.y4m"]);
}

#[test]
fn the_lip_box_is_multisampled_like_a_4x_frame() {
    let model = Model::default_head();
    let gpu = gpu();
    let base = RenderSettings {
        width: 320,
        height: 240,
        samples: 1,
        ..Default::default()
    };
    let pose = posed(&model, &["jaw_open=0.5"]);
    let render = |s: RenderSettings| {
        let mut r = Renderer::new(&gpu, &model, s).unwrap();
        let mut f = vec![0u8; r.frame_len()];
        r.submit(&pose).unwrap();
        r.receive(&mut f, 320 * 4).unwrap();
        let lips = ["mouth_corner_left", "mouth_corner_right"]
            .map(|n| model.landmark(n).unwrap())
            .map(|v| {
                r.project(pose.positions[v.mesh][v.vertex as usize])
                    .unwrap()
            });
        (f, lips)
    };
    let (plain, lips) = render(base.clone());
    let (boxed, _) = render(RenderSettings {
        lip_msaa: true,
        ..base.clone()
    });
    let (msaa, _) = render(RenderSettings { samples: 4, ..base });
    // Mean difference over the band between the mouth corners.
    let (x0, x1) = (
        lips[0].x.min(lips[1].x) as usize,
        lips[0].x.max(lips[1].x) as usize,
    );
    let yc = ((lips[0].y + lips[1].y) * 0.5) as usize;
    let diff = |a: &[u8], b: &[u8]| {
        let mut sum = 0u64;
        let mut n = 0u64;
        for y in yc.saturating_sub(6)..yc + 6 {
            for x in x0..x1 {
                let i = (y * 320 + x) * 4;
                sum += (0..3)
                    .map(|c| u64::from(a[i + c].abs_diff(b[i + c])))
                    .sum::<u64>();
                n += 3;
            }
        }
        sum as f64 / n as f64
    };
    let (to_plain, to_msaa) = (diff(&boxed, &plain), diff(&boxed, &msaa));
    assert!(
        to_msaa < 0.5 && to_plain > 2.0 * to_msaa,
        "to 1x {to_plain:.2}, to 4x {to_msaa:.2}"
    );
}

#[test]
fn framings_change_the_size_of_the_face_and_bad_ones_are_named() {
    let exe = env!("CARGO_BIN_EXE_talkinghead");
    let dir = out_dir().join("cli-framing");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let pho = dir.join("a.pho");
    std::fs::write(&pho, "_ 50\na 100\n").unwrap();
    // Pixels that are not background in the first frame, per framing.
    let covered = |framing: Option<&str>| -> usize {
        let out = dir.join(format!("f-{}", framing.unwrap_or("default")));
        let mut c = std::process::Command::new(exe);
        c.args(["render", "--no-idle", "--phonemes"]).arg(&pho);
        c.args(["--fps", "10", "--size", "64x48", "--out"])
            .arg(&out);
        if let Some(f) = framing {
            c.args(["--framing", f]);
        }
        let o = c.output().unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let img = Image::load_png(&out.join("frame_00001.png")).unwrap();
        let bg = img.pixel(0, 0).unwrap();
        img.rgba
            .chunks_exact(4)
            .filter(|p| p[..3] != bg[..3])
            .count()
    };
    let (face, head, shoulders, default) = (
        covered(Some("face")),
        covered(Some("head")),
        covered(Some("shoulders")),
        covered(None),
    );
    assert!(face > head && head > shoulders, "{face} {head} {shoulders}");
    assert_eq!(
        default, face,
        "the video commands frame the face by default"
    );
    let o = std::process::Command::new(exe)
        .args(["render", "--phonemes"])
        .arg(&pho)
        .args(["--framing", "feet", "--out"])
        .arg(dir.join("bad.y4m"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && err.contains("feet") && err.contains("shoulders"),
        "{err}"
    );
}

/// Issue 14: the behaviour layer gives bit-identical frames for the same seed (frames rendered
/// in a different order included); another seed gives other frames.
#[test]
fn behaviour_frames_are_bit_identical_for_a_seed() {
    use talkinghead::behaviour::Settings;
    let model = Model::default_head();
    let gpu = gpu();
    let frames = |seed: u64, order: &[usize]| {
        let mut head = talkinghead::Head::new(model.clone()).unwrap();
        head.push_phoneme("a", 0.0, 3.0).unwrap();
        head.finish(3.0).unwrap();
        head.enable_behaviour(Settings {
            seed,
            ..Settings::default()
        });
        head.attach_renderer_on(
            &gpu,
            RenderSettings {
                samples: 1,
                ..settings(View::Front, 48, 32)
            },
        )
        .unwrap();
        let mut out = vec![Vec::new(); order.len()];
        for &i in order {
            let mut px = vec![0u8; 48 * 32 * 4];
            head.render_at(i as f64 * 0.25, &mut px, 48 * 4).unwrap();
            out[i] = px;
        }
        out
    };
    let forward: Vec<usize> = (0..12).collect();
    let backward: Vec<usize> = (0..12).rev().collect();
    let a = frames(1, &forward);
    assert_eq!(
        a,
        frames(1, &backward),
        "same seed, frames in another order"
    );
    assert_ne!(a, frames(2, &forward), "another seed gives the same frames");
}

// ---------------------------------------------------------------------------------------------
// A user's avatar: the generated sample avatar (glTF, ARKit morphs, a checker skin texture),
// imported, driven by five seconds of real eSpeak NG speech, rendered with its texture.

/// Whether an eSpeak NG phone is /p b m/ (aspiration and length marks aside).
fn is_bilabial(ipa: &str) -> bool {
    matches!(ipa.trim_end_matches(['ʰ', 'ː', 'ʲ']), "p" | "b" | "m")
}

#[test]
fn an_imported_textured_avatar_speaks_with_its_texture_and_closes_its_lips_for_p_b_m() {
    use talkinghead::coart::Mapping;
    use talkinghead::model::import::{import_gltf_file, sample, BlendshapeMapping, ImportOptions};
    use talkinghead::tts::{speak, Espeak, EventTiming};
    use talkinghead::Head;

    let dir = out_dir().join("avatar");
    std::fs::create_dir_all(&dir).unwrap();
    let glb = dir.join("sample-avatar.glb");
    std::fs::write(&glb, sample::sample_avatar_glb().unwrap()).unwrap();
    let (model, report) =
        import_gltf_file(&glb, &BlendshapeMapping::arkit(), &ImportOptions::gltf()).unwrap();
    assert!(model.meshes[0].is_textured(), "{report}");

    // Five seconds of speech with bilabials, real eSpeak NG, the default mapping.
    let text = "Bob and Pam may buy maps, plums and a bumper box of prime lamb by the pub, then mop up by the boat.";
    let mut engine = Espeak::lock(None).expect("eSpeak NG (apt-get install libespeak-ng1)");
    let u = speak(
        &mut engine,
        text,
        &Mapping::default_mapping(),
        &model,
        EventTiming::default(),
    )
    .unwrap();
    drop(engine);
    let duration = u.audio.duration();
    assert!((4.5..9.0).contains(&duration), "{duration} s of speech");
    let events: Vec<(String, f64)> = u
        .events
        .iter()
        .zip(&u.onsets)
        .map(|(e, &t)| (e.ipa.clone(), t))
        .collect();
    let mut head = Head::new(model.clone()).unwrap();
    head.set_stream(u.stream, duration).unwrap();

    // The lips close on the avatar's own mesh at the middle of every /p b m/ segment and open
    // elsewhere (the aperture between the inner-lip landmarks the import found).
    let mut closures = Vec::new();
    for (k, (ipa, onset)) in events.iter().enumerate() {
        if !is_bilabial(ipa) {
            continue;
        }
        let end = events.get(k + 1).map_or(duration, |e| e.1);
        let mid = 0.5 * (onset + end);
        let a = head.measures_at(mid).unwrap().lip_aperture_mm;
        closures.push((ipa.clone(), mid, a));
    }
    assert!(closures.len() >= 8, "bilabials: {closures:?}");
    let apertures: Vec<(f64, f32)> = (0..(duration * 50.0) as usize)
        .map(|i| {
            let t = i as f64 / 50.0;
            (t, head.measures_at(t).unwrap().lip_aperture_mm)
        })
        .collect();
    let (t_open, open) = apertures
        .iter()
        .copied()
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .unwrap();
    let worst = closures.iter().map(|c| c.2).fold(0.0f32, f32::max);
    eprintln!(
        "avatar: {:.2} s, {} bilabials, largest aperture at their middles {worst:.3} mm, widest opening {open:.1} mm",
        duration,
        closures.len()
    );
    assert!(worst <= 0.5, "lips not closed: {closures:?}");
    assert!(open > 4.0, "the mouth never opens ({open} mm)");

    // The whole utterance rendered (25 fps Y4M), and frames to look at.
    let gpu = gpu();
    let s = settings(View::Front, 192, 192);
    head.attach_renderer_on(&gpu, s.clone()).unwrap();
    let frames = head.frame_count(25.0, None, Some(duration)).unwrap();
    let y4m = dir.join("avatar.y4m");
    let format = VideoFormat {
        width: 192,
        height: 192,
        fps: 25.0,
    };
    let mut sink = open_sink(&y4m, format, None).unwrap();
    head.dump_to(frames, 25.0, sink.as_mut(), &mut |_| {})
        .unwrap();
    drop(sink);
    assert_eq!(y4m_frames(&std::fs::read(&y4m).unwrap()) as u64, frames);

    // The texture shows: the textured frame against the same avatar without its textures
    // (same vertex colours). The checker's white squares leave the skin as it is, its grey
    // squares darken it: both must cover a good part of the face.
    let mut plain = model.clone();
    for m in &mut plain.meshes {
        m.surface = None;
        m.uvs.clear();
    }
    let big = settings(View::Front, 256, 256);
    let mut textured = Renderer::new(&gpu, &model, big.clone()).unwrap();
    let mut untextured = Renderer::new(&gpu, &plain, big).unwrap();
    for (name, t) in [("closed", closures[0].1), ("open", t_open)] {
        let pose = head.pose_at(t).unwrap().clone();
        let a = textured.render_image(&pose).unwrap();
        let b = untextured.render_image(&pose).unwrap();
        a.save_png(&dir.join(format!("{name}.png"))).unwrap();
        b.save_png(&dir.join(format!("{name}-untextured.png")))
            .unwrap();
        let bg = a.rgba[..4].to_vec();
        let (mut face, mut darker, mut same) = (0, 0, 0);
        for (p, q) in a.rgba.chunks_exact(4).zip(b.rgba.chunks_exact(4)) {
            if q[..3] == bg[..3] {
                continue;
            }
            face += 1;
            let lum = |c: &[u8]| c[0] as i32 + c[1] as i32 + c[2] as i32;
            let d = lum(q) - lum(p);
            if d > 60 {
                darker += 1;
            } else if d.abs() < 15 {
                same += 1;
            }
        }
        let (fd, fs) = (darker as f64 / face as f64, same as f64 / face as f64);
        eprintln!("{name}: {face} head pixels, {fd:.2} darkened by the texture, {fs:.2} unchanged");
        assert!(face > 10_000, "{name}: the head covers {face} pixels");
        assert!(
            fd > 0.15 && fs > 0.15,
            "{name}: darker {fd:.2}, same {fs:.2}"
        );
    }
}

/// The textured path's alpha and emission: the synthetic head's skin with a texture whose
/// left half is transparent under an alpha mask (the skin vanishes there, the background or
/// what lies behind shows), then an emissive red (the skin turns redder), then every view.
#[test]
fn alpha_masks_and_emission_of_textured_meshes_show() {
    use std::sync::Arc;
    use talkinghead::model::{AlphaMode, Surface, Texture};
    let gpu = gpu();
    let plain = synthetic_head();
    let pose = posed(&plain, &[]);
    let texture = Arc::new(Texture {
        source: "half transparent".into(),
        width: 2,
        height: 1,
        rgba: vec![255, 255, 255, 0, 255, 255, 255, 255],
    });
    let textured = |surface: Surface| {
        let mut m = plain.clone();
        let skin = &mut m.meshes[0];
        // u from the subject's right (x < 0, image left) to left.
        skin.uvs = skin
            .positions
            .iter()
            .map(|p| [if p.x > 0.0 { 0.75 } else { 0.25 }, 0.5])
            .collect();
        skin.surface = Some(surface);
        m
    };
    let render = |m: &Model, view: View| {
        let mut r = Renderer::new(&gpu, m, settings(view, 160, 120)).unwrap();
        r.render_image(&pose).unwrap()
    };
    let base = render(&plain, View::Front);
    let masked_model = textured(Surface {
        base_color: Some(texture.clone()),
        alpha_mode: AlphaMode::Mask(0.5),
        ..Surface::default()
    });
    let masked = render(&masked_model, View::Front);
    masked
        .save_png(&out_dir().join("textured-mask.png"))
        .unwrap();
    // The front view shows the subject's right on the image's left.
    let (left, right) = ((50, 60), (110, 60));
    assert_ne!(
        masked.pixel(left.0, left.1),
        base.pixel(left.0, left.1),
        "masked half"
    );
    assert_eq!(
        masked.pixel(right.0, right.1),
        base.pixel(right.0, right.1),
        "opaque half"
    );
    let glowing = render(
        &textured(Surface {
            emissive: [0.6, 0.0, 0.0],
            ..Surface::default()
        }),
        View::Front,
    );
    let (b, g) = (base.pixel(80, 60).unwrap(), glowing.pixel(80, 60).unwrap());
    assert!(
        g[0] as i32 > b[0] as i32 + 20 && g[1] == b[1],
        "{b:?} → {g:?}"
    );
    // Every view draws the textured skin (its x-ray, cut-away and mouth-box pipelines).
    for view in View::ALL {
        let img = render(&masked_model, view);
        let shown = img
            .rgba
            .chunks_exact(4)
            .filter(|p| p[..3] != [236, 238, 242])
            .count();
        assert!(shown > 1000, "{view}: {shown} pixels show the head");
    }
}

/// Whether the ffmpeg on the PATH has the VP9 encoder (libvpx), which WebM needs.
fn ffmpeg_has_libvpx() -> bool {
    std::process::Command::new("ffmpeg")
        .args(["-hide_banner", "-encoders"])
        .output()
        .is_ok_and(|o| String::from_utf8_lossy(&o.stdout).contains("libvpx-vp9"))
}

#[test]
fn a_transparent_background_keeps_alpha_in_png_and_webm_and_is_refused_elsewhere() {
    let dir = pipe_dir("transparent");
    let alpha_at = |img: &Image, x: u32, y: u32| img.rgba[((y * img.width + x) * 4 + 3) as usize];
    for samples in ["1", "4"] {
        let png = dir.join(format!("still{samples}.png"));
        let p = png.to_str().unwrap();
        cli_ok(&[
            "still",
            "--background",
            "transparent",
            "--samples",
            samples,
            "--size",
            "160x120",
            "--out",
            p,
        ]);
        let img = Image::load_png(&png).unwrap();
        assert_eq!(alpha_at(&img, 0, 0), 0, "corner, {samples} samples");
        assert_eq!(alpha_at(&img, 80, 60), 255, "face, {samples} samples");
        // Straight alpha: a pixel on the edge has the head's colour, not a darkened one.
        let edge = img.rgba.chunks_exact(4).find(|p| p[3] > 60 && p[3] < 200);
        let edge = edge.expect("anti-aliased silhouette pixels");
        assert!(edge[0] > 100, "edge colour {edge:?} is premultiplied");
    }
    let track = dir.join("ramp.tsv");
    ramp_track(&track, 20, 30.0, 0.0);
    let t = track.to_str().unwrap();
    let common = [
        "render",
        "--track",
        t,
        "--fps",
        "30",
        "--size",
        "64x48",
        "--background",
        "transparent",
    ];
    for out in ["a.mp4", "a.y4m", "a.gif"] {
        let o = cli(&[&common[..], &["--out", dir.join(out).to_str().unwrap()]].concat());
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(
            !o.status.success() && err.contains("--background"),
            "{out}: {err}"
        );
        assert!(err.contains("webm"), "{err}");
        assert!(!dir.join(out).exists());
    }
    if !ffmpeg_has_libvpx() {
        eprintln!("skipped the WebM part: this ffmpeg has no libvpx-vp9 encoder");
        return;
    }
    let webm = dir.join("a.webm");
    cli_ok(&[&common[..], &["--out", webm.to_str().unwrap()]].concat());
    let probe = std::process::Command::new("ffprobe")
        .args(["-v", "error", "-show_streams"])
        .arg(&webm)
        .output()
        .unwrap();
    let probe = String::from_utf8_lossy(&probe.stdout);
    assert!(probe.contains("alpha_mode=1"), "{probe}");
    // Decoded with libvpx (which reads the alpha side channel), the first frame has alpha.
    let decoded = std::process::Command::new("ffmpeg")
        .args(["-v", "error", "-c:v", "libvpx-vp9", "-i"])
        .arg(&webm)
        .args(["-frames:v", "1", "-f", "rawvideo", "-pix_fmt", "rgba", "-"])
        .output()
        .unwrap();
    assert_eq!(decoded.stdout.len(), 64 * 48 * 4, "{:?}", decoded.status);
    let a = |x: usize, y: usize| decoded.stdout[(y * 64 + x) * 4 + 3];
    assert!(a(0, 0) < 16 && a(32, 24) > 240, "{} {}", a(0, 0), a(32, 24));
}
