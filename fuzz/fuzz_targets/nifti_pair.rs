#![no_main]
use libfuzzer_sys::fuzz_target;
#[path = "common.rs"]
mod common;

// A `.hdr`/`.img` pair (NIfTI-1, NIfTI-2 or Analyze 7.5) as one input: the
// fixed header (348 or 540 bytes, as its first 4 say), then the image file.
fuzz_target!(|data: &[u8]| {
    common::check(data, surfcast::io::Format::NiftiPair);
});
