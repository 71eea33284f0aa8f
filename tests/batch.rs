//! `surfcast batch`: the list, shards, failures that do not stop the batch,
//! resuming, and the JSON report, on small volumes the tests write.

mod common;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use surfcast::cli::Shard;
use surfcast::figures::batch::{
    default_output_name, parse_list, report_line, take_shard, Entry, Measured, Rendered, Status,
};
use surfcast::io::scn;
use surfcast::volume::{Dims, Samples, Volume};

fn surfcast(args: &[&str], stdin: Option<&str>) -> (i32, String) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_surfcast"))
        .args(args)
        .stdin(if stdin.is_some() { Stdio::piped() } else { Stdio::null() })
        .stderr(Stdio::piped())
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    if let Some(text) = stdin {
        use std::io::Write;
        child.stdin.take().unwrap().write_all(text.as_bytes()).unwrap();
    }
    let out = child.wait_with_output().unwrap();
    (out.status.code().unwrap_or(-1), String::from_utf8_lossy(&out.stderr).into())
}

/// A box of label 1 whose size depends on `k`, so every volume differs.
fn write_volume(dir: &Path, name: &str, k: usize) -> PathBuf {
    let d = Dims::new(20, 18, 16);
    let mut labels = vec![0u8; d.len()];
    for z in 3..13 {
        for y in 3..(8 + k % 8) {
            for x in 4..(9 + k % 10) {
                labels[d.index(x, y, z)] = 1 + (x > 10) as u8;
            }
        }
    }
    let path = dir.join(name);
    scn::write(std::fs::File::create(&path).unwrap(), &Volume::new(d, [1.0, 1.0, 1.5], Samples::U8(labels))).unwrap();
    path
}

fn report(path: &Path) -> Vec<serde_json::Value> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("not JSON: {l}: {e}")))
        .collect()
}

#[test]
fn list_lines_and_output_names() {
    let dir = tempfile::tempdir().unwrap();
    let spaced = dir.path().join("with space.scn");
    std::fs::write(&spaced, b"x").unwrap();
    let text = format!(
        "# comment\n\na/b/scan1.nii.gz\nscan2.seg.nrrd custom\nscan3.mgz\tsub/named.png\n{}\n",
        spaced.display()
    );
    let e = parse_list(&text).unwrap();
    let got: Vec<(usize, String, String)> =
        e.iter().map(|e| (e.line, e.input.display().to_string(), e.output.display().to_string())).collect();
    assert_eq!(
        got,
        vec![
            (3, "a/b/scan1.nii.gz".into(), "scan1.png".into()),
            (4, "scan2.seg.nrrd".into(), "custom.png".into()),
            (5, "scan3.mgz".into(), "sub/named.png".into()),
            (6, spaced.display().to_string(), "with space.png".into()),
        ]
    );
    assert_eq!(default_output_name(Path::new("x/T1.nii")), PathBuf::from("T1.png"));
    // Either file of a .hdr/.img pair.
    assert_eq!(default_output_name(Path::new("x/T1.hdr")), PathBuf::from("T1.png"));
    assert_eq!(default_output_name(Path::new("x/atlas.IMG.gz")), PathBuf::from("atlas.png"));
    // One file of a DICOM series: the series' folder names it.
    assert_eq!(default_output_name(Path::new("x/ct_series/IM0001.dcm")), PathBuf::from("ct_series.png"));
    let tmp = tempfile::tempdir().unwrap();
    let folder = tmp.path().join("t1_series");
    std::fs::create_dir(&folder).unwrap();
    let mut magic = vec![0u8; 128];
    magic.extend(b"DICM");
    std::fs::write(folder.join("IM0001"), &magic).unwrap();
    std::fs::write(folder.join("notes"), b"not DICOM").unwrap();
    assert_eq!(default_output_name(&folder.join("IM0001")), PathBuf::from("t1_series.png"));
    assert_eq!(default_output_name(&folder.join("notes")), PathBuf::from("notes.png"));
    // Two lines writing one output is an error up front, naming both.
    let err = parse_list("a/s.nii\nb/s.nii.gz\n").unwrap_err().to_string();
    assert!(err.contains("line 2") && err.contains("line 1"), "{err}");
    assert!(parse_list("a.nii ../escape.png\n").is_err(), "outputs stay in --out-dir");
    let err = parse_list("a.nii\t./\n").unwrap_err().to_string();
    assert!(err.contains("names no file"), "{err}");
    let err = parse_list("a.nii\t./sub/x\nb.nii sub/x.png\n").unwrap_err().to_string();
    assert!(err.contains("line 2") && err.contains("also the output of line 1"), "{err}");
    // A third field after a tab: the line's scan; an empty output field
    // keeps the default name.
    let e = parse_list("masks/a.nii.gz\t\tscans/a ct.nii.gz\nb.nii\tb-out\tb_ct.nii\r\nc.nii\t\t\n").unwrap();
    let got: Vec<(String, Option<String>)> =
        e.iter().map(|e| (e.output.display().to_string(), e.scene.as_ref().map(|s| s.display().to_string()))).collect();
    assert_eq!(
        got,
        [
            ("a.png".into(), Some("scans/a ct.nii.gz".into())),
            ("b-out.png".into(), Some("b_ct.nii".into())),
            ("c.png".into(), None)
        ]
    );
    let err = parse_list("a.nii\tout\tct.nii\textra\n").unwrap_err().to_string();
    assert!(err.contains("line 1") && err.contains("4 tab-separated fields"), "{err}");
    let err = parse_list("x.nii\n\tout\tct.nii\n").unwrap_err().to_string();
    assert!(err.contains("line 2") && err.contains("no input"), "{err}");
}

