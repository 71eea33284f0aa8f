//! `batch --index FILE.html`: one HTML page of a batch's pictures, a
//! contact sheet to look down for quality control (as FSL's `slicesdir`
//! writes one): each volume's picture, rendered or found there already,
//! with its input and list line; each failure with its error. The page
//! names the pictures by paths relative to its own folder, so the folder
//! of pictures and page may be moved or served as it is.

use super::batch::Status;
use anyhow::{bail, Result};
use std::path::{Component, Path, PathBuf};

/// One volume on the sheet.
#[derive(Clone, Debug, PartialEq)]
pub struct SheetEntry {
    pub input: PathBuf,
    /// The scan its line names, if any.
    pub scene: Option<PathBuf>,
    pub line: usize,
    /// The picture (ok or skipped), as batch wrote or found it.
    pub picture: Option<PathBuf>,
    pub status: Status,
    /// The warnings of a volume rendered now, each naming its file.
    pub warnings: Vec<String>,
}

/// Checks, before the batch runs, that `path` can take the page: named
/// `.html` or `.htm`, in a folder that exists.
pub fn check_target(path: &Path) -> Result<()> {
    let ext = path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
    if !matches!(ext.as_deref(), Some("html" | "htm")) {
        bail!("{}: --index writes an HTML page: name it .html", path.display());
    }
    if path.is_dir() {
        bail!("{}: is a folder: give a file name in it, such as index.html", path.display());
    }
    crate::io::png::check_folder(path)
}

/// The page for `entries` (in list order), titled by `title`, saying the
/// `command` that made it; its pictures named from `page_dir`.
pub fn page(title: &str, command: &str, entries: &[SheetEntry], page_dir: &Path) -> String {
    let count = |f: fn(&Status) -> bool| entries.iter().filter(|e| f(&e.status)).count();
    let (ok, skipped) = (count(|s| *s == Status::Ok), count(|s| *s == Status::Skipped));
    let failed = count(|s| matches!(s, Status::Failed(_)));
    let mut html = format!(
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>{title}</title>\n<style>\n\
         body {{ font-family: sans-serif; background: #202020; color: #e0e0e0; margin: 1em; }}\n\
         .sheet {{ display: flex; flex-wrap: wrap; gap: 12px; }}\n\
         figure {{ margin: 0; width: 260px; }}\n\
         figure img {{ max-width: 256px; max-height: 256px; display: block; }}\n\
         figcaption {{ font-size: 12px; overflow-wrap: anywhere; }}\n\
         .failed {{ color: #ff8080; }}\n\
         .warning {{ color: #ffd080; }}\n\
         </style>\n</head>\n<body>\n<h1>{title}</h1>\n<p><code>{command}</code></p>\n\
         <p>{} volumes: {ok} rendered, {skipped} found rendered already, {failed} failed.</p>\n<div class=\"sheet\">\n",
        entries.len(),
        title = escape(title),
        command = escape(command),
    );
    for e in entries {
        let mut caption = format!("{} (line {})", escape(&e.input.display().to_string()), e.line);
        if let Some(scene) = &e.scene {
            caption += &format!("<br>scan: {}", escape(&scene.display().to_string()));
        }
        for w in &e.warnings {
            caption += &format!("<br><span class=\"warning\">warning: {}</span>", escape(w));
        }
        match (&e.status, &e.picture) {
            (Status::Failed(err), _) => {
                html += &format!(
                    "<figure class=\"failed\"><figcaption>{caption}<br>FAILED: {}</figcaption></figure>\n",
                    escape(err)
                )
            }
            (_, Some(picture)) => {
                let src = url_path(&relative_to(picture, page_dir));
                html += &format!(
                    "<figure><a href=\"{src}\"><img src=\"{src}\" loading=\"lazy\" alt=\"{}\"></a><figcaption>{caption}</figcaption></figure>\n",
                    escape(&e.input.display().to_string())
                );
            }
            (_, None) => html += &format!("<figure><figcaption>{caption}</figcaption></figure>\n"),
        }
    }
    html += "</div>\n</body>\n</html>\n";
    html
}

/// `s` with HTML's special characters written as references.
pub fn escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            c => out.push(c),
        }
    }
    out
}

/// `path` as a URL path: each segment's bytes other than RFC 3986's
/// unreserved ones percent-encoded, segments joined by `/`.
pub fn url_path(path: &Path) -> String {
    let segments: Vec<String> = path
        .components()
        .map(|c| match c {
            Component::ParentDir => "..".to_string(),
            Component::CurDir => ".".to_string(),
            c => c
                .as_os_str()
                .to_string_lossy()
                .bytes()
                .map(|b| match b {
                    b'A'..=b'Z' | b'a'..=b'z' | b'0'..=b'9' | b'-' | b'.' | b'_' | b'~' => (b as char).to_string(),
                    b => format!("%{b:02X}"),
                })
                .collect(),
        })
        .collect();
    segments.join("/")
}

/// `path` relative to the folder `dir` (both made absolute against the
/// working directory): `..` for each of `dir`'s own segments past the
/// common ones.
pub fn relative_to(path: &Path, dir: &Path) -> PathBuf {
    let absolute = |p: &Path| {
        let p = if p.as_os_str().is_empty() { Path::new(".") } else { p };
        let p = std::path::absolute(p).unwrap_or_else(|_| p.to_path_buf());
        // Lexically: `a/./b` and `a/c/../b` are `a/b`.
        let mut out = PathBuf::new();
        for c in p.components() {
            match c {
                Component::CurDir => {}
                Component::ParentDir => {
                    out.pop();
                }
                c => out.push(c),
            }
        }
        out
    };
    let (path, dir) = (absolute(path), absolute(dir));
    let (p, d): (Vec<_>, Vec<_>) = (path.components().collect(), dir.components().collect());
    let common = p.iter().zip(&d).take_while(|(a, b)| a == b).count();
    let mut out = PathBuf::new();
    for _ in common..d.len() {
        out.push("..");
    }
    for c in &p[common..] {
        out.push(c);
    }
    out
}

/// Writes the page (a temporary file renamed onto `path`).
pub fn write(path: &Path, title: &str, command: &str, entries: &[SheetEntry]) -> Result<()> {
    let html = page(title, command, entries, crate::io::png::folder_of(path));
    crate::io::png::atomic_write(path, |f| {
        use std::io::Write;
        f.write_all(html.as_bytes()).map_err(Into::into)
    })
}
