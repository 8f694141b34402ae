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

struct VsTexOut {
    @builtin(position) clip_position: vec4<f32>,
    @location(0) world: vec3<f32>,
    @location(1) normal: vec3<f32>,
    @location(2) color: vec3<f32>,
    // Diffuse light arriving at the vertex times the vertex colour (as in vs_main).
    @location(3) lit: vec3<f32>,
    @location(4) @interpolate(flat) material: u32,
    @location(5) @interpolate(flat) surface: vec4<f32>,
    @location(6) uv: vec2<f32>,
};

@vertex
fn vs_tex(v: VsTexIn) -> VsTexOut {
    var o: VsTexOut;
    o.clip_position = g.view_proj * vec4<f32>(v.position, 1.0);
    o.world = v.position;
    o.normal = v.normal;
    o.color = v.color;
    let m = g.materials[v.material];
    o.lit = v.color * diffuse_light(v.normal, m);
    if g.params.x > 0.5 && g.params.x < 1.5 {
        o.lit *= m.extra.w;
    }
    o.surface = vec4<f32>(m.shading.y, m.shading.z, m.shading.w, m.extra.z);
    o.material = v.material;
    let t = vec3<f32>(v.uv, 1.0);
    o.uv = vec2<f32>(dot(surf.uv0.xyz, t), dot(surf.uv1.xyz, t));
    return o;
}

// Opaque, alpha-masked and alpha-blended textured meshes, and textured skin in the x-ray view.
@fragment
fn fs_tex(in: VsTexOut) -> @location(0) vec4<f32> {
    let base = textureSample(base_tex, tex_sampler, in.uv);
    let emit = textureSample(emissive_tex, tex_sampler, in.uv).rgb * surf.emissive.rgb;
    var alpha = base.a * surf.alpha.x;
    if surf.alpha.y > 0.5 && surf.alpha.y < 1.5 && alpha < surf.alpha.z {
        discard;
    }
    if surf.alpha.y < 1.5 {
        alpha = 1.0;
    }
    let n = normalize(in.normal);
    let v = normalize(g.eye.xyz - in.world);
    let c = in.lit * base.rgb + gloss(n, v, in.surface) + emit;
    if g.params.x > 0.5 && in.surface.w > 0.5 {
        let facing = max(dot(n, v), 0.0);
        alpha *= mix(g.params.z, g.params.y, facing * sqrt(facing));
    }
    return vec4<f32>(c, alpha);
}

// The cut-away view of a textured mesh (as fs_cut, the base colour textured).
@fragment
fn fs_cut_tex(in: VsTexOut, @builtin(front_facing) front: bool) -> @location(0) vec4<f32> {
    let base = textureSample(base_tex, tex_sampler, in.uv);
    let side = dot(g.clip.xyz, in.world) + g.clip.w;
    if side > 0.0 {
        discard;
    }
    if surf.alpha.y > 0.5 && surf.alpha.y < 1.5 && base.a * surf.alpha.x < surf.alpha.z {
        discard;
    }
    let m = g.materials[in.material];
    if !front && m.cut.w > 0.5 {
        return vec4<f32>(m.cut.rgb, 1.0);
    }
    var n = normalize(in.normal);
    if !front {
        n = -n;
    }
    let v = normalize(g.eye.xyz - in.world);
    let cue = mix(1.0, 0.45, smoothstep(0.0, 35.0, -side));
    let c = in.color * base.rgb * diffuse_light(n, m) + gloss(n, v, in.surface);
    return vec4<f32>(c * cue, 1.0);
}
