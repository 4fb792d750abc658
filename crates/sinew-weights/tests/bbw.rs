//! Bounded biharmonic weights: properties, the QP solution against a dense f64 projected
//! gradient method written here, and the active set solver against clarabel (agreement, KKT
//! conditions, fallback, determinism, bad input).

#![allow(clippy::needless_range_loop)] // index loops mirror the reference formulas

use glam::{DVec3, Vec2};
use sinew_weights::bbw::{BbwSolver, BoxQpSolution, biharmonic_matrix, box_qp_columns};
use sinew_weights::domain2d::Domain2;
use sinew_weights::sparse::CsrMatrix;
use sinew_weights::{BbwMode, BbwOptions, Handle2, bbw};

fn check_properties(w: &sinew_weights::WeightMatrix, handles: &[Vec<u32>]) {
    assert!(
        w.max_partition_error() <= 1e-6,
        "partition {}",
        w.max_partition_error()
    );
    assert!(w.values.iter().all(|&x| (0.0..=1.0).contains(&x)), "bounds");
    for (j, h) in handles.iter().enumerate() {
        for &v in h {
            for k in 0..handles.len() {
                let expect = if k == j { 1.0 } else { 0.0 };
                assert_eq!(
                    w.get(v as usize, k),
                    expect,
                    "handle {j} vertex {v} column {k}"
                );
            }
        }
    }
}

/// Dense reference: minimise ½ xᵀ Q x + qᵀ x over the box [0,1]ⁿ by projected gradient with
/// step 1/λ_max (power iteration), many iterations, plain f64 loops.
fn dense_box_qp(qd: &[Vec<f64>], q: &[f64]) -> Vec<f64> {
    let n = q.len();
    let mut v = vec![1.0; n];
    let mut lmax = 1.0;
    for _ in 0..200 {
        let mut nv = vec![0.0; n];
        for i in 0..n {
            for j in 0..n {
                nv[i] += qd[i][j] * v[j];
            }
        }
        lmax = nv.iter().map(|x| x * x).sum::<f64>().sqrt();
        v = nv.iter().map(|x| x / lmax).collect();
    }
    let step = 1.0 / lmax;
    // Accelerated projected gradient (FISTA).
    let mut x = vec![0.5; n];
    let mut y = x.clone();
    let mut tk = 1.0f64;
    for _ in 0..100_000 {
        let mut g = q.to_vec();
        for i in 0..n {
            for j in 0..n {
                g[i] += qd[i][j] * y[j];
            }
        }
        let xn: Vec<f64> = (0..n)
            .map(|i| (y[i] - step * g[i]).clamp(0.0, 1.0))
            .collect();
        let tn = (1.0 + (1.0 + 4.0 * tk * tk).sqrt()) / 2.0;
        for i in 0..n {
            y[i] = xn[i] + (tk - 1.0) / tn * (xn[i] - x[i]);
        }
        x = xn;
        tk = tn;
    }
    x
}

fn small_domain() -> Domain2 {
    let outline = [
        Vec2::new(0.0, 0.0),
        Vec2::new(3.0, 0.0),
        Vec2::new(3.0, 1.0),
        Vec2::new(0.0, 1.0),
    ];
    let handles = [
        Handle2::Point(Vec2::new(0.5, 0.5)),
        Handle2::Point(Vec2::new(2.5, 0.5)),
        Handle2::Point(Vec2::new(1.5, 0.8)),
    ];
    Domain2::from_polygon(&outline, &handles, 0.08).expect("domain")
}

