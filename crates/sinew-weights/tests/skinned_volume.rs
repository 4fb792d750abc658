//! Bone heat weights used for skinning: Fox (its skeleton and mesh, posed by its Walk clip) and
//! the built-in character (its walk clip); LBS and DQS volumes stay within 10 % of the bind
//! volume and no vertex is left without influence. The poses and palettes come from a
//! `CharacterInstance` (the one evaluation path); only the skinning with the computed weights is
//! done here.

use std::sync::Arc;

use glam::Vec3;
use sinew_anim::LoopMode;
use sinew_character::{CharacterInstance, CharacterModel, PlayParams};
use sinew_deform::skin::{SkinBinding, SkinInput, SkinMethod, SkinOutput, skin};
use sinew_math::SkinPalette;
use sinew_testdata::shared_dir as shared;
use sinew_weights::{HeatOptions, Influences, OpenMeshPolicy, bone_heat, bones_from_skeleton};

/// Signed volume by the divergence theorem (f64, written here).
fn volume(p: &[Vec3], idx: &[u32]) -> f64 {
    idx.chunks_exact(3)
        .map(|t| {
            let [a, b, c] = [t[0], t[1], t[2]].map(|i| p[i as usize].as_dvec3());
            a.dot(b.cross(c)) / 6.0
        })
        .sum()
}

fn check_influences(inf: &Influences, n: usize) {
    assert_eq!(inf.repaired, 0, "vertices without influence");
    for v in 0..n {
        let w = &inf.weights[v * inf.influences..(v + 1) * inf.influences];
        let s: f32 = w.iter().sum();
        assert!((s - 1.0).abs() < 1e-5 && w[0] > 0.0, "vertex {v}: {w:?}");
    }
}

/// An instance of `model` playing `clip` (clamped at its ends), whole palettes (DQS reads the
/// dual quaternions), no meshes of its own.
fn palettes_only(model: &Arc<CharacterModel>, clip: usize) -> CharacterInstance {
    let mut inst = CharacterInstance::new(
        model,
        0,
        &PlayParams {
            clip: Some(clip),
            time: 0.0,
            speed: 1.0,
            meshes: None,
        },
    )
    .expect("instance");
    inst.player_mut().set_loop_mode(LoopMode::Clamp);
    inst.set_full_palettes(true);
    inst
}

fn skin_volume(
    method: SkinMethod,
    b: &SkinBinding,
    pal: &SkinPalette,
    rest: &[Vec3],
    idx: &[u32],
) -> f64 {
    let mut out = vec![Vec3::ZERO; rest.len()];
    let input = SkinInput {
        positions: rest,
        normals: None,
        tangents: None,
    };
    let mut output = SkinOutput {
        positions: &mut out,
        normals: None,
        tangents: None,
    };
    skin(method, b, pal, &input, &mut output).expect("skin");
    volume(&out, idx)
}

