// Shared by the fuzz targets: read bytes with a small memory budget, then
// check what a successful read promises.
use surfcast::io::{read_volume_bytes, Format};
use surfcast::volume::ReadLimits;

pub const LIMITS: ReadLimits = ReadLimits { max_voxel_bytes: 16 << 20 };

pub fn check(bytes: &[u8], format: Format) {
    if let Ok(v) = read_volume_bytes(bytes, format, &LIMITS) {
        assert_eq!(v.dims.len(), v.samples.len());
        assert!(v.spacing.iter().all(|s| s.is_finite() && *s > 0.0));
        // Labels and statistics of whatever was read must not panic either.
        if let Ok(lv) = surfcast::labels::LabelVolume::from_volume(&v) {
            let _ = lv.stats();
        }
    }
}

/// Compresses `bytes`, so that the fuzzer controls the decompressed stream
/// (the gzip targets' alone).
#[allow(dead_code)]
pub fn gzip(bytes: &[u8]) -> Vec<u8> {
    use std::io::Write;
    let mut e = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::fast());
    e.write_all(bytes).unwrap();
    e.finish().unwrap()
}