#[test]
fn per_handle_matches_dense_projected_gradient() {
    let d = small_domain();
    let p = d.positions3();
    let n = p.len();
    assert!(n > 20 && n < 200, "{n} vertices");
    let w = bbw(&p, &d.triangles, &d.handle_vertices, &BbwOptions::default()).expect("bbw");
    check_properties(&w, &d.handle_vertices);
    // Reference per handle, before renormalisation.
    let q = biharmonic_matrix(&p, &d.triangles);
    let mut owner = vec![usize::MAX; n];
    for (j, h) in d.handle_vertices.iter().enumerate() {
        for &v in h {
            owner[v as usize] = j;
        }
    }
    let free: Vec<usize> = (0..n).filter(|&v| owner[v] == usize::MAX).collect();
    let qd: Vec<Vec<f64>> = free
        .iter()
        .map(|&i| free.iter().map(|&j| q.get(i, j)).collect())
        .collect();
    let mut reference = vec![vec![0.0; n]; d.handle_vertices.len()];
    for j in 0..d.handle_vertices.len() {
        let lin: Vec<f64> = free
            .iter()
            .map(|&i| (0..n).filter(|&c| owner[c] == j).map(|c| q.get(i, c)).sum())
            .collect();
        let x = dense_box_qp(&qd, &lin);
        for (k, &v) in free.iter().enumerate() {
            reference[j][v] = x[k];
        }
        for &v in &d.handle_vertices[j] {
            reference[j][v as usize] = 1.0;
        }
    }
    let mut worst = (0.0f64, 0, 0);
    for v in 0..n {
        let s: f64 = (0..reference.len()).map(|j| reference[j][v]).sum();
        for j in 0..reference.len() {
            let e = (reference[j][v] / s - w.get(v, j)).abs();
            if e > worst.0 {
                worst = (e, v, j);
            }
        }
    }
    let worst = worst.0;
    assert!(
        worst < 1e-4,
        "max difference vs dense projected gradient: {worst}"
    );
}

/// Dense reference of the coupled problem: projected gradient onto the probability simplex
/// per vertex (sort-based Euclidean projection).
fn project_simplex(y: &mut [f64]) {
    let mut u = y.to_vec();
    u.sort_by(|a, b| b.total_cmp(a));
    let mut css = 0.0;
    let mut theta = 0.0;
    for (i, ui) in u.iter().enumerate() {
        css += ui;
        let t = (css - 1.0) / (i + 1) as f64;
        if ui - t > 0.0 {
            theta = t;
        }
    }
    y.iter_mut().for_each(|x| *x = (*x - theta).max(0.0));
}

#[test]
fn coupled_matches_dense_simplex_projection() {
    let d = small_domain();
    let p = d.positions3();
    let n = p.len();
    let m = d.handle_vertices.len();
    let opts = BbwOptions {
        mode: BbwMode::Coupled,
        ..Default::default()
    };
    let w = bbw(&p, &d.triangles, &d.handle_vertices, &opts).expect("bbw coupled");
    check_properties(&w, &d.handle_vertices);
    let q = biharmonic_matrix(&p, &d.triangles);
    let mut owner = vec![usize::MAX; n];
    for (j, h) in d.handle_vertices.iter().enumerate() {
        for &v in h {
            owner[v as usize] = j;
        }
    }
    let qd: Vec<Vec<f64>> = (0..n)
        .map(|i| (0..n).map(|j| q.get(i, j)).collect())
        .collect();
    let mut x: Vec<Vec<f64>> = (0..n)
        .map(|v| {
            if owner[v] == usize::MAX {
                vec![1.0 / m as f64; m]
            } else {
                (0..m)
                    .map(|j| if j == owner[v] { 1.0 } else { 0.0 })
                    .collect()
            }
        })
        .collect();
    let lmax = (0..n)
        .map(|i| qd[i].iter().map(|v| v.abs()).sum::<f64>())
        .fold(0.0, f64::max);
    let step = 1.0 / lmax;
    for _ in 0..100_000 {
        let mut g = vec![vec![0.0; m]; n];
        for i in 0..n {
            if owner[i] != usize::MAX {
                continue;
            }
            for k in 0..n {
                if qd[i][k] != 0.0 {
                    for j in 0..m {
                        g[i][j] += qd[i][k] * x[k][j];
                    }
                }
            }
        }
        for i in 0..n {
            if owner[i] == usize::MAX {
                for j in 0..m {
                    x[i][j] -= step * g[i][j];
                }
                project_simplex(&mut x[i]);
            }
        }
    }
    let mut worst = 0.0f64;
    for v in 0..n {
        for j in 0..m {
            worst = worst.max((x[v][j] - w.get(v, j)).abs());
        }
    }
    assert!(
        worst < 1e-4,
        "max difference vs dense simplex-projected gradient: {worst}"
    );
}

