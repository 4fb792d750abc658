//! The Palette set computes dual quaternions and stretches only for characters something reads
//! them for (a DQS mesh, an external backend, [`FullPalettes`]); the others get matrices only,
//! bit-identical to the whole palette's matrices; and a character with no skinned mesh (and no
//! [`FullPalettes`]) gets no palette at all.

mod common;

use sinew_anim::compute_palette;
use sinew_deform::skin::SkinMethod;
use sinew_ecs::{
    DeformBackend, DeformerStack, FullPalettes, MeshMode, Runtime, RuntimeConfig, SpawnParams,
};
use sinew_math::SkinPalette;

fn matrix_bits(p: &SkinPalette) -> Vec<[u32; 12]> {
    p.matrices
        .iter()
        .map(|m| m.to_cols_array().map(f32::to_bits))
        .collect()
}

/// The palette the runtime holds for `ch`, and the whole palette computed directly from the
/// runtime's model pose.
fn held_and_direct(rt: &Runtime, ch: sinew_ecs::Entity) -> (SkinPalette, SkinPalette) {
    let model = common::chain_model();
    let held = rt.palettes(ch).unwrap()[0].clone();
    let mut direct = SkinPalette::with_len(0);
    compute_palette(&model.skins[0], rt.model_pose(ch).unwrap(), &mut direct).unwrap();
    (held, direct)
}

/// Switches a mesh's skin stage to `method` (taking effect on the next frame).
fn set_method(rt: &mut Runtime, mesh: sinew_ecs::Entity, method: SkinMethod) {
    rt.world_mut()
        .get_mut::<DeformerStack>(mesh)
        .unwrap()
        .set_skin_method(method);
}

#[test]
fn palettes_carry_dual_quaternions_only_when_read() {
    let model = common::chain_model();
    for threads in [1, 2] {
        let mut rt = Runtime::new(RuntimeConfig {
            threads,
            ..RuntimeConfig::default()
        })
        .unwrap();
        let spawn = |rt: &mut Runtime, meshes| {
            rt.spawn(
                &model,
                &SpawnParams {
                    meshes,
                    time: 0.3,
                    ..SpawnParams::default()
                },
            )
            .unwrap()
        };
        let bare = spawn(&mut rt, MeshMode::None);
        let lbs = spawn(&mut rt, MeshMode::Cpu(SkinMethod::Lbs));
        let dqs = spawn(&mut rt, MeshMode::Cpu(SkinMethod::Dqs));
        let forced = spawn(&mut rt, MeshMode::None);
        rt.world_mut().entity_mut(forced).insert(FullPalettes);
        let external = spawn(&mut rt, MeshMode::Cpu(SkinMethod::Lbs));
        let ext_mesh = rt.meshes(external)[0];
        rt.world_mut()
            .get_mut::<DeformerStack>(ext_mesh)
            .unwrap()
            .backend = DeformBackend::External;
        let bare_at_spawn = rt.palettes(bare).unwrap()[0].clone();
        for _ in 0..3 {
            rt.run_frame();
        }
        // No skinned mesh: Palette skipped, the spawn-time palette kept as it was, though the
        // pose moved (the direct palette differs).
        let (held, direct) = held_and_direct(&rt, bare);
        assert_eq!(
            held, bare_at_spawn,
            "{threads} threads: bare palette untouched"
        );
        assert_ne!(matrix_bits(&held), matrix_bits(&direct));
        for (ch, whole) in [(lbs, false), (dqs, true), (forced, true), (external, true)] {
            let (held, direct) = held_and_direct(&rt, ch);
            assert_eq!(
                matrix_bits(&held),
                matrix_bits(&direct),
                "{threads} threads"
            );
            assert_eq!(held.has_stretch, direct.has_stretch);
            if whole {
                assert_eq!(held, direct, "{threads} threads: whole palette");
            } else {
                assert!(held.dual_quats.is_empty() && held.stretch.is_empty());
            }
        }
        // The LBS mesh was deformed from its matrices-only palette.
        let lbs_mesh = rt.meshes(lbs)[0];
        assert!(rt.deformed(lbs_mesh).unwrap().updated);

        // Switching to DQS takes effect on the next frame: the palette is whole and the mesh
        // is deformed (no length error).
        set_method(&mut rt, lbs_mesh, SkinMethod::Dqs);
        rt.run_frame();
        let (held, direct) = held_and_direct(&rt, lbs);
        assert_eq!(held, direct);
        assert!(rt.deformed(lbs_mesh).unwrap().updated);
        // And back to LBS: matrices only again.
        set_method(&mut rt, lbs_mesh, SkinMethod::Lbs);
        rt.run_frame();
        let (held, _) = held_and_direct(&rt, lbs);
        assert!(held.dual_quats.is_empty());
        assert!(rt.deformed(lbs_mesh).unwrap().updated);
    }
}
