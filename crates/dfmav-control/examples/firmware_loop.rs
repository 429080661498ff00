//! How flight firmware embeds the controller: a `core`-only control loop over a board support
//! trait (read the sensors, tick, write the actuators), in single precision. The `main` here
//! plays the board with a crude free-flight plant so the example runs on a desktop:
//! `cargo run --release -p dfmav-control --example firmware_loop`.
//!
//! On a microcontroller, `control_loop` is the whole of the flight task: the board's timer
//! interrupt wakes it every period and the contact sensor's edge interrupt calls
//! `FlightComputer::interrupt`. Nothing in it allocates, formats or can panic.

use dfmav_control::{
    ActuatorCommand, Config, FlightComputer, PAPER_PHASES, PAPER_PLAN_F32, SensorFrame,
};
use dfmav_model::{Disturbance, Params, State, free_flight_plant};

/// What a flight controller board provides.
trait Board {
    /// Blocks until the next tick; returns its time, ns.
    fn wait_for_tick(&mut self) -> i64;
    /// Reads the state estimate, the contact sensor and the impact counter.
    fn read_sensors(&mut self, time_nanos: i64) -> SensorFrame<f32>;
    /// Sends thrust (N) and flap angle (rad) to the motor and servo drivers.
    fn write_actuators(&mut self, command: ActuatorCommand<f32>);
    /// `false` when the flight task must stop.
    fn armed(&self) -> bool;
}

/// The flight task. `core` only.
fn control_loop<B: Board>(board: &mut B, computer: &mut FlightComputer<f32, PAPER_PHASES>) {
    while board.armed() {
        let now = board.wait_for_tick();
        let frame = board.read_sensors(now);
        let command = computer.tick(&frame);
        board.write_actuators(command);
    }
}

/// A desktop stand-in for the board: integrates the free-flight plant with Euler steps.
struct DesktopBoard {
    params: Params<f32>,
    state: State<f32>,
    command: ActuatorCommand<f32>,
    now: i64,
    period: i64,
    end: i64,
}

impl Board for DesktopBoard {
    fn wait_for_tick(&mut self) -> i64 {
        let h = self.period as f32 * 1e-9;
        let rate = free_flight_plant(
            &self.params,
            &self.state,
            self.command,
            Disturbance::default(),
        );
        self.state.x += h * rate.x;
        self.state.xdot += h * rate.xdot;
        self.state.z += h * rate.z;
        self.state.zdot += h * rate.zdot;
        self.state.theta += h * rate.theta;
        self.state.thetadot += h * rate.thetadot;
        self.now += self.period;
        self.now
    }
    fn read_sensors(&mut self, time_nanos: i64) -> SensorFrame<f32> {
        SensorFrame {
            time_nanos,
            state: self.state,
            contact: false,
            impact_count: 0,
            imu: None,
            fix: None,
        }
    }
    fn write_actuators(&mut self, command: ActuatorCommand<f32>) {
        self.command = command;
    }
    fn armed(&self) -> bool {
        self.now < self.end
    }
}

fn main() {
    let period = 1_000_000;
    let mut computer = match FlightComputer::new(&Config::standard(PAPER_PLAN_F32, period)) {
        Ok(computer) => computer,
        Err(error) => {
            eprintln!("configuration rejected: {error}");
            std::process::exit(2);
        }
    };
    let params = Params::paper();
    let mut board = DesktopBoard {
        params,
        state: State {
            x: 0.1,
            z: 2.8,
            ..State::default()
        },
        command: ActuatorCommand {
            thrust: params.hover_thrust(),
            flap: 0.0,
        },
        now: -period,
        period,
        end: 8_000_000_000,
    };
    control_loop(&mut board, &mut computer);
    let telemetry = computer.telemetry();
    println!(
        "after {} ticks: phase {}, x = {:.4} m, z = {:.4} m, theta = {:.5} rad, u_M = {:.3} N, u_F = {:.5} rad",
        telemetry.ticks,
        telemetry.phase,
        board.state.x,
        board.state.z,
        board.state.theta,
        telemetry.command.thrust,
        telemetry.command.flap
    );
}