#[test]
fn bone_handles_and_alpha_mask() {
    // A 64×32 mask: opaque rectangle with a transparent notch.
    let (wdt, hgt) = (64usize, 32usize);
    let mut alpha = vec![0u8; wdt * hgt];
    for y in 2..30 {
        for x in 2..62 {
            if !(28..36).contains(&x) || y > 12 {
                alpha[y * wdt + x] = 255;
            }
        }
    }
    let handles = [
        Handle2::Bone(Vec2::new(8.0, 20.0), Vec2::new(24.0, 20.0)),
        Handle2::Bone(Vec2::new(40.0, 20.0), Vec2::new(56.0, 20.0)),
    ];
    let d = Domain2::from_alpha_mask(&alpha, wdt, hgt, 128, 2.0, &handles).expect("mask domain");
    assert!(
        d.handle_vertices.iter().all(|h| h.len() >= 8),
        "bone samples"
    );
    let w = bbw(
        &d.positions3(),
        &d.triangles,
        &d.handle_vertices,
        &BbwOptions::default(),
    )
    .expect("bbw");
    check_properties(&w, &d.handle_vertices);
    // Left of the notch belongs mostly to the left bone, right to the right bone.
    for (v, p) in d.positions.iter().enumerate() {
        if p.x < 16.0 {
            assert!(w.get(v, 0) > 0.5, "vertex at {p}: {:?}", w.row(v));
        }
        if p.x > 48.0 {
            assert!(w.get(v, 1) > 0.5, "vertex at {p}: {:?}", w.row(v));
        }
    }
    // A handle on a transparent pixel is an error naming it.
    let bad = [Handle2::Point(Vec2::new(30.0, 5.0))];
    let e = Domain2::from_alpha_mask(&alpha, wdt, hgt, 128, 2.0, &bad).unwrap_err();
    assert!(e.to_string().contains("handle 0"), "{e}");
}

#[test]
fn surface_mesh_and_errors() {
    // 3D surface: a bent strip of quads (z varies), handles at both ends.
    let (nx, ny) = (12usize, 3usize);
    let mut p = Vec::new();
    for j in 0..ny {
        for i in 0..nx {
            let x = i as f64 * 0.3;
            p.push(DVec3::new(x, j as f64 * 0.3, (x * 0.8).sin()));
        }
    }
    let mut t = Vec::new();
    for j in 0..ny - 1 {
        for i in 0..nx - 1 {
            let a = (j * nx + i) as u32;
            t.push([a, a + 1, a + nx as u32]);
            t.push([a + 1, a + nx as u32 + 1, a + nx as u32]);
        }
    }
    let handles = vec![
        vec![0, nx as u32, 2 * nx as u32],
        vec![nx as u32 - 1, 2 * nx as u32 - 1, 3 * nx as u32 - 1],
    ];
    for mode in [BbwMode::PerHandle, BbwMode::Coupled] {
        let w = bbw(
            &p,
            &t,
            &handles,
            &BbwOptions {
                mode,
                ..Default::default()
            },
        )
        .expect("bbw surface");
        check_properties(&w, &handles);
        // Monotone along the strip for the first handle (shape-aware 1D-like falloff).
        for i in 1..nx {
            assert!(w.get(nx + i, 0) <= w.get(nx + i - 1, 0) + 1e-6);
        }
    }
    let e = bbw(&p, &t, &[vec![0], vec![0]], &BbwOptions::default()).unwrap_err();
    assert!(e.to_string().contains("handle 1"), "{e}");
    let e = bbw(&p, &t, &[vec![], vec![1]], &BbwOptions::default()).unwrap_err();
    assert!(e.to_string().contains("handle 0"), "{e}");
    // A second component without a handle.
    let mut p2 = p.clone();
    p2.extend([
        DVec3::new(10.0, 0.0, 0.0),
        DVec3::new(11.0, 0.0, 0.0),
        DVec3::new(10.0, 1.0, 0.0),
    ]);
    let mut t2 = t.clone();
    let b = p.len() as u32;
    t2.push([b, b + 1, b + 2]);
    let e = bbw(&p2, &t2, &handles, &BbwOptions::default()).unwrap_err();
    assert!(e.to_string().contains("no handle"), "{e}");
}

