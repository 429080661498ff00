//! The supervisor on synthetic sensor streams: every transition of the paper plan, the
//! unplanned cases of SPEC 9, faults, and the contact-sensor interrupt.

use dfmav_control::{
    ActuatorCommand, Config, FaultKind, FlightComputer, Mode, PAPER_PHASES, PAPER_PLAN_F64,
    SensorFrame, Telemetry, phase,
};
use dfmav_model::{ContactState, Params, State};

const MS: i64 = 1_000_000;
const SECOND: i64 = 1_000 * MS;

/// Drives the flight computer with frames the test writes by hand.
struct Stream {
    computer: FlightComputer<f64, PAPER_PHASES>,
    params: Params<f64>,
    now: i64,
    state: State<f64>,
    contact: bool,
    impacts: u32,
}

impl Stream {
    fn new() -> Self {
        // The stream scripts its own contacts: no approach bound may cut a scripted approach
        // short (the far end of the wall interval out of reach).
        let mut config = Config::standard(PAPER_PLAN_F64, MS);
        config.intervals.wall_position.upper = 1000.0;
        // The paper's own laws, whose accelerations step, so that the values below are the
        // paper's (the jerk-limited laws are tested in `time_law` and below).
        config.plan.max_jerk = None;
        Self {
            computer: FlightComputer::new(&config).unwrap(),
            params: Params::paper(),
            now: 0,
            state: State {
                x: 0.1,
                z: 2.8,
                ..State::default()
            },
            contact: false,
            impacts: 0,
        }
    }

    fn frame(&self) -> SensorFrame<f64> {
        SensorFrame {
            time_nanos: self.now,
            state: self.state,
            contact: self.contact,
            impact_count: self.impacts,
            imu: None,
            fix: None,
        }
    }

    /// One periodic tick at the current time, then the clock advances by a period.
    fn tick(&mut self) -> ActuatorCommand<f64> {
        let command = self.computer.tick(&self.frame());
        assert!(command.is_inside_box(&self.params), "{command:?}");
        self.now += MS;
        command
    }

    /// Ticks until (not including) `until` ns.
    fn run_until(&mut self, until: i64) {
        while self.now < until {
            self.tick();
        }
    }

    fn telemetry(&self) -> &Telemetry<f64> {
        self.computer.telemetry()
    }

    fn phase(&self) -> u8 {
        self.computer.supervisor().phase()
    }

    /// Puts `P_V1` on the nominal wall at pitch `theta`, height `beta`.
    fn on_wall(&mut self, theta: f64, beta: f64) {
        let contact = ContactState {
            theta,
            thetadot: 0.0,
            beta,
            betadot: 0.0,
        };
        self.state = contact.to_free_flight(&self.params, self.params.wall_position);
        self.contact = true;
    }
}

/// Runs the paper plan to the first docking attempt (hover 10 s).
fn at_first_dock() -> Stream {
    let mut stream = Stream::new();
    stream.run_until(10 * SECOND);
    assert_eq!(stream.phase(), phase::HOVER);
    stream.tick();
    assert_eq!(stream.phase(), phase::DOCK, "hover -> dock at 10 s");
    stream
}

#[test]
fn hover_lasts_ten_seconds_then_docking_starts() {
    let mut stream = Stream::new();
    stream.tick();
    assert_eq!(stream.phase(), phase::HOVER);
    assert_eq!(stream.telemetry().reference.z, 3.0);
    assert_eq!(stream.telemetry().reference.x, 0.0);
    let mut stream = at_first_dock();
    stream.run_until(11 * SECOND);
    let law = stream.telemetry().law;
    // rho'' = 2 until rho' = 1: at 10.999 s the law has coasted 0.499 s at 1 m/s.
    assert_eq!(law.accel, 0.0);
    assert!((law.rate - 1.0).abs() < 1e-12);
    assert!((law.value - (0.25 + 0.499)).abs() < 1e-9);
}

