//! Command-line arguments.

use clap::{Args, Parser, Subcommand, ValueEnum};
use lightfield::mpeg::YuvCoding;
use lightfield::pose::Pose;
use lightfield::select::Algorithm;
use std::path::PathBuf;

/// Light-field VR tools: ground-truth light fields, gaze-driven refocusing, benchmarks.
#[derive(Parser, Debug)]
#[command(name = "lfvr", version, about, long_about = None)]
pub struct Cli {
    /// The subcommand.
    #[command(subcommand)]
    pub command: Command,
}

/// Subcommands.
#[derive(Subcommand, Debug)]
pub enum Command {
    /// Render ground-truth data sets with the built-in ray tracer.
    #[command(subcommand)]
    Generate(Generate),
    /// Refocus a light field at a slope, a depth or the depth under a pixel.
    Refocus(RefocusArgs),
    /// Convert a light field between formats (manifest folder <-> packed file).
    Convert(ConvertArgs),
    /// Print a light field's grid, size, projection, calibration and depth range.
    Info(InfoArgs),
    /// Estimate the disparity of a light field's centre from its views (plane sweep with
    /// guided cost filtering), for captures without a depth map; measured against the field's
    /// own depth map when it has one.
    EstimateDepth(EstimateDepthArgs),
    /// The HCI 4D benchmark's disparity metrics (BadPix 0.07 / 0.03 / 0.01, MSE x 100) of an
    /// estimate against a ground truth, over all pixels and over the confident half.
    EvalDepth(EvalDepthArgs),
    /// The auto-refocus demo: a lab light-field panorama refocused where a scripted gaze looks.
    Demo(DemoArgs),
    /// 3DoF+ view selection for one head pose on an MPEG multi-view + depth dataset.
    Select(SelectArgs),
    /// Synthesize the view at a head pose from a dataset's reference views (RVS-style: triangle
    /// warp, blending, inpainting), chosen by name or by the view selector; or run an RVS
    /// synthesis configuration file.
    Synth(SynthArgs),
    /// Image quality of one image against a reference: PSNR (RGB, BT.709 luma), SSIM, and
    /// WS-PSNR for equirectangular images, optionally over a mask.
    Metrics(MetricsArgs),
    /// Offline view selection (thesis 4.3.2): precompute sets on the Table 4.4 viewpoint grid
    /// (sharded), merge the shards.
    #[command(subcommand)]
    Offline(Offline),
    /// Benchmarks, each figure next to a baseline measured in the same run.
    #[command(subcommand)]
    Bench(Bench),
    /// Reproduce the thesis's experiments: CSV tables, PNG plots and a markdown report.
    #[command(subcommand)]
    Reproduce(Reproduce),
}

/// `lfvr reproduce ...`
#[derive(Subcommand, Debug)]
pub enum Reproduce {
    /// The 3DoF+ view-selection experiments (thesis 4.4, Figs. 4.8, 4.9, 4.11-4.14) over a
    /// head trace on a generated Museum-rig dataset.
    Selection(ReproduceSelection),
    /// The auto-refocus experiments (thesis 3.3: Table 3.1, Figs. 3.5-3.7) on the generated lab
    /// panorama: the proposed system and the baseline over random gaze pixels, N and eps varied.
    Refocus(ReproduceRefocus),
    /// Depth estimation (`lfvr estimate-depth`) on rendered light fields against their exact
    /// disparity: the HCI benchmark's metrics per scene and projection, previews, a report.
    Depth(ReproduceDepth),
}

/// `lfvr reproduce depth`
#[derive(Args, Debug)]
pub struct ReproduceDepth {
    /// Scenes (built-in names or scene JSON files), each rendered through a perspective
    /// camera array; the lab also as an equirectangular panorama.
    #[arg(long, value_delimiter = ',', default_values_t = ["lab".to_string(), "museum".to_string(), "planes".to_string()])]
    pub scenes: Vec<String>,
    /// Angular grid.
    #[arg(long, default_value = "7x7", value_parser = parse_pair)]
    pub grid: (usize, usize),
    /// Perspective view size [default: 512x384; --quick: 256x192]; panoramas are twice as wide.
    #[arg(long, value_parser = parse_pair)]
    pub size: Option<(usize, usize)>,
    /// Supersamples per pixel and axis of the renders (1 aliases the scenes' fine textures,
    /// which real optics do not).
    #[arg(long, value_parser = spp_range(), default_value_t = 2)]
    pub spp: usize,
    /// A smaller run for a first look.
    #[arg(long)]
    pub quick: bool,
    /// Output folder (written whole at the end).
    #[arg(long)]
    pub out: PathBuf,
    /// Replace an existing output folder.
    #[arg(long)]
    pub force: bool,
}

/// `lfvr reproduce refocus`
#[derive(Args, Debug)]
pub struct ReproduceRefocus {
    /// Run the protocol on this light field instead of the generated lab panorama (any
    /// readable one, e.g. a Lytro capture; without a depth map its disparity is estimated and
    /// cached); --grid and --size are then ignored.
    #[arg(long)]
    pub input: Option<PathBuf>,
    /// Angular grid of the lab panorama, `UxV`.
    #[arg(long, default_value = "7x7", value_parser = parse_pair)]
    pub grid: (usize, usize),
    /// View size, `WxH` [default: 3840x1920, the thesis's testbed; --quick: 960x480].
    #[arg(long, value_parser = parse_pair)]
    pub size: Option<(usize, usize)>,
    /// Runs, 1 to 100 [default: 6, as the thesis; --quick: 2].
    #[arg(long, value_parser = count_range(100))]
    pub runs: Option<usize>,
    /// Random gaze pixels per run, 1 to 100 000 [default: 50, as the thesis; --quick: 25].
    #[arg(long, value_parser = count_range(100_000))]
    pub pixels: Option<usize>,
    /// Seed of the pixels.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Cache sizes N of Fig. 3.6 (at the default eps), each 1 to 256.
    #[arg(long, value_delimiter = ',', value_parser = count_range(MAX_CACHE_SIZE), default_values_t = [5usize, 10, 15, 20])]
    pub cache_sizes: Vec<usize>,
    /// Depth tolerances eps of Fig. 3.7, in normalised depth (at the default N).
    #[arg(long, value_delimiter = ',', default_values_t = [0.005f64, 0.001, 0.0005])]
    pub tolerances: Vec<f64>,
    /// A smaller run for a first look: 960x480 views, 2 runs of 25 pixels.
    #[arg(long)]
    pub quick: bool,
    /// Output folder (written whole at the end).
    #[arg(long)]
    pub out: PathBuf,
    /// Replace an existing output folder.
    #[arg(long)]
    pub force: bool,
}

