//! Latency compensation for a delayed full-state measurement.
//!
//! A sensor that reports the whole state `latency` ticks late (`[sensors] kind = "state"` with
//! `latency_ticks`) hands the flight computer where the vehicle *was*. The computer keeps the
//! commands it sent since and the contact switch and impact counter it saw at each tick (both
//! are switches, never delayed), and re-propagates the measurement to now through the nominal
//! model at every evaluation: a delayed-state buffer, at most [`MAX_LATENCY_TICKS`] model steps
//! per evaluation (bounded work, no allocation).
//!
//! Re-propagation rather than an output predictor (PX4 EKF2's design) because the measurement
//! is the whole state: there is nothing to fuse, and re-propagating from the newest
//! measurement forgets every earlier prediction error, so the prediction never drifts. The
//! steps in between follow the switches:
//! - a step that starts in contact flows through the nominal VI plant (paper fidelity), with
//!   the wall where the contact point was when the step began; one that starts in free flight
//!   through the nominal FF plant (1); both with Heun's method, no disturbance;
//! - a step in which the impact counter moved ends in the nominal impact reset: the dock reset
//!   if the switch then reads contact, the rebound reset at the nominal `c_R_bar` otherwise;
//! - a release seen by the contact-sensor interrupt splits its step at the interrupt's time,
//!   where the interrupt's command takes over in free flight.

use dfmav_model::{
    ContactPlant, ContactState, Disturbance, Fidelity, Input, Params, Real, ReboundModel, State,
    Vehicle, dock_reset, rebound_reset,
};

/// The longest latency the flight computer compensates, ticks.
pub const MAX_LATENCY_TICKS: u32 = 8;

/// Entries kept: one per tick of the latency, and the tick in progress (an interrupt predicts
/// across it).
const SLOTS: usize = MAX_LATENCY_TICKS as usize + 1;

/// One controller period as the flight computer saw it.
#[derive(Clone, Copy, Debug, Default)]
struct Period<T> {
    /// The tick's time, ns.
    start_nanos: i64,
    /// The command sent at the tick and held over the period.
    command: Input<T>,
    /// The contact switch at the tick.
    contact: bool,
    /// The impact counter at the tick.
    impact_count: u32,
    /// A command sent by an interrupt inside the period: its time, the command and the switch.
    late: Option<(i64, Input<T>, bool)>,
}

/// What the switches read at the end of a period: the next period's tick, or the evaluation
/// being predicted to.
#[derive(Clone, Copy, Debug)]
struct Switches {
    nanos: i64,
    contact: bool,
    impact_count: u32,
}

/// The delayed-state buffer: the last [`MAX_LATENCY_TICKS`] + 1 periods, oldest first in a
/// ring.
#[derive(Clone, Copy, Debug)]
pub struct LatencyPredictor<T> {
    latency: u32,
    periods: [Period<T>; SLOTS],
    /// Index of the newest period.
    newest: usize,
    /// Periods recorded, up to [`SLOTS`].
    recorded: usize,
}

impl<T: Real> LatencyPredictor<T> {
    /// A predictor for measurements `latency` ticks old (at most [`MAX_LATENCY_TICKS`]; larger
    /// values are clamped, which [`crate::Config::validate`] refuses first).
    #[must_use]
    pub fn new(latency: u32) -> Self {
        Self {
            latency: latency.min(MAX_LATENCY_TICKS),
            periods: [Period::default(); SLOTS],
            newest: 0,
            recorded: 0,
        }
    }

    /// The latency compensated, ticks.
    #[must_use]
    pub fn latency(&self) -> u32 {
        self.latency
    }

    /// Records a periodic tick: its time, the switches it saw and the command it sent.
    #[inline(never)]
    pub fn record_tick(&mut self, nanos: i64, contact: bool, impact_count: u32, command: Input<T>) {
        self.newest = (self.newest + 1) % SLOTS;
        if let Some(slot) = self.periods.get_mut(self.newest) {
            *slot = Period {
                start_nanos: nanos,
                command,
                contact,
                impact_count,
                late: None,
            };
        }
        self.recorded = (self.recorded + 1).min(SLOTS);
    }

    /// Records an interrupt's command inside the newest period (the last one wins).
    pub fn record_interrupt(&mut self, nanos: i64, contact: bool, command: Input<T>) {
        if self.recorded == 0 {
            return;
        }
        if let Some(slot) = self.periods.get_mut(self.newest) {
            slot.late = Some((nanos, command, contact));
        }
    }

    /// The period `back` periods before the newest (0 = the newest).
    fn period(&self, back: usize) -> Option<&Period<T>> {
        let index = (self.newest + SLOTS - back % SLOTS) % SLOTS;
        self.periods.get(index)
    }

