//! The offscreen renderer: colour and depth targets, multisampling, per-frame upload of the
//! deformed meshes, and a ring of readback buffers so that several frames are in flight.

use std::collections::VecDeque;
use std::sync::atomic::{AtomicU8, Ordering};
use std::sync::Arc;

use super::gpu::Gpu;
use super::image::Image;
use super::shading::{self, globals, material_index, MaterialShading, GLOBALS_SIZE};
use super::view::{Bounds, Camera, CutSide, Framing, View};
use crate::error::{Error, Result};
use crate::model::{Material, Model, Pose};

/// Largest width or height a renderer accepts, pixels.
pub const MAX_SIZE: u32 = 4096;

/// Rows of a readback buffer are padded to this many bytes (wgpu's copy alignment).
pub const ROW_ALIGNMENT: u32 = wgpu::COPY_BYTES_PER_ROW_ALIGNMENT;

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
    /// Background colour, sRGB bytes.
    pub background: [u8; 3],
    /// Readback buffers, 1 ..= 8: how many frames may be submitted before one is received.
    pub frames_in_flight: usize,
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
            frames_in_flight: 3,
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

const COLOR_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8UnormSrgb;
const DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth16Unorm;
const DYNAMIC_STRIDE: u64 = 24;
const STATIC_STRIDE: u64 = 16;

struct Draw {
    indices: std::ops::Range<u32>,
    base_vertex: i32,
    material: Material,
    /// Whether the mesh reaches the midsagittal plane (a vertex within
    /// [`MIDLINE_REACH_MM`]): the cut-away view draws only those, so lateral parts (eyes,
    /// ears) do not show through the cut.
    on_midline: bool,
}

/// How close to x = 0 a mesh must come to be part of the cut-away view, millimetres.
pub const MIDLINE_REACH_MM: f32 = 3.0;

const PENDING: u8 = 0;
const MAPPED: u8 = 1;
const FAILED: u8 = 2;

struct Slot {
    buffer: wgpu::Buffer,
    state: Arc<AtomicU8>,
    submission: Option<wgpu::SubmissionIndex>,
}

struct Pipelines {
    opaque: wgpu::RenderPipeline,
    xray_skin: wgpu::RenderPipeline,
    cut: wgpu::RenderPipeline,
}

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
    padded_row: u32,
    slots: Vec<Slot>,
    in_flight: VecDeque<usize>,
    scratch: Vec<u8>,
}