#[test]
fn polygon_errors() {
    let bow = [
        Vec2::new(0.0, 0.0),
        Vec2::new(1.0, 1.0),
        Vec2::new(1.0, 0.0),
        Vec2::new(0.0, 1.0),
    ];
    let e = Domain2::from_polygon(&bow, &[], 0.01).unwrap_err();
    assert!(e.to_string().contains("self-intersecting"), "{e}");
    let sq = [
        Vec2::new(0.0, 0.0),
        Vec2::new(1.0, 0.0),
        Vec2::new(1.0, 1.0),
        Vec2::new(0.0, 1.0),
    ];
    let e = Domain2::from_polygon(&sq, &[Handle2::Point(Vec2::new(2.0, 0.5))], 0.01).unwrap_err();
    assert!(e.to_string().contains("outside"), "{e}");
    let e = Domain2::from_polygon(&sq[..2], &[], 0.01).unwrap_err();
    assert!(e.to_string().contains("degenerate"), "{e}");
}

/// The per-handle QPs of `bbw` written out: `Q_ff` and the linear terms `Q_fc c_j`.
fn per_handle_qps(p: &[DVec3], t: &[[u32; 3]], handles: &[Vec<u32>]) -> (CsrMatrix, Vec<Vec<f64>>) {
    let n = p.len();
    let q = biharmonic_matrix(p, t);
    let mut owner = vec![usize::MAX; n];
    for (j, h) in handles.iter().enumerate() {
        for &v in h {
            owner[v as usize] = j;
        }
    }
    let free: Vec<usize> = (0..n).filter(|&v| owner[v] == usize::MAX).collect();
    let mut map = vec![usize::MAX; n];
    for (k, &v) in free.iter().enumerate() {
        map[v] = k;
    }
    let qff = q.select(&map, free.len(), &map, free.len());
    let lin = (0..handles.len())
        .map(|j| {
            free.iter()
                .map(|&i| {
                    let (cols, vals) = q.row(i);
                    cols.iter()
                        .zip(vals)
                        .filter(|&(&c, _)| owner[c] == j)
                        .map(|(_, &v)| v)
                        .sum()
                })
                .collect()
        })
        .collect();
    (qff, lin)
}

/// KKT conditions of `min ½xᵀQx + bᵀx`, `0 ≤ x ≤ 1`: bounds, `(Qx + b)_i = 0` where
/// `0 < x_i < 1`, `≥ 0` where `x_i = 0`, `≤ 0` where `x_i = 1`, each within `rel` times the
/// row's scale `Σ_k |Q_ik| + |b_i|`. Returns the worst violation relative to the scale.
fn kkt_violation(q: &CsrMatrix, b: &[f64], x: &[f64]) -> f64 {
    let mut qx = vec![0.0; x.len()];
    q.mul_vec(x, &mut qx);
    let mut worst = 0.0f64;
    for i in 0..x.len() {
        assert!((0.0..=1.0).contains(&x[i]), "x[{i}] = {}", x[i]);
        let (_, vals) = q.row(i);
        let scale = vals.iter().map(|v| v.abs()).sum::<f64>() + b[i].abs();
        let r = (qx[i] + b[i]) / scale;
        let v = if x[i] == 0.0 {
            (-r).max(0.0)
        } else if x[i] == 1.0 {
            r.max(0.0)
        } else {
            r.abs()
        };
        worst = worst.max(v);
    }
    worst
}

