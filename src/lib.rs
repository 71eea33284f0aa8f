//! surfcast: fast surface rendering of labelled 3D volumes.
//!
//! The pipeline: [`io`] reads a volume into a [`volume::Volume`]; [`labels`]
//! makes a label map; [`normals`] estimates surface normals once per volume;
//! [`occupancy`] records which blocks hold which labels; [`surface`] makes
//! the field of the smooth surfaces; a [`scene::Scene`] holds all of it.
//! [`view`] turns [`view::RenderParams`] (with the [`cuts`]) into ray
//! geometry, which the GPU renderer ([`gpu`], `shaders/render/`) and
//! the CPU reference ([`cpu_render`], [`trace`]) both draw into a
//! [`frame::Frame`], compositing translucent objects.
//! [`cli`], [`commands`], [`bench`](mod@bench), [`figures`] (framing, views,
//! montages, turntables, batch) and [`viewer`] are the front ends.
//! Long work reports through [`progress::Progress`]; the command line's
//! bars on stderr are [`progress_bars`].

// Per-axis loops over x, y, z index several arrays at once; ranges read best.
#![allow(clippy::needless_range_loop)]

#[cfg(feature = "gpu")]
pub mod bench;
pub mod cli;
#[cfg(feature = "gpu")]
pub mod commands;
pub mod cpu_render;
pub mod cuts;
pub mod figures;
pub mod frame;
#[cfg(feature = "gpu")]
pub mod gpu;
pub mod info;
pub mod io;
pub mod labels;
pub mod normals;
pub mod objects;
pub mod occupancy;
pub mod progress;
#[cfg(feature = "gpu")]
pub mod progress_bars;
pub mod scene;
pub mod surface;
pub mod trace;
pub mod view;
#[cfg(feature = "gpu")]
pub mod viewer;
pub mod volume;
