//! End-to-end runs of the `lfvr` binary on small generated light fields.

use lightfield::test_support::TempDir;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// A fresh scratch folder, removed when the test ends (pass or fail).
fn tmp(name: &str) -> TempDir {
    TempDir::new(&format!("cli-{name}"))
}

fn lfvr(cache: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_lfvr"))
        .args(args)
        .env("LFVR_CACHE_DIR", cache)
        .output()
        .expect("run lfvr")
}

fn ok(out: &Output) -> String {
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    assert!(
        out.status.success(),
        "lfvr failed: {}\n{stdout}",
        String::from_utf8_lossy(&out.stderr)
    );
    stdout
}

fn last_json(stdout: &str) -> serde_json::Value {
    serde_json::from_str(stdout.lines().last().expect("output")).expect("JSON last line")
}

fn png_samples(path: &Path) -> Vec<u8> {
    let dec = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).unwrap()));
    let mut r = dec.read_info().unwrap();
    let mut buf = vec![0; r.output_buffer_size().unwrap()];
    let info = r.next_frame(&mut buf).unwrap();
    buf.truncate(info.buffer_size());
    buf
}

fn png_size(path: &Path) -> (u32, u32) {
    let bytes = std::fs::read(path).unwrap();
    assert_eq!(&bytes[1..4], b"PNG", "{} is not a PNG", path.display());
    let w = u32::from_be_bytes(bytes[16..20].try_into().unwrap());
    let h = u32::from_be_bytes(bytes[20..24].try_into().unwrap());
    (w, h)
}

#[test]
fn generate_info_refocus_convert() {
    let dir = tmp("pipeline");
    let lf = dir.join("lab_lf");
    let lf_s = lf.to_str().unwrap();
    ok(&lfvr(
        &dir,
        &[
            "generate",
            "lightfield",
            "--grid",
            "3x3",
            "--size",
            "96x48",
            "-o",
            lf_s,
        ],
    ));
    assert!(lf.join("lightfield.json").exists());

    let info = ok(&lfvr(&dir, &["info", lf_s]));
    assert!(
        info.contains("3x3 views") && info.contains("96x48"),
        "{info}"
    );

    let png = dir.join("focus.png");
    let out = ok(&lfvr(
        &dir,
        &[
            "refocus",
            lf_s,
            "--depth",
            "1.5",
            "-o",
            png.to_str().unwrap(),
        ],
    ));
    assert!(out.contains("slope"), "{out}");
    assert_eq!(png_size(&png), (96, 48));
    // --pixel focuses at the depth under the pixel: the same image as --slope with the slope it
    // reports, and a different one from another slope.
    let png2 = dir.join("pixel.png");
    let out = ok(&lfvr(
        &dir,
        &[
            "refocus",
            lf_s,
            "--pixel",
            "48,24",
            "-o",
            png2.to_str().unwrap(),
        ],
    ));
    let slope = out
        .split("at slope ")
        .nth(1)
        .unwrap()
        .split(' ')
        .next()
        .unwrap()
        .to_string();
    let png3 = dir.join("slope.png");
    ok(&lfvr(
        &dir,
        &[
            "refocus",
            lf_s,
            "--slope",
            &slope,
            "-o",
            png3.to_str().unwrap(),
        ],
    ));
    assert_eq!(std::fs::read(&png2).unwrap(), std::fs::read(&png3).unwrap());
    let png5 = dir.join("other.png");
    let other = format!("{}", slope.parse::<f64>().unwrap() + 1.0);
    ok(&lfvr(
        &dir,
        &[
            "refocus",
            lf_s,
            "--slope",
            &other,
            "-o",
            png5.to_str().unwrap(),
        ],
    ));
    assert_ne!(std::fs::read(&png2).unwrap(), std::fs::read(&png5).unwrap());
    // The reference path writes the fast path's 8-bit image to within one level (the fast path
    // is fixed point for 8-bit views, within half a level before rounding).
    let png6 = dir.join("reference.png");
    let args = [
        "refocus",
        lf_s,
        "--slope",
        &slope,
        "--reference",
        "-o",
        png6.to_str().unwrap(),
    ];
    ok(&lfvr(&dir, &args));
    let (fast, reference) = (png_samples(&png3), png_samples(&png6));
    assert_eq!(fast.len(), reference.len());
    let worst = fast
        .iter()
        .zip(&reference)
        .map(|(a, b)| a.abs_diff(*b))
        .max()
        .unwrap();
    assert!(
        worst <= 1,
        "fast and reference PNGs differ by {worst} levels"
    );

    let packed = dir.join("lab.lfvr");
    ok(&lfvr(
        &dir,
        &["convert", lf_s, "-o", packed.to_str().unwrap()],
    ));
    let info2 = ok(&lfvr(&dir, &["info", packed.to_str().unwrap()]));
    assert!(info2.contains("Packed"), "{info2}");
    // --verify checks every view's checksum, and names a corrupt view.
    let verified = ok(&lfvr(&dir, &["info", "--verify", packed.to_str().unwrap()]));
    assert!(verified.contains("9 views verified"), "{verified}");
    let mut raw = std::fs::read(&packed).unwrap();
    // The last byte of the last view (2, 2).
    let views_end = {
        let json_len = u32::from_le_bytes(raw[12..16].try_into().unwrap()) as usize;
        let header: serde_json::Value = serde_json::from_slice(&raw[24..24 + json_len]).unwrap();
        (header["views"]["offset"].as_u64().unwrap() + header["views"]["bytes"].as_u64().unwrap())
            as usize
    };
    raw[views_end - 1] ^= 1;
    let corrupt = dir.join("corrupt.lfvr");
    std::fs::write(&corrupt, &raw).unwrap();
    let e = lfvr(&dir, &["info", "--verify", corrupt.to_str().unwrap()]);
    assert!(!e.status.success());
    assert!(
        String::from_utf8_lossy(&e.stderr).contains("view (2, 2)"),
        "{}",
        String::from_utf8_lossy(&e.stderr)
    );
    // Same light field, same refocus.
    let png4 = dir.join("focus_packed.png");
    ok(&lfvr(
        &dir,
        &[
            "refocus",
            packed.to_str().unwrap(),
            "--depth",
            "1.5",
            "-o",
            png4.to_str().unwrap(),
        ],
    ));
    assert_eq!(std::fs::read(&png).unwrap(), std::fs::read(&png4).unwrap());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn bad_input_is_a_clear_error_and_outputs_are_not_overwritten() {
    let dir = tmp("bad");
    let missing = dir.join("nope");
    let out = lfvr(
        &dir,
        &[
            "refocus",
            missing.to_str().unwrap(),
            "--slope",
            "0",
            "-o",
            "x.png",
        ],
    );
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("nope"), "error does not name the input: {err}");

    let target = dir.join("existing");
    std::fs::create_dir_all(&target).unwrap();
    std::fs::write(target.join("keep.txt"), "mine").unwrap();
    let out = lfvr(
        &dir,
        &[
            "generate",
            "lightfield",
            "--grid",
            "2x2",
            "--size",
            "8x4",
            "-o",
            target.to_str().unwrap(),
        ],
    );
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--force"));
    assert_eq!(
        std::fs::read_to_string(target.join("keep.txt")).unwrap(),
        "mine"
    );

    // The core refuses absurd sizes before rendering anything.
    let y = dir.join("y");
    let args = [
        "generate",
        "lightfield",
        "--grid",
        "100x100",
        "-o",
        y.to_str().unwrap(),
    ];
    let out = lfvr(&dir, &args);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("exceeds the limit"));
    assert!(!y.exists());
    // Non-finite slopes are refused, and nothing is written.
    let small = dir.join("small");
    ok(&lfvr(
        &dir,
        &[
            "generate",
            "lightfield",
            "--grid",
            "2x2",
            "--size",
            "8x4",
            "-o",
            small.to_str().unwrap(),
        ],
    ));
    let z = dir.join("z.png");
    let args = [
        "refocus",
        small.to_str().unwrap(),
        "--slope",
        "NaN",
        "-o",
        z.to_str().unwrap(),
    ];
    let out = lfvr(&dir, &args);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("slope"));
    assert!(!z.exists());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn demo_and_bench_report_json() {
    let dir = tmp("demo");
    let out_dir = dir.join("demo");
    let stdout = ok(&lfvr(
        &dir,
        &[
            "demo",
            "--grid",
            "3x3",
            "--size",
            "128x64",
            "--samples",
            "12",
            "--cache-size",
            "6",
            "-o",
            out_dir.to_str().unwrap(),
            "--json",
        ],
    ));
    let j = last_json(&stdout);
    assert_eq!(
        j["requests"].as_u64().unwrap() + j["skipped_no_depth"].as_u64().unwrap(),
        12
    );
    let hr = j["hit_rate"].as_f64().unwrap();
    assert!((0.0..=1.0).contains(&hr));
    assert!(out_dir.join("report.md").exists() && out_dir.join("requests.csv").exists());
    assert_eq!(png_size(&out_dir.join("depth.png")), (128, 64));

    let stdout = ok(&lfvr(
        &dir,
        &[
            "bench",
            "refocus",
            "--grid",
            "3x3",
            "--size",
            "128x64",
            "--runs",
            "1",
            "--cache-size",
            "4",
            "--json",
        ],
    ));
    let j = last_json(&stdout);
    for key in [
        "stream_ms",
        "reference_ms",
        "full_ms",
        "full_alloc_ms",
        "full_f32_ms",
        "viewport_ms",
        "hit_ms",
        "cache_build_ms",
    ] {
        assert!(j[key].as_f64().unwrap() >= 0.0, "{key}: {j}");
    }
    assert_eq!(j["grid"], serde_json::json!([3, 3]));
    assert_eq!(j["size"], serde_json::json!([128, 64]));
    let (err, bound) = (
        j["max_abs_err"].as_f64().unwrap(),
        j["error_bound"].as_f64().unwrap(),
    );
    assert!(err <= bound && bound <= 0.5 / 255.0 + 1e-9, "{err} {bound}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn generate_trace_writes_the_rvs_csv() {
    let dir = tmp("trace");
    let csv = dir.join("trace.csv");
    let args = [
        "generate",
        "trace",
        "--frames",
        "300",
        "--seed",
        "3",
        "--centre",
        "0,0,1.65",
        "-o",
        csv.to_str().unwrap(),
    ];
    ok(&lfvr(&dir, &args));
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("X,Y,Z,Yaw,Pitch,Roll"));
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), 300);
    assert!(
        rows.iter().all(|r| r.len() == 6
            && (r[2] - 1.65).abs() <= 0.05 + 1e-9
            && r[3].abs() <= 45.0 + 1e-9)
    );
    // Without --force an existing trace is kept.
    assert!(!lfvr(&dir, &args).status.success());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn generate_scene_writes_the_built_in_scene_as_json() {
    let dir = tmp("scene");
    let out = dir.join("museum.json");
    ok(&lfvr(
        &dir,
        &["generate", "scene", "museum", "-o", out.to_str().unwrap()],
    ));
    let scene = lightfield::render::Scene::from_json_file(&out).unwrap();
    assert_eq!(Some(scene), lightfield::render::Scene::by_name("museum"));
    let again = lfvr(
        &dir,
        &["generate", "scene", "lab", "-o", out.to_str().unwrap()],
    );
    assert!(
        !again.status.success(),
        "an existing file is kept without --force"
    );
    let bad = lfvr(
        &dir,
        &[
            "generate",
            "scene",
            "nope",
            "-o",
            dir.join("n.json").to_str().unwrap(),
        ],
    );
    let e = String::from_utf8_lossy(&bad.stderr);
    assert!(
        !bad.status.success() && e.contains("lab, planes, museum"),
        "{e}"
    );
    assert!(!dir.join("n.json").exists());
}

