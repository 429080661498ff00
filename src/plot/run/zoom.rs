//! Zoomed windows of a run around its short events: each impact (a one-tick reset) and each
//! release with the rotation before it, where a whole-run time axis gives them a pixel.

use super::figures::{Limits, degrees, input_panels, two_columns};
use super::log::{RunLog, Sample};
use super::panels::{Line, Panel, PanelFigure};
use super::{LIMIT, MEASURED, REFERENCE};

/// Seconds shown before an impact or the phase a release ends.
const BEFORE: f64 = 0.1;
/// Seconds shown after an impact or a release.
const AFTER: f64 = 0.3;
/// The longest stretch shown before a release, s (a long phase ends in a rotation).
const LONGEST_LEAD: f64 = 1.0;

/// A window of a run: what it is about and its time span.
pub(super) struct Zoom {
    /// The file stem's suffix: `zoom_impact_<k>` or `zoom_release_<k>`.
    pub(super) suffix: String,
    /// What the figure's title says of it.
    pub(super) about: String,
    /// From and to, s, inside the log's span.
    pub(super) span: (f64, f64),
}

/// The windows of `log`: `BEFORE` to `AFTER` s around each impact, and from `BEFORE` s before
/// the phase a release ends (at most `LONGEST_LEAD` s before the release) to `AFTER` s after
/// it; a window with fewer than two states is left out.
pub(super) fn zoom_windows(log: &RunLog) -> Vec<Zoom> {
    let (first, last) = log.span();
    let mut windows = Vec::new();
    for (k, e) in log.impacts().enumerate() {
        windows.push(Zoom {
            suffix: format!("zoom_impact_{}", k + 1),
            about: format!("impact {} ({}) at t = {:.3} s", k + 1, e.name, e.t),
            span: (e.t - BEFORE, e.t + AFTER),
        });
    }
    for (k, e) in log.releases().enumerate() {
        // The phase the release ends: the one of the last state before it.
        let before = log.samples.partition_point(|s| s.t < e.t);
        let ended = log
            .visits
            .iter()
            .find(|v| v.states.0 < before && before <= v.states.1);
        let (name, start) = ended
            .and_then(|v| Some((v.name.as_str(), log.samples.get(v.states.0)?.t)))
            .unwrap_or(("", e.t));
        let from = (start - BEFORE).max(e.t - LONGEST_LEAD);
        let about = if name.is_empty() {
            format!("release {} at t = {:.3} s", k + 1, e.t)
        } else {
            format!(
                "release {} at t = {:.3} s, {name} phase from {start:.3} s",
                k + 1,
                e.t
            )
        };
        windows.push(Zoom {
            suffix: format!("zoom_release_{}", k + 1),
            about,
            span: (from, e.t + AFTER),
        });
    }
    windows.retain_mut(|w| {
        w.span = (w.span.0.max(first), w.span.1.min(last));
        log.states_in(w.span).len() >= 2
    });
    windows
}

/// The window `zoom` of `log`: the contact point against the wall, the horizontal speed and the
/// pitch beside the inputs (commanded and applied) and the forces, every tick drawn.
pub(super) fn zoom(log: &RunLog, zoom: &Zoom) -> PanelFigure {
    let states = log.states_in(zoom.span);
    let x_range = zoom.span;
    let mut contact_point = vec![Line::of("alpha_V (true)", MEASURED, states, |s| s.alpha_v)];
    if let Some(p) = &log.params {
        contact_point.push(Line::constant(
            format!("wall x = {:.2} m", p.wall_position),
            LIMIT,
            p.wall_position,
            x_range,
        ));
    }
    let left = vec![
        Panel::new(
            "contact point P_V1, horizontal position",
            "alpha_V, m",
            contact_point,
        )
        .min_span(0.01),
        Panel::new(
            "horizontal speed",
            "xdot, m/s",
            vec![Line::of("xdot (true)", MEASURED, states, |s: &Sample| {
                s.xdot
            })],
        )
        .min_span(0.05),
        Panel::new(
            "pitch",
            "theta, deg",
            vec![
                Line::of("theta (true)", MEASURED, states, |s| degrees(s.theta)),
                Line::of("theta* (reference)", REFERENCE, states, |s| {
                    degrees(s.theta_ref)
                })
                .dashed(),
            ],
        )
        .min_span(1.0),
    ];
    let right = input_panels(log, states, x_range, Limits::WhenReached).into();
    two_columns(
        log,
        &format!(
            "{}: {:.0} ms window, every state",
            zoom.about,
            1e3 * (x_range.1 - x_range.0)
        ),
        (x_range, true),
        left,
        right,
    )
}