#[test]
fn rebound_starts_the_recovery_from_the_measured_state() {
    let mut stream = at_first_dock();
    stream.run_until(14 * SECOND);
    stream.state = State {
        x: 4.6,
        xdot: -0.45,
        z: 3.0,
        ..State::default()
    };
    // The impact began and ended between two ticks: counter up, no contact.
    stream.impacts += 1;
    stream.tick();
    let telemetry = *stream.telemetry();
    assert_eq!(stream.phase(), phase::RECOVERY);
    assert!(telemetry.rebound);
    assert_eq!(telemetry.law.value, 4.6);
    assert_eq!(telemetry.law.rate, -0.45);
    assert_eq!(telemetry.law.accel, -5.0);
    assert_eq!(stream.computer.supervisor().rebounds_in_a_row(), 1);
}

#[test]
fn timed_redock_waits_for_the_minimum_dwell() {
    // Rebound at 14 s: the redock fires at 17 s exactly.
    let mut stream = at_first_dock();
    stream.run_until(14 * SECOND);
    stream.impacts += 1;
    stream.tick();
    stream.run_until(17 * SECOND);
    assert_eq!(stream.phase(), phase::RECOVERY);
    stream.tick();
    assert_eq!(stream.phase(), phase::APPROACH, "redock at 17 s");
    assert_eq!(stream.telemetry().law.rate, 0.1);

    // Rebound at 16.5 s: the 2 s dwell holds the redock until 18.5 s.
    let mut stream = at_first_dock();
    stream.run_until(16_500 * MS);
    stream.impacts += 1;
    stream.tick();
    stream.run_until(18_500 * MS);
    assert_eq!(
        stream.phase(),
        phase::RECOVERY,
        "no redock before the dwell"
    );
    stream.tick();
    assert_eq!(stream.phase(), phase::APPROACH);
}

#[test]
fn approach_pushes_at_0_45_m_from_the_nominal_wall() {
    let mut stream = at_first_dock();
    stream.run_until(14 * SECOND);
    stream.state.x = 4.5;
    stream.state.xdot = -0.5;
    stream.impacts += 1;
    stream.tick();
    stream.run_until(17 * SECOND + MS);
    assert_eq!(stream.phase(), phase::APPROACH);
    // The law kept rho from the recovery and coasts at 0.1 m/s until 5 - rho <= 0.45.
    let start = stream.telemetry().law.value;
    let seconds_to_push = (4.55 - start) / 0.1;
    let expected = 17 * SECOND + (seconds_to_push * 1e9) as i64;
    stream.run_until(expected - 5 * MS);
    assert_eq!(stream.phase(), phase::APPROACH);
    stream.run_until(expected + 5 * MS);
    assert_eq!(stream.phase(), phase::PUSH);
    let law = stream.telemetry().law;
    assert_eq!(law.accel, 0.2);
    assert!((law.value - 4.55).abs() < 2e-3);
}

/// Runs to an inelastic docking and returns the stream in the slide phase.
fn docked() -> Stream {
    let mut stream = at_first_dock();
    stream.run_until(13 * SECOND);
    // Below the slide pitch (0.05 rad) and above the tilt band: the unplanned docking's `level`
    // hands over to the slide at once.
    stream.on_wall(0.045, 2.65);
    stream.state.thetadot = 0.4;
    stream.impacts += 1;
    stream.tick();
    stream
}

#[test]
fn inelastic_dock_starts_the_slide_from_the_contact_state() {
    let stream = docked();
    let telemetry = *stream.telemetry();
    assert_eq!(stream.phase(), phase::SLIDE);
    assert_eq!(telemetry.mode, Mode::Contact);
    assert!(!telemetry.rebound);
    let measured = stream.state.to_contact(&stream.params);
    assert!((telemetry.contact_reference.theta - 0.045).abs() < 1e-12);
    assert!((telemetry.law.value - measured.beta).abs() < 1e-12);
    assert!((telemetry.law.rate - measured.betadot).abs() < 1e-12);
    assert_eq!(stream.computer.supervisor().rebounds_in_a_row(), 0);
}

