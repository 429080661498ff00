//! Outputs that never destroy data: refusals before a run, atomic claims, failed-run names,
//! cleanup of temporary files.

use std::fs;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Barrier};
use std::time::{Duration, Instant};

use dfmav_log::output::{
    EntryKind, OutputError, PartialFile, check_outputs, failed_name,
    remove_partials_of_this_process,
};

/// The environment variable that turns [`child_worker`] into a worker process.
const CHILD_ROLE: &str = "DFMAV_OUTPUT_TEST_CHILD";

fn partials_in(directory: &Path) -> Vec<PathBuf> {
    fs::read_dir(directory)
        .unwrap()
        .map(|entry| entry.unwrap().path())
        .filter(|path| path.to_string_lossy().contains(".partial-"))
        .collect()
}

fn write_partial(destination: &Path, force: bool, contents: &[u8]) -> PartialFile {
    let (partial, mut file) = PartialFile::create(destination, force).unwrap();
    file.write_all(contents).unwrap();
    partial
}

#[test]
fn an_output_that_is_an_input_is_refused_by_any_name() {
    let directory = tempfile::tempdir().unwrap();
    let input = directory.path().join("in.mcap");
    fs::write(&input, b"input").unwrap();
    let symlink = directory.path().join("symlink.mcap");
    std::os::unix::fs::symlink(&input, &symlink).unwrap();
    let hard_link = directory.path().join("hard.mcap");
    fs::hard_link(&input, &hard_link).unwrap();
    let spelled = directory.path().join(".").join("in.mcap");
    for output in [&input, &spelled, &symlink, &hard_link] {
        for force in [false, true] {
            let error = check_outputs(&[&input], &[output], force).unwrap_err();
            assert!(
                matches!(&error, OutputError::SameAsInput { output: o, input: i } if o == output && i == &input),
                "{}: {error}",
                output.display()
            );
            assert!(
                error
                    .to_string()
                    .contains("refusing to write over an input")
            );
        }
    }
    assert_eq!(fs::read(&input).unwrap(), b"input");
}

#[test]
fn a_directory_is_refused_however_it_is_spelled() {
    let directory = tempfile::tempdir().unwrap();
    let existing = directory.path().join("logs");
    fs::create_dir(&existing).unwrap();
    let trailing = PathBuf::from(format!("{}/", directory.path().join("new").display()));
    let linked = directory.path().join("link-to-logs");
    std::os::unix::fs::symlink(&existing, &linked).unwrap();
    for output in [
        existing.clone(),
        trailing,
        linked,
        PathBuf::from("."),
        PathBuf::from(".."),
        existing.join("."),
        existing.join(".."),
    ] {
        for force in [false, true] {
            let error = check_outputs(&[], &[&output], force).unwrap_err();
            assert!(
                matches!(error, OutputError::Directory { .. }),
                "{}: {error}",
                output.display()
            );
        }
    }
    assert!(matches!(
        check_outputs(&[], &[Path::new("")], true),
        Err(OutputError::Empty)
    ));
}

#[test]
fn a_device_is_refused_and_left_a_device() {
    use std::os::unix::fs::FileTypeExt as _;
    let null = Path::new("/dev/null");
    for force in [false, true] {
        let error = check_outputs(&[], &[null], force).unwrap_err();
        assert!(
            matches!(
                error,
                OutputError::NotRegularFile {
                    kind: EntryKind::CharacterDevice,
                    ..
                }
            ),
            "{error}"
        );
        assert_eq!(
            error.to_string(),
            "/dev/null: exists and is a character device; refusing to replace it with a file"
        );
        assert!(PartialFile::create(null, force).is_err());
    }
    // Through a symbolic link too.
    let directory = tempfile::tempdir().unwrap();
    let link = directory.path().join("null.mcap");
    std::os::unix::fs::symlink(null, &link).unwrap();
    assert!(matches!(
        check_outputs(&[], &[&link], true),
        Err(OutputError::NotRegularFile { .. })
    ));
    assert!(fs::metadata(null).unwrap().file_type().is_char_device());
    assert!(partials_in(Path::new("/dev")).is_empty());
}

