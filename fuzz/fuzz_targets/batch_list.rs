#![no_main]
//! `batch`'s list: any text parses or is refused with an error, never a
//! panic, and what parses names outputs that stay inside --out-dir, each
//! once.
use libfuzzer_sys::fuzz_target;
use std::path::Component;
use surfcast::figures::batch_list::parse_list;

fuzz_target!(|data: &[u8]| {
    let text = String::from_utf8_lossy(data);
    let Ok(entries) = parse_list(&text) else { return };
    let mut outputs = std::collections::HashSet::new();
    let mut last = 0;
    for e in &entries {
        assert!(e.line > last, "lines in order");
        last = e.line;
        assert!(!e.input.as_os_str().is_empty(), "an input on line {}", e.line);
        assert!(e.output.is_relative() && e.output.file_name().is_some(), "{:?}", e.output);
        assert!(e.output.components().all(|c| matches!(c, Component::Normal(_))), "{:?}", e.output);
        assert!(e.scene.as_ref().is_none_or(|s| !s.as_os_str().is_empty()));
        assert!(outputs.insert(e.output.clone()), "{:?} twice", e.output);
    }
});
