//! A minimal closed loop for the controller's tests: classical RK4 of the model crate's plant
//! equations at 1 ms, the controller ticked every step (zero-order hold). The real simulator,
//! with impacts and sensors, is `dfmav-sim`.

#![allow(dead_code, unreachable_pub)]

use dfmav_control::{FlightComputer, SensorFrame, Telemetry};
use dfmav_model::{
    ContactState, Disturbance, Input, Params, Real, State, contact_design, free_flight_plant,
};

pub const STEP_NANOS: i64 = 1_000_000;
pub const STEP: f64 = 1e-3;

fn ff_array(s: &State<f64>) -> [f64; 6] {
    [s.x, s.xdot, s.z, s.zdot, s.theta, s.thetadot]
}

fn ff_state(a: [f64; 6]) -> State<f64> {
    State {
        x: a[0],
        xdot: a[1],
        z: a[2],
        zdot: a[3],
        theta: a[4],
        thetadot: a[5],
    }
}

fn rk4<const K: usize>(y: [f64; K], h: f64, f: impl Fn(&[f64; K]) -> [f64; K]) -> [f64; K] {
    let add = |a: &[f64; K], b: &[f64; K], s: f64| {
        let mut out = *a;
        for (o, v) in out.iter_mut().zip(b) {
            *o += s * v;
        }
        out
    };
    let k1 = f(&y);
    let k2 = f(&add(&y, &k1, h / 2.0));
    let k3 = f(&add(&y, &k2, h / 2.0));
    let k4 = f(&add(&y, &k3, h));
    let mut out = y;
    for i in 0..K {
        out[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
    }
    out
}

/// One RK4 step of the full FF plant (1).
pub fn step_free(params: &Params<f64>, state: &State<f64>, input: Input<f64>) -> State<f64> {
    ff_state(rk4(ff_array(state), STEP, |y| {
        ff_array(&free_flight_plant(
            params,
            &ff_state(*y),
            input,
            Disturbance::default(),
        ))
    }))
}

/// One RK4 step of the VI design model (9) with the plant's viscous friction only.
pub fn step_contact(
    params: &Params<f64>,
    state: &ContactState<f64>,
    input: Input<f64>,
) -> ContactState<f64> {
    let f = |y: &[f64; 4]| {
        let s = ContactState {
            theta: y[0],
            thetadot: y[1],
            beta: y[2],
            betadot: y[3],
        };
        let accel = contact_design(params, &s, input, params.wall_friction).expect("geometry");
        [y[1], accel.x, y[3], accel.y]
    };
    let y = rk4(
        [state.theta, state.thetadot, state.beta, state.betadot],
        STEP,
        f,
    );
    ContactState {
        theta: y[0],
        thetadot: y[1],
        beta: y[2],
        betadot: y[3],
    }
}

/// Flies in free flight for `steps` ticks, calling `observe` after every tick.
pub fn fly_free<T: Real, const N: usize>(
    computer: &mut FlightComputer<T, N>,
    plant: &Params<f64>,
    mut state: State<f64>,
    steps: i64,
    mut observe: impl FnMut(f64, &State<f64>, &Telemetry<T>),
) -> State<f64> {
    for k in 0..steps {
        let frame = SensorFrame {
            time_nanos: k * STEP_NANOS,
            state: state.cast(),
            contact: false,
            impact_count: 0,
            imu: None,
            fix: None,
        };
        let command = computer.tick(&frame);
        observe(k as f64 * STEP, &state, computer.telemetry());
        let input = Input {
            thrust: command.thrust.to_f64(),
            flap: command.flap.to_f64(),
        };
        state = step_free(plant, &state, input);
    }
    state
}

/// Stays on the wall (design model) for `steps` ticks.
pub fn fly_contact<const N: usize>(
    computer: &mut FlightComputer<f64, N>,
    plant: &Params<f64>,
    mut state: ContactState<f64>,
    steps: i64,
    mut observe: impl FnMut(f64, &ContactState<f64>, &Telemetry<f64>, Input<f64>),
) -> ContactState<f64> {
    for k in 0..steps {
        let frame = SensorFrame {
            time_nanos: k * STEP_NANOS,
            state: state.to_free_flight(plant, plant.wall_position),
            contact: true,
            impact_count: 0,
            imu: None,
            fix: None,
        };
        let command = computer.tick(&frame);
        observe(k as f64 * STEP, &state, computer.telemetry(), command);
        state = step_contact(plant, &state, command);
    }
    state
}
