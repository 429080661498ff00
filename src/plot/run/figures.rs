//! The time-series figures: each free-flight phase, the wall-contact phases, the inputs, and
//! each impact's window.

use dfmav_model::{Params, State};

use super::Marker;
use super::log::{LoggedEvent, RunLog, Sample};
use super::panels::{Column, Dot, Line, Panel, PanelFigure};
use super::{
    COMMAND, CONTACT_BAND, ERROR, FORCE, IMPACT, LIMIT, MEASURED, NORMAL, REFERENCE, WINDOW_BAND,
};

pub(super) fn degrees(v: f64) -> f64 {
    v.to_degrees()
}

pub(super) fn free_flight(log: &RunLog, visit: usize) -> PanelFigure {
    let v = log.visits.get(visit);
    let (a, b) = v.map_or((0, 0), |v| v.states);
    let states = log.samples.get(a..b).unwrap_or_default();
    let x_range = span_of(states);
    let name = v.map_or("?", |v| v.name.as_str());
    let signal = |title: &str,
                  unit: &str,
                  truth: &dyn Fn(&Sample) -> f64,
                  reference: &dyn Fn(&Sample) -> f64,
                  symbol: &str,
                  span: f64| {
        Panel::new(
            title,
            unit,
            vec![
                Line::of(format!("{symbol} (true)"), MEASURED, states, truth),
                Line::of(
                    format!("{symbol}* (reference)"),
                    REFERENCE,
                    states,
                    reference,
                )
                .dashed(),
            ],
        )
        .min_span(span)
    };
    let left = vec![
        signal(
            "horizontal position",
            "x, m",
            &|s| s.x,
            &|s| s.x_ref,
            "x",
            0.05,
        ),
        signal("height", "z, m", &|s| s.z, &|s| s.z_ref, "z", 0.05),
        signal(
            "pitch",
            "theta, deg",
            &|s| degrees(s.theta),
            &|s| degrees(s.theta_ref),
            "theta",
            1.0,
        ),
    ];
    let right = vec![
        Panel::length_error("error x - x*", "x~", states, |s| s.x_err),
        Panel::length_error("error z - z*", "z~", states, |s| s.z_err),
        Panel::error(
            "error theta - theta*",
            "theta~, deg",
            Line::of("", ERROR, states, |s| degrees(s.theta_err)),
        ),
    ];
    two_columns(
        log,
        &format!(
            "free-flight phase {name}, {:.2}-{:.2} s: references and tracking errors",
            x_range.0, x_range.1
        ),
        (x_range, false),
        left,
        right,
    )
}

/// A figure of `left` and `right` columns of panels over `x_range` (s), with the wall-contact
/// bands and the event markers (and the phase starts when `phases`), under `log`'s `title`.
pub(super) fn two_columns(
    log: &RunLog,
    title: &str,
    (x_range, phases): ((f64, f64), bool),
    left: Vec<Panel>,
    right: Vec<Panel>,
) -> PanelFigure {
    let markers = log.markers(phases);
    let bands = log.contact_bands();
    let column = |panels| time_column(x_range, panels, markers.clone(), bands.clone());
    PanelFigure {
        title: log.title(title),
        note: log.incomplete.clone(),
        // Drawn only where a band shows.
        band_legend: Some(("wall contact (VI)", CONTACT_BAND)),
        columns: vec![column(left), column(right)],
    }
}

pub(super) fn span_of(states: &[Sample]) -> (f64, f64) {
    let first = states.first().map_or(0.0, |s| s.t);
    let last = states.last().map_or(1.0, |s| s.t);
    if last > first {
        (first, last)
    } else {
        (first - 0.5, first + 0.5)
    }
}

/// The states of the contact phases, from the first to the last.
pub(super) fn contact_span(log: &RunLog) -> Option<(usize, usize)> {
    let first = log.visits.iter().find(|v| v.contact)?.states.0;
    let last = log.visits.iter().rev().find(|v| v.contact)?.states.1;
    Some((first, last))
}

