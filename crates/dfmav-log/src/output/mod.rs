//! Output files that never destroy data.
//!
//! Every file the simulator or the CLI writes (`-o OUT.mcap`, `--summary-json FILE`, a recovered
//! log) goes through this module:
//!
//! 1. Before anything runs, [`check_outputs`] refuses an output that is an input (by any path,
//!    symbolic link or hard link), a directory (or a name ending in `/`, `.` or `..`), an existing
//!    entry that is not a regular file (a device such as `/dev/null`, a FIFO, a socket), two
//!    outputs that are one file, and an existing regular file unless the caller passes `force`.
//! 2. The data is written to a [`PartialFile`]: a new, uniquely named file beside the destination
//!    (`.<name>.partial-<pid>-<n>`), created with `O_EXCL`, removed by `Drop` on every ending that
//!    unwinds or returns (errors, panics) unless it was committed.
//! 3. [`PartialFile::commit`] claims the destination atomically. Without `force` it never replaces
//!    anything: it hard-links the partial to the destination, which fails atomically if the name
//!    exists (on filesystems without hard links it creates the destination with `O_EXCL` and copies
//!    into it). If the name was taken between the check and the commit, the data is kept under the
//!    failed-run name and the error says where. With `force` the partial is synced and `rename`d
//!    over the destination, so a reader sees the old file or the new one, never a mixture.
//! 4. [`PartialFile::commit_failed`] keeps a failed run's data under the first free name of
//!    `<stem>.failed.<ext>`, `<stem>.failed.1.<ext>`, `<stem>.failed.2.<ext>`, ...
//!    ([`failed_name`]), each claimed atomically, so parallel failing runs keep one file each.
//!
//! A process killed by SIGKILL (or a power loss) leaves its partial behind; a process ended by
//! another signal does too unless its handler calls [`remove_partials_of_this_process`].
//!
//! ```
//! # fn main() -> Result<(), dfmav_log::output::OutputError> {
//! use std::io::Write as _;
//! use dfmav_log::output::{PartialFile, check_outputs};
//!
//! # let directory = tempfile::tempdir().unwrap();
//! let destination = directory.path().join("run.json");
//! check_outputs(&[], &[&destination], false)?;
//! let (partial, mut file) = PartialFile::create(&destination, false)?;
//! file.write_all(b"{}").unwrap();
//! drop(file);
//! assert_eq!(partial.commit()?, destination);
//! # Ok(())
//! # }
//! ```

use std::collections::BTreeSet;
use std::ffi::OsString;
use std::fmt;
use std::fs::{self, File, OpenOptions};
use std::io;
use std::path::{Component, Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Mutex, PoisonError};

mod partial;

pub use partial::{PartialFile, destination_of_partial, remove_partials_of_this_process};

/// How many numbered failed-run names (`<stem>.failed.<n>.<ext>`) are tried before giving up.
pub const MAX_FAILED_NAMES: u32 = 10_000;

/// How many partial names are tried when a stale partial of an earlier process with the same
/// process id is in the way.
const MAX_PARTIAL_ATTEMPTS: u32 = 1_000;

/// The `<n>` of the next partial name of this process.
static PARTIAL_COUNTER: AtomicU64 = AtomicU64::new(0);

/// What an existing directory entry is, when it is not a regular file.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum EntryKind {
    /// A character device (`/dev/null`, a terminal).
    CharacterDevice,
    /// A block device (a disk).
    BlockDevice,
    /// A FIFO (named pipe).
    Fifo,
    /// A Unix domain socket.
    Socket,
    /// Anything else that is neither a regular file nor a directory.
    Other,
}

impl fmt::Display for EntryKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::CharacterDevice => "a character device",
            Self::BlockDevice => "a block device",
            Self::Fifo => "a FIFO (named pipe)",
            Self::Socket => "a socket",
            Self::Other => "not a regular file",
        })
    }
}

