//! The offscreen renderer: colour and depth targets, multisampling, per-frame upload of the
//! deformed meshes, and a ring of readback buffers so that several frames are in flight.

use super::gpu::Gpu;
use super::image::Image;
use super::pipelines::{Pipelines, COLOR_FORMAT, CUT_DEPTH_FORMAT, DEPTH_FORMAT, DYNAMIC_STRIDE};
use super::readback::Readback;
use super::shading::{self, globals, material_index, CutStyle, MaterialShading, GLOBALS_SIZE};
use super::texture::{TexPass, Textured};
use super::view::{Bounds, Camera, CutSide, Framing, View};
use crate::error::{Error, Result};
use crate::model::{Material, Model, Pose};

/// Largest width or height a renderer accepts, pixels.
pub const MAX_SIZE: u32 = 4096;

pub use super::readback::ROW_ALIGNMENT;

/// How to render: image size, multisampling, view, camera, background, frames in flight.
#[derive(Debug, Clone, PartialEq)]
pub struct RenderSettings {
    /// Width in pixels, 1 ..= [`MAX_SIZE`].
    pub width: u32,
    /// Height in pixels, 1 ..= [`MAX_SIZE`].
    pub height: u32,
    /// Samples per pixel: 1 or 4.
    pub samples: u32,
    /// What to show.
    pub view: View,
    /// The camera; `None` uses the view's default ([`Camera::for_view`]) fitted to the model.
    pub camera: Option<Camera>,
    /// Which half the cut-away view keeps.
    pub cut: CutSide,
    /// Background colour, sRGB bytes (unused when `transparent`).
    pub background: [u8; 3],
    /// Clear to alpha 0 instead of `background`: frames come back with straight
    /// (non-premultiplied) alpha, 255 on the head and fractional at its anti-aliased edges
    /// (which are blended as premultiplied colour, against nothing, and divided by their
    /// alpha at readback), for the outputs that keep alpha (WebM, PNG, raw RGBA).
    pub transparent: bool,
    /// Readback buffers, 1 ..= 8: how many frames may be submitted before one is received.
    pub frames_in_flight: usize,
    /// With 1 sample per pixel: smooth the edges of each frame as it is read back (an
    /// FXAA-style filter on the CPU, see [`edge_aa`](super::edge_aa)); a few per cent of the
    /// frame's cost instead of the 2.5× of 4× multisampling on a software rasterizer.
    /// Ignored with 4 samples.
    pub smooth_edges: bool,
    /// In the opaque views (front, profile, three-quarter), draw the inside of the mouth
    /// (cavity, tongue, teeth, gums) only within the screen box of the mouth opening, through
    /// which alone it can be seen: with closed lips it costs next to nothing. The frame is the
    /// same either way; `false` draws everything everywhere.
    pub cull_hidden: bool,
    /// With 1 sample per pixel, smoothed edges and culling, in the opaque views: render the
    /// box around the lips and teeth with 4× multisampling into the frame (the edge smoothing
    /// leaves it alone). At the lips the frame is then as close to a 16× supersampled one as
    /// 4× multisampling everywhere is, at about 1.6× the cost of a 1-sample frame on lavapipe
    /// instead of 3× (`cargo bench --bench render`); off by default for that cost.
    pub lip_msaa: bool,
}

impl Default for RenderSettings {
    fn default() -> Self {
        RenderSettings {
            width: 640,
            height: 480,
            samples: 4,
            view: View::Front,
            camera: None,
            cut: CutSide::Right,
            background: [236, 238, 242],
            transparent: false,
            frames_in_flight: 3,
            smooth_edges: true,
            cull_hidden: true,
            lip_msaa: false,
        }
    }
}

impl RenderSettings {
    /// Checks the ranges stated on the fields.
    pub fn validate(&self) -> Result<()> {
        if !(1..=MAX_SIZE).contains(&self.width) || !(1..=MAX_SIZE).contains(&self.height) {
            return Err(Error::Invalid(format!(
                "image size {}x{}: width and height must be in 1..={MAX_SIZE}",
                self.width, self.height
            )));
        }
        if self.samples != 1 && self.samples != 4 {
            return Err(Error::Invalid(format!(
                "{} samples per pixel: use 1 or 4",
                self.samples
            )));
        }
        if !(1..=8).contains(&self.frames_in_flight) {
            return Err(Error::Invalid(format!(
                "{} frames in flight: use 1 to 8",
                self.frames_in_flight
            )));
        }
        if let Some(c) = &self.camera {
            c.validate()?;
        }
        Ok(())
    }
}

struct Draw {
    indices: std::ops::Range<u32>,
    base_vertex: i32,
    material: Material,
    /// Whether the mesh reaches the midsagittal plane (a vertex within
    /// [`MIDLINE_REACH_MM`]): the cut-away view draws only those, so lateral parts (eyes,
    /// ears) do not show through the cut.
    on_midline: bool,
    /// Whether the cut-away view caps it (a closed solid: tongue, teeth, gums).
    solid: bool,
    /// Whether it lies inside the mouth (cavity, tongue, teeth, gums): seen in the opaque
    /// views only through the mouth opening.
    inner: bool,
    /// Its bind group in [`Textured`] when it is textured.
    texture: Option<usize>,
}

/// The skin vertices around the mouth opening (a boundary loop of the lips' mesh), whose
/// screen box bounds every pixel where the inside of the mouth can show in an opaque view.
#[derive(Debug, Clone)]
struct MouthOpening {
    mesh: usize,
    vertices: Vec<u32>,
}

