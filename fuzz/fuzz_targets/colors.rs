#![no_main]
use libfuzzer_sys::fuzz_target;
use surfcast::io::colors;

fuzz_target!(|data: &[u8]| {
    let text = String::from_utf8_lossy(data);
    if let Ok(entries) = colors::parse_itksnap(&text) {
        assert!(entries.iter().all(|e| e.label <= u16::MAX as u32));
    }
    let names = colors::parse_names(&text);
    let _ = colors::parse_mricron_lut(data, &names);
    // FreeSurfer and Slicer tables, whichever the detection says.
    let _ = colors::lut_kind("table.txt", &text);
    for kind in [colors::LutKind::FreeSurfer, colors::LutKind::Slicer] {
        if let Ok(entries) = colors::parse_lut(&text, kind) {
            assert!(entries.iter().all(|e| e.label <= u16::MAX as u32));
        }
    }
});
