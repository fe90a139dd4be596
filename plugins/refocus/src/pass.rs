//! The render-world half: the shift-sum compute pass (`refocus.wgsl`).
//!
//! Jobs queued in the main world ([`RefocusJobs`]) are appended to a render-world queue at
//! extraction. Once the pipeline has compiled and a job's textures are on the GPU, it gets a
//! uniform buffer and a bind group (`prepare_refocus_jobs`), and the [`refocus`] system in
//! the `RenderGraph` schedule (before the cameras) copies its background and dispatches one
//! `8 x 8` workgroup per pixel tile of each rectangle. After submission a callback on the queue
//! reports the jobs' GPU time back to the main world ([`RefocusFeedback`]).

use crate::{RefocusFeedback, RefocusJob, RefocusJobs};
use bevy::asset::{embedded_asset, load_embedded_asset};
use bevy::core_pipeline::schedule::camera_driver;
use bevy::prelude::*;
use bevy::render::diagnostic::RecordDiagnostics;
use bevy::render::render_asset::RenderAssets;
use bevy::render::render_resource::binding_types::{
    texture_2d_array, texture_storage_2d, uniform_buffer,
};
use bevy::render::render_resource::*;
use bevy::render::renderer::{
    RenderContext, RenderDevice, RenderGraph, RenderGraphSystems, RenderQueue,
};
use bevy::render::texture::GpuImage;
use bevy::render::{Extract, ExtractSchedule, Render, RenderApp, RenderStartup, RenderSystems};
use lightfield::refocus::Edge;
use std::borrow::Cow;
use std::collections::VecDeque;
use std::time::Instant;

/// The name of the pass's time span: `render/refocus/elapsed_gpu` (and `elapsed_cpu`).
pub(crate) const DIAGNOSTIC_NAME: &str = "refocus";

/// Workgroup side of `refocus.wgsl`.
pub const WORKGROUP: u32 = 8;
/// Rectangles one dispatch handles (`RefocusParams.rects`).
pub const MAX_RECTS: usize = 4;

/// The uniform block of `refocus.wgsl`.
#[derive(ShaderType, Clone, Copy, Debug)]
pub struct RefocusParams {
    /// View size `(W, H)`.
    pub size: UVec2,
    /// Angular grid `(U, V)`.
    pub grid: UVec2,
    /// Slope (Eq. 2.4 units).
    pub slope: f32,
    /// 1 to wrap horizontally.
    pub wrap_x: u32,
    /// Valid entries of `rects`.
    pub rect_count: u32,
    /// Aperture radius in angular steps (a large number for the whole grid).
    pub aperture: f32,
    /// `(x0, y0, x1, y1)` rectangles, exclusive ends.
    pub rects: [UVec4; MAX_RECTS],
}

pub(crate) fn build(app: &mut App, feedback: RefocusFeedback) {
    embedded_asset!(app, "refocus.wgsl");
    let Some(render_app) = app.get_sub_app_mut(RenderApp) else {
        return;
    };
    render_app
        .insert_resource(feedback)
        .init_resource::<RefocusQueue>()
        .add_systems(RenderStartup, init_refocus_pipeline)
        .add_systems(ExtractSchedule, extract_refocus_jobs)
        .add_systems(
            Render,
            prepare_refocus_jobs.in_set(RenderSystems::PrepareBindGroups),
        )
        .add_systems(
            RenderGraph,
            (
                refocus.before(camera_driver),
                report_refocus_done.in_set(RenderGraphSystems::Finish),
            ),
        );
}

pub(crate) fn finish(_app: &mut App) {}

/// The compute pipeline and its layout.
#[derive(Resource)]
pub struct RefocusPipeline {
    layouts: [BindGroupLayoutDescriptor; 2],
    pipelines: [CachedComputePipelineId; 2],
}

/// Index of the pipeline for a view-texture format: 8-bit views are `unorm` (float sample
/// type); float views are `Rgba32Float`, which is unfilterable and needs its own layout.
fn pipeline_index(format: TextureFormat) -> usize {
    usize::from(format == TextureFormat::Rgba32Float)
}