impl MouthOpening {
    /// The boundary loop of the mesh holding the inner-lip landmarks that passes closest to
    /// them (within 8 mm); `None` when the model has no such landmarks or loop.
    fn of(model: &Model) -> Option<MouthOpening> {
        let up = model.landmark("upper_lip_inner_mid")?;
        let lo = model.landmark("lower_lip_inner_mid")?;
        if up.mesh != lo.mesh {
            return None;
        }
        let mesh = model.meshes.get(up.mesh)?;
        let p = |v: u32| mesh.positions.get(v as usize).copied();
        let mid = (p(up.vertex)? + p(lo.vertex)?) * 0.5;
        let mut edges: std::collections::HashMap<(u32, u32), u32> = Default::default();
        for t in &mesh.triangles {
            for (a, b) in [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])] {
                *edges.entry((a.min(b), a.max(b))).or_insert(0) += 1;
            }
        }
        // Boundary edges (used by one triangle), grouped into connected loops.
        let n = mesh.positions.len();
        let mut parent: Vec<u32> = (0..n as u32).collect();
        fn root(parent: &mut [u32], mut v: u32) -> u32 {
            while parent[v as usize] != v {
                let g = parent[parent[v as usize] as usize];
                parent[v as usize] = g;
                v = g;
            }
            v
        }
        let mut on_boundary = vec![false; n];
        for (&(a, b), &c) in &edges {
            if c == 1 && (a as usize) < n && (b as usize) < n {
                on_boundary[a as usize] = true;
                on_boundary[b as usize] = true;
                let (ra, rb) = (root(&mut parent, a), root(&mut parent, b));
                parent[ra as usize] = rb;
            }
        }
        let nearest = (0..n as u32)
            .filter(|&v| on_boundary[v as usize])
            .min_by(|&a, &b| {
                let d = |v: u32| mesh.positions[v as usize].distance_squared(mid);
                d(a).total_cmp(&d(b))
            })?;
        if mesh.positions[nearest as usize].distance(mid) > 8.0 {
            return None;
        }
        let r = root(&mut parent, nearest);
        let vertices: Vec<u32> = (0..n as u32)
            .filter(|&v| on_boundary[v as usize] && root(&mut parent, v) == r)
            .collect();
        Some(MouthOpening {
            mesh: up.mesh,
            vertices,
        })
    }
}

/// The box around the lips and teeth rendered with 4× multisampling into the 1-sample frame
/// (with [`RenderSettings::smooth_edges`] in the opaque views): where aliasing shows most.
struct MouthBox {
    pipeline: wgpu::RenderPipeline,
    uniforms: wgpu::Buffer,
    bind_group: wgpu::BindGroup,
    /// Targets of `capacity` pixels: multisampled colour and depth, resolved colour.
    targets: Option<(
        [u32; 2],
        wgpu::TextureView,
        wgpu::TextureView,
        wgpu::Texture,
        wgpu::TextureView,
    )>,
    /// This frame's box in the frame's pixels: x, y, width, height.
    rect: Option<[u32; 4]>,
}

/// Where the inside of the mouth is drawn in a frame.
#[derive(Debug, Clone, Copy, PartialEq)]
enum InnerArea {
    /// Everywhere (no culling).
    All,
    /// Nowhere: the opening is off screen or empty.
    Nothing,
    /// Within this scissor rectangle: x, y, width, height in pixels.
    Rect([u32; 4]),
}

/// Samples per pixel of the mouth box.
const MOUTH_SAMPLES: u32 = 4;

/// How close to x = 0 a mesh must come to be part of the cut-away view, millimetres.
pub const MIDLINE_REACH_MM: f32 = 3.0;

/// Renders poses of one model offscreen and reads the pixels back.
///
/// Frames are RGBA, 8 bits per channel, sRGB-encoded, rows top to bottom. Use
/// [`Renderer::render`] for one frame, or [`Renderer::submit`] and [`Renderer::receive`] to
/// keep up to [`RenderSettings::frames_in_flight`] frames on the device while the CPU deforms
/// the next one.
pub struct Renderer {
    gpu: Gpu,
    settings: RenderSettings,
    bounds: Bounds,
    face: Bounds,
    shoulders: Bounds,
    tract: Bounds,
    vertex_counts: Vec<usize>,
    draws: Vec<Draw>,
    dynamic: wgpu::Buffer,
    statics: wgpu::Buffer,
    indices: wgpu::Buffer,
    uniforms: wgpu::Buffer,
    bind_group: wgpu::BindGroup,
    pipelines: Pipelines,
    msaa: Option<wgpu::TextureView>,
    resolve: wgpu::Texture,
    resolve_view: wgpu::TextureView,
    depth: wgpu::TextureView,
    cut_depth: Option<wgpu::TextureView>,
    cap_box: Bounds,
    readback: Readback,
    scratch: Vec<u8>,
    mouth: Option<MouthOpening>,
    /// The mouth corners and outer lip midpoints, for the mouth box.
    lip_marks: Vec<crate::model::VertexRef>,
    view_proj: glam::Mat4,
    eye: glam::Vec3,
    inner_area: InnerArea,
    mouth_box: Option<MouthBox>,
    /// Textures, texture coordinates and pipelines of textured meshes (imported avatars).
    textured: Option<Textured>,
}

impl std::fmt::Debug for Renderer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Renderer")
            .field("gpu", &self.gpu)
            .field("settings", &self.settings)
            .field("in_flight", &self.readback.in_flight())
            .finish()
    }
}

fn to_bytes<T: Copy, const N: usize>(items: &[T], f: impl Fn(&T) -> [u8; N]) -> Vec<u8> {
    items.iter().flat_map(f).collect()
}

