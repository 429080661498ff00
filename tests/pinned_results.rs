//! The simulator's results pinned to the bit.
//!
//! Every tick (true and measured state, applied input, `alpha_V`, `F_X`, the wall force, the
//! flight computer's command, references, errors and time-law sample) and every event of a
//! run is folded into one FNV-1a digest. The digests below were taken at d2d85f3, before the
//! performance work on the sweep throughput (issue 9), and that work left them unchanged: it
//! must not change a single bit, because the paper scenario is the reference the project is
//! checked against (SPEC 11 and the independent implementation).
//!
//! A change that is meant to change the numbers (a model correction, a new integrator
//! setting) updates the digests here, and says so and why in its commit message. A change
//! that is not meant to (performance, refactoring) must leave them alone.

mod common;

use common::scenario;
use dfmav_scenario::Override;
use dfmav_scenario::{RunOptions, run_recorded};
use dfmav_sim::TickSample;
use dfmav_sim::{Recorder, SimError, SimEvent};

/// FNV-1a over the bits of everything a run reports (`.0`), and of its ticks alone (`.1`): a
/// change to how events are named or which are reported moves the first and not the second.
struct Digest(u64, u64);

fn fold(hash: &mut u64, bytes: &[u8]) {
    for byte in bytes {
        *hash ^= u64::from(*byte);
        *hash = hash.wrapping_mul(0x0000_0100_0000_01b3);
    }
}

impl Digest {
    fn eat(&mut self, bytes: &[u8]) {
        fold(&mut self.0, bytes);
        fold(&mut self.1, bytes);
    }

    fn number(&mut self, value: f64) {
        self.eat(&value.to_bits().to_le_bytes());
    }

    fn numbers(&mut self, values: &[f64]) {
        for value in values {
            self.number(*value);
        }
    }
}

impl Recorder for Digest {
    fn tick(&mut self, s: &TickSample<'_>) -> Result<(), SimError> {
        let t = s.telemetry;
        self.eat(&s.time_nanos.to_le_bytes());
        for state in [&s.truth, &s.measured, &t.reference, &t.error] {
            self.numbers(&[
                state.x,
                state.xdot,
                state.z,
                state.zdot,
                state.theta,
                state.thetadot,
            ]);
        }
        for contact in [&t.contact_reference, &t.contact_error] {
            self.numbers(&[
                contact.theta,
                contact.thetadot,
                contact.beta,
                contact.betadot,
            ]);
        }
        self.numbers(&[
            s.applied.thrust,
            s.applied.flap,
            s.contact_point_x,
            s.lateral_force,
            s.normal_force.unwrap_or(f64::NAN),
            t.command.thrust,
            t.command.flap,
            t.reference_input.thrust,
            t.reference_input.flap,
            t.lateral_force,
            t.law.value,
            t.law.rate,
            t.law.accel,
            t.law.jerk,
            t.law.snap,
        ]);
        self.eat(&[
            u8::from(s.in_contact),
            t.phase,
            u8::from(t.safe_command),
            t.transitions,
        ]);
        Ok(())
    }

    fn event(&mut self, event: &SimEvent) -> Result<(), SimError> {
        // `Debug` prints every f64 in its shortest exact form, so this is the event's bits.
        fold(&mut self.0, format!("{event:?}").as_bytes());
        Ok(())
    }
}

/// The digest of everything, and of the ticks alone.
fn digest(name: &str, overrides: &[&str]) -> (String, String) {
    let overrides: Vec<Override> = overrides
        .iter()
        .map(|o| Override::parse(o).expect("override parses"))
        .collect();
    let scenario = scenario(name)
        .with_overrides(&overrides)
        .expect("overrides apply");
    let mut digest = Digest(0xcbf2_9ce4_8422_2325, 0xcbf2_9ce4_8422_2325);
    run_recorded(&scenario, RunOptions::default(), &mut digest).expect("run");
    (format!("{:016x}", digest.0), format!("{:016x}", digest.1))
}

#[test]
fn the_paper_run_is_pinned_to_the_bit() {
    assert_eq!(
        digest("paper_dock_undock.toml", &[]),
        ("eb363dffb8bd6f4e".into(), "ebaed54dd8bac7fb".into())
    );
}

#[test]
fn the_paper_run_with_the_f32_flight_computer_is_pinned_to_the_bit() {
    assert_eq!(
        digest(
            "paper_dock_undock.toml",
            &["run.controller_precision=\"f32\""]
        ),
        ("4b89e3c7163082f7".into(), "47cc0a56724f3b0a".into())
    );
}

#[test]
fn the_rigid_plant_is_pinned_to_the_bit() {
    assert_eq!(
        digest("paper_dock_undock.toml", &["run.fidelity=\"rigid\""]),
        ("51945d6f0f90a791".into(), "8671909418f20de6".into())
    );
}

#[test]
fn wind_and_sensor_noise_are_pinned_to_the_bit() {
    assert_eq!(
        digest("gusty_dock.toml", &[]),
        ("67bb346c455d1257".into(), "2327f9e705c277c8".into())
    );
}
