//! The render-world half of [`ViewSynthesisSettings::gpu`](crate::ViewSynthesisSettings::gpu):
//! the RVS-style synthesis as GPU passes (`synth.wgsl`, `accumulate.wgsl`, `resolve.wgsl`),
//! held to the core's [`lightfield::synth`] by the GPU test
//! `gpu_synthesis_matches_the_core_synthesizer`.
//!
//! A [`GpuSynthJob`] (the dataset's texture arrays, the selected views' cameras and layers, the
//! target camera and the output texture) is extracted once; the [`synthesize_on_gpu`] system in
//! the `RenderGraph` schedule (before the cameras) then draws each view's grid mesh into a
//! colour + quality and a depth target with a depth test, adds it to the blend, resolves the
//! weighted means and inpaints into the output, which the player shows in each eye's view.
//!
//! Where it differs from the CPU synthesizer (and why the test allows a tolerance): the depth
//! test between one view's fragments is the hardware's nearest-wins instead of RVS's soft test;
//! the stretch unit is the view's pixel size in the target instead of its median triangle; the
//! poles of full-sphere views are not stitched; colours are the 8-bit texture array's; the
//! inpainting searches at most 256 pixels each way. No coverage figure is computed
//! ([`ViewSynthesis::coverage`](crate::ViewSynthesis::coverage) is NaN on this path). Each view
//! pixel is warped once (a compute pre-pass into a buffer the vertex stage reads); on a
//! 360-degree target the two seam copies of a triangle are emitted only when it crosses the
//! seam.

use bevy::asset::{embedded_asset, load_embedded_asset};
use bevy::core_pipeline::schedule::camera_driver;
use bevy::prelude::*;
use bevy::render::render_asset::RenderAssets;
use bevy::render::render_resource::binding_types::{
    storage_buffer_read_only_sized, storage_buffer_sized, texture_2d, texture_2d_array,
    texture_storage_2d, uniform_buffer,
};
use bevy::render::render_resource::*;
use bevy::render::renderer::{
    RenderContext, RenderDevice, RenderGraph, RenderGraphSystems, RenderQueue,
};
use bevy::render::texture::GpuImage;
use bevy::render::{Extract, ExtractSchedule, RenderApp, RenderStartup};
use lightfield::mpeg::{Camera, Projection};
use lightfield::synth::MAX_STRETCH;
use lightfield::synth::focus::pixels_per_radian;
use std::borrow::Cow;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

/// One synthesis for the GPU.
#[derive(Clone, Debug)]
pub struct GpuSynthJob {
    /// Increases with each job (the selection generation).
    pub serial: u64,
    /// The dataset's colour array (`Rgba8Unorm`, a layer per view).
    pub colors: Handle<Image>,
    /// The dataset's depth array (`R32Float`, metres).
    pub depths: Handle<Image>,
    /// The selected views: their layers and cameras.
    pub views: Vec<(u32, Camera)>,
    /// The target camera.
    pub target: Camera,
    /// RVS's `BlendingFactor`.
    pub blending_factor: f32,
    /// How uncovered pixels are filled.
    pub inpaint: lightfield::synth::Inpaint,
    /// The output (`Rgba8Unorm`, the target's size, storage binding).
    pub output: Handle<Image>,
    /// In stereo: the right eye's target camera (`target` is then the left eye's, of the same
    /// size) and its output, synthesized from the same views after the first, in the same
    /// submission.
    pub right: Option<(Camera, Handle<Image>)>,
}

/// The job the main world wants on the GPU (the newest only), and what the GPU has finished.
#[derive(Resource, Clone, Default)]
pub struct GpuSynthRequest {
    /// The newest job.
    pub job: Option<GpuSynthJob>,
    /// The serial of the last job the GPU has finished.
    pub done: Arc<AtomicU64>,
    /// Its time from recording its commands to the GPU's completion, milliseconds (`f64`
    /// bits).
    pub gpu_ms: Arc<AtomicU64>,
    /// Why a job cannot run (a pipeline that failed to compile), taken by the main world.
    pub error: Arc<std::sync::Mutex<Option<String>>>,
}