impl Renderer {
    /// A renderer for `model` with `settings`, on `gpu`.
    pub fn new(gpu: &Gpu, model: &Model, settings: RenderSettings) -> Result<Renderer> {
        settings.validate()?;
        let gpu = gpu.clone();
        let bounds = Bounds::head_of(model).unwrap_or(Bounds {
            min: glam::Vec3::splat(-100.0),
            max: glam::Vec3::splat(100.0),
        });
        let tract = Bounds::vocal_tract_of(model).unwrap_or(bounds);
        let face = Bounds::face_of(model).unwrap_or(bounds);
        let shoulders = Bounds::shoulders_of(model).unwrap_or(bounds);
        // The cap quad must cover every solid however it is deformed: all rest meshes, padded.
        let cap_box = Bounds::of_points(model.meshes.iter().flat_map(|m| &m.positions))
            .map(|b| Bounds {
                min: b.min - glam::Vec3::splat(60.0),
                max: b.max + glam::Vec3::splat(60.0),
            })
            .unwrap_or(bounds);
        // Static per-vertex data (albedo, material) and indices, all meshes in one buffer.
        let mut statics = Vec::new();
        let mut indices: Vec<u32> = Vec::new();
        let mut draws = Vec::new();
        let mut base = 0usize;
        for mesh in &model.meshes {
            mesh.validate().map_err(Error::Model)?;
            let mat = material_index(mesh.material);
            for v in 0..mesh.positions.len() {
                let c = mesh.albedo(v);
                for x in c {
                    statics.extend_from_slice(&x.to_le_bytes());
                }
                statics.extend_from_slice(&mat.to_le_bytes());
            }
            let first = indices.len() as u32;
            indices.extend(mesh.triangles.iter().flatten());
            draws.push(Draw {
                indices: first..indices.len() as u32,
                base_vertex: i32::try_from(base)
                    .map_err(|_| Error::Model("too many vertices to render".into()))?,
                material: mesh.material,
                on_midline: mesh.positions.iter().any(|p| p.x.abs() < MIDLINE_REACH_MM),
                solid: MaterialShading::of(mesh.material).cut == CutStyle::Solid,
                inner: matches!(
                    mesh.material,
                    Material::Cavity | Material::Tongue | Material::Teeth | Material::Gums
                ),
                texture: None,
            });
            base += mesh.positions.len();
        }
        let vertex_count = base;
        let dev = &gpu.device;
        let buffer = |label: &str, size: u64, usage: wgpu::BufferUsages| {
            dev.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size: size.max(16).next_multiple_of(4),
                usage,
                mapped_at_creation: false,
            })
        };
        let (dynamic, statics_buf, index_buf, uniforms) = gpu.scoped("creating buffers", |_| {
            let copy = wgpu::BufferUsages::COPY_DST;
            (
                buffer(
                    "positions+normals",
                    vertex_count as u64 * DYNAMIC_STRIDE,
                    wgpu::BufferUsages::VERTEX | copy,
                ),
                buffer(
                    "albedo+material",
                    statics.len() as u64,
                    wgpu::BufferUsages::VERTEX | copy,
                ),
                buffer(
                    "indices",
                    indices.len() as u64 * 4,
                    wgpu::BufferUsages::INDEX | copy,
                ),
                buffer(
                    "globals",
                    GLOBALS_SIZE as u64,
                    wgpu::BufferUsages::UNIFORM | copy,
                ),
            )
        })?;
        gpu.queue.write_buffer(&statics_buf, 0, &statics);
        let index_bytes = to_bytes(&indices, |i| i.to_le_bytes());
        if !index_bytes.is_empty() {
            gpu.queue.write_buffer(&index_buf, 0, &pad4(index_bytes));
        }

        let (bind_group, pipelines, mouth_box, textured) =
            gpu.scoped("creating the render pipelines", |dev| {
                let layout = dev.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
                    label: Some("globals"),
                    entries: &[wgpu::BindGroupLayoutEntry {
                        binding: 0,
                        visibility: wgpu::ShaderStages::VERTEX_FRAGMENT,
                        ty: wgpu::BindingType::Buffer {
                            ty: wgpu::BufferBindingType::Uniform,
                            has_dynamic_offset: false,
                            min_binding_size: None,
                        },
                        count: None,
                    }],
                });
                let bind_group = dev.create_bind_group(&wgpu::BindGroupDescriptor {
                    label: Some("globals"),
                    layout: &layout,
                    entries: &[wgpu::BindGroupEntry {
                        binding: 0,
                        resource: uniforms.as_entire_binding(),
                    }],
                });
                let pl = dev.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
                    label: Some("head"),
                    bind_group_layouts: &[Some(&layout)],
                    immediate_size: 0,
                });
                let pipelines = Pipelines::new(dev, &pl, settings.samples);
                let mouth_box = (settings.samples == 1
                    && settings.smooth_edges
                    && settings.lip_msaa)
                    .then(|| {
                        let uniforms = buffer(
                            "globals (mouth box)",
                            GLOBALS_SIZE as u64,
                            wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
                        );
                        let bind_group = dev.create_bind_group(&wgpu::BindGroupDescriptor {
                            label: Some("globals (mouth box)"),
                            layout: &layout,
                            entries: &[wgpu::BindGroupEntry {
                                binding: 0,
                                resource: uniforms.as_entire_binding(),
                            }],
                        });
                        MouthBox {
                            pipeline: super::pipelines::opaque(dev, &pl, MOUTH_SAMPLES),
                            uniforms,
                            bind_group,
                            targets: None,
                            rect: None,
                        }
                    });
                let textured = Textured::new(
                    dev,
                    &gpu.queue,
                    model,
                    &layout,
                    settings.samples,
                    mouth_box.is_some().then_some(MOUTH_SAMPLES),
                );
                (bind_group, pipelines, mouth_box, textured)
            })?;
        let textured = match textured? {
            Some((t, of_mesh)) => {
                for (d, g) in draws.iter_mut().zip(of_mesh) {
                    d.texture = g;
                }
                Some(t)
            }
            None => None,
        };

        let (w, h) = (settings.width, settings.height);
        let (msaa, resolve, resolve_view, depth, readback) =
            gpu.scoped("creating the render targets", |dev| {
                let texture = |label, format, samples, usage| {
                    target_texture(dev, label, [w, h], format, samples, usage)
                };
                let attach = wgpu::TextureUsages::RENDER_ATTACHMENT;
                let resolve = texture(
                    "colour",
                    COLOR_FORMAT,
                    1,
                    attach | wgpu::TextureUsages::COPY_SRC | wgpu::TextureUsages::COPY_DST,
                );
                let msaa = (settings.samples > 1).then(|| {
                    texture(
                        "colour (multisampled)",
                        COLOR_FORMAT,
                        settings.samples,
                        attach,
                    )
                    .create_view(&Default::default())
                });
                let depth = texture("depth", DEPTH_FORMAT, settings.samples, attach)
                    .create_view(&Default::default());
                let smooth = settings.samples == 1 && settings.smooth_edges;
                let readback = Readback::new(
                    dev,
                    [w, h],
                    settings.frames_in_flight,
                    smooth,
                    settings.transparent,
                );
                let resolve_view = resolve.create_view(&Default::default());
                (msaa, resolve, resolve_view, depth, readback)
            })?;

        let mut r = Renderer {
            gpu,
            settings,
            bounds,
            face,
            shoulders,
            tract,
            vertex_counts: model.meshes.iter().map(|m| m.positions.len()).collect(),
            draws,
            dynamic,
            statics: statics_buf,
            indices: index_buf,
            uniforms,
            bind_group,
            pipelines,
            msaa,
            resolve,
            resolve_view,
            depth,
            cut_depth: None,
            cap_box,
            readback,
            scratch: Vec::with_capacity(vertex_count * DYNAMIC_STRIDE as usize),
            mouth: MouthOpening::of(model),
            lip_marks: [
                "mouth_corner_left",
                "mouth_corner_right",
                "upper_lip_outer_mid",
                "lower_lip_outer_mid",
            ]
            .iter()
            .filter_map(|n| model.landmark(n))
            .collect(),
            view_proj: glam::Mat4::IDENTITY,
            eye: glam::Vec3::ZERO,
            inner_area: InnerArea::All,
            mouth_box,
            textured,
        };
        r.write_globals();
        r.ensure_cut_depth()?;
        r.gpu.check("creating the renderer")?;
        Ok(r)
    }

    /// The settings in force.
    pub fn settings(&self) -> &RenderSettings {
        &self.settings
    }

    /// The GPU this renderer draws on.
    pub fn gpu(&self) -> &Gpu {
        &self.gpu
    }

    /// The box `framing` fits into the image (from the model's rest meshes), millimetres.
    /// In the cut-away view only the kept half counts.
    pub fn bounds(&self, framing: Framing) -> Bounds {
        let mut b = match framing {
            Framing::Face => self.face,
            Framing::Head => self.bounds,
            Framing::Shoulders => self.shoulders,
            Framing::VocalTract => self.tract,
        };
        if self.settings.view == View::Cutaway {
            match self.settings.cut {
                CutSide::Right => b.max.x = b.max.x.min(0.0).max(b.min.x),
                CutSide::Left => b.min.x = b.min.x.max(0.0).min(b.max.x),
            }
        }
        b
    }

    /// Changes the view and camera for frames submitted from now on.
    pub fn set_view(&mut self, view: View, camera: Option<Camera>) -> Result<()> {
        if let Some(c) = &camera {
            c.validate()?;
        }
        self.settings.view = view;
        self.settings.camera = camera;
        self.write_globals();
        self.ensure_cut_depth()
    }

    /// Makes the depth-stencil target of the cut-away view when that view is in force.
    fn ensure_cut_depth(&mut self) -> Result<()> {
        if self.settings.view != View::Cutaway || self.cut_depth.is_some() {
            return Ok(());
        }
        let s = &self.settings;
        let view = self
            .gpu
            .scoped("creating the cut-away depth-stencil target", |dev| {
                dev.create_texture(&wgpu::TextureDescriptor {
                    label: Some("depth-stencil (cut-away)"),
                    size: wgpu::Extent3d {
                        width: s.width,
                        height: s.height,
                        depth_or_array_layers: 1,
                    },
                    mip_level_count: 1,
                    sample_count: s.samples,
                    dimension: wgpu::TextureDimension::D2,
                    format: CUT_DEPTH_FORMAT,
                    usage: wgpu::TextureUsages::RENDER_ATTACHMENT,
                    view_formats: &[],
                })
                .create_view(&Default::default())
            })?;
        self.cut_depth = Some(view);
        Ok(())
    }

    /// Changes the background colour (sRGB bytes) for frames submitted from now on.
    pub fn set_background(&mut self, rgb: [u8; 3]) {
        self.settings.background = rgb;
    }

    /// The camera in force: the explicit one, or the view's default.
    pub fn camera(&self) -> Camera {
        self.settings
            .camera
            .unwrap_or_else(|| Camera::for_view(self.settings.view, self.settings.cut))
    }

    /// Where the head-frame point `p` (millimetres) lands in the image, in pixels from the
    /// top-left corner; `None` when it is behind the camera or outside the image.
    pub fn project(&self, p: glam::Vec3) -> Option<glam::Vec2> {
        let cam = self.camera();
        let (w, h) = (self.settings.width as f32, self.settings.height as f32);
        let (vp, _) = cam.matrices(&self.bounds(cam.framing), w / h);
        let c = vp * p.extend(1.0);
        if c.w <= 0.0 {
            return None;
        }
        let ndc = c.truncate() / c.w;
        if ndc.x.abs() > 1.0 || ndc.y.abs() > 1.0 {
            return None;
        }
        Some(glam::Vec2::new(
            (ndc.x + 1.0) * 0.5 * w,
            (1.0 - ndc.y) * 0.5 * h,
        ))
    }

    fn write_globals(&mut self) {
        let cam = self.camera();
        let aspect = self.settings.width as f32 / self.settings.height as f32;
        let (vp, eye) = cam.matrices(&self.bounds(cam.framing), aspect);
        let bytes = globals(
            self.settings.view,
            self.settings.cut,
            vp,
            eye,
            &cam,
            &self.cap_box,
        );
        self.gpu.queue.write_buffer(&self.uniforms, 0, &bytes);
        if let Some(m) = &self.mouth_box {
            self.gpu.queue.write_buffer(&m.uniforms, 0, &bytes);
        }
        self.view_proj = vp;
        self.eye = eye;
    }

    /// The frame's box around the lips (the mouth opening and the lip landmarks, padded):
    /// `None` outside the opaque views, when it is off screen, or when it is over a quarter
    /// of the frame (then edge smoothing alone is cheaper).
    fn lip_rect(&self, pose: &Pose) -> Option<[u32; 4]> {
        let (w, h) = (self.settings.width as f32, self.settings.height as f32);
        let InnerArea::Rect([x, y, bw, bh]) = self.inner_area else {
            return None;
        };
        let (mut lo, mut hi) = (
            glam::Vec2::new(x as f32, y as f32),
            glam::Vec2::new((x + bw) as f32, (y + bh) as f32),
        );
        for &v in &self.lip_marks {
            let p = pose.positions.get(v.mesh)?.get(v.vertex as usize)?;
            let c = self.view_proj * p.extend(1.0);
            if !c.is_finite() || c.w <= 1e-3 {
                return None;
            }
            let q = glam::Vec2::new((c.x / c.w + 1.0) * 0.5 * w, (1.0 - c.y / c.w) * 0.5 * h);
            lo = lo.min(q);
            hi = hi.max(q);
        }
        // Room for the lips' thickness beyond the landmarks and for the smoothing's reach.
        let pad = 4.0 + 0.08 * (hi.x - lo.x);
        let x0 = (lo.x - pad).floor().clamp(0.0, w) as u32;
        let y0 = (lo.y - pad).floor().clamp(0.0, h) as u32;
        let x1 = (hi.x + pad).ceil().clamp(0.0, w) as u32;
        let y1 = (hi.y + pad).ceil().clamp(0.0, h) as u32;
        let (bw, bh) = (x1.saturating_sub(x0), y1.saturating_sub(y0));
        let frame = u64::from(self.settings.width) * u64::from(self.settings.height);
        (bw > 0 && bh > 0 && u64::from(bw) * u64::from(bh) * 4 <= frame).then_some([x0, y0, bw, bh])
    }

    /// Chooses this frame's mouth box, (re)makes its targets when they are too small and
    /// writes its projection (the frame's, cropped to the box).
    fn prepare_mouth_box(&mut self, pose: &Pose) -> Result<()> {
        if self.mouth_box.is_none() {
            return Ok(());
        }
        let rect = self.lip_rect(pose);
        let Some(m) = self.mouth_box.as_mut() else {
            return Ok(());
        };
        m.rect = rect;
        let Some([x0, y0, bw, bh]) = rect else {
            return Ok(());
        };
        let fits = m
            .targets
            .as_ref()
            .is_some_and(|t| t.0[0] >= bw && t.0[1] >= bh);
        if !fits {
            let old = m.targets.as_ref().map_or([0, 0], |t| t.0);
            let cap = [
                bw.max(old[0]).next_multiple_of(32),
                bh.max(old[1]).next_multiple_of(32),
            ];
            let targets = self.gpu.scoped("creating the mouth box targets", |dev| {
                let texture = |label, format, samples, usage| {
                    target_texture(dev, label, cap, format, samples, usage)
                };
                let attach = wgpu::TextureUsages::RENDER_ATTACHMENT;
                let msaa = texture(
                    "mouth box (multisampled)",
                    COLOR_FORMAT,
                    MOUTH_SAMPLES,
                    attach,
                )
                .create_view(&Default::default());
                let depth = texture("mouth box depth", DEPTH_FORMAT, MOUTH_SAMPLES, attach)
                    .create_view(&Default::default());
                let resolve = texture(
                    "mouth box",
                    COLOR_FORMAT,
                    1,
                    attach | wgpu::TextureUsages::COPY_SRC,
                );
                let resolve_view = resolve.create_view(&Default::default());
                (cap, msaa, depth, resolve, resolve_view)
            })?;
            m.targets = Some(targets);
        }
        // Clip space of the frame to clip space of the box (drawn at the viewport's origin).
        let (w, h) = (self.settings.width as f32, self.settings.height as f32);
        let (sx, sy) = (bw as f32 / w, bh as f32 / h);
        let cx = (2.0 * x0 as f32 + bw as f32) / w - 1.0;
        let cy = 1.0 - (2.0 * y0 as f32 + bh as f32) / h;
        let crop = glam::Mat4::from_cols(
            glam::Vec4::new(1.0 / sx, 0.0, 0.0, 0.0),
            glam::Vec4::new(0.0, 1.0 / sy, 0.0, 0.0),
            glam::Vec4::Z,
            glam::Vec4::new(-cx / sx, -cy / sy, 0.0, 1.0),
        );
        let vp = crop * self.view_proj;
        let bytes: Vec<u8> = vp
            .to_cols_array()
            .iter()
            .flat_map(|x| x.to_le_bytes())
            .collect();
        self.gpu.queue.write_buffer(&m.uniforms, 0, &bytes);
        Ok(())
    }

    /// Renders the mouth box with multisampling and copies it into the frame.
    fn encode_mouth_box(&self, encoder: &mut wgpu::CommandEncoder) {
        let Some(m) = &self.mouth_box else {
            return;
        };
        let (Some([x0, y0, bw, bh]), Some((_, msaa, depth, resolve, resolve_view))) =
            (m.rect, m.targets.as_ref())
        else {
            return;
        };
        {
            let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("mouth box"),
                color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                    view: msaa,
                    depth_slice: None,
                    resolve_target: Some(resolve_view),
                    ops: wgpu::Operations {
                        load: wgpu::LoadOp::Clear(self.clear_color()),
                        store: wgpu::StoreOp::Discard,
                    },
                })],
                depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                    view: depth,
                    depth_ops: Some(wgpu::Operations {
                        load: wgpu::LoadOp::Clear(1.0),
                        store: wgpu::StoreOp::Discard,
                    }),
                    stencil_ops: None,
                }),
                timestamp_writes: None,
                occlusion_query_set: None,
                multiview_mask: None,
            });
            pass.set_viewport(0.0, 0.0, bw as f32, bh as f32, 0.0, 1.0);
            pass.set_scissor_rect(0, 0, bw, bh);
            pass.set_bind_group(0, &m.bind_group, &[]);
            pass.set_vertex_buffer(0, self.dynamic.slice(..));
            pass.set_vertex_buffer(1, self.statics.slice(..));
            if let Some(t) = &self.textured {
                pass.set_vertex_buffer(2, t.uvs.slice(..));
            }
            pass.set_index_buffer(self.indices.slice(..), wgpu::IndexFormat::Uint32);
            pass.set_pipeline(&m.pipeline);
            for d in self.draws.iter().filter(|d| !d.inner) {
                self.draw(&mut pass, d, &m.pipeline, TexPass::Mouth);
            }
            for d in self.draws.iter().filter(|d| d.inner) {
                self.draw(&mut pass, d, &m.pipeline, TexPass::Mouth);
            }
        }
        encoder.copy_texture_to_texture(
            wgpu::TexelCopyTextureInfo {
                texture: resolve,
                mip_level: 0,
                origin: wgpu::Origin3d::ZERO,
                aspect: wgpu::TextureAspect::All,
            },
            wgpu::TexelCopyTextureInfo {
                texture: &self.resolve,
                mip_level: 0,
                origin: wgpu::Origin3d { x: x0, y: y0, z: 0 },
                aspect: wgpu::TextureAspect::All,
            },
            wgpu::Extent3d {
                width: bw,
                height: bh,
                depth_or_array_layers: 1,
            },
        );
    }

    /// Where the inside of the mouth can show in the frame of `pose`: within the screen box
    /// of the mouth opening in the opaque views, everywhere in the others (and whenever the
    /// camera could be inside the head or behind an opening vertex).
    fn inner_area(&self, pose: &Pose) -> InnerArea {
        let opaque = matches!(
            self.settings.view,
            View::Front | View::Profile | View::ThreeQuarter
        );
        let Some(mouth) = self
            .mouth
            .as_ref()
            .filter(|_| opaque && self.settings.cull_hidden)
        else {
            return InnerArea::All;
        };
        let b = &self.bounds;
        if self.eye.cmpge(b.min).all() && self.eye.cmple(b.max).all() {
            return InnerArea::All;
        }
        let Some(points) = pose.positions.get(mouth.mesh) else {
            return InnerArea::All;
        };
        let (w, h) = (self.settings.width as f32, self.settings.height as f32);
        let (mut lo, mut hi) = (
            glam::Vec2::splat(f32::INFINITY),
            glam::Vec2::splat(f32::NEG_INFINITY),
        );
        for &v in &mouth.vertices {
            let Some(p) = points.get(v as usize) else {
                return InnerArea::All;
            };
            let c = self.view_proj * p.extend(1.0);
            if !c.is_finite() || c.w <= 1e-3 {
                return InnerArea::All;
            }
            let q = glam::Vec2::new((c.x / c.w + 1.0) * 0.5 * w, (1.0 - c.y / c.w) * 0.5 * h);
            lo = lo.min(q);
            hi = hi.max(q);
        }
        // Two pixels of margin for rasterization at the box's edges.
        let x0 = (lo.x - 2.0).floor().clamp(0.0, w) as u32;
        let y0 = (lo.y - 2.0).floor().clamp(0.0, h) as u32;
        let x1 = (hi.x + 2.0).ceil().clamp(0.0, w) as u32;
        let y1 = (hi.y + 2.0).ceil().clamp(0.0, h) as u32;
        if x1 <= x0 || y1 <= y0 {
            return InnerArea::Nothing;
        }
        InnerArea::Rect([x0, y0, x1 - x0, y1 - y0])
    }

    /// Bytes of one tightly packed frame: `width * height * 4`.
    pub fn frame_len(&self) -> usize {
        self.settings.width as usize * self.settings.height as usize * 4
    }

    /// Frames submitted and not yet received.
    pub fn in_flight(&self) -> usize {
        self.readback.in_flight()
    }

    /// Renders `pose` and reads it into `out`, whose rows are `stride` bytes apart
    /// (`stride >= width * 4`). Waits for the frames already in flight first and drops them;
    /// use [`Renderer::submit`]/[`Renderer::receive`] to keep them.
    pub fn render(&mut self, pose: &Pose, out: &mut [u8], stride: usize) -> Result<()> {
        check_out(&self.settings, out.len(), stride)?;
        while self.readback.receive(&self.gpu, None)? {}
        self.submit(pose)?;
        self.receive(out, stride).map(|_| ())
    }

    /// Renders `pose` into a new [`Image`].
    pub fn render_image(&mut self, pose: &Pose) -> Result<Image> {
        let mut rgba = vec![0u8; self.frame_len()];
        let stride = self.settings.width as usize * 4;
        self.render(pose, &mut rgba, stride)?;
        Ok(Image {
            width: self.settings.width,
            height: self.settings.height,
            rgba,
        })
    }

    /// Uploads `pose` and queues its frame. Fails with [`Error::Invalid`] when
    /// [`RenderSettings::frames_in_flight`] frames are waiting to be received.
    pub fn submit(&mut self, pose: &Pose) -> Result<()> {
        self.check_pose(pose)?;
        let Some(slot) = self.readback.free() else {
            return Err(Error::Invalid(format!(
                "{} frames are in flight: receive one before submitting another",
                self.readback.in_flight()
            )));
        };
        self.scratch.clear();
        for (pos, nor) in pose.positions.iter().zip(&pose.normals) {
            for (p, n) in pos.iter().zip(nor) {
                for x in [p.x, p.y, p.z, n.x, n.y, n.z] {
                    self.scratch.extend_from_slice(&x.to_le_bytes());
                }
            }
        }
        if !self.scratch.is_empty() {
            self.gpu.queue.write_buffer(&self.dynamic, 0, &self.scratch);
        }
        self.inner_area = self.inner_area(pose);
        self.prepare_mouth_box(pose)?;
        let mut encoder = self
            .gpu
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("frame"),
            });
        self.encode_pass(&mut encoder);
        self.encode_mouth_box(&mut encoder);
        let (w, h) = (self.settings.width, self.settings.height);
        encoder.copy_texture_to_buffer(
            wgpu::TexelCopyTextureInfo {
                texture: &self.resolve,
                mip_level: 0,
                origin: wgpu::Origin3d::ZERO,
                aspect: wgpu::TextureAspect::All,
            },
            wgpu::TexelCopyBufferInfo {
                buffer: self.readback.buffer(slot),
                layout: wgpu::TexelCopyBufferLayout {
                    offset: 0,
                    bytes_per_row: Some(self.readback.padded_row()),
                    rows_per_image: Some(h),
                },
            },
            wgpu::Extent3d {
                width: w,
                height: h,
                depth_or_array_layers: 1,
            },
        );
        let index = self.gpu.queue.submit([encoder.finish()]);
        let keep = self.mouth_box.as_ref().and_then(|m| m.rect);
        self.readback.submitted(slot, index, keep);
        self.gpu.check("rendering a frame")
    }

    /// Waits for the oldest frame in flight and copies it into `out` (rows `stride` bytes
    /// apart, `stride >= width * 4`). Returns `false` when no frame was in flight.
    pub fn receive(&mut self, out: &mut [u8], stride: usize) -> Result<bool> {
        check_out(&self.settings, out.len(), stride)?;
        self.readback.receive(&self.gpu, Some((out, stride)))
    }

    /// What a frame is cleared to: the background colour in linear light, or transparent
    /// black (premultiplied: nothing).
    fn clear_color(&self) -> wgpu::Color {
        if self.settings.transparent {
            return wgpu::Color::TRANSPARENT;
        }
        let bg = self.settings.background.map(shading::srgb_to_linear);
        wgpu::Color {
            r: bg[0],
            g: bg[1],
            b: bg[2],
            a: 1.0,
        }
    }

    fn encode_pass(&self, encoder: &mut wgpu::CommandEncoder) {
        let (view, resolve_target, store) = match &self.msaa {
            Some(m) => (m, Some(&self.resolve_view), wgpu::StoreOp::Discard),
            None => (&self.resolve_view, None, wgpu::StoreOp::Store),
        };
        let (depth, stencil_ops) = match (&self.cut_depth, self.settings.view) {
            (Some(d), View::Cutaway) => (
                d,
                Some(wgpu::Operations {
                    load: wgpu::LoadOp::Clear(0),
                    store: wgpu::StoreOp::Discard,
                }),
            ),
            _ => (&self.depth, None),
        };
        let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some("head"),
            color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                view,
                depth_slice: None,
                resolve_target,
                ops: wgpu::Operations {
                    load: wgpu::LoadOp::Clear(self.clear_color()),
                    store,
                },
            })],
            depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                view: depth,
                depth_ops: Some(wgpu::Operations {
                    load: wgpu::LoadOp::Clear(1.0),
                    store: wgpu::StoreOp::Discard,
                }),
                stencil_ops,
            }),
            timestamp_writes: None,
            occlusion_query_set: None,
            multiview_mask: None,
        });
        if self.draws.is_empty() {
            return;
        }
        pass.set_bind_group(0, &self.bind_group, &[]);
        pass.set_vertex_buffer(0, self.dynamic.slice(..));
        pass.set_vertex_buffer(1, self.statics.slice(..));
        if let Some(t) = &self.textured {
            pass.set_vertex_buffer(2, t.uvs.slice(..));
        }
        pass.set_index_buffer(self.indices.slice(..), wgpu::IndexFormat::Uint32);
        let p = &self.pipelines;
        let translucent = |d: &Draw| MaterialShading::of(d.material).translucent;
        match self.settings.view {
            View::Xray => {
                pass.set_pipeline(&p.opaque);
                for d in self.draws.iter().filter(|d| !translucent(d)) {
                    self.draw(&mut pass, d, &p.opaque, TexPass::Opaque);
                }
                pass.set_pipeline(&p.xray_skin);
                for d in self.draws.iter().filter(|d| translucent(d)) {
                    self.draw(&mut pass, d, &p.xray_skin, TexPass::Blended);
                }
            }
            View::Cutaway => {
                pass.set_pipeline(&p.cut);
                for d in self.draws.iter().filter(|d| d.on_midline) {
                    self.draw(&mut pass, d, &p.cut, TexPass::Cut);
                }
                pass.set_stencil_reference(1);
                for d in self.draws.iter().filter(|d| d.on_midline && d.solid) {
                    pass.set_pipeline(&self.pipelines.cut_stencil);
                    pass.draw_indexed(d.indices.clone(), d.base_vertex, 0..1);
                    pass.set_pipeline(&self.pipelines.cap);
                    let m = material_index(d.material);
                    pass.draw(0..6, m..m + 1);
                }
            }
            _ => {
                // The skin first, so that what it hides fails the depth test early.
                pass.set_pipeline(&p.opaque);
                for d in self.draws.iter().filter(|d| !d.inner) {
                    self.draw(&mut pass, d, &p.opaque, TexPass::Opaque);
                }
                match self.inner_area {
                    InnerArea::Nothing => return,
                    InnerArea::Rect([x, y, w, h]) => pass.set_scissor_rect(x, y, w, h),
                    InnerArea::All => {}
                }
                for d in self.draws.iter().filter(|d| d.inner) {
                    self.draw(&mut pass, d, &p.opaque, TexPass::Opaque);
                }
            }
        }
    }

    /// Draws `d` with `plain` (the pass's pipeline), or through the textured pipelines when it
    /// is textured (then sets `plain` back).
    fn draw(
        &self,
        pass: &mut wgpu::RenderPass<'_>,
        d: &Draw,
        plain: &wgpu::RenderPipeline,
        which: TexPass,
    ) {
        match (d.texture, &self.textured) {
            (Some(g), Some(t)) => {
                t.draw(pass, g, which, d.indices.clone(), d.base_vertex);
                pass.set_pipeline(plain);
            }
            _ => pass.draw_indexed(d.indices.clone(), d.base_vertex, 0..1),
        }
    }

    fn check_pose(&self, pose: &Pose) -> Result<()> {
        let ok = pose.positions.len() == self.vertex_counts.len()
            && pose.normals.len() == self.vertex_counts.len()
            && pose
                .positions
                .iter()
                .zip(&pose.normals)
                .zip(&self.vertex_counts)
                .all(|((p, n), &c)| p.len() == c && n.len() == c);
        if ok {
            Ok(())
        } else {
            Err(Error::Invalid(
                "the pose does not belong to the renderer's model (mesh or vertex counts differ)"
                    .into(),
            ))
        }
    }
}

