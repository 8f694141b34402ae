// talkinghead: skin-like shading for the head's meshes.
//
// Positions are millimetres in the head frame. Output is linear RGB; the target is sRGB, so
// the hardware encodes it.

struct Material {
    // x: diffuse wrap (0 = Lambert), y: specular strength, z: shininess, w: rim strength
    shading: vec4<f32>,
    // rgb: flat colour of a cut through this material (cut-away view); w: what its back faces
    // are there: 0 = the inside of a lining (shaded two-sided), 1 = the cut of a shell (flat,
    // at their own depth), 2 = the cut of a solid (flat, at the depth of the cutting plane)
    cut: vec4<f32>,
    // x: subsurface tint strength, y: ambient occlusion factor (1 = none),
    // z: 1 = translucent in the x-ray view, w: brightness factor in the x-ray view
    extra: vec4<f32>,
};

struct Globals {
    view_proj: mat4x4<f32>,
    eye: vec4<f32>,
    key_dir: vec4<f32>,   // towards the key light; w: intensity
    fill_dir: vec4<f32>,  // towards the fill light; w: intensity
    back_dir: vec4<f32>,  // towards the back (rim) light; w: intensity
    clip: vec4<f32>,      // plane (n, d): fragments with dot(n, p) + d > 0 are cut away
    // x: mode (0 opaque, 1 x-ray skin, 2 cut-away), y: x-ray base alpha, z: x-ray edge alpha,
    // w: ambient intensity
    params: vec4<f32>,
    // Corners of the box the cut-away's cap quad spans on the cutting plane (millimetres).
    cap_min: vec4<f32>,
    cap_max: vec4<f32>,
    materials: array<Material, 8>,
};

@group(0) @binding(0) var<uniform> g: Globals;

struct VsIn {
    @location(0) position: vec3<f32>,
    @location(1) normal: vec3<f32>,
    @location(2) color: vec3<f32>,
    @location(3) material: u32,
};

struct VsOut {
    @builtin(position) clip_position: vec4<f32>,
    @location(0) world: vec3<f32>,
    @location(1) normal: vec3<f32>,
    @location(2) color: vec3<f32>,
    // Albedo times the diffuse light arriving at the vertex (lit from its outward normal),
    // per vertex: llvmpipe runs the fragment shader once per sample, so that stage is light.
    @location(3) lit: vec3<f32>,
    @location(4) @interpolate(flat) material: u32,
    // The material's specular strength, shininess, rim strength and x-ray translucency,
    // passed flat so that the fragment stage does not index the material table.
    @location(5) @interpolate(flat) surface: vec4<f32>,
    // Unit vectors towards the eye and halfway between it and the key light, per vertex.
    // Over a triangle (a few millimetres, the eye some hundreds away) they turn by a
    // fraction of a degree, so the interpolated vectors stay unit to 1e-5 and the fragment
    // stage needs no square roots for them (a tenth of a frame's cost on lavapipe; the frame
    // differs from normalising per fragment by at most 1 of 255 in a few pixels).
    @location(6) view: vec3<f32>,
    @location(7) half_dir: vec3<f32>,
    // Texture coordinates (textured meshes, texture.wgsl; unused elsewhere).
    @location(8) uv: vec2<f32>,
};

fn wrap_diffuse(n: vec3<f32>, l: vec3<f32>, w: f32) -> f32 {
    return max((dot(n, l) + w) / (1.0 + w), 0.0);
}

// Light that reaches a surface of normal n (times albedo gives the diffuse colour).
fn diffuse_light(n: vec3<f32>, m: Material) -> vec3<f32> {
    let wrap = m.shading.x;
    let key_c = vec3<f32>(1.0, 0.97, 0.92) * g.key_dir.w;
    let fill_c = vec3<f32>(0.80, 0.87, 1.0) * g.fill_dir.w;
    let back_c = vec3<f32>(1.0, 0.95, 0.9) * g.back_dir.w;
    let kd = wrap_diffuse(n, g.key_dir.xyz, wrap);
    let kd_plain = max(dot(n, g.key_dir.xyz), 0.0);
    let fd = wrap_diffuse(n, g.fill_dir.xyz, wrap);
    let bd = max(dot(n, g.back_dir.xyz), 0.0);
    // Hemisphere ambient: a cool sky above, a warm bounce below.
    let hemi = mix(vec3<f32>(0.55, 0.45, 0.42), vec3<f32>(0.85, 0.9, 1.0), n.y * 0.5 + 0.5);
    let ambient = hemi * g.params.w * m.extra.y;
    // Subsurface hint: the wrapped light near the terminator is tinted red.
    let sss = max(kd - kd_plain, 0.0) * m.extra.x * vec3<f32>(1.0, 0.25, 0.15);
    return kd * key_c + fd * fill_c + bd * back_c * 0.5 + ambient + sss * key_c;
}

