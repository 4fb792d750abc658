//! The `sinew` command-line tool. Each subcommand lives in its own module with an `Args`
//! struct (clap) and a `run` function; `main` only parses and dispatches.

#![forbid(unsafe_code)]

use clap::{Parser, Subcommand};

mod bake;
mod camera_path;
mod demo;
mod demo_arms;
mod demo_crowd;
mod demo_gpu;
mod demo_lattice_warp;
mod gen_assets;
mod gen_material_assets;
mod inspect;
mod register;
mod render;
mod retarget;
mod simulate;
mod warp;
mod weights;

/// Sinew: a real-time deformation runtime.
#[derive(Parser)]
#[command(name = "sinew", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run the built-in demo (twist/bent arm LBS vs DQS, crowd, lattice, warp) into out/demo/.
    Demo(demo::Args),
    /// Simulate many characters headless and report per-stage timings.
    Simulate(simulate::Args),
    /// Sample a clip of a glTF model and write the deformed meshes (JSON or glb).
    Bake(bake::Args),
    /// Print a glTF model's nodes, meshes, skins, clips and morph targets.
    Inspect(inspect::Args),
    /// Warp an image with moving least squares (or BBW) handles.
    Warp(warp::Args),
    /// Compute skin weights (bone heat) for a model.
    Weights(weights::Args),
    /// Render a model offscreen to a PNG (needs a GPU adapter).
    Render(render::Args),
    /// Regenerate the project's own assets under assets/.
    GenAssets(gen_assets::Args),
    /// Retarget a clip onto another model's skeleton and write a GLB.
    Retarget(retarget::Args),
    /// Find the rigid transform between two meshes or point sets (Horn fit or ICP).
    Register(register::Args),
}

fn main() -> anyhow::Result<()> {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_env("SINEW_LOG")
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn")),
        )
        .with_writer(std::io::stderr)
        .init();
    match Cli::parse().command {
        Command::Demo(a) => demo::run(a),
        Command::Simulate(a) => simulate::run(a),
        Command::Bake(a) => bake::run(a),
        Command::Inspect(a) => inspect::run(a),
        Command::Warp(a) => warp::run(a),
        Command::Weights(a) => weights::run(a),
        Command::Render(a) => render::run(a),
        Command::GenAssets(a) => gen_assets::run(a),
        Command::Retarget(a) => retarget::run(a),
        Command::Register(a) => register::run(a),
    }
}
