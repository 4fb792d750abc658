// Sinew's forward renderer: meshes with glTF-style materials (base colour factor x texture x
// vertex colour, alpha opaque / mask / blend, normal maps, emissive) lit by one directional
// light plus a sky/ground ambient; a background gradient and a ground grid; overlay lines and
// point sprites (always on top); textured 2D grids (warped images).

struct Globals {
    view_proj: mat4x4<f32>,
    light_dir: vec4<f32>,   // towards the light, normalised
    eye: vec4<f32>,
    viewport: vec4<f32>,    // width, height, ambient, shading (0 lit, 1 unlit, 2 texcoords)
    sky_top: vec4<f32>,     // background gradient, linear RGBA
    sky_bottom: vec4<f32>,
    ground: vec4<f32>,      // centre x, height y, centre z, spacing
    ground_extent: vec4<f32>, // half size, line alpha, unused, unused
}

struct MeshUniform {
    model: mat4x4<f32>,
    color: vec4<f32>,
}

struct MaterialUniform {
    base_color: vec4<f32>,
    emissive: vec4<f32>,    // rgb emissive, w normal scale
    params: vec4<f32>,      // alpha cutoff, alpha mode (0 opaque 1 mask 2 blend 3 legacy), metallic, roughness
    sets: vec4<u32>,        // texcoord set of base, normal, emissive; w = 1 with a normal map
}

@group(0) @binding(0) var<uniform> globals: Globals;
@group(1) @binding(0) var<uniform> mesh: MeshUniform;
@group(2) @binding(0) var<uniform> material: MaterialUniform;
@group(2) @binding(1) var base_texture: texture_2d<f32>;
@group(2) @binding(2) var base_sampler: sampler;
@group(2) @binding(3) var normal_texture: texture_2d<f32>;
@group(2) @binding(4) var normal_sampler: sampler;
@group(2) @binding(5) var emissive_texture: texture_2d<f32>;
@group(2) @binding(6) var emissive_sampler: sampler;

struct MeshOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) normal: vec3<f32>,
    @location(1) world: vec3<f32>,
    @location(2) uv0: vec2<f32>,
    @location(3) uv1: vec2<f32>,
    @location(4) color: vec4<f32>,
    @location(5) tangent: vec4<f32>,
}

@vertex
fn vs_mesh(
    @location(0) position: vec4<f32>,
    @location(1) normal: vec4<f32>,
    @location(2) uv0: vec2<f32>,
    @location(3) uv1: vec2<f32>,
    @location(4) color: vec4<f32>,
    @location(5) tangent: vec4<f32>,
) -> MeshOut {
    let world = mesh.model * vec4<f32>(position.xyz, 1.0);
    var out: MeshOut;
    out.clip = globals.view_proj * world;
    out.normal = (mesh.model * vec4<f32>(normal.xyz, 0.0)).xyz;
    out.world = world.xyz;
    out.uv0 = uv0;
    out.uv1 = uv1;
    out.color = color;
    out.tangent = vec4<f32>((mesh.model * vec4<f32>(tangent.xyz, 0.0)).xyz, tangent.w);
    return out;
}

fn pick_uv(texcoord_set: u32, in: MeshOut) -> vec2<f32> {
    return select(in.uv0, in.uv1, texcoord_set == 1u);
}

fn srgb_to_linear(c: f32) -> f32 {
    if (c <= 0.04045) {
        return c / 12.92;
    }
    return pow((c + 0.055) / 1.055, 2.4);
}

