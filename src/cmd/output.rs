//! Output paths checked before any work starts, for every command: a run of minutes must not end on a
//! folder that cannot be written or a picture name the encoder refuses. A missing folder is made.

use std::path::Path;

use anyhow::{Context, bail};

/// Makes `dir` (and its parents) a folder this process can write in, or says why it cannot.
pub fn prepare_dir(option: &str, dir: &Path) -> anyhow::Result<()> {
    if dir.exists() && !dir.is_dir() {
        bail!("{option} {}: exists and is not a folder", dir.display());
    }
    std::fs::create_dir_all(dir)
        .with_context(|| format!("{option} {}: cannot create the folder", dir.display()))?;
    // Permissions alone do not say it (root, read-only mounts, /proc): try.
    let probe = dir.join(format!(".foxhunt-write-check-{}", std::process::id()));
    std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(&probe)
        .with_context(|| format!("{option} {}: cannot write in this folder", dir.display()))?;
    std::fs::remove_file(&probe).with_context(|| format!("removing {}", probe.display()))?;
    Ok(())
}

/// Checks that `path` names a file that can be written: not a folder, in a writable folder (made if
/// missing). An existing file is left as it is until the command writes it.
pub fn prepare_file(option: &str, path: &Path) -> anyhow::Result<()> {
    if path.is_dir() {
        bail!("{option} {}: is a folder; expected a file name", path.display());
    }
    let dir = path.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(Path::new("."));
    // Name the file the user typed, not only its folder.
    prepare_dir(option, dir).with_context(|| format!("{option} {}", path.display()))
}

/// [`prepare_file`] for a picture: the name must also end in `.png`, the one format figures are drawn in.
pub fn prepare_png(option: &str, path: &Path) -> anyhow::Result<()> {
    if path.is_dir() {
        bail!("{option} {}: is a folder; expected a picture file name ending in .png", path.display());
    }
    if !path.extension().is_some_and(|e| e.eq_ignore_ascii_case("png")) {
        bail!("{option} {}: expected a picture file name ending in .png", path.display());
    }
    prepare_file(option, path)
}
