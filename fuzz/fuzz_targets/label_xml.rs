#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let text = String::from_utf8_lossy(data);
    if let Ok(entries) = surfcast::io::label_xml::parse(&text) {
        assert!(entries.iter().all(|e| e.label <= u16::MAX as u32));
    }
});