/// `lfvr reproduce selection`
#[derive(Args, Debug)]
pub struct ReproduceSelection {
    /// The camera rig (a built-in one or an MPEG camera file).
    #[command(flatten)]
    pub rig: RigArgs,
    /// Scene the dataset is rendered from (built-in name or scene JSON); rendered once and
    /// cached.
    #[arg(long, default_value = "museum")]
    pub scene: String,
    /// Resolution scale of the dataset (1 = the rig's 2048x2048) [default: 1, --quick: 0.25].
    #[arg(long)]
    pub scale: Option<f64>,
    /// Pose trace (RVS CSV: X,Y,Z,Yaw,Pitch,Roll); default: a generated one
    /// (`lfvr generate trace` defaults and `--seed`).
    #[arg(long)]
    pub trace: Option<PathBuf>,
    /// Frames of the generated trace [default: 1200, the thesis's user trace; --quick: 120].
    #[arg(long, value_parser = frames_range())]
    pub frames: Option<usize>,
    /// Seed of the generated trace.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Views per set.
    #[arg(short, default_value_t = lightfield::select::DEFAULT_VIEWS)]
    pub k: usize,
    /// The camera of the camera file whose projection and size the target view has (e.g.
    /// `viewport`, the rig's 90-degree perspective view, or a source view such as `v0`);
    /// default: the 360-degree `center` panorama (the thesis's player shows the synthesized
    /// view on a sphere), else the first source view's.
    #[arg(long)]
    pub target_camera: Option<String>,
    /// Mask down-sampling ratio of the selection (the thesis recommends 8).
    #[arg(short, default_value_t = lightfield::select::RECOMMENDED_RATIO)]
    pub d: usize,
    /// Down-sampling ratio of the masks that coverage is measured on [default: 2, --quick: 1].
    #[arg(long)]
    pub eval_d: Option<usize>,
    /// Time every d in {1, 2, 4, 8, 16} on every N-th frame (Figs. 4.11, 4.12).
    #[arg(long, default_value_t = 10)]
    pub timing_every: usize,
    /// Time brute force on every N-th frame at each d (it takes seconds at d = 1).
    #[arg(long, default_value_t = 100)]
    pub optimal_every: usize,
    /// Frames (evenly spread over the trace) whose views are synthesized from each algorithm's
    /// set and measured (Fig. 4.10) [default: 10; --quick: 6]; 0 skips Fig. 4.10.
    #[arg(long)]
    pub synth_frames: Option<usize>,
    /// A smaller run for a first look: scale 0.25, 120 frames, coverage at d = 1.
    #[arg(long)]
    pub quick: bool,
    /// Output folder (written whole at the end).
    #[arg(long)]
    pub out: PathBuf,
    /// Replace an existing output folder.
    #[arg(long)]
    pub force: bool,
}

/// `lfvr generate ...`
#[derive(Subcommand, Debug)]
pub enum Generate {
    /// A light field (U x V views + exact depth map + manifest).
    Lightfield(GenerateLightField),
    /// A smooth, seeded head-pose trace in the RVS pose-trace CSV format (X,Y,Z,Yaw,Pitch,Roll).
    Trace(GenerateTrace),
    /// A multi-view + depth dataset in the MPEG format (camera JSON + YUV texture + YUV depth)
    /// for every source camera of an MPEG camera file.
    Mvd(GenerateMvd),
    /// The ground-truth view of a dataset's scene at a head pose (the reference for synthesis
    /// and selection experiments): colour PNG and optional depth (EXR, metres).
    Target(GenerateTarget),
    /// An MPEG camera file (RVS 3.0 JSON) of a built-in rig: `museum` (outward-facing
    /// 180-degree ERP cameras on a sphere, like TechnicolorMuseum) or `classroom` (360-degree
    /// ERP cameras on a small hexagonal grid, like ClassroomVideo).
    Rig(GenerateRig),
    /// A scene description (JSON) of a built-in scene, to edit and pass back as `--scene FILE`.
    Scene(GenerateScene),
}

/// `lfvr generate scene`
#[derive(Args, Debug)]
pub struct GenerateScene {
    /// The built-in scene (`lab` or `museum`).
    pub name: String,
    /// Output scene file (JSON).
    #[arg(short, long)]
    pub output: PathBuf,
    /// Replace an existing output file.
    #[arg(long)]
    pub force: bool,
}

/// The built-in rig layouts.
#[derive(ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum RigChoice {
    /// 24 outward-facing 180 x 180-degree ERP cameras of 2048 x 2048 on a 0.3 m sphere around
    /// (0, 0, 1.65), like TechnicolorMuseum.
    Museum,
    /// 15 360-degree ERP cameras of 4096 x 2048 on a hexagonal grid of 6 cm spacing around
    /// the origin, like ClassroomVideo.
    Classroom,
}

/// Which camera rig a 3DoF+ command works on: an MPEG camera file, or a built-in rig.
#[derive(Args, Debug, Clone)]
pub struct RigArgs {
    /// MPEG camera parameter file (RVS or TMIV JSON) of the rig, e.g. TechnicolorMuseum.json
    /// from MPEG's content [default: the built-in rig named by --rig].
    #[arg(long, conflicts_with = "rig")]
    pub cameras: Option<PathBuf>,
    /// The built-in rig used when no --cameras file is given (`lfvr generate rig` writes it
    /// as a camera file).
    #[arg(long, value_enum, default_value_t = RigChoice::Museum)]
    pub rig: RigChoice,
}

