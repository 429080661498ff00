//! What the loop records beside the ticks: the plant's events and the mode switches they
//! cause, the controller's faults and phase changes, the link's events, and the telemetry of a
//! tick whose command came from outside.

use dfmav_control::{Mode, SensorFrame, Telemetry};
use dfmav_model::Input;

use super::Simulation;
use crate::plant::PlantEvent;
use crate::record::{Recorder, SimEvent};

/// The telemetry recorded for a tick whose command came from outside: the time, the mode the
/// contact sensor reported, the plan's start phase (the flight computer never leaves it) and
/// the command; everything else default.
pub(super) fn external_telemetry(
    frame: &SensorFrame<f64>,
    phase: u8,
    command: Input<f64>,
) -> Telemetry<f64> {
    Telemetry {
        time_nanos: frame.time_nanos,
        phase,
        mode: if frame.contact {
            Mode::Contact
        } else {
            Mode::FreeFlight
        },
        command,
        ..Telemetry::default()
    }
}

impl Simulation {
    /// Records what the link noticed in the last evaluation.
    pub(super) fn link_events(
        &mut self,
        t: f64,
        recorder: &mut dyn Recorder,
    ) -> Result<(), crate::SimError> {
        let Some(remote) = self.computer.remote() else {
            return Ok(());
        };
        remote.drain_events(&mut self.link_events);
        for event in self.link_events.drain(..) {
            recorder.event(&SimEvent::Link { t, event })?;
        }
        Ok(())
    }

    pub(super) fn plant_event(
        &mut self,
        event: &PlantEvent,
        was_contact: bool,
        recorder: &mut dyn Recorder,
    ) -> Result<bool, crate::SimError> {
        let mode = |contact: bool| {
            if contact {
                Mode::Contact
            } else {
                Mode::FreeFlight
            }
        };
        recorder.event(&SimEvent::Plant(*event))?;
        let (t, contact_after) = match *event {
            PlantEvent::Impact(impact) => {
                self.impact_count = self.impact_count.wrapping_add(1);
                if impact.energy_after > impact.energy_before * (1.0 + 1e-12) {
                    recorder.event(&SimEvent::EnergyGain {
                        t: impact.t,
                        before: impact.energy_before,
                        after: impact.energy_after,
                    })?;
                }
                (impact.t, impact.kind == dfmav_model::ImpactKind::Inelastic)
            }
            PlantEvent::Rest {
                t,
                energy_before,
                energy_after,
                ..
            } => {
                if energy_after > energy_before * (1.0 + 1e-12) {
                    recorder.event(&SimEvent::EnergyGain {
                        t,
                        before: energy_before,
                        after: energy_after,
                    })?;
                }
                (t, true)
            }
            PlantEvent::Release { t, .. } => (t, false),
        };
        if contact_after != was_contact {
            recorder.event(&SimEvent::ModeSwitch {
                t,
                from: mode(was_contact),
                to: mode(contact_after),
            })?;
        }
        Ok(contact_after)
    }
}

/// The fault and phase changes of the evaluation whose telemetry this is.
pub(super) fn controller_events(
    last_phase: &mut u8,
    t: f64,
    telemetry: &Telemetry<f64>,
    recorder: &mut dyn Recorder,
) -> Result<(), crate::SimError> {
    if let Some(kind) = telemetry.new_fault {
        recorder.event(&SimEvent::Fault { t, kind })?;
    }
    // Every phase entered, also those passed through inside one evaluation (a rebound and
    // a docking in the same tick), so the log does not depend on where the ticks fall.
    let entered = telemetry.entered;
    let count = usize::from(telemetry.transitions).min(entered.len());
    for &to in entered.iter().take(count) {
        recorder.event(&SimEvent::PhaseChange {
            t,
            from: *last_phase,
            to,
        })?;
        *last_phase = to;
    }
    if telemetry.phase != *last_phase {
        // More changes than the record holds (a fault after a full chain).
        recorder.event(&SimEvent::PhaseChange {
            t,
            from: *last_phase,
            to: telemetry.phase,
        })?;
        *last_phase = telemetry.phase;
    }
    Ok(())
}
