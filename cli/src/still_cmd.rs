//! `talkinghead still`: render one pose to a PNG file.

use std::path::{Path, PathBuf};

use clap::Args;
use talkinghead::pipeline::{refuse_overwrite, FnSource};
use talkinghead::render::sink::open_sink_with_alpha;
use talkinghead::render::{
    parse_background, parse_size, Camera, CutSide, Framing, Gpu, RenderSettings, VideoFormat, View,
};
use talkinghead::{Error, Head, Result};

use crate::model_cmd::load_model;
use crate::progress;

/// Arguments of `still`.
#[derive(Args)]
pub struct StillArgs {
    /// A model file (.glb); the built-in head when omitted.
    #[arg(long)]
    model: Option<PathBuf>,
    /// A parameter value, NAME=VALUE; repeatable.
    #[arg(long = "set", value_name = "NAME=VALUE")]
    set: Vec<String>,
    /// front, profile, three-quarter, xray or cutaway; `all` renders every view to
    /// OUT-<view>.png.
    #[arg(long, default_value = "front")]
    view: String,
    /// Image size, WIDTHxHEIGHT (each up to 4096).
    #[arg(long, default_value = "640x480")]
    size: String,
    /// Background colour, #rrggbb, or `transparent` (alpha 0 in the PNG).
    #[arg(long, default_value = "#eceef2")]
    background: String,
    /// Samples per pixel (1 or 4).
    #[arg(long, default_value_t = 4)]
    samples: u32,
    /// Which half the cut-away view keeps: right (face looking left) or left.
    #[arg(long, default_value = "right")]
    cut: String,
    /// Camera azimuth in degrees (0 front, 90 the subject's left); the view's default if omitted.
    #[arg(long, allow_negative_numbers = true)]
    azimuth: Option<f32>,
    /// Camera elevation in degrees; the view's default if omitted.
    #[arg(long, allow_negative_numbers = true)]
    elevation: Option<f32>,
    /// Magnification after fitting the head into the image.
    #[arg(long)]
    zoom: Option<f32>,
    /// What the camera fits into the image: `face`, `head`, `shoulders` or `vocal-tract`; the
    /// view's default if omitted (the cut-away frames the vocal tract, the others the head).
    #[arg(long)]
    framing: Option<String>,
    /// Output PNG file.
    #[arg(long)]
    out: PathBuf,
}

/// Parses `right` or `left` (the half the cut-away view keeps).
pub fn parse_cut(s: &str) -> Result<CutSide> {
    match s.trim().to_ascii_lowercase().as_str() {
        "right" => Ok(CutSide::Right),
        "left" => Ok(CutSide::Left),
        _ => Err(Error::Invalid(format!(
            "cut side `{s}`: use `right` or `left`"
        ))),
    }
}

fn parse_framing(s: &str) -> Result<Framing> {
    s.parse()
}

fn output_for(out: &Path, view: View, all: bool) -> PathBuf {
    if !all {
        return out.to_path_buf();
    }
    let stem = out
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "still".into());
    out.with_file_name(format!("{stem}-{}.png", view.name()))
}

/// Runs `still`: one frame per view through the frame driver (a constant source).
pub fn run(a: StillArgs) -> Result<()> {
    let all = a.view.trim() == "all";
    let views: Vec<View> = if all {
        View::ALL.to_vec()
    } else {
        vec![a.view.parse()?]
    };
    let (width, height) = parse_size(&a.size)?;
    let background = parse_background(&a.background)?;
    let cut = parse_cut(&a.cut)?;
    let framing = a.framing.as_deref().map(parse_framing).transpose()?;
    let inputs: Vec<&Path> = a.model.iter().map(PathBuf::as_path).collect();
    for &view in &views {
        refuse_overwrite(&output_for(&a.out, view, all), &inputs)?;
    }
    let model = load_model(a.model.as_ref())?;
    let params = model.params_from_settings(&a.set)?;
    let mut head = Head::new(model)?;
    head.set_custom_source(Box::new(FnSource::new(
        move |_, out: &mut [f32]| out.copy_from_slice(&params),
        1.0,
    )));
    let gpu = Gpu::new()?;
    let settings = RenderSettings {
        width,
        height,
        samples: a.samples,
        view: views[0],
        cut,
        background: background.rgb(),
        transparent: background.is_transparent(),
        frames_in_flight: 1,
        ..Default::default()
    };
    head.attach_renderer_on(&gpu, settings)?;
    let format = VideoFormat {
        width,
        height,
        fps: 1.0,
    };
    let bar = progress::bar(views.len() as u64, "rendering");
    for view in views {
        let custom = a.azimuth.is_some() || a.elevation.is_some() || a.zoom.is_some();
        let camera = (custom || framing.is_some()).then(|| {
            let d = Camera::for_view(view, cut);
            Camera {
                framing: framing.unwrap_or(d.framing),
                azimuth_deg: a.azimuth.unwrap_or(d.azimuth_deg),
                elevation_deg: a.elevation.unwrap_or(d.elevation_deg),
                zoom: a.zoom.unwrap_or(d.zoom),
                ..d
            }
        });
        if let Some(r) = head.renderer_mut() {
            r.set_view(view, camera)?;
        }
        let path = output_for(&a.out, view, all);
        if path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase)
            .as_deref()
            != Some("png")
        {
            return Err(Error::Invalid(format!(
                "{}: still writes PNG files; name the output FILE.png",
                path.display()
            )));
        }
        let mut sink = open_sink_with_alpha(&path, format, None, background.is_transparent())?;
        head.dump_to(1, 1.0, sink.as_mut(), &mut |_| {})?;
        progress::println(&bar, &format!("wrote {}", path.display()));
        if let Some(b) = &bar {
            b.inc(1);
        }
    }
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    Ok(())
}
