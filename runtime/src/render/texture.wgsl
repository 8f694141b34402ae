// talkinghead: textured meshes (imported avatars). Appended to shader.wgsl for the textured
// pipelines only, so that untextured meshes are drawn by exactly the same code as before.
//
// The base colour is the vertex colour (the material's base-colour factor folded in) times the
// base-colour image (sRGB, decoded by the sampler); the emissive image times its factor is
// added after lighting.

struct Surface {
    // Rows of the affine texture-coordinate transform (KHR_texture_transform), xyz.
    uv0: vec4<f32>,
    uv1: vec4<f32>,
    // x: base-colour alpha factor, y: alpha mode (0 opaque, 1 mask, 2 blend), z: mask cutoff
    alpha: vec4<f32>,
    // rgb: emissive factor (linear)
    emissive: vec4<f32>,
};

@group(1) @binding(0) var<uniform> surf: Surface;
@group(1) @binding(1) var base_tex: texture_2d<f32>;
@group(1) @binding(2) var emissive_tex: texture_2d<f32>;
@group(1) @binding(3) var tex_sampler: sampler;

struct VsTexIn {
    @location(0) position: vec3<f32>,
    @location(1) normal: vec3<f32>,
    @location(2) color: vec3<f32>,
    @location(3) material: u32,
    @location(4) uv: vec2<f32>,
};

@vertex
fn vs_tex(v: VsTexIn) -> VsOut {
    var o = vertex(VsIn(v.position, v.normal, v.color, v.material));
    let t = vec3<f32>(v.uv, 1.0);
    o.uv = vec2<f32>(dot(surf.uv0.xyz, t), dot(surf.uv1.xyz, t));
    return o;
}

// Whether an alpha-masked texel is cut out.
fn masked(base_alpha: f32) -> bool {
    return surf.alpha.y > 0.5 && surf.alpha.y < 1.5 && base_alpha * surf.alpha.x < surf.alpha.z;
}

// Opaque, alpha-masked and alpha-blended textured meshes, and textured skin in the x-ray view.
@fragment
fn fs_tex(in: VsOut) -> @location(0) vec4<f32> {
    let base = textureSample(base_tex, tex_sampler, in.uv);
    let emit = textureSample(emissive_tex, tex_sampler, in.uv).rgb * surf.emissive.rgb;
    if masked(base.a) {
        discard;
    }
    var alpha = 1.0;
    if surf.alpha.y > 1.5 {
        alpha = base.a * surf.alpha.x;
    }
    let c = shade(in.lit * base.rgb, in.normal, in.view, in.half_dir, in.surface);
    return vec4<f32>(c.rgb + emit, alpha * c.a);
}

// The cut-away view of a textured mesh (as fs_cut, the base colour textured).
@fragment
fn fs_cut_tex(in: VsOut, @builtin(front_facing) front: bool) -> @location(0) vec4<f32> {
    let base = textureSample(base_tex, tex_sampler, in.uv);
    let side = cut_side(in.world);
    if side > 0.0 || masked(base.a) {
        discard;
    }
    return shade_cut(in.color * base.rgb, in, front, side);
}
