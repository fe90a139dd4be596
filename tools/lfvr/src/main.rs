//! `lfvr`: the command-line tool of the light-field VR suite.
//!
//! Generates ground-truth light fields, converts between formats, refocuses, runs the gaze-driven
//! refocus demo and benchmarks the refocus paths. Every long step shows a progress bar on stderr;
//! results go to stdout (with `--json`, the last stdout line is one JSON object).

mod cli;
mod commands;
mod data;
mod output;
mod plot;
mod progress;

use clap::Parser;

fn main() {
    restore_default_sigpipe();
    // The core's warnings (an unknown key in a config, ...) go to stderr.
    if log::set_logger(&StderrLogger).is_ok() {
        log::set_max_level(log::LevelFilter::Warn);
    }
    // Ctrl-C (and SIGTERM, SIGHUP) ends the command at once; outputs being written are
    // temporaries until their final rename, and the handler removes them so nothing
    // half-written is left behind.
    if let Err(e) = on_interrupt(|| {
        let removed = lightfield::atomic::remove_unfinished();
        eprintln!("interrupted: removed {removed} unfinished output(s)");
        std::process::exit(130);
    }) {
        eprintln!(
            "warning: no Ctrl-C handler ({e}); an interrupted write may leave a NAME.tmp-* file"
        );
    }
    let cli = cli::Cli::parse();
    if let Err(e) = run(cli) {
        eprintln!("error: {}", message(&e));
        std::process::exit(1);
    }
}

/// Runs `handler` on a thread of its own at the first SIGINT, SIGTERM or SIGHUP.
#[cfg(unix)]
fn on_interrupt(handler: impl FnOnce() + Send + 'static) -> std::io::Result<()> {
    use signal_hook::consts::{SIGHUP, SIGINT, SIGTERM};
    let mut signals = signal_hook::iterator::Signals::new([SIGINT, SIGTERM, SIGHUP])?;
    std::thread::Builder::new()
        .name("lfvr-signals".into())
        .spawn(move || {
            if signals.forever().next().is_some() {
                handler();
            }
        })?;
    Ok(())
}

/// Runs `handler` at the first Ctrl-C.
#[cfg(not(unix))]
fn on_interrupt(handler: impl FnOnce() + Send + 'static) -> std::io::Result<()> {
    let handler = std::sync::Mutex::new(Some(handler));
    ctrlc::set_handler(move || {
        if let Some(h) = handler.lock().ok().and_then(|mut h| h.take()) {
            h();
        }
    })
    .map_err(std::io::Error::other)
}

/// Prints the core's warnings and errors to stderr, as `warning: ...`.
struct StderrLogger;

impl log::Log for StderrLogger {
    fn enabled(&self, metadata: &log::Metadata) -> bool {
        metadata.level() <= log::Level::Warn
    }

    fn log(&self, record: &log::Record) {
        if self.enabled(record.metadata()) {
            let level = match record.level() {
                log::Level::Error => "error",
                _ => "warning",
            };
            eprintln!("{level}: {}", record.args());
        }
    }

    fn flush(&self) {}
}

/// Lets a closed stdout (`lfvr info X | head -1`) end the process quietly, as it does other
/// command-line tools, instead of a panic in `println!`. Rust ignores SIGPIPE by default.
fn restore_default_sigpipe() {
    #[cfg(unix)]
    // SAFETY: called first in `main`, before any thread exists; SIG_DFL is a valid handler.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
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

/// Runs the parsed command line.
fn run(cli: cli::Cli) -> anyhow::Result<()> {
    use cli::{Bench, Command, Generate, Offline, Reproduce};
    use commands::{
        bench, bench_focus, depth, generate, lightfield, reproduce_refocus, reproduce_selection,
        select, synth,
    };
    match cli.command {
        Command::Generate(Generate::Lightfield(args)) => generate::light_field(&args),
        Command::Generate(Generate::Trace(args)) => generate::trace(&args),
        Command::Generate(Generate::Mvd(args)) => generate::mvd(&args),
        Command::Generate(Generate::Target(args)) => generate::target(&args),
        Command::Generate(Generate::Rig(args)) => generate::rig(&args),
        Command::Generate(Generate::Scene(args)) => generate::scene(&args),
        Command::Refocus(args) => lightfield::refocus(&args),
        Command::Convert(args) => lightfield::convert(&args),
        Command::Info(args) => lightfield::info(&args),
        Command::EstimateDepth(args) => depth::estimate(&args),
        Command::EvalDepth(args) => depth::eval(&args),
        Command::Demo(args) => lightfield::demo(&args),
        Command::Select(args) => select::select(&args),
        Command::Offline(Offline::Build(args)) => select::offline_build(&args),
        Command::Offline(Offline::Merge(args)) => select::offline_merge(&args),
        Command::Synth(args) => synth::synth(&args),
        Command::Metrics(args) => synth::metrics(&args),
        Command::Bench(Bench::Refocus(args)) => bench::refocus(&args),
        Command::Bench(Bench::Select(args)) => bench::select(&args),
        Command::Bench(Bench::Synth(args)) => bench::synth(&args),
        Command::Bench(Bench::Depth(args)) => bench::depth(&args),
        Command::Bench(Bench::Focus(args)) => bench_focus::focus(&args),
        Command::Reproduce(Reproduce::Selection(args)) => reproduce_selection::selection(&args),
        Command::Reproduce(Reproduce::Refocus(args)) => reproduce_refocus::refocus(&args),
        Command::Reproduce(Reproduce::Depth(args)) => depth::reproduce(&args),
    }
}
