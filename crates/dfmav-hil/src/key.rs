//! Link key files (`docs/hil.md`, "Authentication"): 32 hexadecimal digits, the 128-bit key of
//! [`dfmav_link::LinkKey`], readable by its owner only.

use std::io::Read as _;
use std::path::Path;

use dfmav_link::LinkKey;

use crate::LinkError;

/// Bytes read of a key file at most: the key, a newline and some slack. A longer file is not a
/// key file.
const MAX_KEY_FILE: u64 = 128;

/// Reads the link key of the file at `path`: a regular file of at most 128 bytes holding 32
/// hexadecimal digits (surrounding whitespace ignored), which on Unix neither its group nor
/// others may read (as ssh requires of a private key). Make one with
/// `umask 077; od -An -tx1 -N16 /dev/urandom | tr -d ' \n' > link.key`.
///
/// # Errors
/// [`LinkError::Key`] naming the file and the problem.
pub fn read_key_file(path: &Path) -> Result<LinkKey, LinkError> {
    let fail = |why: String| LinkError::Key(format!("link key file {}: {why}", path.display()));
    // Looked at before it is opened: opening a FIFO would wait for a writer.
    let looked = std::fs::metadata(path).map_err(|e| fail(format!("cannot open it: {e}")))?;
    if !looked.is_file() {
        return Err(fail("not a regular file".into()));
    }
    let mut file = std::fs::File::open(path).map_err(|e| fail(format!("cannot open it: {e}")))?;
    let metadata = file
        .metadata()
        .map_err(|e| fail(format!("cannot read it: {e}")))?;
    if !metadata.is_file() {
        return Err(fail("not a regular file".into()));
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt as _;
        let mode = metadata.permissions().mode();
        if mode & 0o077 != 0 {
            return Err(fail(format!(
                "readable by others (mode {:o}): make it private with `chmod 600`",
                mode & 0o777
            )));
        }
    }
    let mut text = Vec::new();
    (&mut file)
        .take(MAX_KEY_FILE + 1)
        .read_to_end(&mut text)
        .map_err(|e| fail(format!("cannot read it: {e}")))?;
    if text.len() as u64 > MAX_KEY_FILE {
        return Err(fail(format!(
            "longer than {MAX_KEY_FILE} bytes: not a key file"
        )));
    }
    LinkKey::from_hex(&text).ok_or_else(|| {
        fail("expected 32 hexadecimal digits (a 128-bit key), and nothing else".into())
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::os::unix::fs::PermissionsExt as _;

    fn write(dir: &Path, name: &str, text: &[u8], mode: u32) -> std::path::PathBuf {
        let path = dir.join(name);
        std::fs::write(&path, text).unwrap();
        std::fs::set_permissions(&path, std::fs::Permissions::from_mode(mode)).unwrap();
        path
    }

    #[test]
    fn a_private_file_of_32_hex_digits_is_a_key_and_nothing_else_is() {
        let dir = tempfile::tempdir().unwrap();
        let good = write(
            dir.path(),
            "good",
            b"00112233445566778899aabbccddeeff\n",
            0o600,
        );
        assert_eq!(
            read_key_file(&good).unwrap(),
            LinkKey::from_hex(b"00112233445566778899aabbccddeeff").unwrap()
        );
        for (name, text, mode, why) in [
            (
                "open",
                &b"00112233445566778899aabbccddeeff"[..],
                0o644,
                "readable by others (mode 644)",
            ),
            ("short", b"0011", 0o600, "expected 32 hexadecimal digits"),
            ("long", &[b'0'; 200][..], 0o600, "longer than 128 bytes"),
            (
                "text",
                b"correct horse battery staple....",
                0o600,
                "expected 32 hexadecimal digits",
            ),
        ] {
            let path = write(dir.path(), name, text, mode);
            let message = read_key_file(&path).unwrap_err().to_string();
            assert!(message.contains(why), "{name}: {message}");
            assert!(message.contains(&path.display().to_string()), "{message}");
        }
        let message = read_key_file(dir.path()).unwrap_err().to_string();
        assert!(message.contains("not a regular file"), "{message}");
        let message = read_key_file(&dir.path().join("missing"))
            .unwrap_err()
            .to_string();
        assert!(message.contains("cannot open it"), "{message}");
    }
}
