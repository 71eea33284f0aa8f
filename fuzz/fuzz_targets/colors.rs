#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let text = String::from_utf8_lossy(data);
    if let Ok(entries) = surfcast::io::colors::parse_itksnap(&text) {
        assert!(entries.iter().all(|e| e.label <= u16::MAX as u32));
    }
    let names = surfcast::io::colors::parse_names(&text);
    let _ = surfcast::io::colors::parse_mricron_lut(data, &names);
});