#[test]
fn generate_mvd_writes_an_mpeg_dataset() {
    let dir = tmp("mvd");
    let out = dir.join("museum");
    // The built-in Museum-like rig as a camera file, read back through --cameras.
    let cameras = dir.join("cameras.json");
    let stdout = ok(&lfvr(
        &dir,
        &["generate", "rig", "-o", cameras.to_str().unwrap()],
    ));
    assert!(stdout.contains("24 source cameras"), "{stdout}");
    let rig = lightfield::mpeg::CameraFile::from_json_file(&cameras).unwrap();
    assert_eq!(rig, lightfield::mpeg::RigLayout::Museum.default_file());
    assert!(
        !lfvr(&dir, &["generate", "rig", "-o", cameras.to_str().unwrap()])
            .status
            .success(),
        "an existing camera file is kept without --force"
    );
    let args = [
        "generate",
        "mvd",
        "--cameras",
        cameras.to_str().unwrap(),
        "--scale",
        "0.0625",
        "--views",
        "v0,v5",
        "--previews",
        "-o",
        out.to_str().unwrap(),
    ];
    ok(&lfvr(&dir, &args));
    for f in [
        "cameras.json",
        "v0_texture_128x128_yuv420p10le.yuv",
        "v0_depth_128x128_yuv420p10le.yuv",
        "v5_texture_128x128_yuv420p10le.yuv",
    ] {
        assert!(out.join(f).exists(), "{f} missing");
    }
    // 10-bit 4:2:0: 1.5 * W * H samples of 2 bytes.
    let len = std::fs::metadata(out.join("v0_texture_128x128_yuv420p10le.yuv"))
        .unwrap()
        .len();
    assert_eq!(len, 128 * 128 * 3);
    assert_eq!(png_size(&out.join("previews/v0.png")), (128, 128));
    // Select views for a pose 10 cm off the rig centre; every algorithm answers, the optimum
    // is never beaten and all views cover at least as much.
    let mut cov = std::collections::HashMap::new();
    for algo in ["greedy", "optimal", "importance", "geometry", "all"] {
        let args = [
            "select",
            "--dataset",
            out.to_str().unwrap(),
            "--pose",
            "0.1,0,0,-20,10,0",
            "--algo",
            algo,
            "-k",
            "1",
            "-d",
            "2",
            "--json",
        ];
        let j = last_json(&ok(&lfvr(&dir, &args)));
        assert_eq!(j["algo"], algo);
        let c = j["coverage"].as_f64().unwrap();
        assert!((0.0..=100.0).contains(&c));
        cov.insert(algo, c);
    }
    assert!(cov["optimal"] >= cov["greedy"] && cov["optimal"] >= cov["importance"]);
    assert!(cov["all"] >= cov["optimal"]);
    let masks = dir.join("masks");
    let args = [
        "select",
        "--dataset",
        out.to_str().unwrap(),
        "--pose",
        "0,0,0,0,0,0",
        "--masks",
        masks.to_str().unwrap(),
    ];
    ok(&lfvr(&dir, &args));
    assert_eq!(png_size(&masks.join("v0.png")), (16, 16));
    let png = std::fs::read(masks.join("v0.png")).unwrap();
    assert_eq!((png[24], png[25]), (1, 0), "a 1-bit greyscale PNG");
    // The mask folder is an output like any other: replaced only with --force, whole.
    std::fs::write(masks.join("stale.png"), b"old").unwrap();
    let again = lfvr(&dir, &args);
    assert!(!again.status.success() && String::from_utf8_lossy(&again.stderr).contains("--force"));
    assert!(masks.join("stale.png").exists());
    ok(&lfvr(&dir, &[args.as_slice(), &["--force"]].concat()));
    assert!(masks.join("v0.png").is_file() && !masks.join("stale.png").exists());
    // Never into the dataset.
    let inside = out.join("masks");
    let e = lfvr(
        &dir,
        &[&args[..args.len() - 1], &[inside.to_str().unwrap()]].concat(),
    );
    assert!(!e.status.success() && String::from_utf8_lossy(&e.stderr).contains("inside the input"));
    // The ground-truth target at v0's own pose is v0's view (up to the dataset's YUV 4:2:0).
    let file: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("cameras.json")).unwrap()).unwrap();
    let centre: Vec<f64> = file["BoundingBox_center"]
        .as_array()
        .map(|a| a.iter().map(|v| v.as_f64().unwrap()).collect())
        .unwrap_or(vec![0.0; 3]);
    let v0 = file["cameras"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["Name"] == "v0")
        .unwrap();
    let p = |k: &str, i: usize| v0[k][i].as_f64().unwrap();
    let pose = format!(
        "{},{},{},{},{},{}",
        p("Position", 0) - centre[0],
        p("Position", 1) - centre[1],
        p("Position", 2) - centre[2],
        p("Rotation", 0),
        p("Rotation", 1),
        p("Rotation", 2)
    );
    let target = dir.join("target.png");
    let target_depth = dir.join("target.exr");
    let args = [
        "generate",
        "target",
        "--dataset",
        out.to_str().unwrap(),
        "--pose",
        &pose,
        "--depth",
        target_depth.to_str().unwrap(),
        "-o",
        target.to_str().unwrap(),
    ];
    ok(&lfvr(&dir, &args));
    let read = |path: &Path| {
        let (w, h, px) = lightfield::io::read_view_image(path).unwrap();
        let lightfield::io::ViewSamples::U8(px) = px else {
            panic!("8-bit PNG expected")
        };
        lightfield::RgbImage {
            width: w,
            height: h,
            data: px.iter().map(|&b| b as f32 / 255.0).collect(),
        }
    };
    // Compared in luma: 4:2:0 halves the chroma resolution of the dataset's finely textured
    // 128 x 128 views, luma is kept at full resolution (10 bits).
    let luma = |img: &lightfield::RgbImage| lightfield::RgbImage {
        width: img.width,
        height: img.height,
        data: img
            .data
            .chunks_exact(3)
            .flat_map(|p| [0.2126 * p[0] + 0.7152 * p[1] + 0.0722 * p[2]; 3])
            .collect(),
    };
    let psnr = luma(&read(&target)).psnr(&luma(&read(&out.join("previews/v0.png"))));
    assert!(psnr > 35.0, "target at v0's pose vs v0 (luma): {psnr} dB");
    assert!(target_depth.exists());
    // Outputs are never overwritten without --force.
    assert!(!lfvr(&dir, &args).status.success());
    // An unknown camera is an error that names it, and nothing is written.
    let bad = dir.join("bad");
    let args = [
        "generate",
        "mvd",
        "--cameras",
        cameras.to_str().unwrap(),
        "--views",
        "v99",
        "-o",
        bad.to_str().unwrap(),
    ];
    let r = lfvr(&dir, &args);
    assert!(!r.status.success() && String::from_utf8_lossy(&r.stderr).contains("v99"));
    assert!(!bad.exists());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn offline_shards_merge_and_serve_lookups() {
    let dir = tmp("offline");
    let ds = dir.join("museum");
    // No --cameras: the built-in Museum-like rig.
    ok(&lfvr(
        &dir,
        &[
            "generate",
            "mvd",
            "--scale",
            "0.03125",
            "-o",
            ds.to_str().unwrap(),
        ],
    ));
    let parts: Vec<PathBuf> = (0..2).map(|i| dir.join(format!("part{i}.json"))).collect();
    for (i, p) in parts.iter().enumerate() {
        let shard = format!("{i}/2");
        ok(&lfvr(
            &dir,
            &[
                "offline",
                "build",
                "--dataset",
                ds.to_str().unwrap(),
                "-d",
                "16",
                "--shard",
                &shard,
                "-o",
                p.to_str().unwrap(),
            ],
        ));
    }
    let grid = dir.join("grid.json");
    // One shard alone is not a table.
    assert!(
        !lfvr(
            &dir,
            &[
                "offline",
                "merge",
                parts[0].to_str().unwrap(),
                "-o",
                grid.to_str().unwrap()
            ]
        )
        .status
        .success()
    );
    let out = ok(&lfvr(
        &dir,
        &[
            "offline",
            "merge",
            parts[0].to_str().unwrap(),
            parts[1].to_str().unwrap(),
            "-o",
            grid.to_str().unwrap(),
        ],
    ));
    assert!(out.contains("5929"), "{out}");
    // A pose on a grid point gets the online greedy set of that point.
    let pose = "0.1,-0.2,0,30,-10,0";
    let online = last_json(&ok(&lfvr(
        &dir,
        &[
            "select",
            "--dataset",
            ds.to_str().unwrap(),
            "--pose",
            pose,
            "-d",
            "16",
            "--json",
        ],
    )));
    let offline = last_json(&ok(&lfvr(
        &dir,
        &[
            "select",
            "--dataset",
            ds.to_str().unwrap(),
            "--pose",
            pose,
            "-d",
            "16",
            "--algo",
            "offline",
            "--offline",
            grid.to_str().unwrap(),
            "--json",
        ],
    )));
    assert_eq!(online["views"], offline["views"]);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn bench_select_reports_every_d() {
    let dir = tmp("bench-select");
    // No --cameras: the built-in Museum-like rig.
    let args = [
        "bench", "select", "--scale", "0.0625", "--runs", "1", "--json",
    ];
    let j = last_json(&ok(&lfvr(&dir, &args)));
    assert_eq!(j["views"], 24);
    assert_eq!(j["size"], serde_json::json!([128, 128]));
    for d in ["1", "2", "4", "8", "16"] {
        let c = j["d"][d]["coverage"].as_f64().unwrap();
        assert!((0.0..=100.0).contains(&c), "d {d}: {c}");
        // The naive baseline is measured at d >= 4 only.
        assert_eq!(
            j["d"][d]["naive_mask_ms"].is_f64(),
            d.len() == 2 || d == "4" || d == "8"
        );
    }
    let (g, o) = (
        j["coverage_greedy"].as_f64().unwrap(),
        j["coverage_optimal"].as_f64().unwrap(),
    );
    assert!(o >= g && g >= (1.0 - 1.0 / std::f64::consts::E) * o);
    assert!(
        o >= j["coverage_geometry"].as_f64().unwrap()
            && o >= j["coverage_importance"].as_f64().unwrap()
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn bench_synth_reports_speed_and_quality_against_the_true_view() {
    let dir = tmp("bench-synth");
    let args = [
        "bench", "synth", "--scale", "0.0625", "--spp", "2", "--runs", "2", "--json",
    ];
    let j = last_json(&ok(&lfvr(&dir, &args)));
    assert_eq!(j["size"], serde_json::json!([128, 128]));
    assert_eq!(j["views"].as_array().unwrap().len(), 4);
    // Which build of the raster's lanes ran: the CPU's.
    let synth = lightfield::synth::Synthesizer::new();
    assert_eq!(j["avx2"].as_bool(), Some(synth.lanes_in_avx2()));
    assert_eq!(j["lanes"].as_str(), Some(synth.lanes().name()));
    // The AVX2 build is timed beside the AVX-512 build, where the CPU has it.
    let wide = synth.lanes() == lightfield::synth::Lanes::Avx512;
    assert_eq!(j["avx2_ms"].as_f64().is_some(), wide, "{}", j["avx2_ms"]);
    for key in [
        "synth_ms",
        "synth_min_ms",
        "first_ms",
        "reference_ms",
        "reference_over_synth",
    ] {
        assert!(j[key].as_f64().unwrap() > 0.0, "{key}: {}", j[key]);
    }
    // The fast path's view is the reference's, and both are close to the true view.
    let same = j["psnr_fast_vs_reference"].as_f64().unwrap();
    assert!(same > 50.0, "fast path {same} dB from the reference");
    let c = j["coverage"].as_f64().unwrap();
    assert!((0.9..=1.0).contains(&c), "coverage {c}");
    let (gt, luma, all) = (
        j["psnr_gt"].as_f64().unwrap(),
        j["psnr_luma_gt"].as_f64().unwrap(),
        j["psnr_all"].as_f64().unwrap(),
    );
    assert!(
        gt > 22.0 && luma > 22.0 && all > gt,
        "{gt} / {luma} / {all} dB"
    );
    let s = j["ssim_gt"].as_f64().unwrap();
    assert!((0.5..=1.0).contains(&s), "SSIM {s}");
    // --no-reference leaves the reference's figures out; --lanes baseline runs the kernels
    // in the CPU's baseline vectors (and times no AVX2 build beside them), to the same image.
    let mut args = args.to_vec();
    args.extend(["--no-reference", "--lanes", "baseline"]);
    let b = last_json(&ok(&lfvr(&dir, &args)));
    assert!(b["reference_ms"].is_null() && b["psnr_fast_vs_reference"].is_null());
    assert_eq!(b["lanes"].as_str(), Some("baseline"));
    assert_eq!(b["avx2"].as_bool(), Some(false));
    assert!(b["avx2_ms"].is_null());
    assert_eq!(b["psnr_gt"], j["psnr_gt"]);
    assert_eq!(b["coverage"], j["coverage"]);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn bench_focus_measures_both_depth_of_field_methods_against_the_thin_lens() {
    let dir = tmp("bench-focus");
    let out = dir.join("images");
    let s = |p: &Path| p.to_str().unwrap().to_string();
    let out_s = s(&out);
    // A 30 cm pupil focused on the sphere ahead: a blur of several pixels at 64x64.
    let args = [
        "bench",
        "focus",
        "--scale",
        "0.0625",
        "--spp",
        "2",
        "--size",
        "64x64",
        "--gaze",
        "25,49",
        "--pupil-mm",
        "300",
        "--views-per-axis",
        "1,3",
        "--lens-samples",
        "4",
        "--lens-spp",
        "1",
        "--runs",
        "1",
        "--out",
        &out_s,
        "--json",
    ];
    let j = last_json(&ok(&lfvr(&dir, &args)));
    assert_eq!(j["size"], serde_json::json!([64, 64]));
    assert_eq!(j["views"].as_array().unwrap().len(), 4);
    let focus = j["focus_m"].as_f64().unwrap();
    assert!(focus > 0.1 && focus < 100.0, "{focus}");
    let rows = j["methods"].as_array().unwrap();
    let syntheses: Vec<u64> = rows
        .iter()
        .map(|r| r["syntheses"].as_u64().unwrap())
        .collect();
    assert_eq!(syntheses, [1, 1, 1, 9]);
    let psnr: Vec<f64> = rows.iter().map(|r| r["psnr"].as_f64().unwrap()).collect();
    // Against the defocused truth, both methods beat the sharp pinhole view; B with one eye
    // position is that pinhole view.
    assert!(
        psnr[1] > psnr[0] + 1.0 && psnr[3] > psnr[0] + 1.0,
        "{psnr:?}"
    );
    assert!((psnr[2] - psnr[0]).abs() < 1e-6, "{psnr:?}");
    for r in rows {
        let ssim = r["ssim"].as_f64().unwrap();
        assert!((0.0..=1.0).contains(&ssim), "{r}");
    }
    for name in [
        "truth",
        "true_pinhole",
        "0_pinhole_no_depth_of_field",
        "1_a_blur_by_depth",
        "3_b_3x3_synthesized_light_field",
    ] {
        let p = out.join(format!("{name}.png"));
        assert_eq!(png_samples(&p).len(), 64 * 64 * 3, "{}", p.display());
    }
    // The images are not overwritten without --force.
    let again = lfvr(&dir, &args);
    assert!(!again.status.success());
    let e = String::from_utf8_lossy(&again.stderr).into_owned();
    assert!(e.contains("--force"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn reproduce_selection_writes_tables_plots_and_report() {
    let dir = tmp("reproduce");
    let out = dir.join("repro");
    let args = [
        "reproduce",
        "selection",
        "--rig",
        "museum",
        "--scale",
        "0.0625",
        "--frames",
        "8",
        "--timing-every",
        "4",
        "--optimal-every",
        "8",
        "--eval-d",
        "1",
        "--synth-frames",
        "2",
        "--out",
        out.to_str().unwrap(),
    ];
    let stdout = ok(&lfvr(&dir, &args));
    assert!(stdout.contains("Against the thesis"), "{stdout}");
    assert!(stdout.contains("Synthesized views (Fig. 4.10)"), "{stdout}");
    for f in [
        "frames.csv",
        "per_d.csv",
        "summary.json",
        "report.md",
        "trace.csv",
        "offline_greedy.json",
        "offline_optimal.json",
    ] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    for f in [
        "fig4_8a_coverage_trace.png",
        "fig4_8b_coverage_pdf_cdf.png",
        "fig4_9_average_coverage.png",
        "fig4_11_downsampling.png",
        "fig4_12_selector_times.png",
        "fig4_13a_offline_online_average.png",
        "fig4_13b_offline_online_minimum.png",
        "fig4_14a_deviation_distribution.png",
        "fig4_14b_max_deviation.png",
        "fig4_10_psnr.png",
        "fig4_10_ssim.png",
    ] {
        assert_eq!(png_size(&out.join(f)), (1000, 620), "{f}");
    }
    // Fig. 4.10: per synthesized frame, the all-views synthesis is its own reference (SSIM 1,
    // PSNR infinite), and covers every pixel any subset of the views covers.
    let csv = std::fs::read_to_string(out.join("synthesis.csv")).unwrap();
    let rows: Vec<Vec<&str>> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect())
        .collect();
    assert_eq!(rows.len(), 2 * 6, "{csv}");
    for frame in rows.chunks(6) {
        let all = frame.iter().find(|r| r[1] == "all").unwrap();
        assert_eq!((all[2], all[3]), ("inf", "1.000000"), "{all:?}");
        let cov = |r: &Vec<&str>| r[8].parse::<f64>().unwrap();
        for r in frame {
            assert!(cov(r) <= cov(all) + 1e-9, "{r:?}");
            let (psnr_gt, ssim_gt) = (r[4].parse::<f64>().unwrap(), r[7].parse::<f64>().unwrap());
            assert!(psnr_gt > 10.0 && (0.0..=1.0).contains(&ssim_gt), "{r:?}");
        }
    }
    // One row per frame; on the selection masks brute force bounds every algorithm, greedy
    // keeps its 1 - 1/e guarantee, and all views bound every set on the evaluation masks.
    let csv = std::fs::read_to_string(out.join("frames.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 8);
    let num = |r: &Vec<&str>, name: &str| r[col(name)].parse::<f64>().unwrap();
    for r in &rows {
        let opt = num(r, "sel_cov_optimal");
        for a in ["greedy", "importance", "geometry"] {
            assert!(num(r, &format!("sel_cov_{a}")) <= opt + 1e-9, "{a}: {r:?}");
            assert!(num(r, &format!("cov_{a}")) <= num(r, "cov_all") + 1e-9);
        }
        assert!(num(r, "sel_cov_greedy") >= (1.0 - 1.0 / std::f64::consts::E) * opt);
        assert_eq!(r[col("views_greedy")].split(' ').count(), 4);
        let dev = num(r, "dev_greedy");
        assert!((num(r, "cov_greedy") - num(r, "cov_offline_greedy") - dev).abs() < 1e-3);
    }
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["frames"], 8);
    assert_eq!(s["dataset"]["target_like"], "center");
    assert_eq!(s["per_d"].as_array().unwrap().len(), 5);
    assert_eq!(s["offline"]["grid_viewpoints"], 5929);
    assert_eq!(s["synthesis"]["frames"], 2);
    assert!(
        s["synthesis"]["sets"]["greedy"]["psnr_gt"]
            .as_f64()
            .unwrap()
            > 10.0
    );
    // The output is never overwritten without --force.
    let again = lfvr(&dir, &args);
    assert!(!again.status.success());
    assert!(String::from_utf8_lossy(&again.stderr).contains("--force"));
    // Bad input: an unknown target camera and a missing trace are named, nothing is written.
    let other = dir.join("other");
    let mut bad: Vec<&str> = args.to_vec();
    *bad.iter_mut().find(|a| a.ends_with("repro")).unwrap() = other.to_str().unwrap();
    let mut unknown = bad.clone();
    unknown.extend(["--target-camera", "nope"]);
    let e = lfvr(&dir, &unknown);
    assert!(!e.status.success());
    let err = String::from_utf8_lossy(&e.stderr);
    assert!(err.contains("nope") && err.contains("viewport"), "{err}");
    let mut missing = bad.clone();
    missing.extend(["--trace", "/nonexistent/trace.csv"]);
    let e = lfvr(&dir, &missing);
    let err = String::from_utf8_lossy(&e.stderr);
    assert!(
        !e.status.success() && err.contains("/nonexistent/trace.csv"),
        "{err}"
    );
    // Each cause once.
    assert_eq!(err.matches("No such file").count(), 1, "{err}");
    assert!(!other.exists());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn reproduce_refocus_writes_table_3_1_and_the_sweeps() {
    let dir = tmp("reproduce-refocus");
    let out = dir.join("repro");
    let args = [
        "reproduce",
        "refocus",
        "--grid",
        "3x3",
        "--size",
        "128x64",
        "--runs",
        "2",
        "--pixels",
        "8",
        "--cache-sizes",
        "2,4",
        "--tolerances",
        "0.005,0,0.05",
        "--out",
        out.to_str().unwrap(),
    ];
    let stdout = ok(&lfvr(&dir, &args));
    assert!(stdout.contains("Table 3.1"), "{stdout}");
    for f in ["requests.csv", "summary.json", "report.md"] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    for f in [
        "fig3_5a", "fig3_5b", "fig3_6a", "fig3_6b", "fig3_6c", "fig3_6d", "fig3_7a", "fig3_7b",
        "fig3_7c", "fig3_7d",
    ] {
        assert_eq!(png_size(&out.join(format!("{f}.png"))), (1000, 620), "{f}");
    }
    // N = 2, 4 and the default 20 at eps 0.005, eps = 0 and 0.05 at N = 20: 5 configurations
    // of 2 runs x 8 pixels, the same pixels in each.
    let csv = std::fs::read_to_string(out.join("requests.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 5 * 2 * 8);
    let num = |r: &Vec<&str>, name: &str| r[col(name)].parse::<f64>().unwrap();
    let mut hits = std::collections::BTreeMap::<String, usize>::new();
    for r in &rows {
        let (eps, dev) = (num(r, "tolerance"), num(r, "depth_deviation"));
        // A hit shows a slice within eps of the requested depth; a miss renders the requested
        // depth itself.
        match r[col("outcome")] {
            "hit" => assert!(dev <= eps + 1e-6, "{r:?}"),
            "miss" => assert!(dev < 1e-6, "{r:?}"),
            o => panic!("outcome {o}"),
        }
        assert!((num(r, "shown_normalized_depth") - num(r, "normalized_depth")).abs() - dev < 1e-5);
        assert!(
            num(r, "psnr_db") <= 100.0 && num(r, "psnr_db") > 10.0,
            "{r:?}"
        );
        assert!(num(r, "proposed_ms") >= 0.0 && num(r, "baseline_ms") > 0.0);
        let key = format!("{}/{}", r[col("cache_size")], r[col("tolerance")]);
        *hits.entry(key).or_default() += (r[col("outcome")] == "hit") as usize;
    }
    // For one cache, a larger tolerance hits at least where a smaller one did.
    assert!(
        hits["20/0"] <= hits["20/0.005"] && hits["20/0.005"] <= hits["20/0.05"],
        "{hits:?}"
    );
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["configs"].as_array().unwrap().len(), 5);
    assert_eq!(s["per_run"].as_array().unwrap().len(), 2);
    assert_eq!(s["table_3_1"]["baseline_ms"]["n"], 16);
    // Never overwritten without --force; bad sweeps are named and write nothing.
    let again = lfvr(&dir, &args);
    assert!(!again.status.success());
    assert!(String::from_utf8_lossy(&again.stderr).contains("--force"));
    let other = dir.join("other");
    let bad = lfvr(
        &dir,
        &[
            "reproduce",
            "refocus",
            "--size",
            "128x64",
            "--cache-sizes",
            "0",
            "--out",
            other.to_str().unwrap(),
        ],
    );
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("--cache-sizes"));
    assert!(!other.exists());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn classroom_rig_datasets_select_views_all_around() {
    let dir = tmp("classroom");
    let ds = dir.join("classroom");
    ok(&lfvr(
        &dir,
        &[
            "generate",
            "mvd",
            "--rig",
            "classroom",
            "--scale",
            "0.015625",
            "-o",
            ds.to_str().unwrap(),
        ],
    ));
    // 15 full-360 views of 4096 x 2048 at 1/64: 64 x 32.
    assert!(ds.join("v14_texture_64x32_yuv420p10le.yuv").is_file());
    // A head turned backwards still finds views: 360-degree sources see behind the viewer.
    let j = last_json(&ok(&lfvr(
        &dir,
        &[
            "select",
            "--dataset",
            ds.to_str().unwrap(),
            "--pose",
            "0.02,0.01,0,180,0,0",
            "-k",
            "2",
            "-d",
            "1",
            "--json",
        ],
    )));
    assert_eq!(j["views"].as_array().unwrap().len(), 2);
    assert!(j["coverage"].as_f64().unwrap() > 90.0, "{j}");
    // --cameras and --rig name the rig twice: refused before anything is read or written.
    let cameras = dir.join("cameras.json");
    ok(&lfvr(
        &dir,
        &[
            "generate",
            "rig",
            "--layout",
            "classroom",
            "-o",
            cameras.to_str().unwrap(),
        ],
    ));
    let both = dir.join("both");
    let r = lfvr(
        &dir,
        &[
            "generate",
            "mvd",
            "--rig",
            "classroom",
            "--cameras",
            cameras.to_str().unwrap(),
            "-o",
            both.to_str().unwrap(),
        ],
    );
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(
        !r.status.success() && err.contains("cannot be used with"),
        "{err}"
    );
    assert!(!both.exists());
    // Museum-only parameters are refused for the classroom layout, naming them.
    let r = lfvr(
        &dir,
        &[
            "generate",
            "rig",
            "--layout",
            "classroom",
            "--views",
            "8",
            "-o",
            dir.join("c.json").to_str().unwrap(),
        ],
    );
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(!r.status.success() && err.contains("--views"), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// MPEG's own camera file works wherever a camera file is taken (`LFVR_TEST_DATA` set).
#[test]
fn mpeg_camera_files_drive_the_dataset_generator() {
    let Some(cameras) = lightfield::test_data::real_data("mpeg_cameras/TechnicolorMuseum.json")
    else {
        return;
    };
    let dir = tmp("mpeg-museum");
    let out = dir.join("museum");
    ok(&lfvr(
        &dir,
        &[
            "generate",
            "mvd",
            "--cameras",
            cameras.to_str().unwrap(),
            "--scale",
            "0.03125",
            "--views",
            "v0,v1,v2,v3",
            "-o",
            out.to_str().unwrap(),
        ],
    ));
    assert!(out.join("v3_depth_64x64_yuv420p10le.yuv").is_file());
    let j = last_json(&ok(&lfvr(
        &dir,
        &[
            "select",
            "--dataset",
            out.to_str().unwrap(),
            "--pose",
            "0,0,0,0,0,0",
            "-k",
            "2",
            "--json",
        ],
    )));
    assert_eq!(j["views"].as_array().unwrap().len(), 2);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Luma PSNR of two 8-bit PNGs (`lightfield::metrics::psnr_luma`).
fn psnr_luma_png(a: &Path, b: &Path) -> f64 {
    let read = |p: &Path| {
        let (w, h) = png_size(p);
        lightfield::RgbImage::from_rgb8(w as usize, h as usize, &png_samples(p))
    };
    lightfield::metrics::psnr_luma(&read(a), &read(b), None).unwrap()
}

#[test]
fn synth_makes_the_view_at_a_pose_close_to_the_true_one() {
    let dir = tmp("synth");
    let ds = dir.join("museum");
    let s = |p: &Path| p.to_str().unwrap().to_string();
    ok(&lfvr(
        &dir,
        &[
            "generate",
            "mvd",
            "--scene",
            "museum",
            "--scale",
            "0.0625",
            "--spp",
            "2",
            "-o",
            &s(&ds),
        ],
    ));
    let pose = "0.1,-0.1,0,20,-10,0";
    let truth = dir.join("truth.png");
    ok(&lfvr(
        &dir,
        &[
            "generate",
            "target",
            "--dataset",
            &s(&ds),
            // No --scene: the dataset's render.json says it is the museum.
            "--spp",
            "2",
            "--pose",
            pose,
            "-o",
            &s(&truth),
        ],
    ));
    // Without the record (a dataset from elsewhere) the scene must be named.
    let rec = ds.join("render.json");
    let saved = std::fs::read(&rec).unwrap();
    std::fs::remove_file(&rec).unwrap();
    let no_record = dir.join("no_record.png");
    let out = lfvr(
        &dir,
        &[
            "generate",
            "target",
            "--dataset",
            &s(&ds),
            "--pose",
            pose,
            "-o",
            &s(&no_record),
        ],
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("render.json") && err.contains("--scene"),
        "{err}"
    );
    assert!(!no_record.exists());
    std::fs::write(&rec, saved).unwrap();
    let (out, mask, depth) = (
        dir.join("synth.png"),
        dir.join("mask.png"),
        dir.join("d.exr"),
    );
    let args = [
        "synth",
        "--dataset",
        &s(&ds),
        "--pose",
        pose,
        "-k",
        "4",
        "-d",
        "2",
        "--mask",
        &s(&mask),
        "--depth",
        &s(&depth),
        "-o",
        &s(&out),
        "--json",
    ];
    let j = last_json(&ok(&lfvr(&dir, &args)));
    assert_eq!(j["views"].as_array().unwrap().len(), 4);
    assert!(j["coverage"].as_f64().unwrap() > 97.0, "{j}");
    assert_eq!(png_size(&out), (128, 128));
    assert_eq!(png_size(&mask), (128, 128));
    assert!(depth.is_file());
    // Against the ground-truth renderer's view at the same pose, in luma.
    let p = psnr_luma_png(&out, &truth);
    assert!(p > 22.0, "synthesized vs true view: {p:.1} dB");
    // One view far from the pose does worse than the four selected ones.
    let one = dir.join("one.png");
    ok(&lfvr(
        &dir,
        &[
            "synth",
            "--dataset",
            &s(&ds),
            "--pose",
            pose,
            "--views",
            "v23",
            "-o",
            &s(&one),
        ],
    ));
    let p1 = psnr_luma_png(&one, &truth);
    assert!(p1 < p, "one far view {p1:.1} dB, four selected {p:.1} dB");
    // Outputs are kept without --force; unknown views are named.
    assert!(!lfvr(&dir, &args).status.success());
    let r = lfvr(
        &dir,
        &[
            "synth",
            "--dataset",
            &s(&ds),
            "--pose",
            pose,
            "--views",
            "v0,v99",
            "-o",
            &s(&dir.join("x.png")),
        ],
    );
    assert!(!r.status.success() && String::from_utf8_lossy(&r.stderr).contains("v99"));
    assert!(!dir.join("x.png").exists());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn metrics_measures_two_images_against_known_values() {
    let dir = tmp("metrics");
    let s = |p: &Path| p.to_str().unwrap().to_string();
    let (w, h) = (40usize, 30usize);
    // A textured image and the same with every sample 4 levels brighter, except the right half
    // of the rows, which is 16 levels brighter: known PSNRs (8-bit, peak 255).
    let base: Vec<u8> = (0..w * h * 3)
        .map(|i| (40 + (i * 37 % 150)) as u8)
        .collect();
    let shifted: Vec<u8> = base
        .iter()
        .enumerate()
        .map(|(i, &v)| v + if (i / 3) % w < w / 2 { 4 } else { 16 })
        .collect();
    let (a, b, m) = (dir.join("a.png"), dir.join("b.png"), dir.join("left.png"));
    lightfield::RgbImage::from_rgb8(w, h, &base)
        .save_png(&a)
        .unwrap();
    lightfield::RgbImage::from_rgb8(w, h, &shifted)
        .save_png(&b)
        .unwrap();
    let mask: Vec<u8> = (0..w * h * 3)
        .map(|i| if (i / 3) % w < w / 2 { 255 } else { 0 })
        .collect();
    lightfield::RgbImage::from_rgb8(w, h, &mask)
        .save_png(&m)
        .unwrap();
    let j = last_json(&ok(&lfvr(&dir, &["metrics", &s(&b), &s(&a), "--json"])));
    let mse = (4.0f64.powi(2) + 16.0f64.powi(2)) / 2.0;
    let expect = 10.0 * (255.0f64.powi(2) / mse).log10();
    for key in ["psnr_rgb", "psnr_luma"] {
        let v = j[key].as_f64().unwrap();
        assert!((v - expect).abs() < 1e-6, "{key}: {v} vs {expect}");
    }
    assert!(j["ws_psnr"].is_null());
    let ssim = j["ssim"].as_f64().unwrap();
    assert!(ssim < 1.0 && ssim > 0.5, "{ssim}");
    // Over the left half only: the 4-level offset.
    let args = [
        "metrics",
        &s(&b),
        &s(&a),
        "--mask",
        &s(&m),
        "--equirect",
        "--json",
    ];
    let j = last_json(&ok(&lfvr(&dir, &args)));
    let left = 20.0 * (255.0f64 / 4.0).log10();
    assert!((j["psnr_rgb"].as_f64().unwrap() - left).abs() < 1e-6);
    // A uniform error has the same WS-PSNR whatever the row weights.
    assert!((j["ws_psnr"].as_f64().unwrap() - left).abs() < 1e-6);
    assert_eq!(j["pixels"], (w / 2 * h) as u64);
    // An image against itself: SSIM 1, PSNR infinite (null in JSON).
    let j = last_json(&ok(&lfvr(&dir, &["metrics", &s(&a), &s(&a), "--json"])));
    assert_eq!(j["ssim"].as_f64(), Some(1.0));
    assert!(j["psnr_rgb"].is_null());
    // Images of different sizes: an error naming both files.
    let small = dir.join("small.png");
    lightfield::RgbImage::new(8, 8).save_png(&small).unwrap();
    let out = lfvr(&dir, &["metrics", &s(&small), &s(&a)]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("small.png") && err.contains("a.png"),
        "{err}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn synth_runs_an_rvs_configuration_with_a_pose_trace() {
    let dir = tmp("synth-config");
    let ds = dir.join("ds");
    let s = |p: &Path| p.to_str().unwrap().to_string();
    ok(&lfvr(
        &dir,
        &[
            "generate",
            "mvd",
            "--scene",
            "museum",
            "--scale",
            "0.0625",
            "--spp",
            "1",
            "-o",
            &s(&ds),
        ],
    ));
    let poses = [
        [0.1, -0.1, 0.0, 20.0, -10.0, 0.0],
        [0.0, 0.05, 0.0, -15.0, 5.0, 0.0],
    ];
    let trace: String = std::iter::once("X,Y,Z,Yaw,Pitch,Roll".to_string())
        .chain(poses.iter().map(|p| {
            p.iter()
                .map(|v| v.to_string())
                .collect::<Vec<_>>()
                .join(",")
        }))
        .collect::<Vec<_>>()
        .join("\n");
    std::fs::write(dir.join("trace.csv"), trace).unwrap();
    let views = ["v0", "v3", "v7", "v16"];
    let files = |kind: &str| -> Vec<String> {
        views
            .iter()
            .map(|v| format!("ds/{v}_{kind}_128x128_yuv420p10le.yuv"))
            .collect()
    };
    // Paths relative to the configuration's folder, as RVS is run from there.
    let config = serde_json::json!({
        "Version": "3.0",
        "InputCameraParameterFile": "ds/cameras.json",
        "VirtualCameraParameterFile": "ds/cameras.json",
        "InputCameraNames": views,
        "VirtualCameraNames": ["center"],
        "ViewImageNames": files("texture"),
        "DepthMapNames": files("depth"),
        "OutputFiles": ["out.yuv"],
        "VirtualPoseTraceName": "trace.csv",
        "NumberOfFrames": 2,
        "Precision": 2.0,
    });
    let cfg = dir.join("config.json");
    std::fs::write(&cfg, config.to_string()).unwrap();
    let run = lfvr(&dir, &["synth", &s(&cfg)]);
    ok(&run);
    let err = String::from_utf8_lossy(&run.stderr);
    assert!(
        err.contains("warning") && err.contains("`Precision`"),
        "{err}"
    );
    // Two frames of the virtual camera's size and bit depth (256 x 128, 10-bit 4:2:0).
    let out = dir.join("out.yuv");
    assert_eq!(std::fs::metadata(&out).unwrap().len(), 2 * 256 * 128 * 3);
    let cams = lightfield::mpeg::CameraFile::from_json_file(ds.join("cameras.json")).unwrap();
    let center = cams.camera("center").unwrap();
    let format = lightfield::mpeg::YuvFormat::from_camera_texture(center).unwrap();
    // Each frame is the view `lfvr synth --dataset` makes at the trace's pose (the rig's
    // `center` sits at its BoundingBox_center), up to 4:2:0 and 8-bit PNG rounding.
    for (f, p) in poses.iter().enumerate() {
        let png = dir.join(format!("ref{f}.png"));
        let pose = p.map(|v| v.to_string()).join(",");
        ok(&lfvr(
            &dir,
            &[
                "synth",
                "--dataset",
                &s(&ds),
                "--views",
                &views.join(","),
                "--target-camera",
                "center",
                "--pose",
                &pose,
                "-o",
                &s(&png),
            ],
        ));
        let frame = lightfield::mpeg::read_frame(&out, format, f).unwrap();
        let yuv = lightfield::mpeg::yuv_frame_to_rgb(&frame, Default::default());
        let (w, h) = png_size(&png);
        let reference = lightfield::RgbImage::from_rgb8(w as usize, h as usize, &png_samples(&png));
        let psnr = lightfield::metrics::psnr_luma(&yuv, &reference, None).unwrap();
        assert!(psnr > 40.0, "frame {f}: {psnr} dB");
        // `lfvr metrics` reads the YUV frame the same way.
        let camera = format!("{}:center", s(&ds.join("cameras.json")));
        let frame = f.to_string();
        let args = [
            "metrics",
            &s(&out),
            &s(&png),
            "--yuv-camera",
            &camera,
            "--frame",
            &frame,
            "--json",
        ];
        let j = last_json(&ok(&lfvr(&dir, &args)));
        assert!(
            (j["psnr_luma"].as_f64().unwrap() - psnr).abs() < 1e-9,
            "{j}"
        );
    }
    let e = lfvr(&dir, &["metrics", &s(&out), &s(&dir.join("ref0.png"))]);
    let err = String::from_utf8_lossy(&e.stderr);
    assert!(!e.status.success() && err.contains("--yuv-camera"), "{err}");
    // The YUV coding. Frame 0 as RVS writes PNG from YUV: OpenCV's documented BT.601
    // full-range conversion of the samples as fractions of full scale, then 8 bits.
    let camera = format!("{}:center", s(&ds.join("cameras.json")));
    let ref0 = s(&dir.join("ref0.png"));
    let luma = |extra: &[&str], image: &str| {
        let mut args = vec!["metrics", image, &ref0, "--yuv-camera", &camera, "--json"];
        args.extend_from_slice(extra);
        last_json(&ok(&lfvr(&dir, &args)))["psnr_luma"]
            .as_f64()
            .unwrap()
    };
    let base = luma(&[], &s(&out));
    let frame = lightfield::mpeg::read_frame(&out, format, 0).unwrap();
    let max = f64::from(format.max_value());
    let mut png = lightfield::RgbImage::new(256, 128);
    for y in 0..128 {
        for x in 0..256 {
            let c = (y / 2) * 128 + x / 2;
            let (l, u, v) = (
                f64::from(frame.y[y * 256 + x]) / max,
                f64::from(frame.u[c]) / max - 0.5,
                f64::from(frame.v[c]) / max - 0.5,
            );
            let rgb = [l + 1.403 * v, l - 0.714 * v - 0.344 * u, l + 1.773 * u];
            png.set_pixel(x, y, rgb.map(|c| c.clamp(0.0, 1.0) as f32));
        }
    }
    let rvs = dir.join("rvs.png");
    png.save_png(&rvs).unwrap();
    let naive = luma(&[], &s(&rvs));
    let undone = luma(&["--opencv-png"], &s(&rvs));
    // Undone, only the PNG's 8-bit rounding is left (about 58 dB here; read as it is, 34 dB).
    assert!(
        undone > 50.0 && undone <= base + 0.1 && naive < undone - 15.0,
        "YUV {base:.2} dB, its OpenCV PNG {naive:.2} dB as it is, {undone:.2} dB undone"
    );
    let e = lfvr(
        &dir,
        &[
            "metrics",
            &s(&out),
            &ref0,
            "--yuv-camera",
            &camera,
            "--opencv-png",
        ],
    );
    let err = String::from_utf8_lossy(&e.stderr);
    assert!(!e.status.success() && err.contains("--opencv-png"), "{err}");
    // --yuv-coding decodes differently, and a dataset's render.json sets the default.
    let full = luma(&["--yuv-coding", "bt601-full"], &s(&out));
    assert!(
        full < base - 1.0,
        "{full} dB read as BT.601 full range, {base} dB"
    );
    let rec = ds.join("render.json");
    let saved = std::fs::read_to_string(&rec).unwrap();
    assert!(saved.contains("\"BT.709 limited range\""), "{saved}");
    std::fs::write(
        &rec,
        saved.replace("BT.709 limited range", "BT.601 full range"),
    )
    .unwrap();
    assert_eq!(luma(&[], &s(&out)), full);
    std::fs::write(&rec, saved.replace("BT.709 limited range", "BT.710")).unwrap();
    let e = lfvr(&dir, &["metrics", &s(&out), &ref0, "--yuv-camera", &camera]);
    let err = String::from_utf8_lossy(&e.stderr);
    assert!(
        !e.status.success() && err.contains("render.json") && err.contains("texture_coding"),
        "{err}"
    );
    let e = lfvr(
        &dir,
        &["metrics", &s(&out), &ref0, "--yuv-coding", "bt.709"],
    );
    let err = String::from_utf8_lossy(&e.stderr);
    assert!(
        !e.status.success() && err.contains("BT.601, BT.709 or BT.2020"),
        "{err}"
    );
    std::fs::write(&rec, saved).unwrap();
    // Existing outputs are kept without --force; a config naming an input as output is refused.
    assert!(!lfvr(&dir, &["synth", &s(&cfg)]).status.success());
    let mut bad = config.clone();
    bad["OutputFiles"] = serde_json::json!(["trace.csv"]);
    std::fs::write(&cfg, bad.to_string()).unwrap();
    let e = lfvr(&dir, &["synth", &s(&cfg), "--force"]);
    let err = String::from_utf8_lossy(&e.stderr);
    assert!(!e.status.success() && err.contains("trace.csv"), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn depth_outputs_are_written_as_png_millimetres_too() {
    let dir = tmp("depth-png");
    let ds = dir.join("ds");
    let s = |p: &Path| p.to_str().unwrap().to_string();
    ok(&lfvr(
        &dir,
        &[
            "generate",
            "mvd",
            "--scale",
            "0.03125",
            "--spp",
            "1",
            "--views",
            "v0,v3",
            "-o",
            &s(&ds),
        ],
    ));
    let pose = "0.05,0,0,10,0,0";
    let (exr, png, color) = (dir.join("t.exr"), dir.join("t.png"), dir.join("c.png"));
    for depth in [&exr, &png] {
        let args = [
            "generate",
            "target",
            "--dataset",
            &s(&ds),
            "--pose",
            pose,
            "--spp",
            "1",
            "--depth",
            &s(depth),
            "-o",
            &s(&color),
            "--force",
        ];
        ok(&lfvr(&dir, &args));
    }
    let read = |p: &Path| {
        lightfield::io::read_depth(
            p,
            lightfield::DepthKind::Distance,
            lightfield::io::DEFAULT_PNG_SCALE,
        )
        .unwrap()
        .values
    };
    let (a, b) = (read(&exr), read(&png));
    assert_eq!(a.len(), b.len());
    let mut finite = 0;
    for (x, y) in a.iter().zip(&b) {
        if x.is_finite() && *x < 65.0 {
            assert!((x - y).abs() <= 0.0005 + 1e-6, "{x} m vs {y} m in the PNG");
            finite += 1;
        }
    }
    assert!(
        finite > a.len() / 2,
        "{finite} of {} depths compared",
        a.len()
    );
    // And `lfvr synth --depth` likewise.
    let synth_png = dir.join("s.png");
    let args = [
        "synth",
        "--dataset",
        &s(&ds),
        "--pose",
        pose,
        "--views",
        "v0,v3",
        "--depth",
        &s(&synth_png),
        "-o",
        &s(&dir.join("sc.png")),
    ];
    ok(&lfvr(&dir, &args));
    assert!(read(&synth_png).iter().any(|z| z.is_finite() && *z > 0.1));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn the_readme_trace_command_replays_inside_the_rig() {
    // `lfvr generate trace` as the README gives it, replayed by `reproduce selection --trace`:
    // its rows are offsets from the rig centre, so the head stays inside the rig and the views
    // cover it.
    let dir = tmp("trace-replay");
    let s = |p: &Path| p.to_str().unwrap().to_string();
    let trace = dir.join("trace.csv");
    ok(&lfvr(
        &dir,
        &["generate", "trace", "--frames", "6", "-o", &s(&trace)],
    ));
    let out = dir.join("repro");
    let args = [
        "reproduce",
        "selection",
        "--scale",
        "0.0625",
        "--trace",
        &s(&trace),
        "--timing-every",
        "6",
        "--optimal-every",
        "6",
        "--eval-d",
        "1",
        "--synth-frames",
        "0",
        "--out",
        &s(&out),
    ];
    ok(&lfvr(&dir, &args));
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(j["frames"], 6);
    assert_eq!(j["synthesis"]["frames"], 0);
    let c = j["algorithms"]["greedy"]["mean_coverage"].as_f64().unwrap();
    assert!(c > 95.0, "greedy covers {c} % along the README's trace");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn outputs_never_replace_inputs_or_existing_files_unasked() {
    let dir = tmp("guard");
    let s = |p: &Path| p.to_str().unwrap().to_string();
    let packed = dir.join("in.lfvr");
    ok(&lfvr(
        &dir,
        &[
            "generate",
            "lightfield",
            "--grid",
            "3x3",
            "--size",
            "64x32",
            "--format",
            "packed",
            "-o",
            &s(&packed),
        ],
    ));
    let before = std::fs::read(&packed).unwrap();
    // The input as the output, spelt two ways: refused even with --force, the input kept.
    let dotted = dir.join(".").join("in.lfvr");
    for out in [&packed, &dotted] {
        let e = lfvr(
            &dir,
            &[
                "refocus",
                &s(&packed),
                "--slope",
                "0.3",
                "-o",
                &s(out),
                "--force",
            ],
        );
        let err = String::from_utf8_lossy(&e.stderr);
        assert!(!e.status.success() && err.contains("the input"), "{err}");
    }
    assert_eq!(std::fs::read(&packed).unwrap(), before);
    // An existing output needs --force.
    let png = dir.join("focus.png");
    ok(&lfvr(
        &dir,
        &["refocus", &s(&packed), "--slope", "0.3", "-o", &s(&png)],
    ));
    let e = lfvr(
        &dir,
        &["refocus", &s(&packed), "--slope", "0.1", "-o", &s(&png)],
    );
    assert!(!e.status.success() && String::from_utf8_lossy(&e.stderr).contains("--force"));
    ok(&lfvr(
        &dir,
        &[
            "refocus",
            &s(&packed),
            "--slope",
            "0.1",
            "-o",
            &s(&png),
            "--force",
        ],
    ));
    // Offline tables: never over the dataset's own files or a shard.
    let ds = dir.join("ds");
    ok(&lfvr(
        &dir,
        &[
            "generate",
            "mvd",
            "--scale",
            "0.03125",
            "--spp",
            "1",
            "-o",
            &s(&ds),
        ],
    ));
    let cameras = ds.join("cameras.json");
    let kept = std::fs::read(&cameras).unwrap();
    let e = lfvr(
        &dir,
        &[
            "offline",
            "build",
            "--dataset",
            &s(&ds),
            "-d",
            "16",
            "-o",
            &s(&cameras),
            "--force",
        ],
    );
    assert!(!e.status.success() && String::from_utf8_lossy(&e.stderr).contains("inside"));
    assert_eq!(std::fs::read(&cameras).unwrap(), kept);
    let part = dir.join("part.json");
    ok(&lfvr(
        &dir,
        &[
            "offline",
            "build",
            "--dataset",
            &s(&ds),
            "-d",
            "16",
            "-o",
            &s(&part),
        ],
    ));
    let shard = std::fs::read(&part).unwrap();
    let e = lfvr(
        &dir,
        &["offline", "merge", &s(&part), "-o", &s(&part), "--force"],
    );
    assert!(!e.status.success() && String::from_utf8_lossy(&e.stderr).contains("the input"));
    assert_eq!(std::fs::read(&part).unwrap(), shard);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn convert_and_generate_never_destroy_their_inputs() {
    let dir = tmp("guard-convert");
    let s = |p: &Path| p.to_str().unwrap().to_string();
    let input = dir.join("sub").join("in");
    ok(&lfvr(
        &dir,
        &[
            "generate",
            "lightfield",
            "--grid",
            "3x3",
            "--size",
            "64x32",
            "--spp",
            "1",
            "-o",
            &s(&input),
        ],
    ));
    let manifest = std::fs::read(input.join("lightfield.json")).unwrap();
    // Into the input, over one of its files, and over a folder that holds it: refused even
    // with --force, the input intact.
    for (out, needle) in [
        (input.join("views"), "is inside the input"),
        (input.join("lightfield.json"), "is inside the input"),
        (dir.join("sub"), "contains the input"),
        (input.clone(), "is the input"),
    ] {
        let e = lfvr(&dir, &["convert", &s(&input), "-o", &s(&out), "--force"]);
        let err = String::from_utf8_lossy(&e.stderr);
        assert!(
            !e.status.success() && err.contains(needle),
            "{out:?}: {err}"
        );
    }
    assert_eq!(
        std::fs::read(input.join("lightfield.json")).unwrap(),
        manifest
    );
    assert_eq!(std::fs::read_dir(input.join("views")).unwrap().count(), 9);
    // A generator never writes over its own camera file.
    let rig = dir.join("rigs").join("rig.json");
    ok(&lfvr(&dir, &["generate", "rig", "-o", &s(&rig)]));
    let e = lfvr(
        &dir,
        &[
            "generate",
            "mvd",
            "--cameras",
            &s(&rig),
            "--scale",
            "0.03125",
            "-o",
            &s(&dir.join("rigs")),
            "--force",
        ],
    );
    assert!(!e.status.success() && String::from_utf8_lossy(&e.stderr).contains("contains"));
    assert!(rig.is_file());
    // A camera whose texture colour space the writer cannot produce is refused before
    // anything is written (it used to leave the dataset behind and fail on the previews).
    let text = std::fs::read_to_string(&rig).unwrap();
    let rgb = dir.join("rgb.json");
    std::fs::write(
        &rgb,
        text.replace("\"ColorSpace\": \"YUV420\"", "\"ColorSpace\": \"RGB\""),
    )
    .unwrap();
    let ds = dir.join("ds");
    let e = lfvr(
        &dir,
        &[
            "generate",
            "mvd",
            "--cameras",
            &s(&rgb),
            "--views",
            "v0",
            "--scale",
            "0.03125",
            "--previews",
            "-o",
            &s(&ds),
        ],
    );
    let err = String::from_utf8_lossy(&e.stderr);
    assert!(
        !e.status.success() && err.contains("ColorSpace `RGB`"),
        "{err}"
    );
    assert!(!ds.exists(), "a failed generate left its output");
}

/// A key that HCI benchmark files do not have (most likely misspelt) is read past with a
/// warning on stderr that names the file, the line and the key.
#[test]
fn unknown_hci_keys_are_warned_about() {
    let dir = tmp("hci-warn");
    let scene = dir.join("scene");
    std::fs::create_dir_all(&scene).unwrap();
    for i in 0..4 {
        lightfield::image::save_rgb8_png(
            &scene.join(format!("input_Cam{i:03}.png")),
            8,
            6,
            &[40 * i as u8; 8 * 6 * 3],
        )
        .unwrap();
    }
    std::fs::write(
        scene.join("parameters.cfg"),
        "[extrinsics]\nbaselin_mm = 4\n[meta]\nscene = test\n",
    )
    .unwrap();
    let out = lfvr(&dir, &["info", scene.to_str().unwrap()]);
    let stdout = ok(&out);
    assert!(stdout.contains("2x2"), "{stdout}");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("warning: ")
            && err.contains("parameters.cfg: line 2: unknown key `extrinsics.baselin_mm`"),
        "{err}"
    );
    assert!(!err.contains("meta.scene"), "{err}");
}

/// A SIGINT, SIGTERM or SIGHUP while `generate mvd` writes its views (into a temporary folder)
/// ends it with exit code 130 and removes the temporary folder: no output and no `NAME.tmp-*`
/// is left.
#[cfg(unix)]
#[test]
fn an_interrupted_write_leaves_nothing_behind() {
    for signal in ["INT", "TERM", "HUP"] {
        interrupted_write_leaves_nothing_behind(signal);
    }
}

#[cfg(unix)]
fn interrupted_write_leaves_nothing_behind(signal: &str) {
    let dir = tmp(&format!("sig{}", signal.to_lowercase()));
    let out = dir.join("ds");
    let mut child = Command::new(env!("CARGO_BIN_EXE_lfvr"))
        .args(["generate", "mvd", "--scale", "0.1", "--spp", "2", "-o"])
        .arg(&out)
        .env("LFVR_CACHE_DIR", &*dir)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("run lfvr");
    let temp_exists = || {
        std::fs::read_dir(&*dir).unwrap().any(|e| {
            e.unwrap()
                .file_name()
                .to_string_lossy()
                .starts_with("ds.tmp-")
        })
    };
    let started = std::time::Instant::now();
    while !temp_exists() {
        assert!(
            started.elapsed().as_secs() < 60,
            "no temporary folder appeared"
        );
        assert!(child.try_wait().unwrap().is_none(), "lfvr ended early");
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    std::thread::sleep(std::time::Duration::from_millis(200));
    let killed = Command::new("kill")
        .args([&format!("-{signal}"), &child.id().to_string()])
        .status()
        .unwrap();
    assert!(killed.success());
    let result = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&result.stderr);
    assert_eq!(result.status.code(), Some(130), "SIG{signal}: {err}");
    assert!(err.contains("interrupted: removed 1 unfinished"), "{err}");
    let left: Vec<_> = std::fs::read_dir(&*dir)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .filter(|n| n.to_string_lossy().starts_with("ds"))
        .collect();
    assert!(left.is_empty(), "SIG{signal}: left behind: {left:?}");
}

/// `lfvr ... | head -1`: a closed stdout ends the command quietly (as SIGPIPE ends other
/// tools), not with a panic about a broken pipe.
#[cfg(unix)]
#[test]
fn a_closed_stdout_is_not_a_panic() {
    let dir = tmp("pipe");
    let mut child = Command::new(env!("CARGO_BIN_EXE_lfvr"))
        .args(["generate", "rig", "-o"])
        .arg(dir.join("rig.json"))
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("run lfvr");
    // Close the reading end at once: every write after that meets a broken pipe.
    drop(child.stdout.take());
    let result = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&result.stderr);
    assert!(
        !err.contains("panicked") && !err.contains("Broken pipe"),
        "{err}"
    );
    // The file was written whole before the report met the closed pipe.
    assert!(dir.join("rig.json").is_file());
}

#[test]
fn counts_are_bounded_when_parsed() {
    let dir = tmp("bounds");
    let out = dir.join("never");
    let o = out.to_str().unwrap();
    for args in [
        vec!["generate", "mvd", "--spp", "1000000", "-o", o],
        vec!["generate", "trace", "--frames", "100000000000", "-o", o],
        vec!["generate", "trace", "--frames", "0", "-o", o],
        vec!["bench", "synth", "--spp", "17"],
        vec!["demo", "--samples", "1000000000000", "-o", o],
        vec!["demo", "--cache-size", "0", "-o", o],
        vec!["reproduce", "refocus", "--pixels", "0", "--out", o],
        vec!["reproduce", "refocus", "--runs", "1000", "--out", o],
        vec![
            "reproduce",
            "refocus",
            "--cache-sizes",
            "5,100000",
            "--out",
            o,
        ],
        vec!["offline", "build", "--dataset", o, "-k", "0", "-o", o],
        vec!["bench", "select", "-k", "65"],
        vec!["bench", "select", "--runs", "0"],
    ] {
        let e = lfvr(&dir, &args);
        let err = String::from_utf8_lossy(&e.stderr);
        assert!(
            !e.status.success() && err.contains("is not in 1..="),
            "{args:?}: {err}"
        );
    }
    // Numbers with a physical range: a pinhole sees less than 180 degrees; a baseline is at
    // most 100 m.
    for (args, needle) in [
        (
            vec![
                "generate",
                "lightfield",
                "--projection",
                "perspective",
                "--fov-deg",
                "360",
                "-o",
                o,
            ],
            "below 180 degrees",
        ),
        (
            vec!["generate", "lightfield", "--fov-deg", "180", "-o", o],
            "below 180 degrees",
        ),
        (
            vec!["generate", "lightfield", "--fov-deg", "NaN", "-o", o],
            "below 180 degrees",
        ),
        (
            vec!["generate", "lightfield", "--baseline-mm", "1e300", "-o", o],
            "0 to 100 000 mm",
        ),
        (
            vec!["generate", "lightfield", "--baseline-mm", "-1", "-o", o],
            "0 to 100 000 mm",
        ),
    ] {
        let e = lfvr(&dir, &args);
        let err = String::from_utf8_lossy(&e.stderr);
        assert!(
            !e.status.success() && err.contains(needle),
            "{args:?}: {err}"
        );
    }
    assert!(!out.exists());
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A Lytro-style folder (`cap_RR_CC.png`, no depth map) of a generated perspective lab
/// light field's views, and the manifest it came from (which has the exact depth).
fn lytro_like_capture(dir: &Path) -> (PathBuf, PathBuf) {
    let lf = dir.join("lab_persp");
    ok(&lfvr(
        dir,
        &[
            "generate",
            "lightfield",
            "--projection",
            "perspective",
            "--grid",
            "5x5",
            "--size",
            "96x64",
            "--baseline-mm",
            "20",
            "--spp",
            "2",
            "-o",
            lf.to_str().unwrap(),
        ],
    ));
    let cap = dir.join("capture");
    std::fs::create_dir_all(&cap).unwrap();
    for r in 0..5 {
        for c in 0..5 {
            std::fs::copy(
                lf.join(format!("views/r{r:02}_c{c:02}.png")),
                cap.join(format!("cap_{:02}_{:02}.png", r + 1, c + 1)),
            )
            .unwrap();
        }
    }
    (lf, cap)
}

#[test]
fn depth_is_estimated_measured_and_used_for_pixel_refocus() {
    let dir = tmp("depth");
    let (lf, cap) = lytro_like_capture(&dir);
    let (lf_s, cap_s) = (lf.to_str().unwrap(), cap.to_str().unwrap());
    let est = dir.join("est.pfm");
    let conf = dir.join("conf.pfm");
    let preview = dir.join("est.png");
    // On the manifest, which has the exact depth: the metrics against it are printed.
    let out = ok(&lfvr(
        &dir,
        &[
            "estimate-depth",
            lf_s,
            "-o",
            est.to_str().unwrap(),
            "--confidence",
            conf.to_str().unwrap(),
            "--preview",
            preview.to_str().unwrap(),
        ],
    ));
    assert!(
        out.contains("against the light field's own depth map"),
        "{out}"
    );
    assert_eq!(png_size(&preview), (96, 64));
    // eval-depth of the estimate against the manifest's truth written as a disparity PFM
    // agrees with what estimate-depth printed.
    let truth = lightfield::depth::exact_disparity(&lightfield::io::read_light_field(&lf).unwrap())
        .unwrap();
    let write_disparity = |path: &Path, values: Vec<f32>| {
        let map = lightfield::DepthMap::new(96, 64, values, lightfield::DepthKind::Disparity);
        lightfield::io::write_depth(path, &map.unwrap(), 1.0).unwrap();
    };
    let truth_path = dir.join("truth.pfm");
    write_disparity(&truth_path, truth.clone());
    let eval = ok(&lfvr(
        &dir,
        &[
            "eval-depth",
            est.to_str().unwrap(),
            truth_path.to_str().unwrap(),
            "--confidence",
            conf.to_str().unwrap(),
            "--json",
        ],
    ));
    let j = last_json(&eval);
    let bp = j["all"]["badpix_007"].as_f64().unwrap();
    let line = out
        .lines()
        .find(|l| l.starts_with("all"))
        .expect("an `all` metrics line");
    assert!(
        line.contains(&format!("BadPix0.07 {bp:6.2} %")),
        "{line} vs {bp}"
    );
    // 5x5 views of 96x64 (measured 34 %; `lightfield::depth`'s tests hold the quality).
    assert!(bp < 45.0, "BadPix0.07 {bp}");
    assert!(j["confident"]["badpix_007"].as_f64().unwrap() <= bp);
    // The HCI sign: the negated truth under --truth-sign hci measures the same.
    let hci = dir.join("gt_disp_lowres.pfm");
    write_disparity(&hci, truth.iter().map(|v| -v).collect());
    let eval_hci = ok(&lfvr(
        &dir,
        &[
            "eval-depth",
            est.to_str().unwrap(),
            hci.to_str().unwrap(),
            "--json",
        ],
    ));
    assert!(eval_hci.contains("HCI benchmark's"), "{eval_hci}");
    assert_eq!(last_json(&eval_hci)["all"], j["all"]);

    // A capture without depth: --pixel estimates it once, then reuses the cache.
    let near = dir.join("near.png");
    let first = lfvr(
        &dir,
        &[
            "refocus",
            cap_s,
            "--pixel",
            "48,40",
            "-o",
            near.to_str().unwrap(),
        ],
    );
    ok(&first);
    let log = String::from_utf8_lossy(&first.stderr);
    assert!(log.contains("has no depth map: estimating"), "{log}");
    assert!(log.contains("computed now"), "{log}");
    let again = lfvr(
        &dir,
        &[
            "refocus",
            cap_s,
            "--pixel",
            "48,40",
            "-o",
            near.to_str().unwrap(),
            "--force",
        ],
    );
    ok(&again);
    assert!(String::from_utf8_lossy(&again.stderr).contains("(cached "));
    // The slope it chose focuses the estimated disparity under the pixel, which is close to
    // the exact one.
    let slope: f64 = String::from_utf8_lossy(&again.stdout)
        .split("at slope ")
        .nth(1)
        .and_then(|s| s.split_whitespace().next())
        .and_then(|s| s.parse().ok())
        .expect("the slope in the log");
    let exact = truth[40 * 96 + 48] as f64 * 4.0 / 5.0;
    assert!((slope - exact).abs() < 0.1, "slope {slope}, exact {exact}");

    // convert --estimate-depth writes a field that carries the estimate.
    let with = dir.join("with_depth.lfvr");
    ok(&lfvr(
        &dir,
        &[
            "convert",
            cap_s,
            "--estimate-depth",
            "-o",
            with.to_str().unwrap(),
        ],
    ));
    let info = ok(&lfvr(&dir, &["info", with.to_str().unwrap()]));
    assert!(info.contains("depth:       Disparity"), "{info}");
    // ... and refuses a field that has one.
    let e = lfvr(
        &dir,
        &[
            "convert",
            lf_s,
            "--estimate-depth",
            "-o",
            dir.join("x.lfvr").to_str().unwrap(),
        ],
    );
    assert!(!e.status.success());
    assert!(String::from_utf8_lossy(&e.stderr).contains("has a depth map already"));
    // Outputs: a PNG cannot hold signed disparities; existing files need --force; nothing is
    // written when one output is refused.
    let e = lfvr(
        &dir,
        &[
            "estimate-depth",
            cap_s,
            "-o",
            dir.join("d.png").to_str().unwrap(),
        ],
    );
    assert!(String::from_utf8_lossy(&e.stderr).contains(".pfm or .exr"));
    let fresh = dir.join("fresh.pfm");
    let e = lfvr(
        &dir,
        &[
            "estimate-depth",
            cap_s,
            "-o",
            fresh.to_str().unwrap(),
            "--preview",
            preview.to_str().unwrap(),
        ],
    );
    assert!(!e.status.success() && !fresh.exists());
    let e = lfvr(
        &dir,
        &[
            "estimate-depth",
            cap_s,
            "-o",
            est.to_str().unwrap(),
            "--range",
            "1,-1",
        ],
    );
    assert!(String::from_utf8_lossy(&e.stderr).contains("MIN must be below MAX"));
}

#[test]
fn reproduce_depth_writes_the_table_and_previews() {
    let dir = tmp("reproduce-depth");
    let out = dir.join("out");
    let stdout = ok(&lfvr(
        &dir,
        &[
            "reproduce",
            "depth",
            "--scenes",
            "lab",
            "--grid",
            "5x5",
            "--size",
            "64x48",
            "--spp",
            "1",
            "--out",
            out.to_str().unwrap(),
        ],
    ));
    assert!(stdout.contains("| lab | perspective | 64x48 |"), "{stdout}");
    assert!(stdout.contains("| lab | equirect | 128x64 |"), "{stdout}");
    let csv = std::fs::read_to_string(out.join("depth.csv")).unwrap();
    assert_eq!(csv.lines().count(), 3, "{csv}");
    for name in ["lab-perspective", "lab-equirect"] {
        for part in ["view", "estimate", "truth"] {
            assert!(
                out.join(format!("{name}-{part}.png")).is_file(),
                "{name}-{part}"
            );
        }
    }
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let rows = summary["rows"].as_array().unwrap();
    assert!(rows.iter().all(|r| {
        let b = r["all"]["badpix_007"].as_f64().unwrap();
        (0.0..=100.0).contains(&b)
    }));
}
