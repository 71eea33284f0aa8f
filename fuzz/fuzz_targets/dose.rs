#![no_main]
use libfuzzer_sys::fuzz_target;
#[path = "common.rs"]
mod common;

// One RT dose grid's bytes (the DICOM reader, from dose seeds: the frames
// placed by the Grid Frame Offset Vector, 16- and 32-bit doses scaled).
fuzz_target!(|data: &[u8]| common::check(data, surfcast::io::Format::Dicom));
