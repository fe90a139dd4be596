//! Mutation fuzzing of every reader and configuration parser of the core.
//!
//! Each target starts from a valid file written by the core's own writers (a light-field
//! manifest and its view and depth files, a packed `.lfvr`, an HCI and a Lytro folder, an MPEG
//! camera file with its YUV textures and depth maps, a pose trace, an offline table, an RVS
//! configuration and a scene description). Each case applies one to three seeded mutations to
//! the file's bytes (bit flips, interesting bytes, deleted, repeated or truncated ranges, and in
//! text formats numbers swapped for extreme ones such as `1e308`, `-1` or `NaN`) and reads it
//! back. Every case must:
//!
//! - return, within a generous time (a hang fails the test and names the case);
//! - not panic;
//! - when it fails, name the file it read or its folder in the message;
//! - for packed files: when both the read and the full checksum verification succeed, give
//!   exactly the original samples (the checksums detect every payload change).
//!
//! `LFVR_FUZZ_CASES` sets the cases per target (default 150, a few seconds in all) and
//! `LFVR_FUZZ_SEED` the seed (default 1); a failure prints both, so `LFVR_FUZZ_SEED=S
//! LFVR_FUZZ_CASES=N cargo test -p lightfield --test fuzz` replays it.

use lightfield::io::{self, Format};
use lightfield::lightfield::AngularGrid;
use lightfield::mpeg::CameraFile;
use lightfield::stats::{SeededRng as Pcg64, seeded_rng};
use lightfield::test_support::{TempDir, museum_dataset, same_samples, two_depth_field};
use rand::RngExt;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Duration;

/// What a reader gave: `Ok` with an optional check of the value, or the error's message.
type Outcome = Result<(), String>;

struct Target {
    name: &'static str,
    /// The file the mutations go into.
    file: PathBuf,
    /// Text formats also get their numbers replaced.
    text: bool,
    /// Reads what depends on `file`; `Err` carries the message.
    read: Arc<dyn Fn() -> Outcome + Send + Sync>,
    /// Names an error must contain one of (the file, or the folder it is read through).
    names: Vec<String>,
}

fn env_usize(key: &str, default: usize) -> usize {
    std::env::var(key)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

const TOKENS: &[&str] = &[
    "1e308",
    "-1e308",
    "1e-320",
    "-1",
    "0",
    "-0",
    "NaN",
    "inf",
    "99999999999999999999",
    "18446744073709551616",
    "4294967296",
    "65536",
    "\"\"",
    "null",
    "[]",
    "{}",
    "..",
    "/",
];

const BYTES: &[u8] = &[
    0, 0xff, 0x7f, 0x80, b'0', b'9', b'-', b'.', b'e', b'"', b'\n', b' ', b'{', b']', b',',
];

/// One mutation of `data`.
fn mutate_once(data: &mut Vec<u8>, text: bool, rng: &mut Pcg64) {
    let len = data.len();
    let at = |rng: &mut Pcg64| {
        if len == 0 {
            0
        } else {
            rng.random_range(0..len)
        }
    };
    match rng.random_range(0..if text { 7 } else { 6 }) {
        0 if len > 0 => {
            let i = at(rng);
            data[i] ^= 1 << rng.random_range(0..8);
        }
        1 if len > 0 => {
            let i = at(rng);
            data[i] = BYTES[rng.random_range(0..BYTES.len())];
        }
        2 if len > 0 => {
            let i = at(rng);
            let n = rng.random_range(1..=16).min(len - i);
            data.drain(i..i + n);
        }
        3 if len > 0 => {
            let i = at(rng);
            let n = rng.random_range(1..=16).min(len - i);
            let copy = data[i..i + n].to_vec();
            data.splice(i..i, copy);
        }
        4 => data.truncate(at(rng)),
        5 => {
            let token = TOKENS[rng.random_range(0..TOKENS.len())].as_bytes();
            let i = if len == 0 {
                0
            } else {
                rng.random_range(0..=len)
            };
            data.splice(i..i, token.iter().copied());
        }
        _ => {
            // A number (a run of digits, signs, dots and exponents) replaced by a token.
            let numeric = |b: u8| b.is_ascii_digit() || b"-+.eE".contains(&b);
            let starts: Vec<usize> = (0..len)
                .filter(|&i| data[i].is_ascii_digit() && (i == 0 || !numeric(data[i - 1])))
                .collect();
            if starts.is_empty() {
                return;
            }
            let s = starts[rng.random_range(0..starts.len())];
            let e = (s..len).find(|&i| !numeric(data[i])).unwrap_or(len);
            let token = TOKENS[rng.random_range(0..TOKENS.len())].as_bytes();
            data.splice(s..e, token.iter().copied());
        }
    }
}

fn mutated(original: &[u8], text: bool, rng: &mut Pcg64) -> Vec<u8> {
    let mut data = original.to_vec();
    for _ in 0..rng.random_range(1..=3) {
        mutate_once(&mut data, text, rng);
    }
    data
}

/// Runs `read` on a thread of its own: `None` when it does not return within `limit`, the
/// panic message as `Some(Err)` when it panics.
fn run_bounded(
    read: &Arc<dyn Fn() -> Outcome + Send + Sync>,
    limit: Duration,
) -> Option<Result<Outcome, String>> {
    let (tx, rx) = std::sync::mpsc::channel();
    let read = read.clone();
    std::thread::spawn(move || {
        let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| read()));
        let _ = tx.send(result.map_err(|p| {
            p.downcast_ref::<String>()
                .cloned()
                .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_default()
        }));
    });
    rx.recv_timeout(limit).ok()
}