/// Runs `surfcast` with these words, expecting success; its standard error.
fn surfcast_ok(args: &[&str]) -> String {
    let (code, err) = surfcast(args, None);
    assert_eq!(code, 0, "{args:?}: {err}");
    err
}

#[test]
fn batch_reads_each_lines_scan_as_render_reads_scene() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // A mask made by thresholding its scan, and one drawn by hand (every
    // third voxel of the ball), which the scan does not separate.
    let (mask, scan) = common::write_scan_and_its_mask(d, |_, v| (v >= 1000) as u8);
    let hand = d.join("hand");
    std::fs::create_dir(&hand).unwrap();
    let (hand_mask, hand_scan) = common::write_scan_and_its_mask(&hand, |i, v| (v >= 1000 && i % 3 == 0) as u8);
    let (mask, scan, hand_mask, hand_scan) =
        (mask.display().to_string(), scan.display().to_string(), hand_mask.display(), hand_scan.display());
    let list = d.join("list.txt");
    let rep = d.join("report.jsonl").display().to_string();
    std::fs::write(&list, format!("{mask}\t\t{scan}\n{hand_mask}\thand\t{hand_scan}\n")).unwrap();
    let out = d.join("out");
    let list = list.display().to_string();
    let picture = ["--size", "48", "--tilt", "20", "--spin", "35", "--cpu", "-q"];
    let page = d.join("index.html").display().to_string();
    let batch = |extra: &[&str]| -> String {
        let mut a =
            vec!["batch", &list, "--out-dir", out.to_str().unwrap(), "--force", "--report", &rep, "--index", &page];
        a.extend_from_slice(&picture);
        a.extend_from_slice(extra);
        surfcast_ok(&a)
    };
    let render = |name: &str, extra: &[&str]| -> image::RgbaImage {
        let png = d.join(name).display().to_string();
        let mut a = vec!["render", &mask, "-o", &png];
        a.extend_from_slice(&picture);
        a.extend_from_slice(extra);
        surfcast_ok(&a);
        image::open(&png).unwrap().to_rgba8()
    };
    let img = |p: PathBuf| image::open(p).unwrap().to_rgba8();
    // Each line's scan places its surfaces, as render --scene does...
    let err = batch(&["--place", "scene"]);
    // ...and the hand-drawn mask, which it does not separate, is warned of.
    assert!(err.contains("warning") && err.contains("hand"), "{err}");
    let placed = render("placed.png", &["--scene", &scan, "--place", "scene"]);
    assert_eq!(img(out.join("mask.png")), placed, "batch --place scene draws what render does");
    assert_ne!(placed, render("filtered.png", &[]), "the scan moved the surface");
    let r = report(Path::new(&rep));
    assert_eq!(r.len(), 2);
    assert_eq!((r[0]["scene"].as_str(), r[0]["status"].as_str()), (Some(scan.as_str()), Some("ok")));
    assert_eq!(r[1]["scene"].as_str(), Some(hand_scan.to_string().as_str()));
    // The warning goes in the report and on the contact sheet, with its
    // line; the mask that follows its scan has none.
    assert_eq!(r[0]["warnings"], serde_json::json!([]), "{}", r[0]);
    let warned = r[1]["warnings"].as_array().unwrap();
    assert!(warned.len() == 1 && warned[0].as_str().unwrap().contains("--place scene: only"), "{}", r[1]);
    let html = std::fs::read_to_string(&page).unwrap();
    let hand_caption = html.split("<figure").find(|f| f.contains("(line 2)")).unwrap();
    assert!(hand_caption.contains("warning: ") && hand_caption.contains("--place scene: only"), "{hand_caption}");
    assert!(hand_caption.contains(&format!("scan: {hand_scan}")), "the scan is named: {hand_caption}");
    assert!(!html.split("<figure").find(|f| f.contains("(line 1)")).unwrap().contains("warning"));
    // The scan's gradient for the normals.
    batch(&["--normals", "scene"]);
    assert_eq!(img(out.join("mask.png")), render("normals.png", &["--scene", &scan, "--normals", "scene"]));
    // A line without its scan, when the options need one: an error before
    // anything is rendered, naming the line.
    std::fs::remove_dir_all(&out).unwrap();
    std::fs::write(&list, format!("{mask}\t\t{scan}\n{hand_mask}\thand\n")).unwrap();
    for needs in [&["--place", "scene"][..], &["--normals", "scene"]] {
        let mut a = vec!["batch", &list, "--out-dir", out.to_str().unwrap()];
        a.extend_from_slice(&picture);
        a.extend_from_slice(needs);
        let (code, err) = surfcast(&a, None);
        assert_ne!(code, 0);
        assert!(err.contains("list line 2") && err.contains(needs.join(" ").as_str()) && err.contains("SCAN"), "{err}");
        assert!(!out.join("mask.png").exists(), "nothing is rendered");
    }
    // On a terminal, each warning goes above the bar of volumes, which is
    // cleared first and drawn again below it (else a redrawn bar would
    // clear the warning): a terminal from util-linux's `script`, where
    // there is one.
    std::fs::write(&list, format!("{hand_mask}\ta\t{hand_scan}\n{hand_mask}\tb\t{hand_scan}\n")).unwrap();
    let words =
        [env!("CARGO_BIN_EXE_surfcast"), "batch", &list, "--out-dir", out.to_str().unwrap(), "--place", "scene"];
    let line: Vec<String> = words.iter().chain(&picture[..picture.len() - 1]).map(|a| format!("'{a}'")).collect();
    match Command::new("script").args(["-q", "-e", "-c", &line.join(" "), "/dev/null"]).env("TERM", "xterm").output() {
        Err(_) => eprintln!("skipping the terminal: util-linux's script is not installed"),
        Ok(o) => {
            let shown = String::from_utf8_lossy(&o.stdout);
            assert!(o.status.success(), "{shown}");
            assert!(shown.contains("rendering ["), "a bar: {shown:?}");
            let at: Vec<usize> = shown.match_indices("surfcast: warning: ").map(|(i, _)| i).collect();
            assert_eq!(at.len(), 2, "{shown:?}");
            for i in at {
                assert!(shown[..i].ends_with("\x1b[2K") || shown[..i].ends_with('\n'), "{:?}", &shown[..i + 20]);
            }
        }
    }
    std::fs::remove_dir_all(&out).unwrap();
    // One --scene for every volume is refused, pointing to the lines.
    let (code, err) = surfcast(&["batch", &list, "--out-dir", out.to_str().unwrap(), "--scene", &scan], None);
    assert_ne!(code, 0);
    assert!(err.contains("second tab"), "{err}");
}

