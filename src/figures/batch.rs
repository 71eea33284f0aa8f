//! `surfcast batch`: pictures of a list of volumes with one GPU device. A
//! thread reads and prepares the next volume while the current one renders;
//! a volume that fails is reported and the batch goes on; outputs that
//! exist are skipped (a rerun resumes) unless `--force`; `--shard K/N`
//! takes every N-th entry from the K-th (K counting from 0); `--report`
//! appends one JSON line per volume; `--index` writes a contact sheet
//! (`contact_sheet`). A line may name its own scan (a third, tab-separated
//! field), read as `render --scene` reads it, for `--normals scene` and
//! `--place scene`.

pub use super::batch_list::{default_output_name, parse_list, take_shard, Entry};
use super::contact_sheet::{self, SheetEntry};
use super::session::Session;
use super::{render_picture, PictureOptions};
use crate::cli::BatchArgs;
use crate::info::{json_string, volume_json};
use crate::progress_bars::Under;
use crate::scene::{load_scene_with_progress, InputOptions, Scene};
use anyhow::{anyhow, bail, Context, Result};
use std::io::{Read, Write};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// What happened to one volume.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Status {
    Ok,
    Skipped,
    Failed(String),
}

/// One object of a volume rendered, as the report gives it.
#[derive(Clone, Debug, PartialEq)]
pub struct Measured {
    pub label: u16,
    pub name: String,
    pub voxels: u64,
    /// Its volume in mL.
    pub ml: f64,
}

/// What a volume rendered gives its report line: its objects, and the
/// warnings of its files (each naming its file).
#[derive(Clone, Debug, PartialEq)]
pub struct Rendered {
    pub labels: Vec<Measured>,
    pub warnings: Vec<String>,
}

/// The objects present in `scene` (label order), with their volumes.
pub fn measured(scene: &Scene) -> Vec<Measured> {
    let voxel_ml = crate::info::voxel_ml(scene.labels.spacing);
    scene
        .objects
        .objects
        .iter()
        .skip(1)
        .filter(|o| o.voxels > 0)
        .map(|o| Measured { label: o.label, name: o.name.clone(), voxels: o.voxels, ml: o.voxels as f64 * voxel_ml })
        .collect()
}

/// A report line: `{"input": ..., "scene": null, "outputs": [...],
/// "status": "ok", "seconds": 0.41, "error": null, "labels": [...],
/// "warnings": [...]}`, the scene the line's scan (`null` if none), the
/// labels and warnings those of a volume rendered (`null` where it was
/// skipped or failed).
pub fn report_line(
    entry: &Entry,
    outputs: &[PathBuf],
    status: &Status,
    seconds: f64,
    rendered: Option<&Rendered>,
) -> String {
    let (status, error) = match status {
        Status::Ok => ("ok", "null".to_string()),
        Status::Skipped => ("skipped", "null".to_string()),
        Status::Failed(e) => ("failed", json_string(e)),
    };
    let outputs: Vec<String> = outputs.iter().map(|o| json_string(&o.display().to_string())).collect();
    let list = |rows: Vec<String>| format!("[{}]", rows.join(","));
    let labels = rendered.map_or("null".to_string(), |r| {
        list(
            r.labels
                .iter()
                .map(|m| format!("{{{}}}", volume_json(m.label as usize, Some(&m.name), m.voxels, m.ml)))
                .collect(),
        )
    });
    let warnings = rendered.map_or("null".to_string(), |r| list(r.warnings.iter().map(|w| json_string(w)).collect()));
    let scene = entry.scene.as_ref().map_or("null".to_string(), |s| json_string(&s.display().to_string()));
    format!(
        "{{\"input\":{},\"scene\":{scene},\"outputs\":[{}],\"status\":\"{status}\",\"seconds\":{seconds:.3},\"error\":{error},\"labels\":{labels},\"warnings\":{warnings}}}",
        json_string(&entry.input.display().to_string()),
        outputs.join(",")
    )
}

/// What the loading thread hands over.
enum Loaded {
    Skip(Entry),
    Scene(Entry, Result<Box<Scene>>, f64),
}

fn panic_message(p: Box<dyn std::any::Any + Send>) -> String {
    p.downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| p.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "unknown panic".into())
}

