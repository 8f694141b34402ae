//! Staged outputs: every file (or PNG folder) is written under a temporary name beside its
//! final one and renamed into place only when complete, so that a failed, killed or
//! interrupted run never leaves a truncated file under the final name and never destroys the
//! previous good one. Several outputs that belong together (a video and its WAV) are renamed
//! as a pair under a lock on their folder, so that of two concurrent runs the last complete
//! one wins with both files.
//!
//! Temporary names are `.NAME.tmp-PID-N` (hidden, in the same folder, so the rename is
//! atomic). A `Staged` that is dropped without [`Staged::commit`] removes its temporary.
//! [`abandon_pending`] removes every pending temporary of the process and kills the encoders
//! writing them: a program's SIGINT/SIGTERM handler calls it before exiting (the library
//! installs no handler itself). After `kill -9` only a hidden temporary can remain.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Mutex;

use crate::error::{Error, Result};

static PENDING: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());
static CHILDREN: Mutex<Vec<u32>> = Mutex::new(Vec::new());
static COUNTER: AtomicU64 = AtomicU64::new(0);

fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|p| p.into_inner())
}

/// Registers an encoder process writing a staged output (killed by [`abandon_pending`]).
pub fn register_child(pid: u32) {
    lock(&CHILDREN).push(pid);
}

/// Forgets an encoder process (it has exited).
pub fn unregister_child(pid: u32) {
    lock(&CHILDREN).retain(|&p| p != pid);
}

/// Kills the registered encoders and removes every pending temporary output of this process.
/// For a signal handler (run from an ordinary thread, e.g. one waiting in `sigwait`).
pub fn abandon_pending() {
    for pid in lock(&CHILDREN).drain(..) {
        if let Ok(pid) = i32::try_from(pid) {
            // SAFETY: kill has no memory effects; the pid is a child this process started.
            unsafe {
                libc::kill(pid, libc::SIGKILL);
            }
        }
    }
    for p in lock(&PENDING).drain(..) {
        remove(&p);
    }
}