fn max_abs_diff(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

/// A wavy 3D height-field surface (`nx × ny` vertices) with three single-vertex handles and a
/// bone handle along part of one row.
fn wavy_surface() -> (Vec<DVec3>, Vec<[u32; 3]>, Vec<Vec<u32>>) {
    let (nx, ny) = (18usize, 14usize);
    let mut p = Vec::new();
    for j in 0..ny {
        for i in 0..nx {
            let (x, y) = (i as f64 * 0.25, j as f64 * 0.25);
            p.push(DVec3::new(x, y, 0.4 * (1.3 * x).sin() * (0.9 * y).cos()));
        }
    }
    let mut t = Vec::new();
    for j in 0..ny - 1 {
        for i in 0..nx - 1 {
            let a = (j * nx + i) as u32;
            let (b, c, d) = (a + 1, a + nx as u32, a + nx as u32 + 1);
            if (i + j) % 2 == 0 {
                t.extend([[a, b, d], [a, d, c]]);
            } else {
                t.extend([[a, b, c], [b, d, c]]);
            }
        }
    }
    let v = |i: usize, j: usize| (j * nx + i) as u32;
    let handles = vec![
        vec![v(2, 2)],
        vec![v(15, 3)],
        vec![v(8, 11)],
        (4..10).map(|i| v(i, 6)).collect(),
    ];
    (p, t, handles)
}

/// clarabel with a tight tolerance. These QPs are nearly degenerate (large regions where both
/// a weight and its multiplier are almost 0), so the objective is very flat there: at the
/// default tolerance (1e-10) clarabel's weights are only within about 2e-5 of the optimum,
/// at 1e-13 within about 5e-7 (and they approach the active set solution as it tightens).
fn tight_interior_point() -> BbwOptions {
    BbwOptions {
        solver: BbwSolver::InteriorPoint,
        tolerance: 1e-13,
        max_iterations: 500,
        ..Default::default()
    }
}

fn objective(q: &CsrMatrix, b: &[f64], x: &[f64]) -> f64 {
    let mut qx = vec![0.0; x.len()];
    q.mul_vec(x, &mut qx);
    (0..x.len()).map(|i| x[i] * (0.5 * qx[i] + b[i])).sum()
}

/// Solves the per-handle QPs with both solvers; checks that the active set method converged
/// itself (no fallback), satisfies the KKT conditions, is at least as good as clarabel's
/// solution and agrees with it.
fn compare_solvers(p: &[DVec3], t: &[[u32; 3]], handles: &[Vec<u32>]) -> Vec<BoxQpSolution> {
    let (q, lin) = per_handle_qps(p, t, handles);
    let active = box_qp_columns(&q, &lin, &BbwOptions::default()).expect("active set");
    let interior = box_qp_columns(&q, &lin, &tight_interior_point()).expect("interior point");
    let mut some_active = false;
    for (j, (a, i)) in active.iter().zip(&interior).enumerate() {
        assert_eq!(a.solver, BbwSolver::ActiveSet, "handle {j} fell back");
        assert_eq!(i.solver, BbwSolver::InteriorPoint);
        let kkt = kkt_violation(&q, &lin[j], &a.x);
        assert!(kkt <= 1e-8, "handle {j}: KKT violation {kkt:e}");
        let (fa, fi) = (objective(&q, &lin[j], &a.x), objective(&q, &lin[j], &i.x));
        assert!(
            fa <= fi + 1e-12 * fi.abs().max(1.0),
            "handle {j}: objective {fa} vs clarabel {fi}"
        );
        let d = max_abs_diff(&a.x, &i.x);
        assert!(
            d <= 1e-6,
            "handle {j}: active set vs interior point differ by {d:e}"
        );
        some_active |= a.x.iter().any(|&v| v == 0.0 || v == 1.0);
    }
    assert!(some_active, "the bounds should be active somewhere");
    // bbw's weights (after renormalisation) agree too.
    let wa = bbw(p, t, handles, &BbwOptions::default()).expect("bbw active set");
    let wi = bbw(p, t, handles, &tight_interior_point()).expect("bbw interior point");
    check_properties(&wa, handles);
    check_properties(&wi, handles);
    let d = max_abs_diff(&wa.values, &wi.values);
    assert!(d <= 1e-6, "bbw weights differ by {d:e}");
    active
}

#[test]
fn active_set_agrees_with_interior_point_2d() {
    let d = small_domain();
    let s = compare_solvers(&d.positions3(), &d.triangles, &d.handle_vertices);
    eprintln!(
        "2D: active-set iterations {:?}, warm start {:?}",
        s.iter().map(|s| s.iterations).collect::<Vec<_>>(),
        s.iter()
            .map(|s| s.warm_start_iterations)
            .collect::<Vec<_>>()
    );
}

#[test]
fn active_set_agrees_with_interior_point_3d_surface() {
    let (p, t, handles) = wavy_surface();
    let s = compare_solvers(&p, &t, &handles);
    eprintln!(
        "3D: active-set iterations {:?}, warm start {:?}",
        s.iter().map(|s| s.iterations).collect::<Vec<_>>(),
        s.iter()
            .map(|s| s.warm_start_iterations)
            .collect::<Vec<_>>()
    );
}

#[test]
fn active_set_falls_back_to_interior_point() {
    // No active-set iteration allowed: every handle whose unconstrained minimiser leaves the
    // box is solved by clarabel, and the result is still right.
    let (p, t, handles) = wavy_surface();
    let (q, lin) = per_handle_qps(&p, &t, &handles);
    let opts = BbwOptions {
        solver: BbwSolver::ActiveSet,
        active_set_iterations: 0,
        ..tight_interior_point()
    };
    let s = box_qp_columns(&q, &lin, &opts).expect("fallback");
    let reference = box_qp_columns(&q, &lin, &BbwOptions::default()).expect("active set");
    assert!(s.iter().any(|s| s.solver == BbwSolver::InteriorPoint));
    for (a, r) in s.iter().zip(&reference) {
        assert!(max_abs_diff(&a.x, &r.x) <= 1e-6);
    }
    let w = bbw(&p, &t, &handles, &opts).expect("bbw with fallback");
    check_properties(&w, &handles);
}

#[test]
fn active_set_is_deterministic_across_thread_counts() {
    let (p, t, handles) = wavy_surface();
    let run = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("pool")
            .install(|| bbw(&p, &t, &handles, &BbwOptions::default()).expect("bbw"))
    };
    let one = run(1);
    assert_eq!(one.values, run(3).values);
    assert_eq!(one.values, run(1).values);
}

