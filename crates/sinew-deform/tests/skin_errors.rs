//! Bad input returns named errors; documented repairs (renormalise, all-zero to root) apply.

use glam::{Affine3A, Vec3};
use sinew_deform::skin::{
    SkinBinding, SkinError, SkinInput, SkinMethod, SkinOutput, skin, skin_par,
};
use sinew_math::SkinPalette;

/// Skins positions alone (no normal or tangent streams) on one thread.
fn positions_only(
    method: SkinMethod,
    binding: &SkinBinding,
    palette: &SkinPalette,
    input: &SkinInput,
    out: &mut [Vec3],
) -> Result<(), SkinError> {
    skin(
        method,
        binding,
        palette,
        input,
        &mut SkinOutput {
            positions: out,
            normals: None,
            tangents: None,
        },
    )
}
#[test]
fn length_mismatch() {
    let e = SkinBinding::new(4, vec![0; 8], vec![0.25; 7], 1).unwrap_err();
    assert!(
        matches!(
            e,
            SkinError::LengthMismatch {
                what: "weights",
                expected: 8,
                found: 7
            }
        ),
        "{e}"
    );
    let e = SkinBinding::new(4, vec![0; 6], vec![0.25; 6], 1).unwrap_err();
    assert!(matches!(e, SkinError::LengthMismatch { .. }), "{e}");
    assert_eq!(
        SkinBinding::new(0, vec![], vec![], 1).unwrap_err(),
        SkinError::NoInfluences
    );
}

#[test]
fn joint_out_of_range() {
    let e = SkinBinding::new(2, vec![0, 1, 3, 0], vec![0.5; 4], 3).unwrap_err();
    assert_eq!(
        e,
        SkinError::JointOutOfRange {
            vertex: 1,
            slot: 0,
            joint: 3,
            palette_len: 3
        }
    );
    assert!(e.to_string().contains("vertex 1"));
}

#[test]
fn nan_negative_and_infinite_weights() {
    let e = SkinBinding::new(2, vec![0; 4], vec![0.5, 0.5, f32::NAN, 1.0], 1).unwrap_err();
    assert!(
        matches!(e, SkinError::BadWeight { vertex: 1, slot: 0, weight } if weight.is_nan()),
        "{e}"
    );
    let e = SkinBinding::new(2, vec![0; 4], vec![0.5, -0.5, 0.0, 1.0], 1).unwrap_err();
    assert!(
        matches!(
            e,
            SkinError::BadWeight {
                vertex: 0,
                slot: 1,
                ..
            }
        ),
        "{e}"
    );
    let e = SkinBinding::new(1, vec![0], vec![f32::INFINITY], 1).unwrap_err();
    assert!(matches!(
        e,
        SkinError::BadWeight {
            vertex: 0,
            slot: 0,
            ..
        }
    ));
}

#[test]
fn weights_renormalised_and_sorted() {
    let b = SkinBinding::new(
        3,
        vec![2, 1, 0, 1, 2, 0],
        vec![1.0, 3.0, 0.0, 0.2, 0.2, 0.6],
        3,
    )
    .unwrap();
    // Vertex 0: sum 4 -> 0.25, 0.75; heaviest first.
    assert_eq!(&b.joints()[..3], &[1, 2, 0]);
    assert_eq!(&b.weights()[..3], &[0.75, 0.25, 0.0]);
    // Vertex 1: ties keep their order after the heaviest.
    assert_eq!(&b.joints()[3..], &[0, 1, 2]);
    assert_eq!(&b.weights()[3..], &[0.6, 0.2, 0.2]);
}

#[test]
fn all_zero_weights_bind_to_root() {
    let b = SkinBinding::new(2, vec![1, 1], vec![0.0, 0.0], 2).unwrap();
    assert_eq!(b.joints(), &[0, 0]);
    assert_eq!(b.weights(), &[1.0, 0.0]);
    // The vertex then follows joint 0.
    let mut pal = SkinPalette::with_len(2);
    pal.set_from_matrices(&[
        Affine3A::from_translation(Vec3::X),
        Affine3A::from_translation(Vec3::Y),
    ]);
    let mut out = [Vec3::ZERO];
    skin(
        SkinMethod::Lbs,
        &b,
        &pal,
        &SkinInput {
            positions: &[Vec3::ZERO],
            normals: None,
            tangents: None,
        },
        &mut SkinOutput {
            positions: &mut out,
            normals: None,
            tangents: None,
        },
    )
    .unwrap();
    assert_eq!(out[0], Vec3::X);
}

#[test]
fn stream_and_palette_errors() {
    let b = SkinBinding::new(1, vec![0, 1], vec![1.0, 1.0], 2).unwrap();
    let pos = [Vec3::ZERO; 2];
    let nrm = [Vec3::X; 2];
    let mut out = [Vec3::ZERO; 2];
    let short = SkinPalette::with_len(1);
    let pal = SkinPalette::with_len(2);
    let input = SkinInput {
        positions: &pos,
        normals: None,
        tangents: None,
    };
    let e = positions_only(SkinMethod::Dqs, &b, &short, &input, &mut out).unwrap_err();
    assert_eq!(
        e,
        SkinError::PaletteTooShort {
            needed: 2,
            found: 1
        }
    );
    let mut out3 = [Vec3::ZERO; 3];
    let e = skin_par(
        SkinMethod::Lbs,
        &b,
        &pal,
        &input,
        &mut SkinOutput {
            positions: &mut out3,
            normals: None,
            tangents: None,
        },
    )
    .unwrap_err();
    assert_eq!(
        e,
        SkinError::LengthMismatch {
            what: "output positions",
            expected: 2,
            found: 3
        }
    );
    let with_normals = SkinInput {
        positions: &pos,
        normals: Some(&nrm),
        tangents: None,
    };
    let e = positions_only(SkinMethod::Lbs, &b, &pal, &with_normals, &mut out).unwrap_err();
    assert_eq!(e, SkinError::StreamMismatch { stream: "normals" });
    let mut broken = SkinPalette::with_len(2);
    broken.dual_quats.pop();
    let e = positions_only(SkinMethod::Dqs, &b, &broken, &input, &mut out).unwrap_err();
    assert!(matches!(
        e,
        SkinError::LengthMismatch {
            what: "palette dual quaternions",
            ..
        }
    ));
    // A matrices-only palette (what `sinew_anim::PaletteParts::Matrices` leaves): LBS runs on
    // it, DQS is a named error.
    let mut matrices_only = SkinPalette::with_len(2);
    matrices_only.dual_quats.clear();
    matrices_only.stretch.clear();
    let mut lbs_out = vec![Vec3::ZERO; out.len()];
    positions_only(SkinMethod::Lbs, &b, &matrices_only, &input, &mut lbs_out).unwrap();
    assert_eq!(lbs_out, input.positions, "identity palette");
    let e = positions_only(SkinMethod::Dqs, &b, &matrices_only, &input, &mut out).unwrap_err();
    assert!(matches!(
        e,
        SkinError::LengthMismatch {
            what: "palette dual quaternions",
            expected: 2,
            found: 0,
        }
    ));
}