#[test]
fn fox_walk_volume() {
    let model = sinew_gltf::load(shared().join("gltf/Fox/Fox.glb")).expect("Fox.glb");
    let (node, mesh, skin_i) = model
        .nodes
        .iter()
        .enumerate()
        .find_map(|(i, n)| Some((i, n.mesh?, n.skin?)))
        .expect("skinned node");
    let _ = node;
    let skin_def = &model.skins[skin_i];
    let prim = &model.meshes[mesh].primitives[0];
    let rest = prim.positions.clone();
    let idx: Vec<u32> = prim
        .indices
        .clone()
        .unwrap_or_else(|| (0..rest.len() as u32).collect());
    let tris: Vec<[u32; 3]> = idx.chunks_exact(3).map(|t| [t[0], t[1], t[2]]).collect();
    let nj = skin_def.joints.len();
    let joint_pos: Vec<Vec3> = skin_def
        .inverse_bind
        .iter()
        .map(|m| m.inverse().w_axis.truncate())
        .collect();
    let parents: Vec<Option<u16>> = skin_def
        .joints
        .iter()
        .map(|&n| {
            model.nodes[n]
                .parent
                .and_then(|p| skin_def.joints.iter().position(|&j| j == p))
                .map(|s| s as u16)
        })
        .collect();
    let bones = bones_from_skeleton(&joint_pos, &parents);
    // Fox's mesh is a triangle soup; bone heat welds it first. Whether the welded mesh is
    // watertight decides if the default (strict) options accept it.
    let (_, welded, _) = sinew_weights::weld(&rest, &tris);
    assert!(welded.len() <= tris.len());
    let closed = sinew_weights::mesh::boundary_edges(&welded).is_empty();
    let opts = HeatOptions {
        open_mesh: OpenMeshPolicy::Proceed,
        ..Default::default()
    };
    if !closed {
        let strict = bone_heat(&rest, &tris, &bones, nj, &HeatOptions::default());
        assert!(strict.is_err(), "open mesh must be rejected by default");
    }
    let w = bone_heat(&rest, &tris, &bones, nj, &opts).expect("bone heat on Fox");
    assert!(w.max_partition_error() <= 1e-6);
    let inf = w.to_influences(4);
    check_influences(&inf, rest.len());
    let binding =
        SkinBinding::new(4, inf.joints.clone(), inf.weights.clone(), nj).expect("binding");

    let character = CharacterModel::from_gltf(&model, "Fox.glb").expect("character");
    let walk = character.clip_index("Walk").expect("Walk clip");
    let mut inst = palettes_only(&character, walk);
    let bind_vol = volume(&rest, &idx);
    assert!(bind_vol.abs() > 0.0);
    let anim = &model.animations[model
        .animations
        .iter()
        .position(|a| a.name == "Walk")
        .expect("Walk clip")];
    for k in 0..8 {
        let t = anim.start + (anim.end - anim.start) * k as f32 / 8.0;
        inst.player_mut().seek(t);
        inst.evaluate();
        let pal = &inst.palettes()[skin_i];
        assert_eq!(pal.len(), nj);
        for method in [SkinMethod::Lbs, SkinMethod::Dqs] {
            let v = skin_volume(method, &binding, pal, &rest, &idx);
            let r = v / bind_vol;
            assert!(
                (r - 1.0).abs() <= 0.10,
                "Fox {method:?} at t = {t}: volume ratio {r}"
            );
        }
    }
}

#[test]
fn builtin_character_walk_volume() {
    let c = sinew_assets::character::character();
    let rest = c.mesh.positions.clone();
    let idx = c.mesh.indices.clone();
    let tris: Vec<[u32; 3]> = idx.chunks_exact(3).map(|t| [t[0], t[1], t[2]]).collect();
    // Joint positions at bind: inverse of the skin's inverse bind matrices (skin joint order).
    let joint_pos: Vec<Vec3> = c
        .skin
        .inverse_binds()
        .iter()
        .map(|m| m.inverse().translation.into())
        .collect();
    let skin_of = |j: usize| c.skin.joints().iter().position(|&s| s as usize == j);
    let parents: Vec<Option<u16>> = c
        .skin
        .joints()
        .iter()
        .map(|&j| {
            c.skeleton
                .parent(j as usize)
                .and_then(skin_of)
                .map(|s| s as u16)
        })
        .collect();
    let bones = bones_from_skeleton(&joint_pos, &parents);
    let opts = HeatOptions {
        open_mesh: OpenMeshPolicy::Proceed,
        ..Default::default()
    };
    let w =
        bone_heat(&rest, &tris, &bones, c.skin.len(), &opts).expect("bone heat on the character");
    let inf = w.to_influences(4);
    check_influences(&inf, rest.len());
    let binding = SkinBinding::new(4, inf.joints.clone(), inf.weights.clone(), c.skin.len())
        .expect("binding");
    let duration = c.clip("walk").expect("walk clip").duration();
    let skin_len = c.skin.len();
    let character = CharacterModel::new("character", c.skeleton, vec![c.skin], c.clips, Vec::new())
        .expect("character model");
    let walk = character.clip_index("walk").expect("walk clip");
    let mut inst = palettes_only(&character, walk);
    let bind_vol = volume(&rest, &idx);
    for k in 0..8 {
        let t = duration * k as f32 / 8.0;
        inst.player_mut().seek(t);
        inst.evaluate();
        let pal = &inst.palettes()[0];
        assert_eq!(pal.len(), skin_len);
        for method in [SkinMethod::Lbs, SkinMethod::Dqs] {
            let r = skin_volume(method, &binding, pal, &rest, &idx) / bind_vol;
            assert!(
                (r - 1.0).abs() <= 0.10,
                "character {method:?} at t = {t}: volume ratio {r}"
            );
        }
    }
}
