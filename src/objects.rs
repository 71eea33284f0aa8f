//! The object table: per label a name, a colour, an opacity, visibility and
//! voxel count.
//! It is plain state shared by the renderers, the command line and the viewer.

use crate::io::colors::LabelEntry;
use crate::labels::{Codebook, LabelStats};

/// One object (label) of the scene.
#[derive(Clone, Debug, PartialEq)]
pub struct Object {
    pub label: u16,
    pub name: String,
    pub color: [u8; 3],
    pub visible: bool,
    /// In [0, 1]: how much of what lies behind the object's surfaces it
    /// covers (1 opaque; 0 draws like hidden).
    pub opacity: f32,
    pub voxels: u64,
}

/// More labels than this in a map read without `--threshold` suggest a
/// scan, not a segmentation (`info` says so too): segmentations and atlases
/// have tens to a few hundred.
pub const MANY_LABELS: usize = 1000;

/// Objects indexed by label; entry 0 is the background and is never drawn.
#[derive(Clone, Debug, PartialEq)]
pub struct ObjectTable {
    pub objects: Vec<Object>,
}

/// Well-separated colours for the first labels; later ones walk the hue
/// circle by the golden angle.
const PALETTE: [[u8; 3]; 12] = [
    [235, 190, 160],
    [245, 240, 225],
    [110, 170, 235],
    [230, 100, 90],
    [120, 200, 110],
    [190, 130, 220],
    [250, 205, 80],
    [80, 200, 200],
    [240, 140, 190],
    [170, 120, 80],
    [150, 150, 240],
    [200, 220, 120],
];

/// The default colour of `label` when `n_objects` objects are present.
pub fn default_color(label: u16, n_objects: usize) -> [u8; 3] {
    if n_objects <= 1 {
        return [255, 255, 255];
    }
    let i = label as usize;
    if (1..=PALETTE.len()).contains(&i) {
        return PALETTE[i - 1];
    }
    let h = (i as f32 * 137.507_77).rem_euclid(360.0) / 60.0;
    let (s, v) = (0.55, 0.95);
    let c = v * s;
    let x = c * (1.0 - ((h % 2.0) - 1.0).abs());
    let (r, g, b) = match h as u32 {
        0 => (c, x, 0.0),
        1 => (x, c, 0.0),
        2 => (0.0, c, x),
        3 => (0.0, x, c),
        4 => (x, 0.0, c),
        _ => (c, 0.0, x),
    };
    let m = v - c;
    [(r + m) * 255.0, (g + m) * 255.0, (b + m) * 255.0].map(|v| v.round() as u8)
}

impl ObjectTable {
    /// A table for the labels in `stats` (indexed by label), default colours,
    /// every present object visible.
    pub fn new(stats: &[LabelStats]) -> Self {
        let n_objects = stats.iter().skip(1).filter(|s| s.count > 0).count();
        let objects = stats
            .iter()
            .enumerate()
            .map(|(l, s)| Object {
                label: l as u16,
                name: format!("label {l}"),
                color: default_color(l as u16, n_objects),
                visible: l > 0 && s.count > 0,
                opacity: 1.0,
                voxels: s.count,
            })
            .collect();
        Self { objects }
    }

    /// Labels 1.. that occur in the volume.
    pub fn present(&self) -> impl Iterator<Item = &Object> {
        self.objects.iter().skip(1).filter(|o| o.voxels > 0)
    }

    pub fn get(&self, label: u16) -> Option<&Object> {
        self.objects.get(label as usize)
    }

    #[inline]
    pub fn is_visible(&self, label: u16) -> bool {
        self.objects.get(label as usize).is_some_and(|o| o.visible)
    }

    /// What a user should hear before a picture of these objects surprises
    /// them (`load_input` prints this and [`Self::nothing_drawn_note`] as
    /// warnings): more than [`MANY_LABELS`] labels, most likely a scan read
    /// as a label map, every intensity its own object (confetti).
    pub fn scan_like_note(&self) -> Option<String> {
        let present = self.present().count();
        (present > MANY_LABELS).then(|| {
            format!(
                "{present} labels, one per distinct value: an intensity scan? --threshold T1,... draws the surfaces \
                 at those intensities"
            )
        })
    }

