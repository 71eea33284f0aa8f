#![no_main]
use libfuzzer_sys::fuzz_target;
#[path = "common.rs"]
mod common;

// The header's own `CompressedData` picks raw or zlib data.
fuzz_target!(|data: &[u8]| {
    common::check(data, surfcast::io::Format::MetaImage);
});
