//! Files written beside their destination and claimed atomically ([`PartialFile`]), and the
//! names they take.

#[allow(clippy::wildcard_imports)]
use super::*;

/// The destination a [`PartialFile`]'s temporary file was for, read from its name
/// (`logs/.run.mcap.partial-<pid>-<n>` -> `logs/run.mcap`), or `None` for any other name.
#[must_use]
pub fn destination_of_partial(path: &Path) -> Option<PathBuf> {
    let name = path.file_name()?.to_str()?;
    let (base, suffix) = name.strip_prefix('.')?.rsplit_once(".partial-")?;
    let numbered = !suffix.is_empty() && suffix.bytes().all(|b| b.is_ascii_digit() || b == b'-');
    (numbered && !base.is_empty()).then(|| path.with_file_name(base))
}

/// A file being written beside its destination, removed unless committed.
///
/// Created by [`PartialFile::create`], which hands back the open [`File`] separately so a
/// `BufWriter` or an MCAP writer (on another thread, say) can own it while this guard stays
/// with the caller. Close (drop) or flush that file before committing: the commit works on the
/// name, not on the handle.
///
/// Dropping the guard without a commit removes the partial: an error return or a panic leaves
/// nothing behind.
#[derive(Debug)]
#[must_use = "dropping a PartialFile removes what was written; commit it"]
pub struct PartialFile {
    /// The temporary file, `.<name>.partial-<pid>-<n>` beside the destination.
    partial: PathBuf,
    /// Where the data goes on [`Self::commit`].
    destination: PathBuf,
    /// Whether [`Self::commit`] may replace an existing regular file.
    force: bool,
    /// The data has its final name (or the partial was removed): nothing left to clean up.
    settled: bool,
}

impl PartialFile {
    /// Creates a new temporary file beside `destination` (same directory, so the final link or
    /// rename is atomic), with `O_EXCL` and a name unique to this process and call.
    ///
    /// Checks `destination` as [`check_outputs`] does (without inputs): a directory, a device, a
    /// FIFO or a socket is refused, and so is an existing file unless `force` is set. The
    /// directory must exist.
    ///
    /// # Errors
    /// A refused destination, or the temporary file could not be created.
    pub fn create(destination: &Path, force: bool) -> Result<(Self, File), OutputError> {
        check_outputs(&[], &[destination], force)?;
        let name = destination
            .file_name()
            .ok_or_else(|| OutputError::Directory {
                path: destination.to_path_buf(),
            })?
            .to_string_lossy()
            .into_owned();
        let directory = match destination.parent() {
            Some(parent) if !parent.as_os_str().is_empty() => parent,
            _ => Path::new("."),
        };
        let mut attempts = 0;
        loop {
            let n = PARTIAL_COUNTER.fetch_add(1, Ordering::Relaxed);
            let partial = directory.join(format!(".{name}.partial-{}-{n}", std::process::id()));
            match OpenOptions::new()
                .write(true)
                .create_new(true)
                .open(&partial)
            {
                Ok(file) => {
                    live_partials().insert(partial.clone());
                    let guard = Self {
                        partial,
                        destination: destination.to_path_buf(),
                        force,
                        settled: false,
                    };
                    return Ok((guard, file));
                }
                Err(error)
                    if error.kind() == io::ErrorKind::AlreadyExists
                        && attempts < MAX_PARTIAL_ATTEMPTS =>
                {
                    attempts += 1;
                }
                Err(error) => {
                    return Err(OutputError::io(destination, "create its temporary file")(
                        error,
                    ));
                }
            }
        }
    }

    /// The temporary file's path.
    #[must_use]
    pub fn path(&self) -> &Path {
        &self.partial
    }

    /// The destination [`Self::commit`] claims.
    #[must_use]
    pub fn destination(&self) -> &Path {
        &self.destination
    }

    /// Claims the destination and returns it.
    ///
    /// Without `force`, the name is claimed atomically and never replaces anything: if it was
    /// created after the check, the data is kept under the first free [`failed_name`] and the
    /// error is [`OutputError::Taken`], naming it. With `force`, the partial is synced to disk and
    /// renamed over the destination (atomic: readers see the old file or the new one); a
    /// destination that became a directory, device, FIFO or socket meanwhile is still refused.
    ///
    /// # Errors
    /// [`OutputError::Taken`] (data kept elsewhere), a refused destination, or a failed file
    /// operation (the partial is then removed).
    pub fn commit(mut self) -> Result<PathBuf, OutputError> {
        let partial = self.partial.clone();
        let destination = self.destination.clone();
        if self.force {
            let entry = inspect_entry(&destination)?;
            if let Some(kind) = entry {
                return Err(OutputError::NotRegularFile {
                    path: destination,
                    kind,
                });
            }
            File::open(&partial)
                .and_then(|file| file.sync_all())
                .map_err(OutputError::io(&partial, "sync the temporary file"))?;
            fs::rename(&partial, &destination).map_err(OutputError::io(
                &destination,
                "move the temporary file into place",
            ))?;
            self.forget_partial();
            return Ok(destination);
        }
        match claim(&partial, &destination, hard_link) {
            Ok(()) => {
                self.remove_partial();
                Ok(destination)
            }
            Err(Claim::Taken) => {
                let kept = self.claim_failed_name(&partial)?;
                Err(OutputError::Taken {
                    path: destination,
                    kept,
                })
            }
            Err(Claim::Failed(error)) => Err(error),
        }
    }

