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

/// Each group of K weights normalised in f32, then multiplied by `f`.
fn normalised_times(w: &[f32], f: f32) -> Vec<f32> {
    w.chunks_exact(K)
        .flat_map(|g| {
            let s: f32 = g.iter().sum();
            g.iter().map(move |x| x / s * f)
        })
        .collect()
}

/// The weights of a fresh `lbs_equals_dqs_for_translations` failure: they sum to 0.999985 in
/// f32, inside the old renormalisation tolerance, and LBS gave x = 0.91512126 for 0.9151353
/// under identity joints. Every vertex is now renormalised at bind time.
#[test]
fn lbs_equals_dqs_for_weights_summing_to_0_999985() {
    let w = [0.1603281f32, 0.5375561, 0.13712546, 0.16497491];
    let off = (w.iter().sum::<f32>() - 1.0).abs();
    assert!(
        off > 1e-5 && off < 1e-4,
        "sum off 1 by {off}: inside the old tolerance"
    );
    let p = [Vec3::new(0.9151353, -0.25, 0.5)];
    let n = [Vec3::Y];
    let joints = [0u16, 1, 2, 3];
    for ts in [
        [Vec3::ZERO; 4],
        [
            Vec3::X,
            Vec3::new(0.0, -2.0, 1.0),
            Vec3::new(0.5, 0.5, -3.0),
            Vec3::Z,
        ],
    ] {
        let mats: Vec<Affine3A> = ts.iter().map(|&t| Affine3A::from_translation(t)).collect();
        let pal = palette(&mats);
        let (a, _) = skin_all(SkinMethod::Lbs, &pal, &joints, &w, &p, &n);
        let (b, _) = skin_all(SkinMethod::Dqs, &pal, &joints, &w, &p, &n);
        // f64 reference: the position plus the normalised blend of the translations.
        let sum: f64 = w.iter().map(|&x| f64::from(x)).sum();
        let t: glam::DVec3 = ts
            .iter()
            .zip(&w)
            .map(|(t, &x)| t.as_dvec3() * (f64::from(x) / sum))
            .sum();
        let e = p[0].as_dvec3() + t;
        assert!(
            (a[0] - b[0]).length() < 1e-6,
            "LBS {} vs DQS {}",
            a[0],
            b[0]
        );
        assert!(
            (a[0].as_dvec3() - e).length() < 1e-6,
            "LBS {} vs f64 {e}",
            a[0]
        );
    }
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

    /// Random weights are rescaled by one random factor close to 1 per case (sums within the
    /// warning tolerance, as the weights that once failed here); every vertex is renormalised
    /// at bind time, so LBS and DQS agree to rounding either way.
    #[test]
    fn lbs_equals_dqs_for_translations(
        ts in prop::collection::vec(vec3(3.0), 6),
        (_m, p, n, joints, w) in rig(6),
        near_one in prop::option::of(0.9999f32..1.0001),
    ) {
        let w = match near_one {
            Some(f) => normalised_times(&w, f),
            None => w,
        };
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