#[test]
fn shards_partition_the_list() {
    let text: String = (0..23).map(|i| format!("v{i}.nii\n")).collect();
    let all = parse_list(&text).unwrap();
    for n in [1usize, 2, 3, 7, 30] {
        let mut seen = Vec::new();
        for k in 0..n {
            let part = take_shard(all.clone(), Some(Shard { index: k, count: n }));
            // Every N-th from the K-th (K from 0).
            assert!(part.iter().all(|e| (e.line - 1) % n == k), "shard {k}/{n}");
            seen.extend(part);
        }
        seen.sort_by_key(|e| e.line);
        assert_eq!(seen, all, "shards of {n} cover the list once");
    }
    assert!("2/2".parse::<Shard>().is_err(), "K counts from 0");
    assert!("0/0".parse::<Shard>().is_err());
    assert_eq!("1/4".parse::<Shard>(), Ok(Shard { index: 1, count: 4 }));
}

#[test]
fn report_lines_are_json() {
    let entry = |input: &str, scene: Option<&str>| Entry {
        line: 1,
        input: input.into(),
        output: "a.png".into(),
        scene: scene.map(PathBuf::from),
    };
    let line = report_line(
        &entry("dir/a \"quoted\"\\name.nii", None),
        &[PathBuf::from("out/a.png")],
        &Status::Failed("bad\nheader\t\u{1}".into()),
        1.5,
        None,
    );
    let v: serde_json::Value = serde_json::from_str(&line).unwrap();
    assert_eq!(v["input"], "dir/a \"quoted\"\\name.nii");
    assert!(v["scene"].is_null(), "{line}");
    assert_eq!(v["outputs"][0], "out/a.png");
    assert_eq!(v["status"], "failed");
    assert_eq!(v["error"], "bad\nheader\t\u{1}");
    assert_eq!(v["seconds"], 1.5);
    assert!(v["labels"].is_null() && v["warnings"].is_null(), "a failed volume has no labels: {line}");
    let liver = Measured { label: 5, name: "liver \"L\"".into(), voxels: 1200, ml: 1.8 };
    let rendered = Rendered { labels: vec![liver], warnings: vec!["a.nii: odd \"x\"".into()] };
    let line = report_line(&entry("a", Some("ct \"1\".nii")), &[], &Status::Ok, 0.0, Some(&rendered));
    let v: serde_json::Value = serde_json::from_str(&line).unwrap();
    assert_eq!(v["scene"], "ct \"1\".nii");
    assert!(v["error"].is_null());
    assert_eq!(v["labels"], serde_json::json!([{"label": 5, "name": "liver \"L\"", "voxels": 1200, "volume_ml": 1.8}]));
    assert_eq!(v["warnings"], serde_json::json!(["a.nii: odd \"x\""]));
}