    /// Nothing drawn: no label present, or every one hidden or transparent.
    pub fn nothing_drawn_note(&self) -> Option<String> {
        if self.present().any(|o| o.visible && o.opacity > 0.0) {
            return None;
        }
        let why = if self.present().next().is_none() {
            "the volume holds no label but 0"
        } else {
            "all are hidden or transparent"
        };
        Some(format!("no object is drawn ({why}): the picture is background only"))
    }

    /// Applies names, colours and visibility from a colour table.
    pub fn apply_color_table(&mut self, entries: &[LabelEntry]) {
        for e in entries {
            if let Some(o) = self.objects.get_mut(e.label as usize) {
                if e.label == 0 {
                    continue;
                }
                if let Some(n) = &e.name {
                    o.name = n.clone();
                }
                if let Some(c) = e.color {
                    o.color = c;
                }
                if let Some(a) = e.opacity {
                    o.opacity = a.clamp(0.0, 1.0);
                }
                o.visible = e.visible && o.voxels > 0;
            }
        }
    }

    /// Hides the given labels.
    pub fn hide(&mut self, labels: &[u16]) {
        for &l in labels {
            if let Some(o) = self.objects.get_mut(l as usize) {
                o.visible = false;
            }
        }
    }

    /// Shows only the given labels.
    pub fn show_only(&mut self, labels: &[u16]) {
        for o in self.objects.iter_mut().skip(1) {
            o.visible = o.voxels > 0 && labels.contains(&o.label);
        }
    }

    pub fn set_all_visible(&mut self, visible: bool) {
        for o in self.objects.iter_mut().skip(1) {
            o.visible = visible && o.voxels > 0;
        }
    }

    /// Per label whether it is drawn ([`ObjectTable::is_drawn`]), as the
    /// occupancy structure and the smooth field need it.
    pub fn visibility(&self) -> Vec<bool> {
        self.objects.iter().map(|o| o.visible && o.opacity > 0.0).collect()
    }

    /// Whether `label` is drawn: visible, and not fully transparent.
    #[inline]
    pub fn is_drawn(&self, label: u16) -> bool {
        self.objects.get(label as usize).is_some_and(|o| o.visible && o.opacity > 0.0)
    }

    /// Whether any drawn object lets what is behind it show through.
    pub fn any_translucent(&self) -> bool {
        self.objects.iter().skip(1).any(|o| o.visible && o.opacity > 0.0 && o.opacity < 1.0)
    }

    /// Per stored value of a map coded by `codebook` (its labels, or their
    /// codes) two words (the GPU object buffer; the CPU renderer reads the
    /// same): RGB in the low 24 bits and bit 24 set when drawn, then the
    /// opacity's f32 bits. Opacity 0 is drawn like hidden.
    pub fn packed(&self, codebook: &Codebook) -> Vec<u32> {
        let pack = |o: Option<&Object>| match o {
            Some(o) => {
                let drawn = o.visible && o.opacity > 0.0;
                let rgb = o.color[0] as u32 | (o.color[1] as u32) << 8 | (o.color[2] as u32) << 16;
                [rgb | (drawn as u32) << 24, o.opacity.clamp(0.0, 1.0).to_bits()]
            }
            None => [0, 0],
        };
        match codebook.coded() {
            Some(list) => list.iter().flat_map(|&l| pack(self.get(l))).collect(),
            None => self.objects.iter().flat_map(|o| pack(Some(o))).collect(),
        }
    }
}

/// A label as the command line names it: by number or by name.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum LabelRef {
    Number(u16),
    Name(String),
}

impl std::fmt::Display for LabelRef {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            LabelRef::Number(l) => write!(f, "{l}"),
            LabelRef::Name(n) => f.write_str(n),
        }
    }
}

