// Morph targets: p' = p + Σ_t w_t Δp_t, n' = normalize(n + Σ_t w_t Δn_t), and for meshes with
// tangent deltas t' = normalize(t + Σ_t w_t Δt_t) (falling back to t; handedness w kept), as
// `sinew_deform::morph` does.
// Deltas are stored target-major per instance: delta[morph_offset + t * vertex_count + local]
// (tangent deltas at the same index of their own buffer).

@group(0) @binding(4) var<storage, read> deltas: array<Vertex>;
@group(0) @binding(5) var<storage, read> morph_weights: array<f32>;
@group(0) @binding(6) var<storage, read> tangent_deltas: array<vec4<f32>>;
@group(0) @binding(7) var<uniform> params: Params;

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let v = vertex_index(gid, params);
    if (v >= params.total_vertices) {
        return;
    }
    let inst = instances[vertex_instance[v]];
    if (inst.morph_count == 0u) {
        pass_through(inst, v);
        return;
    }
    let vin = load_vertex(v);
    let local = v - inst.vertex_offset;
    var p = vin.position.xyz;
    var n = vin.normal.xyz;
    let tangent_deltas_on = (inst.tangents & 3u) == 3u;
    var t_in = vec4<f32>(0.0);
    if (has_tangents(inst)) {
        t_in = load_tangent(v);
    }
    var t = t_in.xyz;
    var any_t = false;
    for (var k = 0u; k < inst.morph_count; k = k + 1u) {
        let w = morph_weights[inst.weight_offset + k];
        if (w != 0.0) {
            let i = inst.morph_offset + k * inst.vertex_count + local;
            let d = deltas[i];
            p = p + w * d.position.xyz;
            n = n + w * d.normal.xyz;
            if (tangent_deltas_on) {
                t = t + w * tangent_deltas[i].xyz;
                any_t = true;
            }
        }
    }
    store_vertex(v, Vertex(vec4<f32>(p, 1.0), vec4<f32>(safe_normalize(n, vin.normal.xyz), 0.0)));
    if (has_tangents(inst)) {
        if (any_t) {
            t = safe_normalize(t, t_in.xyz);
        }
        store_tangent(v, vec4<f32>(t, t_in.w));
    }
}
