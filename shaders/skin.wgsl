// Skinning: LBS (v' = Σ w_j M_j v) and DQS (Kavan et al. 2008, pivot = heaviest influence,
// first on ties), with the two-phase variant for scaled joints: the stretch S_j of
// M_j = [R_j S_j | t_j] is blended linearly on the rest vertex, then DQS with (R_j, t_j).
// Normals: LBS and the stretch use the cofactor (inverse transpose) of the blended 3x3;
// DQS rotates by the blended rotation.
// CoR (Le & Hodgins 2016, docs/cor.md eqs. 4-6): the DQS rotation R (sign-aligned blend of the
// joints' rotation quaternions, normalised), the translation from the LBS transform of the
// vertex's precomputed centre of rotation c: v' = R S (v - c) + (Σ w_j M_j) c, S the blended
// stretch (identity for rigid palettes); normals by S's cofactor, then R.
// Tangents (xyz, handedness w kept), as `sinew_deform::skin` does: LBS by the blended 3x3,
// renormalised; DQS and CoR by S (two-phase / stretch) then the blended rotation, renormalised.

/// One palette entry: the affine matrix (rows), its rigid part as a dual quaternion (x, y, z, w),
/// and the stretch S_j (rows).
struct Joint {
    m0: vec4<f32>,
    m1: vec4<f32>,
    m2: vec4<f32>,
    real: vec4<f32>,
    dual: vec4<f32>,
    s0: vec4<f32>,
    s1: vec4<f32>,
    s2: vec4<f32>,
}

// A skinned vertex: position, unit normal, tangent (xyz unit, w handedness).
struct Skinned {
    position: vec3<f32>,
    normal: vec3<f32>,
    tangent: vec3<f32>,
}

// (joint index, bitcast weight) pairs, K per vertex.
@group(0) @binding(4) var<storage, read> influences: array<vec2<u32>>;
@group(0) @binding(5) var<storage, read> palette: array<Joint>;
// CoR centres of rotation, one per batch vertex (xyz; w unused).
@group(0) @binding(6) var<storage, read> centres: array<vec4<f32>>;
@group(0) @binding(7) var<uniform> params: Params;

fn lbs(inst: Instance, base: u32, p: vec3<f32>, n: vec3<f32>, t: vec3<f32>) -> Skinned {
    var r0 = vec4<f32>(0.0);
    var r1 = vec4<f32>(0.0);
    var r2 = vec4<f32>(0.0);
    for (var k = 0u; k < inst.influences; k = k + 1u) {
        let inf = influences[base + k];
        let w = bitcast<f32>(inf.y);
        if (w != 0.0) {
            let j = palette[inst.joint_offset + inf.x];
            r0 = r0 + w * j.m0;
            r1 = r1 + w * j.m1;
            r2 = r2 + w * j.m2;
        }
    }
    let ph = vec4<f32>(p, 1.0);
    let q = vec3<f32>(dot(r0, ph), dot(r1, ph), dot(r2, ph));
    let m = cofactor_apply(r0.xyz, r1.xyz, r2.xyz, n);
    let tm = vec3<f32>(dot(r0.xyz, t), dot(r1.xyz, t), dot(r2.xyz, t));
    // A singular blend (e.g. a joint scaled to zero) gives a zero normal, as on the CPU.
    return Skinned(q, safe_normalize(m, vec3<f32>(0.0)), safe_normalize(tm, vec3<f32>(0.0)));
}

fn quat_rotate(d0: vec3<f32>, a0: f32, v: vec3<f32>) -> vec3<f32> {
    return v + 2.0 * cross(d0, cross(d0, v) + a0 * v);
}

fn dqs(inst: Instance, base: u32, p_in: vec3<f32>, n_in: vec3<f32>, t_in: vec3<f32>) -> Skinned {
    // Pivot: heaviest influence, first on ties.
    var pivot = 0u;
    var best = -1.0;
    for (var k = 0u; k < inst.influences; k = k + 1u) {
        let w = bitcast<f32>(influences[base + k].y);
        if (w > best) {
            best = w;
            pivot = k;
        }
    }
    let pivot_real = palette[inst.joint_offset + influences[base + pivot].x].real;

    var b0 = vec4<f32>(0.0);
    var be = vec4<f32>(0.0);
    var s0 = vec3<f32>(0.0);
    var s1 = vec3<f32>(0.0);
    var s2 = vec3<f32>(0.0);
    for (var k = 0u; k < inst.influences; k = k + 1u) {
        let inf = influences[base + k];
        let w = bitcast<f32>(inf.y);
        if (w != 0.0) {
            let j = palette[inst.joint_offset + inf.x];
            let sw = select(w, -w, dot(j.real, pivot_real) < 0.0);
            b0 = b0 + sw * j.real;
            be = be + sw * j.dual;
            if (inst.stretch != 0u) {
                s0 = s0 + w * j.s0.xyz;
                s1 = s1 + w * j.s1.xyz;
                s2 = s2 + w * j.s2.xyz;
            }
        }
    }
    var p = p_in;
    var n = n_in;
    var t = t_in;
    if (inst.stretch != 0u) {
        p = vec3<f32>(dot(s0, p_in), dot(s1, p_in), dot(s2, p_in));
        n = safe_normalize(cofactor_apply(s0, s1, s2, n_in), n_in);
        t = vec3<f32>(dot(s0, t_in), dot(s1, t_in), dot(s2, t_in));
    }
    let len = length(b0);
    let c0 = b0 / len;
    let ce = be / len;
    let d0 = c0.xyz;
    let a0 = c0.w;
    let de = ce.xyz;
    let ae = ce.w;
    let q = quat_rotate(d0, a0, p) + 2.0 * (a0 * de - ae * d0 + cross(d0, de));
    let m = quat_rotate(d0, a0, n);
    let tr = quat_rotate(d0, a0, t);
    return Skinned(q, safe_normalize(m, n), safe_normalize(tr, vec3<f32>(0.0)));
}