#[test]
fn a_fifo_and_a_socket_are_refused() {
    let directory = tempfile::tempdir().unwrap();
    let fifo = directory.path().join("pipe.mcap");
    let status = Command::new("mkfifo").arg(&fifo).status().unwrap();
    assert!(status.success());
    let socket = directory.path().join("socket.mcap");
    let _listener = std::os::unix::net::UnixListener::bind(&socket).unwrap();
    for (output, kind) in [(&fifo, EntryKind::Fifo), (&socket, EntryKind::Socket)] {
        for force in [false, true] {
            // Never opened: a FIFO with no writer would block an open for reading or writing.
            let error = check_outputs(&[], &[output], force).unwrap_err();
            assert!(
                matches!(error, OutputError::NotRegularFile { kind: k, .. } if k == kind),
                "{error}"
            );
            assert!(PartialFile::create(output, force).is_err());
        }
    }
    assert!(partials_in(directory.path()).is_empty());
}

#[test]
fn two_outputs_that_are_one_file_are_refused() {
    let directory = tempfile::tempdir().unwrap();
    let existing = directory.path().join("out.mcap");
    fs::write(&existing, b"old").unwrap();
    let symlink = directory.path().join("alias.mcap");
    std::os::unix::fs::symlink(&existing, &symlink).unwrap();
    let hard_link = directory.path().join("hard.mcap");
    fs::hard_link(&existing, &hard_link).unwrap();
    let sub = directory.path().join("sub");
    fs::create_dir(&sub).unwrap();
    let sub_link = directory.path().join("sub-link");
    std::os::unix::fs::symlink(&sub, &sub_link).unwrap();
    let new = directory.path().join("new.json");
    let pairs: [(PathBuf, PathBuf); 6] = [
        (existing.clone(), existing.clone()),
        (existing.clone(), symlink),
        (existing.clone(), hard_link),
        (new.clone(), new.clone()),
        (new.clone(), sub.join("..").join("new.json")),
        (sub.join("a.json"), sub_link.join("a.json")),
    ];
    for (first, second) in &pairs {
        let error = check_outputs(&[], &[first, second], true).unwrap_err();
        assert!(
            matches!(&error, OutputError::SameOutput { first: f, second: s } if f == first && s == second),
            "{} and {}: {error}",
            first.display(),
            second.display()
        );
    }
    check_outputs(&[], &[&new, &sub.join("new.json")], false).unwrap();
}

#[test]
fn an_existing_file_needs_force() {
    let directory = tempfile::tempdir().unwrap();
    let existing = directory.path().join("out.mcap");
    fs::write(&existing, b"old").unwrap();
    let error = check_outputs(&[], &[&existing], false).unwrap_err();
    assert!(matches!(error, OutputError::Exists { .. }), "{error}");
    assert!(
        error
            .to_string()
            .ends_with("already exists; refusing to overwrite it without --force")
    );
    assert!(PartialFile::create(&existing, false).is_err());
    check_outputs(&[], &[&existing], true).unwrap();
    let partial = write_partial(&existing, true, b"new");
    assert_eq!(partial.commit().unwrap(), existing);
    assert_eq!(fs::read(&existing).unwrap(), b"new");
    // A dangling symbolic link is an entry too.
    let dangling = directory.path().join("dangling.mcap");
    std::os::unix::fs::symlink(directory.path().join("nowhere"), &dangling).unwrap();
    assert!(matches!(
        check_outputs(&[], &[&dangling], false),
        Err(OutputError::Exists { .. })
    ));
    assert!(partials_in(directory.path()).is_empty());
}