fn remove(p: &Path) {
    if !p.is_dir() {
        let _ = std::fs::remove_file(p);
        return;
    }
    // A render thread may still be writing frames into the folder: moved aside first, later
    // frames (opened by path) fail instead of landing in it, and the removal is retried for
    // one that was opened before the move.
    let mut doomed = p.as_os_str().to_owned();
    doomed.push(format!(".removing-{}", std::process::id()));
    let doomed = PathBuf::from(doomed);
    let target = if std::fs::rename(p, &doomed).is_ok() {
        doomed.as_path()
    } else {
        p
    };
    for _ in 0..100 {
        if std::fs::remove_dir_all(target).is_ok() || !target.exists() {
            return;
        }
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
}

/// The folder an output lies in (`.` for a bare name).
fn parent(p: &Path) -> PathBuf {
    match p.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

fn sibling(final_path: &Path, tag: &str) -> Result<PathBuf> {
    let name = final_path.file_name().ok_or_else(|| {
        Error::Invalid(format!(
            "{}: an output needs a file or folder name",
            final_path.display()
        ))
    })?;
    let dir = parent(final_path);
    if !dir.is_dir() {
        return Err(Error::io(
            final_path,
            std::io::Error::new(
                std::io::ErrorKind::NotFound,
                format!("the folder {} does not exist", dir.display()),
            ),
        ));
    }
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    Ok(dir.join(format!(
        ".{}.{tag}-{}-{n}",
        name.to_string_lossy(),
        std::process::id()
    )))
}

/// Names a PNG-sequence folder may hold (what the sinks and `say` write there).
fn is_frame_folder_entry(name: &str) -> bool {
    name == "audio.wav"
        || name == "frames.txt"
        || (name.starts_with("frame_") && name.ends_with(".png"))
}

/// Checks that an existing folder holds only frames of an earlier run (so that replacing it
/// loses nothing else).
fn check_frame_folder(dir: &Path) -> Result<()> {
    let entries = std::fs::read_dir(dir).map_err(|e| Error::io(dir, e))?;
    for e in entries {
        let e = e.map_err(|e| Error::io(dir, e))?;
        let name = e.file_name().to_string_lossy().into_owned();
        if !is_frame_folder_entry(&name) {
            return Err(Error::Invalid(format!(
                "{}: the folder holds `{name}`, which is not a frame of an earlier render; \
                 choose a new or empty folder (the output replaces the folder)",
                dir.display()
            )));
        }
    }
    Ok(())
}

/// An output being written under a temporary name.
#[derive(Debug)]
pub struct Staged {
    final_path: PathBuf,
    tmp: PathBuf,
    dir: bool,
    done: bool,
}

impl Staged {
    fn register(final_path: &Path, tmp: PathBuf, dir: bool) -> Staged {
        lock(&PENDING).push(tmp.clone());
        Staged {
            final_path: final_path.to_path_buf(),
            tmp,
            dir,
            done: false,
        }
    }

    /// A file output: write [`Staged::path`], then [`Staged::commit`]. Refuses a final path
    /// that is an existing folder.
    pub fn file(final_path: &Path) -> Result<Staged> {
        if final_path.is_dir() {
            return Err(Error::Invalid(format!(
                "{}: is a folder; the output is a file",
                final_path.display()
            )));
        }
        let tmp = sibling(final_path, "tmp")?;
        Ok(Staged::register(final_path, tmp, false))
    }

    /// A folder output (a PNG sequence): a fresh, empty temporary folder that replaces the
    /// final one on commit. An existing final folder must hold only frames of an earlier run.
    pub fn folder(final_path: &Path) -> Result<Staged> {
        if final_path.exists() {
            if !final_path.is_dir() {
                return Err(Error::Invalid(format!(
                    "{}: exists and is not a folder; a PNG sequence needs a folder",
                    final_path.display()
                )));
            }
            check_frame_folder(final_path)?;
        }
        let tmp = sibling(final_path, "tmp")?;
        std::fs::create_dir_all(&tmp).map_err(|e| Error::io(&tmp, e))?;
        Ok(Staged::register(final_path, tmp, true))
    }

    /// Where to write now.
    pub fn path(&self) -> &Path {
        &self.tmp
    }

    /// Where the output goes on commit.
    pub fn final_path(&self) -> &Path {
        &self.final_path
    }

    fn rename_into_place(&mut self) -> Result<()> {
        let io = |p: &Path, e| Error::io(p, e);
        if self.dir && self.final_path.exists() {
            check_frame_folder(&self.final_path)?;
            let old = sibling(&self.final_path, "old")?;
            std::fs::rename(&self.final_path, &old).map_err(|e| io(&self.final_path, e))?;
            if let Err(e) = std::fs::rename(&self.tmp, &self.final_path) {
                let _ = std::fs::rename(&old, &self.final_path);
                return Err(io(&self.final_path, e));
            }
            let _ = std::fs::remove_dir_all(&old);
        } else {
            std::fs::rename(&self.tmp, &self.final_path).map_err(|e| io(&self.final_path, e))?;
        }
        self.done = true;
        lock(&PENDING).retain(|p| p != &self.tmp);
        Ok(())
    }

    /// Renames the complete output into place.
    pub fn commit(self) -> Result<()> {
        commit_all(vec![self])
    }
}

impl Drop for Staged {
    fn drop(&mut self) {
        if !self.done {
            remove(&self.tmp);
            lock(&PENDING).retain(|p| p != &self.tmp);
        }
    }
}

/// An exclusive advisory lock on a folder, held while outputs are renamed into it.
struct FolderLock(Option<std::fs::File>);

impl FolderLock {
    fn new(dir: &Path) -> FolderLock {
        let f = std::fs::File::open(dir).ok();
        if let Some(f) = &f {
            use std::os::fd::AsRawFd;
            // SAFETY: flock on a descriptor we own; it blocks until the lock is ours.
            unsafe {
                libc::flock(f.as_raw_fd(), libc::LOCK_EX);
            }
        }
        FolderLock(f)
    }
}

impl Drop for FolderLock {
    fn drop(&mut self) {
        if let Some(f) = &self.0 {
            use std::os::fd::AsRawFd;
            // SAFETY: as above.
            unsafe {
                libc::flock(f.as_raw_fd(), libc::LOCK_UN);
            }
        }
    }
}

/// Renames several complete outputs into place together (in order, under a lock on the
/// first one's folder), so that concurrent runs never leave a mixed pair.
pub fn commit_all(outputs: Vec<Staged>) -> Result<()> {
    let Some(first) = outputs.first() else {
        return Ok(());
    };
    let _lock = FolderLock::new(&parent(&first.final_path));
    for mut s in outputs {
        s.rename_into_place()?;
    }
    Ok(())
}

/// Refuses to write `out` when it is one of `inputs` (the same file after resolving links
/// and relative paths), which would destroy the input.
pub fn refuse_overwrite(out: &Path, inputs: &[&Path]) -> Result<()> {
    let Ok(o) = out.canonicalize() else {
        return Ok(()); // a new file is no input
    };
    for i in inputs {
        if i.canonicalize().is_ok_and(|i| i == o) {
            return Err(Error::Invalid(format!(
                "{}: the output is also an input ({}); write it to another file",
                out.display(),
                i.display()
            )));
        }
    }
    Ok(())
}

/// Writes a whole file through a staged temporary: `write(path)` fills the temporary, which
/// is renamed into place when it succeeds (nothing changes under `path` when it fails).
pub fn write_atomically(path: &Path, write: impl FnOnce(&Path) -> Result<()>) -> Result<()> {
    let staged = Staged::file(path)?;
    write(staged.path())?;
    staged.commit()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dir(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("th_staged_{name}_{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    fn listing(d: &Path) -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(d)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }

    #[test]
    fn a_failed_write_keeps_the_old_file_and_leaves_nothing() {
        let d = dir("fail");
        let out = d.join("out.tsv");
        std::fs::write(&out, "old").unwrap();
        let r = write_atomically(&out, |p| {
            std::fs::write(p, "half").unwrap();
            Err(Error::Invalid("disk full".into()))
        });
        assert!(r.is_err());
        assert_eq!(std::fs::read_to_string(&out).unwrap(), "old");
        assert_eq!(listing(&d), ["out.tsv"]);
        write_atomically(&out, |p| {
            std::fs::write(p, "new").map_err(|e| Error::io(p, e))
        })
        .unwrap();
        assert_eq!(std::fs::read_to_string(&out).unwrap(), "new");
        assert_eq!(listing(&d), ["out.tsv"]);
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn a_frame_folder_is_replaced_whole_and_other_folders_are_refused() {
        let d = dir("folder");
        let out = d.join("frames");
        std::fs::create_dir_all(&out).unwrap();
        for i in 1..=5 {
            std::fs::write(out.join(format!("frame_{i:05}.png")), "old").unwrap();
        }
        let s = Staged::folder(&out).unwrap();
        std::fs::write(s.path().join("frame_00001.png"), "new").unwrap();
        s.commit().unwrap();
        assert_eq!(listing(&out), ["frame_00001.png"]);
        assert_eq!(listing(&d), ["frames"]);
        std::fs::write(out.join("notes.txt"), "mine").unwrap();
        let e = Staged::folder(&out).unwrap_err().to_string();
        assert!(e.contains("notes.txt"), "{e}");
        let f = d.join("file");
        std::fs::write(&f, "x").unwrap();
        assert!(Staged::folder(&f).is_err());
        assert!(Staged::file(&out).is_err());
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn dropped_outputs_are_removed_and_inputs_are_not_outputs() {
        let d = dir("abandon");
        let out = d.join("a.y4m");
        // (abandon_pending acts on the whole process: the CLI's signal tests cover it.)
        let s = Staged::file(&out).unwrap();
        let tmp = s.path().to_path_buf();
        std::fs::write(&tmp, "partial").unwrap();
        assert!(lock(&PENDING).contains(&tmp));
        drop(s);
        assert!(!tmp.exists() && !out.exists());
        assert!(!lock(&PENDING).contains(&tmp));
        std::fs::write(&out, "x").unwrap();
        let same = d.join(".").join("a.y4m");
        assert!(refuse_overwrite(&same, &[&out]).is_err());
        assert!(refuse_overwrite(&d.join("b.y4m"), &[&out]).is_ok());
        std::fs::remove_dir_all(&d).unwrap();
    }
}