pub(crate) fn build(app: &mut App) {
    embedded_asset!(app, "synth.wgsl");
    embedded_asset!(app, "accumulate.wgsl");
    embedded_asset!(app, "resolve.wgsl");
    app.init_resource::<GpuSynthRequest>();
    let Some(render_app) = app.get_sub_app_mut(RenderApp) else {
        return;
    };
    render_app
        .init_resource::<GpuSynthState>()
        .add_systems(RenderStartup, init_pipelines)
        .add_systems(ExtractSchedule, extract_job)
        .add_systems(
            RenderGraph,
            (
                synthesize_on_gpu.before(camera_driver),
                report_done.in_set(RenderGraphSystems::Finish),
            ),
        );
}

/// A camera in `synth.wgsl`'s layout.
#[derive(ShaderType, Clone, Copy, Debug, Default)]
struct GpuCam {
    rot0: Vec4,
    rot1: Vec4,
    rot2: Vec4,
    pos: Vec4,
    size: Vec2,
    kind: u32,
    full360: u32,
    p: Vec4,
}

impl GpuCam {
    fn of(c: &Camera, position: bevy::math::DVec3) -> Self {
        let r = c.rotation();
        let col = |v: bevy::math::DVec3| v.as_vec3().extend(0.0);
        let (kind, p) = match c.projection {
            Projection::Equirect {
                hor_range_deg,
                ver_range_deg,
            } => (
                0,
                Vec4::new(
                    hor_range_deg[0].to_radians() as f32,
                    hor_range_deg[1].to_radians() as f32,
                    ver_range_deg[0].to_radians() as f32,
                    ver_range_deg[1].to_radians() as f32,
                ),
            ),
            Projection::Perspective { focal, principal } => (
                1,
                Vec4::new(
                    focal[0] as f32,
                    focal[1] as f32,
                    principal[0] as f32,
                    principal[1] as f32,
                ),
            ),
        };
        Self {
            rot0: col(r.x_axis),
            rot1: col(r.y_axis),
            rot2: col(r.z_axis),
            pos: position.as_vec3().extend(1.0),
            size: Vec2::new(c.width() as f32, c.height() as f32),
            kind,
            full360: u32::from(c.is_full_360()),
            p,
        }
    }
}

#[derive(ShaderType, Clone, Copy, Debug, Default)]
struct WarpParams {
    src: GpuCam,
    tgt: GpuCam,
    layer: u32,
    quads_x: u32,
    unit: f32,
    max_stretch: f32,
}

#[derive(ShaderType, Clone, Copy, Debug, Default)]
struct BlendParams {
    size: UVec2,
    blending_factor: f32,
    full360: u32,
    /// 0: none, 1: nearest, 2: background side.
    inpaint: u32,
}

#[derive(Resource)]
struct SynthPipelines {
    points_layout: BindGroupLayoutDescriptor,
    points: CachedComputePipelineId,
    warp_layout: BindGroupLayoutDescriptor,
    warp: CachedRenderPipelineId,
    accumulate_layout: BindGroupLayoutDescriptor,
    accumulate: CachedComputePipelineId,
    resolve_layout: BindGroupLayoutDescriptor,
    resolve: CachedComputePipelineId,
    inpaint: CachedComputePipelineId,
}

const COLOR_FORMAT: TextureFormat = TextureFormat::Rgba32Float;
const DEPTH_VALUE_FORMAT: TextureFormat = TextureFormat::R32Float;
const DEPTH_TEST_FORMAT: TextureFormat = TextureFormat::Depth32Float;