#[test]
fn batch_renders_reports_failures_goes_on_and_resumes() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let good: Vec<PathBuf> = (0..3).map(|k| write_volume(d, &format!("good{k}.scn"), k)).collect();
    let broken = d.join("broken.scn");
    std::fs::write(&broken, b"not an SCN file at all").unwrap();
    let missing = d.join("missing.nii.gz");
    let list = d.join("list.txt");
    let lines = [
        good[0].display().to_string(),
        format!("{}\tbroken-out", broken.display()),
        good[1].display().to_string(),
        missing.display().to_string(),
        format!("{}   third", good[2].display()),
    ];
    std::fs::write(&list, lines.join("\n") + "\n").unwrap();
    let out = d.join("out");
    let rep = d.join("report.jsonl");
    let args = |extra: &[&str]| -> Vec<String> {
        let mut a: Vec<String> = ["batch", list.to_str().unwrap(), "--out-dir", out.to_str().unwrap(), "--size", "40"]
            .iter()
            .map(|s| s.to_string())
            .collect();
        a.extend(["--report".into(), rep.display().to_string(), "--tilt".into(), "90".into()]);
        a.extend(extra.iter().map(|s| s.to_string()));
        a
    };
    let run = |extra: &[&str]| {
        let a = args(extra);
        surfcast(&a.iter().map(String::as_str).collect::<Vec<_>>(), None)
    };
    let (code, err) = run(&[]);
    assert_ne!(code, 0, "a failed volume makes the exit status non-zero: {err}");
    assert!(err.contains("broken.scn") && err.contains("missing.nii.gz"), "failures are named: {err}");
    let outputs = [out.join("good0.png"), out.join("good1.png"), out.join("third.png")];
    for o in &outputs {
        assert!(o.exists(), "{} was written despite the failures", o.display());
    }
    assert!(!out.join("broken-out.png").exists());
    let r = report(&rep);
    assert_eq!(r.len(), 5, "one report line per input");
    let status: Vec<&str> = r.iter().map(|v| v["status"].as_str().unwrap()).collect();
    assert_eq!(status, ["ok", "failed", "ok", "failed", "ok"]);
    for (v, line) in r.iter().zip(&lines) {
        assert!(line.starts_with(v["input"].as_str().unwrap()));
        assert!(v["seconds"].as_f64().unwrap() >= 0.0);
        assert_eq!(v["error"].is_null(), v["status"] == "ok");
    }
    assert!(r[1]["error"].as_str().unwrap().contains("broken.scn"));
    // Each volume rendered, with its objects' voxels and volumes: the box
    // of write_volume(k), 1.5 mm^3 voxels.
    for (at, k) in [(0, 0usize), (2, 1), (4, 2)] {
        let voxels = (5 + k) * (5 + k) * 10;
        let labels = r[at]["labels"].as_array().unwrap_or_else(|| panic!("{}", r[at]));
        assert_eq!(labels.len(), 1, "{}", r[at]);
        assert_eq!((labels[0]["label"].as_u64(), labels[0]["voxels"].as_u64()), (Some(1), Some(voxels as u64)));
        assert!((labels[0]["volume_ml"].as_f64().unwrap() - voxels as f64 * 1.5e-3).abs() < 1e-9, "{}", r[at]);
    }
    assert!(r[1]["labels"].is_null() && r[3]["labels"].is_null(), "failures have no labels");
    assert_eq!(r[0]["outputs"][0].as_str().unwrap(), outputs[0].to_str().unwrap());
    // Each picture is what `render` draws of that volume.
    let single = d.join("single.png");
    let (code, err) = surfcast(
        &["render", good[1].to_str().unwrap(), "--size", "40", "--tilt", "90", "-o", single.to_str().unwrap(), "-q"],
        None,
    );
    assert_eq!(code, 0, "{err}");
    let img = |p: &Path| image::open(p).unwrap().to_rgba8();
    assert_eq!(img(&outputs[1]), img(&single));
    assert_ne!(img(&outputs[0]), img(&outputs[1]), "different volumes, different pictures");

    // A rerun skips what exists (and still reports the failures).
    let stamp = |p: &Path| std::fs::metadata(p).unwrap().modified().unwrap();
    let before: Vec<_> = outputs.iter().map(|o| stamp(o)).collect();
    std::fs::remove_file(&outputs[1]).unwrap();
    let (code, _) = run(&[]);
    assert_ne!(code, 0);
    let r = report(&rep);
    assert_eq!(r.len(), 10, "the report is appended to");
    let status: Vec<&str> = r[5..].iter().map(|v| v["status"].as_str().unwrap()).collect();
    assert_eq!(status, ["skipped", "failed", "ok", "failed", "skipped"], "only the missing output is redone");
    assert!(r[5]["labels"].is_null() && r[7]["labels"].is_array(), "a skipped volume is not read");
    assert_eq!(stamp(&outputs[0]), before[0]);
    assert_eq!(stamp(&outputs[2]), before[2]);
    // --force redoes everything.
    let (_, _) = run(&["--force"]);
    let r = report(&rep);
    let status: Vec<&str> = r[10..].iter().map(|v| v["status"].as_str().unwrap()).collect();
    assert_eq!(status, ["ok", "failed", "ok", "failed", "ok"]);
}

