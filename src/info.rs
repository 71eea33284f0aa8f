//! What `info` says of a volume, gathered once ([`VolumeInfo::of`]) and
//! written as aligned lines for people or, with `--json`, as one JSON
//! object for pipelines: size, voxel size, placement, type and range, and
//! the labels (each one's name, voxels, volume and box) or the labels
//! `--threshold` would make.

use crate::labels::{LabelStats, LabelVolume};
use crate::surface::{significant, Boundaries};
use crate::volume::Volume;

/// The volume of a voxel of `spacing` (mm), in mL.
pub fn voxel_ml(spacing: [f32; 3]) -> f64 {
    spacing.iter().map(|&a| a as f64).product::<f64>() / 1000.0
}

/// A JSON string literal.
pub fn json_string(s: &str) -> String {
    let mut out = String::with_capacity(s.len() + 2);
    out.push('"');
    for c in s.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            '\n' => out.push_str("\\n"),
            '\r' => out.push_str("\\r"),
            '\t' => out.push_str("\\t"),
            c if (c as u32) < 0x20 => out.push_str(&format!("\\u{:04x}", c as u32)),
            c => out.push(c),
        }
    }
    out.push('"');
    out
}

/// A JSON number, or `null` where it is not finite (JSON has no
/// infinity); an `f32` as short as it reads back (`3.2`, not the `f64`'s
/// `3.200000047683716`).
fn json_number<T: Into<f64> + std::fmt::Display + Copy>(v: T) -> String {
    if v.into().is_finite() {
        format!("{v}")
    } else {
        "null".into()
    }
}

fn json_option(s: Option<&str>) -> String {
    s.map_or("null".into(), json_string)
}

fn json_list<T>(items: impl IntoIterator<Item = T>, f: impl Fn(T) -> String) -> String {
    format!("[{}]", items.into_iter().map(f).collect::<Vec<_>>().join(","))
}

/// The fields of one object's size in JSON, without braces: `"label":5,
/// "name":"liver","voxels":1523412,"volume_ml":1523.412` (what `info
/// --json` and `batch --report` give of each label).
pub fn volume_json(label: usize, name: Option<&str>, voxels: u64, ml: f64) -> String {
    format!("\"label\":{label},\"name\":{},\"voxels\":{voxels},\"volume_ml\":{}", json_option(name), json_number(ml))
}

/// One label of a label map.
#[derive(Clone, Debug, PartialEq)]
pub struct LabelRow {
    pub label: usize,
    pub name: Option<String>,
    pub voxels: u64,
    /// Its volume in mL.
    pub ml: f64,
    /// Its box, first and last voxel along each axis (LPS voxel order).
    pub min: [u32; 3],
    pub max: [u32; 3],
}

impl LabelRow {
    /// The `--crop` that keeps just its box.
    pub fn crop(&self) -> String {
        let axes: Vec<String> = (0..3).map(|a| format!("{}:{}", self.min[a], self.max[a] + 1)).collect();
        axes.join(",")
    }
}

/// One label `--threshold` would make: values from `from` (none: the
/// lowest) to below `to` (none: the highest).
#[derive(Clone, Debug, PartialEq)]
pub struct ThresholdRow {
    pub label: usize,
    pub from: Option<f64>,
    pub to: Option<f64>,
    pub voxels: u64,
}

