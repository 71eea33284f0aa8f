#![no_main]
use libfuzzer_sys::fuzz_target;
#[path = "common.rs"]
mod common;

// The header's own `encoding` picks raw or gzip data.
fuzz_target!(|data: &[u8]| {
    common::check(data, surfcast::io::Format::Nrrd);
});
