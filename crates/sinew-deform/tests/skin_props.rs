//! Skinning properties (proptest): DQS of a single-joint vertex is that joint's rigid map,
//! DQS is invariant to q → −q per joint, LBS = DQS for pure translations, and DQS commutes with
//! a rigid change of coordinates applied to every joint.

use glam::{Affine3A, Quat, Vec3};
use proptest::prelude::*;
use sinew_deform::skin::{SkinBinding, SkinInput, SkinMethod, SkinOutput, skin};
use sinew_math::SkinPalette;

const K: usize = 4;

fn unit_quat() -> impl Strategy<Value = Quat> {
    prop::array::uniform4(-1.0f32..1.0)
        .prop_filter("non-degenerate", |q| {
            q.iter().map(|x| x * x).sum::<f32>() > 0.05
        })
        .prop_map(|q| Quat::from_array(q).normalize())
}

fn vec3(r: f32) -> impl Strategy<Value = Vec3> {
    prop::array::uniform3(-r..r).prop_map(Vec3::from_array)
}

fn rigid() -> impl Strategy<Value = Affine3A> {
    (unit_quat(), vec3(3.0)).prop_map(|(r, t)| Affine3A::from_rotation_translation(r, t))
}

/// Joint matrices, positions, normals, joints, weights.
type RigParts = (Vec<Affine3A>, Vec<Vec3>, Vec<Vec3>, Vec<u16>, Vec<f32>);

/// A rig of `joints` joints and vertices with 4 random influences each.
fn rig(joints: usize) -> impl Strategy<Value = RigParts> {
    (1usize..40).prop_flat_map(move |n| {
        (
            prop::collection::vec(rigid(), joints),
            prop::collection::vec(vec3(1.0), n),
            prop::collection::vec(vec3(1.0).prop_filter("nonzero", |v| v.length() > 0.1), n),
            prop::collection::vec(0u16..joints as u16, n * K),
            prop::collection::vec(0.01f32..1.0, n * K),
        )
    })
}

fn skin_all(
    method: SkinMethod,
    palette: &SkinPalette,
    joints: &[u16],
    weights: &[f32],
    p: &[Vec3],
    n: &[Vec3],
) -> (Vec<Vec3>, Vec<Vec3>) {
    let binding = SkinBinding::new(K, joints.to_vec(), weights.to_vec(), palette.len()).unwrap();
    let mut po = vec![Vec3::ZERO; p.len()];
    let mut no = vec![Vec3::ZERO; p.len()];
    let normals: Vec<Vec3> = n.iter().map(|v| v.normalize()).collect();
    skin(
        method,
        &binding,
        palette,
        &SkinInput {
            positions: p,
            normals: Some(&normals),
            tangents: None,
        },
        &mut SkinOutput {
            positions: &mut po,
            normals: Some(&mut no),
            tangents: None,
        },
    )
    .unwrap();
    (po, no)
}

fn palette(m: &[Affine3A]) -> SkinPalette {
    let mut p = SkinPalette::with_len(m.len());
    p.set_from_matrices(m);
    p
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(128))]

    #[test]
    fn dqs_single_joint_is_rigid((mats, p, n, joints, _w) in rig(5)) {
        // Each vertex fully bound to its first joint (other slots weight 0).
        let weights: Vec<f32> = (0..joints.len()).map(|i| if i % K == 0 { 1.0 } else { 0.0 }).collect();
        let pal = palette(&mats);
        let (po, no) = skin_all(SkinMethod::Dqs, &pal, &joints, &weights, &p, &n);
        for v in 0..p.len() {
            let m = mats[usize::from(joints[v * K])];
            prop_assert!((po[v] - m.transform_point3(p[v])).length() < 1e-5);
            prop_assert!((no[v] - m.transform_vector3(n[v].normalize())).length() < 1e-5);
        }
    }

    #[test]
    fn dqs_invariant_to_quaternion_sign((mats, p, n, joints, w) in rig(6), flips in prop::collection::vec(any::<bool>(), 6)) {
        let pal = palette(&mats);
        let mut flipped = pal.clone();
        for (dq, &f) in flipped.dual_quats.iter_mut().zip(&flips) {
            if f {
                dq.real = -dq.real;
                dq.dual = -dq.dual;
            }
        }
        let (a, an) = skin_all(SkinMethod::Dqs, &pal, &joints, &w, &p, &n);
        let (b, bn) = skin_all(SkinMethod::Dqs, &flipped, &joints, &w, &p, &n);
        for v in 0..p.len() {
            prop_assert!((a[v] - b[v]).length() < 1e-5, "{:?} vs {:?}", a[v], b[v]);
            prop_assert!((an[v] - bn[v]).length() < 1e-5);
        }
    }

    #[test]
    fn lbs_equals_dqs_for_translations(ts in prop::collection::vec(vec3(3.0), 6), (_m, p, n, joints, w) in rig(6)) {
        let mats: Vec<Affine3A> = ts.iter().map(|&t| Affine3A::from_translation(t)).collect();
        let pal = palette(&mats);
        let (a, an) = skin_all(SkinMethod::Lbs, &pal, &joints, &w, &p, &n);
        let (b, bn) = skin_all(SkinMethod::Dqs, &pal, &joints, &w, &p, &n);
        for v in 0..p.len() {
            prop_assert!((a[v] - b[v]).length() < 1e-5);
            prop_assert!((an[v] - bn[v]).length() < 1e-5);
        }
    }

    #[test]
    fn dqs_is_coordinate_invariant(g in rigid(), (mats, p, n, joints, w) in rig(6)) {
        let moved: Vec<Affine3A> = mats.iter().map(|m| g * *m).collect();
        let (a, an) = skin_all(SkinMethod::Dqs, &palette(&mats), &joints, &w, &p, &n);
        let (b, bn) = skin_all(SkinMethod::Dqs, &palette(&moved), &joints, &w, &p, &n);
        for v in 0..p.len() {
            prop_assert!((g.transform_point3(a[v]) - b[v]).length() < 5e-5, "{:?} vs {:?}", g.transform_point3(a[v]), b[v]);
            prop_assert!((g.transform_vector3(an[v]) - bn[v]).length() < 5e-5);
        }
    }
}