/// The options that read the scan, where every line must name one (up
/// front: else each volume of the list would fail alike).
fn check_scans(opts: &InputOptions, entries: &[Entry]) -> Result<()> {
    let needs = if opts.surface.place == crate::surface::Placement::Scene {
        "--place scene"
    } else if opts.normals == crate::normals::NormalMethod::Scene && opts.threshold.is_none() {
        "--normals scene"
    } else {
        return Ok(());
    };
    match entries.iter().find(|e| e.scene.is_none()) {
        Some(e) => bail!(
            "list line {}: {needs} needs each volume's scan, after a second tab: {}<TAB>[OUTPUT]<TAB>SCAN",
            e.line,
            e.input.display()
        ),
        None => Ok(()),
    }
}

/// Reads and prepares one volume; its warnings go above the batch's bar.
fn load_one(opts: &InputOptions, entry: &Entry, bar: &indicatif::ProgressBar) -> Result<Box<Scene>> {
    let opts = InputOptions { input: entry.input.clone(), scene: entry.scene.clone(), ..opts.clone() };
    match std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        load_scene_with_progress(&opts, |_, _| {}, &Under(bar.clone()))
    })) {
        Ok(r) => r.map(Box::new),
        Err(p) => Err(anyhow!("{}: the reader failed: {}", entry.input.display(), panic_message(p))),
    }
}

