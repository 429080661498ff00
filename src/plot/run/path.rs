//! The x-z path (paper Fig. 4): the wall, the path by mode, sketches of the vehicle's attitude.

use dfmav_model::Params;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::inset::Inset;
use super::log::{RunLog, Sample};
use super::panels::{
    Chart, LegendMark, Y_LABEL_AREA, draw_legend, draw_title, fail, font, without_sharp_turns,
};
use super::{CONTACT_PATH, GRID, IMPACT, MEASURED, SKETCH, WALL, WALL_FILL, tick};

/// A vehicle's pose: `(x, z, theta)`, m, m and rad.
pub(super) type Pose = (f64, f64, f64);

/// The x-z path (paper Fig. 4), with a zoomed inset of the wall region under it when the run
/// meets the wall.
pub(super) fn draw_path<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    log: &RunLog,
) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    let Some(params) = log.params.as_ref() else {
        return Err("the scenario in the log's metadata cannot be rebuilt".into());
    };
    root.fill(&WHITE).map_err(fail)?;
    let (width, height) = root.dim_in_pixel();
    let (width, height) = (
        i32::try_from(width).unwrap_or(1400),
        i32::try_from(height).unwrap_or(1000),
    );
    draw_title(
        root,
        &log.title("path in the x-z plane, with the vehicle's attitude"),
        log.incomplete.as_deref(),
    )?;
    let wall = params.wall_position;
    draw_legend(
        root,
        &[
            ("free flight".into(), MEASURED, LegendMark::Line),
            ("wall contact".into(), CONTACT_PATH, LegendMark::Line),
            (format!("wall x = {wall:.2} m"), WALL_FILL, LegendMark::Band),
            ("attitude".into(), SKETCH, LegendMark::Line),
            ("at an impact".into(), IMPACT, LegendMark::Line),
        ],
        width - 25,
        34,
    )?;
    let header = 80;
    let reach = params.arm_length;
    let Some(ranges) = View::around(&log.samples, (wall, 0.25), reach, (0.2, 0.45)) else {
        return Err("no finite state to draw".into());
    };
    let inset = Inset::of(log, params);
    // With an inset the path takes the height its equal scales need (at least a third of the
    // figure), and the inset the rest.
    let main_height = match &inset {
        Some(_) => {
            let (plot_w, _) = plot_size((width, height - header));
            let natural = (ranges.1.1 - ranges.1.0) / (ranges.0.1 - ranges.0.0) * plot_w;
            (natural.ceil() as i32 + 20 + 60).clamp((height - header) / 3, (height - header) / 2)
        }
        None => height - header,
    };
    let view = View::fit(ranges, plot_size((width, main_height)));
    let area = root.margin(header, 20, 20, 20);
    let (area, below) = area.split_vertically(main_height - 20);
    let mut chart = draw_wall_and_axes(&area, &view, wall)?;
    let body = 2.0 * reach * params.arm_angle.cos();
    draw_sketches(&mut chart, log, params, body)?;
    let labels = draw_impact_sketches(&mut chart, log, params)?;
    // The path over the sketches, so that the short stretch on the wall stays visible.
    draw_path_line(&mut chart, &log.samples, view.scale)?;
    draw_impact_labels(&mut chart, &labels, wall - 0.05, reach, view.scale)?;
    draw_ends(&mut chart, log, body)?;
    match &inset {
        Some(inset) => {
            inset.draw_bounds(&mut chart)?;
            inset.draw(&below, log, params, view.scale)
        }
        None => Ok(()),
    }
}

/// The plotting area's width and height, px, of a chart in an area of `(width, height)` px
/// inside the figure's 20 px margins, with the axes' labels.
fn plot_size((width, height): (i32, i32)) -> (f64, f64) {
    (
        f64::from(width - 2 * 20 - Y_LABEL_AREA),
        f64::from(height - 20 - 60),
    )
}

/// The plane's window on the path, with equal scales on both axes.
pub(super) struct View {
    /// From the left to the right edge, m.
    pub(super) x: (f64, f64),
    /// From the bottom to the top edge, m.
    pub(super) z: (f64, f64),
    /// Metres per pixel on both axes.
    pub(super) scale: f64,
}

/// The horizontal and the vertical range of a view, m.
pub(super) type Ranges = ((f64, f64), (f64, f64));

impl View {
    /// The ranges around every finite state of `states` (`reach`, m, around each, and the wall
    /// at `wall` with `behind` m behind it), padded by `pad` m on every side and `room` m more
    /// above (for labels); `None` without a finite state.
    pub(super) fn around(
        states: &[Sample],
        (wall, behind): (f64, f64),
        reach: f64,
        (pad, room): (f64, f64),
    ) -> Option<Ranges> {
        let (mut x_low, mut x_high, mut z_low, mut z_high) =
            (wall, wall + behind, f64::INFINITY, f64::NEG_INFINITY);
        for s in states {
            if s.x.is_finite() && s.z.is_finite() {
                x_low = x_low.min(s.x - reach);
                x_high = x_high.max(s.x + reach);
                z_low = z_low.min(s.z - reach);
                z_high = z_high.max(s.z + reach);
            }
        }
        z_low.is_finite().then_some((
            (x_low - pad, x_high + pad),
            (z_low - pad, z_high + pad + room),
        ))
    }