/// `lfvr generate rig`
#[derive(Args, Debug)]
pub struct GenerateRig {
    /// The rig layout.
    #[arg(long, value_enum, default_value_t = RigChoice::Museum)]
    pub layout: RigChoice,
    /// Number of source cameras (museum layout) [default: 24].
    #[arg(long)]
    pub views: Option<usize>,
    /// Distance of the cameras from the rig centre, metres (museum layout) [default: 0.3].
    #[arg(long)]
    pub radius: Option<f64>,
    /// Half-angle of the spherical cap the cameras sit on, degrees, around the forward axis;
    /// 180 is the whole sphere (museum layout) [default: 180].
    #[arg(long)]
    pub cap_deg: Option<f64>,
    /// Grid spacing, metres (classroom layout) [default: 0.06].
    #[arg(long)]
    pub spacing: Option<f64>,
    /// Output camera file (JSON).
    #[arg(short, long)]
    pub output: PathBuf,
    /// Replace an existing output file.
    #[arg(long)]
    pub force: bool,
}

/// `lfvr generate target`
#[derive(Args, Debug)]
pub struct GenerateTarget {
    /// Dataset folder (from `lfvr generate mvd`); the target camera is its first source view's
    /// projection at the pose.
    #[arg(long)]
    pub dataset: PathBuf,
    /// The scene (built-in name or scene JSON) [default: the one the dataset's `render.json`
    /// records; needed for a dataset without one].
    #[arg(long)]
    pub scene: Option<String>,
    /// Head pose `X,Y,Z,YAW,PITCH,ROLL`: metres from the camera file's BoundingBox_center (MPEG
    /// axes: x forward, y left, z up) and degrees (positive pitch looks down, as in RVS).
    #[arg(long, value_parser = parse_pose, allow_hyphen_values = true)]
    pub pose: Pose,
    /// Supersamples per pixel and axis [default: the dataset's, at least 4: an anti-aliased
    /// truth for measuring synthesis].
    #[arg(long, value_parser = spp_range())]
    pub spp: Option<usize>,
    /// Also write the target's depth (metres; radial for ERP): EXR or PFM, or a 16-bit PNG
    /// of millimetres.
    #[arg(long)]
    pub depth: Option<PathBuf>,
    /// Output PNG.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Replace existing outputs.
    #[arg(long)]
    pub force: bool,
}

/// `lfvr generate mvd`
#[derive(Args, Debug)]
pub struct GenerateMvd {
    /// The camera rig (a built-in one or an MPEG camera file).
    #[command(flatten)]
    pub rig: RigArgs,
    /// Resolution scale of every camera (0.25 turns 2048x2048 into 512x512).
    #[arg(long, default_value_t = 0.25)]
    pub scale: f64,
    /// Built-in scene name (`lab`, `museum`, `planes`) or a scene JSON file; placed with its origin at the
    /// camera file's BoundingBox_center.
    #[arg(long, default_value = "lab")]
    pub scene: String,
    /// Only these cameras (comma-separated names); default: every source camera.
    #[arg(long, value_delimiter = ',')]
    pub views: Vec<String>,
    /// Supersamples per pixel and axis: 4 (16 samples) anti-aliases the built-in scenes'
    /// textures, so synthesized views can be measured against the true view (with 1 every
    /// synthesizer is capped near 25 dB by aliasing); 1 renders 16 times faster.
    #[arg(long, value_parser = spp_range(), default_value_t = 4)]
    pub spp: usize,
    /// Also write PNG previews of the textures into DIR/previews/.
    #[arg(long)]
    pub previews: bool,
    /// Output folder.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Replace an existing output folder.
    #[arg(long)]
    pub force: bool,
}

/// `lfvr generate trace`
#[derive(Args, Debug)]
pub struct GenerateTrace {
    /// Number of frames (the thesis's user trace has 1200).
    #[arg(long, value_parser = frames_range(), default_value_t = 1200)]
    pub frames: usize,
    /// Frames per second.
    #[arg(long, default_value_t = 30.0)]
    pub fps: f64,
    /// Random seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Centre of the motion `X,Y,Z` in metres (MPEG axes: x forward, y left, z up), as an
    /// offset: trace rows are offsets from the rig centre (`lfvr ... --trace` adds them to the
    /// camera file's BoundingBox_center, RVS to its virtual camera's position), so 0,0,0 is a
    /// head moving around the centre.
    #[arg(long, default_value = "0,0,0", value_parser = parse_vec3, allow_hyphen_values = true)]
    pub centre: [f64; 3],
    /// Largest offsets from the centre `X,Y,Z` in metres.
    #[arg(long, default_value = "0.25,0.25,0.05", value_parser = parse_vec3)]
    pub max_offset: [f64; 3],
    /// Largest yaw, pitch and roll in degrees.
    #[arg(long, default_value = "45,30,5", value_parser = parse_vec3)]
    pub max_angle: [f64; 3],
    /// Output CSV.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Replace an existing output.
    #[arg(long)]
    pub force: bool,
}

/// Output formats.
#[derive(ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum OutFormat {
    /// A folder with `lightfield.json` and PNG/EXR views.
    Manifest,
    /// One packed `.lfvr` file, memory-mapped when read.
    Packed,
}

/// Projections of generated light fields.
#[derive(ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum GenProjection {
    /// A full 360 x 180 degree equirectangular panorama (tangential view offsets).
    Equirect,
    /// A pinhole camera array looking forward (-z), like the HCI benchmark.
    Perspective,
}

/// Shared scene/camera arguments of generated light fields.
#[derive(Args, Debug, Clone)]
pub struct LightFieldSpec {
    /// Built-in scene name (`lab`) or a scene JSON file.
    #[arg(long, default_value = "lab")]
    pub scene: String,
    /// Angular grid, `UxV`.
    #[arg(long, default_value = "7x7", value_parser = parse_pair)]
    pub grid: (usize, usize),
    /// View size in pixels, `WxH`.
    #[arg(long, default_value = "3840x1920", value_parser = parse_pair)]
    pub size: (usize, usize),
    /// Distance between neighbouring views, in millimetres (0 to 100 000).
    #[arg(long, default_value_t = 4.0, value_parser = baseline_mm, allow_hyphen_values = true)]
    pub baseline_mm: f64,
    /// Projection.
    #[arg(long, value_enum, default_value_t = GenProjection::Equirect)]
    pub projection: GenProjection,
    /// Horizontal field of view of a perspective array, in degrees (above 0, below 180: a
    /// pinhole sees less than a half-space).
    #[arg(long, default_value_t = 60.0, value_parser = pinhole_fov_deg)]
    pub fov_deg: f64,
    /// Supersamples per pixel and axis (1 = pixel centres only).
    #[arg(long, value_parser = spp_range(), default_value_t = 1)]
    pub spp: usize,
}