#[test]
fn a_name_taken_after_the_check_is_left_alone_and_the_data_kept() {
    let directory = tempfile::tempdir().unwrap();
    let destination = directory.path().join("run.mcap");
    check_outputs(&[], &[&destination], false).unwrap();
    let partial = write_partial(&destination, false, b"ours");
    fs::write(&destination, b"theirs").unwrap();
    let error = partial.commit().unwrap_err();
    let OutputError::Taken { path, kept } = &error else {
        panic!("{error}");
    };
    assert_eq!(path, &destination);
    assert_eq!(kept, &directory.path().join("run.failed.mcap"));
    assert_eq!(fs::read(&destination).unwrap(), b"theirs");
    assert_eq!(fs::read(kept).unwrap(), b"ours");
    assert!(error.to_string().contains("the data is kept in"));
    assert!(partials_in(directory.path()).is_empty());
}

#[test]
fn commit_with_force_replaces_atomically() {
    let directory = tempfile::tempdir().unwrap();
    let destination = directory.path().join("summary.json");
    let old = vec![b'o'; 256 << 10];
    let new = vec![b'n'; 256 << 10];
    fs::write(&destination, &old).unwrap();
    let done = Arc::new(AtomicBool::new(false));
    let reader = {
        let (destination, done) = (destination.clone(), Arc::clone(&done));
        let (old, new) = (old.clone(), new.clone());
        std::thread::spawn(move || {
            let mut reads = 0_u32;
            while !done.load(Ordering::Relaxed) {
                let contents = fs::read(&destination).unwrap();
                assert!(contents == old || contents == new, "a mixture was seen");
                reads += 1;
            }
            reads
        })
    };
    for round in 0..40 {
        let contents = if round % 2 == 0 { &new } else { &old };
        let partial = write_partial(&destination, true, contents);
        assert_eq!(partial.commit().unwrap(), destination);
    }
    done.store(true, Ordering::Relaxed);
    assert!(reader.join().unwrap() > 0);
    assert!(partials_in(directory.path()).is_empty());
}

#[test]
fn parallel_failing_threads_keep_one_file_each() {
    let directory = tempfile::tempdir().unwrap();
    let destination = directory.path().join("run.mcap");
    let threads = 8;
    let barrier = Arc::new(Barrier::new(threads));
    let handles: Vec<_> = (0..threads)
        .map(|thread| {
            let (destination, barrier) = (destination.clone(), Arc::clone(&barrier));
            std::thread::spawn(move || {
                let partial = write_partial(&destination, false, format!("{thread}").as_bytes());
                barrier.wait();
                (thread, partial.commit_failed().unwrap())
            })
        })
        .collect();
    let mut kept: Vec<(usize, PathBuf)> = handles.into_iter().map(|h| h.join().unwrap()).collect();
    kept.sort_by(|a, b| a.1.cmp(&b.1));
    let mut names: Vec<PathBuf> = kept.iter().map(|(_, path)| path.clone()).collect();
    names.dedup();
    assert_eq!(names.len(), threads);
    let mut expected: Vec<PathBuf> = (0..threads as u32)
        .map(|n| failed_name(&destination, n))
        .collect();
    expected.sort();
    assert_eq!(names, expected);
    for (thread, path) in &kept {
        assert_eq!(fs::read_to_string(path).unwrap(), thread.to_string());
    }
    assert!(!destination.exists());
    assert!(partials_in(directory.path()).is_empty());
}

#[test]
fn parallel_commits_to_one_name_keep_every_file() {
    let directory = tempfile::tempdir().unwrap();
    let destination = directory.path().join("run.mcap");
    let threads = 8;
    let barrier = Arc::new(Barrier::new(threads));
    let handles: Vec<_> = (0..threads)
        .map(|thread| {
            let (destination, barrier) = (destination.clone(), Arc::clone(&barrier));
            std::thread::spawn(move || {
                let partial = write_partial(&destination, false, format!("{thread}").as_bytes());
                barrier.wait();
                (thread, partial.commit())
            })
        })
        .collect();
    let mut winners = 0;
    let mut contents = Vec::new();
    for (thread, result) in handles.into_iter().map(|h| h.join().unwrap()) {
        let path = match result {
            Ok(path) => {
                winners += 1;
                path
            }
            Err(OutputError::Taken { kept, .. }) => kept,
            Err(error) => panic!("{error}"),
        };
        contents.push((thread, fs::read_to_string(&path).unwrap()));
    }
    assert_eq!(winners, 1);
    for (thread, text) in contents {
        assert_eq!(text, thread.to_string());
    }
    assert_eq!(fs::read_dir(directory.path()).unwrap().count(), threads);
    assert!(partials_in(directory.path()).is_empty());
}

