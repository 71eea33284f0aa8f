//! Colour tables: ITK-SNAP label descriptions (`IDX R G B A VIS MSH "LABEL"`),
//! MRIcron `.lut` files (256 red, 256 green, 256 blue bytes), whose names
//! come from the `.txt` beside them (`index name code` per line), and the
//! `index name R G B A` tables of FreeSurfer (`FreeSurferColorLUT.txt`,
//! where A is transparency) and 3D Slicer (`.ctbl`, `.txt`, where A is
//! opacity).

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
    /// Opacity in [0, 1] where the table gives one (ITK-SNAP's A column,
    /// the alpha of FreeSurfer and Slicer tables).
    pub opacity: Option<f32>,
}

/// Largest colour-table file read (far beyond 65,536 labels of text).
const MAX_TABLE_BYTES: u64 = 16 << 20;

/// Reads a colour table: `.lut` is MRIcron; otherwise a file whose first
/// entry has a quoted name is ITK-SNAP, and one of `index name R G B A`
/// lines is a FreeSurfer or Slicer table (see [`lut_kind`]). Errors name
/// the file.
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
            let text = String::from_utf8_lossy(&bytes);
            let file_name = path.file_name().map(|n| n.to_string_lossy().to_lowercase()).unwrap_or_default();
            match lut_kind(&file_name, &text) {
                Some(kind) => parse_lut(&text, kind),
                None => parse_itksnap(&text),
            }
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
        let opacity = match f.get(4).map(|a| a.parse::<f32>()) {
            None => None,
            Some(Ok(a)) if (0.0..=1.0).contains(&a) => Some(a),
            Some(_) => return Err(bad("alpha is not a number in 0..1")),
        };
        let visible = match f.get(5) {
            Some(v) => v.parse::<f32>().map_err(|_| bad("bad visibility"))? != 0.0,
            None => true,
        };
        out.push(LabelEntry { label, name, color: Some(color), visible, opacity });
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
            opacity: None,
        })
        .collect())
}

/// What the fourth number of an `index name R G B A` table means.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LutKind {
    /// FreeSurfer: transparency (0 is opaque; alpha = 255 - A).
    FreeSurfer,
    /// 3D Slicer: opacity (alpha = A).
    Slicer,
}

/// Tells `index name R G B A` tables from ITK-SNAP files (`None`), and
/// FreeSurfer from Slicer: a `.ctbl` or a "Color table file" comment is
/// Slicer, "FreeSurfer" in the name or comments is FreeSurfer, otherwise
/// the table is Slicer when most entries have A of 128 or more (Slicer's
/// opaque 255) and FreeSurfer when most have less (its opaque 0).
pub fn lut_kind(file_name: &str, text: &str) -> Option<LutKind> {
    let entries: Vec<Vec<&str>> = text
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty() && !l.starts_with('#'))
        .map(|l| l.split_whitespace().collect())
        .collect();
    let first = entries.first()?;
    let lut_like = first.len() >= 5 && !first.iter().any(|f| f.contains('"')) && first[1].parse::<f64>().is_err();
    if !lut_like && !file_name.ends_with(".ctbl") {
        return None;
    }
    let comments = text.lines().filter(|l| l.trim_start().starts_with('#')).take(20).collect::<Vec<_>>().join(" ");
    if file_name.ends_with(".ctbl") || comments.contains("Color table file") {
        return Some(LutKind::Slicer);
    }
    if file_name.contains("freesurfer") || comments.to_lowercase().contains("freesurfer") {
        return Some(LutKind::FreeSurfer);
    }
    let high = entries.iter().filter(|e| e.get(5).and_then(|a| a.parse::<f64>().ok()).is_some_and(|a| a >= 128.0));
    Some(if high.count() * 2 > entries.len() { LutKind::Slicer } else { LutKind::FreeSurfer })
}

/// Parses `index name R G B A` lines (FreeSurfer or Slicer). A label whose
/// alpha is 0 starts hidden.
pub fn parse_lut(text: &str, kind: LutKind) -> Result<Vec<LabelEntry>> {
    let mut out = Vec::new();
    for (lineno, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let bad = |what: &str| {
            anyhow::anyhow!("line {}: {what} in {:?}", lineno + 1, line.chars().take(80).collect::<String>())
        };
        let f: Vec<&str> = line.split_whitespace().collect();
        if f.len() < 5 {
            return Err(bad("expected index name R G B A"));
        }
        let label: u32 = f[0].parse().map_err(|_| bad("bad label index"))?;
        if label > u16::MAX as u32 {
            return Err(bad("label index over 65535"));
        }
        let byte = |s: &str, what: &str| -> Result<u8> {
            match s.parse::<i64>() {
                Ok(v) if (0..=255).contains(&v) => Ok(v as u8),
                _ => Err(bad(&format!("{what} is not a number in 0..255"))),
            }
        };
        let color = [byte(f[2], "red")?, byte(f[3], "green")?, byte(f[4], "blue")?];
        let a = match f.get(5) {
            Some(a) => byte(a, "alpha")?,
            None if kind == LutKind::FreeSurfer => 0,
            None => 255,
        };
        let alpha = if kind == LutKind::FreeSurfer { 255 - a } else { a };
        out.push(LabelEntry {
            label,
            name: Some(f[1].to_string()),
            color: Some(color),
            visible: alpha > 0,
            opacity: Some(alpha as f32 / 255.0),
        });
    }
    Ok(out)
}
