//! The XML `LabelTable` that NIfTI header extensions carry (the Caret
//! extension and CIFTI-2's `NamedMap`, GIFTI's form too):
//! `<Label Key="5" Red="1" Green="0.5" Blue="0" Alpha="1">liver</Label>`,
//! colour components in 0..1. Parsed with `roxmltree` (which refuses
//! entity-expansion bombs and never fetches anything); the first
//! `LabelTable` in the document is used.

use super::colors::LabelEntry;
use anyhow::{bail, Context, Result};

/// Largest XML document parsed (a label table of 65,536 labels is a few MiB).
const MAX_XML_BYTES: usize = 32 << 20;

/// Parses the first `LabelTable` of an XML document. Errors say what is
/// wrong in one line.
pub fn parse(text: &str) -> Result<Vec<LabelEntry>> {
    if text.len() > MAX_XML_BYTES {
        bail!("the XML label table is {} bytes, over the limit of {MAX_XML_BYTES}", text.len());
    }
    // An extension's data may be padded with NULs after the document.
    let text = text.trim_end_matches('\0').trim();
    let start = text.find("<?xml").or_else(|| text.find('<')).unwrap_or(0);
    let opts = roxmltree::ParsingOptions { allow_dtd: false, nodes_limit: 1 << 22 };
    let doc = roxmltree::Document::parse_with_options(&text[start..], opts).context("malformed XML")?;
    let Some(table) = doc.descendants().find(|n| n.has_tag_name("LabelTable")) else {
        bail!("the XML holds no LabelTable");
    };
    let mut out: Vec<LabelEntry> = Vec::new();
    for label in table.children().filter(|n| n.has_tag_name("Label")) {
        let pos = doc.text_pos_at(label.range().start);
        let at = |what: &str| format!("Label at line {}: {what}", pos.row);
        let key = label.attribute("Key").ok_or_else(|| anyhow::anyhow!(at("no Key attribute")))?;
        let key: u32 = key.trim().parse().map_err(|_| anyhow::anyhow!(at(&format!("Key {key:?} is not a label"))))?;
        if key > u16::MAX as u32 {
            bail!(at(&format!("Key {key} is over 65535")));
        }
        let component = |name: &str, default: f64| -> Result<f64> {
            match label.attribute(name) {
                None => Ok(default),
                Some(v) => match v.trim().parse::<f64>() {
                    Ok(x) if (0.0..=1.0).contains(&x) => Ok(x),
                    _ => bail!(at(&format!("{name}={v:?} is not a number in 0..1"))),
                },
            }
        };
        let rgb = [component("Red", 0.0)?, component("Green", 0.0)?, component("Blue", 0.0)?];
        let has_color = ["Red", "Green", "Blue"].iter().any(|c| label.attribute(*c).is_some());
        let alpha = component("Alpha", 1.0)?;
        let name: String = label.text().unwrap_or("").trim().to_string();
        if out.iter().any(|e| e.label == key) {
            bail!(at(&format!("Key {key} appears twice")));
        }
        out.push(LabelEntry {
            label: key,
            name: (!name.is_empty()).then_some(name),
            color: has_color.then(|| rgb.map(|c| (c * 255.0).round() as u8)),
            visible: alpha > 0.0,
            opacity: label.attribute("Alpha").map(|_| alpha as f32),
        });
    }
    Ok(out)
}
