// Shared declarations of Sinew's compute deformers (prepended to morph/skin/lattice/warp.wgsl).
//
// Every stage runs over all vertices of a batch in one dispatch: a thread finds its mesh
// instance through `vertex_instance`, and an instance whose mesh lacks the stage copies its
// input to its output so the stage chain stays uniform.
//
// Vertex buffers (rest, scratch, output) are arrays of vec4: vertex v's position at 2v, its
// normal at 2v + 1 (the interleaved `GpuVertex` the renderer draws from), and, when the batch
// has tangents, a tangent region after all vertices: vertex v's tangent (xyz, handedness w) at
// `params.tangent_base + v` (= 2 · total + v). Only instances whose `tangents` bit 0 is set
// read or write it.

/// One mesh instance of a batch: offsets into the batch's big buffers.
struct Instance {
    vertex_offset: u32,
    vertex_count: u32,
    joint_offset: u32,      // first palette entry of this instance
    joint_count: u32,
    influence_offset: u32,  // first (joint, weight) pair of this instance
    influences: u32,        // K, influences per vertex (0 = not skinned)
    method: u32,            // 0 = LBS, 1 = DQS, 2 = CoR
    stretch: u32,           // 1 = DQS two-phase (palette has scale/shear)
    morph_offset: u32,      // first delta of this instance (target-major)
    morph_count: u32,       // number of morph targets (0 = none)
    weight_offset: u32,     // first morph weight
    lattice_offset: u32,    // first lattice control point displacement
    lattice: u32,           // 1 = has a lattice binding
    warp: u32,              // 1 = has an MLS warp
    tangents: u32,          // bit 0: has tangents; bit 1: its morph targets have tangent deltas
    _pad2: u32,
}

/// Interleaved vertex: what every stage reads and writes, and what the renderer draws from.
struct Vertex {
    position: vec4<f32>,
    normal: vec4<f32>,
}

struct Params {
    total_vertices: u32,
    row_pitch: u32,     // threads per dispatch row (workgroups_x * 64)
    tangent_base: u32,  // first vec4 of the tangent region (2 * total_vertices)
    _pad1: u32,
}

// The four bindings every stage shares; each stage declares `params` (its last binding).
@group(0) @binding(0) var<storage, read> instances: array<Instance>;
@group(0) @binding(1) var<storage, read> vertex_instance: array<u32>;
@group(0) @binding(2) var<storage, read> src: array<vec4<f32>>;
@group(0) @binding(3) var<storage, read_write> dst: array<vec4<f32>>;

fn vertex_index(gid: vec3<u32>, params: Params) -> u32 {
    return gid.x + gid.y * params.row_pitch;
}

fn load_vertex(v: u32) -> Vertex {
    return Vertex(src[2u * v], src[2u * v + 1u]);
}

fn store_vertex(v: u32, out: Vertex) {
    dst[2u * v] = out.position;
    dst[2u * v + 1u] = out.normal;
}

fn has_tangents(inst: Instance) -> bool {
    return (inst.tangents & 1u) != 0u;
}

fn load_tangent(v: u32) -> vec4<f32> {
    return src[params.tangent_base + v];
}

fn store_tangent(v: u32, t: vec4<f32>) {
    dst[params.tangent_base + v] = t;
}

// An instance without the stage: its vertex (and tangent) pass through unchanged.
fn pass_through(inst: Instance, v: u32) {
    dst[2u * v] = src[2u * v];
    dst[2u * v + 1u] = src[2u * v + 1u];
    if (has_tangents(inst)) {
        dst[params.tangent_base + v] = src[params.tangent_base + v];
    }
}

/// Normal transform of a 3x3 matrix given by rows: cofactor matrix (= det · M^-T), with the
/// determinant's sign folded in so mirrored transforms keep normals pointing outwards.
fn cofactor_apply(r0: vec3<f32>, r1: vec3<f32>, r2: vec3<f32>, n: vec3<f32>) -> vec3<f32> {
    // Columns of M are c0 = (r0.x, r1.x, r2.x) ...; cofactor(M) columns are cross products of rows.
    let c0 = cross(r1, r2);
    let c1 = cross(r2, r0);
    let c2 = cross(r0, r1);
    let det = dot(r0, c0);
    // cofactor(M) · n where cofactor rows are c0, c1, c2.
    let m = vec3<f32>(dot(c0, n), dot(c1, n), dot(c2, n));
    return select(m, -m, det < 0.0);
}

fn safe_normalize(v: vec3<f32>, fallback: vec3<f32>) -> vec3<f32> {
    let l2 = dot(v, v);
    if (l2 > 1e-30) {
        return v * inverseSqrt(l2);
    }
    return fallback;
}
