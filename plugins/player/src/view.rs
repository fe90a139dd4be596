//! The panorama drawn in each eye's view, as Bevy's `Skybox` is drawn: a camera component
//! ([`EyeView`]), a full-screen triangle on the far plane after the opaque pass and before the
//! transmissive and transparent ones (behind every opaque object of the app at any distance,
//! seen through its transmissive materials, under its transparent ones), each camera
//! with the image its own eye sees ([`DisplayedPanorama::image_for`]). No mesh and no render
//! layer: a camera without an [`EyeView`] shows no panorama.

use crate::{PanoramaParams, PlayerSettings};
use bevy::asset::{embedded_asset, load_embedded_asset};
use bevy::camera::{MainPassResolutionOverride, Viewport};
use bevy::core_pipeline::core_3d::{
    CORE_3D_DEPTH_FORMAT, main_opaque_pass_3d, main_transparent_pass_3d,
};
use bevy::core_pipeline::schedule::{Core3d, Core3dSystems};
use bevy::prelude::*;
use bevy::render::camera::ExtractedCamera;
use bevy::render::render_asset::RenderAssets;
use bevy::render::render_resource::binding_types::{sampler, texture_2d, uniform_buffer};
use bevy::render::render_resource::*;
use bevy::render::renderer::{RenderContext, RenderDevice, RenderQueue, ViewQuery};
use bevy::render::sync_world::RenderEntity;
use bevy::render::texture::GpuImage;
use bevy::render::view::{
    ExtractedView, Msaa, ViewDepthTexture, ViewTarget, ViewUniform, ViewUniformOffset, ViewUniforms,
};
use bevy::render::{
    Extract, ExtractSchedule, GpuResourceAppExt, Render, RenderApp, RenderStartup, RenderSystems,
};
use bevy::shader::Shader;
use lfvr_assets::{DisplayedPanorama, EyeView, PanoramaMapping};

/// Adds the per-view panorama pass to the render app.
pub(crate) fn build(app: &mut App) {
    embedded_asset!(app, "panorama.wgsl");
    let Some(render_app) = app.get_sub_app_mut(RenderApp) else {
        return;
    };
    render_app
        .init_gpu_resource::<SpecializedRenderPipelines<PanoramaPipeline>>()
        .add_systems(RenderStartup, init_pipeline)
        .add_systems(ExtractSchedule, extract_eye_views)
        .add_systems(
            Render,
            (
                prepare_pipelines.in_set(RenderSystems::Prepare),
                prepare_bind_groups.in_set(RenderSystems::PrepareBindGroups),
            ),
        )
        .add_systems(
            Core3d,
            panorama_pass
                .after(main_opaque_pass_3d)
                // The transmissive pass copies the main texture first: the panorama is in it.
                .before(bevy::pbr::main_transmissive_pass_3d)
                .before(main_transparent_pass_3d)
                .in_set(Core3dSystems::MainPass),
        );
}

/// What one view shows, in the render world: the image and its shader parameters.
#[derive(Component, Clone, Debug, PartialEq)]
pub(crate) struct ExtractedEyeView {
    pub image: AssetId<Image>,
    pub params: PanoramaParams,
}

/// The image and parameters the camera of `eye` draws: its eye's colour image through the
/// displayed mapping, or with [`PlayerSettings::show_depth`] the depth preview (the left
/// eye's in stereo, shown to both eyes). `None` while nothing is displayed.
pub(crate) fn eye_view(
    displayed: &DisplayedPanorama,
    show_depth: bool,
    eye: &EyeView,
) -> Option<ExtractedEyeView> {
    let mapping = displayed.mapping?;
    Some(match (&displayed.depth_preview, show_depth) {
        // The depth preview is an sRGB texture, decoded by the sampler already.
        (Some(d), true) => ExtractedEyeView {
            image: d.id(),
            params: PanoramaParams::of(&PanoramaMapping {
                decode_srgb: false,
                ..mapping
            }),
        },
        _ => ExtractedEyeView {
            image: displayed.image_for(eye.eye).id(),
            params: PanoramaParams::of(&mapping),
        },
    })
}