/// `lfvr generate lightfield`
#[derive(Args, Debug)]
pub struct GenerateLightField {
    /// Scene and camera.
    #[command(flatten)]
    pub spec: LightFieldSpec,
    /// Output format.
    #[arg(long, value_enum, default_value_t = OutFormat::Manifest)]
    pub format: OutFormat,
    /// Output folder (manifest) or file (packed).
    #[arg(short, long)]
    pub output: PathBuf,
    /// Replace an existing output.
    #[arg(long)]
    pub force: bool,
}

/// `lfvr refocus`
#[derive(Args, Debug)]
#[command(group(clap::ArgGroup::new("focus").required(true).args(["slope", "depth", "pixel"])))]
pub struct RefocusArgs {
    /// Any readable light field: manifest folder, HCI folder, Lytro folder or packed file.
    pub input: PathBuf,
    /// Refocus slope in Eq. 2.4 / LFToolbox `Slope` units.
    #[arg(long, allow_hyphen_values = true)]
    pub slope: Option<f64>,
    /// Focus distance in metres (needs a calibrated light field).
    #[arg(long)]
    pub depth: Option<f64>,
    /// Focus on the depth under pixel `X,Y` (the light field's depth map, else one estimated
    /// from the views and cached).
    #[arg(long, value_parser = parse_pixel)]
    pub pixel: Option<(usize, usize)>,
    /// Use the scalar reference instead of the fast path.
    #[arg(long)]
    pub reference: bool,
    /// Output PNG (never the input).
    #[arg(short, long)]
    pub output: PathBuf,
    /// Replace an existing output.
    #[arg(long)]
    pub force: bool,
}

/// `lfvr convert`
#[derive(Args, Debug)]
pub struct ConvertArgs {
    /// Any readable light field.
    pub input: PathBuf,
    /// Output path: a `.lfvr` file is packed, anything else a manifest folder.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Force the output format instead of guessing it from the extension.
    #[arg(long, value_enum)]
    pub format: Option<OutFormat>,
    /// Estimate the disparity from the views (`lfvr estimate-depth`'s defaults) and write a
    /// light field that carries it (refused when the input has a depth map already).
    #[arg(long)]
    pub estimate_depth: bool,
    /// Replace an existing output.
    #[arg(long)]
    pub force: bool,
}

/// `lfvr estimate-depth`
#[derive(Args, Debug)]
pub struct EstimateDepthArgs {
    /// Any readable light field: manifest folder, HCI folder, Lytro folder or packed file.
    pub input: PathBuf,
    /// Output disparity map (`.pfm` or `.exr`), pixels per angular step of the centre view,
    /// `NaN` where the centre view is black (see `lightfield::depth` for the sign).
    #[arg(short, long)]
    pub output: PathBuf,
    /// Also write the confidence `0..=1` (`.pfm` or `.exr`).
    #[arg(long)]
    pub confidence: Option<PathBuf>,
    /// Also write a grey PNG of the disparity (1 % .. 99 % range to black .. white).
    #[arg(long)]
    pub preview: Option<PathBuf>,
    /// Candidate disparities `MIN,MAX` in pixels per step [default: estimated from the data].
    #[arg(long, value_parser = parse_range, allow_hyphen_values = true)]
    pub range: Option<[f32; 2]>,
    /// Number of candidates, 2 to 1024.
    #[arg(long, default_value_t = lightfield::depth::DEFAULT_STEPS, value_parser = count_range(lightfield::depth::MAX_STEPS as u64))]
    pub steps: usize,
    /// Guided-filter radius in pixels, 0 to 64.
    #[arg(long, default_value_t = lightfield::depth::DEFAULT_RADIUS)]
    pub radius: usize,
    /// Replace existing outputs.
    #[arg(long)]
    pub force: bool,
}

/// Whose sign a ground-truth disparity file has.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum DisparitySign {
    /// This suite's (`lfvr estimate-depth`'s output, manifests).
    Lfvr,
    /// The HCI 4D benchmark's (`gt_disp_lowres.pfm`): the negative of ours.
    Hci,
}

/// `lfvr eval-depth`
#[derive(Args, Debug)]
pub struct EvalDepthArgs {
    /// The estimate (`.pfm` or `.exr`, this suite's sign, as `lfvr estimate-depth` writes).
    pub estimate: PathBuf,
    /// The ground truth (`.pfm` or `.exr`).
    pub truth: PathBuf,
    /// The truth's sign [default: hci for files named `gt_disp*`, else lfvr].
    #[arg(long, value_enum)]
    pub truth_sign: Option<DisparitySign>,
    /// The estimate's confidence, for the metrics over its confident half.
    #[arg(long)]
    pub confidence: Option<PathBuf>,
    /// Print one JSON summary as the last stdout line.
    #[arg(long)]
    pub json: bool,
}

/// `lfvr info`
#[derive(Args, Debug)]
pub struct InfoArgs {
    /// Any readable light field.
    pub input: PathBuf,
    /// Verify a packed file's checksum of every view (its header and depth map are verified on
    /// every read).
    #[arg(long)]
    pub verify: bool,
}

/// `lfvr demo`
#[derive(Args, Debug)]
pub struct DemoArgs {
    /// A light field to use instead of the built-in lab panorama.
    #[arg(long)]
    pub input: Option<PathBuf>,
    /// Angular grid of the built-in panorama.
    #[arg(long, default_value = "7x7", value_parser = parse_pair)]
    pub grid: (usize, usize),
    /// Size of the built-in panorama.
    #[arg(long, default_value = "1920x960", value_parser = parse_pair)]
    pub size: (usize, usize),
    /// Number of gaze samples (random pixels, as in thesis 3.3.2), 1 to 1 000 000.
    #[arg(long, value_parser = count_range(1_000_000), default_value_t = 50)]
    pub samples: usize,
    /// Cache size N, 1 to 256.
    #[arg(long, value_parser = count_range(MAX_CACHE_SIZE), default_value_t = 20)]
    pub cache_size: usize,
    /// Depth tolerance eps (normalised depth).
    #[arg(long, default_value_t = 0.005)]
    pub tolerance: f64,
    /// Random seed of the gaze samples.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Output folder for refocused frames and the report.
    #[arg(short, long, default_value = "out/demo")]
    pub output: PathBuf,
    /// Print one JSON summary as the last stdout line.
    #[arg(long)]
    pub json: bool,
}