    /// `ranges` widened to the aspect of a plotting area of `(plot_w, plot_h)` px, so that both
    /// axes have the same scale.
    pub(super) fn fit(
        ((x_low, x_high), (z_low, z_high)): Ranges,
        (plot_w, plot_h): (f64, f64),
    ) -> Self {
        let scale = ((x_high - x_low) / plot_w).max((z_high - z_low) / plot_h);
        let (xc, zc) = (0.5 * (x_low + x_high), 0.5 * (z_low + z_high));
        Self {
            x: (xc - 0.5 * scale * plot_w, xc + 0.5 * scale * plot_w),
            z: (zc - 0.5 * scale * plot_h, zc + 0.5 * scale * plot_h),
            scale,
        }
    }
}

/// The chart of `view` in `area`: the wall at `wall` (m) shaded behind its face, the grid and
/// the axes.
pub(super) fn draw_wall_and_axes<'a, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, Shift>,
    view: &View,
    wall: f64,
) -> Result<Chart<'a, DB>, String>
where
    DB::ErrorType: 'static,
{
    let ((x0, x1), (z0, z1)) = (view.x, view.z);
    let mut chart = ChartBuilder::on(area)
        .x_label_area_size(60)
        .y_label_area_size(Y_LABEL_AREA)
        .build_cartesian_2d(x0..x1, z0..z1)
        .map_err(fail)?;
    chart
        .draw_series([Rectangle::new([(wall, z0), (x1, z1)], WALL_FILL.filled())])
        .map_err(fail)?;
    chart
        .configure_mesh()
        .x_desc("x, m")
        .y_desc("z, m")
        .label_style(("sans-serif", 15))
        .axis_desc_style(("sans-serif", 17))
        .light_line_style(GRID)
        .max_light_lines(1)
        .bold_line_style(RGBColor(0xdd, 0xdd, 0xdd))
        .x_label_formatter(&tick)
        .y_label_formatter(&tick)
        .draw()
        .map_err(fail)?;
    chart
        .draw_series(LineSeries::new(
            [(wall, z0), (wall, z1)],
            WALL.stroke_width(3),
        ))
        .map_err(fail)?;
    Ok(chart)
}

/// Draws the path of `states`, free flight and wall contact in their colours, thinned to points
/// at least `scale` (m, about a pixel) apart.
pub(super) fn draw_path_line<DB: DrawingBackend>(
    chart: &mut Chart<'_, DB>,
    states: &[Sample],
    scale: f64,
) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    for (contact, points) in &mode_segments(states, scale) {
        let colour = if *contact { CONTACT_PATH } else { MEASURED };
        for piece in without_sharp_turns(chart, points) {
            chart
                .draw_series(LineSeries::new(piece, colour.stroke_width(3)))
                .map_err(fail)?;
        }
    }
    Ok(())
}

/// The path, split where the mode changes (wall contact or not, with the contact flag of each
/// piece), thinned to points at least `scale` (m, about a pixel) apart.
fn mode_segments(states: &[Sample], scale: f64) -> Vec<(bool, Vec<(f64, f64)>)> {
    let mut segment: Vec<(f64, f64)> = Vec::new();
    let mut mode = states.first().is_some_and(|s| s.contact);
    let mut segments = Vec::new();
    for s in states {
        if !(s.x.is_finite() && s.z.is_finite()) {
            continue;
        }
        if s.contact != mode {
            if let Some(&last) = segment.last() {
                segments.push((mode, std::mem::take(&mut segment)));
                segment.push(last);
            }
            mode = s.contact;
        }
        let far = segment
            .last()
            .is_none_or(|&(x, z)| (x - s.x).hypot(z - s.z) > scale);
        if far {
            segment.push((s.x, s.z));
        }
    }
    segments.push((mode, segment));
    segments
}

/// Draws the vehicle every half second where no other sketch is closer than its width `body`
/// (m), each with its time under it.
fn draw_sketches<DB: DrawingBackend>(
    chart: &mut Chart<'_, DB>,
    log: &RunLog,
    params: &Params<f64>,
    body: f64,
) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    let mut sketched: Vec<(f64, f64)> = Vec::new();
    let mut next = f64::NEG_INFINITY;
    let mut regular = Vec::new();
    for s in &log.samples {
        if s.t + 1e-9 < next || !(s.x.is_finite() && s.z.is_finite() && s.theta.is_finite()) {
            continue;
        }
        next = s.t + 0.5;
        if sketched
            .iter()
            .all(|&(x, z)| (x - s.x).hypot(z - s.z) >= body)
        {
            sketched.push((s.x, s.z));
            regular.push(*s);
        }
    }
    for s in &regular {
        draw_vehicle(chart, params, (s.x, s.z, s.theta), SKETCH, 1)?;
        chart
            .draw_series([Text::new(
                format!("{:.1} s", s.t),
                (s.x, s.z - 0.85 * params.arm_length),
                font(13)
                    .color(&SKETCH)
                    .pos(Pos::new(HPos::Center, VPos::Top)),
            )])
            .map_err(fail)?;
    }
    Ok(())
}