// Specular highlight and rim light of a surface of unit normal n seen along unit v, with h
// the unit vector halfway between v and the key light; s = (specular strength, shininess,
// rim strength, _).
fn gloss(n: vec3<f32>, v: vec3<f32>, h: vec3<f32>, s: vec4<f32>) -> vec3<f32> {
    let key_c = vec3<f32>(1.0, 0.97, 0.92) * g.key_dir.w;
    // Blinn-Phong, normalised so that shininess changes the size, not the energy. x^s is
    // taken as (1 - s (1 - x) / 16)^16 (≈ e^(-s (1 - x)), equal to it near the highlight):
    // four multiplications instead of a logarithm and an exponential per sample, which is a
    // quarter of a frame's cost on a software rasterizer.
    var p = max(1.0 - s.y * (1.0 - max(dot(n, h), 0.0)) * 0.0625, 0.0);
    p = p * p;
    p = p * p;
    p = p * p;
    p = p * p;
    let spec = p * s.x * (s.y + 8.0) / 25.0;
    let r = 1.0 - max(dot(n, v), 0.0);
    return spec * key_c + (r * r * r * s.z) * vec3<f32>(0.9, 0.92, 1.0);
}

// The vertex stage of every mesh pipeline (vs_main here, vs_tex for textured meshes).
fn vertex(v: VsIn) -> VsOut {
    var o: VsOut;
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
    o.view = normalize(g.eye.xyz - v.position);
    o.half_dir = normalize(g.key_dir.xyz + o.view);
    return o;
}

@vertex
fn vs_main(v: VsIn) -> VsOut {
    return vertex(v);
}

// The colour of a surface in the opaque and x-ray views: `lit` (albedo times the diffuse
// light) plus gloss, with the x-ray skin's alpha (clear where it faces the camera, denser at
// grazing angles); 1 elsewhere.
fn shade(lit: vec3<f32>, normal: vec3<f32>, v: vec3<f32>, h: vec3<f32>, s: vec4<f32>) -> vec4<f32> {
    let n = normalize(normal);
    let c = lit + gloss(n, v, h, s);
    var alpha = 1.0;
    if g.params.x > 0.5 && s.w > 0.5 {
        let facing = max(dot(n, v), 0.0);
        alpha = mix(g.params.z, g.params.y, facing * sqrt(facing));
    }
    return vec4<f32>(c, alpha);
}

// Opaque and x-ray views (back faces are culled).
@fragment
fn fs_main(in: VsOut) -> @location(0) vec4<f32> {
    return shade(in.lit, in.normal, in.view, in.half_dir, in.surface);
}

// Which side of the cutting plane a point is on: positive where the cut-away view removes it.
fn cut_side(world: vec3<f32>) -> f32 {
    return dot(g.clip.xyz, world) + g.clip.w;
}

// The colour of a fragment the cut-away view keeps (`side` = cut_side, <= 0), of albedo
// `albedo`: the flat cut colour of a solid or shell seen from behind, else lit (two-sided for
// a lining) and darkened with the distance behind the plane, so that the section reads as the
// nearest layer and the mouth cavity as a hollow.
fn shade_cut(albedo: vec3<f32>, in: VsOut, front: bool, side: f32) -> vec4<f32> {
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
    let h = normalize(g.key_dir.xyz + v);
    return vec4<f32>((albedo * diffuse_light(n, m) + gloss(n, v, h, in.surface)) * cue, 1.0);
}

// Cut-away view: the half between the camera and the plane is discarded; back faces seen
// through the cut are the cut surface of a solid or shell (flat colour) or a lining (lit
// two-sided). Solids are then capped on the plane (fs_stencil, vs_cap, fs_cap), so that their
// section hides what lies behind it, as in a sectional drawing.
@fragment
fn fs_cut(in: VsOut, @builtin(front_facing) front: bool) -> @location(0) vec4<f32> {
    let side = cut_side(in.world);
    if side > 0.0 {
        discard;
    }
    return shade_cut(in.color, in, front, side);
}

// Counts a solid's layers behind the plane in the stencil (colour writes are off).
@fragment
fn fs_stencil(in: VsOut) -> @location(0) vec4<f32> {
    if cut_side(in.world) > 0.0 {
        discard;
    }
    return vec4<f32>(0.0);
}

struct CapOut {
    @builtin(position) clip_position: vec4<f32>,
    @location(0) @interpolate(flat) material: u32,
};

// A quad on the cutting plane x = x0 over the cap box; the instance index is the material.
@vertex
fn vs_cap(@builtin(vertex_index) i: u32, @builtin(instance_index) material: u32) -> CapOut {
    let corner = array<vec2<f32>, 6>(
        vec2<f32>(0.0, 0.0), vec2<f32>(1.0, 0.0), vec2<f32>(1.0, 1.0),
        vec2<f32>(0.0, 0.0), vec2<f32>(1.0, 1.0), vec2<f32>(0.0, 1.0),
    )[i];
    let x0 = -g.clip.w / g.clip.x;
    let y = mix(g.cap_min.y, g.cap_max.y, corner.x);
    let z = mix(g.cap_min.z, g.cap_max.z, corner.y);
    var o: CapOut;
    o.clip_position = g.view_proj * vec4<f32>(x0, y, z, 1.0);
    o.material = material;
    return o;
}

@fragment
fn fs_cap(in: CapOut) -> @location(0) vec4<f32> {
    return vec4<f32>(g.materials[in.material].cut.rgb, 1.0);
}
