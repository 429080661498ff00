//! Host files through ARM semihosting (`-semihosting-config enable=on,target=native` in QEMU):
//! how the bench feed reaches the firmware without the HIL link. Each call traps to the
//! emulator, so none runs between the timer reads around a tick.

use cortex_m_semihosting::{nr, syscall};

/// An open file on the host.
pub struct HostFile {
    handle: usize,
}

/// How to open a [`HostFile`].
#[derive(Clone, Copy)]
pub enum Mode {
    /// `"rb"`.
    Read,
    /// `"wb"`: created or truncated.
    Write,
}

impl HostFile {
    /// Opens `name`, a path relative to the emulator's working directory, ending in one NUL.
    pub fn open(name: &[u8], mode: Mode) -> Option<Self> {
        let length = name.len().checked_sub(1)?;
        if name.last() != Some(&0) {
            return None;
        }
        let mode = match mode {
            Mode::Read => nr::open::R_BINARY,
            Mode::Write => nr::open::W_TRUNC_BINARY,
        };
        // SAFETY: SYS_OPEN reads `length` bytes of the NUL-terminated name and nothing else.
        let handle = unsafe { syscall(nr::OPEN, &[name.as_ptr() as usize, mode, length]) };
        (handle != usize::MAX).then_some(Self { handle })
    }

    /// Fills as much of `buffer` as the file still holds; returns the bytes read (0 at the end,
    /// `None` on a host error).
    pub fn read(&mut self, buffer: &mut [u8]) -> Option<usize> {
        // SAFETY: SYS_READ writes at most `buffer.len()` bytes into `buffer`.
        let not_read = unsafe {
            syscall(
                nr::READ,
                &[self.handle, buffer.as_mut_ptr() as usize, buffer.len()],
            )
        };
        buffer.len().checked_sub(not_read)
    }

    /// Reads exactly `buffer.len()` bytes; `false` at a short file or a host error.
    pub fn read_exact(&mut self, buffer: &mut [u8]) -> bool {
        let mut filled = 0;
        while let Some(rest) = buffer.get_mut(filled..) {
            if rest.is_empty() {
                return true;
            }
            match self.read(rest) {
                Some(0) | None => return false,
                Some(count) => filled += count,
            }
        }
        false
    }

    /// Writes all of `bytes`; `false` on a host error.
    pub fn write_all(&mut self, bytes: &[u8]) -> bool {
        // SAFETY: SYS_WRITE reads `bytes.len()` bytes of `bytes`.
        let not_written = unsafe {
            syscall(
                nr::WRITE,
                &[self.handle, bytes.as_ptr() as usize, bytes.len()],
            )
        };
        not_written == 0
    }
}

impl Drop for HostFile {
    fn drop(&mut self) {
        // SAFETY: the handle came from SYS_OPEN and is closed once.
        unsafe {
            syscall(nr::CLOSE, &[self.handle]);
        }
    }
}

/// The link over two host files through semihosting, in the emulator only: `link.in` (frames
/// from the simulator) and `link.out` (answers), FIFOs the host creates in QEMU's working
/// directory (`dfmav run --hil-spawn=qemu-semihosting`). Each read traps to the emulator and
/// blocks until the host has written something, then takes all of it that fits; each frame
/// out is one write. No UART model in the way, so a round trip is a few host system calls.
pub struct HostPipes {
    input: HostFile,
    output: HostFile,
    buffer: [u8; 128],
    at: usize,
    len: usize,
}

/// The host closed its end of the pipes (or refused a read or write).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PipeClosed;

impl HostPipes {
    /// Opens `link.in` and `link.out`; `None` if either cannot be opened.
    pub fn open() -> Option<Self> {
        Some(Self {
            input: HostFile::open(b"link.in\0", Mode::Read)?,
            output: HostFile::open(b"link.out\0", Mode::Write)?,
            buffer: [0; 128],
            at: 0,
            len: 0,
        })
    }
}