@fragment
fn fs_mesh(in: MeshOut, @builtin(front_facing) front: bool) -> @location(0) vec4<f32> {
    let mode = material.params.y;
    let uv = pick_uv(material.sets.x, in);
    var base = mesh.color * material.base_color * in.color
        * textureSample(base_texture, base_sampler, uv);
    let normal_sample = textureSample(normal_texture, normal_sampler, pick_uv(material.sets.y, in));
    let emissive_sample = textureSample(emissive_texture, emissive_sampler, pick_uv(material.sets.z, in));
    if (mode == 1.0) {
        if (base.a < material.params.x) {
            discard;
        }
        base.a = 1.0;
    } else if (mode == 0.0) {
        base.a = 1.0;
    }
    let shading = globals.viewport.w;
    if (shading == 2.0) {
        // Texture coordinates of the base colour texture (wrapped into 0..1), 12 bits each:
        // r = u's high 8 bits, g = v's high 8 bits, b = their low 4 bits. The target is sRGB,
        // so the byte values are written through its decoding.
        let q = vec2<u32>(clamp(fract(uv) * 4096.0, vec2<f32>(0.0), vec2<f32>(4095.0)));
        let r = f32(q.x >> 4u) / 255.0;
        let g = f32(q.y >> 4u) / 255.0;
        let b = f32(((q.x & 15u) << 4u) | (q.y & 15u)) / 255.0;
        return vec4<f32>(srgb_to_linear(r), srgb_to_linear(g), srgb_to_linear(b), 1.0);
    }
    let emissive = material.emissive.rgb * emissive_sample.rgb;
    if (shading == 1.0) {
        return vec4<f32>(base.rgb + emissive, base.a);
    }
    var n = normalize(in.normal);
    let to_eye = normalize(globals.eye.xyz - in.world);
    if (mode == 3.0) {
        // No material: two-sided, facing the viewer.
        if (dot(n, to_eye) < 0.0) {
            n = -n;
        }
    } else if (!front) {
        n = -n;
    }
    if (material.sets.w == 1u) {
        // Tangent re-orthogonalised against the (deformed) normal; bitangent from handedness.
        let t_raw = in.tangent.xyz - n * dot(n, in.tangent.xyz);
        if (dot(t_raw, t_raw) > 1e-12) {
            let t = normalize(t_raw);
            let handedness = select(1.0, -1.0, in.tangent.w < 0.0);
            let b = cross(n, t) * handedness;
            var tn = normal_sample.xyz * 2.0 - 1.0;
            tn = vec3<f32>(tn.xy * material.emissive.w, tn.z);
            n = normalize(t * tn.x + b * tn.y + n * tn.z);
        }
    }
    let l = globals.light_dir.xyz;
    let ambient = globals.viewport.z;
    let ndl = max(dot(n, l), 0.0);
    // Sky / ground ambient: brighter from above.
    let hemi = mix(0.55, 1.0, n.y * 0.5 + 0.5);
    let metallic = material.params.z;
    let roughness = max(material.params.w, 0.05);
    // Without an environment, full metals would be black: keep part of the diffuse term.
    let diffuse = base.rgb * (1.0 - 0.6 * metallic);
    let f0 = mix(vec3<f32>(0.04), base.rgb, metallic);
    let h = normalize(l + to_eye);
    let shininess = 2.0 / (roughness * roughness * roughness * roughness) - 2.0;
    let spec = f0 * pow(max(dot(n, h), 0.0), max(shininess, 1.0)) * (shininess + 8.0) / 25.0;
    let c = diffuse * (ambient * hemi + (1.0 - ambient) * ndl)
        + spec * ndl * (1.0 - ambient) * select(1.0, 0.0, mode == 3.0)
        + emissive;
    return vec4<f32>(c, base.a);
}

// Background: one full-screen triangle with a vertical gradient, behind everything.
struct SkyOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) t: f32,
}

@vertex
fn vs_sky(@builtin(vertex_index) vi: u32) -> SkyOut {
    let xy = vec2<f32>(f32((vi << 1u) & 2u), f32(vi & 2u)) * 2.0 - 1.0;
    var out: SkyOut;
    out.clip = vec4<f32>(xy, 1.0, 1.0);
    out.t = xy.y * 0.5 + 0.5;
    return out;
}

@fragment
fn fs_sky(in: SkyOut) -> @location(0) vec4<f32> {
    return mix(globals.sky_bottom, globals.sky_top, in.t);
}

// Ground grid: a square on the plane y = ground.y, lines every `spacing`, anti-aliased with
// screen-space derivatives and faded towards the edge; depth tested, not written.
struct GroundOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) p: vec2<f32>,
}