/// What the volume's values are taken as.
#[derive(Clone, Debug, PartialEq)]
pub enum Content {
    /// A label map's labels present, background first; names from a table
    /// (`--colors`) or the file.
    Labels { named_from: &'static str, rows: Vec<LabelRow> },
    /// Too many distinct values for a label map (a scan).
    ManyValues(usize),
    /// The labels of `--threshold`, label 0 (below the first) first.
    Thresholds(Vec<ThresholdRow>),
    /// Not labels at all (floats that are not whole numbers, ...).
    NotLabels(String),
}

/// What `info` says of a volume.
#[derive(Clone, Debug, PartialEq)]
pub struct VolumeInfo {
    pub file: String,
    pub read_as: Option<String>,
    pub dims: [usize; 3],
    pub spacing: [f32; 3],
    pub origin: Option<[f64; 3]>,
    pub frame_of_reference: Option<String>,
    pub data_type: &'static str,
    pub range: (f64, f64),
    pub unit: Option<String>,
    pub label_map: bool,
    pub content: Content,
    /// With a scan (`--scene`): its file, and the intensities that separate
    /// the labels (none where the volume is not labels).
    pub boundaries: Option<(String, Option<Boundaries>)>,
}

impl VolumeInfo {
    /// Gathers it from `vol` (whose samples the labels take), with the
    /// labels of `thresholded` where `--threshold` made them; names from a
    /// colour table where `table` (they are in the volume's label table);
    /// the boundaries between the labels in `scan` (its file and values, of
    /// the volume's size) where given.
    pub fn of(
        file: &str,
        vol: Volume,
        thresholds: Option<(&[f64], &LabelVolume)>,
        table: bool,
        scan: Option<(&str, &[f32])>,
    ) -> VolumeInfo {
        let mut boundaries = scan.map(|(name, _)| (name.to_string(), None));
        let d = vol.dims;
        let meta = vol.meta.clone();
        let spacing = vol.spacing;
        let data_type = vol.samples.type_name();
        let range = vol.samples.range();
        let content = match thresholds {
            Some((t, lv)) => {
                let stats = lv.stats();
                let count = |k: usize| stats.get(k).map_or(0, |s| s.count);
                let bound = |k: usize| k.checked_sub(1).and_then(|i| t.get(i).copied());
                Content::Thresholds(
                    (0..=t.len())
                        .map(|k| ThresholdRow { label: k, from: bound(k), to: t.get(k).copied(), voxels: count(k) })
                        .collect(),
                )
            }
            // The labels take the samples (no copy of a whole-body map).
            None => match LabelVolume::from_volume_owned(vol) {
                Ok(lv) => {
                    let stats = lv.stats();
                    let present: Vec<(usize, &LabelStats)> =
                        stats.iter().enumerate().filter(|(_, s)| s.count > 0).collect();
                    if present.len() > crate::objects::MANY_LABELS {
                        Content::ManyValues(present.len())
                    } else {
                        if let (Some((_, found)), Some((_, values))) = (&mut boundaries, scan) {
                            *found = Some(Boundaries::estimate(&lv, values));
                        }
                        let voxel_ml = voxel_ml(spacing);
                        let name = |l: usize| {
                            meta.label_table.iter().find(|e| e.label as usize == l).and_then(|e| e.name.clone())
                        };
                        let rows = present
                            .into_iter()
                            .map(|(l, s)| LabelRow {
                                label: l,
                                name: name(l),
                                voxels: s.count,
                                ml: s.count as f64 * voxel_ml,
                                min: s.min,
                                max: s.max,
                            })
                            .collect();
                        Content::Labels { named_from: if table { "the table or the file" } else { "the file" }, rows }
                    }
                }
                Err(e) => Content::NotLabels(e.to_string()),
            },
        };
        VolumeInfo {
            file: file.to_string(),
            read_as: meta.source,
            dims: [d.nx, d.ny, d.nz],
            spacing,
            origin: meta.origin,
            frame_of_reference: meta.frame_of_reference,
            data_type,
            range,
            unit: meta.unit,
            label_map: meta.label_map,
            content,
            boundaries,
        }
    }

    /// The lines `info` prints.
    pub fn text(&self) -> String {
        let mut out = String::new();
        let mut line = |s: String| {
            out.push_str(s.trim_end());
            out.push('\n');
        };
        let ([nx, ny, nz], s) = (self.dims, self.spacing);
        line(format!("file:        {}", self.file));
        if let Some(source) = &self.read_as {
            line(format!("read as:     {source}"));
        }
        line(format!("dimensions:  {nx} x {ny} x {nz}"));
        line(format!("voxel size:  {} x {} x {} mm", s[0], s[1], s[2]));
        line(format!("box:         {:.1} x {:.1} x {:.1} mm", nx as f32 * s[0], ny as f32 * s[1], nz as f32 * s[2]));
        // Where the file places it in the patient (what --dose goes by).
        if let Some(o) = self.origin {
            let frame =
                self.frame_of_reference.as_deref().map_or(String::new(), |f| format!(", frame of reference {f}"));
            line(format!(
                "origin:      ({:.2}, {:.2}, {:.2}) mm LPS, the first voxel's centre{frame}",
                o[0], o[1], o[2]
            ));
        }
        line(format!("data type:   {}", self.data_type));
        // The values' unit, where the file says one (a dose grid's Gy).
        let unit = self.unit.as_deref().map_or(String::new(), |u| format!(" {u}"));
        line(format!("value range: {} .. {}{unit}", self.range.0, self.range.1));
        if self.label_map {
            line("kind:        label map (the file says so)".into());
        }
        match &self.content {
            Content::Thresholds(rows) => {
                // What render --threshold would draw: label k for [Tk, Tk+1).
                line(format!("thresholds:  {} labels (label, values, voxels)", rows.len() - 1));
                for r in rows {
                    let values = match (r.from, r.to) {
                        (None, Some(to)) => format!("below {to}{unit}"),
                        (Some(from), Some(to)) => format!("{from} to below {to}{unit}"),
                        (Some(from), None) => format!("{from}{unit} and over"),
                        (None, None) => "all values".into(),
                    };
                    let drawn = if r.label == 0 { " (not drawn)" } else { "" };
                    line(format!("  {:>6}  {values}  {} voxels{drawn}", r.label, r.voxels));
                }
            }
            Content::ManyValues(n) => {
                line(format!("labels:      {n} distinct values (an intensity volume? use --threshold)"))
            }
            Content::NotLabels(why) => line(format!("labels:      none ({why})")),
            Content::Labels { named_from, rows } => {
                line(format!(
                    "labels:      {} (label, name from {named_from}, voxels, volume, the --crop of its box)",
                    rows.len()
                ));
                let width = rows.iter().filter_map(|r| r.name.as_deref()).map(|n| n.chars().count()).max();
                let voxels = |r: &LabelRow| format!("{} voxels", r.voxels);
                let counts = rows.iter().map(|r| voxels(r).len()).max().unwrap_or(0);
                let volumes = rows.iter().filter(|r| r.label != 0).map(|r| millilitres(r.ml).len()).max().unwrap_or(0);
                for r in rows {
                    let head = match width {
                        Some(w) => {
                            format!("  {:>6} {:<w$}  {:<counts$}", r.label, r.name.as_deref().unwrap_or("-"), voxels(r))
                        }
                        None => format!("  {:>6}  {:<counts$}", r.label, voxels(r)),
                    };
                    // The background has no volume or box worth giving.
                    if r.label == 0 {
                        line(head);
                    } else {
                        line(format!("{head}  {:>volumes$}  --crop {}", millilitres(r.ml), r.crop()));
                    }
                }
            }
        }
        if let Some((scan, Some(found))) = &self.boundaries {
            let (separated, faces) = found.agreement();
            line(format!(
                "boundaries:  {} in {scan}, separating {} of {faces} voxel faces (labels, the intensity --place scene places them at, the range that separates as many if wider, faces separated)",
                found.pairs.len(),
                percent(separated, faces)
            ));
            for b in &found.pairs {
                let (t, lo, hi) = (significant(b.threshold), significant(b.separating.0), significant(b.separating.1));
                let range = if lo == hi { String::new() } else { format!("  ({lo} to {hi})") };
                line(format!(
                    "  {:>6}  at {t}{range}  {} of {} faces",
                    format!("{}|{}", b.labels.0, b.labels.1),
                    b.separated,
                    b.faces
                ));
            }
        }
        out
    }