impl dfmav_link::ByteIo for HostPipes {
    type Error = PipeClosed;

    fn read_byte(&mut self) -> Result<Option<u8>, PipeClosed> {
        if self.at >= self.len {
            // Blocks in the emulator until bytes arrive; 0 bytes is the end of the pipe.
            match self.input.read(&mut self.buffer) {
                Some(0) | None => return Err(PipeClosed),
                Some(count) => {
                    self.len = count;
                    self.at = 0;
                }
            }
        }
        let byte = self.buffer.get(self.at).copied();
        self.at += 1;
        Ok(byte)
    }

    fn write_bytes(&mut self, bytes: &[u8]) -> Result<(), PipeClosed> {
        if self.output.write_all(bytes) {
            Ok(())
        } else {
            Err(PipeClosed)
        }
    }
}

/// Whether the emulator's command line (`SYS_GET_CMDLINE`: QEMU's `-kernel` file and its
/// `-append` text) contains `word`.
pub fn command_line_contains(word: &[u8]) -> bool {
    let mut text = [0_u8; 256];
    // The parameter block: the buffer and its length, which the host overwrites with the
    // length of the command line.
    let mut block = [text.as_mut_ptr() as usize, text.len() - 1];
    // SAFETY: SYS_GET_CMDLINE writes at most `text.len() - 1` bytes into `text` and one word into
    // `block`, both live and writable for the call.
    let failed =
        unsafe { cortex_m_semihosting::syscall1(nr::GET_CMDLINE, block.as_mut_ptr() as usize) };
    if failed != 0 {
        return false;
    }
    let length = block.get(1).copied().unwrap_or(0).min(text.len());
    let line = text.get(..length).unwrap_or_default();
    !word.is_empty() && line.windows(word.len()).any(|window| window == word)
}

/// Ends the emulation with a success or failure exit status.
pub fn exit(success: bool) -> ! {
    cortex_m_semihosting::debug::exit(if success {
        cortex_m_semihosting::debug::EXIT_SUCCESS
    } else {
        cortex_m_semihosting::debug::EXIT_FAILURE
    });
    loop {
        cortex_m::asm::wfi();
    }
}

/// Writes `text` to the emulator's console (its standard error), the diagnostics channel when
/// UART0 carries the link. Best effort: a host that refuses the write loses the text.
pub fn console(text: &[u8]) {
    if let Ok(mut stderr) = cortex_m_semihosting::hio::hstderr() {
        let _ = stderr.write_all(text);
    }
}

/// A console line built without formatting machinery (which would bring panic paths): text
/// and decimal numbers into a fixed buffer; whatever does not fit is dropped.
pub struct Line {
    bytes: [u8; 384],
    len: usize,
}

impl Default for Line {
    fn default() -> Self {
        Self::new()
    }
}

impl Line {
    /// An empty line.
    #[must_use]
    pub const fn new() -> Self {
        Self {
            bytes: [0; 384],
            len: 0,
        }
    }

    /// Appends `text`.
    pub fn push(&mut self, text: &[u8]) {
        for &byte in text {
            if let Some(slot) = self.bytes.get_mut(self.len) {
                *slot = byte;
                self.len += 1;
            }
        }
    }

    /// Appends `value` in decimal.
    pub fn decimal(&mut self, value: u32) {
        let mut digits = [0_u8; 10];
        let mut rest = value;
        let mut start = digits.len();
        for slot in digits.iter_mut().rev() {
            *slot = b'0' + (rest % 10) as u8;
            rest /= 10;
            start -= 1;
            if rest == 0 {
                break;
            }
        }
        self.push(digits.get(start..).unwrap_or_default());
    }

    /// The line so far.
    #[must_use]
    pub fn as_bytes(&self) -> &[u8] {
        self.bytes.get(..self.len).unwrap_or_default()
    }
}
