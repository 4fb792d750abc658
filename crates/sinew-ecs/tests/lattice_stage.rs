//! A lattice in the deformer stack, driven from a clip: its shape key's weight is an ordinary
//! morph-weight track, and the stack's output equals calling `sinew_deform::lattice` directly.

use glam::Vec3;
use sinew_anim::{ClipBuilder, Interpolation, JointDef, Skeleton, Transform};
use sinew_deform::lattice::{
    self, Lattice, LatticeBasis, LatticeBinding, LatticeInput, LatticeOutput,
};
use sinew_deform::skin::SkinMethod;
use sinew_ecs::*;

fn points() -> Vec<Vec3> {
    let mut p = Vec::new();
    for k in 0..5 {
        for j in 0..5 {
            for i in 0..5 {
                p.push(Vec3::new(i as f32, j as f32, k as f32) * 0.24 + Vec3::splat(0.02));
            }
        }
    }
    p
}

/// Key 0 bends the top layer of a 3×3×3 lattice by +0.5 along x.
fn key(lat: &Lattice) -> Vec<Vec3> {
    let [l, m, n] = lat.resolution();
    let mut d = vec![Vec3::ZERO; lat.len()];
    for k in 0..n {
        for i in 0..l {
            d[lat.index(i, m - 1, k).unwrap()] = Vec3::new(0.5, 0.0, 0.0);
        }
    }
    d
}

#[test]
fn clip_driven_lattice_shape_key_equals_direct_deformation() {
    for basis in [LatticeBasis::Bernstein, LatticeBasis::BSpline] {
        let lat = Lattice::from_bounds(Vec3::ZERO, Vec3::ONE, [3, 3, 3], basis).unwrap();
        let (skeleton, _) =
            Skeleton::new(vec![JointDef::new("root", None, Transform::IDENTITY)]).unwrap();
        let clip = ClipBuilder::new("bend")
            .morph_weights(0, 1, Interpolation::Linear, &[0.0, 1.0], &[0.0, 1.0])
            .build()
            .unwrap();
        let mesh = MeshAsset::new("box", points(), None, None, Vec::new(), None).unwrap();
        let model =
            CharacterModel::new("lattice", skeleton, vec![], vec![clip], vec![mesh]).unwrap();
        let mut rt = Runtime::new(RuntimeConfig::default()).unwrap();
        let ch = rt
            .spawn(
                &model,
                &SpawnParams {
                    clip: Some(0),
                    meshes: MeshMode::Cpu(SkinMethod::Lbs),
                    ..SpawnParams::default()
                },
            )
            .unwrap();
        let m = rt.meshes(ch)[0];
        let keys = LatticeShapeKeys::new(&lat, 0, vec![key(&lat)]).unwrap();
        let stage = LatticeStage::new(lat.clone(), LatticeBind::Once).with_shape_keys(keys);
        rt.world_mut()
            .get_mut::<DeformerStack>(m)
            .unwrap()
            .stages
            .push(Deformer::Lattice(Box::new(stage)));
        for frame in 0..40 {
            rt.run_frame();
            let w = rt.pose(ch).unwrap().morph_weights[0];
            // Direct: the same lattice with displacements w · key.
            let mut direct = lat.clone();
            let d: Vec<Vec3> = key(&lat).iter().map(|v| *v * w).collect();
            direct.set_displacements(&d).unwrap();
            let pts = points();
            let binding = LatticeBinding::bind(&direct, &pts).unwrap();
            let mut want = vec![Vec3::ZERO; pts.len()];
            lattice::deform(
                &direct,
                &binding,
                &LatticeInput {
                    positions: &pts,
                    normals: None,
                    tangents: None,
                },
                &mut LatticeOutput {
                    positions: &mut want,
                    normals: None,
                    tangents: None,
                },
            )
            .unwrap();
            let got = &rt.deformed(m).unwrap().streams.positions;
            assert_eq!(got, &want, "{basis:?} frame {frame} w = {w}");
            if frame == 30 {
                assert!(w > 0.4, "the clip drives the weight (w = {w})");
                // The top of the box moved right, the bottom did not.
                assert!(got[points().len() - 1].x > points()[points().len() - 1].x + 0.1);
                assert!((got[0] - points()[0]).length() < 0.05);
            }
        }
    }
}

#[test]
fn shape_keys_of_the_wrong_size_or_reading_missing_weights_are_errors() {
    let lat =
        Lattice::from_bounds(Vec3::ZERO, Vec3::ONE, [2, 2, 2], LatticeBasis::Bernstein).unwrap();
    let e = LatticeShapeKeys::new(&lat, 0, vec![vec![Vec3::ZERO; 7]]).unwrap_err();
    assert!(e.to_string().contains("shape key 0"), "{e}");
    let e = LatticeShapeKeys::new(&lat, 0, vec![vec![Vec3::NAN; 8]]).unwrap_err();
    assert!(e.to_string().contains("shape key 0"), "{e}");

    // A character without morph weights: the stage fails, the mesh is not updated.
    let (skeleton, _) =
        Skeleton::new(vec![JointDef::new("root", None, Transform::IDENTITY)]).unwrap();
    let mesh = MeshAsset::new("box", points(), None, None, Vec::new(), None).unwrap();
    let model = CharacterModel::new("nomorph", skeleton, vec![], vec![], vec![mesh]).unwrap();
    let mut rt = Runtime::new(RuntimeConfig::default()).unwrap();
    let ch = rt
        .spawn(
            &model,
            &SpawnParams {
                clip: None,
                ..SpawnParams::default()
            },
        )
        .unwrap();
    let m = rt.meshes(ch)[0];
    let keys = LatticeShapeKeys::new(&lat, 0, vec![vec![Vec3::X; 8]]).unwrap();
    let stage = LatticeStage::new(lat, LatticeBind::Once).with_shape_keys(keys);
    rt.world_mut()
        .get_mut::<DeformerStack>(m)
        .unwrap()
        .stages
        .push(Deformer::Lattice(Box::new(stage)));
    rt.run_frame();
    assert!(!rt.deformed(m).unwrap().updated);
}
