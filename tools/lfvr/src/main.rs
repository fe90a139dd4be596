//! `lfvr`: the command-line tool of the light-field VR suite.
//!
//! Generates ground-truth light fields, converts between formats, refocuses, runs the gaze-driven
//! refocus demo and benchmarks the refocus paths. Every long step shows a progress bar on stderr;
//! results go to stdout (with `--json`, the last stdout line is one JSON object).

mod bench;
mod cli;
mod commands;
mod plot;
mod progress;
mod reproduce;

use clap::Parser;

fn main() {
    let cli = cli::Cli::parse();
    if let Err(e) = commands::run(cli) {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}
