//! Output files are never half-written: [`write_atomically`] writes a temporary file in the destination's
//! folder, flushes it to disk and renames it over the destination, so a reader (or a crash) sees either the
//! old file or the whole new one.

use std::io::Write;
use std::path::Path;

/// Writes `bytes` to `path` atomically (temporary file in the same folder, fsync, rename).
pub fn write_atomically(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let mut tmp = tempfile::Builder::new()
        .prefix(&format!(
            ".{}.",
            path.file_name().map(|n| n.to_string_lossy()).unwrap_or_default()
        ))
        .suffix(".tmp")
        .tempfile_in(dir)?;
    tmp.write_all(bytes)?;
    tmp.as_file().sync_all()?;
    tmp.persist(path).map_err(|e| e.error)?;
    Ok(())
}

/// [`write_atomically`] with an error message that names the path.
pub fn write_atomically_or_say(path: &Path, bytes: &[u8]) -> Result<(), String> {
    write_atomically(path, bytes).map_err(|e| format!("cannot write {}: {e}", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test] // The new content replaces the old whole, and no temporary file is left behind.
    fn replaces_the_file_and_leaves_no_temporary() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("table.csv");
        std::fs::write(&path, "old\n").unwrap();
        write_atomically(&path, b"new,content\n").unwrap();
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "new,content\n");
        let names: Vec<_> = std::fs::read_dir(dir.path())
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names, vec![std::ffi::OsString::from("table.csv")]);
    }

    #[test] // A folder that does not exist is an error naming the path, and nothing is created.
    fn missing_folder_is_an_error_naming_the_path() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("no/such/dir/out.json");
        let e = write_atomically_or_say(&path, b"{}").unwrap_err();
        assert!(e.contains("no/such/dir/out.json"), "{e}");
        assert!(!dir.path().join("no").exists());
    }
}
