//! `surfcast view`: the interactive viewer (eframe on wgpu, forced onto
//! Vulkan with the adapter's own limits so compute shaders and large 3D
//! textures work; on lavapipe under Xvfb, or on a real GPU).

mod app;
pub mod cut_controls;
pub mod state;

pub use app::ViewerApp;
pub use state::ViewerState;

use crate::cli::ViewerArgs;
use anyhow::{anyhow, Result};
use std::sync::Arc;

/// eframe's wgpu set-up: our backends and device descriptor (adapter
/// limits), so eframe does not fall back to GL, which has no compute here.
pub fn wgpu_setup() -> egui_wgpu::WgpuSetup {
    let mut setup = egui_wgpu::WgpuSetupCreateNew::without_display_handle();
    setup.instance_descriptor.backends = crate::gpu::backends();
    setup.device_descriptor = Arc::new(crate::gpu::device_descriptor);
    egui_wgpu::WgpuSetup::CreateNew(setup)
}

/// Opens the viewer window and runs until it is closed.
pub fn run(args: &ViewerArgs, frames: u32) -> Result<()> {
    let mut params = args.view.params()?;
    // The image follows the panel: a square of its shorter side.
    params.height = None;
    let mut state = ViewerState::new(args.input.options(), params);
    state.lod = args.lod == crate::cli::OnOff::On;
    state.frame_budget_ms = args.frame_budget_ms;
    state.spin_frames = frames + app::SPIN_WARMUP * (frames > 0) as u32;
    state.spin_total = frames;
    state.fit_on_load = args.view.frame == crate::figures::FrameMode::Objects;
    let options = eframe::NativeOptions {
        viewport: egui::ViewportBuilder::default().with_inner_size([1280.0, 800.0]).with_title("surfcast"),
        renderer: eframe::Renderer::Wgpu,
        wgpu_options: egui_wgpu::WgpuConfiguration { wgpu_setup: wgpu_setup(), ..Default::default() },
        ..Default::default()
    };
    let failure = state.spin_failure.clone();
    eframe::run_native("surfcast", options, Box::new(move |_cc| Ok(Box::new(ViewerApp::new(state))))).map_err(|e| {
        anyhow!(
            "cannot open the viewer: {e}. It needs a display (use `xvfb-run -a surfcast view ...` without one) \
                 and a Vulkan driver: {}",
            crate::gpu::NO_ADAPTER_HELP
        )
    })?;
    let message = failure.lock().unwrap_or_else(|p| p.into_inner()).take();
    match message {
        Some(message) => Err(anyhow!(message)),
        None => Ok(()),
    }
}
