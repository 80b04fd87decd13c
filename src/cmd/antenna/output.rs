//! Output files of the antenna commands, checked before any work starts: a folder, a missing folder, a
//! place this process cannot write or, for a figure, a name the PNG encoder refuses is an error naming
//! the option, instead of a drawing backend's dump after the work is done.

use std::path::Path;

use anyhow::{Context as _, bail};

/// Checks that `path` names a file this process can write: not a folder, in a folder that exists, and
/// writable (tried: permissions alone do not tell for root, read-only mounts or /proc). An existing
/// file is left as it is; a probe file this makes is removed again.
pub fn check_file(option: &str, path: &Path) -> anyhow::Result<()> {
    if path.is_dir() {
        bail!("{option} {}: is a folder; expected a file name", path.display());
    }
    let folder = path.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(Path::new("."));
    if !folder.is_dir() {
        bail!("{option} {}: folder {} does not exist", path.display(), folder.display());
    }
    let existed = path.exists();
    std::fs::OpenOptions::new()
        .write(true)
        .create(true)
        .truncate(false)
        .open(path)
        .with_context(|| format!("{option} {}: cannot write this file", path.display()))?;
    if !existed {
        std::fs::remove_file(path)
            .with_context(|| format!("{option} {}: removing the probe", path.display()))?;
    }
    Ok(())
}

/// [`check_file`] for a figure: the name must also end in `.png`, the one format the figures are drawn in.
pub fn check_png(option: &str, path: &Path) -> anyhow::Result<()> {
    if !path.extension().is_some_and(|e| e.eq_ignore_ascii_case("png")) {
        bail!("{option} {}: expected a file name ending in .png (the figure is a PNG)", path.display());
    }
    check_file(option, path)
}