impl Drop for Renderer {
    fn drop(&mut self) {
        // Let the device finish what reads our buffers; errors no longer matter here.
        let _ = self.gpu.wait(None);
    }
}

fn pad4(mut bytes: Vec<u8>) -> Vec<u8> {
    bytes.resize(bytes.len().next_multiple_of(4), 0);
    bytes
}

fn check_out(s: &RenderSettings, len: usize, stride: usize) -> Result<()> {
    let row = s.width as usize * 4;
    if stride < row {
        return Err(Error::Invalid(format!(
            "stride {stride} is less than a row of {row} bytes ({} pixels)",
            s.width
        )));
    }
    let need = stride * (s.height as usize - 1) + row;
    if len < need {
        return Err(Error::Invalid(format!(
            "frame buffer of {len} bytes is too small: {}x{} with stride {stride} needs {need}",
            s.width, s.height
        )));
    }
    Ok(())
}

/// A 2D render-target texture of `size` pixels (one mip level).
fn target_texture(
    dev: &wgpu::Device,
    label: &str,
    size: [u32; 2],
    format: wgpu::TextureFormat,
    samples: u32,
    usage: wgpu::TextureUsages,
) -> wgpu::Texture {
    dev.create_texture(&wgpu::TextureDescriptor {
        label: Some(label),
        size: wgpu::Extent3d {
            width: size[0],
            height: size[1],
            depth_or_array_layers: 1,
        },
        mip_level_count: 1,
        sample_count: samples,
        dimension: wgpu::TextureDimension::D2,
        format,
        usage,
        view_formats: &[],
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn send<T: Send>() {}

    #[test]
    fn renderers_and_gpus_move_between_threads() {
        // The C ABI runs one head per thread; each owns its renderer.
        send::<Renderer>();
        send::<Gpu>();
    }

    #[test]
    fn settings_are_checked() {
        assert!(RenderSettings::default().validate().is_ok());
        let bad = RenderSettings {
            frames_in_flight: 0,
            ..Default::default()
        };
        assert!(bad
            .validate()
            .unwrap_err()
            .to_string()
            .contains("frames in flight"));
    }
}

#[cfg(test)]
mod culling_tests {
    use super::*;

    #[test]
    fn the_inside_of_the_mouth_is_drawn_only_in_the_box_of_the_opening() {
        let model = Model::default_head();
        let mouth = MouthOpening::of(&model).expect("the default head's mouth opening");
        assert!(mouth.vertices.len() >= 8, "{}", mouth.vertices.len());
        let gpu = Gpu::new().expect("a Vulkan adapter (lavapipe)");
        let settings = RenderSettings {
            width: 640,
            height: 480,
            samples: 1,
            ..Default::default()
        };
        let mut r = Renderer::new(&gpu, &model, settings).unwrap();
        let mut pose = model.rest_pose();
        let area = |r: &Renderer, pose: &Pose| match r.inner_area(pose) {
            InnerArea::Rect([_, _, w, h]) => w * h,
            InnerArea::Nothing => 0,
            InnerArea::All => 640 * 480,
        };
        model.deform(&model.neutral_values(), &mut pose);
        let closed = area(&r, &pose);
        let mut open = model.neutral_values();
        open[model.param_index("jaw_open").unwrap()] = 1.0;
        model.deform(&open, &mut pose);
        let wide = area(&r, &pose);
        // A small part of the frame, larger with the jaw open.
        assert!(closed < 640 * 480 / 20 && wide > closed, "{closed} {wide}");
        // The x-ray and cut-away views draw everything everywhere.
        r.set_view(View::Xray, None).unwrap();
        assert_eq!(r.inner_area(&pose), InnerArea::All);
    }
}
