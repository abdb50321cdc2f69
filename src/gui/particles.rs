//! Particles drawn by one instanced draw call inside egui (an egui-wgpu
//! paint callback).
//!
//! Each particle is one [`Instance`] (position and RGBA, 12 bytes); the
//! vertex shader expands it into a quad of six vertices. The instance buffer
//! is rewritten in one `write_buffer` only when the worker has published a
//! new frame, so a still picture (paused, panning) costs no upload.

use std::sync::Arc;

use bytemuck::{Pod, Zeroable};
use eframe::egui_wgpu::wgpu::util::DeviceExt as _;
use eframe::egui_wgpu::{self, CallbackResources, CallbackTrait, ScreenDescriptor, wgpu};

use super::worker::PublishedFrame;

/// One particle as the GPU reads it.
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable, PartialEq)]
pub struct Instance {
    pub pos: [f32; 2],
    pub colour: [u8; 4],
}

/// World-to-clip transform of the view, and the particle size.
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable)]
struct Uniforms {
    /// World point at the centre of the view.
    centre: [f32; 2],
    /// Clip units per world unit, in x and z.
    scale: [f32; 2],
    /// Half the quad's side, in clip units.
    half: [f32; 2],
    _pad: [f32; 2],
}

const SHADER: &str = r#"
struct Uniforms { centre: vec2<f32>, scale: vec2<f32>, half: vec2<f32>, pad: vec2<f32> };
@group(0) @binding(0) var<uniform> u: Uniforms;

struct Out { @builtin(position) pos: vec4<f32>, @location(0) colour: vec4<f32> };

@vertex
fn vs(@builtin(vertex_index) vi: u32, @location(0) p: vec2<f32>, @location(1) c: vec4<f32>) -> Out {
    var corners = array<vec2<f32>, 6>(
        vec2(-1.0, -1.0), vec2(1.0, -1.0), vec2(1.0, 1.0),
        vec2(-1.0, -1.0), vec2(1.0, 1.0), vec2(-1.0, 1.0));
    let q = (p - u.centre) * u.scale + corners[vi] * u.half;
    var o: Out;
    o.pos = vec4(q, 0.0, 1.0);
    o.colour = c;
    return o;
}

@fragment
fn fs(i: Out) -> @location(0) vec4<f32> { return i.colour; }
"#;

/// GPU resources, kept in egui-wgpu's callback resources.
pub struct ParticleRenderer {
    pipeline: wgpu::RenderPipeline,
    bind_group: wgpu::BindGroup,
    uniforms: wgpu::Buffer,
    instances: wgpu::Buffer,
    capacity: usize,
    count: u32,
    /// Generation of the frame whose particles are in `instances`.
    uploaded: u64,
}

