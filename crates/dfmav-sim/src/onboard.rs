//! The flight computer in the precision of `run.controller_precision`: its configuration
//! rounded from the scenario's `f64` values ([`Config::cast`], from `dfmav-control` so that firmware
//! rounds the same way), and the simulator's side of its evaluations.
//!
//! The conversions are exactly those of the link ([`dfmav_link::narrow_frame`] before every
//! tick and interrupt, [`dfmav_link::widen_command`] after): an in-process run of a precision
//! and a link run of the same precision compute the same thing.

use dfmav_control::{Config, EstimateReport, FaultFlags, FlightComputer, SensorFrame, Telemetry};
use dfmav_link::{Precision, narrow_frame, widen_command, widen_estimate, widen_telemetry};
use dfmav_model::Input;

use crate::config::MAX_PHASES;
use crate::remote::{LinkFailure, RemoteComputer};

/// The simulator's flight computer: in process, in the precision the scenario asks for, or
/// at the other end of a link.
pub(crate) enum Onboard {
    /// Double precision (the default): no conversion at all.
    F64(Box<FlightComputer<f64, MAX_PHASES>>),
    /// Single precision: frames narrowed before, commands widened after, with the last
    /// evaluation's telemetry widened.
    F32(Box<FlightComputer<f32, MAX_PHASES>>, Box<Telemetry<f64>>),
    /// Over a link, with the telemetry of its last answer and the box its commands must lie
    /// in.
    Remote(Box<dyn RemoteComputer>, Box<Telemetry<f64>>, CommandBox),
}

/// The inputs any flight computer of these parameters may command: `u_M` in
/// `[thrust_min, thrust_max]`, `|u_F| <= flap_max`, each limit widened to its `f32` rounding
/// when that is larger (a single-precision computer clamps to its own rounded limits).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct CommandBox {
    thrust: (f64, f64),
    flap: f64,
}

impl CommandBox {
    pub(crate) fn of(params: &dfmav_model::Params<f64>) -> Self {
        let wide = |v: f64| f64::from(v as f32);
        Self {
            thrust: (
                params.thrust_min.min(wide(params.thrust_min)),
                params.thrust_max.max(wide(params.thrust_max)),
            ),
            flap: params.flap_max.max(wide(params.flap_max)),
        }
    }

    /// Whether `command` is finite and inside the box.
    pub(crate) fn holds(&self, command: &Input<f64>) -> bool {
        (self.thrust.0..=self.thrust.1).contains(&command.thrust)
            && (-self.flap..=self.flap).contains(&command.flap)
    }
}

impl Onboard {
    /// Builds the flight computer of `precision` from the `f64` configuration.
    pub(crate) fn new(
        precision: Precision,
        config: &Config<f64, MAX_PHASES>,
    ) -> Result<Self, dfmav_control::ConfigError> {
        Ok(match precision {
            Precision::F64 => Self::F64(Box::new(FlightComputer::new(config)?)),
            Precision::F32 => Self::F32(
                Box::new(FlightComputer::new(&config.cast::<f32>())?),
                Box::default(),
            ),
        })
    }

    /// The periodic tick (`interrupt` false) or the contact-sensor interrupt.
    pub(crate) fn evaluate(
        &mut self,
        frame: &SensorFrame<f64>,
        interrupt: bool,
    ) -> Result<Input<f64>, LinkFailure> {
        Ok(match (self, interrupt) {
            (Self::F64(computer), false) => computer.tick(frame),
            (Self::F64(computer), true) => computer.interrupt(frame),
            (Self::F32(computer, last), interrupt) => {
                let narrow = narrow_frame(frame);
                let command = if interrupt {
                    computer.interrupt(&narrow)
                } else {
                    computer.tick(&narrow)
                };
                **last = widen_telemetry(computer.telemetry());
                widen_command(command)
            }
            (Self::Remote(remote, last, limits), _) => {
                **last = remote.evaluate(frame, interrupt)?;
                // A NaN is in no range: `holds` refuses it too.
                if !limits.holds(&last.command) {
                    return Err(LinkFailure::InvalidCommand);
                }
                last.command
            }
        })
    }

    /// The last evaluation's telemetry, in `f64` (exact), borrowed: a tick copies none.
    pub(crate) fn telemetry(&self) -> &Telemetry<f64> {
        match self {
            Self::F64(computer) => computer.telemetry(),
            Self::F32(_, last) | Self::Remote(_, last, _) => last,
        }
    }

    /// What the last evaluation's state came from, in `f64` (exact): over a link, the report
    /// its full telemetry carries (a computer that estimates), `None` otherwise.
    pub(crate) fn estimate(&self) -> Option<EstimateReport<f64>> {
        match self {
            Self::F64(computer) => Some(*computer.estimate()),
            Self::F32(computer, _) => Some(widen_estimate(computer.estimate())),
            Self::Remote(remote, ..) => remote.estimate(),
        }
    }

    /// Every fault raised so far.
    pub(crate) fn faults(&self) -> FaultFlags {
        match self {
            Self::F64(computer) => computer.supervisor().faults(),
            Self::F32(computer, _) => computer.supervisor().faults(),
            Self::Remote(_, last, _) => last.faults,
        }
    }

    /// The link, if the flight computer is at the other end of one.
    pub(crate) fn remote(&mut self) -> Option<&mut dyn RemoteComputer> {
        match self {
            Self::Remote(remote, ..) => Some(remote.as_mut()),
            Self::F64(_) | Self::F32(..) => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use dfmav_control::{PAPER_PHASES, PAPER_PLAN_F64};

    #[test]
    fn f64_configuration_is_unchanged_and_f32_is_rounded_once() {
        let config = Config::standard(PAPER_PLAN_F64, 1_000_000);
        let same: Config<f64, PAPER_PHASES> = config.cast();
        assert_eq!(same.plan, config.plan);
        assert_eq!(same.params, config.params);
        let single: Config<f32, PAPER_PHASES> = config.cast();
        assert_eq!(single.plan.len(), config.plan.len());
        assert_eq!(single.params.mass, config.params.mass as f32);
        assert_eq!(single.validate(), Ok(()));
    }

    #[test]
    fn the_f32_onboard_computer_ticks_the_narrowed_frame() {
        // The paper plan at the simulator's capacity.
        let config = Config::standard(PAPER_PLAN_F64.resized::<MAX_PHASES>(), 1_000_000);
        let mut onboard = Onboard::new(Precision::F32, &config).unwrap();
        let mut direct = FlightComputer::new(&config.cast::<f32>()).unwrap();
        let frame = SensorFrame {
            time_nanos: 0,
            state: dfmav_model::State {
                x: 0.1 + 1e-12,
                z: 2.8,
                ..dfmav_model::State::default()
            },
            contact: false,
            impact_count: 0,
            imu: None,
            fix: None,
        };
        let command = onboard.evaluate(&frame, false).unwrap();
        let expected = direct.tick(&narrow_frame(&frame));
        assert_eq!(command, widen_command(expected));
        assert_eq!(*onboard.telemetry(), widen_telemetry(direct.telemetry()));
    }
}