#[test]
fn slide_hold_rotate_release_depart() {
    let mut stream = docked();
    let docked_at = stream.now - MS;
    stream.state.thetadot = 0.0;
    stream.run_until(docked_at + 6 * SECOND);
    assert_eq!(stream.phase(), phase::SLIDE);
    stream.tick();
    assert_eq!(stream.phase(), phase::HOLD, "hold after 6 s of slide");
    let hold_at = stream.now - MS;
    assert_eq!(stream.telemetry().law.rate, 0.0);
    stream.run_until(hold_at + 2 * SECOND);
    assert_eq!(stream.phase(), phase::HOLD);
    stream.tick();
    assert_eq!(stream.phase(), phase::ROTATE, "rotate after 2 s of hold");
    let telemetry = *stream.telemetry();
    assert_eq!(telemetry.law.accel, -10.0);
    assert_eq!(telemetry.law.rate, 0.0);
    assert!((telemetry.law.value - 0.045).abs() < 1e-12);

    // The contact is lost 0.2 s later, between two ticks: the interrupt runs the supervisor at
    // the release instant without moving the tick grid.
    stream.run_until(stream.now + 200 * MS);
    let ticks = stream.telemetry().ticks;
    stream.contact = false;
    stream.state.theta = -0.15;
    stream.state.xdot = -0.1;
    let release = SensorFrame {
        time_nanos: stream.now - MS / 2,
        ..stream.frame()
    };
    let command = stream.computer.interrupt(&release);
    assert!(command.is_inside_box(&stream.params));
    assert_eq!(stream.phase(), phase::DEPART);
    let telemetry = *stream.telemetry();
    assert!(telemetry.interrupt);
    assert_eq!(telemetry.ticks, ticks, "an interrupt is not a tick");
    assert_eq!(telemetry.mode, Mode::FreeFlight);
    assert_eq!(telemetry.law.value, stream.state.x);
    assert_eq!(telemetry.law.rate, -0.1);
    assert_eq!(telemetry.reference.z, stream.state.z);
    stream.tick();
    stream.tick();
    assert!(
        !stream.telemetry().faults.contains(FaultKind::Timing),
        "the periodic schedule is undisturbed"
    );
    assert_eq!(stream.telemetry().ticks, ticks + 2);
    assert_eq!(stream.phase(), phase::DEPART);
}

#[test]
fn contact_lost_while_sliding_is_a_failed_docking() {
    let mut stream = docked();
    stream.run_until(stream.now + SECOND);
    stream.contact = false;
    stream.tick();
    let telemetry = *stream.telemetry();
    assert_eq!(telemetry.new_fault, Some(FaultKind::ContactLost));
    assert!(telemetry.faults.contains(FaultKind::ContactLost));
    assert_eq!(stream.phase(), phase::RETREAT);
    assert_eq!(telemetry.law.rate, stream.state.xdot);
    assert!(
        telemetry.law.accel < 0.0,
        "the retreat moves away from the wall"
    );
}

/// Runs to the depart phase.
fn departing() -> Stream {
    let mut stream = docked();
    stream.run_until(stream.now + 8 * SECOND + 100 * MS);
    assert_eq!(stream.phase(), phase::ROTATE);
    stream.contact = false;
    stream.tick();
    assert_eq!(stream.phase(), phase::DEPART);
    stream
}

#[test]
fn contact_again_after_the_release() {
    // Inelastic: undock again.
    let mut stream = departing();
    stream.run_until(stream.now + 100 * MS);
    stream.on_wall(-0.05, 2.6);
    stream.impacts += 1;
    stream.tick();
    assert_eq!(
        stream.phase(),
        phase::ROTATE,
        "inelastic re-contact: rotate again"
    );
    assert!((stream.telemetry().law.value + 0.05).abs() < 1e-12);

    // Rebound: restart the depart law from the measured state.
    let mut stream = departing();
    stream.run_until(stream.now + 100 * MS);
    stream.state.x = 4.7;
    stream.state.xdot = -0.2;
    stream.impacts += 1;
    stream.tick();
    assert_eq!(stream.phase(), phase::DEPART);
    let telemetry = *stream.telemetry();
    assert!(telemetry.rebound);
    assert_eq!(telemetry.law.value, 4.7);
    assert_eq!(telemetry.law.rate, -0.2);
}