/// Creates the pipeline for the render state's target format (once, at startup).
pub fn install(rs: &egui_wgpu::RenderState) {
    let device = &rs.device;
    let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
        label: Some("vepic particles"),
        source: wgpu::ShaderSource::Wgsl(SHADER.into()),
    });
    let bgl = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
        label: Some("vepic particles"),
        entries: &[wgpu::BindGroupLayoutEntry {
            binding: 0,
            visibility: wgpu::ShaderStages::VERTEX,
            ty: wgpu::BindingType::Buffer {
                ty: wgpu::BufferBindingType::Uniform,
                has_dynamic_offset: false,
                min_binding_size: None,
            },
            count: None,
        }],
    });
    let layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
        label: Some("vepic particles"),
        bind_group_layouts: &[Some(&bgl)],
        immediate_size: 0,
    });
    let pipeline = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
        label: Some("vepic particles"),
        layout: Some(&layout),
        vertex: wgpu::VertexState {
            module: &module,
            entry_point: Some("vs"),
            compilation_options: Default::default(),
            buffers: &[Some(wgpu::VertexBufferLayout {
                array_stride: std::mem::size_of::<Instance>() as u64,
                step_mode: wgpu::VertexStepMode::Instance,
                attributes: &wgpu::vertex_attr_array![0 => Float32x2, 1 => Unorm8x4],
            })],
        },
        fragment: Some(wgpu::FragmentState {
            module: &module,
            entry_point: Some("fs"),
            compilation_options: Default::default(),
            targets: &[Some(wgpu::ColorTargetState {
                format: rs.target_format,
                blend: None,
                write_mask: wgpu::ColorWrites::ALL,
            })],
        }),
        primitive: wgpu::PrimitiveState::default(),
        depth_stencil: None,
        multisample: wgpu::MultisampleState::default(),
        multiview_mask: None,
        cache: None,
    });
    let uniforms = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: Some("vepic particle uniforms"),
        contents: bytemuck::bytes_of(&Uniforms::zeroed()),
        usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
    });
    let bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: Some("vepic particles"),
        layout: &bgl,
        entries: &[wgpu::BindGroupEntry {
            binding: 0,
            resource: uniforms.as_entire_binding(),
        }],
    });
    let capacity = 1024;
    let instances = instance_buffer(device, capacity);
    rs.renderer.write().callback_resources.insert(ParticleRenderer {
        pipeline,
        bind_group,
        uniforms,
        instances,
        capacity,
        count: 0,
        uploaded: 0,
    });
}

fn instance_buffer(device: &wgpu::Device, capacity: usize) -> wgpu::Buffer {
    device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("vepic particle instances"),
        size: (capacity * std::mem::size_of::<Instance>()) as u64,
        usage: wgpu::BufferUsages::VERTEX | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    })
}

/// One frame's draw: the snapshot to show and the view transform.
pub struct ParticleCallback {
    pub frame: Arc<PublishedFrame>,
    /// World point at the view centre.
    pub centre: [f64; 2],
    /// Points per world unit.
    pub zoom: f32,
    /// Size of the view in points.
    pub size: [f32; 2],
    /// Side of a particle's quad, in points.
    pub point_size: f32,
}

impl CallbackTrait for ParticleCallback {
    fn prepare(
        &self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        _screen: &ScreenDescriptor,
        _encoder: &mut wgpu::CommandEncoder,
        resources: &mut CallbackResources,
    ) -> Vec<wgpu::CommandBuffer> {
        // Without `install` (a test renderer without it) there is nothing to draw.
        let Some(r) = resources.get_mut::<ParticleRenderer>() else {
            return Vec::new();
        };
        let [w, h] = [self.size[0].max(1.0), self.size[1].max(1.0)];
        let u = Uniforms {
            centre: [self.centre[0] as f32, self.centre[1] as f32],
            scale: [2.0 * self.zoom / w, 2.0 * self.zoom / h],
            half: [self.point_size / w, self.point_size / h],
            _pad: [0.0; 2],
        };
        queue.write_buffer(&r.uniforms, 0, bytemuck::bytes_of(&u));
        if r.uploaded != self.frame.generation {
            let n = self.frame.instances.len();
            if n > r.capacity {
                r.capacity = n.next_power_of_two();
                r.instances = instance_buffer(device, r.capacity);
            }
            if n > 0 {
                queue.write_buffer(&r.instances, 0, bytemuck::cast_slice(&self.frame.instances));
            }
            r.count = n as u32;
            r.uploaded = self.frame.generation;
        }
        Vec::new()
    }

    fn paint(
        &self,
        _info: eframe::egui::PaintCallbackInfo,
        pass: &mut wgpu::RenderPass<'static>,
        resources: &CallbackResources,
    ) {
        let Some(r) = resources.get::<ParticleRenderer>() else {
            return;
        };
        if r.count == 0 {
            return;
        }
        pass.set_pipeline(&r.pipeline);
        pass.set_bind_group(0, &r.bind_group, &[]);
        pass.set_vertex_buffer(0, r.instances.slice(..));
        pass.draw(0..6, 0..r.count);
    }
}
