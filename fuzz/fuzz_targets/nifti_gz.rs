#![no_main]
use libfuzzer_sys::fuzz_target;
#[path = "common.rs"]
mod common;

// Odd first byte: the rest is the decompressed stream, gzipped here; even:
// the rest is fed to the decompressor as it is (corrupt streams).
fuzz_target!(|data: &[u8]| {
    let Some((&mode, rest)) = data.split_first() else { return };
    let format = surfcast::io::Format::Nifti { gzip: true };
    if mode & 1 == 1 {
        common::check(&common::gzip(rest), format);
    } else {
        common::check(rest, format);
    }
});
