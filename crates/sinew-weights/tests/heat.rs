//! Bone heat on procedural meshes: nearest-bone dominance, partition of unity, bounds,
//! unusual meshes.

#![allow(clippy::needless_range_loop)] // index loops mirror the reference formulas

use sinew_assets::shapes as common;

use glam::Vec3;
use sinew_weights::{Bone, HeatOptions, OpenMeshPolicy, bone_heat, bones_from_skeleton};

fn two_bone_bones() -> Vec<Bone> {
    // Joint 0 at y = 0, joint 1 at y = 1, joint 2 (tip) at y = 2.
    let joints = [Vec3::ZERO, Vec3::Y, Vec3::new(0.0, 2.0, 0.0)];
    bones_from_skeleton(&joints, &[None, Some(0), Some(1)])
}

#[test]
fn two_bone_cylinder_nearest_bone_dominates() {
    let (p, t) = common::closed_cylinder(0.25, 2.0, 41, 16, 0.0);
    let bones = two_bone_bones();
    assert_eq!(bones.len(), 2);
    assert_eq!((bones[0].joint, bones[1].joint), (0, 1));
    let w = bone_heat(&p, &t, &bones, 3, &HeatOptions::default()).expect("heat");
    assert!(w.max_partition_error() <= 1e-6);
    assert!(w.values.iter().all(|&x| (0.0..=1.0).contains(&x)));
    for (v, q) in p.iter().enumerate() {
        // Joint 2 owns no bone: no weight.
        assert!(w.get(v, 2) < 1e-12);
        let away = (q.y - 1.0).abs() > 0.25;
        if away {
            let nearest = if q.y < 1.0 { 0 } else { 1 };
            assert!(
                w.get(v, nearest) > 0.5,
                "vertex {v} at y = {}: {:?}",
                q.y,
                w.row(v)
            );
        }
    }
    // Smooth transition at the joint: about half/half on the joint ring.
    let ring: Vec<usize> = (0..p.len())
        .filter(|&v| (p[v].y - 1.0).abs() < 1e-4)
        .collect();
    for &v in &ring {
        assert!((w.get(v, 0) - 0.5).abs() < 0.1, "{:?}", w.row(v));
    }
    let inf = w.to_influences(4);
    assert_eq!(inf.repaired, 0);
    for v in 0..p.len() {
        let s: f32 = inf.weights[v * 4..v * 4 + 4].iter().sum();
        assert!((s - 1.0).abs() < 1e-5);
    }
}

#[test]
fn visibility_keeps_weights_from_leaking_across_a_gap() {
    // Two parallel closed cylinders side by side (like two legs); each owns one bone. A vertex
    // on the inner side of the left leg is closer to... its own bone anyway, but the right bone
    // must never dominate any vertex of the left leg.
    let (mut p, mut t) = common::closed_cylinder(0.2, 2.0, 21, 12, -0.25);
    let (p2, t2) = common::closed_cylinder(0.2, 2.0, 21, 12, 0.25);
    let off = p.len() as u32;
    p.extend(p2);
    t.extend(t2.into_iter().map(|tri| tri.map(|v| v + off)));
    let bones = [
        Bone {
            start: Vec3::new(-0.25, 0.0, 0.0),
            end: Vec3::new(-0.25, 2.0, 0.0),
            joint: 0,
        },
        Bone {
            start: Vec3::new(0.25, 0.0, 0.0),
            end: Vec3::new(0.25, 2.0, 0.0),
            joint: 1,
        },
    ];
    let w = bone_heat(&p, &t, &bones, 2, &HeatOptions::default()).expect("heat, two components");
    for v in 0..p.len() {
        let own = if (v as u32) < off { 0 } else { 1 };
        assert!(w.get(v, own) > 0.99, "vertex {v}: {:?}", w.row(v));
    }
}