#[test]
fn batch_shards_and_montages_from_standard_input() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let text: String = (0..5).map(|k| format!("{}\n", write_volume(d, &format!("v{k}.scn"), k).display())).collect();
    let out = d.join("out");
    for k in 0..2 {
        let shard = format!("{k}/2");
        let rep = d.join(format!("r{k}.jsonl"));
        let (code, err) = surfcast(
            &[
                "batch",
                "-",
                "--out-dir",
                out.to_str().unwrap(),
                "--shard",
                &shard,
                "--views",
                "anterior,left",
                "--size",
                "24",
                "--report",
                rep.to_str().unwrap(),
                "-q",
            ],
            Some(&text),
        );
        assert_eq!(code, 0, "{err}");
        let inputs: Vec<String> = report(&rep).iter().map(|v| v["input"].as_str().unwrap().to_string()).collect();
        let want: Vec<String> =
            (0..5).filter(|i| i % 2 == k).map(|i| d.join(format!("v{i}.scn")).display().to_string()).collect();
        assert_eq!(inputs, want, "shard {k}/2 takes every second line from line {k} (0-based)");
    }
    for k in 0..5 {
        let img = image::open(out.join(format!("v{k}.png"))).unwrap();
        assert_eq!((img.width(), img.height()), (48, 24), "a montage of two views in a row");
    }
}