/// Draws the vehicle at each impact, in its pose before the reset (or the last state logged
/// before it); returns each pose drawn with its label.
fn draw_impact_sketches<DB: DrawingBackend>(
    chart: &mut Chart<'_, DB>,
    log: &RunLog,
    params: &Params<f64>,
) -> Result<Vec<(Pose, String)>, String>
where
    DB::ErrorType: 'static,
{
    let mut labels = Vec::new();
    for (k, e) in log.impacts().enumerate() {
        let before = e.before.or_else(|| {
            log.samples
                .iter()
                .rev()
                .find(|s| s.t <= e.t)
                .map(|s| (s.x, s.z, s.theta))
        });
        if let Some(pose) = before {
            draw_vehicle(chart, params, pose, IMPACT, 2)?;
            labels.push((
                pose,
                format!("impact {} ({}) at {:.2} s", k + 1, e.name, e.t),
            ));
        }
    }
    Ok(labels)
}

/// Draws the impact labels stacked above the highest impact sketch (`reach`, m, above it, a
/// line every 22 px at `scale` m/px), right-aligned at most at `right` (m, left of the wall).
fn draw_impact_labels<DB: DrawingBackend>(
    chart: &mut Chart<'_, DB>,
    labels: &[(Pose, String)],
    right: f64,
    reach: f64,
    scale: f64,
) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    let top = labels
        .iter()
        .map(|((_, z, _), _)| *z)
        .fold(f64::NEG_INFINITY, f64::max);
    for (k, ((x, _, _), label)) in labels.iter().enumerate() {
        let z = top + 1.0 * reach + 22.0 * scale * k as f64;
        chart
            .draw_series([Text::new(
                label.clone(),
                (x.min(right), z),
                font(15)
                    .color(&IMPACT)
                    .pos(Pos::new(HPos::Right, VPos::Center)),
            )])
            .map_err(fail)?;
    }
    Ok(())
}

/// Marks the first state "start" and the last "end" (or "last state" in an incomplete log),
/// each label left of the sketch of width `body` (m) drawn there.
fn draw_ends<DB: DrawingBackend>(
    chart: &mut Chart<'_, DB>,
    log: &RunLog,
    body: f64,
) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    for (s, label) in [
        (log.samples.first(), "start"),
        (
            log.samples.last(),
            if log.incomplete.is_some() {
                "last state"
            } else {
                "end"
            },
        ),
    ] {
        if let Some(s) = s {
            chart
                .draw_series([Circle::new((s.x, s.z), 6, BLACK.filled())])
                .map_err(fail)?;
            // Left of the sketch drawn there, clear of its outline.
            chart
                .draw_series([Text::new(
                    label.to_owned(),
                    (s.x - 0.5 * body - 0.06, s.z),
                    font(15).pos(Pos::new(HPos::Right, VPos::Center)),
                )])
                .map_err(fail)?;
        }
    }
    Ok(())
}

/// The vehicle at `(x, z, theta)`: the duct (contact points `P_V1`, `P_V2` at its lower
/// corners, arm `l_V` at `gamma_M` from the body axis) and `P_V1` as a dot.
pub(super) fn draw_vehicle<DB: DrawingBackend>(
    chart: &mut Chart<'_, DB>,
    params: &Params<f64>,
    (x, z, theta): Pose,
    colour: RGBColor,
    width: u32,
) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    let (c, s) = (
        params.arm_length * params.arm_angle.cos(),
        params.arm_length * params.arm_angle.sin(),
    );
    // Body frame to the plane, as in `alpha_V = x + l_V cos(theta + gamma_M)`,
    // `beta = z - l_V sin(theta + gamma_M)`.
    let (sin, cos) = theta.sin_cos();
    let place = |bx: f64, bz: f64| (x + bx * cos + bz * sin, z - bx * sin + bz * cos);
    let duct = [
        place(c, -s),
        place(c, 0.4 * s),
        place(-c, 0.4 * s),
        place(-c, -s),
        place(c, -s),
    ];
    chart
        .draw_series([PathElement::new(duct, colour.stroke_width(width))])
        .map_err(fail)?;
    chart
        .draw_series([Circle::new(place(c, -s), 3 + width, colour.filled())])
        .map_err(fail)?;
    Ok(())
}
