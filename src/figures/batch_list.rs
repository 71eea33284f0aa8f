//! The list `batch` reads: one volume a line, with an optional output name
//! and, after a second tab, the volume's scan (read as `render --scene`
//! reads it, for `--normals scene` and `--place scene`); the default output
//! names; and the shards of a list. Apart from the batch itself so that the
//! fuzz target, built without the GPU, reads lists too.

use crate::cli::Shard;
use anyhow::{bail, Result};
use std::path::{Path, PathBuf};

/// One volume of the list.
#[derive(Clone, Debug, PartialEq)]
pub struct Entry {
    /// 1-based line number in the list.
    pub line: usize,
    pub input: PathBuf,
    /// The output's name, relative to the output directory.
    pub output: PathBuf,
    /// The intensity scan of this volume (`--scene` of `render`).
    pub scene: Option<PathBuf>,
}

/// The default output name: the input's file name without its volume
/// extensions (`.nii.gz`, `.seg.nrrd`, ...), with `.png`; for one file of a
/// DICOM series (`.dcm`, or DICOM's magic code), its folder's name, as the
/// folder is the volume (and its files are often named alike in every
/// series: `IM0001`).
pub fn default_output_name(input: &Path) -> PathBuf {
    let dicom_file = input.extension().is_some_and(|e| e.eq_ignore_ascii_case("dcm"))
        || (input.is_file() && crate::io::dicom::is_dicom_file(input));
    let named = match input.parent().and_then(|p| p.file_name()) {
        Some(folder) if dicom_file => folder,
        _ => input.file_name().unwrap_or_default(),
    };
    let name = named.to_string_lossy().into_owned();
    let mut stem = name.as_str();
    for ext in [".gz", ".nii", ".hdr", ".img", ".scn", ".nrrd", ".nhdr", ".mgz", ".mgh", ".mha", ".mhd", ".seg", ".dcm"]
    {
        if stem.len() > ext.len() && stem.to_ascii_lowercase().ends_with(ext) {
            stem = &stem[..stem.len() - ext.len()];
        }
    }
    PathBuf::from(format!("{stem}.png"))
}

/// Parses a list: one input per line, optionally followed by an output name
/// (after a tab, or else after the last run of spaces unless the whole line
/// names an existing file) and, after a second tab, the input's scan (an
/// empty output field keeps the default name). Blank lines and `#`
/// comments are skipped. Two entries may not write the same output.
pub fn parse_list(text: &str) -> Result<Vec<Entry>> {
    let mut entries: Vec<Entry> = Vec::new();
    let mut seen = std::collections::HashMap::new();
    for (i, raw) in text.lines().enumerate() {
        let line = raw.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let (input, output, scan) = if line.contains('\t') {
            // Split before trimming, which would take an empty first field.
            let fields: Vec<&str> = raw.trim_end_matches('\r').split('\t').map(str::trim).collect();
            match fields[..] {
                [input, output] => (input, Some(output), None),
                [input, output, scan] => (input, Some(output), Some(scan)),
                _ => bail!(
                    "list line {}: {} tab-separated fields; a line has at most three: input, output name, scan",
                    i + 1,
                    fields.len()
                ),
            }
        } else if Path::new(line).exists() {
            (line, None, None)
        } else {
            match line.rsplit_once(char::is_whitespace) {
                Some((a, b)) => (a.trim(), Some(b.trim()), None),
                None => (line, None, None),
            }
        };
        // An empty field, as a spreadsheet's export leaves it: none.
        let scene = scan.filter(|s| !s.is_empty()).map(PathBuf::from);
        if input.is_empty() {
            bail!("list line {}: no input before the tab", i + 1);
        }
        let input = PathBuf::from(input);
        let output = match output.filter(|o| !o.is_empty()) {
            Some(o) => {
                use std::path::Component;
                let named = PathBuf::from(o);
                if named.is_absolute() || named.components().any(|c| matches!(c, Component::ParentDir)) {
                    bail!("list line {}: the output name {o:?} must stay inside --out-dir", i + 1);
                }
                // `./a.png` and `a.png` are one output.
                let mut p: PathBuf = named.components().filter(|c| !matches!(c, Component::CurDir)).collect();
                if p.file_name().is_none() {
                    bail!("list line {}: the output name {o:?} names no file", i + 1);
                }
                if crate::io::png::foreign_extension(&p).is_some() {
                    bail!("list line {}: the output name {o:?} is not a .png: surfcast writes PNG images", i + 1)
                }
                if p.extension().is_none() {
                    p.set_extension("png");
                }
                p
            }
            None => default_output_name(&input),
        };
        if let Some(first) = seen.insert(output.clone(), i + 1) {
            bail!(
                "list line {}: {} is also the output of line {first}; give one of them an output name after the input",
                i + 1,
                output.display()
            );
        }
        entries.push(Entry { line: i + 1, input, output, scene });
    }
    Ok(entries)
}

/// The entries shard `K/N` takes: the K-th, (K+N)-th, ... (K from 0).
pub fn take_shard(entries: Vec<Entry>, shard: Option<Shard>) -> Vec<Entry> {
    match shard {
        None => entries,
        Some(s) => entries.into_iter().enumerate().filter(|(i, _)| i % s.count == s.index).map(|(_, e)| e).collect(),
    }
}
