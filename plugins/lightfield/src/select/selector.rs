//! The 3DoF+ view selector of a multi-view + depth dataset: what the CLI, the experiments and a
//! Bevy plugin call to choose a viewpoint's reference views.

use super::{
    DEFAULT_COHERENCE_PERCENT, GeometryWeights, HoleFilter, Mask, PointCloud, Selection, all_views,
    coverage_masks, geometry_baseline, greedy, greedy_coherent, optimal, pixel_importance,
};
use crate::error::{Result, SelectionError};
use crate::mpeg::{Camera, CameraFile};
use crate::mvd::{LoadedView, MvdDataset, target_camera};
use crate::pose::Pose;
use std::path::Path;

/// The mask down-sampling ratios `d` of the thesis's evaluation (Fig. 4.8-4.9).
pub const MASK_RATIOS: [usize; 5] = [1, 2, 4, 8, 16];

/// The number of views `k` a set holds unless asked otherwise (the thesis's evaluation).
pub const DEFAULT_VIEWS: usize = 4;

/// The mask down-sampling ratio `d` the thesis recommends (Fig. 4.8-4.9: 99.87 % of the
/// full-resolution coverage at a fraction of the time).
pub const RECOMMENDED_RATIO: usize = 8;

/// A view selection algorithm of thesis 4.2-4.3.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "reflect", derive(bevy_reflect::Reflect))]
pub enum Algorithm {
    /// Greedy maximum coverage (thesis Alg. 2, [`greedy`]).
    Greedy,
    /// Greedy with temporal coherence ([`greedy_coherent`]): the previous frame's set, given to
    /// [`Selector::select`], is kept unless the fresh set covers more than `threshold_percent`
    /// percent of the target's pixels more.
    Coherent {
        /// The threshold in percent of the target's pixels (thesis: 0.001 %).
        threshold_percent: f64,
    },
    /// Pixel importance (thesis 4.3.1, [`pixel_importance`]).
    Importance,
    /// Brute force over all `C(n, k)` sets ([`optimal`]).
    Optimal,
    /// The pose-only baseline ([`geometry_baseline`]).
    Geometry(GeometryWeights),
    /// Every view ([`all_views`]).
    All,
}

impl Algorithm {
    /// Greedy with the thesis's coherence threshold.
    pub const COHERENT: Self = Self::Coherent {
        threshold_percent: DEFAULT_COHERENCE_PERCENT,
    };

    /// The geometry baseline with its default weights.
    pub const GEOMETRY: Self = Self::Geometry(GeometryWeights::DEFAULT);

    /// The algorithm's name in files and tables (`greedy`, `coherent`, `importance`, `optimal`,
    /// `geometry`, `all`).
    pub fn name(&self) -> &'static str {
        match self {
            Self::Greedy => "greedy",
            Self::Coherent { .. } => "coherent",
            Self::Importance => "importance",
            Self::Optimal => "optimal",
            Self::Geometry(_) => "geometry",
            Self::All => "all",
        }
    }
}

/// A dataset's source views with their point clouds at mask down-sampling `d`: everything view
/// selection needs of a capture, loaded once.
#[derive(Clone, Debug)]
pub struct Selector {
    file: CameraFile,
    sources: Vec<Camera>,
    clouds: Vec<PointCloud>,
    d: usize,
    /// The hole filter of the masks (thesis Alg. 1; its defaults unless changed).
    pub hole_filter: HoleFilter,
}

fn check_ratio(d: usize) -> Result<()> {
    if MASK_RATIOS.contains(&d) {
        Ok(())
    } else {
        Err(SelectionError::Ratio {
            d,
            allowed: MASK_RATIOS.to_vec(),
        }
        .into())
    }
}