#[test]
fn open_mesh_is_an_error_unless_allowed() {
    let (p, mut t) = common::closed_cylinder(0.25, 2.0, 11, 8, 0.0);
    t.truncate(t.len() - 16); // drop the caps
    let bones = two_bone_bones();
    let e = bone_heat(&p, &t, &bones, 3, &HeatOptions::default()).unwrap_err();
    assert!(e.to_string().contains("open"), "{e}");
    let opts = HeatOptions {
        open_mesh: OpenMeshPolicy::Proceed,
        ..Default::default()
    };
    // The two cap centres are now isolated vertices: bound rigidly to their nearest bone.
    let w = bone_heat(&p, &t, &bones, 3, &opts).expect("heat with open mesh allowed");
    assert!(w.max_partition_error() <= 1e-6);
    let bottom = p.len() - 2;
    assert_eq!(w.get(bottom, 0), 1.0);
    assert_eq!(w.get(bottom + 1, 1), 1.0);
}

#[test]
fn non_manifold_and_bad_input() {
    let (mut p, mut t) = common::closed_cylinder(0.25, 2.0, 11, 8, 0.0);
    // A fin: an extra triangle sharing an edge with the tube (that edge now has 3 faces).
    let fin = p.len() as u32;
    p.push(Vec3::new(0.8, 0.5, 0.0));
    t.push([0, 8, fin]);
    t.push([0, fin, 8]); // the fin's back side, so no boundary edge
    let opts = HeatOptions::default();
    let w = bone_heat(&p, &t, &two_bone_bones(), 3, &opts).expect("non-manifold");
    assert!(w.max_partition_error() <= 1e-6);
    let mut bad = p.clone();
    bad[3].x = f32::NAN;
    let e = bone_heat(&bad, &t, &two_bone_bones(), 3, &opts).unwrap_err();
    assert!(e.to_string().contains("vertex 3"), "{e}");
    let e = bone_heat(&p, &[[0, 1, 99_999]], &two_bone_bones(), 3, &opts).unwrap_err();
    assert!(e.to_string().contains("triangle 0"), "{e}");
    let e = bone_heat(&p, &t, &[], 3, &opts).unwrap_err();
    assert!(e.to_string().contains("empty"), "{e}");
}

/// A triangle soup (every triangle with its own three vertices) gets, after welding, exactly
/// the weights of the connected mesh at each copy of a vertex.
#[test]
fn welded_triangle_soup_matches_the_connected_mesh() {
    let (p, t) = common::closed_cylinder(0.25, 2.0, 21, 12, 0.0);
    let bones = two_bone_bones();
    let connected = bone_heat(&p, &t, &bones, 3, &HeatOptions::default()).expect("connected");
    let mut soup_p = Vec::new();
    let mut soup_t = Vec::new();
    let mut origin = Vec::new();
    for tri in &t {
        let base = soup_p.len() as u32;
        for &v in tri {
            soup_p.push(p[v as usize]);
            origin.push(v as usize);
        }
        soup_t.push([base, base + 1, base + 2]);
    }
    let (wp, wt, _) = sinew_weights::weld(&soup_p, &soup_t);
    assert_eq!((wp.len(), wt.len()), (p.len(), t.len()));
    let soup = bone_heat(&soup_p, &soup_t, &bones, 3, &HeatOptions::default()).expect("soup");
    for (i, &o) in origin.iter().enumerate() {
        for j in 0..3 {
            let (a, b) = (soup.get(i, j), connected.get(o, j));
            assert!(
                (a - b).abs() <= 1e-9,
                "vertex {i} (mesh vertex {o}) joint {j}: {a} vs {b}"
            );
        }
    }
    // Without welding, each triangle is its own (open) component: the weights differ.
    let unwelded = HeatOptions {
        weld: false,
        open_mesh: OpenMeshPolicy::Proceed,
        ..HeatOptions::default()
    };
    let raw = bone_heat(&soup_p, &soup_t, &bones, 3, &unwelded).expect("unwelded soup");
    let differ = (0..soup_p.len()).any(|i| (raw.get(i, 0) - soup.get(i, 0)).abs() > 1e-3);
    assert!(differ, "welding must change the soup's weights");
}