fn cor(inst: Instance, base: u32, v: u32, p_in: vec3<f32>, n_in: vec3<f32>, t_in: vec3<f32>) -> Skinned {
    var pivot = 0u;
    var best = -1.0;
    for (var k = 0u; k < inst.influences; k = k + 1u) {
        let w = bitcast<f32>(influences[base + k].y);
        if (w > best) {
            best = w;
            pivot = k;
        }
    }
    let pivot_real = palette[inst.joint_offset + influences[base + pivot].x].real;
    var b0 = vec4<f32>(0.0);
    var r0 = vec4<f32>(0.0);
    var r1 = vec4<f32>(0.0);
    var r2 = vec4<f32>(0.0);
    var s0 = vec3<f32>(0.0);
    var s1 = vec3<f32>(0.0);
    var s2 = vec3<f32>(0.0);
    for (var k = 0u; k < inst.influences; k = k + 1u) {
        let inf = influences[base + k];
        let w = bitcast<f32>(inf.y);
        if (w != 0.0) {
            let j = palette[inst.joint_offset + inf.x];
            b0 = b0 + select(w, -w, dot(j.real, pivot_real) < 0.0) * j.real;
            r0 = r0 + w * j.m0;
            r1 = r1 + w * j.m1;
            r2 = r2 + w * j.m2;
            if (inst.stretch != 0u) {
                s0 = s0 + w * j.s0.xyz;
                s1 = s1 + w * j.s1.xyz;
                s2 = s2 + w * j.s2.xyz;
            }
        }
    }
    let c = centres[v].xyz;
    let ch = vec4<f32>(c, 1.0);
    let lc = vec3<f32>(dot(r0, ch), dot(r1, ch), dot(r2, ch));
    var d = p_in - c;
    var n = n_in;
    var t = t_in;
    if (inst.stretch != 0u) {
        d = vec3<f32>(dot(s0, d), dot(s1, d), dot(s2, d));
        n = safe_normalize(cofactor_apply(s0, s1, s2, n_in), n_in);
        t = vec3<f32>(dot(s0, t_in), dot(s1, t_in), dot(s2, t_in));
    }
    let q = b0 / length(b0);
    let pos = quat_rotate(q.xyz, q.w, d) + lc;
    let m = quat_rotate(q.xyz, q.w, n);
    let tr = quat_rotate(q.xyz, q.w, t);
    return Skinned(pos, safe_normalize(m, n), safe_normalize(tr, vec3<f32>(0.0)));
}

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let v = vertex_index(gid, params);
    if (v >= params.total_vertices) {
        return;
    }
    let inst = instances[vertex_instance[v]];
    if (inst.influences == 0u) {
        pass_through(inst, v);
        return;
    }
    let vin = load_vertex(v);
    let tangents = has_tangents(inst);
    var t_in = vec4<f32>(0.0);
    if (tangents) {
        t_in = load_tangent(v);
    }
    let base = inst.influence_offset + (v - inst.vertex_offset) * inst.influences;
    var out: Skinned;
    if (inst.method == 1u) {
        out = dqs(inst, base, vin.position.xyz, vin.normal.xyz, t_in.xyz);
    } else if (inst.method == 2u) {
        out = cor(inst, base, v, vin.position.xyz, vin.normal.xyz, t_in.xyz);
    } else {
        out = lbs(inst, base, vin.position.xyz, vin.normal.xyz, t_in.xyz);
    }
    store_vertex(v, Vertex(vec4<f32>(out.position, 1.0), vec4<f32>(out.normal, 0.0)));
    if (tangents) {
        store_tangent(v, vec4<f32>(out.tangent, t_in.w));
    }
}
