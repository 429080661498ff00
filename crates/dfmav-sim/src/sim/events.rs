//! What the loop records beside the ticks: the plant's events and the mode switches they
//! cause, the controller's faults and phase changes, the link's events, and the telemetry of a
//! tick whose command came from outside.

use dfmav_control::{FaultKind, Goal, Mode, SensorFrame, Telemetry};
use dfmav_model::Input;

use super::Simulation;
use crate::plant::PlantEvent;
use crate::record::{Recorder, SimEvent, Termination};

/// What the run has achieved of its plan's goal (SPEC 13), from the controller's phase changes
/// and faults and the plant's releases.
#[derive(Clone, Copy, Debug)]
pub(super) struct Mission {
    /// The phase the controller is in, as the events so far say.
    pub(super) last_phase: u8,
    goal: Goal,
    released: bool,
    reached: bool,
    first_fault: Option<FaultKind>,
}

impl Mission {
    pub(super) fn new(goal: Goal, start: u8) -> Self {
        Self {
            last_phase: start,
            goal,
            released: false,
            reached: false,
            first_fault: None,
        }
    }

    /// The controller entered phase `to` at `t`.
    fn entered(
        &mut self,
        t: f64,
        to: u8,
        recorder: &mut dyn Recorder,
    ) -> Result<(), crate::SimError> {
        self.last_phase = to;
        if let Goal::Phase {
            phase,
            after_release,
        } = self.goal
            && !self.reached
            && to == phase
            && (self.released || !after_release)
        {
            self.reached = true;
            recorder.event(&SimEvent::Goal { t })?;
        }
        Ok(())
    }

    /// How a run that reached its duration ended: the first fault, else whether the goal was
    /// reached (a plan whose goal is its duration reaches it there).
    pub(super) fn verdict(&self) -> Termination {
        match (self.first_fault, self.goal) {
            (Some(kind), _) => Termination::Fault(kind),
            (None, Goal::Duration) => Termination::MissionComplete,
            (None, Goal::Phase { .. }) if self.reached => Termination::MissionComplete,
            (None, Goal::Phase { .. }) => Termination::TimedOut(self.last_phase),
        }
    }
}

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
            PlantEvent::Release { t, .. } => {
                self.mission.released = true;
                (t, false)
            }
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
    mission: &mut Mission,
    t: f64,
    telemetry: &Telemetry<f64>,
    recorder: &mut dyn Recorder,
) -> Result<(), crate::SimError> {
    if let Some(kind) = telemetry.new_fault {
        recorder.event(&SimEvent::Fault { t, kind })?;
        mission.first_fault = mission.first_fault.or(Some(kind));
    }
    // Every phase entered, also those passed through inside one evaluation (a rebound and
    // a docking in the same tick), so the log does not depend on where the ticks fall.
    let entered = telemetry.entered;
    let count = usize::from(telemetry.transitions).min(entered.len());
    for &to in entered.iter().take(count) {
        recorder.event(&SimEvent::PhaseChange {
            t,
            from: mission.last_phase,
            to,
        })?;
        mission.entered(t, to, recorder)?;
    }
    if telemetry.phase != mission.last_phase {
        // More changes than the record holds (a fault after a full chain).
        recorder.event(&SimEvent::PhaseChange {
            t,
            from: mission.last_phase,
            to: telemetry.phase,
        })?;
        mission.entered(t, telemetry.phase, recorder)?;
    }
    Ok(())
}