/// Why an output was refused or could not be written.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum OutputError {
    /// An output path is the empty string.
    #[error("an output path is empty: name a file to write")]
    Empty,
    /// The output names a directory: an existing one, or a name ending in `/`, `.` or `..`.
    #[error("{}: is a directory; name a file to write", path.display())]
    Directory {
        /// The output as given.
        path: PathBuf,
    },
    /// The output exists and is not a regular file; replacing it (a device node, say) would
    /// destroy it.
    #[error("{}: exists and is {kind}; refusing to replace it with a file", path.display())]
    NotRegularFile {
        /// The output as given.
        path: PathBuf,
        /// What it is.
        kind: EntryKind,
    },
    /// The output is an input file, by the same path, a symbolic link or a hard link.
    #[error(
        "{}: is the input file {}; refusing to write over an input", output.display(), input.display()
    )]
    SameAsInput {
        /// The output as given.
        output: PathBuf,
        /// The input as given.
        input: PathBuf,
    },
    /// Two outputs of one command are the same file.
    #[error(
        "{} and {} are the same file; give each output its own name", first.display(), second.display()
    )]
    SameOutput {
        /// The first output as given.
        first: PathBuf,
        /// The second output as given.
        second: PathBuf,
    },
    /// The output exists and `force` was not given.
    #[error("{}: already exists; refusing to overwrite it without --force", path.display())]
    Exists {
        /// The output as given.
        path: PathBuf,
    },
    /// The destination appeared after the check, while the data was being written (another run
    /// with the same output, say). It was left alone; the data is kept under `kept`.
    #[error(
        "{} appeared while this run was writing (another run with the same output?); it was left alone and the data is kept in {}",
        path.display(), kept.display()
    )]
    Taken {
        /// The requested destination.
        path: PathBuf,
        /// Where the data went instead (a [`failed_name`]).
        kept: PathBuf,
    },
    /// Every failed-run name up to [`MAX_FAILED_NAMES`] is taken.
    #[error(
        "{}: no free name from {} to {}; remove old failed outputs", path.display(),
        failed_name(path, 0).display(), failed_name(path, MAX_FAILED_NAMES - 1).display()
    )]
    NoFreeName {
        /// The requested destination.
        path: PathBuf,
    },
    /// A file operation failed.
    #[error("{}: cannot {action}: {source}", path.display())]
    Io {
        /// The file operated on.
        path: PathBuf,
        /// What was being done, e.g. `"create its temporary file"`.
        action: &'static str,
        /// The error.
        source: io::Error,
    },
}

impl OutputError {
    fn io(path: &Path, action: &'static str) -> impl FnOnce(io::Error) -> Self {
        move |source| Self::Io {
            path: path.to_path_buf(),
            action,
            source,
        }
    }
}

/// Checks the outputs of one command against its inputs and each other, before anything runs.
///
/// Refuses (in this order, for each output): an empty path; a directory, or a name ending in `/`,
/// `.` or `..`; an existing entry that is not a regular file, even through a symbolic link (so
/// `-o /dev/null` is refused rather than replacing the device node); an output that is one of the
/// `inputs`, by any spelling, symbolic link or hard link; an output that is another output; and an
/// existing file unless `force` is set. Inputs that do not exist are not compared (opening them
/// fails later, with its own message).
///
/// The check is advisory for the existence rule: [`PartialFile::commit`] claims the name
/// atomically and never replaces a file that appeared meanwhile unless `force` is set.
///
/// # Errors
/// The first problem found, naming the output (and the input or other output it collides with).
pub fn check_outputs(inputs: &[&Path], outputs: &[&Path], force: bool) -> Result<(), OutputError> {
    let mut input_identities = Vec::with_capacity(inputs.len());
    for &input in inputs {
        if let Some(identity) = existing_identity(input)? {
            input_identities.push((input, identity));
        }
    }
    let mut output_identities: Vec<(&Path, Identity)> = Vec::with_capacity(outputs.len());
    for &output in outputs {
        // What the write will reach: through a missing directory (`nodir/../x`), the name
        // resolved as creating the directory and then opening the name will resolve it.
        let target = write_target(output)?;
        let entry = inspect(output, &target)?;
        let identity = identity(&target)?;
        if let Some((input, _)) = input_identities.iter().find(|(_, i)| *i == identity) {
            return Err(OutputError::SameAsInput {
                output: output.to_path_buf(),
                input: input.to_path_buf(),
            });
        }
        if let Some((first, _)) = output_identities.iter().find(|(_, i)| *i == identity) {
            return Err(OutputError::SameOutput {
                first: first.to_path_buf(),
                second: output.to_path_buf(),
            });
        }
        if entry == Entry::Replaceable && !force {
            return Err(OutputError::Exists {
                path: output.to_path_buf(),
            });
        }
        output_identities.push((output, identity));
    }
    Ok(())
}