fn init_pipelines(mut commands: Commands, server: Res<AssetServer>, cache: Res<PipelineCache>) {
    let warp_shader = load_embedded_asset!(server.as_ref(), "synth.wgsl");
    let accumulate_shader = load_embedded_asset!(server.as_ref(), "accumulate.wgsl");
    let resolve_shader = load_embedded_asset!(server.as_ref(), "resolve.wgsl");
    let points_layout = BindGroupLayoutDescriptor::new(
        "synth_points_layout",
        &BindGroupLayoutEntries::with_indices(
            ShaderStages::COMPUTE,
            (
                (0, uniform_buffer::<WarpParams>(false)),
                (
                    2,
                    texture_2d_array(TextureSampleType::Float { filterable: false }),
                ),
                (3, storage_buffer_sized(false, None)),
            ),
        ),
    );
    let points = cache.queue_compute_pipeline(ComputePipelineDescriptor {
        label: Some("synth_points".into()),
        layout: vec![points_layout.clone()],
        shader: warp_shader.clone(),
        entry_point: Some(Cow::from("warp_points")),
        ..default()
    });
    let warp_layout = BindGroupLayoutDescriptor::new(
        "synth_warp_layout",
        &BindGroupLayoutEntries::with_indices(
            ShaderStages::VERTEX,
            (
                (0, uniform_buffer::<WarpParams>(false)),
                (
                    1,
                    texture_2d_array(TextureSampleType::Float { filterable: true }),
                ),
                (4, storage_buffer_read_only_sized(false, None)),
            ),
        ),
    );
    let warp = cache.queue_render_pipeline(RenderPipelineDescriptor {
        label: Some("synth_warp".into()),
        layout: vec![warp_layout.clone()],
        vertex: VertexState {
            shader: warp_shader.clone(),
            entry_point: Some(Cow::from("vs_warp")),
            ..default()
        },
        primitive: PrimitiveState {
            topology: PrimitiveTopology::TriangleList,
            cull_mode: None,
            ..default()
        },
        depth_stencil: Some(DepthStencilState {
            format: DEPTH_TEST_FORMAT,
            depth_write_enabled: Some(true),
            depth_compare: Some(CompareFunction::Less),
            stencil: StencilState::default(),
            bias: DepthBiasState::default(),
        }),
        multisample: MultisampleState::default(),
        fragment: Some(FragmentState {
            shader: warp_shader,
            entry_point: Some(Cow::from("fs_warp")),
            targets: vec![
                Some(ColorTargetState {
                    format: COLOR_FORMAT,
                    blend: None,
                    write_mask: ColorWrites::ALL,
                }),
                Some(ColorTargetState {
                    format: DEPTH_VALUE_FORMAT,
                    blend: None,
                    write_mask: ColorWrites::ALL,
                }),
            ],
            ..default()
        }),
        ..default()
    });
    let accumulate_layout = BindGroupLayoutDescriptor::new(
        "synth_accumulate_layout",
        &BindGroupLayoutEntries::sequential(
            ShaderStages::COMPUTE,
            (
                uniform_buffer::<BlendParams>(false),
                texture_2d(TextureSampleType::Float { filterable: false }),
                texture_2d(TextureSampleType::Float { filterable: false }),
                storage_buffer_sized(false, None),
                storage_buffer_sized(false, None),
            ),
        ),
    );
    let accumulate = cache.queue_compute_pipeline(ComputePipelineDescriptor {
        label: Some("synth_accumulate".into()),
        layout: vec![accumulate_layout.clone()],
        shader: accumulate_shader,
        entry_point: Some(Cow::from("accumulate")),
        ..default()
    });
    let resolve_layout = BindGroupLayoutDescriptor::new(
        "synth_resolve_layout",
        &BindGroupLayoutEntries::sequential(
            ShaderStages::COMPUTE,
            (
                uniform_buffer::<BlendParams>(false),
                storage_buffer_read_only_sized(false, None),
                storage_buffer_read_only_sized(false, None),
                storage_buffer_sized(false, None),
                texture_storage_2d(TextureFormat::Rgba8Unorm, StorageTextureAccess::WriteOnly),
            ),
        ),
    );
    let compute = |entry: &'static str| {
        cache.queue_compute_pipeline(ComputePipelineDescriptor {
            label: Some(format!("synth_{entry}").into()),
            layout: vec![resolve_layout.clone()],
            shader: resolve_shader.clone(),
            entry_point: Some(Cow::from(entry)),
            ..default()
        })
    };
    let (resolve, inpaint) = (compute("resolve"), compute("inpaint"));
    commands.insert_resource(SynthPipelines {
        points_layout,
        points,
        warp_layout,
        warp,
        accumulate_layout,
        accumulate,
        resolve_layout,
        resolve,
        inpaint,
    });
}

/// The render world's job and its intermediate textures.
#[derive(Resource, Default)]
struct GpuSynthState {
    pending: Option<GpuSynthJob>,
    seen: u64,
    feedback: Option<(Arc<AtomicU64>, Arc<AtomicU64>)>,
    error: Option<Arc<std::sync::Mutex<Option<String>>>>,
    in_flight: Option<(u64, std::time::Instant)>,
    targets: Option<Targets>,
}

struct Targets {
    size: UVec2,
    color: TextureView,
    depth_value: TextureView,
    depth_test: TextureView,
    accum: Buffer,
    zaccum: Buffer,
    resolved: Buffer,
    /// The warped points of one view, and the view size they are made for.
    points: Buffer,
    view_size: UVec2,
}