fn message(e: impl std::fmt::Display) -> String {
    e.to_string()
}

fn file_name(p: &Path) -> String {
    p.file_name().unwrap().to_string_lossy().into_owned()
}

/// A text-format target whose reader reads the mutated file alone.
fn text_file(name: &'static str, file: PathBuf, read: fn(&Path) -> Outcome) -> Target {
    let path = file.clone();
    Target {
        name,
        names: vec![file_name(&file)],
        file,
        text: true,
        read: Arc::new(move || read(&path)),
    }
}

/// Every target, with its fixture written under `root`.
fn targets(root: &Path) -> Vec<Target> {
    let mut out = Vec::new();
    let reader =
        |f: Box<dyn Fn() -> Outcome + Send + Sync>| -> Arc<dyn Fn() -> Outcome + Send + Sync> {
            Arc::from(f)
        };

    // A light field as a manifest folder and as a packed file.
    let lf = two_depth_field(AngularGrid::new(3, 3), 16, 8, 0.5, -0.25);
    let manifest = root.join("field");
    io::write_light_field(&manifest, &lf, Format::Manifest, true).unwrap();
    let read_manifest = {
        let dir = manifest.clone();
        reader(Box::new(move || {
            io::read_light_field(&dir).map(|_| ()).map_err(message)
        }))
    };
    let view = std::fs::read_dir(manifest.join("views"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .min()
        .unwrap();
    let depth = std::fs::read_dir(&manifest)
        .unwrap()
        .map(|e| e.unwrap().path())
        .find(|p| file_name(p).starts_with("depth"))
        .unwrap();
    for (name, file, text) in [
        ("manifest", manifest.join("lightfield.json"), true),
        ("manifest view", view, false),
        ("manifest depth", depth, false),
    ] {
        out.push(Target {
            name,
            names: vec![file_name(&file), "field".into()],
            file,
            text,
            read: read_manifest.clone(),
        });
    }
    let packed = root.join("field.lfvr");
    io::write_light_field(&packed, &lf, Format::Packed, true).unwrap();
    let original = Arc::new(io::read_light_field(&packed).unwrap());
    {
        let path = packed.clone();
        out.push(Target {
            name: "packed",
            names: vec![file_name(&packed)],
            file: packed,
            text: false,
            read: reader(Box::new(move || {
                let read = io::read_light_field(&path).map_err(message)?;
                io::verify_packed(&path).map_err(message)?;
                if same_samples(&read, &original) {
                    Ok(())
                } else {
                    Err("PASSED CHECKSUMS WITH CHANGED SAMPLES".into())
                }
            })),
        });
    }

    // An HCI scene folder: views, parameters.cfg and the ground-truth disparity.
    let hci = root.join("hci_scene");
    std::fs::create_dir_all(&hci).unwrap();
    for i in 0..9 {
        lf.view_image(i % 3, i / 3)
            .save_png(&hci.join(format!("input_Cam{i:03}.png")))
            .unwrap();
    }
    std::fs::write(
        hci.join("parameters.cfg"),
        "[intrinsics]\nfocal_length_mm = 100\nsensor_size_mm = 35\n\n[extrinsics]\n\
         num_cams_x = 3\nnum_cams_y = 3\nbaseline_mm = 90\nfocus_distance_m = 3.5\n",
    )
    .unwrap();
    let mut pfm = b"Pf\n16 8\n-1\n".to_vec();
    for i in 0..16 * 8 {
        pfm.extend_from_slice(&(i as f32 * 0.01 - 0.5).to_le_bytes());
    }
    std::fs::write(hci.join("gt_disp_lowres.pfm"), pfm).unwrap();
    let read_hci = {
        let dir = hci.clone();
        reader(Box::new(move || {
            io::read_light_field(&dir).map(|_| ()).map_err(message)
        }))
    };
    for (name, file, text) in [
        ("hci parameters.cfg", hci.join("parameters.cfg"), true),
        ("hci view", hci.join("input_Cam004.png"), false),
        ("hci disparity pfm", hci.join("gt_disp_lowres.pfm"), false),
    ] {
        out.push(Target {
            name,
            names: vec![file_name(&file), "hci_scene".into()],
            file,
            text,
            read: read_hci.clone(),
        });
    }

    // A Lytro folder of decoded views (NAME_RR_CC.png).
    let lytro = root.join("lytro_capture");
    std::fs::create_dir_all(&lytro).unwrap();
    for v in 0..3 {
        for u in 0..3 {
            lf.view_image(u, v)
                .save_png(&lytro.join(format!("cap_{:02}_{:02}.png", v + 1, u + 1)))
                .unwrap();
        }
    }
    {
        let dir = lytro.clone();
        out.push(Target {
            name: "lytro view",
            names: vec!["cap_02_02.png".into(), "lytro_capture".into()],
            file: lytro.join("cap_02_02.png"),
            text: false,
            read: reader(Box::new(move || {
                io::read_light_field(&dir).map(|_| ()).map_err(message)
            })),
        });
    }

    // An MPEG dataset: the camera file and one view's YUV texture and depth map.
    let ds = root.join("museum_ds");
    museum_dataset(&ds, 1.0 / 64.0);
    let read_ds = {
        let dir = ds.clone();
        reader(Box::new(move || {
            let d = lightfield::mvd::MvdDataset::open(&dir).map_err(message)?;
            d.load_view("v0", 0).map(|_| ()).map_err(message)
        }))
    };
    let cams = CameraFile::from_json_file(ds.join("cameras.json")).unwrap();
    let v0 = cams.camera("v0").unwrap().clone();
    let texture = ds.join(lightfield::mvd::texture_file_name(&v0));
    let depth_yuv = ds.join(lightfield::mvd::depth_file_name(&v0));
    for (name, file, text) in [
        ("camera file", ds.join("cameras.json"), true),
        ("yuv texture", texture, false),
        ("yuv depth", depth_yuv, false),
    ] {
        out.push(Target {
            name,
            names: vec![file_name(&file), "museum_ds".into()],
            file,
            text,
            read: read_ds.clone(),
        });
    }
    // An RVS synthesis configuration over that dataset.
    let config = ds.join("synth.json");
    std::fs::write(
        &config,
        r#"{
  "Version": "4.0",
  "InputCameraParameterFile": "cameras.json",
  "VirtualCameraParameterFile": "cameras.json",
  "InputCameraNames": ["v0", "v1"],
  "VirtualCameraNames": ["viewport"],
  "ViewImageNames": ["v0_texture.yuv", "v1_texture.yuv"],
  "DepthMapNames": ["v0_depth.yuv", "v1_depth.yuv"],
  "OutputFiles": ["out.png"],
  "StartFrame": 0,
  "NumberOfFrames": 1,
  "BlendingFactor": 5
}
"#,
    )
    .unwrap();
    out.push(text_file("rvs config", config, |p| {
        lightfield::mpeg::SynthesisConfig::from_json_file(p)
            .map(|_| ())
            .map_err(message)
    }));

    // A pose trace, an offline table and a scene description.
    let trace = root.join("walk.csv");
    let poses = lightfield::trace::generate_trace(&lightfield::trace::TraceSettings {
        frames: 20,
        ..Default::default()
    });
    lightfield::trace::write_pose_trace(&trace, &poses).unwrap();
    out.push(text_file("pose trace", trace, |p| {
        lightfield::trace::read_pose_trace(p)
            .map(|_| ())
            .map_err(message)
    }));
    let table_path = root.join("table.json");
    let grid = lightfield::select::offline::OfflineGrid::table_4_4();
    let views: Vec<String> = (0..6).map(|i| format!("v{i}")).collect();
    let table = lightfield::select::offline::OfflineTable::precompute(
        grid,
        "greedy",
        2,
        8,
        views,
        (0, 1),
        |v| Ok(vec![(v[0].abs() * 10.0) as usize % 6, 5]),
        &mut |_, _| {},
    )
    .unwrap();
    table.write(&table_path).unwrap();
    out.push(text_file("offline table", table_path, |p| {
        lightfield::select::offline::OfflineTable::read(p)
            .map(|_| ())
            .map_err(message)
    }));
    let scene = root.join("lab.json");
    std::fs::write(&scene, lightfield::render::Scene::lab().to_json()).unwrap();
    out.push(text_file("scene", scene, |p| {
        lightfield::render::Scene::from_json_file(p)
            .map(|_| ())
            .map_err(message)
    }));
    out
}

#[test]
fn mutated_inputs_give_clear_errors_never_panics_or_hangs() {
    let cases = env_usize("LFVR_FUZZ_CASES", 150);
    let seed = env_usize("LFVR_FUZZ_SEED", 1) as u64;
    let root = TempDir::new("fuzz");
    let mut failures = Vec::new();
    let mut rejected = 0usize;
    let all = targets(root.path());
    for (t, target) in all.iter().enumerate() {
        let original = std::fs::read(&target.file).unwrap();
        assert_eq!(
            (target.read)(),
            Ok(()),
            "{}: the unmutated fixture must read",
            target.name
        );
        for case in 0..cases {
            let mut rng =
                seeded_rng(seed.wrapping_mul(1_000_003) ^ ((t as u64) << 32 | case as u64));
            let data = mutated(&original, target.text, &mut rng);
            std::fs::write(&target.file, &data).unwrap();
            let what = format!("{} case {case} (LFVR_FUZZ_SEED={seed})", target.name);
            match run_bounded(&target.read, Duration::from_secs(60)) {
                None => {
                    failures.push(format!("{what}: did not return within 60 s"));
                    break;
                }
                Some(Err(panic)) => failures.push(format!("{what}: panicked: {panic}")),
                Some(Ok(Err(msg))) => {
                    rejected += 1;
                    if msg.contains("PASSED CHECKSUMS") {
                        failures.push(format!("{what}: {msg}"));
                    } else if !target.names.iter().any(|n| msg.contains(n.as_str())) {
                        failures.push(format!(
                            "{what}: the error names neither of {:?}: {msg}",
                            target.names
                        ));
                    }
                }
                Some(Ok(Ok(()))) => {}
            }
        }
        std::fs::write(&target.file, &original).unwrap();
    }
    eprintln!(
        "fuzz: {} targets x {cases} cases, seed {seed}: {rejected} rejected with a clear error, {} \
         failures",
        all.len(),
        failures.len()
    );
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn mutations_change_the_bytes_and_replay_from_the_seed() {
    let original = b"{\"a\": 12.5, \"b\": [1, 2, 3]}".to_vec();
    let run = |seed| {
        let mut rng = seeded_rng(seed);
        (0..50)
            .map(|_| mutated(&original, true, &mut rng))
            .collect::<Vec<_>>()
    };
    let a = run(7);
    assert_eq!(a, run(7), "the same seed gives the same cases");
    assert_ne!(a, run(8));
    let changed = a.iter().filter(|m| **m != original).count();
    assert!(
        changed >= 45,
        "only {changed} of 50 cases differ from the fixture"
    );
}