fn init_refocus_pipeline(
    mut commands: Commands,
    asset_server: Res<AssetServer>,
    cache: Res<PipelineCache>,
) {
    let shader = load_embedded_asset!(asset_server.as_ref(), "refocus.wgsl");
    let layout = |filterable: bool| {
        BindGroupLayoutDescriptor::new(
            "refocus_layout",
            &BindGroupLayoutEntries::sequential(
                ShaderStages::COMPUTE,
                (
                    texture_2d_array(TextureSampleType::Float { filterable }),
                    texture_storage_2d(TextureFormat::Rgba8Unorm, StorageTextureAccess::WriteOnly),
                    uniform_buffer::<RefocusParams>(false),
                ),
            ),
        )
    };
    let layouts = [layout(true), layout(false)];
    let pipelines = [0, 1].map(|i| {
        cache.queue_compute_pipeline(ComputePipelineDescriptor {
            label: Some("refocus_pipeline".into()),
            layout: vec![layouts[i].clone()],
            shader: shader.clone(),
            entry_point: Some(Cow::from("refocus")),
            ..default()
        })
    });
    commands.insert_resource(RefocusPipeline { layouts, pipelines });
}

/// Jobs waiting for their pipeline or textures, in order.
#[derive(Resource, Default)]
pub struct RefocusQueue {
    waiting: VecDeque<RefocusJob>,
    ready: Vec<PreparedJob>,
    in_flight: Vec<(u64, Option<usize>, Instant)>,
}

struct PreparedJob {
    job: RefocusJob,
    bind_groups: Vec<(BindGroup, UVec3)>,
    pipeline: CachedComputePipelineId,
}

fn extract_refocus_jobs(jobs: Extract<Res<RefocusJobs>>, mut queue: ResMut<RefocusQueue>) {
    // Jobs that write or read a removed texture can never run: dropped, with the handles to
    // their view array, so that an old panorama's GPU memory is freed.
    if !jobs.cancelled.is_empty() {
        let gone = |h: &Handle<Image>| jobs.cancelled.contains(&h.id());
        queue
            .waiting
            .retain(|j| !gone(&j.target) && !j.background.as_ref().is_some_and(gone));
    }
    queue.waiting.extend(jobs.jobs.iter().cloned());
}

fn prepare_refocus_jobs(
    pipeline: Option<Res<RefocusPipeline>>,
    cache: Res<PipelineCache>,
    images: Res<RenderAssets<GpuImage>>,
    device: Res<RenderDevice>,
    queue: Res<RenderQueue>,
    feedback: Res<RefocusFeedback>,
    mut jobs: ResMut<RefocusQueue>,
) {
    let Some(pipeline) = pipeline else { return };
    let ready = pipeline
        .pipelines
        .iter()
        .all(|&id| cache.get_compute_pipeline(id).is_some());
    if let Ok(mut f) = feedback.0.lock() {
        f.pipeline_ready = ready;
    }
    if !ready {
        return;
    }
    // Cache slices go one per frame so that start-up stays responsive on slow GPUs; other
    // jobs (misses draw over ready slices only) go at once. A job whose textures are not
    // uploaded yet waits, and so do the jobs behind it that write the same texture.
    let mut slice_taken = false;
    let mut blocked: Vec<AssetId<Image>> = Vec::new();
    let mut keep = VecDeque::new();
    while let Some(job) = jobs.waiting.pop_front() {
        let textures = (images.get(&job.views), images.get(&job.target));
        let background_ready = job
            .background
            .as_ref()
            .is_none_or(|b| images.get(b).is_some());
        let (Some(views), Some(target)) = textures else {
            blocked.push(job.target.id());
            keep.push_back(job);
            continue;
        };
        // A background that a waiting job still has to write waits for it.
        let background_blocked = job
            .background
            .as_ref()
            .is_some_and(|b| blocked.contains(&b.id()));
        if !background_ready
            || background_blocked
            || blocked.contains(&job.target.id())
            || (job.slice.is_some() && slice_taken)
        {
            blocked.push(job.target.id());
            keep.push_back(job);
            continue;
        }
        slice_taken |= job.slice.is_some();
        let index = pipeline_index(views.texture_descriptor.format);
        let layout = cache.get_bind_group_layout(&pipeline.layouts[index]);
        let mut bind_groups = Vec::new();
        for chunk in job.rects.chunks(MAX_RECTS) {
            let mut rects = [UVec4::ZERO; MAX_RECTS];
            let (mut max_w, mut max_h) = (0u32, 0u32);
            for (slot, r) in rects.iter_mut().zip(chunk) {
                *slot = UVec4::new(r.x0 as u32, r.y0 as u32, r.x1 as u32, r.y1 as u32);
                max_w = max_w.max((r.x1 - r.x0) as u32);
                max_h = max_h.max((r.y1 - r.y0) as u32);
            }
            if max_w == 0 || max_h == 0 {
                continue;
            }
            let params = RefocusParams {
                size: job.size,
                grid: job.grid,
                slope: job.slope,
                wrap_x: u32::from(job.edge == Edge::Wrap),
                rect_count: chunk.len() as u32,
                aperture: job.aperture.min(1.0e6),
                rects,
            };
            let mut buffer = UniformBuffer::from(params);
            buffer.write_buffer(&device, &queue);
            let group = device.create_bind_group(
                "refocus_bind_group",
                &layout,
                &BindGroupEntries::sequential((&views.texture_view, &target.texture_view, &buffer)),
            );
            let groups = UVec3::new(
                max_w.div_ceil(WORKGROUP),
                max_h.div_ceil(WORKGROUP),
                chunk.len() as u32,
            );
            bind_groups.push((group, groups));
        }
        jobs.ready.push(PreparedJob {
            job,
            bind_groups,
            pipeline: pipeline.pipelines[index],
        });
    }
    jobs.waiting = keep;
    if let Ok(mut f) = feedback.0.lock() {
        f.waiting = jobs.waiting.len();
    }
}

