//! CoR skinning on the GPU (`shaders/skin.wgsl`, method 2) agrees with the CPU kernel
//! (`sinew_deform::skin`, itself checked against an f64 reference of the paper's formulas) to
//! 1e-5 of the bounding-box diagonal, on the twist and bent arms, rigid and stretched palettes,
//! in one batch with LBS and DQS instances; and CoR is refused for an instance without centres.

use glam::{Affine3A, Quat, Vec3};
use sinew_assets::arms::{bend_pose, bent_arm, twist_arm, twist_pose};
use sinew_deform::skin::{SkinBinding, SkinInput, SkinMethod, SkinOutput, skin};
use sinew_gpu::{DeformBatch, Deformers, GpuContext, MeshDesc, SkinDesc};
use sinew_math::SkinPalette;

fn cpu(
    method: SkinMethod,
    b: &SkinBinding,
    pal: &SkinPalette,
    p: &[Vec3],
    n: &[Vec3],
) -> (Vec<Vec3>, Vec<Vec3>) {
    let mut op = vec![Vec3::ZERO; p.len()];
    let mut on = vec![Vec3::ZERO; p.len()];
    skin(
        method,
        b,
        pal,
        &SkinInput {
            positions: p,
            normals: Some(n),
            tangents: None,
        },
        &mut SkinOutput {
            positions: &mut op,
            normals: Some(&mut on),
            tangents: None,
        },
    )
    .unwrap();
    (op, on)
}

#[test]
fn gpu_cor_matches_cpu() {
    let Some(ctx) = GpuContext::for_tests("GPU CoR parity") else {
        return;
    };
    let deformers = Deformers::new(&ctx);
    let rig = twist_arm();
    let binding =
        SkinBinding::new(rig.influences, rig.joints.clone(), rig.weights.clone(), 2).unwrap();
    let centres = binding.bind_cor(&rig.positions, &rig.indices).unwrap();
    let with_cor = MeshDesc {
        positions: &rig.positions,
        normals: &rig.normals,
        morph: None,
        skin: Some(SkinDesc {
            influences: binding.influences(),
            joints: binding.joints(),
            weights: binding.weights(),
            palette_len: 2,
            cor_centres: Some(centres),
        }),
        lattice: None,
        tangents: None,
        warp: None,
    };
    let mut without = with_cor;
    without.skin = Some(SkinDesc {
        cor_centres: None,
        ..with_cor.skin.unwrap()
    });
    // Instances: 0 CoR, 1 DQS, 2 LBS without centres, 3 CoR with a stretched palette.
    let mut batch =
        DeformBatch::new(&ctx, &deformers, &[with_cor, with_cor, without, with_cor]).unwrap();
    assert!(batch.set_method(2, SkinMethod::Cor).is_err());
    batch.set_method(0, SkinMethod::Cor).unwrap();
    batch.set_method(1, SkinMethod::Dqs).unwrap();
    batch.set_method(2, SkinMethod::Lbs).unwrap();
    batch.set_method(3, SkinMethod::Cor).unwrap();
    let bent = bent_arm();
    assert_eq!(bent.positions, rig.positions);
    let diag = 2.0 * (rig.length * rig.length / 4.0 + rig.radius * rig.radius).sqrt();
    let poses: [(&str, [Affine3A; 2]); 3] = [
        ("twist 180", twist_pose(std::f32::consts::PI)),
        ("twist 90", twist_pose(std::f32::consts::FRAC_PI_2)),
        ("bend 120", bend_pose(120f32.to_radians())),
    ];
    for (name, pose) in poses {
        let mut pal = SkinPalette::with_len(2);
        pal.set_from_matrices(&rig.skin_matrices(&pose));
        let stretched = [
            rig.skin_matrices(&pose)[0],
            rig.skin_matrices(&pose)[1]
                * Affine3A::from_scale_rotation_translation(
                    Vec3::new(1.3, 0.8, 1.1),
                    Quat::IDENTITY,
                    Vec3::ZERO,
                ),
        ];
        let mut spal = SkinPalette::with_len(2);
        spal.set_from_matrices(&stretched);
        assert!(spal.has_stretch);
        for i in 0..3 {
            batch.set_palette(i, &pal).unwrap();
        }
        batch.set_palette(3, &spal).unwrap();
        batch.run(&ctx);
        for (i, method, palette) in [
            (0, SkinMethod::Cor, &pal),
            (1, SkinMethod::Dqs, &pal),
            (2, SkinMethod::Lbs, &pal),
            (3, SkinMethod::Cor, &spal),
        ] {
            let (gp, gn) = batch.read_back(&ctx, i).unwrap();
            let (cp, cn) = cpu(method, &binding, palette, &rig.positions, &rig.normals);
            for v in 0..gp.len() {
                let e = (gp[v] - cp[v]).length();
                assert!(
                    e <= 1e-5 * diag,
                    "{name} instance {i} ({method:?}) vertex {v}: GPU {} CPU {} ({e})",
                    gp[v],
                    cp[v]
                );
                assert!(
                    (gn[v] - cn[v]).length() <= 1e-5,
                    "{name} instance {i} normal {v}: GPU {} CPU {}",
                    gn[v],
                    cn[v]
                );
            }
        }
    }
}