/// Every 3D camera, with its eye if it is one.
type EyeCameras<'w, 's> = Query<'w, 's, (RenderEntity, Option<&'static EyeView>), With<Camera3d>>;

fn extract_eye_views(
    mut commands: Commands,
    displayed: Extract<Option<Res<DisplayedPanorama>>>,
    settings: Extract<Option<Res<PlayerSettings>>>,
    cameras: Extract<EyeCameras>,
) {
    let show_depth = settings.as_ref().is_some_and(|s| s.show_depth);
    for (entity, eye) in &cameras {
        let view = displayed
            .as_deref()
            .zip(eye)
            .and_then(|(d, eye)| eye_view(d, show_depth, eye));
        let Ok(mut e) = commands.get_entity(entity) else {
            continue;
        };
        match view {
            Some(view) => {
                e.insert(view);
            }
            None => {
                e.remove::<(ExtractedEyeView, PanoramaBindGroup)>();
            }
        }
    }
}

#[derive(Resource)]
struct PanoramaPipeline {
    layout: BindGroupLayoutDescriptor,
    shader: Handle<Shader>,
}

fn init_pipeline(mut commands: Commands, server: Res<AssetServer>) {
    let layout = BindGroupLayoutDescriptor::new(
        "lfvr_panorama_view_layout",
        &BindGroupLayoutEntries::sequential(
            ShaderStages::FRAGMENT,
            (
                uniform_buffer::<ViewUniform>(true).visibility(ShaderStages::VERTEX_FRAGMENT),
                uniform_buffer::<PanoramaParams>(false),
                texture_2d(TextureSampleType::Float { filterable: true }),
                sampler(SamplerBindingType::Filtering),
            ),
        ),
    );
    commands.insert_resource(PanoramaPipeline {
        layout,
        shader: load_embedded_asset!(server.as_ref(), "panorama.wgsl"),
    });
}

#[derive(Clone, Copy, PartialEq, Eq, Hash)]
struct PanoramaPipelineKey {
    format: TextureFormat,
    samples: u32,
}

impl SpecializedRenderPipeline for PanoramaPipeline {
    type Key = PanoramaPipelineKey;

    fn specialize(&self, key: Self::Key) -> RenderPipelineDescriptor {
        RenderPipelineDescriptor {
            label: Some("lfvr_panorama_view".into()),
            layout: vec![self.layout.clone()],
            vertex: VertexState {
                shader: self.shader.clone(),
                ..default()
            },
            // Reverse-Z: only where the depth buffer is still at its clear value (0, the far
            // plane) is the panorama seen; it writes no depth.
            depth_stencil: Some(DepthStencilState {
                format: CORE_3D_DEPTH_FORMAT,
                depth_write_enabled: Some(false),
                depth_compare: Some(CompareFunction::GreaterEqual),
                stencil: StencilState::default(),
                bias: DepthBiasState::default(),
            }),
            multisample: MultisampleState {
                count: key.samples,
                mask: !0,
                alpha_to_coverage_enabled: false,
            },
            fragment: Some(FragmentState {
                shader: self.shader.clone(),
                targets: vec![Some(ColorTargetState {
                    format: key.format,
                    blend: None,
                    write_mask: ColorWrites::ALL,
                })],
                ..default()
            }),
            ..default()
        }
    }
}

#[derive(Component)]
struct PanoramaPipelineId(CachedRenderPipelineId);

fn prepare_pipelines(
    mut commands: Commands,
    cache: Res<PipelineCache>,
    mut pipelines: ResMut<SpecializedRenderPipelines<PanoramaPipeline>>,
    pipeline: Option<Res<PanoramaPipeline>>,
    views: Query<(Entity, &ExtractedView, &Msaa), With<ExtractedEyeView>>,
) {
    let Some(pipeline) = pipeline else {
        return;
    };
    for (entity, view, msaa) in &views {
        let key = PanoramaPipelineKey {
            format: view.target_format,
            samples: msaa.samples(),
        };
        let id = pipelines.specialize(&cache, &pipeline, key);
        commands.entity(entity).insert(PanoramaPipelineId(id));
    }
}

#[derive(Component)]
struct PanoramaBindGroup(BindGroup);

#[allow(clippy::too_many_arguments)]
fn prepare_bind_groups(
    mut commands: Commands,
    pipeline: Option<Res<PanoramaPipeline>>,
    cache: Res<PipelineCache>,
    view_uniforms: Res<ViewUniforms>,
    images: Res<RenderAssets<GpuImage>>,
    device: Res<RenderDevice>,
    queue: Res<RenderQueue>,
    views: Query<(Entity, &ExtractedEyeView)>,
) {
    let (Some(pipeline), Some(view_binding)) = (pipeline, view_uniforms.uniforms.binding()) else {
        return;
    };
    for (entity, view) in &views {
        // Not uploaded yet (or not an image): nothing drawn this frame.
        let Some(image) = images.get(view.image) else {
            commands.entity(entity).remove::<PanoramaBindGroup>();
            continue;
        };
        let mut params = UniformBuffer::from(view.params);
        params.write_buffer(&device, &queue);
        let Some(params) = params.binding() else {
            continue;
        };
        let group = device.create_bind_group(
            "lfvr_panorama_view",
            &cache.get_bind_group_layout(&pipeline.layout),
            &BindGroupEntries::sequential((
                view_binding.clone(),
                params,
                &image.texture_view,
                &image.sampler,
            )),
        );
        commands.entity(entity).insert(PanoramaBindGroup(group));
    }
}

type PassView = (
    &'static ExtractedCamera,
    &'static ViewTarget,
    &'static ViewDepthTexture,
    &'static ViewUniformOffset,
    &'static PanoramaPipelineId,
    &'static PanoramaBindGroup,
    Option<&'static MainPassResolutionOverride>,
);

/// Draws the panorama behind the opaque pass's geometry of one view.
fn panorama_pass(view: ViewQuery<PassView>, cache: Res<PipelineCache>, mut ctx: RenderContext) {
    let (camera, target, depth, offset, pipeline, group, resolution) = view.into_inner();
    let Some(pipeline) = cache.get_render_pipeline(pipeline.0) else {
        return; // Still compiling.
    };
    let color = [Some(target.get_color_attachment())];
    let mut pass = ctx.begin_tracked_render_pass(RenderPassDescriptor {
        label: Some("lfvr_panorama_view"),
        color_attachments: &color,
        depth_stencil_attachment: Some(depth.get_attachment(StoreOp::Store)),
        timestamp_writes: None,
        occlusion_query_set: None,
        multiview_mask: None,
    });
    if let Some(viewport) =
        Viewport::from_viewport_and_override(camera.viewport.as_ref(), resolution)
    {
        pass.set_camera_viewport(&viewport);
    }
    pass.set_render_pipeline(pipeline);
    pass.set_bind_group(0, &group.0, &[offset.offset]);
    pass.draw(0..3, 0..1);
}
