//! Particles drawn by one instanced draw call inside egui (an egui-wgpu
//! paint callback).
//!
//! Each particle is one [`Instance`] (position, its vertical displacement,
//! the half-sizes of its quad, its vertical strain and RGBA, 28 bytes); the vertex shader expands
//! it into a quad of six vertices. The instance buffer is rewritten in one
//! `write_buffer` only when the worker has published a new frame, so a still
//! picture (paused, panning, a new exaggeration or particle size) costs no
//! upload.
//!
//! # Quad sizes
//!
//! A quad is as large as the particle's share of the lattice its element
//! holds ([`lattice_spacing`]): `hx/kx × hz/kz` for `kx × kz` particles in
//! an `hx × hz` element, so a regular layout on elements of any aspect ratio
//! tiles the box without gaps, and the quads of a spread element share its
//! area in the shape its particles are spread (one square side, the mean
//! spacing, for the whole box left stripes between the columns or rows of
//! particles wherever the elements were not square, or the particles had
//! spread).
//!
//! # Vertical exaggeration
//!
//! A particle is drawn at `z₀ + k (z − z₀)` ([`drawn_position`]), `z₀` its
//! reference height ([`crate::swarm::History::reference_z`]): its vertical
//! displacement `k` times, as the free surface is drawn.

use std::sync::Arc;

use bytemuck::{Pod, Zeroable};
use eframe::egui_wgpu::wgpu::util::DeviceExt as _;
use eframe::egui_wgpu::{self, CallbackResources, CallbackTrait, ScreenDescriptor, wgpu};

use super::worker::PublishedFrame;

/// One particle as the GPU reads it.
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable, PartialEq)]
pub struct Instance {
    /// Position `(x, z)`, world units.
    pub pos: [f32; 2],
    /// Half the quad's width and height at particle size 1, world units.
    pub half: [f32; 2],
    /// Vertical displacement `z − z₀` from the reference height (0 without one).
    pub dz: f32,
    /// Its vertical gradient `∂(z − z₀)/∂z` in the particle's element (least
    /// squares): at exaggeration `k` the quad is drawn `1 + (k − 1)·stretch`
    /// times as tall, so an exaggerated column stays closed.
    pub stretch: f32,
    pub colour: [u8; 4],
}

/// Where the vertex shader puts a particle's centre at vertical exaggeration
/// `k`: `(x, z + (k − 1)(z − z₀))`, that is `z₀ + k (z − z₀)`.
pub fn drawn_position(i: &Instance, k: f32) -> [f32; 2] {
    [i.pos[0], i.pos[1] + (k - 1.0) * i.dz]
}

/// Spacing `(dx, dz)` of the particles at local coordinates `xi`, `eta` of
/// an `hx × hz` element, read as a lattice: `kx` columns of particles spread
/// evenly over `[−1, 1]` have `var ξ = (1 − 1/kx²)/3`, so each axis's
/// variance gives its count of columns or rows, and their ratio is kept
/// while `kx · kz` is scaled to the particle count `n`. A regular
/// `kx × kz` layout ([`crate::swarm::Swarm::regular`], of any aspect ratio)
/// gets exactly `(hx/kx, hz/kz)`; any layout gets quads that together have
/// the element's area, shaped as its particles are spread.
pub fn lattice_spacing(xi: &[f64], eta: &[f64], hx: f64, hz: f64) -> (f64, f64) {
    let n = xi.len().min(eta.len());
    let (hx, hz) = (hx.max(0.0), hz.max(0.0));
    if n == 0 {
        return (hx, hz);
    }
    let nf = n as f64;
    let count = |v: &[f64]| {
        let mean = v[..n].iter().sum::<f64>() / nf;
        let var = v[..n].iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / nf;
        let k = 1.0 / (1.0 - 3.0 * var).max(1.0 / (nf * nf)).sqrt();
        if k.is_finite() { k.clamp(1.0, nf) } else { 1.0 }
    };
    let ratio = count(xi) / count(eta);
    let (kx, kz) = ((nf * ratio).sqrt(), (nf / ratio).sqrt());
    (hx / kx, hz / kz)
}

/// World-to-clip transform of the view, and the particle size.
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable)]
struct Uniforms {
    /// World point at the centre of the view.
    centre: [f32; 2],
    /// Clip units per world unit, in x and z.
    scale: [f32; 2],
    /// Half a pixel, in clip units: added to every quad's half-size, so that
    /// neighbours overlap by a pixel (no raster seams where quads only
    /// touch, no quad under a pixel).
    min_half: [f32; 2],
    /// Factor on every quad's size (the "particle size" slider).
    point_scale: f32,
    /// Vertical exaggeration of the particles' displacement.
    exaggeration: f32,
}

