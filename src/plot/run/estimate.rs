//! `<log>_estimate`: the flight computer's estimate against the true state, from
//! `/dfmav/estimate` beside `/dfmav/state` (a run with `[sensors] kind = "imu"`): each error with
//! the filter's +-3 sigma, the fixes' innovations, the biases and the wall.

use plotters::prelude::RGBColor;

use super::figures::time_column;
use super::log::{EstimateSample, RunLog};
use super::panels::{Line, Panel, PanelFigure, decimate};
use super::{CONTACT_BAND, ERROR, LIMIT, MEASURED, NORMAL, REFERENCE, WALL};

const SIGMA: RGBColor = LIMIT;
const INNOVATION_Z: RGBColor = NORMAL;

/// A line of points `(t, value)`, decimated like the others.
fn line(label: &str, colour: RGBColor, points: &[(f64, f64)]) -> Line {
    Line {
        label: label.to_owned(),
        colour,
        dashed: false,
        segments: decimate(points),
    }
}

/// A vertical range that holds all but the largest 0.5 % of `values` (with room): the start's
/// wide covariance and a rejected outlier's innovation would flatten everything else.
fn robust_limit(values: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    let mut sizes: Vec<f64> = values.map(f64::abs).filter(|v| v.is_finite()).collect();
    if sizes.is_empty() {
        return None;
    }
    sizes.sort_by(f64::total_cmp);
    let k = (sizes.len() as f64 * 0.995) as usize;
    let size = sizes.get(k.min(sizes.len() - 1)).copied().unwrap_or(0.0);
    (size > 0.0).then_some((-1.5 * size, 1.5 * size))
}

/// [`robust_limit`] of a panel's lines.
fn clipped(mut panel: Panel) -> Panel {
    panel.y_limit = robust_limit(
        panel
            .lines
            .iter()
            .flat_map(|l| l.segments.iter().flatten().map(|p| p.1)),
    );
    panel
}

/// The estimate's pairs with the true state of the same tick.
fn pairs(log: &RunLog) -> Vec<(&EstimateSample, &super::log::Sample)> {
    log.estimates
        .iter()
        .filter(|e| e.valid)
        .filter_map(|e| {
            let k = log.samples.partition_point(|s| s.t < e.t);
            log.samples.get(k).filter(|s| s.t == e.t).map(|s| (e, s))
        })
        .collect()
}

/// The error of one state, scaled, with the filter's +-3 sigma.
fn error_panel(
    title: &str,
    y_label: &str,
    scale: f64,
    pairs: &[(&EstimateSample, &super::log::Sample)],
    error: fn(&EstimateSample, &super::log::Sample) -> (f64, f64),
) -> Panel {
    let mut errors = Vec::with_capacity(pairs.len());
    let mut upper = Vec::with_capacity(pairs.len());
    let mut lower = Vec::with_capacity(pairs.len());
    for (e, s) in pairs {
        let (value, variance) = error(e, s);
        let sigma = 3.0 * variance.max(0.0).sqrt();
        errors.push((e.t, scale * value));
        upper.push((e.t, scale * sigma));
        lower.push((e.t, -scale * sigma));
    }
    let mut panel = Panel::error(title, y_label, line("estimate - true", ERROR, &errors));
    panel
        .lines
        .push(line("+-3 sigma (filter)", SIGMA, &upper).dashed());
    panel.lines.push(line("", SIGMA, &lower).dashed());
    clipped(panel)
}

/// The figure, or `None` for a log without estimates.
pub(super) fn estimate(log: &RunLog) -> Option<PanelFigure> {
    let pairs = pairs(log);
    if pairs.len() < 2 {
        return None;
    }
    let x_range = log.span();
    let bands = log.contact_bands();
    let errors = vec![
        error_panel("x error", "x~, mm", 1e3, &pairs, |e, s| {
            (e.x - s.x, e.var[0])
        }),
        error_panel("z error", "z~, mm", 1e3, &pairs, |e, s| {
            (e.z - s.z, e.var[1])
        }),
        error_panel(
            "horizontal speed error",
            "xdot~, mm/s",
            1e3,
            &pairs,
            |e, s| (e.xdot - s.xdot, e.var[2]),
        ),
        error_panel(
            "vertical speed error",
            "zdot~, mm/s",
            1e3,
            &pairs,
            |e, s| (e.zdot - s.zdot, e.var[3]),
        ),
        error_panel("pitch error", "theta~, mrad", 1e3, &pairs, |e, s| {
            (e.theta - s.theta, e.var[4])
        }),
    ];
    // The innovations of each fix (when the counts of fused or rejected fixes move).
    let mut innovations: [Vec<(f64, f64)>; 3] = Default::default();
    let mut last = None;
    for e in log.estimates.iter().filter(|e| e.valid) {
        let count = (e.fused, e.rejections);
        if last.is_some_and(|l| l != count) {
            for (points, value) in innovations.iter_mut().zip(e.innovations) {
                points.push((e.t, 1e3 * value));
            }
        }
        last = Some(count);
    }
    let [ix, iz, it] = &innovations;
    let fused = log.estimates.last().map_or(0, |e| e.fused);
    let rejected = log.estimates.last().map_or(0, |e| e.rejections);
    let valid = || log.estimates.iter().filter(|e| e.valid);
    let series = |f: fn(&EstimateSample) -> f64| -> Vec<(f64, f64)> {
        valid().map(|e| (e.t, f(e))).collect()
    };
    let mut wall = Panel::new(
        "the wall the computer uses",
        "wall x, m",
        vec![line("estimate", MEASURED, &series(|e| e.wall))],
    );
    if let Some(p) = &log.params {
        wall.lines.push(Line::constant(
            format!("true wall {:.4} m", p.wall_position),
            WALL,
            p.wall_position,
            x_range,
        ));
    }
    let right = vec![
        clipped(
            Panel::error(
                format!("fix innovations ({fused} fused, {rejected} rejected; outliers off scale)"),
                "mm",
                line("x", ERROR, ix),
            )
            .with(line("z", INNOVATION_Z, iz)),
        ),
        clipped(Panel::error(
            "pitch innovation",
            "mrad",
            line("theta", ERROR, it),
        )),
        Panel::new(
            "gyro bias",
            "b_g, mrad/s",
            vec![line("estimate", MEASURED, &series(|e| 1e3 * e.biases[0]))],
        ),
        Panel::new(
            "accelerometer biases",
            "m/s^2",
            vec![
                line("b_ax (body x)", MEASURED, &series(|e| e.biases[1])),
                line("b_az (thrust axis)", REFERENCE, &series(|e| e.biases[2])),
            ],
        ),
        wall,
    ];
    let markers = log.markers(false);
    Some(PanelFigure {
        title: log.title("the estimate against the true state, with the filter's +-3 sigma"),
        note: log.incomplete.clone(),
        band_legend: (!bands.is_empty()).then_some(("wall contact (VI)", CONTACT_BAND)),
        columns: vec![
            time_column(x_range, errors, markers.clone(), bands.clone()),
            time_column(x_range, right, markers, bands),
        ],
    })
}