    /// `measured`, taken `latency` ticks before the newest tick (for an interrupt) or before
    /// now (for a tick, whose period is not recorded yet), propagated to `now_nanos` through
    /// the periods recorded since. Before `latency` ticks have passed, the measurement is as
    /// old as the ticks recorded (the sensors report their oldest sample). Returns `measured`
    /// itself without latency, and whenever the propagation leaves the model's domain or
    /// gives a non-finite state.
    #[must_use]
    #[inline(never)]
    pub fn predict(
        &self,
        params: &Params<T>,
        measured: &State<T>,
        now_nanos: i64,
        contact: bool,
        impact_count: u32,
        interrupt: bool,
    ) -> State<T> {
        let latency = self.latency as usize;
        if latency == 0 {
            return *measured;
        }
        // A tick's measurement is `latency` periods old, all recorded; an interrupt's is the
        // newest tick's, so the newest period (in progress) is crossed too.
        let steps = if interrupt {
            (latency + 1).min(self.recorded)
        } else {
            latency.min(self.recorded)
        };
        let now = Switches {
            nanos: now_nanos,
            contact,
            impact_count,
        };
        let vehicle = Vehicle::new(params);
        let contact_plant = ContactPlant::of(vehicle, Fidelity::Paper);
        let mut state = *measured;
        // Oldest first; bounded by the buffer's size whatever the data.
        for k in 0..SLOTS {
            if k >= steps {
                break;
            }
            let back = steps - 1 - k;
            let Some(period) = self.period(back) else {
                return *measured;
            };
            let end = match back.checked_sub(1).and_then(|b| self.period(b)) {
                Some(next) => Switches {
                    nanos: next.start_nanos,
                    contact: next.contact,
                    impact_count: next.impact_count,
                },
                None => now,
            };
            state = match self.across(params, &contact_plant, &state, period, end) {
                Some(next) if next.is_finite() => next,
                _ => return *measured,
            };
        }
        state
    }

    /// One period, from its tick to `end`.
    fn across(
        &self,
        params: &Params<T>,
        plant: &ContactPlant<'_, T>,
        state: &State<T>,
        period: &Period<T>,
        end: Switches,
    ) -> Option<State<T>> {
        let (split, late_command, late_contact) = match period.late {
            Some((at, command, contact)) if at > period.start_nanos && at < end.nanos => {
                (at, command, contact)
            }
            _ => (end.nanos, period.command, period.contact),
        };
        let h = T::from_nanos(split.saturating_sub(period.start_nanos));
        let mut state = flow(params, plant, state, period.command, period.contact, h)?;
        if split < end.nanos {
            let h = T::from_nanos(end.nanos.saturating_sub(split));
            state = flow(params, plant, &state, late_command, late_contact, h)?;
        }
        if end.impact_count != period.impact_count && !period.contact {
            // An impact inside the period: the reset at its end.
            state = if end.contact {
                dock_reset(params, &state)
            } else {
                // The switch says it rebounded: the elastic branch of the restitution law.
                rebound_reset(params, &state, params.restitution, ReboundModel::default()).0
            };
        }
        Some(state)
    }
}

/// `h` seconds of the nominal plant in the mode the switch gives, by Heun's method.
fn flow<T: Real>(
    params: &Params<T>,
    plant: &ContactPlant<'_, T>,
    state: &State<T>,
    input: Input<T>,
    contact: bool,
    h: T,
) -> Option<State<T>> {
    if h <= T::ZERO {
        return Some(*state);
    }
    let half = T::HALF * h;
    if contact {
        let vehicle = Vehicle::new(params);
        let at = vehicle.at(state.theta);
        let wall = at.contact_point_x(state);
        let y = at.to_contact(state);
        let calm = Disturbance::default();
        let k1 = plant.flow(&y, input, calm).ok()?.rate;
        let y1 = add_contact(&y, &k1, h);
        let k2 = plant.flow(&y1, input, calm).ok()?.rate;
        let next = ContactState {
            theta: y.theta + half * (k1.theta + k2.theta),
            thetadot: y.thetadot + half * (k1.thetadot + k2.thetadot),
            beta: y.beta + half * (k1.beta + k2.beta),
            betadot: y.betadot + half * (k1.betadot + k2.betadot),
        };
        Some(vehicle.at(next.theta).to_free_flight(&next, wall))
    } else {
        let calm = Disturbance::default();
        let vehicle = Vehicle::new(params);
        let k1 = vehicle
            .at(state.theta)
            .free_flight_plant(state, input, calm);
        let y1 = State::from_array(add(state.to_array(), k1.to_array(), h));
        let k2 = vehicle.at(y1.theta).free_flight_plant(&y1, input, calm);
        let mut out = state.to_array();
        for ((value, a), b) in out.iter_mut().zip(k1.to_array()).zip(k2.to_array()) {
            *value += half * (a + b);
        }
        Some(State::from_array(out))
    }
}

