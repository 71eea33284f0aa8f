#![no_main]
use libfuzzer_sys::fuzz_target;
#[path = "common.rs"]
mod common;

// First byte mod 3: 0, the rest is an .mgh; 1, the rest is the decompressed
// stream of an .mgz, gzipped here; 2, the rest is fed to the decompressor
// as it is (corrupt streams).
fuzz_target!(|data: &[u8]| {
    let Some((&mode, rest)) = data.split_first() else { return };
    match mode % 3 {
        0 => common::check(rest, surfcast::io::Format::Mgh { gzip: false }),
        1 => common::check(&common::gzip(rest), surfcast::io::Format::Mgh { gzip: true }),
        _ => common::check(rest, surfcast::io::Format::Mgh { gzip: true }),
    }
});
