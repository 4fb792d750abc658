// Sinew's forward renderer: lit meshes (directional light + ambient, depth tested), overlay
// lines and point sprites (always on top), and textured 2D grids (warped images).

struct Globals {
    view_proj: mat4x4<f32>,
    light_dir: vec4<f32>,   // towards the light, normalised
    eye: vec4<f32>,
    viewport: vec4<f32>,    // width, height, ambient, unused
}

struct MeshUniform {
    model: mat4x4<f32>,
    color: vec4<f32>,
}

@group(0) @binding(0) var<uniform> globals: Globals;
@group(1) @binding(0) var<uniform> mesh: MeshUniform;

struct MeshOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) normal: vec3<f32>,
    @location(1) world: vec3<f32>,
}

@vertex
fn vs_mesh(@location(0) position: vec4<f32>, @location(1) normal: vec4<f32>) -> MeshOut {
    let world = mesh.model * vec4<f32>(position.xyz, 1.0);
    var out: MeshOut;
    out.clip = globals.view_proj * world;
    out.normal = (mesh.model * vec4<f32>(normal.xyz, 0.0)).xyz;
    out.world = world.xyz;
    return out;
}

@fragment
fn fs_mesh(in: MeshOut) -> @location(0) vec4<f32> {
    var n = normalize(in.normal);
    // Two-sided: face the viewer.
    let to_eye = normalize(globals.eye.xyz - in.world);
    if (dot(n, to_eye) < 0.0) {
        n = -n;
    }
    let diffuse = max(dot(n, globals.light_dir.xyz), 0.0);
    let ambient = globals.viewport.z;
    let c = mesh.color.rgb * (ambient + (1.0 - ambient) * diffuse);
    return vec4<f32>(c, mesh.color.a);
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