fn add<T: Real>(mut y: [T; 6], k: [T; 6], h: T) -> [T; 6] {
    for (value, rate) in y.iter_mut().zip(k) {
        *value += h * rate;
    }
    y
}

fn add_contact<T: Real>(y: &ContactState<T>, k: &ContactState<T>, h: T) -> ContactState<T> {
    ContactState {
        theta: y.theta + h * k.theta,
        thetadot: y.thetadot + h * k.thetadot,
        beta: y.beta + h * k.beta,
        betadot: y.betadot + h * k.betadot,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use dfmav_model::ArmAngle;

    const MS: i64 = 1_000_000;

    fn params() -> Params<f64> {
        Params::paper_nominal()
    }

    fn hover(params: &Params<f64>) -> Input<f64> {
        Input {
            thrust: params.hover_thrust(),
            flap: 0.0,
        }
    }

    /// The nominal FF plant integrated finely (RK2 at 1 us), for reference.
    fn fine_free(
        params: &Params<f64>,
        state: &State<f64>,
        input: Input<f64>,
        h: f64,
    ) -> State<f64> {
        let plant = ContactPlant::new(params, Fidelity::Paper);
        let mut y = *state;
        for _ in 0..1000 {
            y = flow(params, &plant, &y, input, false, h / 1000.0).unwrap();
        }
        y
    }

    #[test]
    fn without_latency_the_measurement_is_used_as_it_is() {
        let params = params();
        let mut predictor = LatencyPredictor::<f64>::new(0);
        predictor.record_tick(0, false, 0, hover(&params));
        let state = State {
            xdot: 1.0,
            ..State::default()
        };
        assert_eq!(
            predictor.predict(&params, &state, MS, false, 0, false),
            state
        );
    }

    #[test]
    fn free_flight_is_propagated_through_the_commands_sent() {
        let params = params();
        let mut predictor = LatencyPredictor::<f64>::new(5);
        let commands: [Input<f64>; 5] = core::array::from_fn(|k| Input {
            thrust: params.hover_thrust() + 0.5 * k as f64,
            flap: 0.02 * k as f64 - 0.03,
        });
        let measured = State {
            x: 0.1,
            xdot: 0.8,
            z: 2.8,
            zdot: -0.1,
            theta: 0.05,
            thetadot: 0.3,
        };
        let mut truth = measured;
        for (k, command) in commands.iter().enumerate() {
            predictor.record_tick(k as i64 * MS, false, 0, *command);
            truth = fine_free(&params, &truth, *command, 1e-3);
        }
        let predicted = predictor.predict(&params, &measured, 5 * MS, false, 0, false);
        for (p, t) in predicted.to_array().into_iter().zip(truth.to_array()) {
            assert!((p - t).abs() < 1e-6, "{predicted:?} vs {truth:?}");
        }
        // The stale measurement was 5 ms and ~4 mm behind.
        assert!((predicted.x - measured.x) > 3e-3);
    }

    #[test]
    fn before_the_latency_has_passed_the_ticks_recorded_are_crossed() {
        let params = params();
        let mut predictor = LatencyPredictor::<f64>::new(5);
        let measured = State {
            xdot: 1.0,
            z: 2.8,
            ..State::default()
        };
        predictor.record_tick(0, false, 0, hover(&params));
        predictor.record_tick(MS, false, 0, hover(&params));
        let predicted = predictor.predict(&params, &measured, 2 * MS, false, 0, false);
        let truth = fine_free(
            &params,
            &fine_free(&params, &measured, hover(&params), 1e-3),
            hover(&params),
            1e-3,
        );
        assert!((predicted.x - truth.x).abs() < 1e-9, "{predicted:?}");
        assert!(
            (predicted.x - measured.x - 2e-3).abs() < 1e-5,
            "{predicted:?}"
        );
    }

    #[test]
    fn in_contact_the_prediction_stays_on_the_wall_the_measurement_shows() {
        let params = params();
        let vehicle = Vehicle::new(&params);
        let wall = 5.02;
        let contact = ContactState {
            theta: 0.1,
            thetadot: -0.2,
            beta: 2.0,
            betadot: 0.05,
        };
        let measured = vehicle.at(contact.theta).to_free_flight(&contact, wall);
        let mut predictor = LatencyPredictor::<f64>::new(3);
        let push = Input {
            thrust: params.hover_thrust(),
            flap: -0.05,
        };
        for k in 0..3 {
            predictor.record_tick(k * MS, true, 1, push);
        }
        let predicted = predictor.predict(&params, &measured, 3 * MS, true, 1, false);
        let at = vehicle.at(predicted.theta);
        assert!((at.contact_point_x(&predicted) - wall).abs() < 1e-12);
        // Against the contact plant integrated finely.
        let plant = ContactPlant::new(&params, Fidelity::Paper);
        let mut y = contact;
        for _ in 0..3000 {
            let k = plant.flow(&y, push, Disturbance::default()).unwrap().rate;
            y = add_contact(&y, &k, 1e-6);
        }
        let got = at.to_contact(&predicted);
        for (a, b) in [
            (got.theta, y.theta),
            (got.thetadot, y.thetadot),
            (got.beta, y.beta),
            (got.betadot, y.betadot),
        ] {
            assert!((a - b).abs() < 1e-6, "{got:?} vs {y:?}");
        }
        assert!(predicted.theta != measured.theta);
    }

    #[test]
    fn an_impact_inside_a_period_ends_it_in_the_nominal_reset() {
        let params = params();
        let approach = State {
            x: 4.5,
            xdot: 0.25,
            z: 2.8,
            theta: 0.08,
            ..State::default()
        };
        let push = Input {
            thrust: params.hover_thrust(),
            flap: 0.0,
        };
        let plant = ContactPlant::new(&params, Fidelity::Paper);
        let free = flow(&params, &plant, &approach, push, false, 1e-3).unwrap();
        // Docked: the switch reads contact at the next tick.
        let mut predictor = LatencyPredictor::<f64>::new(1);
        predictor.record_tick(0, false, 7, push);
        let docked = predictor.predict(&params, &approach, MS, true, 8, false);
        assert_eq!(docked, dock_reset(&params, &free));
        let arm = ArmAngle::at(&params, docked.theta);
        assert!((docked.xdot - params.arm_length * arm.sin * docked.thetadot).abs() < 1e-12);
        // Rebounded: the counter moved, the switch reads free flight.
        let rebounded = predictor.predict(&params, &approach, MS, false, 8, false);
        assert!(
            rebounded.contact_point_x_rate(&params) < 0.0,
            "{rebounded:?}"
        );
        // Nothing happened: plain free flight.
        assert_eq!(
            predictor.predict(&params, &approach, MS, false, 7, false),
            free
        );
    }

    #[test]
    fn a_release_splits_its_period_at_the_interrupt() {
        let params = params();
        let vehicle = Vehicle::new(&params);
        let contact = ContactState {
            theta: -0.15,
            thetadot: -1.0,
            beta: 2.0,
            betadot: 0.0,
        };
        let measured = vehicle.at(contact.theta).to_free_flight(&contact, 5.0);
        let (pressing, leaving) = (
            Input {
                thrust: params.hover_thrust(),
                flap: -0.05,
            },
            Input {
                thrust: params.hover_thrust() + 2.0,
                flap: 0.1,
            },
        );
        let plant = ContactPlant::new(&params, Fidelity::Paper);
        let mut predictor = LatencyPredictor::<f64>::new(1);
        predictor.record_tick(0, true, 1, pressing);
        // The interrupt at 0.4 ms predicts across the newest period, in contact.
        let at_release = predictor.predict(&params, &measured, 400_000, false, 1, true);
        let expected = flow(&params, &plant, &measured, pressing, true, 4e-4).unwrap();
        assert_eq!(at_release, expected);
        predictor.record_interrupt(400_000, false, leaving);
        // The next tick: contact up to the release, then free flight on the interrupt's command.
        let next = predictor.predict(&params, &measured, MS, false, 1, false);
        let expected = flow(&params, &plant, &expected, leaving, false, 6e-4).unwrap();
        assert_eq!(next, expected);
    }

    #[test]
    fn a_prediction_that_fails_gives_the_measurement_back() {
        let params = params();
        let mut predictor = LatencyPredictor::<f64>::new(2);
        predictor.record_tick(
            0,
            false,
            0,
            Input {
                thrust: f64::NAN,
                flap: 0.0,
            },
        );
        let measured = State {
            z: 2.8,
            ..State::default()
        };
        assert_eq!(
            predictor.predict(&params, &measured, MS, false, 0, false),
            measured
        );
        // Outside the contact geometry.
        let mut predictor = LatencyPredictor::<f64>::new(1);
        predictor.record_tick(0, true, 1, hover(&params));
        let tipped = State {
            theta: 1.4,
            ..measured
        };
        assert_eq!(
            predictor.predict(&params, &tipped, MS, true, 1, false),
            tipped
        );
    }

    #[test]
    fn latencies_past_the_buffer_are_clamped() {
        assert_eq!(
            LatencyPredictor::<f32>::new(1000).latency(),
            MAX_LATENCY_TICKS
        );
    }
}