impl Targets {
    fn new(device: &RenderDevice, size: UVec2, view_size: UVec2) -> Self {
        let texture = |label: &'static str, format: TextureFormat, usage: TextureUsages| {
            device
                .create_texture(&TextureDescriptor {
                    label: Some(label),
                    size: Extent3d {
                        width: size.x,
                        height: size.y,
                        depth_or_array_layers: 1,
                    },
                    mip_level_count: 1,
                    sample_count: 1,
                    dimension: TextureDimension::D2,
                    format,
                    usage,
                    view_formats: &[],
                })
                .create_view(&TextureViewDescriptor::default())
        };
        let attach = TextureUsages::RENDER_ATTACHMENT | TextureUsages::TEXTURE_BINDING;
        let n = (size.x * size.y) as u64;
        let buffer = |label: &'static str, bytes: u64| {
            device.create_buffer(&BufferDescriptor {
                label: Some(label),
                size: bytes,
                usage: BufferUsages::STORAGE | BufferUsages::COPY_DST,
                mapped_at_creation: false,
            })
        };
        Self {
            size,
            color: texture("synth_view_color", COLOR_FORMAT, attach),
            depth_value: texture("synth_view_depth", DEPTH_VALUE_FORMAT, attach),
            depth_test: texture(
                "synth_depth_test",
                DEPTH_TEST_FORMAT,
                TextureUsages::RENDER_ATTACHMENT,
            ),
            accum: buffer("synth_accum", n * 16),
            zaccum: buffer("synth_zaccum", n * 4),
            resolved: buffer("synth_resolved", n * 16),
            points: buffer("synth_points", (view_size.x * view_size.y) as u64 * 16),
            view_size,
        }
    }
}

fn extract_job(request: Extract<Res<GpuSynthRequest>>, mut state: ResMut<GpuSynthState>) {
    state.feedback = Some((request.done.clone(), request.gpu_ms.clone()));
    state.error = Some(request.error.clone());
    if let Some(job) = &request.job
        && job.serial > state.seen
    {
        state.seen = job.serial;
        state.pending = Some(job.clone());
    }
}

