//! The `vepic` command line.
//!
//! Exit status: 0 on success, 2 for bad input (the message names file, line
//! and field), 1 for a run that failed (the message names step and phase),
//! 130 for a run stopped by SIGINT, SIGTERM or SIGHUP (after the step in
//! progress, with its CSV rows and recording flushed).
//!
//! The commands are dispatched here; their flags are in `flags`, the run
//! in `run`, the scene check in `check` and the run's console in `console`.

mod check;
mod console;
mod flags;
mod run;

use std::process::ExitCode;

use anyhow::Context;
use clap::Parser;
use vepic::output::console::StdoutFailed;
use vepic::{Error, note};

use crate::flags::{Cli, Command};
use crate::run::Interrupted;

fn main() -> ExitCode {
    let cli = Cli::parse();
    // Headless commands step their models on this thread: as one of
    // rayon's workers it runs its share of each parallel pass instead of
    // sleeping through it (`vepic::threads`). The window steps on its own
    // thread and keeps the default pool here (no command opens the window
    // where there is a display).
    #[cfg(feature = "gui")]
    let windowed = matches!(cli.command, None | Some(Command::Gui { .. }));
    #[cfg(not(feature = "gui"))]
    let windowed = false;
    if !windowed {
        // Nothing has used rayon yet, so this cannot find a pool already
        // built; if it ever did, that pool serves as before.
        let _ = vepic::threads::join_global_pool();
    }
    let result = match cli.command {
        None => run::run_default(),
        #[cfg(feature = "gui")]
        Some(Command::Gui { scene, set }) => vepic::gui::run(
            vepic::gui::Startup { scene, overrides: set },
            vepic::gui::default_recorder(),
        ),
        Some(Command::Run(args)) => run::run(&args),
        Some(Command::Check { scene, set }) => check::check(&scene, &set),
        Some(Command::Bench {
            quick,
            out,
            scenes,
            in_process,
            timing,
            scene,
            resolutions,
            per_cell,
        }) => {
            if timing || scene.is_some() || resolutions.is_some() {
                vepic::bench::run_bench(quick, &out, scene.as_deref(), resolutions.as_deref(), per_cell)
            } else {
                let exe = if in_process {
                    Ok(None)
                } else {
                    std::env::current_exe()
                        .map(Some)
                        .context("locating the vepic binary for the bench's child runs")
                };
                exe.and_then(|exe| vepic::bench::run_sweep(quick, &out, scenes.as_deref(), exe.as_deref()))
            }
        }
        Some(Command::Sweep(args)) => vepic::sweep::run(&args),
        Some(Command::BenchCase { scene, set }) => vepic::bench::sweep::run_child(&scene, &set),
        Some(Command::Stability {
            quick,
            out,
            lid_regimes,
            steps,
        }) => {
            if lid_regimes {
                vepic::sweep::stability::run_lid_regimes(quick, steps, &out)
            } else {
                vepic::stability::run_stability(quick, &out)
            }
        }
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            if let Some(StdoutFailed(io)) = e.chain().find_map(|c| c.downcast_ref::<StdoutFailed>()) {
                if io.kind() == std::io::ErrorKind::BrokenPipe {
                    return ExitCode::SUCCESS;
                }
                note!("error: {}", error_chain(&e));
                return ExitCode::FAILURE;
            }
            note!("error: {}", error_chain(&e));
            if e.chain().any(|c| c.is::<Interrupted>()) {
                return ExitCode::from(130);
            }
            let input = e
                .chain()
                .any(|c| c.downcast_ref::<Error>().is_some_and(Error::is_input_error));
            ExitCode::from(if input { 2 } else { 1 })
        }
    }
}

/// The error and its causes, `: `-separated, each once: many errors (the
/// OS's, the Rerun SDK's) repeat their source in their own message, which
/// `{:#}` would print again.
fn error_chain(e: &anyhow::Error) -> String {
    let mut text = String::new();
    for cause in e.chain() {
        let s = cause.to_string();
        if text.contains(&s) {
            continue;
        }
        if !text.is_empty() {
            text.push_str(": ");
        }
        text.push_str(&s);
    }
    text
}