impl Selector {
    /// Loads the source views of the dataset folder `dir` that have both their texture and
    /// depth file, with point clouds down-sampled by `d` (one of [`MASK_RATIOS`]); a view with
    /// only one of its files is an error ([`MvdDataset::views_present`]).
    pub fn open(dir: &Path, d: usize) -> Result<Self> {
        Self::from_dataset(&MvdDataset::open(dir)?, d)
    }

    /// [`Selector::open`] of an opened dataset (reads frame 0's depth maps).
    pub fn from_dataset(ds: &MvdDataset, d: usize) -> Result<Self> {
        check_ratio(d)?;
        let (present, _) = ds.views_present()?;
        let sources: Vec<Camera> = present.into_iter().cloned().collect();
        let clouds = sources
            .iter()
            .map(|c| PointCloud::from_depth(c, &ds.depth(&c.name, 0)?, d))
            .collect::<Result<_>>()?;
        Self::from_parts(&ds.cameras, sources, clouds, d, &ds.dir)
    }

    /// The selector of views already in memory (a frame of a dataset, e.g. a Bevy asset's):
    /// `file` is their camera file (for the rig centre), `dir` names the dataset in errors.
    pub fn from_views(
        file: &CameraFile,
        views: &[LoadedView],
        d: usize,
        dir: &Path,
    ) -> Result<Self> {
        check_ratio(d)?;
        let clouds = views
            .iter()
            .map(|v| PointCloud::from_depth(&v.camera, &v.depth, d))
            .collect::<Result<_>>()?;
        let sources = views.iter().map(|v| v.camera.clone()).collect();
        Self::from_parts(file, sources, clouds, d, dir)
    }

    fn from_parts(
        file: &CameraFile,
        sources: Vec<Camera>,
        clouds: Vec<PointCloud>,
        d: usize,
        dir: &Path,
    ) -> Result<Self> {
        if sources.is_empty() {
            return Err(SelectionError::NoSourceViews {
                dir: dir.to_path_buf(),
            }
            .into());
        }
        Ok(Self {
            file: file.clone(),
            sources,
            clouds,
            d,
            hole_filter: HoleFilter::default(),
        })
    }

    /// The dataset's camera file.
    pub fn file(&self) -> &CameraFile {
        &self.file
    }

    /// The source views, in the camera file's order; selections index into this list.
    pub fn sources(&self) -> &[Camera] {
        &self.sources
    }

    /// The source views' point clouds.
    pub fn clouds(&self) -> &[PointCloud] {
        &self.clouds
    }

    /// The mask down-sampling ratio.
    pub fn d(&self) -> usize {
        self.d
    }

    /// The target camera at `pose` with the first source view's projection and size
    /// ([`target_camera`]: the position is an offset from the rig's `BoundingBox_center`).
    pub fn target(&self, pose: &Pose) -> Camera {
        target_camera(&self.file, &self.sources[0], pose)
    }

    /// The camera a viewer's panorama is synthesized like: the rig's 360 x 180-degree `center`
    /// camera where the camera file has one (the thesis's player shows the synthesized view on
    /// a sphere around the viewer), else the first source view.
    pub fn panorama_camera(&self) -> &Camera {
        self.file
            .camera("center")
            .filter(|c| c.is_full_sphere())
            .unwrap_or(&self.sources[0])
    }

    /// The target camera a viewer at `pose` is shown: [`Selector::panorama_camera`]'s
    /// projection and size at the head position, turned with the head unless it is a full
    /// sphere (then world-aligned: its view at a position is the same in every orientation,
    /// so turning the head needs no new selection or synthesis).
    pub fn viewer_target(&self, pose: &Pose) -> Camera {
        let pose = if self.panorama_camera().is_full_sphere() {
            Pose::new(pose.position, [0.0; 3])
        } else {
            *pose
        };
        self.target_like(self.panorama_camera(), &pose)
    }

    /// The target camera at `pose` with `like`'s projection and size.
    pub fn target_like(&self, like: &Camera, pose: &Pose) -> Camera {
        target_camera(&self.file, like, pose)
    }