#[test]
fn box_qp_bad_input_is_an_error() {
    let (p, t, handles) = wavy_surface();
    let (q, lin) = per_handle_qps(&p, &t, &handles);
    let nan = BbwOptions {
        tolerance: f64::NAN,
        ..Default::default()
    };
    let e = box_qp_columns(&q, &lin, &nan).unwrap_err();
    assert!(e.to_string().contains("tolerance"), "{e}");
    let e = bbw(&p, &t, &handles, &nan).unwrap_err();
    assert!(e.to_string().contains("tolerance"), "{e}");
    let e = box_qp_columns(&q, &[vec![0.0; 3]], &BbwOptions::default()).unwrap_err();
    assert!(e.to_string().contains("term 0"), "{e}");
    let rect = CsrMatrix::from_triplets(2, 3, vec![(0, 0, 1.0)]);
    let e = box_qp_columns(&rect, &[], &BbwOptions::default()).unwrap_err();
    assert!(e.to_string().contains("square"), "{e}");
    // Not positive definite: the active set method gives way to clarabel, which solves the
    // (convex, bounded) QP without a panic.
    let zero = CsrMatrix::from_triplets(2, 2, vec![(0, 0, 0.0), (1, 1, 0.0)]);
    let s = box_qp_columns(&zero, &[vec![1.0, -1.0]], &BbwOptions::default()).expect("psd");
    assert_eq!(s[0].solver, BbwSolver::InteriorPoint);
    assert!(max_abs_diff(&s[0].x, &[0.0, 1.0]) <= 1e-6, "{:?}", s[0].x);
}