/// Runs the batch; returns how many volumes failed.
pub fn run(args: &BatchArgs) -> Result<usize> {
    let opts = args.input.options();
    if opts.scene.is_some() {
        bail!(
            "batch: --scene would name one scan for every volume; give each line its own after a second tab: \
             INPUT<TAB>[OUTPUT]<TAB>SCAN"
        );
    }
    let list_path = &args.input.input;
    let text = if list_path.as_os_str() == "-" {
        let mut s = String::new();
        std::io::stdin().read_to_string(&mut s).context("cannot read the list from standard input")?;
        s
    } else {
        std::fs::read_to_string(list_path).with_context(|| format!("{}: cannot read the list", list_path.display()))?
    };
    let entries = take_shard(parse_list(&text)?, args.shard);
    check_scans(&opts, &entries)?;
    if let Some(index) = &args.index {
        contact_sheet::check_target(index)?;
    }
    std::fs::create_dir_all(&args.out_dir)
        .with_context(|| format!("{}: cannot make the output directory", args.out_dir.display()))?;
    let mut report = match &args.report {
        Some(p) => Some(
            std::fs::OpenOptions::new()
                .create(true)
                .append(true)
                .open(p)
                .with_context(|| format!("{}: cannot open the report", p.display()))?,
        ),
        None => None,
    };
    let picture = crate::cli::picture_options(&args.view, &args.picture, &args.montage)?;
    let mut session = Session::new(args.device.cpu, args.device.gpu, true)?;
    // Pictures only: no id image, unless the outlines or the legend are
    // drawn from it.
    session.set_ids(picture.marks.need_ids());
    let n = entries.len();
    // Done / total with an ETA on a terminal; the per-volume lines go above
    // it there, and alone elsewhere.
    let bar =
        if args.quiet { indicatif::ProgressBar::hidden() } else { crate::progress_bars::bar(n as u64, "rendering") };
    let say = |line: String| if bar.is_hidden() { eprintln!("{line}") } else { bar.println(line) };
    let started = Instant::now();
    let (mut done, mut skipped, mut failed) = (0usize, 0usize, 0usize);
    let out_dir = args.out_dir.clone();
    let force = args.force;
    let mut sheet = Vec::new();
    std::thread::scope(|scope| -> Result<()> {
        // The loader runs one volume ahead: a rendezvous channel, so at most
        // the volume rendering and the next one are in memory.
        let (tx, rx) = std::sync::mpsc::sync_channel::<Loaded>(0);
        let opts = &opts;
        let out_dir = &out_dir;
        let loader_bar = bar.clone();
        scope.spawn(move || {
            for e in entries {
                let msg = if !force && out_dir.join(&e.output).exists() {
                    Loaded::Skip(e)
                } else {
                    let start = Instant::now();
                    let scene = load_one(opts, &e, &loader_bar);
                    Loaded::Scene(e, scene, start.elapsed().as_secs_f64())
                };
                if tx.send(msg).is_err() {
                    break;
                }
            }
        });
        for (k, msg) in rx.into_iter().enumerate() {
            let (entry, status, outputs, seconds, rendered) = match msg {
                Loaded::Skip(e) => {
                    let out = out_dir.join(&e.output);
                    (e, Status::Skipped, vec![out], 0.0, None)
                }
                Loaded::Scene(e, scene, load_s) => {
                    let start = Instant::now();
                    let out = out_dir.join(&e.output);
                    let result = scene.and_then(|scene| {
                        render_one(&mut session, &scene, &picture, &out)?;
                        Ok(Rendered { labels: measured(&scene), warnings: scene.warnings.clone() })
                    });
                    let seconds = load_s + start.elapsed().as_secs_f64();
                    match result {
                        Ok(rendered) => (e, Status::Ok, vec![out], seconds, Some(rendered)),
                        Err(err) => (e, Status::Failed(format!("{err:#}")), vec![], seconds, None),
                    }
                }
            };
            match &status {
                Status::Ok => {
                    done += 1;
                    if !args.quiet {
                        say(format!(
                            "[{}/{n}] ok {} -> {} ({seconds:.2} s)",
                            k + 1,
                            entry.input.display(),
                            outputs[0].display()
                        ));
                    }
                }
                Status::Skipped => {
                    skipped += 1;
                    if !args.quiet {
                        say(format!(
                            "[{}/{n}] skipped {} ({} exists)",
                            k + 1,
                            entry.input.display(),
                            outputs[0].display()
                        ));
                    }
                }
                Status::Failed(err) => {
                    failed += 1;
                    say(format!("[{}/{n}] FAILED {} (list line {}): {err}", k + 1, entry.input.display(), entry.line));
                }
            }
            bar.inc(1);
            if let Some(f) = &mut report {
                let line = report_line(&entry, &outputs, &status, seconds, rendered.as_ref()) + "\n";
                // One write per line, so shards appending to one file do not
                // interleave within a line.
                f.write_all(line.as_bytes()).context("cannot write the report")?;
            }
            if args.index.is_some() {
                let picture = outputs.first().cloned();
                let warnings = rendered.map(|r| r.warnings).unwrap_or_default();
                let (input, scene, line) = (entry.input, entry.scene, entry.line);
                sheet.push(SheetEntry { input, scene, line, picture, status, warnings });
            }
        }
        Ok(())
    })?;
    bar.finish_and_clear();
    if let Some(index) = &args.index {
        let shard = args.shard.map_or(String::new(), |s| format!(", shard {}/{}", s.index, s.count));
        let title = format!("surfcast batch: {}{shard}", list_path.display());
        let words: Vec<String> = std::env::args().skip(1).map(|a| crate::cli::shell_quote(&a)).collect();
        let command = format!("surfcast {}", words.join(" "));
        contact_sheet::write(index, &title, &command, &sheet)?;
        eprintln!("batch: wrote {}", index.display());
    }
    let secs = started.elapsed().as_secs_f64();
    eprintln!(
        "batch: {done} rendered, {skipped} skipped, {failed} failed in {secs:.1} s ({:.1} images/minute) on {}",
        done as f64 * 60.0 / secs.max(1e-9),
        session.device()
    );
    Ok(failed)
}

fn render_one(session: &mut Session, scene: &Scene, picture: &PictureOptions, out: &Path) -> Result<()> {
    let run = || -> Result<()> {
        picture.params.cuts.check(scene.dims(), scene.spacing)?;
        session.load(scene)?;
        let (pic, _) = render_picture(session, scene, picture, |_, _| {})?;
        if let Some(dir) = out.parent() {
            std::fs::create_dir_all(dir).with_context(|| format!("{}: cannot make the directory", dir.display()))?;
        }
        pic.write_png(out)
    };
    match std::panic::catch_unwind(std::panic::AssertUnwindSafe(run)) {
        Ok(r) => r,
        Err(p) => Err(anyhow!("rendering failed: {}", panic_message(p))),
    }
}
