//! Output files: checked before a run, written under a unique temporary name, renamed onto
//! the requested name only when complete, and removed on any failure.
//!
//! - Each file being written is `FILE.<pid>-<n>.part` in the destination's directory,
//!   created exclusively (`O_EXCL`), so two runs never share one (two runs writing the same
//!   `--out` each finish their own complete file; the last rename wins). [`Pending`] holds a
//!   complete file under that name: [`Pending::commit`] renames it onto `FILE` (atomic on
//!   one filesystem: a reader sees the old file or the new one, never a part), dropping it
//!   removes it. A command commits its files only once all of them are complete (`run`:
//!   the log and its figure; `demo`: every log and figure), so a failure leaves nothing.
//! - An output that exists must be a regular file: a directory, FIFO, socket, device or
//!   symbolic link is refused (the rename would replace it with a regular file, or the
//!   write would block on a FIFO), as is an output equal to another output or to an input
//!   file (`--config`, `--urdf`, `--drive`): the same path, or the same file by device and
//!   inode. A figure's name must end in `.png` (the only format written).
//! - I/O errors name the file and the reason; "no space left on device" (ENOSPC) reads
//!   `disk full` and a quota error `disk quota exceeded`.

use std::fs::File;
use std::io;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use crate::Failure;

/// The reason of an I/O error, for a message (`disk full` for ENOSPC).
pub fn io_reason(e: &io::Error) -> String {
    const ENOSPC: i32 = 28;
    const EDQUOT: i32 = 122;
    match e.raw_os_error() {
        Some(ENOSPC) => "disk full (no space left on device)".to_string(),
        Some(EDQUOT) => "disk quota exceeded".to_string(),
        _ if e.kind() == io::ErrorKind::StorageFull => {
            "disk full (no space left on device)".to_string()
        }
        _ => e.to_string(),
    }
}

/// `cannot write DEST: reason`.
pub fn write_error(dest: &Path, e: &io::Error) -> Failure {
    Failure(format!("cannot write {}: {}", dest.display(), io_reason(e)))
}

/// The temporary name of the `n`-th file written by this process for `dest`.
fn part_name(dest: &Path, n: u64) -> PathBuf {
    let mut s = dest.as_os_str().to_owned();
    s.push(format!(".{}-{n}.part", std::process::id()));
    PathBuf::from(s)
}

/// Creates a new, unique temporary file for `dest` (see the module docs).
pub fn create_part(dest: &Path) -> Result<(File, PathBuf), Failure> {
    static NEXT: AtomicU64 = AtomicU64::new(0);
    loop {
        let part = part_name(dest, NEXT.fetch_add(1, Ordering::Relaxed));
        match File::options().write(true).create_new(true).open(&part) {
            Ok(f) => return Ok((f, part)),
            // A leftover of an earlier process with our pid: take the next number.
            Err(e) if e.kind() == io::ErrorKind::AlreadyExists => continue,
            Err(e) => return Err(write_error(dest, &e)),
        }
    }
}

/// A complete file under its temporary name, waiting to be renamed onto `dest`.
#[derive(Debug)]
pub struct Pending {
    part: PathBuf,
    dest: PathBuf,
}

impl Pending {
    /// A complete file `part` for `dest`.
    pub fn new(part: PathBuf, dest: PathBuf) -> Self {
        Pending { part, dest }
    }

    /// The requested name.
    pub fn dest(&self) -> &Path {
        &self.dest
    }

    /// Renames the file onto its requested name; returns that name.
    pub fn commit(mut self) -> Result<PathBuf, Failure> {
        let part = std::mem::take(&mut self.part);
        match std::fs::rename(&part, &self.dest) {
            Ok(()) => Ok(self.dest.clone()),
            Err(e) => {
                let _ = std::fs::remove_file(&part);
                Err(write_error(&self.dest, &e))
            }
        }
    }
}

impl Drop for Pending {
    fn drop(&mut self) {
        if !self.part.as_os_str().is_empty() {
            let _ = std::fs::remove_file(&self.part);
        }
    }
}

/// Commits every file, in order; on a failure removes the files not yet committed (the
/// ones committed stay: a rename cannot be undone safely).
pub fn commit_all(files: Vec<Pending>) -> Result<Vec<PathBuf>, Failure> {
    let mut done = Vec::with_capacity(files.len());
    for f in files {
        done.push(f.commit()?);
    }
    Ok(done)
}