/// Encodes the prepared jobs: background copy, then the shift-sum dispatches.
pub fn refocus(
    mut ctx: RenderContext,
    cache: Res<PipelineCache>,
    images: Res<RenderAssets<GpuImage>>,
    mut jobs: ResMut<RefocusQueue>,
) {
    if jobs.ready.is_empty() {
        return;
    }
    let ready = std::mem::take(&mut jobs.ready);
    // The GPU time of the frame's passes (timestamp queries where the device has them), as
    // `render/refocus/elapsed_gpu` in the `DiagnosticsStore` with `RenderDiagnosticsPlugin`.
    let diagnostics = ctx.diagnostic_recorder();
    let diagnostics = diagnostics.as_deref();
    let span = diagnostics.time_span(ctx.command_encoder(), DIAGNOSTIC_NAME);
    let encoder = ctx.command_encoder();
    for prepared in &ready {
        let job = &prepared.job;
        let Some(target) = images.get(&job.target) else {
            continue;
        };
        if let Some(bg) = job.background.as_ref().and_then(|b| images.get(b)) {
            encoder.copy_texture_to_texture(
                bg.texture.as_image_copy(),
                target.texture.as_image_copy(),
                Extent3d {
                    width: job.size.x,
                    height: job.size.y,
                    depth_or_array_layers: 1,
                },
            );
        }
        let Some(pipeline) = cache.get_compute_pipeline(prepared.pipeline) else {
            continue;
        };
        let mut pass = encoder.begin_compute_pass(&ComputePassDescriptor {
            label: Some("refocus"),
            ..default()
        });
        pass.set_pipeline(pipeline);
        for (group, n) in &prepared.bind_groups {
            pass.set_bind_group(0, group, &[]);
            pass.dispatch_workgroups(n.x, n.y, n.z);
        }
    }
    span.end(ctx.command_encoder());
    let now = Instant::now();
    jobs.in_flight
        .extend(ready.iter().map(|p| (p.job.id, p.job.slice, now)));
}

/// After submission: report the dispatched jobs once the GPU has finished them.
fn report_refocus_done(
    queue: Res<RenderQueue>,
    feedback: Res<RefocusFeedback>,
    mut jobs: ResMut<RefocusQueue>,
) {
    if jobs.in_flight.is_empty() {
        return;
    }
    let done = std::mem::take(&mut jobs.in_flight);
    let feedback = feedback.0.clone();
    queue.on_submitted_work_done(move || {
        let end = Instant::now();
        if let Ok(mut f) = feedback.lock() {
            for (id, slice, start) in done {
                f.finished
                    .push((id, slice, (end - start).as_secs_f64() * 1e3));
            }
        }
    });
}

#[cfg(test)]
mod tests {
    /// The shader parses and validates with naga, so a broken WGSL fails `cargo test` on any
    /// machine, GPU or not.
    #[test]
    fn refocus_wgsl_validates() {
        let src = include_str!("refocus.wgsl");
        let module = naga::front::wgsl::parse_str(src).expect("refocus.wgsl parses");
        naga::valid::Validator::new(
            naga::valid::ValidationFlags::all(),
            naga::valid::Capabilities::empty(),
        )
        .validate(&module)
        .expect("refocus.wgsl validates");
        assert!(module.entry_points.iter().any(|e| e.name == "refocus"));
    }
}
