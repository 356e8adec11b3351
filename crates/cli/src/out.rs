//! Outputs: written atomically (a temporary file in the same folder, then a rename), never
//! over an existing file without `--force`, and `-` meaning stdout.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};

/// Whether a path names stdout.
pub fn is_stdout(path: &Path) -> bool {
    path.as_os_str() == "-"
}

/// Fail unless `path` may be written: it does not exist yet, or `force` is set.
pub fn check_new(path: &Path, force: bool) -> Result<()> {
    if is_stdout(path) {
        return Ok(());
    }
    if path.is_dir() {
        bail!(
            "{}: is a folder, expected a file name to write",
            path.display()
        );
    }
    if path.exists() && !force {
        bail!(
            "{}: already exists; pass --force to overwrite it",
            path.display()
        );
    }
    Ok(())
}

/// [`check_new`] for a file whose folder must exist already (the commands that write one
/// file do not create folders): checked before any work, so that a mistyped folder fails at
/// once rather than after the computation.
pub fn check_new_file(path: &Path, force: bool) -> Result<()> {
    check_new(path, force)?;
    if is_stdout(path) {
        return Ok(());
    }
    if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
        if !parent.is_dir() {
            bail!(
                "{}: the folder `{}` {}; create it first, or write elsewhere",
                path.display(),
                parent.display(),
                if parent.exists() { "is not a folder" } else { "does not exist" }
            );
        }
    }
    Ok(())
}

/// Two outputs of one command (`(option, path)`) that name the same file are a usage error
/// naming both options: the second would overwrite the first.
pub fn check_distinct(outputs: &[(&str, &Path)]) -> Result<()> {
    for (i, (a, p)) in outputs.iter().enumerate() {
        for (b, q) in &outputs[i + 1..] {
            if p == q && !is_stdout(p) {
                return Err(crate::exit::usage(format!(
                    "{a} and {b} both name {}: give them different files",
                    p.display()
                )));
            }
        }
    }
    Ok(())
}

/// [`check_new`] for several paths.
pub fn check_all_new<P: AsRef<Path>>(paths: &[P], force: bool) -> Result<()> {
    for p in paths {
        check_new(p.as_ref(), force)?;
    }
    Ok(())
}

/// Create a folder (and its parents) for outputs.
pub fn create_dir(dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir)
        .with_context(|| format!("{}: cannot create the output folder", dir.display()))
}

/// Create `dir` and run `write`, which writes `files` into it (each atomically). If `write`
/// fails part-way (a full disk), what this run created goes again: the folder, if it did not
/// exist, else the files of `files` that did not; so no incomplete set of outputs is left
/// that looks like a finished run.
pub fn write_set<T>(dir: &Path, files: &[PathBuf], write: impl FnOnce() -> Result<T>) -> Result<T> {
    let fresh_dir = !dir.exists();
    let fresh: Vec<&PathBuf> = files.iter().filter(|p| !p.exists()).collect();
    create_dir(dir)?;
    let result = write();
    if result.is_err() {
        if fresh_dir {
            let _ = std::fs::remove_dir_all(dir);
        } else {
            for p in fresh {
                let _ = std::fs::remove_file(p);
            }
        }
    }
    result
}

/// A file being written: bytes go to `.<name>.<pid>.tmp` beside the destination, and only
/// [`AtomicFile::commit`] renames it into place. Dropped without a commit (an error on the
/// way), the temporary file is removed, so a failed run never leaves a file that looks
/// complete.
#[derive(Debug)]
pub struct AtomicFile {
    dest: PathBuf,
    tmp: PathBuf,
    writer: Option<BufWriter<File>>,
    committed: bool,
}

impl AtomicFile {
    /// Start writing `dest` (refused when it exists and `force` is not set).
    pub fn create(dest: &Path, force: bool) -> Result<AtomicFile> {
        check_new(dest, force)?;
        let name = dest
            .file_name()
            .with_context(|| format!("{}: expected a file name", dest.display()))?;
        let dir = dest
            .parent()
            .filter(|p| !p.as_os_str().is_empty())
            .unwrap_or(Path::new("."));
        let tmp = dir.join(format!(
            ".{}.{}.tmp",
            name.to_string_lossy(),
            std::process::id()
        ));
        let file = File::create(&tmp).with_context(|| {
            format!(
                "{}: cannot create a temporary file in {}",
                dest.display(),
                dir.display()
            )
        })?;
        Ok(AtomicFile {
            dest: dest.to_path_buf(),
            tmp,
            writer: Some(BufWriter::new(file)),
            committed: false,
        })
    }

    /// Flush and rename into place. (No fsync: the rename protects against a failed run, which
    /// is what matters here; syncing every output costs seconds on some file systems.)
    pub fn commit(mut self) -> Result<()> {
        if let Some(w) = self.writer.take() {
            w.into_inner()
                .map_err(|e| e.into_error())
                .with_context(|| format!("{}: write failed", self.dest.display()))?;
        }
        std::fs::rename(&self.tmp, &self.dest).with_context(|| {
            format!(
                "{}: cannot move the finished file into place",
                self.dest.display()
            )
        })?;
        self.committed = true;
        Ok(())
    }
}