#[test]
fn a_non_finite_measurement_gives_the_safe_command_and_the_safe_phase() {
    let mut stream = at_first_dock();
    stream.run_until(12 * SECOND);
    let good = stream.state;
    stream.state.theta = f64::NAN;
    let command = stream.tick();
    let telemetry = *stream.telemetry();
    assert_eq!(telemetry.new_fault, Some(FaultKind::InvalidMeasurement));
    assert!(telemetry.safe_command);
    assert_eq!(command.thrust, stream.params.hover_thrust());
    assert_eq!(command.flap, 0.0);
    assert_eq!(stream.phase(), phase::RETREAT);
    // Infinite speed too.
    stream.state = State {
        xdot: f64::INFINITY,
        ..good
    };
    let command = stream.tick();
    assert!(command.thrust.is_finite() && stream.telemetry().safe_command);
    // Back to a valid measurement: the retreat starts from it.
    stream.state = good;
    stream.tick();
    let telemetry = *stream.telemetry();
    assert!(!telemetry.safe_command);
    assert_eq!(telemetry.law.value, good.x);
    assert!(telemetry.faults.contains(FaultKind::InvalidMeasurement));
}

#[test]
fn geometry_limit_in_contact_is_a_fault_with_a_bounded_command() {
    let mut stream = docked();
    stream.tick();
    stream.on_wall(0.76, 2.65);
    let command = stream.tick();
    let telemetry = *stream.telemetry();
    assert!(telemetry.faults.contains(FaultKind::GeometryLimit));
    assert!(telemetry.safe_command);
    assert!(command.is_inside_box(&stream.params));
    assert_eq!(stream.phase(), phase::EMERGENCY_UNDOCK);
    // Persisting at the limit: still safe, no restart of the safe phase every tick.
    let entered = stream.computer.supervisor().entered_nanos();
    stream.tick();
    assert_eq!(stream.computer.supervisor().entered_nanos(), entered);
}

#[test]
fn rebounds_in_a_row_up_to_the_plans_limit_are_a_fault() {
    // The paper plan allows `REDOCK_MAX_REBOUNDS` (8): the first attempt's rebound goes to
    // `recovery`; one there (back on the wall before it is clear) starts the redock's press,
    // which each further rebound restarts; the 8th raises the fault.
    let mut stream = at_first_dock();
    let limit = usize::from(dfmav_control::REDOCK_MAX_REBOUNDS);
    for k in 0..limit {
        stream.run_until(stream.now + 500 * MS);
        stream.impacts += 1;
        stream.tick();
        if k + 1 < limit {
            let expected = if k == 0 {
                phase::RECOVERY
            } else {
                phase::PRESS
            };
            assert_eq!(stream.phase(), expected, "rebound {}", k + 1);
            assert_eq!(stream.telemetry().new_fault, None);
        }
    }
    let telemetry = *stream.telemetry();
    assert_eq!(telemetry.new_fault, Some(FaultKind::RepeatedRebounds));
    assert_eq!(stream.phase(), phase::RETREAT);
}

#[test]
fn an_off_grid_tick_is_flagged_but_runs() {
    let mut stream = Stream::new();
    stream.tick();
    stream.now += MS / 3;
    let command = stream.tick();
    assert!(command.thrust.is_finite());
    assert!(stream.telemetry().faults.contains(FaultKind::Timing));
    assert_eq!(
        stream.phase(),
        phase::HOVER,
        "timing is a flag, not a phase change"
    );
}

#[test]
fn a_docking_on_the_tick_of_a_timer_still_docks() {
    // The hover timer fires at 10 s; the vehicle docks on that very tick. The timer's transition
    // must not use up the docking edge, which the dock phase then reads.
    let mut stream = Stream::new();
    stream.run_until(10 * SECOND);
    stream.on_wall(0.05, 2.7);
    stream.impacts += 1;
    stream.tick();
    assert_eq!(stream.phase(), phase::SLIDE);
    assert_eq!(stream.telemetry().new_fault, None);
    // hover -> dock -> level (the unplanned docking) -> slide (at the slide pitch already).
    assert_eq!(stream.telemetry().transitions, 3);
}

