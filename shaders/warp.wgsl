// 2D moving-least-squares warp (Schaefer, McPhail & Warren 2006), the rule of
// `sinew_deform::warp::MlsWarp` and `sinew_character::WarpStage` on the GPU.
//
// Each warped vertex has a bound point v (`bound[v]`, xy): the stage's input xy at the first
// dispatch after (re)binding, as the CPU stage binds to its first input. Every dispatch maps v
// for the instance's handles p_i → q_i (rest, targets) and writes (f(v), z of this input);
// normals and tangents pass through. With d2_min the smallest |p_i − v|², the weights are
// w_i = (d2_min / |p_i − v|²)^α (the paper's 1/|p_i − v|^2α scaled so they lie in (0, 1]),
// p* = Σ w_i p_i / Σ w, q* = Σ w_i q_i / Σ w, p̂_i = p_i − p*, q̂_i = q_i − q*, and
// f⃗(v) = Σ_i q̂_i [[a_i, b_i], [−b_i, a_i]] (row vector times matrix) with
// - affine: a_i = w_i (v − p*) M⁻¹ p̂_iᵀ, b_i = 0, M = Σ w_j p̂_jᵀ p̂_j; f = f⃗ + q*;
// - similarity: a_i = w_i p̂_i·(v − p*) / μ_s, b_i = w_i p̂_i × (v − p*) / μ_s,
//   μ_s = Σ w_j |p̂_j|²; f = f⃗ + q*;
// - rigid: a_i, b_i as similarity with Σ w in place of μ_s; f = |v − p*| f⃗/|f⃗| + q*
//   (q* where f⃗ = 0).
// A point exactly on a rest handle maps to that handle's target. Coordinates are taken
// relative to v (d_i = p_i − v) so nothing cancels at the sprite's scale.

// Per instance: its handles in `rest_handles`/`targets`, method (0 affine, 1 similarity,
// 2 rigid), α, and whether this dispatch binds.
struct Warp {
    handle_offset: u32,
    handle_count: u32,
    method: u32,
    alpha: f32,
    bind: u32,
    _pad0: u32,
    _pad1: u32,
    _pad2: u32,
}

@group(0) @binding(4) var<storage, read> warps: array<Warp>;
@group(0) @binding(5) var<storage, read> rest_handles: array<vec2<f32>>;
@group(0) @binding(6) var<storage, read> targets: array<vec2<f32>>;
@group(0) @binding(7) var<storage, read_write> bound: array<vec2<f32>>;
@group(0) @binding(8) var<uniform> params: Params;

fn weight(ratio: f32, alpha: f32) -> f32 {
    if (alpha == 1.0) {
        return ratio;
    }
    return pow(ratio, alpha);
}

fn mls(wp: Warp, v: vec2<f32>) -> vec2<f32> {
    let h0 = wp.handle_offset;
    let nh = wp.handle_count;
    var d2_min = 3.0e38;
    var nearest = 0u;
    for (var i = 0u; i < nh; i = i + 1u) {
        let p = rest_handles[h0 + i];
        if (all(p == v)) {
            return targets[h0 + i];
        }
        let d = p - v;
        let d2 = dot(d, d);
        if (d2 < d2_min) {
            d2_min = d2;
            nearest = i;
        }
    }
    if (d2_min <= 0.0) {
        // Closer to a handle than f32 squares resolve: the warp's limit there is its target.
        return targets[h0 + nearest];
    }
    // Weights, Σw, p* − v and Σ w q.
    var sw = 0.0;
    var e = vec2<f32>(0.0);
    var wq = vec2<f32>(0.0);
    for (var i = 0u; i < nh; i = i + 1u) {
        let d = rest_handles[h0 + i] - v;
        let w = weight(d2_min / dot(d, d), wp.alpha);
        sw = sw + w;
        e = e + w * d;
        wq = wq + w * targets[h0 + i];
    }
    e = e / sw;
    let q_star = wq / sw;
    let dv = -e; // v − p*
    var f = vec2<f32>(0.0);
    if (wp.method == 0u) {
        var m00 = 0.0;
        var m01 = 0.0;
        var m11 = 0.0;
        for (var i = 0u; i < nh; i = i + 1u) {
            let d = rest_handles[h0 + i] - v;
            let w = weight(d2_min / dot(d, d), wp.alpha);
            let ph = d - e;
            m00 = m00 + w * ph.x * ph.x;
            m01 = m01 + w * ph.x * ph.y;
            m11 = m11 + w * ph.y * ph.y;
        }
        let det = m00 * m11 - m01 * m01;
        let r = vec2<f32>(dv.x * m11 - dv.y * m01, -dv.x * m01 + dv.y * m00) / det;
        for (var i = 0u; i < nh; i = i + 1u) {
            let d = rest_handles[h0 + i] - v;
            let w = weight(d2_min / dot(d, d), wp.alpha);
            let a = w * dot(r, d - e);
            f = f + (targets[h0 + i] - q_star) * a;
        }
        return f + q_star;
    }
    var scale = 1.0 / sw;
    if (wp.method == 1u) {
        var mu = 0.0;
        for (var i = 0u; i < nh; i = i + 1u) {
            let d = rest_handles[h0 + i] - v;
            let w = weight(d2_min / dot(d, d), wp.alpha);
            let ph = d - e;
            mu = mu + w * dot(ph, ph);
        }
        scale = 1.0 / mu;
    }
    for (var i = 0u; i < nh; i = i + 1u) {
        let d = rest_handles[h0 + i] - v;
        let w = weight(d2_min / dot(d, d), wp.alpha);
        let ph = d - e;
        let a = w * dot(ph, dv) * scale;
        let b = w * (ph.x * dv.y - ph.y * dv.x) * scale;
        let h = targets[h0 + i] - q_star;
        f = f + vec2<f32>(h.x * a - h.y * b, h.x * b + h.y * a);
    }
    if (wp.method == 1u) {
        return f + q_star;
    }
    let l2 = dot(f, f);
    if (l2 > 1e-30) {
        return f * (length(dv) * inverseSqrt(l2)) + q_star;
    }
    return q_star;
}

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let v = vertex_index(gid, params);
    if (v >= params.total_vertices) {
        return;
    }
    let ii = vertex_instance[v];
    let inst = instances[ii];
    if (inst.warp == 0u) {
        pass_through(inst, v);
        return;
    }
    let wp = warps[ii];
    let vin = load_vertex(v);
    var xy = bound[v];
    if (wp.bind == 1u) {
        xy = vin.position.xy;
        bound[v] = xy;
    }
    let q = mls(wp, xy);
    store_vertex(v, Vertex(vec4<f32>(q, vin.position.z, 1.0), vin.normal));
    if (has_tangents(inst)) {
        store_tangent(v, load_tangent(v));
    }
}