/// Directories created for a command's outputs by [`create_parents`]. Dropped, it removes them
/// again, deepest first, each only if it is still empty: a command refused or failed after
/// creating them leaves no empty directory behind, and one that wrote its outputs keeps them
/// (a directory that holds anything is never removed).
#[derive(Debug, Default)]
#[must_use = "dropping CreatedDirs removes the directories it created if they are still empty"]
pub struct CreatedDirs(Vec<PathBuf>);

impl CreatedDirs {
    /// The directories created, outermost first.
    #[must_use]
    pub fn paths(&self) -> &[PathBuf] {
        &self.0
    }
}

impl Drop for CreatedDirs {
    fn drop(&mut self) {
        for dir in self.0.iter().rev() {
            // Fails, and so keeps the directory, when it is not empty.
            let _ = fs::remove_dir(dir);
        }
    }
}

/// Creates the missing parent directories of `outputs` (checked by [`check_outputs`] first, so
/// a refused command creates nothing), remembering each one it created.
///
/// # Errors
/// A directory that cannot be created (the ones created before it are removed again).
pub fn create_parents(outputs: &[&Path]) -> Result<CreatedDirs, OutputError> {
    let mut created = CreatedDirs::default();
    for output in outputs {
        let mut missing = Vec::new();
        let mut next = output.parent();
        while let Some(dir) = next.filter(|d| !d.as_os_str().is_empty()) {
            match fs::symlink_metadata(dir) {
                Ok(_) => break,
                Err(error) if error.kind() == io::ErrorKind::NotFound => {
                    missing.push(dir);
                    next = dir.parent();
                }
                Err(error) => return Err(OutputError::io(dir, "inspect")(error)),
            }
        }
        for dir in missing.into_iter().rev() {
            match fs::create_dir(dir) {
                Ok(()) => created.0.push(dir.to_path_buf()),
                // `nodir/..` exists once `nodir` does; another process may race us too.
                Err(error) if error.kind() == io::ErrorKind::AlreadyExists => {}
                Err(error) => return Err(OutputError::io(dir, "create the directory")(error)),
            }
        }
    }
    Ok(created)
}

/// The name a failed run's output gets: `<stem>.failed.<ext>` for `attempt` 0, then
/// `<stem>.failed.<attempt>.<ext>` (`run.mcap` -> `run.failed.mcap`, `run.failed.1.mcap`, ...;
/// `notes` -> `notes.failed`, `notes.failed.1`).
#[must_use]
pub fn failed_name(path: &Path, attempt: u32) -> PathBuf {
    let stem = path
        .file_stem()
        .map_or_else(|| OsString::from("output"), ToOwned::to_owned);
    let mut name = stem;
    name.push(".failed");
    if attempt > 0 {
        name.push(format!(".{attempt}"));
    }
    if let Some(extension) = path.extension() {
        name.push(".");
        name.push(extension);
    }
    path.with_file_name(name)
}

/// `true` when `candidate` is one of the names [`failed_name`] gives `log` (`<stem>.failed.<ext>`,
/// `<stem>.failed.<n>.<ext>`), in the same directory: another output must not take one of
/// them, or a failed run would keep its log over it.
#[must_use]
pub fn is_failed_name_of(candidate: &Path, log: &Path) -> bool {
    let directory = |p: &Path| {
        let parent = p.parent().filter(|d| !d.as_os_str().is_empty());
        let parent = parent.unwrap_or_else(|| Path::new("."));
        std::fs::canonicalize(parent).unwrap_or_else(|_| parent.to_path_buf())
    };
    let (Some(name), Some(stem)) = (
        candidate.file_name().and_then(|n| n.to_str()),
        log.file_stem().and_then(|s| s.to_str()),
    ) else {
        return false;
    };
    let Some(rest) = name.strip_prefix(&format!("{stem}.failed")) else {
        return false;
    };
    // What follows `.failed`: the extension (or nothing), after an optional `.<n>`.
    let rest = match log.extension().and_then(|e| e.to_str()) {
        Some(extension) => rest.strip_suffix(&format!(".{extension}")),
        None => Some(rest),
    };
    let digits = |n: &str| !n.is_empty() && n.bytes().all(|b| b.is_ascii_digit());
    let named = rest.is_some_and(|r| r.is_empty() || r.strip_prefix('.').is_some_and(digits));
    named && directory(candidate) == directory(log)
}