/// View selection algorithms.
#[derive(ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum SelectAlgo {
    /// Greedy maximum coverage (thesis Alg. 2).
    Greedy,
    /// Pixel-importance selection (thesis 4.3.1).
    Importance,
    /// Brute force over all C(n, k) sets.
    Optimal,
    /// Pose-only baseline after Dziembowski et al.
    Geometry,
    /// Every view.
    All,
    /// Look the set up in a precomputed offline table (`--offline FILE`).
    Offline,
}

impl SelectAlgo {
    /// The core's algorithm (`None` for the offline table, which is looked up, not run).
    pub fn algorithm(self) -> Option<Algorithm> {
        Some(match self {
            Self::Greedy => Algorithm::Greedy,
            Self::Importance => Algorithm::Importance,
            Self::Optimal => Algorithm::Optimal,
            Self::Geometry => Algorithm::GEOMETRY,
            Self::All => Algorithm::All,
            Self::Offline => return None,
        })
    }
}

/// `lfvr offline ...`
#[derive(Subcommand, Debug)]
pub enum Offline {
    /// Compute the sets of one shard of the Table 4.4 grid (x, y in -0.3..0.3 m by 0.1; yaw,
    /// pitch in -50..50 degrees by 10: 5929 viewpoints).
    Build(OfflineBuild),
    /// Join shards into one table.
    Merge(OfflineMerge),
}

/// `lfvr offline build`
#[derive(Args, Debug)]
pub struct OfflineBuild {
    /// A dataset folder written by `lfvr generate mvd`.
    #[arg(long)]
    pub dataset: PathBuf,
    /// Algorithm that makes the sets (greedy, optimal, importance, geometry).
    #[arg(long, value_enum, default_value_t = SelectAlgo::Greedy)]
    pub algo: SelectAlgo,
    /// Views per set.
    #[arg(short, value_parser = count_range(MAX_VIEWS_PER_SET), default_value_t = lightfield::select::DEFAULT_VIEWS)]
    pub k: usize,
    /// Mask down-sampling ratio.
    #[arg(short, default_value_t = lightfield::select::RECOMMENDED_RATIO)]
    pub d: usize,
    /// This shard, `I/N` (0-based): every viewpoint index with index % N == I.
    #[arg(long, default_value = "0/1", value_parser = parse_shard)]
    pub shard: (usize, usize),
    /// Output JSON (not inside the dataset).
    #[arg(short, long)]
    pub output: PathBuf,
    /// Replace an existing output.
    #[arg(long)]
    pub force: bool,
}

/// `lfvr offline merge`
#[derive(Args, Debug)]
pub struct OfflineMerge {
    /// The shard files.
    #[arg(required = true)]
    pub parts: Vec<PathBuf>,
    /// Output JSON (never one of the shards).
    #[arg(short, long)]
    pub output: PathBuf,
    /// Replace an existing output.
    #[arg(long)]
    pub force: bool,
}

/// Most focal slices a cache may hold (each is a whole refocused panorama in memory; the thesis
/// uses up to 20).
pub const MAX_CACHE_SIZE: u64 = 256;

/// Most views per selected set (brute force over `C(n, k)` sets is what limits `k` in practice).
pub const MAX_VIEWS_PER_SET: u64 = 64;

/// A count from 1 to `max`, checked when the command line is parsed.
fn count_range(max: u64) -> clap::builder::RangedU64ValueParser<usize> {
    clap::builder::RangedU64ValueParser::<usize>::new().range(1..=max)
}

/// Supersamples per pixel and axis: 1 to 16 (256 samples a pixel; more only takes longer).
fn spp_range() -> clap::builder::RangedU64ValueParser<usize> {
    clap::builder::RangedU64ValueParser::<usize>::new().range(1..=16)
}

/// A pinhole's field of view in degrees: finite, above 0 and below 180.
fn pinhole_fov_deg(s: &str) -> Result<f64, String> {
    let v: f64 = s
        .trim()
        .parse()
        .map_err(|_| format!("`{s}` is not a number of degrees"))?;
    if !(v.is_finite() && v > 0.0 && v < 180.0) {
        return Err(format!(
            "a pinhole's field of view is above 0 and below 180 degrees, got {v}"
        ));
    }
    Ok(v)
}

/// A baseline in millimetres: finite, 0 to 100 000 (100 m).
fn baseline_mm(s: &str) -> Result<f64, String> {
    let v: f64 = s
        .trim()
        .parse()
        .map_err(|_| format!("`{s}` is not a number of millimetres"))?;
    if !(v.is_finite() && (0.0..=100_000.0).contains(&v)) {
        return Err(format!("the baseline is 0 to 100 000 mm (100 m), got {v}"));
    }
    Ok(v)
}

/// Frames of a trace: 1 to 1 000 000 (nine hours at 30 fps).
fn frames_range() -> clap::builder::RangedU64ValueParser<usize> {
    clap::builder::RangedU64ValueParser::<usize>::new().range(1..=1_000_000)
}

/// Parses `I/N` with `I < N`.
pub fn parse_shard(s: &str) -> Result<(usize, usize), String> {
    let (i, n) = s
        .split_once('/')
        .ok_or_else(|| format!("expected I/N, e.g. 0/4, got `{s}`"))?;
    let (i, n): (usize, usize) = (
        i.trim()
            .parse()
            .map_err(|_| format!("`{i}` is not a shard index"))?,
        n.trim()
            .parse()
            .map_err(|_| format!("`{n}` is not a shard count"))?,
    );
    if n == 0 || i >= n {
        return Err(format!("shard {i}/{n}: expected 0 <= I < N"));
    }
    Ok((i, n))
}

