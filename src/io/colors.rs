//! Colour tables: ITK-SNAP label descriptions (`IDX R G B A VIS MSH "LABEL"`)
//! and MRIcron `.lut` files (256 red, 256 green, 256 blue bytes), whose names
//! come from the `.txt` beside them (`index name code` per line).

use anyhow::{bail, Context, Result};
use std::path::Path;

/// One entry of a colour table.
#[derive(Clone, Debug, PartialEq)]
pub struct LabelEntry {
    pub label: u32,
    pub name: Option<String>,
    /// `None` where the table gives no usable colour (MRIcron's black).
    pub color: Option<[u8; 3]>,
    pub visible: bool,
}

/// Largest colour-table file read (far beyond 65,536 labels of text).
const MAX_TABLE_BYTES: u64 = 16 << 20;

/// Reads a colour table, choosing the format by extension (`.lut` is
/// MRIcron, anything else ITK-SNAP). Errors name the file.
pub fn read_color_table(path: &Path) -> Result<Vec<LabelEntry>> {
    let run = || -> Result<Vec<LabelEntry>> {
        let len = std::fs::metadata(path).context("cannot open")?.len();
        if len > MAX_TABLE_BYTES {
            bail!("{len} bytes is too large for a colour table");
        }
        let bytes = std::fs::read(path).context("cannot read")?;
        if path.extension().is_some_and(|e| e.eq_ignore_ascii_case("lut")) {
            let names_path = path.with_extension("txt");
            let names = match std::fs::read(&names_path) {
                Ok(text) => parse_names(&String::from_utf8_lossy(&text)),
                Err(_) => Vec::new(),
            };
            parse_mricron_lut(&bytes, &names)
        } else {
            parse_itksnap(&String::from_utf8_lossy(&bytes))
        }
    };
    run().with_context(|| format!("{}", path.display()))
}

/// Parses an ITK-SNAP label description file.
pub fn parse_itksnap(text: &str) -> Result<Vec<LabelEntry>> {
    let mut out = Vec::new();
    for (lineno, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let bad = |what: &str| anyhow::anyhow!("line {}: {what} in {line:?}", lineno + 1);
        let (fields, name) = match line.find('"') {
            Some(q) => {
                let rest = &line[q + 1..];
                let end = rest.find('"').ok_or_else(|| bad("unterminated label name"))?;
                (&line[..q], Some(rest[..end].to_string()))
            }
            None => (line, None),
        };
        let f: Vec<&str> = fields.split_whitespace().collect();
        if f.len() < 4 {
            return Err(bad("expected IDX R G B A VIS MSH \"LABEL\""));
        }
        let label: u32 = f[0].parse().map_err(|_| bad("bad label index"))?;
        if label > u16::MAX as u32 {
            return Err(bad("label index over 65535"));
        }
        let mut color = [0u8; 3];
        for c in 0..3 {
            let v: i64 = f[1 + c].parse().map_err(|_| bad("bad colour component"))?;
            if !(0..=255).contains(&v) {
                return Err(bad("colour component outside 0..255"));
            }
            color[c] = v as u8;
        }
        let visible = match f.get(5) {
            Some(v) => v.parse::<f32>().map_err(|_| bad("bad visibility"))? != 0.0,
            None => true,
        };
        out.push(LabelEntry { label, name, color: Some(color), visible });
    }
    Ok(out)
}

/// Parses the `index name code` lines of an MRIcron names file.
pub fn parse_names(text: &str) -> Vec<(u32, String)> {
    text.lines()
        .filter_map(|line| {
            let mut it = line.split_whitespace();
            let idx = it.next()?.parse::<u32>().ok()?;
            let name = it.next()?.to_string();
            Some((idx, name))
        })
        .collect()
}

/// Parses a 768-byte MRIcron `.lut`; entry 0 (background) is skipped, and
/// black entries (MRIcron's filler for unused indices, invisible on a black
/// background) keep the default colour.
pub fn parse_mricron_lut(bytes: &[u8], names: &[(u32, String)]) -> Result<Vec<LabelEntry>> {
    if bytes.len() != 768 {
        bail!("an MRIcron .lut holds 768 bytes (256 red, green, blue), this one has {}", bytes.len());
    }
    Ok((1..256u32)
        .map(|i| LabelEntry {
            label: i,
            name: names.iter().find(|(k, _)| *k == i).map(|(_, n)| n.clone()),
            color: Some([bytes[i as usize], bytes[256 + i as usize], bytes[512 + i as usize]])
                .filter(|c| *c != [0, 0, 0]),
            visible: true,
        })
        .collect())
}