    /// The captured volume: the axis-aligned box of the source cameras' positions, as offsets
    /// in metres from the rig centre (OMAF axes, the frame of a [`Pose`]'s position) `(min,
    /// max)`. A head outside it sees parts of the scene no camera saw from nearby.
    pub fn captured_volume(&self) -> (glam::DVec3, glam::DVec3) {
        let centre = crate::mvd::scene_origin(&self.file);
        self.sources.iter().fold(
            (glam::DVec3::INFINITY, glam::DVec3::NEG_INFINITY),
            |(lo, hi), c| (lo.min(c.position - centre), hi.max(c.position - centre)),
        )
    }

    /// Whether a head pose is inside [`Selector::captured_volume`] (within `margin_m` metres).
    pub fn inside_volume(&self, pose: &Pose, margin_m: f64) -> bool {
        let (lo, hi) = self.captured_volume();
        let p = pose.position;
        (p.cmpge(lo - margin_m) & p.cmple(hi + margin_m)).all()
    }

    /// Every source view's coverage mask of `target` (3D warp and hole filter).
    pub fn masks(&self, target: &Camera) -> Vec<Mask> {
        coverage_masks(&self.clouds, target, self.hole_filter)
    }

    /// `k` views for `target` by `algo`, measured on its `masks` ([`Selector::masks`]);
    /// `previous` is the previous frame's set for [`Algorithm::Coherent`] (ignored otherwise).
    pub fn select(
        &self,
        algo: Algorithm,
        k: usize,
        target: &Camera,
        masks: &[Mask],
        previous: Option<&[usize]>,
    ) -> Selection {
        match algo {
            Algorithm::Greedy => greedy(masks, k),
            Algorithm::Coherent { threshold_percent } => {
                greedy_coherent(masks, k, previous, threshold_percent)
            }
            Algorithm::Importance => pixel_importance(masks, k),
            Algorithm::Optimal => optimal(masks, k),
            Algorithm::Geometry(w) => {
                let refs: Vec<&Camera> = self.sources.iter().collect();
                geometry_baseline(&refs, target, k, w, masks)
            }
            Algorithm::All => all_views(masks),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The Museum-like rig's 24 views at 64 x 64 pixels, rendered once per test process.
    fn dataset() -> &'static Path {
        static DIR: std::sync::OnceLock<std::path::PathBuf> = std::sync::OnceLock::new();
        DIR.get_or_init(|| {
            let dir = std::env::temp_dir().join(format!("lf-selector-{}", std::process::id()));
            crate::test_support::museum_dataset(&dir, 1.0 / 32.0);
            dir
        })
    }

    #[test]
    fn the_selector_runs_each_algorithm_on_the_datasets_masks() {
        let sel = Selector::open(dataset(), 1).unwrap();
        assert_eq!(sel.sources().len(), 24);
        let pose = Pose::from_array([0.1, -0.1, 0.0, 20.0, -10.0, 0.0]);
        let target = sel.target(&pose);
        // The pose is an offset from the rig centre, its rotation replaces the view's.
        let centre = sel.file().bounding_box_center.unwrap_or_default();
        assert!((target.position - (centre + pose.position)).length() < 1e-12);
        assert_eq!(target.rotation_deg, pose.ypr_deg());
        let masks = sel.masks(&target);
        assert_eq!(masks.len(), 24);
        assert_eq!(
            masks,
            coverage_masks(sel.clouds(), &target, HoleFilter::default())
        );
        let k = 4;
        let g = sel.select(Algorithm::Greedy, k, &target, &masks, None);
        assert_eq!(g.views, greedy(&masks, k).views);
        let o = sel.select(Algorithm::Optimal, k, &target, &masks, None);
        assert!(o.covered >= g.covered);
        assert!(g.coverage > 0.5, "{}", g.coverage);
        let all = sel.select(Algorithm::All, k, &target, &masks, None);
        assert_eq!(all.views.len(), 24);
        assert!(all.covered >= o.covered);
        // Pixel importance stops once every coverable pixel is covered.
        let i = sel.select(Algorithm::Importance, k, &target, &masks, None);
        assert!(i.views.len() <= k && i.covered <= o.covered);
        assert!(i.views.len() == k || i.covered == all.covered);
        let geo = sel.select(Algorithm::GEOMETRY, k, &target, &masks, None);
        assert_eq!(geo.views.len(), k);
        assert!(geo.covered <= o.covered);
        // Coherence keeps an earlier set that covers as much, and drops a poor one.
        let c = sel.select(Algorithm::COHERENT, k, &target, &masks, Some(&o.views));
        assert!(c.kept_previous && c.views == o.views);
        let worst: Vec<usize> = (0..24).filter(|v| !g.views.contains(v)).take(k).collect();
        let c = sel.select(Algorithm::COHERENT, k, &target, &masks, Some(&worst));
        assert!(!c.kept_previous && c.views == g.views);
    }

    #[test]
    fn a_selector_of_views_in_memory_equals_the_folders() {
        let ds = MvdDataset::open(dataset()).unwrap();
        let views = ds.load_source_views(0).unwrap();
        let mem = Selector::from_views(&ds.cameras, &views, 2, &ds.dir).unwrap();
        let disk = Selector::open(dataset(), 2).unwrap();
        assert_eq!(mem.sources(), disk.sources());
        let target = disk.target(&Pose::from_array([0.05, 0.0, 0.02, 30.0, 0.0, 0.0]));
        assert_eq!(mem.masks(&target), disk.masks(&target));
        // The Museum-like rig's cameras surround its centre.
        let (lo, hi) = mem.captured_volume();
        assert!(lo.cmplt(glam::DVec3::ZERO).all() && hi.cmpgt(glam::DVec3::ZERO).all());
        assert!(mem.inside_volume(&Pose::default(), 0.0));
        let far = Pose::from_array([hi.x + 0.5, 0.0, 0.0, 0.0, 0.0, 0.0]);
        assert!(!mem.inside_volume(&far, 0.1) && mem.inside_volume(&far, 0.6));
        // The Museum-like rig's 360-degree `center` camera is the viewer's panorama, aligned
        // with the world whatever the head's orientation.
        assert_eq!(mem.panorama_camera().name, "center");
        assert!(mem.panorama_camera().is_full_sphere());
        let head = Pose::from_array([0.05, 0.0, 0.02, 30.0, 10.0, 0.0]);
        let t = mem.viewer_target(&head);
        assert_eq!(
            (t.rotation_deg, t.resolution),
            ([0.0; 3], mem.panorama_camera().resolution)
        );
        let centre = mem.file().bounding_box_center.unwrap_or_default();
        assert!((t.position - (centre + head.position)).length() < 1e-12);
        let e = Selector::from_views(&ds.cameras, &[], 2, &ds.dir).unwrap_err();
        assert!(
            matches!(
                e,
                crate::LfError::Selection(SelectionError::NoSourceViews { .. })
            ),
            "{e}"
        );
    }

    #[test]
    fn bad_ratios_and_empty_folders_are_errors() {
        let e = Selector::open(dataset(), 3).unwrap_err();
        assert!(
            matches!(
                e,
                crate::LfError::Selection(SelectionError::Ratio { d: 3, .. })
            ),
            "{e}"
        );
        let e = e.to_string();
        assert!(e.contains("[1, 2, 4, 8, 16]") && e.contains('3'), "{e}");
        let d4 = Selector::open(dataset(), 4).unwrap();
        assert_eq!(d4.d(), 4);
        let empty = crate::test_support::TempDir::new("selector-none");
        let e = Selector::open(empty.path(), 1).unwrap_err().to_string();
        assert!(e.contains("cameras.json"), "{e}");
    }
}