/// Parses `L[,L...]` label lists: numbers, or names (`Hippocampus_L`).
pub fn parse_label_list(text: &str) -> anyhow::Result<Vec<LabelRef>> {
    text.split(',')
        .map(|t| {
            let t = t.trim();
            if t.is_empty() {
                anyhow::bail!("an empty label in {text:?}");
            }
            Ok(match t.parse::<u16>() {
                Ok(l) => LabelRef::Number(l),
                Err(_) if t.chars().all(|c| c.is_ascii_digit()) => anyhow::bail!("{t:?} is not a label (0..65535)"),
                Err(_) => LabelRef::Name(t.to_string()),
            })
        })
        .collect()
}

impl ObjectTable {
    /// The label a command-line reference means among the objects present:
    /// a number, or a name (exact, else the one name equal but for case).
    /// An unknown name's error suggests the nearest names.
    pub fn resolve(&self, r: &LabelRef) -> anyhow::Result<u16> {
        match r {
            LabelRef::Number(0) => anyhow::bail!("label 0 is the background, which is never drawn"),
            LabelRef::Number(l) => match self.get(*l) {
                Some(o) if o.voxels > 0 => Ok(*l),
                _ => anyhow::bail!("label {l} is not present"),
            },
            LabelRef::Name(name) => {
                let present: Vec<&Object> = self.present().collect();
                if let Some(o) = present.iter().find(|o| o.name == *name) {
                    return Ok(o.label);
                }
                let folded: Vec<&&Object> = present.iter().filter(|o| o.name.eq_ignore_ascii_case(name)).collect();
                if let [o] = folded.as_slice() {
                    return Ok(o.label);
                }
                let mut near: Vec<(usize, &str)> = present
                    .iter()
                    .map(|o| (edit_distance(&o.name.to_lowercase(), &name.to_lowercase()), o.name.as_str()))
                    .collect();
                near.sort();
                let names: Vec<&str> = near.iter().take(3).map(|n| n.1).collect();
                anyhow::bail!("no label is named {name:?} (nearest: {})", names.join(", "))
            }
        }
    }
}

/// Levenshtein distance, for suggesting names.
fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut row: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut prev = row[0];
        row[0] = i + 1;
        for (j, &cb) in b.iter().enumerate() {
            let here = row[j + 1];
            row[j + 1] = (prev + (ca != cb) as usize).min(row[j] + 1).min(here + 1);
            prev = here;
        }
    }
    row[b.len()]
}

/// Parses `L=A`: a label (number or name) and an opacity in [0, 1].
pub fn parse_opacity_assignment(text: &str) -> anyhow::Result<(LabelRef, f32)> {
    let bad = || anyhow::anyhow!("{text:?} is not L=A (a label and an opacity from 0 to 1)");
    let (l, a) = text.rsplit_once('=').ok_or_else(bad)?;
    let label = match parse_label_list(l)?.as_slice() {
        [one] => one.clone(),
        _ => return Err(bad()),
    };
    match a.trim().parse::<f32>() {
        Ok(a) if (0.0..=1.0).contains(&a) => Ok((label, a)),
        _ => Err(bad()),
    }
}

/// Parses `L=RRGGBB`: a label (number or name) and a hex colour (`#`
/// optional).
pub fn parse_color_assignment(text: &str) -> anyhow::Result<(LabelRef, [u8; 3])> {
    let bad = || anyhow::anyhow!("{text:?} is not L=RRGGBB (a label and a hex colour)");
    let (l, c) = text.rsplit_once('=').ok_or_else(bad)?;
    let label = match parse_label_list(l).map_err(|_| bad())?.as_slice() {
        [one] => one.clone(),
        _ => return Err(bad()),
    };
    let hex = c.trim().trim_start_matches('#');
    if hex.len() != 6 || !hex.chars().all(|ch| ch.is_ascii_hexdigit()) {
        return Err(bad());
    }
    let byte = |i: usize| u8::from_str_radix(&hex[i..i + 2], 16).map_err(|_| bad());
    Ok((label, [byte(0)?, byte(2)?, byte(4)?]))
}
