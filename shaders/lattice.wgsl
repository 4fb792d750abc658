// Lattice (free-form deformation), the rule of `sinew_deform::lattice` on the GPU.
//
// Each lattice vertex has box coordinates `coords[v]` (xyz, w = 1 inside, 0 outside): either
// uploaded from a CPU `LatticeBinding`, or computed here from this dispatch's input when the
// instance's `bind` flag is set (bind once on the first frame, or every frame), with the same
// rule: s = placement⁻¹ · p, inside when every s lies in [−tolerance, 1 + tolerance], then
// clamped into [0, 1]³. Outside vertices are copied unchanged. Inside vertices get
// p' = p + Σ_ijk B_i(s) B_j(t) B_k(u) d_ijk with the lattice's basis (Bernstein of degree
// res − 1, or the uniform cubic B-spline stencil with indices clamped at the borders), and
// normals n' ∝ J⁻ᵀ n with J = I + [∂d/∂s ∂d/∂t ∂d/∂u] · placement⁻¹ (the analytic basis
// derivatives), as the CPU kernel does; tangents t' ∝ J t (falling back to t), their handedness
// w flipped where det J < 0 (the deformation inverts orientation).

// Per instance: rows of the inverse placement (box coordinates = rows · (p, 1)), the
// resolution (x, y, z) and basis (w: 0 = Bernstein, 1 = B-spline), whether this dispatch binds.
struct Lattice {
    inv0: vec4<f32>,
    inv1: vec4<f32>,
    inv2: vec4<f32>,
    res: vec4<u32>,
    bind: u32,
    tolerance: f32,
    _pad0: u32,
    _pad1: u32,
}

// Most Bernstein control points per axis (sinew_gpu::MAX_GPU_BERNSTEIN).
const MAX_AXIS: u32 = 32u;

// One axis of the separable basis: control point offsets (index × axis stride), weights and
// their derivatives with respect to the box coordinate.
struct Axis {
    count: u32,
    idx: array<u32, 32>,
    w: array<f32, 32>,
    dw: array<f32, 32>,
}

@group(0) @binding(4) var<storage, read> lattices: array<Lattice>;
@group(0) @binding(5) var<storage, read_write> coords: array<vec4<f32>>;
@group(0) @binding(6) var<storage, read> displacements: array<vec4<f32>>;
@group(0) @binding(7) var<uniform> params: Params;

// Bernstein basis of degree n − 1 at s and its derivative, d/ds B_i^l = l (B_{i−1}^{l−1} − B_i^{l−1}).
fn bernstein_axis(s: f32, n: u32, stride: u32) -> Axis {
    var a: Axis;
    a.count = n;
    let deg = n - 1u;
    let r = 1.0 - s;
    // b = basis of degree deg − 1 (triangle recurrence, in place from the top).
    var b: array<f32, 32>;
    b[0] = 1.0;
    for (var d = 1u; d < deg; d = d + 1u) {
        b[d] = s * b[d - 1u];
        for (var i = d - 1u; i >= 1u; i = i - 1u) {
            b[i] = r * b[i] + s * b[i - 1u];
        }
        b[0] = r * b[0];
    }
    for (var i = 0u; i < n; i = i + 1u) {
        var lower = 0.0;
        if (i > 0u) {
            lower = b[i - 1u];
        }
        var upper = 0.0;
        if (i < deg) {
            upper = b[i];
        }
        a.dw[i] = f32(deg) * (lower - upper);
        a.w[i] = r * upper + s * lower;
        a.idx[i] = i * stride;
    }
    return a;
}

// Uniform cubic B-spline stencil: cell of s, 4 weights, indices clamped to [0, n − 1].
fn bspline_axis(s: f32, n: u32, stride: u32) -> Axis {
    var a: Axis;
    a.count = 4u;
    let u = s * f32(n - 1u);
    let cell = min(u32(floor(u)), n - 2u);
    let t = u - f32(cell);
    let t2 = t * t;
    let t3 = t2 * t;
    let it = 1.0 - t;
    let scale = f32(n - 1u);
    a.w[0] = it * it * it / 6.0;
    a.w[1] = (3.0 * t3 - 6.0 * t2 + 4.0) / 6.0;
    a.w[2] = (-3.0 * t3 + 3.0 * t2 + 3.0 * t + 1.0) / 6.0;
    a.w[3] = t3 / 6.0;
    a.dw[0] = -0.5 * it * it * scale;
    a.dw[1] = (1.5 * t2 - 2.0 * t) * scale;
    a.dw[2] = (-1.5 * t2 + t + 0.5) * scale;
    a.dw[3] = 0.5 * t2 * scale;
    for (var c = 0u; c < 4u; c = c + 1u) {
        let raw = select(cell + c - 1u, 0u, cell + c == 0u);
        a.idx[c] = min(raw, n - 1u) * stride;
    }
    return a;
}

