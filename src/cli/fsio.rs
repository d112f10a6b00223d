//! Atomic file output: write a temporary file in the destination's directory, then rename it over the target;
//! and output sets ([`OutputSet`]): a run's files with a manifest written last.

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};

/// Writes `contents` to `path` atomically. On any error no file is left behind (neither the temporary file nor
/// a partial target).
pub fn write_atomic(path: &Path, contents: &[u8]) -> Result<()> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let name = path
        .file_name()
        .with_context(|| format!("{}: not a file path", path.display()))?
        .to_string_lossy()
        .into_owned();
    if !dir.is_dir() {
        anyhow::bail!(
            "{}: directory '{}' does not exist",
            path.display(),
            dir.display()
        );
    }
    // A killed earlier run's temporary of this file goes (only when its process is gone).
    remove_stale_temporaries(&dir, &[name.as_str()]);
    let tmp = temporary(&dir, &name, std::process::id());
    let result = (|| -> Result<()> {
        let mut f = std::fs::File::create(&tmp)
            .with_context(|| format!("{}: cannot create temporary file", tmp.display()))?;
        f.write_all(contents)
            .with_context(|| format!("{}: cannot write", tmp.display()))?;
        f.sync_all()
            .with_context(|| format!("{}: cannot sync", tmp.display()))?;
        drop(f);
        std::fs::rename(&tmp, path).with_context(|| {
            format!(
                "{}: cannot move the temporary file into place",
                path.display()
            )
        })?;
        Ok(())
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

/// The test hook of the fault tests: with `GAITOPT_FAULT_AFTER=<label>` in the environment, the process kills
/// itself with SIGKILL at the point of that label (`tmp:<file>` once a file's temporary is written,
/// `<file>` once it is renamed into place, the manifest's name once it is written), as a crash or a `kill -9`
/// would, so that a test can check what a kill at that point leaves behind.
pub fn fault_point(label: &str) {
    if std::env::var_os("GAITOPT_FAULT_AFTER").is_some_and(|v| v == label) {
        // SAFETY: kill(2) on our own process id has no memory-safety preconditions.
        unsafe {
            libc::kill(libc::getpid(), libc::SIGKILL);
        }
    }
}

/// The temporary file of `name` (a file name, or a relative path such as `figures/a.png`) in `dir` for process
/// `pid`: `.FILE.tmp-PID` beside the target, the one name [`write_atomic`] and [`OutputSet`] use, so that a
/// later run can find and remove it.
fn temporary(dir: &Path, name: &str, pid: u32) -> PathBuf {
    let (sub, file) = split_name(name);
    dir.join(sub).join(format!(".{file}.tmp-{pid}"))
}

/// A set's file name as (sub-directory, file name): `figures/a.png` → (`figures`, `a.png`).
fn split_name(name: &str) -> (&str, &str) {
    name.rsplit_once('/').unwrap_or(("", name))
}

/// Whether process `pid` exists (kill(pid, 0) does not fail with ESRCH).
fn pid_alive(pid: u32) -> bool {
    let Ok(p) = libc::pid_t::try_from(pid) else {
        return false;
    };
    if p <= 0 {
        return false;
    }
    // SAFETY: signal 0 only checks for the process's existence.
    let r = unsafe { libc::kill(p, 0) };
    r == 0 || std::io::Error::last_os_error().raw_os_error() != Some(libc::ESRCH)
}

/// Removes the temporaries `.NAME.tmp-PID` of `names` in `dir` left by processes that no longer run (a run
/// killed before it renamed them); returns the paths removed. Temporaries of running processes, and files of
/// other names, are left alone.
pub fn remove_stale_temporaries(dir: &Path, names: &[&str]) -> Vec<PathBuf> {
    let mut removed = Vec::new();
    let Ok(entries) = std::fs::read_dir(dir) else {
        return removed;
    };
    let me = std::process::id();
    for e in entries.flatten() {
        let file = e.file_name();
        let Some(file) = file.to_str() else { continue };
        let Some(rest) = file.strip_prefix('.') else {
            continue;
        };
        let Some((name, pid)) = rest.rsplit_once(".tmp-") else {
            continue;
        };
        let Ok(pid) = pid.parse::<u32>() else {
            continue;
        };
        if !names.contains(&name) || pid == me || pid_alive(pid) {
            continue;
        }
        if std::fs::remove_file(e.path()).is_ok() {
            removed.push(e.path());
        }
    }
    removed
}

/// An exclusive advisory lock (flock) on the directory itself, held while a set is committed, so that two runs
/// into one directory commit one after the other and the directory ends with one whole set.
struct DirLock {
    _dir: std::fs::File,
}

impl DirLock {
    fn acquire(dir: &Path) -> Result<DirLock> {
        use std::os::fd::AsRawFd;
        let file = std::fs::File::open(dir)
            .with_context(|| format!("{}: cannot open the directory to lock it", dir.display()))?;
        // SAFETY: flock on a file descriptor we own; the lock is released when it is closed.
        let r = unsafe { libc::flock(file.as_raw_fd(), libc::LOCK_EX) };
        if r != 0 {
            return Err(std::io::Error::last_os_error())
                .with_context(|| format!("{}: cannot lock", dir.display()));
        }
        Ok(DirLock { _dir: file })
    }
}

/// A run's outputs written as one set: every file is first written to its temporary beside its target (the
/// previous set stays whole meanwhile); then, under the directory's lock, the previous manifest is removed, the
/// temporaries are renamed into place and the new manifest (names, sizes, sha256) is written last. A reader
/// that finds the manifest and every file as it lists them has a complete set; a kill at any point leaves the
/// previous complete set (before the renames), a set the readers refuse as incomplete (during the renames), or
/// the new complete set.
pub struct OutputSet {
    dir: PathBuf,
    manifest: &'static str,
    manifest_value: gait_optimizer::outputs::Manifest,
    files: Vec<(String, Vec<u8>)>,
}

impl OutputSet {
    /// An empty set for `dir` (created on commit) with the manifest `manifest`, written by `writer`.
    pub fn new(dir: &Path, manifest: &'static str, writer: &str) -> OutputSet {
        OutputSet {
            dir: dir.to_path_buf(),
            manifest,
            manifest_value: gait_optimizer::outputs::Manifest::of(writer, &[]),
            files: Vec::new(),
        }
    }

    /// Adds a file (a plain name in the set's directory).
    pub fn add(&mut self, name: &str, bytes: Vec<u8>) {
        self.files.push((name.to_string(), bytes));
    }

    /// Records the manifest (and its hash) of the set this one was made from.
    pub fn made_from(&mut self, manifest: &str, sha256: String) {
        self.manifest_value.made_from = Some((manifest.to_string(), sha256));
    }

    /// Writes the set (see the type's docs). On an error before the renames, the temporaries written are
    /// removed and the previous set is untouched.
    pub fn commit(self) -> Result<()> {
        let dir = &self.dir;
        std::fs::create_dir_all(dir)
            .with_context(|| format!("{}: cannot create the directory", dir.display()))?;
        // Each sub-directory of the set, with the names of its files (the manifest's in the top one).
        let mut subdirs: std::collections::BTreeMap<&str, Vec<&str>> = Default::default();
        subdirs.entry("").or_default().push(self.manifest);
        for (name, _) in &self.files {
            gait_optimizer::outputs::check_plain_path(name, "output set", "file")?;
            let (sub, file) = split_name(name);
            subdirs.entry(sub).or_default().push(file);
        }
        for (sub, names) in &subdirs {
            let d = dir.join(sub);
            std::fs::create_dir_all(&d)
                .with_context(|| format!("{}: cannot create the directory", d.display()))?;
            remove_stale_temporaries(&d, names);
        }
        let pid = std::process::id();
        let mut written: Vec<PathBuf> = Vec::new();
        let staged = (|| -> Result<()> {
            for (name, bytes) in &self.files {
                let tmp = temporary(dir, name, pid);
                written.push(tmp.clone());
                let mut f = std::fs::File::create(&tmp)
                    .with_context(|| format!("{}: cannot create temporary file", tmp.display()))?;
                f.write_all(bytes)
                    .with_context(|| format!("{}: cannot write", tmp.display()))?;
                f.sync_all()
                    .with_context(|| format!("{}: cannot sync", tmp.display()))?;
                fault_point(&format!("tmp:{name}"));
            }
            Ok(())
        })();
        if let Err(e) = staged {
            for t in &written {
                let _ = std::fs::remove_file(t);
            }
            return Err(e);
        }
        let _lock = match DirLock::acquire(dir) {
            Ok(l) => l,
            Err(e) => {
                for t in &written {
                    let _ = std::fs::remove_file(t);
                }
                return Err(e);
            }
        };
        let manifest = dir.join(self.manifest);
        match std::fs::remove_file(&manifest) {
            Ok(()) => {}
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
            Err(e) => {
                for t in &written {
                    let _ = std::fs::remove_file(t);
                }
                return Err(e).with_context(|| {
                    format!(
                        "{}: cannot remove the previous manifest",
                        manifest.display()
                    )
                });
            }
        }
        for (name, _) in &self.files {
            let tmp = temporary(dir, name, pid);
            std::fs::rename(&tmp, dir.join(name)).with_context(|| {
                format!(
                    "{}: cannot move the temporary file into place",
                    dir.join(name).display()
                )
            })?;
            fault_point(name);
        }
        let mut m = gait_optimizer::outputs::Manifest::of(&self.manifest_value.writer, &self.files);
        m.made_from = self.manifest_value.made_from.clone();
        write_atomic(&manifest, m.to_json().as_bytes())?;
        if let Ok(d) = std::fs::File::open(dir) {
            let _ = d.sync_all();
        }
        fault_point(self.manifest);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use gait_optimizer::outputs::Manifest;

    /// The id of a process that has ended.
    fn dead_pid() -> u32 {
        let mut c = std::process::Command::new("true").spawn().unwrap();
        let pid = c.id();
        c.wait().unwrap();
        pid
    }

    #[test]
    fn a_set_is_committed_whole_and_a_later_run_removes_only_dead_runs_temporaries() {
        let tmp = tempfile::tempdir().unwrap();
        let d = tmp.path().join("out");
        std::fs::create_dir_all(d.join("figures")).unwrap();
        let dead = dead_pid();
        assert!(!pid_alive(dead) && pid_alive(1) && pid_alive(std::process::id()));
        for (name, pid) in [("a.csv", dead), ("a.csv", 1), ("other.csv", dead)] {
            std::fs::write(d.join(format!(".{name}.tmp-{pid}")), "x").unwrap();
        }
        std::fs::write(d.join(format!("figures/.f.png.tmp-{dead}")), "x").unwrap();
        let mut set = OutputSet::new(&d, "outputs.json", "test");
        set.add("a.csv", b"1,2\n".to_vec());
        set.add("figures/f.png", b"png".to_vec());
        set.commit().unwrap();
        let m = Manifest::check_dir(&d, "outputs.json").unwrap();
        assert_eq!(
            m.files.keys().collect::<Vec<_>>(),
            ["a.csv", "figures/f.png"]
        );
        assert_eq!(std::fs::read(d.join("figures/f.png")).unwrap(), b"png");
        let mut left: Vec<String> = std::fs::read_dir(&d)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .filter(|n| n.starts_with('.'))
            .collect();
        left.sort();
        // A live process's temporary and another kind's stay.
        let mut expected = vec![".a.csv.tmp-1".to_string(), format!(".other.csv.tmp-{dead}")];
        expected.sort();
        assert_eq!(left, expected);
        assert!(!d.join(format!("figures/.f.png.tmp-{dead}")).exists());
    }

    #[test]
    fn a_set_that_cannot_be_written_leaves_the_previous_one_whole_and_no_temporaries() {
        let tmp = tempfile::tempdir().unwrap();
        let d = tmp.path().join("out");
        let mut set = OutputSet::new(&d, "outputs.json", "test");
        set.add("a.csv", b"old".to_vec());
        set.commit().unwrap();
        let before = std::fs::read(d.join("outputs.json")).unwrap();
        // The second file's temporary cannot be created (a directory is in its place), as with a full disk.
        let pid = std::process::id();
        std::fs::create_dir_all(d.join(format!(".b.csv.tmp-{pid}"))).unwrap();
        let mut set = OutputSet::new(&d, "outputs.json", "test");
        set.add("a.csv", b"new".to_vec());
        set.add("b.csv", b"new".to_vec());
        let e = set.commit().unwrap_err();
        assert!(format!("{e:#}").contains(".b.csv.tmp-"), "{e:#}");
        assert_eq!(std::fs::read(d.join("outputs.json")).unwrap(), before);
        assert_eq!(std::fs::read(d.join("a.csv")).unwrap(), b"old");
        assert!(!d.join(format!(".a.csv.tmp-{pid}")).exists());
        Manifest::check_dir(&d, "outputs.json").unwrap();
        // Under a regular file: the cause, and nothing written.
        std::fs::write(tmp.path().join("file"), "x").unwrap();
        let mut set = OutputSet::new(&tmp.path().join("file/out"), "outputs.json", "test");
        set.add("a.csv", b"x".to_vec());
        let e = format!("{:#}", set.commit().unwrap_err());
        assert!(e.contains("file/out") && e.contains("cannot create"), "{e}");
    }
}
