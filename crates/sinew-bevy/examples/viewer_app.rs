//! A windowed Bevy app with Bevy's renderer showing Sinew's deformed meshes: two Foxes, one
//! skinned with LBS and one with DQS, cross-fading between Walk and Run (space bar).
//!
//! Needs the `bevy` umbrella crate with its render stack, which needs rustc >= 1.97.1, so it
//! sits behind the `viewer` feature, which CI here (rustc 1.95) does not build and which has
//! not been compiled on this machine:
//!
//! ```text
//! SINEW_SHARED=../shared cargo +1.97.1 run -p sinew-bevy --features viewer --example viewer_app
//! ```

use bevy::prelude::*;
use sinew_bevy::{
    SinewBounds, SinewCharacter, SinewCommandsExt, SinewModel, SinewOutput, SinewPlugin, SkinMethod,
};

fn main() {
    let shared = std::env::var("SINEW_SHARED").unwrap_or_else(|_| "../shared".into());
    App::new()
        .add_plugins(DefaultPlugins.set(AssetPlugin {
            file_path: format!("{shared}/gltf"),
            ..default()
        }))
        .add_plugins(SinewPlugin::default().after(bevy::animation::AnimationSystems))
        .add_systems(Startup, setup)
        .add_systems(Update, (add_material, toggle))
        .run();
}

#[derive(Component)]
struct Fox;

fn setup(mut commands: Commands, server: Res<AssetServer>) {
    let model: Handle<SinewModel> = server.load("Fox/Fox.glb");
    for (x, method) in [(-60.0, SkinMethod::Lbs), (60.0, SkinMethod::Dqs)] {
        commands.spawn((
            SinewCharacter::new(model.clone())
                .with_clip_named("Walk")
                .with_output(SinewOutput::DeformedMesh(method)),
            Transform::from_xyz(x, 0.0, 0.0),
            Visibility::default(),
            Fox,
        ));
    }
    commands.spawn((
        Camera3d::default(),
        Transform::from_xyz(0.0, 120.0, 320.0).looking_at(Vec3::new(0.0, 40.0, 0.0), Vec3::Y),
    ));
    commands.spawn((
        DirectionalLight::default(),
        Transform::from_xyz(1.0, 2.0, 1.0).looking_at(Vec3::ZERO, Vec3::Y),
    ));
}

/// Sinew's mesh entities get a material once they exist.
fn add_material(
    mut commands: Commands,
    meshes: Query<Entity, (With<SinewBounds>, Without<MeshMaterial3d<StandardMaterial>>)>,
    mut materials: ResMut<Assets<StandardMaterial>>,
) {
    for e in &meshes {
        commands
            .entity(e)
            .insert(MeshMaterial3d(materials.add(Color::srgb(0.9, 0.5, 0.2))));
    }
}

/// Space cross-fades every fox to its other clip.
fn toggle(
    keys: Res<ButtonInput<KeyCode>>,
    foxes: Query<(Entity, &sinew_bevy::AnimationPlayer), With<Fox>>,
    mut commands: Commands,
) {
    if !keys.just_pressed(KeyCode::Space) {
        return;
    }
    for (e, p) in &foxes {
        let next = if p.clip() == Some(1) { "Run" } else { "Walk" };
        commands.entity(e).sinew_cross_fade_named(next, 0.3);
    }
}
