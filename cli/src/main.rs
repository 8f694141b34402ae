//! The `talkinghead` command-line tool.
//!
//! Every subcommand lives in its own module; errors are printed with their cause and the process
//! exits with status 1 (2 for usage errors, from clap). Nothing a user passes may panic.
//! Text goes to stdout through [`stdout`] (never `println!`, which panics on a closed or full
//! stdout): a closed pipe ends the output quietly, a full disk is an error naming stdout.
#![deny(clippy::print_stdout)]

mod anim_out;
mod behaviour_args;
mod evaluate_cmd;
mod fit_cmd;
mod font;
mod model_cmd;
mod params_cmd;
mod play_cmd;
mod plot;
mod progress;
mod render_cmd;
mod resynth_render;
mod say_cmd;
mod signals;
mod stdout;
mod still_cmd;
mod train_cmd;
mod video_args;
mod weights_args;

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
    /// Score a mapping against measured articulography (EMA) of labelled utterances.
    Evaluate(evaluate_cmd::EvaluateArgs),
    /// Simulate a speaker's marker and EMA recordings of the paper's corpora.
    Simulate(fit_cmd::SimulateArgs),
    /// Fit the model to marker and/or EMA recordings (sections 4.1-4.3).
    Resynth(fit_cmd::ResynthArgs),
    /// Face-tongue correlation (section 5, Table 1).
    Correlate(fit_cmd::CorrelateArgs),
}

/// Without `XDG_RUNTIME_DIR` the Vulkan loader prints a harmless but alarming error line on
/// every start; give it a private directory (only when unset, before any thread starts).
fn quiet_vulkan_loader() {
    if std::env::var_os("XDG_RUNTIME_DIR").is_none() {
        let user = std::env::var("USER").unwrap_or_else(|_| "user".to_string());
        let dir = std::env::temp_dir().join(format!("talkinghead-runtime-{user}"));
        if std::fs::create_dir_all(&dir).is_ok() {
            #[cfg(unix)]
            {
                use std::os::unix::fs::PermissionsExt;
                let _ = std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o700));
            }
            std::env::set_var("XDG_RUNTIME_DIR", &dir);
        }
    }
}

fn main() -> ExitCode {
    quiet_vulkan_loader();
    signals::install();
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        // `--help` and `--version` print to stdout: through the writer that never panics.
        Err(e) if !e.use_stderr() => {
            stdout::out!("{}", e.render());
            return finish(Ok(()));
        }
        Err(e) => e.exit(),
    };
    let result = match cli.command {
        Command::Say(args) => say_cmd::run(args),
        Command::Play(args) => play_cmd::run(args),
        Command::Model(cmd) => model_cmd::run(cmd),
        Command::Params(args) => params_cmd::run(args),
        Command::Train(args) => train_cmd::run(args),
        Command::Evaluate(args) => evaluate_cmd::run(args),
        Command::Still(args) => still_cmd::run(args),
        Command::Render(args) => render_cmd::run(args),
        Command::Simulate(a) => fit_cmd::simulate_cmd(a),
        Command::Resynth(a) => fit_cmd::resynth_cmd(a),
        Command::Correlate(a) => fit_cmd::correlate_cmd(a),
    };
    finish(result)
}

/// The exit status of a command's result, after flushing stdout: 0, or 1 with the error
/// printed; a video stream to a closed stdout pipe (`--out - | head -c 100`) ends quietly with
/// 141, the status of a process ended by SIGPIPE.
fn finish(result: talkinghead::Result<()>) -> ExitCode {
    let flushed = stdout::finish();
    match result {
        Err(talkinghead::Error::Io { path, source })
            if path.as_os_str() == "<stdout>"
                && source.kind() == std::io::ErrorKind::BrokenPipe =>
        {
            ExitCode::from(141)
        }
        Err(e) => {
            eprintln!("talkinghead: error: {e}");
            ExitCode::FAILURE
        }
        Ok(()) => match flushed {
            Ok(()) => ExitCode::SUCCESS,
            Err(e) => {
                eprintln!("talkinghead: error: {e}");
                ExitCode::FAILURE
            }
        },
    }
}