/// `lfvr select`
#[derive(Args, Debug)]
pub struct SelectArgs {
    /// A dataset folder written by `lfvr generate mvd` (cameras.json + YUV files).
    #[arg(long)]
    pub dataset: PathBuf,
    /// Head pose `X,Y,Z,YAW,PITCH,ROLL`: metres from the camera file's BoundingBox_center (MPEG
    /// axes: x forward, y left, z up) and degrees (positive pitch looks down, as in RVS).
    #[arg(long, value_parser = parse_pose, allow_hyphen_values = true)]
    pub pose: Pose,
    /// Algorithm.
    #[arg(long, value_enum, default_value_t = SelectAlgo::Greedy)]
    pub algo: SelectAlgo,
    /// Number of views to select.
    #[arg(short, default_value_t = lightfield::select::DEFAULT_VIEWS)]
    pub k: usize,
    /// Down-sampling ratio d of the masks (1, 2, 4, 8, 16; thesis recommends 8).
    #[arg(short, default_value_t = lightfield::select::RECOMMENDED_RATIO)]
    pub d: usize,
    /// Write each reference view's filtered mask as a 1-bit PNG named after the view into this
    /// folder, written whole (an existing folder needs `--force`).
    #[arg(long)]
    pub masks: Option<PathBuf>,
    /// The offline table for `--algo offline` (from `lfvr offline merge`).
    #[arg(long)]
    pub offline: Option<PathBuf>,
    /// Print one JSON object as the last stdout line.
    #[arg(long)]
    pub json: bool,
    /// Replace an existing `--masks` folder.
    #[arg(long)]
    pub force: bool,
}

/// Hole filling of `lfvr synth`.
#[derive(ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum InpaintChoice {
    /// From the background side of each hole (depth-aware).
    Background,
    /// RVS's fill from the nearest covered pixel.
    Nearest,
    /// No filling (holes stay black).
    None,
}

/// `lfvr synth`
#[derive(Args, Debug)]
pub struct SynthArgs {
    /// An RVS synthesis configuration (JSON, as MPEG's RVS 4 takes it) to run instead of
    /// `--dataset`: its cameras, images, outputs (YUV 4:2:0 at the virtual camera's bit depth,
    /// or PNG / EXR by extension), pose trace and frames.
    #[arg(conflicts_with_all = ["dataset", "pose", "views", "target_camera", "depth", "mask"])]
    pub config: Option<PathBuf>,
    /// A dataset folder (cameras.json + YUV files, e.g. from `lfvr generate mvd`).
    #[arg(long, required_unless_present = "config")]
    pub dataset: Option<PathBuf>,
    /// Head pose `X,Y,Z,YAW,PITCH,ROLL`: metres from the camera file's BoundingBox_center (MPEG
    /// axes: x forward, y left, z up) and degrees (positive pitch looks down), as `lfvr select`.
    #[arg(long, value_parser = parse_pose, allow_hyphen_values = true, required_unless_present = "config")]
    pub pose: Option<Pose>,
    /// The reference views (comma-separated names); default: the views `--select` chooses.
    #[arg(long, value_delimiter = ',')]
    pub views: Vec<String>,
    /// The selector that picks the views when `--views` is not given.
    #[arg(long, value_enum, default_value_t = SelectAlgo::Greedy)]
    pub select: SelectAlgo,
    /// Views the selector picks.
    #[arg(short, default_value_t = lightfield::select::DEFAULT_VIEWS)]
    pub k: usize,
    /// Mask down-sampling ratio of the selector (1, 2, 4, 8 or 16).
    #[arg(short, default_value_t = lightfield::select::RECOMMENDED_RATIO)]
    pub d: usize,
    /// The camera of the dataset whose projection and size the target has (e.g. `center`, the
    /// rig's 360-degree panorama); default: the first source view's.
    #[arg(long)]
    pub target_camera: Option<String>,
    /// RVS's BlendingFactor: the exponent of the blending weight (quality / depth)^f
    /// [default: 5].
    #[arg(long)]
    pub blending_factor: Option<f64>,
    /// How pixels no view covers are filled.
    #[arg(long, value_enum, default_value_t = InpaintChoice::Background)]
    pub inpaint: InpaintChoice,
    /// Use the straightforward single-threaded reference synthesizer instead of the fast path
    /// (same method; for checking results).
    #[arg(long)]
    pub reference: bool,
    /// Output colour PNG.
    #[arg(
        short,
        long,
        required_unless_present = "config",
        conflicts_with = "config"
    )]
    pub output: Option<PathBuf>,
    /// Also write the synthesized depth (metres; radial for ERP targets): EXR or PFM, or a
    /// 16-bit PNG of millimetres.
    #[arg(long)]
    pub depth: Option<PathBuf>,
    /// Also write the coverage mask before inpainting (1-bit PNG, white = covered).
    #[arg(long)]
    pub mask: Option<PathBuf>,
    /// Replace existing outputs.
    #[arg(long)]
    pub force: bool,
    /// How the YUV textures (and YUV outputs) code colour, e.g. "BT.709 limited range" or
    /// bt601-full [default: what the dataset's `render.json` records (beside the input camera
    /// file for a configuration), else BT.709 limited range, as MPEG content uses].
    #[arg(long, value_parser = parse_yuv_coding)]
    pub yuv_coding: Option<YuvCoding>,
    /// Print one JSON object as the last stdout line.
    #[arg(long)]
    pub json: bool,
}

/// `lfvr metrics`
#[derive(Args, Debug)]
pub struct MetricsArgs {
    /// The image to measure (PNG of any bit depth, EXR, or YUV with `--yuv-camera`).
    pub image: PathBuf,
    /// The reference image, of the same size (e.g. the true view from `lfvr generate target`).
    pub reference: PathBuf,
    /// Measure only where this mask image is white (e.g. the coverage mask of `lfvr synth
    /// --mask`, or the pixels a source camera can see).
    #[arg(long)]
    pub mask: Option<PathBuf>,
    /// The images are equirectangular panoramas spanning 180 degrees vertically: also report
    /// WS-PSNR (rows weighted by the cosine of their latitude, as MPEG measures 360 video).
    #[arg(long)]
    pub equirect: bool,
    /// For `.yuv` images: `CAMERAS.json:NAME`, the MPEG camera whose `Resolution`,
    /// `BitDepthColor` and `ColorSpace` the YUV file has (planar 4:2:0 or 4:0:0, BT.709 limited
    /// range, as RVS and TMIV write it).
    #[arg(long)]
    pub yuv_camera: Option<String>,
    /// For `.yuv` images: the frame to compare.
    #[arg(long, default_value_t = 0)]
    pub frame: usize,
    /// How YUV images code colour [default: what the `render.json` beside `--yuv-camera`'s
    /// file records, else BT.709 limited range].
    #[arg(long, value_parser = parse_yuv_coding)]
    pub yuv_coding: Option<YuvCoding>,
    /// The image is a PNG that OpenCV converted from YUV samples, as MPEG's RVS writes PNG
    /// output from YUV inputs: undo OpenCV's BT.601 full-range conversion and decode the
    /// samples with the YUV coding (`--yuv-coding`, at `--yuv-camera`'s `BitDepthColor`, else
    /// 10 bits). Read as it is, such a PNG of BT.709 limited-range content measured 34 dB
    /// luma against the YUV it came from; undone, 58 dB (the PNG's 8-bit rounding).
    #[arg(long)]
    pub opencv_png: bool,
    /// Print one JSON object as the last stdout line.
    #[arg(long)]
    pub json: bool,
}