    /// Keeps the data under the first free failed-run name ([`failed_name`]) and returns it.
    /// Never replaces anything, whatever `force` was: each name is claimed atomically, so
    /// parallel failing runs keep one file each.
    ///
    /// # Errors
    /// [`OutputError::NoFreeName`], or a failed file operation (the partial is then removed).
    pub fn commit_failed(mut self) -> Result<PathBuf, OutputError> {
        let partial = self.partial.clone();
        self.claim_failed_name(&partial)
    }

    fn claim_failed_name(&mut self, partial: &Path) -> Result<PathBuf, OutputError> {
        for attempt in 0..MAX_FAILED_NAMES {
            let candidate = failed_name(&self.destination, attempt);
            match claim(partial, &candidate, hard_link) {
                Ok(()) => {
                    self.remove_partial();
                    return Ok(candidate);
                }
                Err(Claim::Taken) => {}
                Err(Claim::Failed(error)) => return Err(error),
            }
        }
        Err(OutputError::NoFreeName {
            path: self.destination.clone(),
        })
    }

    /// Removes the partial: after the data got another name (a hard link or a copy), where a
    /// failure only leaves a second link, or on drop.
    fn remove_partial(&mut self) {
        if !std::mem::replace(&mut self.settled, true) {
            let _ = fs::remove_file(&self.partial);
            live_partials().remove(&self.partial);
        }
    }

    /// Forgets the partial after it was renamed into place.
    fn forget_partial(&mut self) {
        if !std::mem::replace(&mut self.settled, true) {
            live_partials().remove(&self.partial);
        }
    }
}

impl Drop for PartialFile {
    fn drop(&mut self) {
        self.remove_partial();
    }
}

/// Removes the temporary files of this process's uncommitted [`PartialFile`]s and returns how
/// many there were.
///
/// For a SIGINT/SIGTERM handler (run on its own thread, as the `ctrlc` and `signal-hook` crates
/// do) that exits the process right after: those signals end the process without unwinding, so
/// no `Drop` runs.
pub fn remove_partials_of_this_process() -> usize {
    let mut live = live_partials();
    let count = live.len();
    for partial in live.iter() {
        let _ = fs::remove_file(partial);
    }
    live.clear();
    count
}

pub(super) fn live_partials() -> std::sync::MutexGuard<'static, BTreeSet<PathBuf>> {
    static LIVE: Mutex<BTreeSet<PathBuf>> = Mutex::new(BTreeSet::new());
    LIVE.lock().unwrap_or_else(PoisonError::into_inner)
}

/// Why a name could not be claimed.
#[derive(Debug)]
pub(super) enum Claim {
    /// The name exists.
    Taken,
    /// Another failure.
    Failed(OutputError),
}

pub(super) fn hard_link(original: &Path, link: &Path) -> io::Result<()> {
    fs::hard_link(original, link)
}

/// Gives the data of `partial` the name `destination` if that name is free, atomically.
///
/// `link` is tried first (a hard link: atomic, fails with `AlreadyExists` if the name exists).
/// If it fails otherwise (a filesystem without hard links: FAT, some FUSE and network mounts),
/// the name is claimed with `O_EXCL` and the data copied into it; a failed copy removes the
/// half-written destination.
pub(super) fn claim(
    partial: &Path,
    destination: &Path,
    link: impl FnOnce(&Path, &Path) -> io::Result<()>,
) -> Result<(), Claim> {
    match link(partial, destination) {
        Ok(()) => return Ok(()),
        Err(error) if error.kind() == io::ErrorKind::AlreadyExists => return Err(Claim::Taken),
        Err(_) => {}
    }
    let mut target = match OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(destination)
    {
        Ok(target) => target,
        Err(error) if error.kind() == io::ErrorKind::AlreadyExists => return Err(Claim::Taken),
        Err(error) => {
            return Err(Claim::Failed(OutputError::io(destination, "create")(error)));
        }
    };
    let copied = File::open(partial)
        .and_then(|mut source| io::copy(&mut source, &mut target))
        .and_then(|_| target.sync_all());
    if let Err(error) = copied {
        drop(target);
        // The name was claimed by this call (O_EXCL): the half-written copy is ours to remove.
        let _ = fs::remove_file(destination);
        return Err(Claim::Failed(OutputError::io(
            destination,
            "copy the temporary file into place",
        )(error)));
    }
    Ok(())
}
