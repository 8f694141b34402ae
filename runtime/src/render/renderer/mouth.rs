//! The mouth: where its inside can show in an opaque view (the screen box of the mouth
//! opening, to which the cavity, tongue, teeth and gums are culled), and the lip box rendered
//! with multisampling ([`RenderSettings::lip_msaa`](super::RenderSettings::lip_msaa)).

use super::{target_texture, Renderer, TexPass};
use crate::error::Result;
use crate::model::{Model, Pose};
use crate::render::pipelines::{COLOR_FORMAT, DEPTH_FORMAT};
use crate::render::view::View;

/// The skin vertices around the mouth opening (a boundary loop of the lips' mesh), whose
/// screen box bounds every pixel where the inside of the mouth can show in an opaque view.
#[derive(Debug, Clone)]
pub(super) struct MouthOpening {
    pub(super) mesh: usize,
    pub(super) vertices: Vec<u32>,
}

impl MouthOpening {
    /// The boundary loop of the mesh holding the inner-lip landmarks that passes closest to
    /// them (within 8 mm); `None` when the model has no such landmarks or loop.
    pub(super) fn of(model: &Model) -> Option<MouthOpening> {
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
pub(super) struct MouthBox {
    pub(super) pipeline: wgpu::RenderPipeline,
    pub(super) uniforms: wgpu::Buffer,
    pub(super) bind_group: wgpu::BindGroup,
    /// Targets of `capacity` pixels: multisampled colour and depth, resolved colour.
    pub(super) targets: Option<(
        [u32; 2],
        wgpu::TextureView,
        wgpu::TextureView,
        wgpu::Texture,
        wgpu::TextureView,
    )>,
    /// This frame's box in the frame's pixels: x, y, width, height.
    pub(super) rect: Option<[u32; 4]>,
}

/// Where the inside of the mouth is drawn in a frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum InnerArea {
    /// Everywhere (no culling).
    All,
    /// Nowhere: the opening is off screen or empty.
    Nothing,
    /// Within this scissor rectangle: x, y, width, height in pixels.
    Rect([u32; 4]),
}

/// Samples per pixel of the mouth box.
pub(super) const MOUTH_SAMPLES: u32 = 4;

impl Renderer {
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
    pub(super) fn prepare_mouth_box(&mut self, pose: &Pose) -> Result<()> {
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
    pub(super) fn encode_mouth_box(&self, encoder: &mut wgpu::CommandEncoder) {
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
            self.bind_meshes(&mut pass, &m.bind_group);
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
    pub(super) fn inner_area(&self, pose: &Pose) -> InnerArea {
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
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::render::{Gpu, RenderSettings};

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
