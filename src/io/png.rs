//! PNG output, written to a temporary file beside the target and renamed,
//! so an interrupted or failed write never leaves a half-written image.

use anyhow::{anyhow, bail, Context, Result};
use std::path::Path;

/// The extension of `path` where it has one that is not `.png` (any case):
/// a name that would mislead, holding PNG data.
pub fn foreign_extension(path: &Path) -> Option<String> {
    path.extension().filter(|e| !e.eq_ignore_ascii_case("png")).map(|e| e.to_string_lossy().into_owned())
}

/// Checks, before any work is done, that `path` can take a PNG: named
/// `.png` (any case) where it has an extension at all (a `.jpg` holding PNG
/// data would mislead every program that opens it), not a folder, and in a
/// folder that exists.
pub fn check_target(path: &Path) -> Result<()> {
    let bad = |why: String| Err(anyhow!("{}: {why}", path.display()));
    if let Some(ext) = foreign_extension(path) {
        return bad(format!("surfcast writes PNG images: name the file .png, not .{ext}"));
    }
    if path.is_dir() {
        return bad("is a folder: give a file name in it, such as render.png".into());
    }
    check_folder(path)
}

/// The folder a file `path` is written in: its parent, or `.` for a bare
/// name.
pub fn folder_of(path: &Path) -> &Path {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    }
}

/// Checks that the folder `path` is to be written in exists (before any
/// work is done, as the temporary file would name only itself).
pub fn check_folder(path: &Path) -> Result<()> {
    let dir = folder_of(path);
    if !dir.is_dir() {
        bail!("{}: the folder {} does not exist", path.display(), dir.display());
    }
    Ok(())
}

/// [`check_target`] for a picture and its id image, which must be two
/// files: the second would overwrite the first.
pub fn check_targets(picture: &Path, ids: Option<&Path>) -> Result<()> {
    check_target(picture)?;
    if let Some(ids) = ids {
        check_target(ids)?;
        let same = |a: &Path, b: &Path| match (std::path::absolute(a), std::path::absolute(b)) {
            (Ok(a), Ok(b)) => a == b,
            _ => a == b,
        };
        if same(picture, ids) {
            bail!("{}: the picture and the id image (--ids) would be one file", ids.display());
        }
    }
    Ok(())
}

/// Writes an 8-bit RGBA image.
pub fn write_rgba(path: &Path, width: u32, height: u32, rgba: &[u8]) -> Result<()> {
    let img = image::RgbaImage::from_raw(width, height, rgba.to_vec()).context("image buffer size mismatch")?;
    atomic_write(path, |f| img.write_to(f, image::ImageFormat::Png).map_err(Into::into))
}

/// Writes a 16-bit greyscale image (the label id image).
pub fn write_gray16(path: &Path, width: u32, height: u32, values: &[u16]) -> Result<()> {
    let img = image::ImageBuffer::<image::Luma<u16>, Vec<u16>>::from_raw(width, height, values.to_vec())
        .context("image buffer size mismatch")?;
    atomic_write(path, |f| img.write_to(f, image::ImageFormat::Png).map_err(Into::into))
}

/// Writes any file the same way: `write` fills a temporary file beside
/// `path`, which is then renamed onto it. A link is followed (the file it
/// names is replaced, the link kept), and a device or a pipe (`-o
/// /dev/stdout`, a FIFO) is written in place: a file renamed onto it
/// would replace it, as root even `/dev/null`.
pub fn atomic_write(
    path: &Path,
    write: impl FnOnce(&mut std::io::BufWriter<&std::fs::File>) -> Result<()>,
) -> Result<()> {
    let run = || -> Result<()> {
        let linked = if path.is_symlink() { std::fs::canonicalize(path).ok() } else { None };
        let path = linked.as_deref().unwrap_or(path);
        // Fills `file` through a buffer, flushed.
        let fill = |file: &std::fs::File| -> Result<()> {
            let mut w = std::io::BufWriter::new(file);
            write(&mut w)?;
            use std::io::Write;
            w.flush().context("cannot write")
        };
        if std::fs::metadata(path).is_ok_and(|m| !m.is_file() && !m.is_dir()) {
            return fill(&std::fs::OpenOptions::new().write(true).open(path).context("cannot open it to write")?);
        }
        let dir = folder_of(path);
        let mut builder = tempfile::Builder::new();
        builder.prefix(".surfcast-").suffix(".tmp");
        // Like any new file, readable by others as the umask allows (tempfile
        // makes its files 0600).
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            builder.permissions(std::fs::Permissions::from_mode(0o666));
        }
        let tmp = builder.tempfile_in(dir).with_context(|| format!("cannot create a file in {}", dir.display()))?;
        fill(tmp.as_file())?;
        tmp.persist(path).map_err(|e| e.error).context("cannot rename the finished image into place")?;
        Ok(())
    };
    run().with_context(|| format!("{}", path.display()))
}
