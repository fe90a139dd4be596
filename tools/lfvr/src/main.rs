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
mod reproduce_refocus;

use clap::Parser;

fn main() {
    let cli = cli::Cli::parse();
    if let Err(e) = commands::run(cli) {
        eprintln!("error: {}", message(&e));
        std::process::exit(1);
    }
}

/// The error and its causes, `: `-separated, leaving out a cause whose text the message
/// already holds (our file errors print their OS error themselves).
fn message(e: &anyhow::Error) -> String {
    e.chain().fold(String::new(), |mut msg, cause| {
        let text = cause.to_string();
        if !msg.contains(&text) {
            if !msg.is_empty() {
                msg.push_str(": ");
            }
            msg.push_str(&text);
        }
        msg
    })
}