    /// One JSON object of the same, on one line.
    pub fn json(&self) -> String {
        let mut fields = vec![
            format!("\"file\":{}", json_string(&self.file)),
            format!("\"read_as\":{}", json_option(self.read_as.as_deref())),
            format!("\"dimensions\":{}", json_list(self.dims, |n| n.to_string())),
            format!("\"voxel_size_mm\":{}", json_list(self.spacing, json_number)),
            format!("\"origin_mm_lps\":{}", self.origin.map_or("null".into(), |o| json_list(o, json_number))),
            format!("\"frame_of_reference\":{}", json_option(self.frame_of_reference.as_deref())),
            format!("\"data_type\":{}", json_string(self.data_type)),
            format!("\"value_range\":[{},{}]", json_number(self.range.0), json_number(self.range.1)),
            format!("\"unit\":{}", json_option(self.unit.as_deref())),
            format!("\"label_map\":{}", self.label_map),
        ];
        match &self.content {
            Content::Labels { rows, .. } => fields.push(format!(
                "\"labels\":{}",
                json_list(rows, |r| format!(
                    "{{{},\"box_min\":{},\"box_max\":{},\"crop\":{}}}",
                    volume_json(r.label, r.name.as_deref(), r.voxels, r.ml),
                    json_list(r.min, |v| v.to_string()),
                    json_list(r.max, |v| v.to_string()),
                    json_string(&r.crop())
                ))
            )),
            Content::Thresholds(rows) => fields.push(format!(
                "\"thresholds\":{}",
                json_list(rows, |r| format!(
                    "{{\"label\":{},\"from\":{},\"below\":{},\"voxels\":{}}}",
                    r.label,
                    r.from.map_or("null".into(), json_number),
                    r.to.map_or("null".into(), json_number),
                    r.voxels
                ))
            )),
            Content::ManyValues(n) => fields.push(format!("\"labels\":null,\"distinct_values\":{n}")),
            Content::NotLabels(why) => fields.push(format!("\"labels\":null,\"not_labels\":{}", json_string(why))),
        }
        if let Some((scan, found)) = &self.boundaries {
            let boundary = |b: &crate::surface::Boundary| {
                format!(
                    "{{\"labels\":[{},{}],\"threshold\":{},\"separating\":[{},{}],\"faces\":{},\"separated\":{}}}",
                    b.labels.0,
                    b.labels.1,
                    json_number(b.threshold),
                    json_number(b.separating.0),
                    json_number(b.separating.1),
                    b.faces,
                    b.separated
                )
            };
            let list = found.as_ref().map_or("null".into(), |f| json_list(&f.pairs, boundary));
            fields.push(format!("\"scene\":{},\"boundaries\":{list}", json_string(scan)));
        }
        format!("{{{}}}", fields.join(","))
    }
}

/// `part` of `whole` as a percentage, to a hundredth.
fn percent(part: u64, whole: u64) -> String {
    format!("{:.2} %", 100.0 * part as f64 / whole.max(1) as f64)
}

/// A volume in mL, to a tenth of a millilitre (a thousandth below one).
pub fn millilitres(ml: f64) -> String {
    if ml >= 1.0 {
        format!("{ml:.1} mL")
    } else {
        format!("{ml:.3} mL")
    }
}