/// The `src` of each `<img>` of a page, percent-decoded.
fn image_sources(html: &str) -> Vec<String> {
    html.split("<img src=\"")
        .skip(1)
        .map(|rest| {
            let src = &rest[..rest.find('"').unwrap()];
            let (mut bytes, raw) = (Vec::new(), src.as_bytes());
            let mut i = 0;
            while i < raw.len() {
                if raw[i] == b'%' {
                    bytes.push(u8::from_str_radix(&src[i + 1..i + 3], 16).unwrap());
                    i += 3;
                } else {
                    bytes.push(raw[i]);
                    i += 1;
                }
            }
            String::from_utf8(bytes).unwrap()
        })
        .collect()
}

/// `--index`: one page with each volume's picture, found from the page's
/// own folder (names with spaces and HTML's characters included), each
/// failure with its error, and on a rerun the pictures found there.
#[test]
fn batch_writes_a_contact_sheet_of_its_pictures() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let odd = write_volume(d, "a&b <c>.scn", 1);
    let plain = write_volume(d, "plain.scn", 2);
    let broken = d.join("broken.scn");
    std::fs::write(&broken, b"not an SCN file at all").unwrap();
    let list = d.join("list.txt");
    std::fs::write(&list, format!("{}\n{}\n{}\tsub/named\n", odd.display(), broken.display(), plain.display()))
        .unwrap();
    std::fs::create_dir(d.join("pages")).unwrap();
    let (out, page) = (d.join("out"), d.join("pages/index.html"));
    let run = |index: &Path| {
        let args = ["batch", list.to_str().unwrap(), "--out-dir", out.to_str().unwrap(), "--size", "40", "-q"];
        surfcast(&[&args[..], &["--index", index.to_str().unwrap()]].concat(), None)
    };
    // Checked before anything is rendered.
    let (code, err) = run(&d.join("index.txt"));
    assert!(code != 0 && err.contains("index.txt") && err.contains(".html"), "{err}");
    assert!(!out.exists(), "nothing rendered for a bad page name");
    let (code, err) = run(&page);
    assert_ne!(code, 0, "the broken volume fails: {err}");
    let html = std::fs::read_to_string(&page).unwrap();
    let sources = image_sources(&html);
    let pictures = [out.join("a&b <c>.png"), out.join("sub/named.png")];
    assert_eq!(sources.len(), 2, "one picture a rendered volume: {html}");
    for (src, picture) in sources.iter().zip(&pictures) {
        assert!(!src.starts_with('/'), "relative to the page: {src}");
        let found = d.join("pages").join(src);
        assert_eq!(std::fs::read(&found).unwrap(), std::fs::read(picture).unwrap(), "{src} is {}", picture.display());
    }
    assert!(html.contains("a&amp;b &lt;c&gt;.scn (line 1)"), "names written as text: {html}");
    assert!(!html.contains("<c>"), "no raw markup from a name: {html}");
    let failure = html.lines().find(|l| l.contains("broken.scn")).unwrap();
    assert!(failure.contains("(line 2)") && failure.contains("FAILED: ") && !failure.contains("<img"), "{failure}");
    assert!(html.contains("3 volumes: 2 rendered, 0 found rendered already, 1 failed."), "{html}");
    // A rerun renders nothing and still shows every picture.
    let (_, err) = run(&page);
    let again = std::fs::read_to_string(&page).unwrap();
    assert!(again.contains("3 volumes: 0 rendered, 2 found rendered already, 1 failed."), "{err}\n{again}");
    assert_eq!(image_sources(&again), sources);
}