#[test]
fn parallel_failing_processes_keep_one_file_each() {
    let directory = tempfile::tempdir().unwrap();
    let destination = directory.path().join("run.mcap");
    let go = directory.path().join("go");
    let processes = 6;
    let children: Vec<_> = (0..processes)
        .map(|_| {
            Command::new(std::env::current_exe().unwrap())
                .args(["--exact", "child_worker", "--nocapture", "--test-threads=1"])
                .env(CHILD_ROLE, "fail")
                .env("DFMAV_OUTPUT_TEST_DESTINATION", &destination)
                .env("DFMAV_OUTPUT_TEST_GO", &go)
                .stdout(Stdio::null())
                .spawn()
                .unwrap()
        })
        .collect();
    // Let every child create its partial before any commits.
    let deadline = Instant::now() + Duration::from_secs(60);
    while partials_in(directory.path()).len() < processes && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(5));
    }
    fs::write(&go, b"").unwrap();
    for mut child in children {
        assert!(child.wait().unwrap().success());
    }
    fs::remove_file(&go).unwrap();
    let mut names: Vec<PathBuf> = fs::read_dir(directory.path())
        .unwrap()
        .map(|entry| entry.unwrap().path())
        .collect();
    names.sort();
    let mut expected: Vec<PathBuf> = (0..processes as u32)
        .map(|n| failed_name(&destination, n))
        .collect();
    expected.sort();
    assert_eq!(names, expected);
    let mut writers: Vec<String> = names
        .iter()
        .map(|name| fs::read_to_string(name).unwrap())
        .collect();
    writers.sort();
    writers.dedup();
    assert_eq!(writers.len(), processes, "each process's data is kept");
}

#[test]
fn a_signal_handler_can_remove_the_partials() {
    let directory = tempfile::tempdir().unwrap();
    let status = Command::new(std::env::current_exe().unwrap())
        .args(["--exact", "child_worker", "--nocapture", "--test-threads=1"])
        .env(CHILD_ROLE, "interrupted")
        .env(
            "DFMAV_OUTPUT_TEST_DESTINATION",
            directory.path().join("run.mcap"),
        )
        .stdout(Stdio::null())
        .status()
        .unwrap();
    assert!(status.success());
    assert_eq!(fs::read_dir(directory.path()).unwrap().count(), 0);
}

/// A worker process for the tests above; passes trivially when run as a test.
#[test]
fn child_worker() {
    let Ok(role) = std::env::var(CHILD_ROLE) else {
        return;
    };
    let destination = PathBuf::from(std::env::var_os("DFMAV_OUTPUT_TEST_DESTINATION").unwrap());
    match role.as_str() {
        "fail" => {
            let go = PathBuf::from(std::env::var_os("DFMAV_OUTPUT_TEST_GO").unwrap());
            let partial = write_partial(
                &destination,
                false,
                std::process::id().to_string().as_bytes(),
            );
            while !go.exists() {
                std::thread::sleep(Duration::from_millis(1));
            }
            partial.commit_failed().unwrap();
        }
        "interrupted" => {
            let first = write_partial(&destination, false, b"1");
            let second = write_partial(&destination.with_extension("json"), false, b"2");
            assert_eq!(remove_partials_of_this_process(), 2);
            assert!(!first.path().exists() && !second.path().exists());
            // As a handler would: exit without unwinding.
            std::process::exit(0);
        }
        other => panic!("unknown role {other}"),
    }
}

