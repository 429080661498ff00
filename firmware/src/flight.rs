//! The flight mode: the HIL link's serving loop (`dfmav_link::Server`) over the board's UART.
//!
//! The simulator (`dfmav run --hil-spawn=qemu`, or `--hil serial:...` for a board) sends one
//! sensor frame per tick and waits for the actuator frame; this loop answers each one with one
//! `FlightComputer<f32, _>` tick (`docs/hil.md` has the protocol, `docs/firmware.md` the runs).
//! It is generic over the byte transport: [`UartIo`] over the board seam's [`ByteLink`] (what a
//! real board runs), or the emulator-only semihosting pipes of `semihosting::HostPipes`.

use core::convert::Infallible;

use dfmav_control::{Config, PAPER_PHASES, PAPER_PLAN_F32};
use dfmav_link::{ByteIo, Poll, Server};

use crate::board::{ByteLink, TickTimer};

/// Phases a plan flown by the image may have: every built-in plan (the paper's has 18, the
/// robust one 17) and a custom plan of up to 18; a longer one is refused at the upload's first
/// record, by name ("more phases than this flight computer holds"). The paper plan's own
/// capacity, so that the boot configuration is a `const` ([`CONFIG`]).
pub const PHASES: usize = PAPER_PHASES;

/// The flight computer behind the link, in single precision: it boots with the paper plan
/// ([`CONFIG`]) and flies whatever configuration the simulator uploads.
pub type LinkServer = Server<f32, PHASES>;

mod built {
    include!(concat!(env!("OUT_DIR"), "/flight_config.rs"));
}

pub use built::{PARAMETER_HASH, PERIOD_NANOS};

/// Seconds without a frame after which [`serve`] gives up (so an emulator whose simulator died
/// without saying `Bye` does not run forever).
pub const IDLE_SECONDS: u32 = 30;

/// The configuration the image boots with (and flies without a host's upload): the paper
/// plan, equal bit for bit to the simulator's for the paper scenario at
/// `run.controller_precision = "f32"` (`Config::cast` of the standard `f64` configuration).
/// A `static` in flash, so that the server is built from it in place, with no copy of it on
/// the stack: the plan is the `const` [`PAPER_PLAN_F32`], every real value comes from
/// `build.rs`, which derives them on the host exactly as the simulator does (the two derived
/// parameters in `f64`, rounded) and checks that the `f32` plan and gains agree. Any other
/// configuration arrives in the handshake's upload (`docs/hil.md`), already rounded by the
/// simulator.
pub static CONFIG: Config<f32, PHASES> = Config {
    params: built::PAPER_PARAMS,
    intervals: built::PAPER_INTERVALS,
    free_flight: built::FREE_FLIGHT,
    contact: built::CONTACT,
    plan: PAPER_PLAN_F32,
    period_nanos: PERIOD_NANOS,
    limits: built::LIMITS,
    latency_ticks: 0,
    estimator: None,
};

/// A [`ByteLink`] as the serving loop's byte I/O. A polled UART cannot fail, so neither can
/// this.
pub struct UartIo<'a, L> {
    link: &'a mut L,
}

impl<'a, L: ByteLink> UartIo<'a, L> {
    /// Over `link`.
    pub fn new(link: &'a mut L) -> Self {
        Self { link }
    }
}

impl<L: ByteLink> ByteIo for UartIo<'_, L> {
    type Error = Infallible;

    fn read_byte(&mut self) -> Result<Option<u8>, Infallible> {
        Ok(self.link.read_byte())
    }

    fn write_bytes(&mut self, bytes: &[u8]) -> Result<(), Infallible> {
        self.link.write_all(bytes);
        Ok(())
    }
}

/// Why [`serve`] returned.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Ending {
    /// The simulator ended the session (`Bye`).
    Ended,
    /// No frame for [`IDLE_SECONDS`].
    Idle,
    /// The transport closed (the host's end of a semihosting pipe).
    Closed,
}

/// What the loop measured: the timer counts of each poll that evaluated a sensor frame (the
/// frame's last bytes, decoding, the tick, encoding and sending the answer).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct LoopCost {
    /// Sensor frames evaluated.
    pub evaluated: u32,
    /// Sum of their timer counts.
    pub total_counts: u64,
    /// The largest.
    pub max_counts: u32,
}

impl LoopCost {
    /// The mean timer counts of an evaluating poll (0 before any).
    #[must_use]
    pub fn mean_counts(&self) -> u32 {
        // In f32, not u64: a 64-bit division would link a kilobyte of division routine for a
        // figure printed once (exact while the total stays below 2^24 counts, and within a
        // count well beyond).
        (self.total_counts as f32 / self.evaluated.max(1) as f32) as u32
    }
}

/// Answers the simulator over `io` until it says `Bye`, stays silent for [`IDLE_SECONDS`]
/// (a transport that never blocks, such as a polled UART), or the transport closes. `poll` is
/// one [`Server::poll`] (the binary passes its measured symbol, so that the image checks can
/// walk the code reachable from it).
pub fn serve<IO, C, P>(
    server: &mut LinkServer,
    io: &mut IO,
    timer: &C,
    mut poll: P,
) -> (Ending, LoopCost)
where
    IO: ByteIo,
    C: TickTimer,
    P: FnMut(&mut LinkServer, &mut IO) -> Result<Poll, IO::Error>,
{
    let idle_limit = u64::from(IDLE_SECONDS) * u64::from(C::COUNTS_PER_SECOND);
    let mut cost = LoopCost::default();
    let mut idle: u64 = 0;
    let mut mark = timer.counts();
    loop {
        let start = timer.counts();
        let outcome = poll(server, io);
        let counts = timer.elapsed(start);
        match outcome {
            Err(_) => return (Ending::Closed, cost),
            Ok(Poll::Ended) => return (Ending::Ended, cost),
            Ok(Poll::Idle) => {
                // Sampled far more often than the counter wraps (a poll without a byte is a
                // few dozen instructions), so the sum of the spans is the idle time.
                idle += u64::from(timer.elapsed(mark));
                if idle > idle_limit {
                    return (Ending::Idle, cost);
                }
            }
            Ok(Poll::Evaluated(_)) => {
                idle = 0;
                cost.evaluated = cost.evaluated.saturating_add(1);
                cost.total_counts += u64::from(counts);
                cost.max_counts = cost.max_counts.max(counts);
            }
            // Frames of the session keep it alive; noise, strangers and replays do not.
            Ok(Poll::Handshake(None) | Poll::Repeated(_)) => idle = 0,
            Ok(_) => {}
        }
        mark = timer.counts();
    }
}
