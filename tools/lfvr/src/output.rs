//! Writing results: the guards that never overwrite an input, whole-or-nothing result folders
//! and report printing.

use anyhow::{Context, Result, bail};
use lightfield::RgbImage;
use lightfield::io::{self};
use std::path::{Path, PathBuf};

/// Fails when `path` exists and `--force` was not given: inputs are never overwritten.
pub(crate) fn refuse_existing(path: &Path, force: bool) -> Result<()> {
    if path.exists() && !force {
        bail!(
            "{} exists: choose another output or pass --force to replace it",
            path.display()
        );
    }
    Ok(())
}

/// Refuses, even with `--force`, an output that is one of the inputs, lies inside an input
/// folder or is a folder that contains an input (compared as absolute paths with links resolved, so `o/./in.lfvr` is `o/in.lfvr`).
pub(crate) fn refuse_inputs_as_output(output: &Path, inputs: &[&Path]) -> Result<()> {
    // The longest existing ancestor resolved, the rest appended: outputs need not exist yet.
    let resolve = |p: &Path| -> PathBuf {
        let mut rest = Vec::new();
        let mut at = p.to_path_buf();
        loop {
            if let Ok(c) = at.canonicalize() {
                return rest.iter().rev().fold(c, |acc, part| acc.join(part));
            }
            match (at.parent(), at.file_name()) {
                (Some(parent), Some(name)) => {
                    rest.push(name.to_os_string());
                    at = if parent.as_os_str().is_empty() {
                        PathBuf::from(".")
                    } else {
                        parent.to_path_buf()
                    };
                }
                _ => return p.to_path_buf(),
            }
        }
    };
    let out = resolve(output);
    for input in inputs {
        let i = resolve(input);
        if out == i || out.starts_with(&i) || i.starts_with(&out) {
            bail!(
                "{} {} {}: choose another output (inputs are never overwritten)",
                output.display(),
                if out == i {
                    "is the input"
                } else if out.starts_with(&i) {
                    "is inside the input"
                } else {
                    "contains the input"
                },
                input.display()
            );
        }
    }
    Ok(())
}

/// One output of [`write_outputs`]: its path and its writer.
pub(crate) type Output<'a> = (PathBuf, Box<dyn FnOnce(&Path) -> Result<()> + 'a>);

/// Writes a command's several files so that they land together or not at all
/// ([`lightfield::atomic::write_together`]); an error names the output it was writing.
pub(crate) fn write_outputs(outputs: Vec<Output<'_>>) -> Result<()> {
    let outputs: Vec<Output<'_>> = outputs
        .into_iter()
        .map(|(path, write)| -> Output<'_> {
            let name = path.clone();
            (
                path,
                Box::new(move |staged: &Path| {
                    write(staged).with_context(|| format!("writing {}", name.display()))
                }),
            )
        })
        .collect();
    lightfield::atomic::write_together(outputs)
}

/// Writes an RGB image as PNG (8-bit) or EXR (float) by the file's extension.
pub(crate) fn write_rgb_image(path: &Path, img: &RgbImage) -> Result<()> {
    if path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("exr"))
    {
        io::write_rgb_exr(path, img)?;
    } else {
        img.save_png(path)?;
    }
    Ok(())
}

/// Prints an experiment's report and where it was written.
pub(crate) fn print_report(report: &str, out: &Path, elapsed_s: f64) {
    println!("{report}");
    println!(
        "wrote {} ({elapsed_s:.0} s)",
        out.join("report.md").display()
    );
}

/// Refuses an existing output folder without `--force` (checked before any work).
pub(crate) fn check_out(out: &Path, force: bool) -> Result<()> {
    if out.exists() && !force {
        bail!(
            "{} exists: choose another --out or pass --force to replace it",
            out.display()
        );
    }
    Ok(())
}

/// Writes an experiment's folder whole or not at all: `summary.json`, the text files, then
/// what `rest` writes (tables, plots).
pub(crate) fn write_results(
    out: &Path,
    force: bool,
    summary: &serde_json::Value,
    texts: &[(&str, &str)],
    rest: impl FnOnce(&Path) -> Result<()>,
) -> Result<()> {
    lightfield::atomic::write_dir_with(out, force, |dir| {
        let io = |e: anyhow::Error| lightfield::LfError::Invalid(format!("{e:#}"));
        let json = serde_json::to_string_pretty(summary).map_err(|e| io(e.into()))?;
        lightfield::atomic::write_file(&dir.join("summary.json"), json.as_bytes())?;
        for (name, text) in texts {
            lightfield::atomic::write_file(&dir.join(name), text.as_bytes())?;
        }
        rest(dir).map_err(io)
    })
    .with_context(|| format!("writing the results to {}", out.display()))
}
