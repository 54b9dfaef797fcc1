//! Output files appear whole or not at all: each is written to a temporary file in the same folder,
//! synced, then renamed over the target (a rename within one file system is atomic), so an interrupted
//! sweep never leaves a half-written CSV, SVG or manifest under its final name.

use crate::error::ExperimentError;
use std::io::Write;
use std::path::Path;

/// Writes `path` by `fill`, which gets the path of a fresh temporary file beside `path` to write (by path,
/// as the CSV and SVG writers do). On any error the temporary file is removed and `path` is untouched.
pub fn write_via_temp(
    path: &Path,
    fill: impl FnOnce(&Path) -> Result<(), ExperimentError>,
) -> Result<(), ExperimentError> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp = tempfile::Builder::new()
        .prefix(&format!(".{name}."))
        .suffix(".tmp")
        .tempfile_in(dir)
        .map_err(|e| ExperimentError::output(path, e))?;
    fill(tmp.path())?;
    std::fs::File::open(tmp.path())
        .and_then(|f| f.sync_all())
        .map_err(|e| ExperimentError::output(path, e))?;
    tmp.persist(path)
        .map(|_| ())
        .map_err(|e| ExperimentError::output(path, e.error))
}

/// Writes `bytes` to `path` through a temporary file (see [`write_via_temp`]).
pub fn write_bytes(path: &Path, bytes: &[u8]) -> Result<(), ExperimentError> {
    write_via_temp(path, |tmp| {
        std::fs::OpenOptions::new()
            .write(true)
            .truncate(true)
            .open(tmp)
            .and_then(|mut f| f.write_all(bytes))
            .map_err(|e| ExperimentError::output(path, e))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(tag: &str) -> std::path::PathBuf {
        let d = std::env::temp_dir().join(format!("softrod-atomic-{tag}-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test] // A failing writer leaves the old file whole and no temporary file behind.
    fn failed_write_keeps_the_old_file() {
        let d = scratch("fail");
        let p = d.join("table.csv");
        write_bytes(&p, b"old,complete\n").unwrap();
        let e = write_via_temp(&p, |tmp| {
            std::fs::write(tmp, b"new,half").unwrap();
            Err(ExperimentError::output(&p, "interrupted"))
        });
        assert!(e.is_err());
        assert_eq!(std::fs::read(&p).unwrap(), b"old,complete\n");
        let left: Vec<_> = std::fs::read_dir(&d)
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(
            left,
            vec![std::ffi::OsString::from("table.csv")],
            "temporary file left behind"
        );
        write_bytes(&p, b"new,complete\n").unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"new,complete\n");
        std::fs::remove_dir_all(&d).ok();
    }
}