#[test]
fn a_persistent_geometry_fault_does_not_restart_the_safe_phase() {
    // Below -gamma_M + margin: the emergency undock starts below -0.3 rad and hands over to the
    // wall hold at once; after that the fault is not raised again at every tick.
    let mut stream = docked();
    stream.tick();
    stream.on_wall(-0.76, 2.65);
    stream.tick();
    assert_eq!(stream.telemetry().new_fault, Some(FaultKind::GeometryLimit));
    for _ in 0..5 {
        let command = stream.tick();
        assert!(command.is_inside_box(&stream.params));
        assert!(stream.telemetry().safe_command);
    }
    let phase = stream.phase();
    let entered = stream.computer.supervisor().entered_nanos();
    for _ in 0..100 {
        stream.tick();
        assert_eq!(stream.telemetry().new_fault, None);
        assert_eq!(stream.telemetry().transitions, 0);
    }
    assert_eq!(stream.phase(), phase);
    assert_eq!(stream.computer.supervisor().entered_nanos(), entered);
}

#[test]
fn impacts_during_an_invalid_measurement_are_seen_afterwards() {
    let mut stream = at_first_dock();
    stream.run_until(12 * SECOND);
    let good = stream.state;
    stream.state.x = f64::NAN;
    stream.impacts += 1; // a rebound while the state estimate is invalid
    stream.tick();
    assert_eq!(
        stream.telemetry().new_fault,
        Some(FaultKind::InvalidMeasurement)
    );
    stream.state = good;
    stream.tick();
    assert!(stream.telemetry().rebound, "the rebound is not lost");
    assert_eq!(stream.telemetry().impacts, 1);
    assert_eq!(stream.computer.supervisor().rebounds_in_a_row(), 1);
}

#[test]
fn a_release_and_bounce_between_ticks_while_sliding_is_a_failed_docking() {
    // Without the contact interrupt, a release followed by a bounce can fall between two
    // ticks: counter up, no contact, in the slide. That is the slide's contact-lost case.
    let mut stream = docked();
    stream.run_until(stream.now + SECOND);
    stream.contact = false;
    stream.impacts += 1;
    stream.tick();
    assert_eq!(stream.telemetry().new_fault, Some(FaultKind::ContactLost));
    assert_eq!(stream.phase(), phase::RETREAT);
}

/// The paper plan flown with a `period_ns` tick on synthetic frames: a rebound at 14 s, then
/// ticks until the final push; there an elastic impact at `elastic_at` ns after a tick and an
/// inelastic re-hit `gap` ns later. Returns every phase entered from the push on, the ticks that
/// saw the two impacts, and the computer.
fn rehit_during_push(
    plan: dfmav_control::Plan<f64, PAPER_PHASES>,
    period: i64,
    elastic_at: i64,
    gap: i64,
) -> (Vec<u8>, (i64, i64), FlightComputer<f64, PAPER_PHASES>) {
    let params = Params::<f64>::paper();
    let mut computer = FlightComputer::new(&Config::standard(plan, period)).unwrap();
    let free = State {
        x: 4.6,
        z: 3.0,
        ..State::default()
    };
    let wall = ContactState {
        theta: 0.05,
        thetadot: 0.0,
        beta: 2.65,
        betadot: 0.0,
    }
    .to_free_flight(&params, params.wall_position);
    let frame = |now: i64, state: State<f64>, contact: bool, impacts: u32| SensorFrame {
        time_nanos: now,
        state,
        contact,
        impact_count: impacts,
        imu: None,
        fix: None,
    };
    let mut now = 0;
    while computer.supervisor().phase() != phase::PUSH {
        let impacts = u32::from(now >= 14 * SECOND);
        computer.tick(&frame(now, free, false, impacts));
        now += period;
        assert!(now < 60 * SECOND, "never reached the push");
    }
    let (elastic, rehit) = (now + elastic_at, now + elastic_at + gap);
    let mut seen = (0, 0);
    let mut entered = Vec::new();
    for _ in 0..(20 * MS / period) {
        // A tick at `now` reports what happened before it.
        let impacts = 1 + u32::from(elastic < now) + u32::from(rehit < now);
        let contact = rehit < now;
        let state = if contact { wall } else { free };
        let command = computer.tick(&frame(now, state, contact, impacts));
        assert!(command.is_inside_box(&params));
        let telemetry = computer.telemetry();
        entered.extend(
            telemetry
                .entered
                .iter()
                .take(usize::from(telemetry.transitions)),
        );
        if elastic < now && seen.0 == 0 {
            seen.0 = now;
        }
        if rehit < now && seen.1 == 0 {
            seen.1 = now;
        }
        now += period;
    }
    (entered, seen, computer)
}