/// Parses a YUV coding such as `"BT.709 limited range"` or `bt601-full`.
pub fn parse_yuv_coding(s: &str) -> Result<YuvCoding, String> {
    s.parse()
}

/// Parses `X,Y,Z,YAW,PITCH,ROLL`.
pub fn parse_pose(s: &str) -> Result<Pose, String> {
    s.parse()
}

/// `lfvr bench ...`
#[derive(Subcommand, Debug)]
pub enum Bench {
    /// Refocus paths against the memory-bandwidth limit and the scalar reference.
    Refocus(BenchRefocus),
    /// Mask generation and view selection on a generated Museum-rig dataset.
    Select(BenchSelect),
    /// View synthesis (fast path against the reference) and its quality against the true view.
    Synth(BenchSynth),
    /// Depth estimation from the views (`lfvr estimate-depth`) against reading the views once.
    Depth(BenchDepth),
    /// Gaze depth of field on a synthesized view, both methods, against the true thin lens.
    Focus(BenchFocus),
}

/// `lfvr bench focus`
#[derive(Args, Debug)]
pub struct BenchFocus {
    /// The generated dataset and the eye's head pose.
    #[command(flatten)]
    pub data: BenchDataset,
    /// The eye's perspective view, `WxH` pixels.
    #[arg(long, default_value = "512x512", value_parser = parse_pair)]
    pub size: (usize, usize),
    /// Its horizontal field of view, degrees.
    #[arg(long, default_value_t = 60.0, value_parser = pinhole_fov_deg)]
    pub fov_deg: f64,
    /// The gaze pixel `X,Y` whose synthesized depth is focused [default: the centre].
    #[arg(long, value_parser = parse_pixel)]
    pub gaze: Option<(usize, usize)>,
    /// Pupil diameter in millimetres: method A's disc; method B's square aperture and the
    /// lens's have its area.
    #[arg(long, default_value_t = 20.0)]
    pub pupil_mm: f64,
    /// Eye positions per axis of method B, one run each (comma-separated, 1 to 9).
    #[arg(long, value_delimiter = ',', default_value = "3,5",
          value_parser = count_range(9))]
    pub views_per_axis: Vec<usize>,
    /// Aperture samples per axis of the true thin lens.
    #[arg(long, value_parser = count_range(32), default_value_t = 8)]
    pub lens_samples: usize,
    /// Pixel samples per axis of the true thin lens and the true pinhole view.
    #[arg(long, value_parser = spp_range(), default_value_t = 2)]
    pub lens_spp: usize,
    /// Views selected by the hole-aware greedy algorithm.
    #[arg(short, default_value_t = lightfield::select::DEFAULT_VIEWS)]
    pub k: usize,
    /// Down-sampling ratio of the selection's masks.
    #[arg(short, default_value_t = lightfield::select::RECOMMENDED_RATIO)]
    pub d: usize,
    /// Timed runs of the synthesis and of method A (medians; method B runs once).
    #[arg(long, value_parser = count_range(100), default_value_t = 3)]
    pub runs: usize,
    /// A folder for the images (the truth, the true pinhole view and each method's).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Replace an existing --out folder.
    #[arg(long)]
    pub force: bool,
    /// Print one JSON object as the last stdout line.
    #[arg(long)]
    pub json: bool,
}

/// `lfvr bench depth`
#[derive(Args, Debug)]
pub struct BenchDepth {
    /// A light field to estimate (e.g. a Lytro folder) instead of the generated lab panorama.
    #[arg(long)]
    pub input: Option<PathBuf>,
    /// Angular grid of the lab panorama.
    #[arg(long, default_value = "7x7", value_parser = parse_pair)]
    pub grid: (usize, usize),
    /// Size of the lab panorama.
    #[arg(long, default_value = "3840x1920", value_parser = parse_pair)]
    pub size: (usize, usize),
    /// Timed runs per figure (the median is reported), 1 to 100.
    #[arg(long, value_parser = count_range(100), default_value_t = 3)]
    pub runs: usize,
    /// Print one JSON object as the last stdout line.
    #[arg(long)]
    pub json: bool,
}

/// `lfvr bench select`
#[derive(Args, Debug)]
pub struct BenchSelect {
    /// The camera rig (a built-in one or an MPEG camera file).
    #[command(flatten)]
    pub rig: RigArgs,
    /// Resolution scale of the generated dataset (1 = the rig's 2048x2048).
    #[arg(long, default_value_t = 1.0)]
    pub scale: f64,
    /// Views per set.
    #[arg(short, value_parser = count_range(MAX_VIEWS_PER_SET), default_value_t = lightfield::select::DEFAULT_VIEWS)]
    pub k: usize,
    /// Timed runs per figure (medians; d = 1 runs at most 3 times).
    #[arg(long, value_parser = count_range(1000), default_value_t = 5)]
    pub runs: usize,
    /// Print one JSON object as the last stdout line.
    #[arg(long)]
    pub json: bool,
}

