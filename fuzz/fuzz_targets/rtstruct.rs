#![no_main]
use libfuzzer_sys::fuzz_target;
#[path = "common.rs"]
mod common;
use surfcast::io::dicom::{read_structure_set_bytes, GridPlane};

// An RT structure set's bytes, drawn on the grid of the CT of
// tests/data/dicom-rtstruct/axial (40 x 36 x 24), which its seeds are
// drawn on.
fuzz_target!(|data: &[u8]| {
    let grid = GridPlane::axial_stack((40, 36, 24), [0.8, 0.9], 1.5, [-17.3, -13.9, -20.0]);
    if let Ok(v) = read_structure_set_bytes(data, grid, &common::LIMITS) {
        assert_eq!(v.dims.len(), v.samples.len());
        assert!(surfcast::labels::LabelVolume::from_volume(&v).is_ok());
    }
});