@vertex
fn vs_ground(@builtin(vertex_index) vi: u32) -> GroundOut {
    var corners = array<vec2<f32>, 6>(
        vec2<f32>(-1.0, -1.0), vec2<f32>(1.0, -1.0), vec2<f32>(1.0, 1.0),
        vec2<f32>(-1.0, -1.0), vec2<f32>(1.0, 1.0), vec2<f32>(-1.0, 1.0),
    );
    let half = globals.ground_extent.x;
    let p = globals.ground.xz + corners[vi] * half;
    var out: GroundOut;
    out.clip = globals.view_proj * vec4<f32>(p.x, globals.ground.y, p.y, 1.0);
    out.p = p;
    return out;
}

@fragment
fn fs_ground(in: GroundOut) -> @location(0) vec4<f32> {
    let spacing = globals.ground.w;
    let g = (in.p - globals.ground.xz) / spacing;
    let d = abs(fract(g - 0.5) - 0.5) / max(fwidth(g), vec2<f32>(1e-6));
    let line = 1.0 - min(min(d.x, d.y), 1.0);
    let major_g = g / 5.0;
    let dm = abs(fract(major_g - 0.5) - 0.5) / max(fwidth(major_g), vec2<f32>(1e-6));
    let major = 1.0 - min(min(dm.x, dm.y), 1.0);
    let r = length(in.p - globals.ground.xz) / globals.ground_extent.x;
    let fade = clamp(1.0 - r, 0.0, 1.0);
    let a = globals.ground_extent.y * fade;
    // A faint floor under the lines so the model stands on something.
    let floor_a = 0.35 * fade * fade;
    let line_a = max(line * 0.6, major);
    let col = mix(vec3<f32>(0.10, 0.11, 0.13), vec3<f32>(0.55, 0.58, 0.62), line_a);
    return vec4<f32>(col, a * max(floor_a, line_a));
}

struct LineOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) color: vec4<f32>,
}

@vertex
fn vs_line(@location(0) position: vec3<f32>, @location(1) color: vec4<f32>) -> LineOut {
    var out: LineOut;
    out.clip = globals.view_proj * vec4<f32>(position, 1.0);
    out.color = color;
    return out;
}

@fragment
fn fs_color(in: LineOut) -> @location(0) vec4<f32> {
    return in.color;
}

// Point sprites: one instance per point, six vertices per quad, size in pixels.
@vertex
fn vs_point(
    @builtin(vertex_index) vi: u32,
    @location(0) position: vec3<f32>,
    @location(1) size: f32,
    @location(2) color: vec4<f32>,
) -> LineOut {
    var corners = array<vec2<f32>, 6>(
        vec2<f32>(-1.0, -1.0), vec2<f32>(1.0, -1.0), vec2<f32>(1.0, 1.0),
        vec2<f32>(-1.0, -1.0), vec2<f32>(1.0, 1.0), vec2<f32>(-1.0, 1.0),
    );
    let c = globals.view_proj * vec4<f32>(position, 1.0);
    let offset = corners[vi] * size / globals.viewport.xy * c.w;
    var out: LineOut;
    out.clip = vec4<f32>(c.xy + offset, c.z, c.w);
    out.color = color;
    return out;
}

// Textured grid (2D warps): positions in the scene camera's space, texture coordinates per vertex.
@group(1) @binding(0) var grid_texture: texture_2d<f32>;
@group(1) @binding(1) var grid_sampler: sampler;

struct GridOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) uv: vec2<f32>,
}

@vertex
fn vs_grid(@location(0) position: vec2<f32>, @location(1) uv: vec2<f32>) -> GridOut {
    var out: GridOut;
    out.clip = globals.view_proj * vec4<f32>(position, 0.0, 1.0);
    out.uv = uv;
    return out;
}

@fragment
fn fs_grid(in: GridOut) -> @location(0) vec4<f32> {
    return textureSample(grid_texture, grid_sampler, in.uv);
}