/// Encodes the pending job (see the module docs); waits while the pipelines compile or the
/// textures upload.
#[allow(clippy::too_many_arguments)]
fn synthesize_on_gpu(
    mut ctx: RenderContext,
    cache: Res<PipelineCache>,
    pipelines: Option<Res<SynthPipelines>>,
    images: Res<RenderAssets<GpuImage>>,
    device: Res<RenderDevice>,
    queue: Res<RenderQueue>,
    mut state: ResMut<GpuSynthState>,
) {
    let (Some(p), Some(job)) = (pipelines, state.pending.clone()) else {
        return;
    };
    // A pipeline that failed to compile never becomes ready: say so and drop the job.
    let failed = [
        cache.get_compute_pipeline_state(p.points),
        cache.get_render_pipeline_state(p.warp),
        cache.get_compute_pipeline_state(p.accumulate),
        cache.get_compute_pipeline_state(p.resolve),
        cache.get_compute_pipeline_state(p.inpaint),
    ]
    .into_iter()
    .find_map(|s| match s {
        CachedPipelineState::Err(e) => Some(e.to_string()),
        _ => None,
    });
    if let Some(e) = failed {
        if let Some(slot) = &state.error
            && let Ok(mut slot) = slot.lock()
        {
            *slot = Some(format!("GPU synthesis: a pipeline failed: {e}"));
        }
        state.pending = None;
        return;
    }
    let (Some(points), Some(warp), Some(accumulate), Some(resolve), Some(inpaint)) = (
        cache.get_compute_pipeline(p.points),
        cache.get_render_pipeline(p.warp),
        cache.get_compute_pipeline(p.accumulate),
        cache.get_compute_pipeline(p.resolve),
        cache.get_compute_pipeline(p.inpaint),
    ) else {
        return;
    };
    let (Some(colors), Some(depths), Some(output)) = (
        images.get(&job.colors),
        images.get(&job.depths),
        images.get(&job.output),
    ) else {
        return;
    };
    // The target, and in stereo the right eye after it: the same passes, one after the other
    // in one command encoder, so the intermediate targets serve both.
    let mut eyes = vec![(&job.target, output)];
    if let Some((target, handle)) = &job.right {
        let Some(right) = images.get(handle) else {
            return;
        };
        if (target.width(), target.height()) != (job.target.width(), job.target.height()) {
            if let Some(slot) = &state.error
                && let Ok(mut slot) = slot.lock()
            {
                *slot = Some(format!(
                    "GPU synthesis: the right eye's target is {}x{}, the left eye's {}x{}",
                    target.width(),
                    target.height(),
                    job.target.width(),
                    job.target.height()
                ));
            }
            state.pending = None;
            return;
        }
        eyes.push((target, right));
    }
    let t = &job.target;
    let size = UVec2::new(t.width() as u32, t.height() as u32);
    let view_size = job.views.first().map_or(UVec2::ONE, |(_, c)| {
        UVec2::new(c.width() as u32, c.height() as u32)
    });
    if state
        .targets
        .as_ref()
        .is_none_or(|x| x.size != size || x.view_size != view_size)
    {
        state.targets = Some(Targets::new(&device, size, view_size));
    }
    let targets = state.targets.as_ref().expect("made above");
    let groups = UVec2::new(size.x.div_ceil(8), size.y.div_ceil(8));
    let warp_layout = cache.get_bind_group_layout(&p.warp_layout);
    let points_layout = cache.get_bind_group_layout(&p.points_layout);
    let accumulate_layout = cache.get_bind_group_layout(&p.accumulate_layout);
    let resolve_layout = cache.get_bind_group_layout(&p.resolve_layout);
    let view_groups = UVec2::new(view_size.x.div_ceil(8), view_size.y.div_ceil(8));
    // Uniform buffers stay alive until the encoder is submitted.
    let mut keep = Vec::new();
    // The blend's settings and its bind group are the eyes' both (one size and projection).
    let blend = BlendParams {
        size,
        blending_factor: job.blending_factor,
        full360: u32::from(t.is_full_360()),
        inpaint: match job.inpaint {
            lightfield::synth::Inpaint::None => 0,
            lightfield::synth::Inpaint::Nearest => 1,
            lightfield::synth::Inpaint::Background => 2,
        },
    };
    let mut blend_buffer = UniformBuffer::from(blend);
    blend_buffer.write_buffer(&device, &queue);
    let accumulate_group = device.create_bind_group(
        "synth_accumulate_group",
        &accumulate_layout,
        &BindGroupEntries::sequential((
            &blend_buffer,
            &targets.color,
            &targets.depth_value,
            targets.accum.as_entire_binding(),
            targets.zaccum.as_entire_binding(),
        )),
    );
    for (t, output) in eyes {
        let tgt = GpuCam::of(t, t.position);
        let resolve_group = device.create_bind_group(
            "synth_resolve_group",
            &resolve_layout,
            &BindGroupEntries::sequential((
                &blend_buffer,
                targets.accum.as_entire_binding(),
                targets.zaccum.as_entire_binding(),
                targets.resolved.as_entire_binding(),
                &output.texture_view,
            )),
        );
        // One uniform buffer per view, alive until the encoder is submitted.
        let mut uniforms = Vec::with_capacity(job.views.len());
        for (layer, c) in &job.views {
            let unit = (pixels_per_radian(t) / pixels_per_radian(c)) as f32;
            let quads_x = if c.is_full_360() {
                c.width()
            } else {
                c.width() - 1
            };
            let mut b = UniformBuffer::from(WarpParams {
                src: GpuCam::of(c, c.position),
                tgt,
                layer: *layer,
                quads_x: quads_x as u32,
                unit,
                max_stretch: MAX_STRETCH as f32,
            });
            b.write_buffer(&device, &queue);
            uniforms.push((b, quads_x as u32 * (c.height() as u32 - 1) * 6));
        }
        let encoder = ctx.command_encoder();
        encoder.clear_buffer(&targets.accum, 0, None);
        encoder.clear_buffer(&targets.zaccum, 0, None);
        let instances = if t.is_full_360() { 3 } else { 1 };
        for (uniform, vertices) in &uniforms {
            let points_group = device.create_bind_group(
                "synth_points_group",
                &points_layout,
                &BindGroupEntries::with_indices((
                    (0, uniform.binding().expect("written above")),
                    (2, depths.texture_view.into_binding()),
                    (3, targets.points.as_entire_binding()),
                )),
            );
            let group = device.create_bind_group(
                "synth_warp_group",
                &warp_layout,
                &BindGroupEntries::with_indices((
                    (0, uniform.binding().expect("written above")),
                    (1, colors.texture_view.into_binding()),
                    (4, targets.points.as_entire_binding()),
                )),
            );
            {
                let mut pass = encoder.begin_compute_pass(&ComputePassDescriptor {
                    label: Some("synth_points"),
                    ..default()
                });
                pass.set_pipeline(points);
                pass.set_bind_group(0, &points_group, &[]);
                pass.dispatch_workgroups(view_groups.x, view_groups.y, 1);
            }
            {
                fn clear(view: &TextureView) -> RenderPassColorAttachment<'_> {
                    RenderPassColorAttachment {
                        view,
                        depth_slice: None,
                        resolve_target: None,
                        ops: Operations {
                            load: LoadOp::Clear(Default::default()),
                            store: StoreOp::Store,
                        },
                    }
                }
                let mut pass = encoder.begin_render_pass(&RenderPassDescriptor {
                    label: Some("synth_warp"),
                    color_attachments: &[
                        Some(clear(&targets.color)),
                        Some(clear(&targets.depth_value)),
                    ],
                    depth_stencil_attachment: Some(RenderPassDepthStencilAttachment {
                        view: &targets.depth_test,
                        depth_ops: Some(Operations {
                            load: LoadOp::Clear(1.0),
                            store: StoreOp::Store,
                        }),
                        stencil_ops: None,
                    }),
                    ..default()
                });
                pass.set_pipeline(warp);
                pass.set_bind_group(0, &group, &[]);
                pass.draw(0..*vertices, 0..instances);
            }
            let mut pass = encoder.begin_compute_pass(&ComputePassDescriptor {
                label: Some("synth_accumulate"),
                ..default()
            });
            pass.set_pipeline(accumulate);
            pass.set_bind_group(0, &accumulate_group, &[]);
            pass.dispatch_workgroups(groups.x, groups.y, 1);
        }
        {
            let mut pass = encoder.begin_compute_pass(&ComputePassDescriptor {
                label: Some("synth_resolve"),
                ..default()
            });
            pass.set_bind_group(0, &resolve_group, &[]);
            pass.set_pipeline(resolve);
            pass.dispatch_workgroups(groups.x, groups.y, 1);
            pass.set_pipeline(inpaint);
            pass.dispatch_workgroups(groups.x, groups.y, 1);
        }
        keep.push(uniforms);
    }
    drop((keep, blend_buffer));
    state.pending = None;
    state.in_flight = Some((job.serial, std::time::Instant::now()));
}