pub(super) fn contact(log: &RunLog) -> PanelFigure {
    let (a, b) = contact_span(log).unwrap_or((0, 0));
    let states = log.samples.get(a..b).unwrap_or_default();
    let x_range = span_of(states);
    let in_contact =
        |f: fn(&Sample) -> f64| move |s: &Sample| if s.contact { f(s) } else { f64::NAN };
    let left = vec![
        Panel::new(
            "height of the contact point P_V1",
            "beta, m",
            vec![
                Line::of("beta (true)", MEASURED, states, in_contact(|s| s.beta)),
                Line::of(
                    "beta* (reference)",
                    REFERENCE,
                    states,
                    in_contact(|s| s.beta_ref),
                )
                .dashed(),
            ],
        )
        .min_span(0.05),
        Panel::new(
            "pitch",
            "theta, deg",
            vec![
                Line::of(
                    "theta (true)",
                    MEASURED,
                    states,
                    in_contact(|s| degrees(s.theta)),
                ),
                Line::of(
                    "theta* (reference)",
                    REFERENCE,
                    states,
                    in_contact(|s| degrees(s.theta_ref)),
                )
                .dashed(),
            ],
        )
        .min_span(1.0),
        slide_panel(log, states),
    ];
    let right = vec![
        Panel::length_error("error beta - beta*", "beta~", states, |s| {
            if s.contact { s.beta_err } else { f64::NAN }
        }),
        Panel::error(
            "error theta - theta*",
            "theta~, deg",
            Line::of("", ERROR, states, in_contact(|s| degrees(s.theta_err))),
        ),
        force_panel(log, states),
    ];
    two_columns(
        log,
        &format!(
            "wall-contact (VI) phases, {:.2}-{:.2} s: references and tracking errors",
            x_range.0, x_range.1
        ),
        (x_range, true),
        left,
        right,
    )
}

pub(super) fn inputs(log: &RunLog) -> PanelFigure {
    let x_range = log.span();
    let bands = log.contact_bands();
    PanelFigure {
        title: log.title("control inputs, commanded and applied, and the lateral forces"),
        note: log.incomplete.clone(),
        band_legend: (!bands.is_empty()).then_some(("wall contact (VI)", CONTACT_BAND)),
        columns: vec![time_column(
            x_range,
            input_panels(log, &log.samples, x_range, Limits::Always).into(),
            log.markers(true),
            bands,
        )],
    }
}

/// When the input panels draw the input box's limits.
#[derive(Clone, Copy, PartialEq, Eq)]
pub(super) enum Limits {
    Always,
    /// Only a limit the input comes within 2 % of the box of (a short window, where the far
    /// limit would flatten the line).
    WhenReached,
}

/// The thrust and the flap angle, commanded and applied, against the limits of `log`'s
/// scenario over `x_range` (s), and the forces of [`force_panel`].
pub(super) fn input_panels(
    log: &RunLog,
    states: &[Sample],
    x_range: (f64, f64),
    limits: Limits,
) -> [Panel; 3] {
    // The command dashed over the applied input it becomes, so that both read where they
    // agree and where saturation, lag or a rate limit part them.
    let input = |symbol: &str, value: fn(&Sample) -> f64, command: fn(&Sample) -> f64| {
        vec![
            Line::of(format!("{symbol} (applied)"), MEASURED, states, value),
            Line::of(format!("{symbol} (commanded)"), COMMAND, states, command).dashed(),
        ]
    };
    let mut thrust = input("u_M", |s| s.thrust, |s| s.thrust_cmd);
    let mut flap = input("u_F", |s| degrees(s.flap), |s| degrees(s.flap_cmd));
    if let Some(p) = &log.params {
        let limit = degrees(p.flap_max);
        for (lines, (low, high), label) in [
            (
                &mut thrust,
                (p.thrust_min, p.thrust_max),
                format!("limits {:.1} and {:.2} N", p.thrust_min, p.thrust_max),
            ),
            (
                &mut flap,
                (-limit, limit),
                format!("limits +-{limit:.1} deg"),
            ),
        ] {
            let reached = |bound: f64| {
                limits == Limits::Always
                    || lines.iter().any(|l| {
                        l.segments
                            .iter()
                            .flatten()
                            .any(|p| (p.1 - bound).abs() <= 0.02 * (high - low))
                    })
            };
            let shown: Vec<f64> = [low, high].into_iter().filter(|&b| reached(b)).collect();
            for (k, bound) in shown.into_iter().enumerate() {
                let label = if k == 0 { label.clone() } else { String::new() };
                lines.push(Line::constant(label, LIMIT, bound, x_range));
            }
        }
    }
    [
        Panel::new("thrust u_M", "u_M, N", thrust),
        Panel::new("flap angle u_F", "u_F, deg", flap),
        force_panel(log, states),
    ]
}

/// `F_X` of the applied input and, in contact, the wall's force (`F_X + d_x` in `paper`
/// fidelity, the normal force `N` in `rigid`).
pub(super) fn force_panel(log: &RunLog, states: &[Sample]) -> Panel {
    let wall = if log.rigid {
        "N (wall's normal force)"
    } else {
        "F_X + d_x (on the wall)"
    };
    let mut panel = Panel::new(
        if log.rigid {
            "lateral force F_X and the wall's normal force N"
        } else {
            "lateral force F_X and the force on the wall F_X + d_x"
        },
        "force, N",
        vec![
            Line::of("F_X (applied input)", FORCE, states, |s| s.f_x),
            // Dashed over `F_X`, which it equals in contact without a disturbance.
            Line::of(wall, NORMAL, states, |s| s.normal_force).dashed(),
        ],
    );
    panel.zero = true;
    panel
}