#[test]
fn a_rehit_docks_the_same_way_whether_or_not_a_tick_falls_between_the_impacts() {
    let (mut same_tick, mut separate_ticks) = (0, 0);
    for period_ms in [1, 2, 5] {
        let period = period_ms * MS;
        for gap in [1_500_000, 2_600_000, 4_300_000] {
            for offset in [period / 10, period / 2, period * 9 / 10] {
                let (entered, (elastic_tick, rehit_tick), computer) =
                    rehit_during_push(PAPER_PLAN_F64, period, offset, gap);
                let case = format!("tick {period_ms} ms, gap {gap} ns, offset {offset} ns");
                if elastic_tick == rehit_tick {
                    same_tick += 1;
                } else {
                    separate_ticks += 1;
                }
                // The push's rebound backs off (the redock); the re-hit is the plan's unplanned
                // docking, which levels (at the slide pitch already) and slides.
                assert_eq!(
                    entered,
                    [phase::BACK_OFF, phase::LEVEL, phase::SLIDE],
                    "{case}"
                );
                let supervisor = computer.supervisor();
                assert!(supervisor.faults().is_empty(), "{case}");
                assert_eq!(supervisor.rebounds_in_a_row(), 0, "{case}");
                // The slide started from the contact state.
                assert!((supervisor.constant() - 0.05).abs() < 1e-12, "{case}");
            }
        }
    }
    assert!(
        same_tick > 0 && separate_ticks > 0,
        "{same_tick} / {separate_ticks}"
    );
}

#[test]
fn without_a_docked_phase_a_rehit_is_unplanned_whatever_the_ticks() {
    let mut plan = PAPER_PLAN_F64;
    plan.docked = None;
    assert_eq!(plan.validate(), Ok(()));
    for period_ms in [1, 5] {
        let period = period_ms * MS;
        let (entered, _, computer) = rehit_during_push(plan, period, period / 2, 3 * MS);
        assert_eq!(
            entered,
            [phase::BACK_OFF, phase::EMERGENCY_UNDOCK],
            "tick {period_ms} ms"
        );
        assert!(
            computer
                .supervisor()
                .faults()
                .contains(FaultKind::UnplannedContact)
        );
    }
}

#[test]
fn a_docked_phase_must_exist_and_be_on_the_wall() {
    use dfmav_control::PlanErrorKind;
    let mut plan = PAPER_PLAN_F64;
    plan.docked = Some(40);
    assert_eq!(
        plan.validate().map_err(|e| e.kind),
        Err(PlanErrorKind::UnknownSpecial("docked"))
    );
    plan.docked = Some(phase::APPROACH);
    assert!(matches!(
        plan.validate().map_err(|e| e.kind),
        Err(PlanErrorKind::SpecialShape(_))
    ));
}

#[test]
fn a_resized_plan_keeps_everything_and_a_too_small_capacity_is_reported() {
    let paper = dfmav_control::PAPER_PLAN_F64;
    let wide = paper.resized::<32>();
    assert_eq!(wide.len(), paper.len());
    assert!(wide.phases().eq(paper.phases()));
    assert_eq!(
        (
            wide.start,
            wide.recovery,
            wide.safe_free_flight,
            wide.safe_contact,
            wide.docked
        ),
        (
            paper.start,
            paper.recovery,
            paper.safe_free_flight,
            paper.safe_contact,
            paper.docked
        )
    );
    assert_eq!(
        (wide.min_dwell_nanos, wide.max_rebounds),
        (paper.min_dwell_nanos, paper.max_rebounds)
    );
    assert_eq!(wide.validate(), Ok(()));
    assert_eq!(wide.resized::<{ dfmav_control::PAPER_PHASES }>(), paper);
    let narrow = paper.resized::<2>();
    assert_eq!(
        narrow.validate().map_err(|e| e.kind),
        Err(dfmav_control::PlanErrorKind::TooManyPhases)
    );
}