/// What an output's directory entry is, for writing.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Entry {
    /// Nothing by that name (a dangling symbolic link counts as replaceable: it is an entry).
    Free,
    /// A regular file, a symbolic link to one, or a dangling symbolic link.
    Replaceable,
}

/// The path a write to `output` reaches: `output` itself when it names an entry (the kernel
/// resolves it then); otherwise its deepest existing ancestor resolved, then the remaining
/// components applied lexically, which is what creating the missing directories and opening
/// the name will reach (`nodir/../run.toml` is `./run.toml`).
fn write_target(output: &Path) -> Result<PathBuf, OutputError> {
    match fs::symlink_metadata(output) {
        Ok(_) => Ok(output.to_path_buf()),
        Err(error) if error.kind() == io::ErrorKind::NotFound => resolve_free_name(output),
        Err(error) => Err(OutputError::io(output, "inspect")(error)),
    }
}

/// Checks an output's spelling, then what its write `target` ([`write_target`]) names:
/// `Free`, `Replaceable`, or an error.
fn inspect(output: &Path, target: &Path) -> Result<Entry, OutputError> {
    let bytes = output.as_os_str().as_encoded_bytes();
    if bytes.is_empty() {
        return Err(OutputError::Empty);
    }
    let last = bytes.rsplit(|&b| b == b'/').next().unwrap_or_default();
    if bytes.ends_with(b"/") || last == b"." || last == b".." || output.file_name().is_none() {
        return Err(OutputError::Directory {
            path: output.to_path_buf(),
        });
    }
    match fs::metadata(target) {
        Ok(metadata) if metadata.is_file() => Ok(Entry::Replaceable),
        Ok(metadata) if metadata.is_dir() => Err(OutputError::Directory {
            path: output.to_path_buf(),
        }),
        Ok(metadata) => Err(OutputError::NotRegularFile {
            path: output.to_path_buf(),
            kind: kind_of(metadata.file_type()),
        }),
        Err(error) if error.kind() == io::ErrorKind::NotFound => {
            match fs::symlink_metadata(target) {
                Ok(_) => Ok(Entry::Replaceable),
                Err(error) if error.kind() == io::ErrorKind::NotFound => Ok(Entry::Free),
                Err(error) => Err(OutputError::io(output, "inspect")(error)),
            }
        }
        Err(error) => Err(OutputError::io(output, "inspect")(error)),
    }
}

/// What a `rename` over `destination` would replace, if that is not allowed: the entry itself
/// (not the target of a symbolic link, which a rename replaces as a link).
fn inspect_entry(destination: &Path) -> Result<Option<EntryKind>, OutputError> {
    match fs::symlink_metadata(destination) {
        Ok(metadata) if metadata.is_dir() => Err(OutputError::Directory {
            path: destination.to_path_buf(),
        }),
        Ok(metadata) if metadata.is_file() || metadata.file_type().is_symlink() => Ok(None),
        Ok(metadata) => Ok(Some(kind_of(metadata.file_type()))),
        Err(error) if error.kind() == io::ErrorKind::NotFound => Ok(None),
        Err(error) => Err(OutputError::io(destination, "inspect")(error)),
    }
}

#[cfg(unix)]
fn kind_of(file_type: fs::FileType) -> EntryKind {
    use std::os::unix::fs::FileTypeExt as _;
    if file_type.is_char_device() {
        EntryKind::CharacterDevice
    } else if file_type.is_block_device() {
        EntryKind::BlockDevice
    } else if file_type.is_fifo() {
        EntryKind::Fifo
    } else if file_type.is_socket() {
        EntryKind::Socket
    } else {
        EntryKind::Other
    }
}