/// The generated dataset of `lfvr bench synth` and `lfvr bench focus` (cached between runs),
/// and the head pose in it.
#[derive(Args, Debug)]
pub struct BenchDataset {
    /// The camera rig (a built-in one or an MPEG camera file).
    #[command(flatten)]
    pub rig: RigArgs,
    /// Built-in scene name or scene JSON file the dataset and the true view are rendered from.
    #[arg(long, default_value = "museum")]
    pub scene: String,
    /// Resolution scale of the generated dataset (1 = the rig's 2048x2048).
    #[arg(long, default_value_t = 1.0)]
    pub scale: f64,
    /// Supersamples per pixel and axis of the dataset (and of `bench synth`'s true view):
    /// anti-aliased ground truth; with 1 the scenes' textures alias and every synthesizer is
    /// capped near 25 dB.
    #[arg(long, value_parser = spp_range(), default_value_t = 4)]
    pub spp: usize,
    /// Head pose `X,Y,Z,YAW,PITCH,ROLL` (metres from the rig centre, degrees, MPEG axes).
    #[arg(long, value_parser = parse_pose, allow_hyphen_values = true,
          default_value = "0.1,-0.1,0,20,-10,0")]
    pub pose: Pose,
}

/// `lfvr bench synth`
#[derive(Args, Debug)]
pub struct BenchSynth {
    /// The generated dataset and the head pose.
    #[command(flatten)]
    pub data: BenchDataset,
    /// Views selected by the hole-aware greedy algorithm.
    #[arg(short, default_value_t = lightfield::select::DEFAULT_VIEWS)]
    pub k: usize,
    /// Down-sampling ratio of the selection's masks.
    #[arg(short, default_value_t = lightfield::select::RECOMMENDED_RATIO)]
    pub d: usize,
    /// Timed runs of the fast path (median; the reference runs once).
    #[arg(long, default_value_t = 5)]
    pub runs: usize,
    /// Skip the single-threaded reference (then `reference_ms` is null).
    #[arg(long)]
    pub no_reference: bool,
    /// The widest vectors the synthesizer's kernels may use (the CPU's widest if narrower).
    #[arg(long, value_enum, default_value_t = LanesChoice::Avx512)]
    pub lanes: LanesChoice,
    /// Print one JSON object as the last stdout line.
    #[arg(long)]
    pub json: bool,
}

/// The vector instructions of the synthesizer's kernels ([`lightfield::synth::Lanes`]).
#[derive(ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum LanesChoice {
    /// The CPU's baseline vectors (SSE2 on x86-64).
    Baseline,
    /// AVX2.
    Avx2,
    /// AVX-512 in the raster's lanes, AVX2 elsewhere.
    Avx512,
}

impl From<LanesChoice> for lightfield::synth::Lanes {
    fn from(c: LanesChoice) -> Self {
        match c {
            LanesChoice::Baseline => Self::Baseline,
            LanesChoice::Avx2 => Self::Avx2,
            LanesChoice::Avx512 => Self::Avx512,
        }
    }
}

/// `lfvr bench refocus`
#[derive(Args, Debug)]
pub struct BenchRefocus {
    /// Angular grid.
    #[arg(long, default_value = "7x7", value_parser = parse_pair)]
    pub grid: (usize, usize),
    /// Panorama size.
    #[arg(long, default_value = "3840x1920", value_parser = parse_pair)]
    pub size: (usize, usize),
    /// Timed runs per figure (the median is reported; the slow reference runs at most 3 times).
    #[arg(long, default_value_t = 5)]
    pub runs: usize,
    /// Cache size N for `cache_build_ms`, 1 to 256.
    #[arg(long, value_parser = count_range(MAX_CACHE_SIZE), default_value_t = 20)]
    pub cache_size: usize,
    /// Skip the scalar reference (then `reference_ms` and `max_abs_err` are null).
    #[arg(long)]
    pub no_reference: bool,
    /// Print one JSON object as the last stdout line.
    #[arg(long)]
    pub json: bool,
}

/// Parses `AxB` (or `A,B`).
pub fn parse_pair(s: &str) -> Result<(usize, usize), String> {
    let (a, b) = s
        .split_once(['x', 'X', ','])
        .ok_or_else(|| format!("expected AxB, e.g. 7x7, got `{s}`"))?;
    let a: usize = a
        .trim()
        .parse()
        .map_err(|_| format!("`{a}` is not a positive integer"))?;
    let b: usize = b
        .trim()
        .parse()
        .map_err(|_| format!("`{b}` is not a positive integer"))?;
    if a == 0 || b == 0 {
        return Err(format!("both numbers of `{s}` must be positive"));
    }
    Ok((a, b))
}

/// `MIN,MAX`: two finite numbers, the first below the second.
pub fn parse_range(s: &str) -> Result<[f32; 2], String> {
    let (a, b) = s
        .split_once(',')
        .ok_or_else(|| format!("expected MIN,MAX, e.g. -2,1.5, got `{s}`"))?;
    let num = |t: &str| -> Result<f32, String> {
        t.trim()
            .parse::<f32>()
            .ok()
            .filter(|v| v.is_finite())
            .ok_or_else(|| format!("`{t}` is not a finite number"))
    };
    let (lo, hi) = (num(a)?, num(b)?);
    if lo >= hi {
        return Err(format!("MIN must be below MAX, got {lo},{hi}"));
    }
    Ok([lo, hi])
}

/// Parses `X,Y` pixel coordinates.
pub fn parse_pixel(s: &str) -> Result<(usize, usize), String> {
    let (a, b) = s
        .split_once(',')
        .ok_or_else(|| format!("expected X,Y, e.g. 1920,960, got `{s}`"))?;
    Ok((
        a.trim()
            .parse()
            .map_err(|_| format!("`{a}` is not a pixel column"))?,
        b.trim()
            .parse()
            .map_err(|_| format!("`{b}` is not a pixel row"))?,
    ))
}

/// Parses `N` comma-separated finite numbers.
fn parse_numbers<const N: usize>(s: &str, what: &str) -> Result<[f64; N], String> {
    let v: Vec<f64> = s
        .split(',')
        .map(|t| {
            t.trim()
                .parse::<f64>()
                .map_err(|_| format!("`{t}` is not a number"))
        })
        .collect::<Result<_, _>>()?;
    match <[f64; N]>::try_from(v) {
        Ok(a) if a.iter().all(|x| x.is_finite()) => Ok(a),
        _ => Err(format!("expected {N} finite numbers {what}, got `{s}`")),
    }
}

/// Parses `A,B,C` into three finite numbers.
pub fn parse_vec3(s: &str) -> Result<[f64; 3], String> {
    parse_numbers(s, "A,B,C")
}