/// After submission: report the job once the GPU has finished it.
fn report_done(queue: Res<RenderQueue>, mut state: ResMut<GpuSynthState>) {
    let (Some((serial, start)), Some((done, ms))) =
        (state.in_flight.take(), state.feedback.clone())
    else {
        return;
    };
    queue.on_submitted_work_done(move || {
        ms.store(
            start.elapsed().as_secs_f64().mul_add(1e3, 0.0).to_bits(),
            Ordering::Release,
        );
        done.store(serial, Ordering::Release);
    });
}

#[cfg(test)]
mod tests {
    /// The shaders parse and validate with naga, so a broken WGSL fails `cargo test` on any
    /// machine, GPU or not.
    #[test]
    fn synthesis_shaders_validate() {
        for (name, src, entries) in [
            (
                "synth.wgsl",
                include_str!("synth.wgsl"),
                &["warp_points", "vs_warp", "fs_warp"][..],
            ),
            (
                "accumulate.wgsl",
                include_str!("accumulate.wgsl"),
                &["accumulate"][..],
            ),
            (
                "resolve.wgsl",
                include_str!("resolve.wgsl"),
                &["resolve", "inpaint"][..],
            ),
        ] {
            let module = naga::front::wgsl::parse_str(src)
                .unwrap_or_else(|e| panic!("{name}: {}", e.emit_to_string(src)));
            naga::valid::Validator::new(
                naga::valid::ValidationFlags::all(),
                naga::valid::Capabilities::empty(),
            )
            .validate(&module)
            .unwrap_or_else(|e| panic!("{name}: {e:?}"));
            for e in entries {
                assert!(
                    module.entry_points.iter().any(|p| p.name == *e),
                    "{name}: {e}"
                );
            }
        }
    }
}