impl Write for AtomicFile {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        match self.writer.as_mut() {
            Some(w) => w.write(buf),
            None => Err(std::io::Error::other("file already committed")),
        }
    }
    fn flush(&mut self) -> std::io::Result<()> {
        match self.writer.as_mut() {
            Some(w) => w.flush(),
            None => Ok(()),
        }
    }
}

impl Drop for AtomicFile {
    fn drop(&mut self) {
        if !self.committed {
            // A failed run: remove the partial file (nothing more can be done if that fails).
            self.writer = None;
            let _ = std::fs::remove_file(&self.tmp);
        }
    }
}

/// Write one output: to stdout when `path` is `-`, else atomically to the file.
pub fn write_with(
    path: &Path,
    force: bool,
    f: impl FnOnce(&mut dyn Write) -> Result<()>,
) -> Result<()> {
    if is_stdout(path) {
        let stdout = std::io::stdout();
        let mut lock = BufWriter::new(stdout.lock());
        f(&mut lock).context("writing to stdout")?;
        lock.flush().context("writing to stdout")?;
        return Ok(());
    }
    let mut file = AtomicFile::create(path, force)?;
    f(&mut file).with_context(|| format!("{}: write failed", path.display()))?;
    file.commit()
}

/// Write bytes to a file atomically.
pub fn write_bytes(path: &Path, force: bool, bytes: &[u8]) -> Result<()> {
    write_with(path, force, |w| w.write_all(bytes).map_err(Into::into))
}

/// Write text to stdout (a closed pipe surfaces as an error that `main` ends quietly on).
pub fn print(text: &str) -> Result<()> {
    let stdout = std::io::stdout();
    let mut lock = stdout.lock();
    lock.write_all(text.as_bytes())
        .context("writing to stdout")?;
    lock.flush().context("writing to stdout")?;
    Ok(())
}

/// The file of the `k`-th (from 0) of several calibrations' outputs: `path` itself for the
/// first, then `_2`, `_3`, … before its extension (`mounting.json`, `mounting_2.json`, …).
pub fn part_path(path: &Path, k: usize) -> PathBuf {
    if k == 0 {
        return path.to_path_buf();
    }
    let stem = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    let name = match path.extension() {
        Some(e) => format!("{stem}_{}.{}", k + 1, e.to_string_lossy()),
        None => format!("{stem}_{}", k + 1),
    };
    path.with_file_name(name)
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn a_set_that_fails_part_way_leaves_nothing_it_created() {
        let dir = tempfile::tempdir().unwrap();
        let fail = || -> Result<()> { anyhow::bail!("disk full") };
        // A new folder goes with everything written into it.
        let out = dir.path().join("new");
        let (a, b) = (out.join("a.csv"), out.join("b.csv"));
        let r = write_set(&out, &[a.clone(), b.clone()], || {
            write_bytes(&a, false, b"1\n")?;
            fail()
        });
        assert!(r.is_err() && !out.exists());
        // In an existing folder only the files this run made go; others stay.
        let out = dir.path().join("old");
        std::fs::create_dir(&out).unwrap();
        let (a, b, keep) = (out.join("a.csv"), out.join("b.csv"), out.join("keep.txt"));
        std::fs::write(&b, "before\n").unwrap();
        std::fs::write(&keep, "x").unwrap();
        let r = write_set(&out, &[a.clone(), b.clone()], || {
            write_bytes(&a, false, b"1\n")?;
            write_bytes(&b, true, b"2\n")?;
            fail()
        });
        assert!(r.is_err() && !a.exists() && keep.exists());
        // A file that existed before is the run's to replace (with --force), not to delete.
        assert!(b.exists());
        // Success keeps everything.
        let r = write_set(&out, std::slice::from_ref(&a), || write_bytes(&a, false, b"1\n"));
        assert!(r.is_ok() && a.exists());
    }

    #[test]
    fn atomic_file_appears_only_on_commit_and_refuses_to_overwrite() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.csv");
        {
            let mut f = AtomicFile::create(&p, false).unwrap();
            f.write_all(b"partial").unwrap();
            assert!(!p.exists());
            // Dropped without a commit: nothing is left behind.
        }
        assert!(!p.exists());
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
        write_bytes(&p, false, b"one").unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"one");
        let e = write_bytes(&p, false, b"two").unwrap_err().to_string();
        assert!(e.contains("already exists") && e.contains("--force"), "{e}");
        write_bytes(&p, true, b"two").unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"two");
        let failed = write_with(&p, true, |w| {
            w.write_all(b"three")?;
            anyhow::bail!("boom")
        });
        assert!(failed.is_err());
        assert_eq!(std::fs::read(&p).unwrap(), b"two");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    }

    #[test]
    fn a_parts_file_takes_its_number_before_the_extension() {
        let p = Path::new("out/mounting.json");
        assert_eq!(part_path(p, 0), p);
        assert_eq!(part_path(p, 1), Path::new("out/mounting_2.json"));
        assert_eq!(part_path(Path::new("check"), 2), Path::new("check_3"));
    }
}