#[cfg(not(unix))]
fn kind_of(_file_type: fs::FileType) -> EntryKind {
    EntryKind::Other
}

/// Which file a path is: an existing file by device and inode (so hard links and symbolic links
/// compare equal), a free name by its resolved absolute path.
#[derive(Clone, Debug, PartialEq, Eq)]
enum Identity {
    /// An existing file (symbolic links followed).
    File {
        /// Device number.
        device: u64,
        /// Inode number.
        inode: u64,
    },
    /// A name with no file behind it (or a dangling symbolic link).
    Name(PathBuf),
}

fn identity(path: &Path) -> Result<Identity, OutputError> {
    match existing_identity(path)? {
        Some(identity) => Ok(identity),
        None => Ok(Identity::Name(resolve_free_name(path)?)),
    }
}

/// The identity of the file `path` names, following symbolic links, or `None` if there is none.
fn existing_identity(path: &Path) -> Result<Option<Identity>, OutputError> {
    match fs::metadata(path) {
        Ok(metadata) => Ok(Some(file_identity(path, &metadata)?)),
        Err(error) if error.kind() == io::ErrorKind::NotFound => Ok(None),
        Err(error) => Err(OutputError::io(path, "inspect")(error)),
    }
}

#[cfg(unix)]
fn file_identity(_path: &Path, metadata: &fs::Metadata) -> Result<Identity, OutputError> {
    use std::os::unix::fs::MetadataExt as _;
    Ok(Identity::File {
        device: metadata.dev(),
        inode: metadata.ino(),
    })
}

#[cfg(not(unix))]
fn file_identity(path: &Path, _metadata: &fs::Metadata) -> Result<Identity, OutputError> {
    fs::canonicalize(path)
        .map(Identity::Name)
        .map_err(OutputError::io(path, "resolve"))
}

/// The absolute path of a name that does not exist: its deepest existing ancestor resolved
/// (symbolic links included), then the remaining components, whose `..` can be applied
/// lexically because nothing below that ancestor exists to be a link.
fn resolve_free_name(path: &Path) -> Result<PathBuf, OutputError> {
    let absolute = if path.is_absolute() {
        path.to_path_buf()
    } else {
        std::env::current_dir()
            .map_err(OutputError::io(path, "find the current directory for"))?
            .join(path)
    };
    let components: Vec<Component<'_>> = absolute.components().collect();
    let (mut resolved, rest) = (0..=components.len())
        .rev()
        .find_map(|existing| {
            let (prefix, rest) = components.split_at_checked(existing)?;
            let prefix: PathBuf = prefix.iter().collect();
            fs::canonicalize(&prefix)
                .ok()
                .map(|resolved| (resolved, rest))
        })
        .unwrap_or_else(|| (PathBuf::new(), components.as_slice()));
    for component in rest {
        match component {
            Component::ParentDir => {
                resolved.pop();
            }
            Component::Normal(name) => resolved.push(name),
            Component::CurDir | Component::RootDir | Component::Prefix(_) => {}
        }
    }
    Ok(resolved)
}

#[cfg(test)]
mod tests {
    use super::partial::{Claim, claim, live_partials};
    use super::*;

    #[test]
    fn is_failed_name_of_is_the_inverse_of_failed_name() {
        for log in ["logs/run.mcap", "run.mcap", "notes", "a.tar.gz"] {
            let log = Path::new(log);
            for attempt in [0, 1, 2, 17] {
                assert!(
                    is_failed_name_of(&failed_name(log, attempt), log),
                    "{log:?} {attempt}"
                );
            }
        }
        let log = Path::new("logs/run.mcap");
        for other in [
            "logs/run.mcap",
            "logs/run.failed.json",
            "logs/run.failed.x.mcap",
            "logs/run.failed..mcap",
            "logs/other.failed.mcap",
            "elsewhere/run.failed.mcap",
        ] {
            assert!(!is_failed_name_of(Path::new(other), log), "{other}");
        }
    }

