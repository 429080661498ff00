//! Sensor frames recorded from the paper scenario, for the controller benchmarks
//! (`benches/controller.rs`, `examples/tick_latency.rs`, `examples/tick_count.rs`).
//!
//! The scenario is simulated once; the frames the flight computer saw at its periodic ticks are
//! replayed into fresh computers, which reproduces the run (the supervisor and controllers are
//! deterministic functions of their frames).

#![allow(dead_code, reason = "each benchmark and example uses its own part")]

use dfmav_control::{
    Config, EstimatorConfig, FlightComputer, PAPER_PHASES, PaperPlan, SensorFrame,
};
use dfmav_model::Real;
use dfmav_sim::{Recorder, SimEvent, TickSample};

/// The paper scenario, embedded so the benchmarks run from any directory.
pub(crate) const PAPER_SCENARIO: &str = include_str!("../../scenarios/paper_dock_undock.toml");

/// Frames of one run, with the indices where the modes change.
#[derive(Clone, Debug)]
pub(crate) struct Recording {
    /// Every periodic tick's frame.
    pub(crate) frames: Vec<SensorFrame<f64>>,
    /// Index of the first frame in contact.
    pub(crate) first_contact: usize,
    /// Index of the first frame out of contact after `first_contact`.
    pub(crate) release: usize,
}

#[derive(Default)]
struct Frames(Vec<SensorFrame<f64>>);

impl Recorder for Frames {
    fn tick(&mut self, sample: &TickSample<'_>) -> Result<(), dfmav_sim::SimError> {
        self.0.push(SensorFrame {
            time_nanos: sample.time_nanos,
            state: sample.measured,
            contact: sample.in_contact,
            impact_count: sample.impact_count,
            imu: sample.imu,
            fix: sample.fix,
        });
        Ok(())
    }
    fn event(&mut self, _: &SimEvent) -> Result<(), dfmav_sim::SimError> {
        Ok(())
    }
}

/// Simulates the paper scenario and records its frames.
///
/// # Panics
/// If the embedded scenario does not parse or run (a bug).
#[must_use]
pub(crate) fn paper_recording() -> Recording {
    record(PAPER_SCENARIO)
}

/// The paper scenario with `[sensors] kind = "imu"` (the default IMU and fixes): frames with
/// IMU samples and fixes, for a computer with the estimator ([`Recording::estimated`]).
///
/// # Panics
/// As [`paper_recording`].
#[must_use]
pub(crate) fn imu_recording() -> Recording {
    record(&format!("{PAPER_SCENARIO}\n[sensors]\nkind = \"imu\"\n"))
}

fn record(text: &str) -> Recording {
    let scenario = dfmav_scenario::parse(text, "paper_dock_undock.toml".as_ref())
        .expect("the embedded paper scenario is valid");
    let mut simulation =
        dfmav_sim::Simulation::new(scenario.config).expect("the paper scenario configures");
    let mut frames = Frames::default();
    simulation.run(&mut frames).expect("recording cannot fail");
    let frames = frames.0;
    let first_contact = frames
        .iter()
        .position(|f| f.contact)
        .unwrap_or(frames.len());
    let release = frames
        .iter()
        .skip(first_contact)
        .position(|f| !f.contact)
        .map_or(frames.len(), |p| p + first_contact);
    Recording {
        frames,
        first_contact,
        release,
    }
}

/// A computer and the frames to feed it, in its precision.
pub(crate) struct FrameSet<T> {
    /// The computer before the first frame.
    pub(crate) computer: FlightComputer<T, PAPER_PHASES>,
    /// The frames.
    pub(crate) frames: Vec<SensorFrame<T>>,
}

fn convert<T: Real>(frames: &[SensorFrame<f64>]) -> Vec<SensorFrame<T>> {
    frames.iter().map(dfmav_link::narrow_frame).collect()
}

fn fresh<T: Real + PaperPlan>(period_nanos: i64) -> FlightComputer<T, PAPER_PHASES> {
    FlightComputer::new(&Config::standard(T::PAPER_PLAN, period_nanos))
        .expect("the paper plan configures")
}

impl Recording {
    fn period(&self) -> i64 {
        match self.frames.as_slice() {
            [a, b, ..] => b.time_nanos - a.time_nanos,
            _ => 1_000_000,
        }
    }

    /// Free flight: hover and the first approach (frames before the first contact, less the
    /// last 50 so no impact is counted).
    #[must_use]
    pub(crate) fn free_flight<T: Real + PaperPlan>(&self) -> FrameSet<T> {
        let end = self.first_contact.saturating_sub(50);
        FrameSet {
            computer: fresh(self.period()),
            frames: convert(self.frames.get(..end).unwrap_or_default()),
        }
    }

    /// Wall contact: the computer as it was at the first contact, then every frame in contact
    /// (docking, slide, hold, rotation).
    #[must_use]
    pub(crate) fn contact<T: Real + PaperPlan>(&self) -> FrameSet<T> {
        let mut computer = fresh(self.period());
        let before = convert::<T>(self.frames.get(..self.first_contact).unwrap_or_default());
        for frame in &before {
            let _ = computer.tick(frame);
        }
        let during = self
            .frames
            .get(self.first_contact..self.release)
            .unwrap_or_default();
        FrameSet {
            computer,
            frames: convert(during),
        }
    }

    /// The whole scenario: every phase, both modes, every transition.
    #[must_use]
    pub(crate) fn supervisor<T: Real + PaperPlan>(&self) -> FrameSet<T> {
        FrameSet {
            computer: fresh(self.period()),
            frames: convert(&self.frames),
        }
    }

    /// The whole run for a computer with the estimator (of an [`imu_recording`]: fixes every
    /// 10 ticks, 10 ticks late).
    #[must_use]
    pub(crate) fn estimated<T: Real + PaperPlan>(&self) -> FrameSet<T> {
        let config = Config {
            estimator: Some(EstimatorConfig::standard(10, 10)),
            ..Config::standard(T::PAPER_PLAN, self.period())
        };
        FrameSet {
            computer: FlightComputer::new(&config).expect("the estimator configures"),
            frames: convert(&self.frames),
        }
    }
}