#[test]
fn an_uncommitted_partial_is_removed_on_drop_error_and_panic() {
    let directory = tempfile::tempdir().unwrap();
    let destination = directory.path().join("run.mcap");

    let partial = write_partial(&destination, false, b"dropped");
    let path = partial.path().to_path_buf();
    assert!(path.exists());
    assert_eq!(path.parent(), Some(directory.path()));
    drop(partial);
    assert!(!path.exists());

    fn failing_run(destination: &Path) -> Result<(), OutputError> {
        let (_partial, _file) = PartialFile::create(destination, false)?;
        Err(OutputError::Empty)
    }
    assert!(failing_run(&destination).is_err());

    let outcome = std::panic::catch_unwind(|| {
        let (_partial, mut file) = PartialFile::create(&destination, false).unwrap();
        file.write_all(b"half").unwrap();
        panic!("the simulation panicked");
    });
    assert!(outcome.is_err());

    // The file can also move to another thread while the guard stays here.
    let (partial, file) = PartialFile::create(&destination, false).unwrap();
    std::thread::spawn(move || {
        let mut file = std::io::BufWriter::new(file);
        file.write_all(b"from a writer thread").unwrap();
    })
    .join()
    .unwrap();
    assert_eq!(partial.commit().unwrap(), destination);
    assert_eq!(fs::read(&destination).unwrap(), b"from a writer thread");

    let names: Vec<PathBuf> = fs::read_dir(directory.path())
        .unwrap()
        .map(|entry| entry.unwrap().path())
        .collect();
    assert_eq!(names, [destination]);
}

#[test]
fn partial_names_are_unique_and_hidden_beside_the_destination() {
    let directory = tempfile::tempdir().unwrap();
    let destination = directory.path().join("run.mcap");
    let a = write_partial(&destination, false, b"a");
    let b = write_partial(&destination, false, b"b");
    assert_ne!(a.path(), b.path());
    for partial in [&a, &b] {
        let name = partial
            .path()
            .file_name()
            .unwrap()
            .to_string_lossy()
            .into_owned();
        assert!(name.starts_with(".run.mcap.partial-"), "{name}");
        assert_eq!(
            dfmav_log::output::destination_of_partial(partial.path()).unwrap(),
            destination
        );
    }
    assert_eq!(
        a.commit_failed().unwrap(),
        directory.path().join("run.failed.mcap")
    );
    assert_eq!(
        b.commit_failed().unwrap(),
        directory.path().join("run.failed.1.mcap")
    );
}

#[test]
fn a_forced_commit_still_refuses_what_appeared_meanwhile_if_not_a_file() {
    use std::os::unix::fs::FileTypeExt as _;
    let directory = tempfile::tempdir().unwrap();
    let destination = directory.path().join("run.mcap");
    let partial = write_partial(&destination, true, b"data");
    let status = Command::new("mkfifo").arg(&destination).status().unwrap();
    assert!(status.success());
    let error = partial.commit().unwrap_err();
    assert!(
        matches!(
            error,
            OutputError::NotRegularFile {
                kind: EntryKind::Fifo,
                ..
            }
        ),
        "{error}"
    );
    assert!(
        fs::symlink_metadata(&destination)
            .unwrap()
            .file_type()
            .is_fifo()
    );
    assert!(partials_in(directory.path()).is_empty());
}

#[test]
fn a_missing_directory_is_named_in_the_error() {
    let directory = tempfile::tempdir().unwrap();
    let destination = directory.path().join("missing").join("run.mcap");
    check_outputs(&[], &[&destination], false).unwrap();
    let error = PartialFile::create(&destination, false).unwrap_err();
    assert!(
        error.to_string().starts_with(&format!(
            "{}: cannot create its temporary file: ",
            destination.display()
        )),
        "{error}"
    );
}
