// Lattice (free-form deformation) from bound sparse weights: each vertex has a list of
// (control point, weight w_k, gradient ∇w_k) computed once on the rest shape, and
// p' = p + Σ_k w_k d_k with d_k the control point's displacement from its rest position.
// Normals: n' ∝ J^-T n with J = I + Σ_k d_k ∇w_kᵀ.

struct LatticeEntry {
    control_point: u32,
    weight: f32,
    gx: f32,
    gy: f32,
    gz: f32,
}

@group(0) @binding(0) var<storage, read> instances: array<Instance>;
@group(0) @binding(1) var<storage, read> vertex_instance: array<u32>;
@group(0) @binding(2) var<storage, read> src: array<Vertex>;
@group(0) @binding(3) var<storage, read_write> dst: array<Vertex>;
// Per vertex (first entry, entry count).
@group(0) @binding(4) var<storage, read> ranges: array<vec2<u32>>;
@group(0) @binding(5) var<storage, read> entries: array<LatticeEntry>;
@group(0) @binding(6) var<storage, read> displacements: array<vec4<f32>>;
@group(0) @binding(7) var<uniform> params: Params;

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let v = vertex_index(gid, params);
    if (v >= params.total_vertices) {
        return;
    }
    let inst = instances[vertex_instance[v]];
    let vin = src[v];
    if (inst.lattice == 0u) {
        dst[v] = vin;
        return;
    }
    let range = ranges[v];
    var dp = vec3<f32>(0.0);
    // Rows of J - I.
    var j0 = vec3<f32>(0.0);
    var j1 = vec3<f32>(0.0);
    var j2 = vec3<f32>(0.0);
    for (var e = range.x; e < range.x + range.y; e = e + 1u) {
        let en = entries[e];
        let d = displacements[inst.lattice_offset + en.control_point].xyz;
        let g = vec3<f32>(en.gx, en.gy, en.gz);
        dp = dp + en.weight * d;
        j0 = j0 + d.x * g;
        j1 = j1 + d.y * g;
        j2 = j2 + d.z * g;
    }
    let n = vin.normal.xyz;
    let r0 = j0 + vec3<f32>(1.0, 0.0, 0.0);
    let r1 = j1 + vec3<f32>(0.0, 1.0, 0.0);
    let r2 = j2 + vec3<f32>(0.0, 0.0, 1.0);
    let m = cofactor_apply(r0, r1, r2, n);
    dst[v] = Vertex(vec4<f32>(vin.position.xyz + dp, 1.0), vec4<f32>(safe_normalize(m, n), 0.0));
}