/// The height rate `zdot` in the slide (the contact phase that moves the vehicle the most in
/// height), its peak a dot and its mean in the dot's label; in every contact phase when none
/// moves it 1 cm (the rotation before a release, a fall of the body about `P_V1`, would
/// flatten the slide).
fn slide_panel(log: &RunLog, states: &[Sample]) -> Panel {
    let slide = slide_speed(log);
    let (from, to) = slide
        .as_ref()
        .map_or((f64::NEG_INFINITY, f64::INFINITY), |s| s.span);
    let mut panel = Panel::new(
        match &slide {
            Some(s) => format!("height rate in the {} phase", s.name),
            None => "height rate in wall contact".to_owned(),
        },
        "zdot, m/s",
        vec![Line::of("zdot (true)", MEASURED, states, |s| {
            if s.contact && s.t >= from && s.t <= to {
                s.zdot
            } else {
                f64::NAN
            }
        })],
    )
    .min_span(0.05);
    panel.zero = true;
    if let Some(slide) = slide {
        panel.dots.push(Dot {
            label: format!(
                "{} speed: peak {:.3} m/s, mean {:.3} m/s over {:.2}-{:.2} s",
                slide.name, slide.peak.1, slide.mean, slide.span.0, slide.span.1
            ),
            colour: FORCE,
            at: slide.peak,
        });
    }
    panel
}

/// The slide of a run: the contact phase visit that moves the vehicle the most in height.
pub(super) struct Slide {
    pub(super) name: String,
    /// Its first and last state's time, s.
    pub(super) span: (f64, f64),
    /// The time (s) and value (m/s) of its fastest `zdot`.
    pub(super) peak: (f64, f64),
    /// Its height change over its duration, m/s.
    pub(super) mean: f64,
}

/// The slide of `log`; `None` without a contact phase that moves the vehicle 1 cm or more.
pub(super) fn slide_speed(log: &RunLog) -> Option<Slide> {
    let rise = |states: &[Sample]| match (states.first(), states.last()) {
        (Some(a), Some(b)) => b.z - a.z,
        _ => 0.0,
    };
    let (visit, states) = log
        .visits
        .iter()
        .filter(|v| v.contact)
        .filter_map(|v| Some((v, log.samples.get(v.states.0..v.states.1)?)))
        .filter(|(_, states)| rise(states).is_finite())
        .max_by(|a, b| rise(a.1).abs().total_cmp(&rise(b.1).abs()))?;
    let span = span_of(states);
    if rise(states).abs() < 0.01 || span.1 <= span.0 {
        return None;
    }
    let peak = states
        .iter()
        .filter(|s| s.zdot.is_finite())
        .max_by(|a, b| a.zdot.abs().total_cmp(&b.zdot.abs()))?;
    Some(Slide {
        name: visit.name.clone(),
        span,
        peak: (peak.t, peak.zdot),
        mean: rise(states) / (span.1 - span.0),
    })
}

/// The impact window of the `k`-th impact; `None` without its force and speed or a scenario.
pub(super) fn impact(log: &RunLog, k: usize) -> Option<PanelFigure> {
    let event = log.impacts().nth(k)?;
    let params = log.params.as_ref()?;
    let (force, speed) = (event.f_x?, event.contact_speed?);
    let window = params.impact_window;
    // nu(t) of (12) over the window and a little after, in mm against ms.
    let end = 1.3 * window;
    let nu = compliance_panel(params, (force, speed), end);
    let x_range = (event.t - 1.0, event.t + 0.05);
    let ratio = ratio_panel(log, event, params, (force, speed), x_range);
    let markers = log.markers(false);
    Some(PanelFigure {
        title: log.title(&format!(
            "impact {} at t = {:.3} s: {} (F_X = {force:.3} N, alpha_V_dot = {speed:.3} m/s)",
            k + 1,
            event.t,
            event.name
        )),
        note: log.incomplete.clone(),
        band_legend: Some(("impact window dT_i", WINDOW_BAND)),
        columns: vec![
            Column {
                x_range: (0.0, 1e3 * end),
                x_label: "time since contact, ms".into(),
                panels: vec![nu],
                markers: Vec::new(),
                bands: vec![(0.0, 1e3 * window)],
                band_colour: WINDOW_BAND,
            },
            time_column(x_range, vec![ratio], markers, Vec::new()),
        ],
    })
}

