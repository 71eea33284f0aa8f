//! GPU set-up apart from the algorithm: instance, adapter and device with
//! the adapter's own limits, and error capture (validation errors, lost
//! device) turned into `Result`s. The renderer itself is in [`renderer`],
//! its shader, bind group layout and pipelines in [`shader`], a frame's
//! uniforms in [`uniforms`], the scene's
//! textures and buffers in [`scene_textures`], the smooth field's pages
//! (`surface::pages`) and its normals' pages in [`field_pages`]; how a
//! volume's arrays get to the GPU (3D textures in bricks past the limit
//! per side, slab by slab) in [`upload`]; [`floor`] is the bench's floor,
//! a dispatch that writes every pixel and traces nothing.

pub mod field_pages;
pub mod floor;
pub mod renderer;
pub mod scene_textures;
pub mod shader;
pub mod uniforms;
pub mod upload;

use anyhow::{anyhow, bail, Result};
use std::sync::{Arc, Mutex};

/// What to install when no adapter is found.
pub const NO_ADAPTER_HELP: &str = "no usable GPU adapter with compute support was found; install a Vulkan driver \
(on Debian or Ubuntu, the software one: `sudo apt-get install mesa-vulkan-drivers libvulkan1`)";

/// A device and queue, with a record of errors reported outside any scope
/// (a clone shares them: another thread's uploads).
#[derive(Clone)]
pub struct GpuContext {
    pub device: wgpu::Device,
    pub queue: wgpu::Queue,
    /// Adapter name and backend, for reports.
    pub adapter: String,
    errors: Arc<Mutex<Vec<String>>>,
    /// The largest storage buffer binding the renderer makes: the device's
    /// limit, or less for tests ([`GpuContext::limit_storage_bindings`]).
    storage_binding_limit: u64,
    /// The longest side of a 3D texture the renderer makes: the device's
    /// limit, or less for tests ([`GpuContext::limit_textures_3d`]).
    texture_3d_limit: u32,
}

/// Backends to try: `WGPU_BACKEND` if set, else Vulkan (and Metal/DX12 on
/// their platforms). GL is left out: lavapipe's GL has no compute.
pub fn backends() -> wgpu::Backends {
    wgpu::Backends::from_env().unwrap_or(wgpu::Backends::VULKAN | wgpu::Backends::METAL | wgpu::Backends::DX12)
}

impl GpuContext {
    /// Creates a headless device with the adapter's own limits.
    pub fn new() -> Result<Self> {
        let mut desc = wgpu::InstanceDescriptor::new_without_display_handle();
        desc.backends = backends();
        let instance = wgpu::Instance::new(desc);
        let adapter = pollster::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions {
            power_preference: wgpu::PowerPreference::HighPerformance,
            ..Default::default()
        }))
        .map_err(|e| anyhow!("{NO_ADAPTER_HELP} ({e})"))?;
        let info = adapter.get_info();
        let (device, queue) = pollster::block_on(adapter.request_device(&device_descriptor(&adapter)))
            .map_err(|e| anyhow!("cannot open the GPU device {}: {e}", info.name))?;
        Ok(Self::from_device(device, queue, format!("{} ({:?})", info.name, info.backend)))
    }

    /// Wraps a device created elsewhere (eframe's, in the viewer).
    pub fn from_device(device: wgpu::Device, queue: wgpu::Queue, adapter: String) -> Self {
        let errors = Arc::new(Mutex::new(Vec::new()));
        let sink = errors.clone();
        device.on_uncaptured_error(Arc::new(move |e: wgpu::Error| {
            sink.lock().unwrap().push(e.to_string());
        }));
        let lost = errors.clone();
        device.set_device_lost_callback(move |reason, msg| {
            if reason != wgpu::DeviceLostReason::Destroyed {
                lost.lock().unwrap().push(format!("GPU device lost ({reason:?}): {msg}"));
            }
        });
        let storage_binding_limit = device.limits().max_storage_buffer_binding_size;
        let texture_3d_limit = device.limits().max_texture_dimension_3d;
        Self { device, queue, adapter, errors, storage_binding_limit, texture_3d_limit }
    }

    /// The largest storage buffer binding the renderer makes.
    pub fn storage_binding_limit(&self) -> u64 {
        self.storage_binding_limit
    }

    /// Makes the renderer keep its storage buffer bindings under `bytes`
    /// (no higher than the device's limit): tests reach the limits of
    /// whole-body volumes with small ones.
    pub fn limit_storage_bindings(&mut self, bytes: u64) {
        self.storage_binding_limit = bytes.min(self.device.limits().max_storage_buffer_binding_size);
    }

    /// The longest side of a 3D texture the renderer makes.
    pub fn texture_3d_limit(&self) -> u32 {
        self.texture_3d_limit
    }

    /// Makes the renderer keep its 3D textures' sides under `texels` (no
    /// higher than the device's limit): tests reach the bricks of
    /// whole-body volumes with small ones.
    pub fn limit_textures_3d(&mut self, texels: u32) {
        self.texture_3d_limit = texels.min(self.device.limits().max_texture_dimension_3d);
    }

    /// Runs `f` inside validation and out-of-memory error scopes and fails
    /// if either caught an error (or an uncaptured one was reported).
    pub fn checked<T>(&self, what: &str, f: impl FnOnce() -> T) -> Result<T> {
        let oom = self.device.push_error_scope(wgpu::ErrorFilter::OutOfMemory);
        let validation = self.device.push_error_scope(wgpu::ErrorFilter::Validation);
        let out = f();
        let v = pollster::block_on(validation.pop());
        let m = pollster::block_on(oom.pop());
        if let Some(e) = v.or(m) {
            bail!("GPU error while {what}: {e}");
        }
        self.check(what)?;
        Ok(out)
    }

    /// Fails if the device reported an error or was lost.
    pub fn check(&self, what: &str) -> Result<()> {
        let mut errors = self.errors.lock().unwrap();
        if let Some(e) = errors.first().cloned() {
            errors.clear();
            bail!("GPU error while {what}: {e}");
        }
        Ok(())
    }

    /// Waits for all submitted work.
    pub fn wait(&self) -> Result<()> {
        self.device.poll(wgpu::PollType::wait_indefinitely()).map_err(|e| anyhow!("GPU wait failed: {e}"))?;
        self.check("waiting for the GPU")
    }
}

/// The device we ask for: no optional features, the adapter's own limits
/// (wgpu's defaults cap 3D textures at 2048).
pub fn device_descriptor(adapter: &wgpu::Adapter) -> wgpu::DeviceDescriptor<'static> {
    wgpu::DeviceDescriptor {
        label: Some("surfcast"),
        required_features: wgpu::Features::empty(),
        required_limits: adapter.limits(),
        experimental_features: wgpu::ExperimentalFeatures::disabled(),
        memory_hints: wgpu::MemoryHints::Performance,
        trace: wgpu::Trace::Off,
    }
}