/// Fails if `p` cannot be an output: a directory or another non-regular file (FIFO,
/// device, socket, symbolic link), or in a directory that does not exist.
pub fn check_output(p: &Path) -> Result<(), Failure> {
    if let Ok(m) = std::fs::symlink_metadata(p) {
        let ft = m.file_type();
        if ft.is_dir() {
            return Err(Failure(format!(
                "cannot write {}: is a directory",
                p.display()
            )));
        }
        if !ft.is_file() {
            return Err(Failure(format!(
                "cannot write {}: exists and is not a regular file ({}); remove it or choose another name",
                p.display(),
                kind(&ft)
            )));
        }
    }
    let parent = p.parent().filter(|d| !d.as_os_str().is_empty());
    if let Some(d) = parent {
        if !d.is_dir() {
            return Err(Failure(format!(
                "cannot write {}: directory {} does not exist",
                p.display(),
                d.display()
            )));
        }
    }
    Ok(())
}

fn kind(ft: &std::fs::FileType) -> &'static str {
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        if ft.is_fifo() {
            return "a FIFO";
        }
        if ft.is_char_device() || ft.is_block_device() {
            return "a device";
        }
        if ft.is_socket() {
            return "a socket";
        }
    }
    if ft.is_symlink() {
        "a symbolic link"
    } else {
        "not a regular file"
    }
}

/// Fails unless `p` ends in `.png` (any case): `flag` names the option.
pub fn check_png(flag: &str, p: &Path) -> Result<(), Failure> {
    let ok = p
        .extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("png"));
    if ok {
        Ok(())
    } else {
        Err(Failure(format!(
            "{flag}: {} must end in .png (figures are written as PNG only)",
            p.display()
        )))
    }
}

/// The path made absolute with its directory resolved (the file itself need not exist).
fn resolved(p: &Path) -> Option<PathBuf> {
    let parent = p.parent().filter(|d| !d.as_os_str().is_empty());
    let dir = match parent {
        Some(d) => d.canonicalize().ok()?,
        None => std::env::current_dir().ok()?,
    };
    Some(dir.join(p.file_name()?))
}

/// Whether `a` and `b` name the same file: the same resolved path, or (both existing) the
/// same device and inode (hard links, symbolic links).
pub fn same_file(a: &Path, b: &Path) -> bool {
    if let (Some(x), Some(y)) = (resolved(a), resolved(b)) {
        if x == y {
            return true;
        }
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        if let (Ok(x), Ok(y)) = (std::fs::metadata(a), std::fs::metadata(b)) {
            return x.dev() == y.dev() && x.ino() == y.ino();
        }
    }
    false
}

/// Fails if two outputs, or an output and an input, are the same file. Each path comes
/// with the option that gave it.
pub fn check_distinct(outputs: &[(&str, &Path)], inputs: &[(&str, &Path)]) -> Result<(), Failure> {
    for (k, (fa, a)) in outputs.iter().enumerate() {
        for (fb, b) in outputs[k + 1..].iter().chain(inputs) {
            if same_file(a, b) {
                return Err(Failure(format!(
                    "{fa} {} is the same file as {fb} {}: choose another name",
                    a.display(),
                    b.display()
                )));
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn disk_full_is_named() {
        let e = io::Error::from_raw_os_error(28);
        assert_eq!(io_reason(&e), "disk full (no space left on device)");
        let f = write_error(Path::new("x.mcap"), &e);
        assert_eq!(
            f.0,
            "cannot write x.mcap: disk full (no space left on device)"
        );
        assert_eq!(
            io_reason(&io::Error::from_raw_os_error(122)),
            "disk quota exceeded"
        );
        let other = io::Error::from_raw_os_error(13);
        assert!(
            io_reason(&other).contains("ermission denied"),
            "{}",
            io_reason(&other)
        );
    }

    #[test]
    fn parts_are_unique_and_removed_unless_committed() {
        let dir = std::env::temp_dir().join(format!("softtouch-output-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let dest = dir.join("a.mcap");
        let (_, p1) = create_part(&dest).unwrap();
        let (_, p2) = create_part(&dest).unwrap();
        assert_ne!(p1, p2);
        drop(Pending::new(p1.clone(), dest.clone()));
        assert!(!p1.exists() && !dest.exists());
        let got = Pending::new(p2.clone(), dest.clone()).commit().unwrap();
        assert_eq!(got, dest);
        assert!(dest.exists() && !p2.exists());
        assert!(same_file(&dest, &dir.join(".").join("a.mcap")));
        assert!(!same_file(&dest, &dir.join("b.mcap")));
        let _ = std::fs::remove_dir_all(&dir);
    }
}