fn axis(lat: Lattice, s: f32, dim: u32, stride: u32) -> Axis {
    if (lat.res.w == 1u) {
        return bspline_axis(s, lat.res[dim], stride);
    }
    return bernstein_axis(s, lat.res[dim], stride);
}

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let v = vertex_index(gid, params);
    if (v >= params.total_vertices) {
        return;
    }
    let ii = vertex_instance[v];
    let inst = instances[ii];
    if (inst.lattice == 0u) {
        pass_through(inst, v);
        return;
    }
    let vin = load_vertex(v);
    let lat = lattices[ii];
    var c = coords[v];
    if (lat.bind == 1u) {
        let p = vec4<f32>(vin.position.xyz, 1.0);
        let s = vec3<f32>(dot(lat.inv0, p), dot(lat.inv1, p), dot(lat.inv2, p));
        let tol = lat.tolerance;
        let inside = all(s >= vec3<f32>(-tol)) && all(s <= vec3<f32>(1.0 + tol));
        c = select(vec4<f32>(s, 0.0), vec4<f32>(clamp(s, vec3<f32>(0.0), vec3<f32>(1.0)), 1.0), inside);
        coords[v] = c;
    }
    if (c.w == 0.0) {
        pass_through(inst, v);
        return;
    }
    let ax = axis(lat, c.x, 0u, 1u);
    let ay = axis(lat, c.y, 1u, lat.res.x);
    let az = axis(lat, c.z, 2u, lat.res.x * lat.res.y);
    // Displacement and its derivatives along the three box axes.
    var dp = vec3<f32>(0.0);
    var gx = vec3<f32>(0.0);
    var gy = vec3<f32>(0.0);
    var gz = vec3<f32>(0.0);
    for (var a = 0u; a < ax.count; a = a + 1u) {
        var f = vec3<f32>(0.0);
        var fy = vec3<f32>(0.0);
        var fz = vec3<f32>(0.0);
        for (var b = 0u; b < ay.count; b = b + 1u) {
            var e = vec3<f32>(0.0);
            var ez = vec3<f32>(0.0);
            let base = inst.lattice_offset + ax.idx[a] + ay.idx[b];
            for (var k = 0u; k < az.count; k = k + 1u) {
                let d = displacements[base + az.idx[k]].xyz;
                e = e + d * az.w[k];
                ez = ez + d * az.dw[k];
            }
            f = f + e * ay.w[b];
            fy = fy + e * ay.dw[b];
            fz = fz + ez * ay.w[b];
        }
        dp = dp + f * ax.w[a];
        gx = gx + f * ax.dw[a];
        gy = gy + fy * ax.w[a];
        gz = gz + fz * ax.w[a];
    }
    // Rows of J = I + G · L⁻¹, G = [gx gy gz], L⁻¹ rows = inv0..2.xyz.
    let l0 = lat.inv0.xyz;
    let l1 = lat.inv1.xyz;
    let l2 = lat.inv2.xyz;
    let r0 = vec3<f32>(1.0, 0.0, 0.0) + gx.x * l0 + gy.x * l1 + gz.x * l2;
    let r1 = vec3<f32>(0.0, 1.0, 0.0) + gx.y * l0 + gy.y * l1 + gz.y * l2;
    let r2 = vec3<f32>(0.0, 0.0, 1.0) + gx.z * l0 + gy.z * l1 + gz.z * l2;
    let n = vin.normal.xyz;
    let m = cofactor_apply(r0, r1, r2, n);
    store_vertex(v, Vertex(vec4<f32>(vin.position.xyz + dp, 1.0), vec4<f32>(safe_normalize(m, n), 0.0)));
    if (has_tangents(inst)) {
        let t = load_tangent(v);
        let det = dot(r0, cross(r1, r2));
        let tj = vec3<f32>(dot(r0, t.xyz), dot(r1, t.xyz), dot(r2, t.xyz));
        store_tangent(v, vec4<f32>(safe_normalize(tj, t.xyz), select(t.w, -t.w, det < 0.0)));
    }
}