    #[test]
    fn failed_names_follow_the_rule() {
        let path = Path::new("logs/run.mcap");
        assert_eq!(failed_name(path, 0), Path::new("logs/run.failed.mcap"));
        assert_eq!(failed_name(path, 1), Path::new("logs/run.failed.1.mcap"));
        assert_eq!(failed_name(path, 12), Path::new("logs/run.failed.12.mcap"));
        assert_eq!(
            failed_name(Path::new("notes"), 0),
            Path::new("notes.failed")
        );
        assert_eq!(
            failed_name(Path::new("notes"), 2),
            Path::new("notes.failed.2")
        );
        assert_eq!(
            failed_name(Path::new("a.tar.gz"), 1),
            Path::new("a.tar.failed.1.gz")
        );
    }

    #[test]
    fn partial_names_lead_back_to_their_destination() {
        let partial = Path::new("logs/.run.mcap.partial-4242-7");
        assert_eq!(
            destination_of_partial(partial).unwrap(),
            Path::new("logs/run.mcap")
        );
        let older = Path::new(".run.mcap.partial-4242");
        assert_eq!(
            destination_of_partial(older).unwrap(),
            Path::new("run.mcap")
        );
        for other in [
            "run.mcap",
            ".run.mcap",
            ".partial-1",
            ".run.partial-x",
            "run.partial-1",
        ] {
            assert_eq!(destination_of_partial(Path::new(other)), None, "{other}");
        }
    }

    #[test]
    fn spelling_of_a_directory_is_refused() {
        for path in ["", "out/", ".", "..", "logs/.", "logs/..", "/"] {
            let error = inspect(Path::new(path), Path::new(path)).unwrap_err();
            assert!(
                matches!(error, OutputError::Directory { .. } | OutputError::Empty),
                "{path:?}: {error}"
            );
        }
    }

    #[test]
    fn free_names_resolve_through_dot_dot_and_links() {
        let directory = tempfile::tempdir().unwrap();
        let real = directory.path().join("real");
        fs::create_dir(&real).unwrap();
        #[cfg(unix)]
        std::os::unix::fs::symlink(&real, directory.path().join("link")).unwrap();
        let a = resolve_free_name(&real.join("out.mcap")).unwrap();
        let b = resolve_free_name(&directory.path().join("link/new/../out.mcap")).unwrap();
        assert_eq!(a, b);
    }

    #[test]
    fn fallback_copy_claims_the_name_when_links_are_unsupported() {
        let directory = tempfile::tempdir().unwrap();
        let partial = directory.path().join(".x.partial");
        let destination = directory.path().join("x.mcap");
        fs::write(&partial, b"data").unwrap();
        let unsupported = |_: &Path, _: &Path| Err(io::Error::from(io::ErrorKind::Unsupported));
        claim(&partial, &destination, unsupported).unwrap();
        assert_eq!(fs::read(&destination).unwrap(), b"data");
        // The copy claims with O_EXCL: a second claim finds the name taken.
        assert!(matches!(
            claim(&partial, &destination, unsupported),
            Err(Claim::Taken)
        ));
        assert_eq!(fs::read(&destination).unwrap(), b"data");
    }

    #[test]
    fn failed_copy_removes_the_half_written_destination() {
        let directory = tempfile::tempdir().unwrap();
        let missing = directory.path().join(".gone.partial");
        let destination = directory.path().join("x.mcap");
        let unsupported = |_: &Path, _: &Path| Err(io::Error::from(io::ErrorKind::Unsupported));
        assert!(matches!(
            claim(&missing, &destination, unsupported),
            Err(Claim::Failed(OutputError::Io { .. }))
        ));
        assert!(!destination.exists());
    }

    #[test]
    fn committed_and_dropped_partials_leave_the_registry() {
        let directory = tempfile::tempdir().unwrap();
        let (kept, file) = PartialFile::create(&directory.path().join("a"), false).unwrap();
        drop(file);
        let kept_path = kept.path().to_path_buf();
        assert!(live_partials().contains(&kept_path));
        kept.commit().unwrap();
        assert!(!live_partials().contains(&kept_path));
        let (dropped, _file) = PartialFile::create(&directory.path().join("b"), false).unwrap();
        let dropped_path = dropped.path().to_path_buf();
        drop(dropped);
        assert!(!live_partials().contains(&dropped_path));
        assert!(!dropped_path.exists());
    }
}
