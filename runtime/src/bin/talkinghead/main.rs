//! The `talkinghead` command-line tool.
//!
//! Every subcommand lives in its own module; errors are printed with their cause and the process
//! exits with status 1 (2 for usage errors, from clap). Nothing a user passes may panic.

mod font;
mod model_cmd;
mod params_cmd;
mod play_cmd;
mod plot;
mod progress;
mod render_cmd;
mod say_cmd;
mod still_cmd;
mod train_cmd;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(
    name = "talkinghead",
    version,
    about = "Talking-head synthesis: articulatory face and tongue model"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Speak a sentence: eSpeak NG audio, coarticulated articulation, rendered video with the audio.
    Say(say_cmd::SayArgs),
    /// Play speech live on the audio clock (TEXT, or --phonemes FILE --audio WAV), rendering each frame for the presented sample.
    Play(play_cmd::PlayArgs),
    /// Inspect, export, import and pose models.
    #[command(subcommand)]
    Model(model_cmd::ModelCmd),
    /// Render phoneme labels or a parameter track to frames (PNG sequence, Y4M, raw RGBA, MP4).
    Render(render_cmd::RenderArgs),
    /// Render one pose to a PNG file (offscreen, on the GPU or Mesa's software Vulkan).
    Still(still_cmd::StillArgs),
    /// Turn phoneme labels into a coarticulated parameter track (with measures and a plot).
    Params(params_cmd::ParamsArgs),
    /// Fit a coarticulation mapping to parameter tracks and their labels.
    Train(train_cmd::TrainArgs),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Say(args) => say_cmd::run(args),
        Command::Play(args) => play_cmd::run(args),
        Command::Model(cmd) => model_cmd::run(cmd),
        Command::Render(args) => render_cmd::run(args),
        Command::Still(args) => still_cmd::run(args),
        Command::Params(args) => params_cmd::run(args),
        Command::Train(args) => train_cmd::run(args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("talkinghead: error: {e}");
            ExitCode::FAILURE
        }
    }
}
