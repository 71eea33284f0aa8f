#![no_main]
use libfuzzer_sys::fuzz_target;
#[path = "common.rs"]
mod common;

// One DICOM file's bytes, read as a one-slice series.
fuzz_target!(|data: &[u8]| common::check(data, surfcast::io::Format::Dicom));