const SHADER: &str = r#"
struct Uniforms { centre: vec2<f32>, scale: vec2<f32>, min_half: vec2<f32>, point_scale: f32, exaggeration: f32 };
@group(0) @binding(0) var<uniform> u: Uniforms;

struct Out { @builtin(position) pos: vec4<f32>, @location(0) colour: vec4<f32> };

@vertex
fn vs(@builtin(vertex_index) vi: u32, @location(0) p: vec2<f32>, @location(1) half: vec2<f32>,
      @location(2) dz: f32, @location(3) stretch: f32, @location(4) c: vec4<f32>) -> Out {
    var corners = array<vec2<f32>, 6>(
        vec2(-1.0, -1.0), vec2(1.0, -1.0), vec2(1.0, 1.0),
        vec2(-1.0, -1.0), vec2(1.0, 1.0), vec2(-1.0, 1.0));
    // drawn_position: z0 + k (z - z0).
    let d = vec2(p.x, p.y + (u.exaggeration - 1.0) * dz);
    let tall = vec2(1.0, max(1.0 + (u.exaggeration - 1.0) * stretch, 0.0));
    let h = half * tall * u.scale * u.point_scale + u.min_half;
    let q = (d - u.centre) * u.scale + corners[vi] * h;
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
                attributes: &wgpu::vertex_attr_array![0 => Float32x2, 1 => Float32x2, 2 => Float32, 3 => Float32, 4 => Unorm8x4],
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
    /// Factor on the quads' lattice sizes ([`Instance::half`]).
    pub point_scale: f32,
    /// One pixel, in points (added to every quad's side).
    pub min_side: f32,
    /// Vertical exaggeration of the particles' displacement ([`drawn_position`]).
    pub exaggeration: f32,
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
            min_half: [self.min_side / w, self.min_side / h],
            point_scale: self.point_scale,
            exaggeration: self.exaggeration,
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lattice_spacing_tiles_regular_layouts() {
        // The regular layouts of `sub_grid` on elements of several shapes:
        // kx · kz quads of the returned size tile the element exactly.
        for (per_cell, hx, hz) in [
            (16, 1.0, 1.0),
            (16, 1.5, 1.0),
            (16, 1.0, 2.0),
            (9, 0.3, 0.1),
            (4, 0.2, 0.7 / 21.0),
            (1, 1.0, 3.0),
        ] {
            let (kx, kz) = crate::swarm::sub_grid(per_cell, hx, hz);
            let (mut xi, mut eta) = (Vec::new(), Vec::new());
            for j in 0..kz {
                for i in 0..kx {
                    xi.push(-1.0 + (2 * i + 1) as f64 / kx as f64);
                    eta.push(-1.0 + (2 * j + 1) as f64 / kz as f64);
                }
            }
            let (dx, dz) = lattice_spacing(&xi, &eta, hx, hz);
            assert!(
                (dx - hx / kx as f64).abs() < 1e-9 * hx,
                "{per_cell} {hx} {hz}: {dx} vs {}",
                hx / kx as f64
            );
            assert!((dz - hz / kz as f64).abs() < 1e-9 * hz, "{per_cell} {hx} {hz}: {dz}");
        }
        // Scattered particles in one row: quads of the element's area,
        // narrow along the row and as tall as the element is, nearly.
        let xi = [-0.9, -0.3, 0.2, 0.8, 0.5, -0.6, 0.0];
        let eta = [0.1, -0.05, 0.0, 0.08, -0.1, 0.02, 0.05];
        let (dx, dz) = lattice_spacing(&xi, &eta, 1.0, 1.0);
        assert!((dx * dz * 7.0 - 1.0).abs() < 1e-12 && dz > 3.0 * dx, "{dx} {dz}");
        // Degenerate input gives no panic and no NaN.
        assert_eq!(lattice_spacing(&[], &[], 1.0, 1.0), (1.0, 1.0));
        let (a, b) = lattice_spacing(&[0.5; 4], &[0.1, 0.2, 0.3, 0.4], 0.0, f64::NAN);
        assert!(a.is_finite() && b.is_finite());
    }

    #[test]
    fn drawn_position_exaggerates_the_displacement_only() {
        let i = Instance {
            pos: [2.0, 0.99],
            half: [0.1, 0.1],
            dz: -0.01,
            stretch: 0.0,
            colour: [0; 4],
        };
        assert_eq!(drawn_position(&i, 1.0), i.pos);
        let [x, z] = drawn_position(&i, 50.0);
        // z₀ = 1, drawn at 1 − 50 · 0.01.
        assert!(x == 2.0 && (z - 0.5).abs() < 1e-5, "{z}");
    }
}