impl std::fmt::Debug for Renderer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Renderer")
            .field("gpu", &self.gpu)
            .field("settings", &self.settings)
            .field("in_flight", &self.in_flight.len())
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

        let (bind_group, pipelines) = gpu.scoped("creating the render pipelines", |dev| {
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
            let module = dev.create_shader_module(wgpu::ShaderModuleDescriptor {
                label: Some("shader.wgsl"),
                source: wgpu::ShaderSource::Wgsl(include_str!("shader.wgsl").into()),
            });
            let make = |label, fragment, cull, blend, depth_write| {
                let kind = PipelineKind {
                    fragment,
                    cull,
                    blend,
                    depth_write,
                };
                pipeline(dev, &pl, &module, label, settings.samples, kind)
            };
            let xray_blend = wgpu::BlendState {
                color: wgpu::BlendComponent {
                    src_factor: wgpu::BlendFactor::SrcAlpha,
                    dst_factor: wgpu::BlendFactor::OneMinusSrcAlpha,
                    operation: wgpu::BlendOperation::Add,
                },
                // Keeps the frame opaque: a = a_src + a_dst (1 - a_src).
                alpha: wgpu::BlendComponent::OVER,
            };
            let back = Some(wgpu::Face::Back);
            let pipelines = Pipelines {
                opaque: make("opaque", "fs_main", back, None, true),
                xray_skin: make("x-ray skin", "fs_main", back, Some(xray_blend), false),
                cut: make("cut-away", "fs_cut", None, None, true),
            };
            (bind_group, pipelines)
        })?;

        let (w, h) = (settings.width, settings.height);
        let padded_row = (w * 4).next_multiple_of(ROW_ALIGNMENT);
        let (msaa, resolve, resolve_view, depth, slots) =
            gpu.scoped("creating the render targets", |dev| {
                let extent = wgpu::Extent3d {
                    width: w,
                    height: h,
                    depth_or_array_layers: 1,
                };
                let texture = |label, format, samples, usage| {
                    dev.create_texture(&wgpu::TextureDescriptor {
                        label: Some(label),
                        size: extent,
                        mip_level_count: 1,
                        sample_count: samples,
                        dimension: wgpu::TextureDimension::D2,
                        format,
                        usage,
                        view_formats: &[],
                    })
                };
                let attach = wgpu::TextureUsages::RENDER_ATTACHMENT;
                let resolve = texture(
                    "colour",
                    COLOR_FORMAT,
                    1,
                    attach | wgpu::TextureUsages::COPY_SRC,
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
                let slots = (0..settings.frames_in_flight)
                    .map(|i| Slot {
                        buffer: dev.create_buffer(&wgpu::BufferDescriptor {
                            label: Some(&format!("readback {i}")),
                            size: padded_row as u64 * h as u64,
                            usage: wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::MAP_READ,
                            mapped_at_creation: false,
                        }),
                        state: Arc::new(AtomicU8::new(PENDING)),
                        submission: None,
                    })
                    .collect::<Vec<_>>();
                let resolve_view = resolve.create_view(&Default::default());
                (msaa, resolve, resolve_view, depth, slots)
            })?;

        let mut r = Renderer {
            gpu,
            settings,
            bounds,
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
            padded_row,
            slots,
            in_flight: VecDeque::new(),
            scratch: Vec::with_capacity(vertex_count * DYNAMIC_STRIDE as usize),
        };
        r.write_globals();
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
            Framing::Head => self.bounds,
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
        let bytes = globals(self.settings.view, self.settings.cut, vp, eye, &cam);
        self.gpu.queue.write_buffer(&self.uniforms, 0, &bytes);
    }

    /// Bytes of one tightly packed frame: `width * height * 4`.
    pub fn frame_len(&self) -> usize {
        self.settings.width as usize * self.settings.height as usize * 4
    }

    /// Frames submitted and not yet received.
    pub fn in_flight(&self) -> usize {
        self.in_flight.len()
    }

    /// Renders `pose` and reads it into `out`, whose rows are `stride` bytes apart
    /// (`stride >= width * 4`). Waits for the frames already in flight first and drops them;
    /// use [`Renderer::submit`]/[`Renderer::receive`] to keep them.
    pub fn render(&mut self, pose: &Pose, out: &mut [u8], stride: usize) -> Result<()> {
        check_out(&self.settings, out.len(), stride)?;
        while !self.in_flight.is_empty() {
            self.receive_into(None)?;
        }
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
        if self.in_flight.len() >= self.slots.len() {
            return Err(Error::Invalid(format!(
                "{} frames are in flight: receive one before submitting another",
                self.in_flight.len()
            )));
        }
        let slot = (0..self.slots.len())
            .find(|i| !self.in_flight.contains(i))
            .unwrap_or(0);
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
        let mut encoder = self
            .gpu
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("frame"),
            });
        self.encode_pass(&mut encoder);
        let (w, h) = (self.settings.width, self.settings.height);
        encoder.copy_texture_to_buffer(
            wgpu::TexelCopyTextureInfo {
                texture: &self.resolve,
                mip_level: 0,
                origin: wgpu::Origin3d::ZERO,
                aspect: wgpu::TextureAspect::All,
            },
            wgpu::TexelCopyBufferInfo {
                buffer: &self.slots[slot].buffer,
                layout: wgpu::TexelCopyBufferLayout {
                    offset: 0,
                    bytes_per_row: Some(self.padded_row),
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
        let s = &mut self.slots[slot];
        s.state.store(PENDING, Ordering::SeqCst);
        let state = Arc::clone(&s.state);
        s.buffer.slice(..).map_async(
            wgpu::MapMode::Read,
            move |r: Result<(), wgpu::BufferAsyncError>| {
                state.store(if r.is_ok() { MAPPED } else { FAILED }, Ordering::SeqCst);
            },
        );
        s.submission = Some(index);
        self.in_flight.push_back(slot);
        self.gpu.check("rendering a frame")
    }

    /// Waits for the oldest frame in flight and copies it into `out` (rows `stride` bytes
    /// apart, `stride >= width * 4`). Returns `false` when no frame was in flight.
    pub fn receive(&mut self, out: &mut [u8], stride: usize) -> Result<bool> {
        check_out(&self.settings, out.len(), stride)?;
        self.receive_into(Some((out, stride)))
    }

    fn receive_into(&mut self, out: Option<(&mut [u8], usize)>) -> Result<bool> {
        let Some(&slot) = self.in_flight.front() else {
            return Ok(false);
        };
        let s = &self.slots[slot];
        if s.state.load(Ordering::SeqCst) == PENDING {
            self.gpu.wait(s.submission.clone())?;
        }
        // The callback runs inside poll; give it a few more polls if the wait raced it.
        for _ in 0..1000 {
            if s.state.load(Ordering::SeqCst) != PENDING {
                break;
            }
            self.gpu.wait(None)?;
        }
        self.in_flight.pop_front();
        self.gpu.check("reading a frame back")?;
        match s.state.load(Ordering::SeqCst) {
            MAPPED => {}
            FAILED => return Err(Error::Render("mapping the readback buffer failed".into())),
            _ => return Err(Error::Render("the device never finished the frame".into())),
        }
        if let Some((out, stride)) = out {
            let row = self.settings.width as usize * 4;
            let padded = self.padded_row as usize;
            let view = s
                .buffer
                .slice(..)
                .get_mapped_range()
                .map_err(|e| Error::Render(format!("reading the frame: {e}")))?;
            for (y, src) in view.chunks_exact(padded).enumerate() {
                out[y * stride..y * stride + row].copy_from_slice(&src[..row]);
            }
        }
        s.buffer.unmap();
        Ok(true)
    }

    fn encode_pass(&self, encoder: &mut wgpu::CommandEncoder) {
        let bg = self.settings.background.map(shading::srgb_to_linear);
        let (view, resolve_target, store) = match &self.msaa {
            Some(m) => (m, Some(&self.resolve_view), wgpu::StoreOp::Discard),
            None => (&self.resolve_view, None, wgpu::StoreOp::Store),
        };
        let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some("head"),
            color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                view,
                depth_slice: None,
                resolve_target,
                ops: wgpu::Operations {
                    load: wgpu::LoadOp::Clear(wgpu::Color {
                        r: bg[0],
                        g: bg[1],
                        b: bg[2],
                        a: 1.0,
                    }),
                    store,
                },
            })],
            depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                view: &self.depth,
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
        if self.draws.is_empty() {
            return;
        }
        pass.set_bind_group(0, &self.bind_group, &[]);
        pass.set_vertex_buffer(0, self.dynamic.slice(..));
        pass.set_vertex_buffer(1, self.statics.slice(..));
        pass.set_index_buffer(self.indices.slice(..), wgpu::IndexFormat::Uint32);
        let translucent = |d: &Draw| MaterialShading::of(d.material).translucent;
        match self.settings.view {
            View::Xray => {
                pass.set_pipeline(&self.pipelines.opaque);
                for d in self.draws.iter().filter(|d| !translucent(d)) {
                    pass.draw_indexed(d.indices.clone(), d.base_vertex, 0..1);
                }
                pass.set_pipeline(&self.pipelines.xray_skin);
                for d in self.draws.iter().filter(|d| translucent(d)) {
                    pass.draw_indexed(d.indices.clone(), d.base_vertex, 0..1);
                }
            }
            View::Cutaway => {
                pass.set_pipeline(&self.pipelines.cut);
                for d in self.draws.iter().filter(|d| d.on_midline) {
                    pass.draw_indexed(d.indices.clone(), d.base_vertex, 0..1);
                }
            }
            _ => {
                pass.set_pipeline(&self.pipelines.opaque);
                for d in &self.draws {
                    pass.draw_indexed(d.indices.clone(), d.base_vertex, 0..1);
                }
            }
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

struct PipelineKind {
    fragment: &'static str,
    cull: Option<wgpu::Face>,
    blend: Option<wgpu::BlendState>,
    depth_write: bool,
}

fn pipeline(
    dev: &wgpu::Device,
    layout: &wgpu::PipelineLayout,
    module: &wgpu::ShaderModule,
    label: &str,
    samples: u32,
    kind: PipelineKind,
) -> wgpu::RenderPipeline {
    let PipelineKind {
        fragment,
        cull,
        blend,
        depth_write,
    } = kind;
    let dynamic_attrs = wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x3];
    let static_attrs = wgpu::vertex_attr_array![2 => Float32x3, 3 => Uint32];
    dev.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
        label: Some(label),
        layout: Some(layout),
        vertex: wgpu::VertexState {
            module,
            entry_point: Some("vs_main"),
            compilation_options: Default::default(),
            buffers: &[
                Some(wgpu::VertexBufferLayout {
                    array_stride: DYNAMIC_STRIDE,
                    step_mode: wgpu::VertexStepMode::Vertex,
                    attributes: &dynamic_attrs,
                }),
                Some(wgpu::VertexBufferLayout {
                    array_stride: STATIC_STRIDE,
                    step_mode: wgpu::VertexStepMode::Vertex,
                    attributes: &static_attrs,
                }),
            ],
        },
        primitive: wgpu::PrimitiveState {
            topology: wgpu::PrimitiveTopology::TriangleList,
            front_face: wgpu::FrontFace::Ccw,
            cull_mode: cull,
            ..Default::default()
        },
        depth_stencil: Some(wgpu::DepthStencilState {
            format: DEPTH_FORMAT,
            depth_write_enabled: Some(depth_write),
            depth_compare: Some(wgpu::CompareFunction::LessEqual),
            stencil: Default::default(),
            bias: Default::default(),
        }),
        multisample: wgpu::MultisampleState {
            count: samples,
            mask: !0,
            alpha_to_coverage_enabled: false,
        },
        fragment: Some(wgpu::FragmentState {
            module,
            entry_point: Some(fragment),
            compilation_options: Default::default(),
            targets: &[Some(wgpu::ColorTargetState {
                format: COLOR_FORMAT,
                blend,
                write_mask: wgpu::ColorWrites::ALL,
            })],
        }),
        multiview_mask: None,
        cache: None,
    })
}
