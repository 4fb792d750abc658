// Morph targets: p' = p + Σ_t w_t Δp_t, n' = normalize(n + Σ_t w_t Δn_t).
// Deltas are stored target-major per instance: delta[morph_offset + t * vertex_count + local].

@group(0) @binding(0) var<storage, read> instances: array<Instance>;
@group(0) @binding(1) var<storage, read> vertex_instance: array<u32>;
@group(0) @binding(2) var<storage, read> src: array<Vertex>;
@group(0) @binding(3) var<storage, read_write> dst: array<Vertex>;
@group(0) @binding(4) var<storage, read> deltas: array<Vertex>;
@group(0) @binding(5) var<storage, read> morph_weights: array<f32>;
@group(0) @binding(6) var<uniform> params: Params;

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let v = vertex_index(gid, params);
    if (v >= params.total_vertices) {
        return;
    }
    let inst = instances[vertex_instance[v]];
    let vin = src[v];
    if (inst.morph_count == 0u) {
        dst[v] = vin;
        return;
    }
    let local = v - inst.vertex_offset;
    var p = vin.position.xyz;
    var n = vin.normal.xyz;
    for (var t = 0u; t < inst.morph_count; t = t + 1u) {
        let w = morph_weights[inst.weight_offset + t];
        if (w != 0.0) {
            let d = deltas[inst.morph_offset + t * inst.vertex_count + local];
            p = p + w * d.position.xyz;
            n = n + w * d.normal.xyz;
        }
    }
    dst[v] = Vertex(vec4<f32>(p, 1.0), vec4<f32>(safe_normalize(n, vin.normal.xyz), 0.0));
}