/// The compliance state `nu` of (12) from contact to `end` (s), in mm against ms, with `F_X`
/// frozen at `force` (N) and the contact at `speed` (m/s); its lowest value after the first
/// peak inside the impact window is a dot that says whether the impact is inelastic.
fn compliance_panel(params: &Params<f64>, (force, speed): (f64, f64), end: f64) -> Panel {
    let window = params.impact_window;
    let curve: Vec<(f64, f64)> = (0..=600)
        .map(|i| {
            let t = end * f64::from(i) / 600.0;
            (
                1e3 * t,
                1e3 * dfmav_model::deformation(params, force, speed, t),
            )
        })
        .collect();
    // The impact is inelastic when nu stays >= 0 over the window (SPEC 5.2): its lowest value
    // after the first peak (the wall springing back) decides.
    let peak = curve.iter().copied().fold(
        (0.0, f64::NEG_INFINITY),
        |a, p| if p.1 > a.1 { p } else { a },
    );
    let lowest = curve
        .iter()
        .filter(|p| p.0 >= peak.0 && p.0 <= 1e3 * window)
        .copied()
        .fold(peak, |a, p| if p.1 < a.1 { p } else { a });
    let mut nu = Panel::new(
        "compliance state nu of (12), F_X frozen at its impact value",
        "nu, mm",
        vec![Line {
            label: "nu".into(),
            colour: MEASURED,
            dashed: false,
            segments: vec![curve],
        }],
    );
    nu.zero = true;
    nu.dots.push(Dot {
        label: format!(
            "lowest after the peak {:.3} mm at {:.0} ms ({})",
            lowest.1,
            lowest.0,
            if lowest.1 < 0.0 {
                "< 0: elastic"
            } else if force >= 0.0 {
                ">= 0: inelastic"
            } else {
                "F_X < 0: elastic"
            }
        ),
        colour: if lowest.1 < 0.0 { IMPACT } else { FORCE },
        at: lowest,
    });
    nu
}

/// `F_X / alpha_V_dot` over the second before `event` against the inelastic threshold of
/// SPEC 5.2, over `x_range` (s); its value at the impact, `force` (N) over `speed` (m/s), is
/// a dot.
fn ratio_panel(
    log: &RunLog,
    event: &LoggedEvent,
    params: &Params<f64>,
    (force, speed): (f64, f64),
    x_range: (f64, f64),
) -> Panel {
    let threshold = dfmav_model::inelastic_threshold(params);
    // F_X / alpha_V_dot over the approach (the last second before the impact).
    let before: Vec<Sample> = log
        .samples
        .iter()
        .filter(|s| s.t >= event.t - 1.0 && s.t <= event.t)
        .copied()
        .collect();
    let ratio = |s: &Sample| {
        let state = State {
            x: s.x,
            xdot: s.xdot,
            z: s.z,
            zdot: 0.0,
            theta: s.theta,
            thetadot: s.thetadot,
        };
        let rate = state.contact_point_x_rate(params);
        if rate > 1e-3 { s.f_x / rate } else { f64::NAN }
    };
    let at_impact = if speed > 0.0 { force / speed } else { f64::NAN };
    let upper = threshold
        .map_or(5.0, |t| 2.5 * t)
        .max(1.3 * at_impact.abs());
    let mut ratio_lines = vec![Line::of("F_X / alpha_V_dot (log)", FORCE, &before, ratio)];
    if let Some(threshold) = threshold {
        ratio_lines.push(Line::constant(
            format!("inelastic above {threshold:.4} N s/m"),
            IMPACT,
            threshold,
            x_range,
        ));
    }
    let mut panel = Panel::new(
        "F_X / alpha_V_dot approaching the wall, against the threshold",
        "F_X / alpha_V_dot, N s/m",
        ratio_lines,
    );
    panel.y_limit = Some((0.0, upper));
    panel.zero = true;
    panel.dots.push(Dot {
        label: format!("at impact {at_impact:.3}"),
        colour: if event.name == "elastic" {
            IMPACT
        } else {
            FORCE
        },
        at: (event.t, at_impact),
    });
    panel
}

/// A column over the run's time axis, with the wall-contact bands and the event markers.
pub(super) fn time_column(
    x_range: (f64, f64),
    panels: Vec<Panel>,
    markers: Vec<Marker>,
    bands: Vec<(f64, f64)>,
) -> Column {
    Column {
        x_range,
        x_label: "time, s".into(),
        panels,
        markers,
        bands,
        band_colour: CONTACT_BAND,
    }
}
