//! The path figure's zoomed inset of the wall region: the stretch of the run from its first
//! contact event to a second after its last, with the vehicle's attitude at every impact,
//! release and phase start there, every second in contact and after a release, each numbered
//! and listed with its time.

use dfmav_model::Params;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::log::{RunLog, Sample};
use super::panels::{Chart, Y_LABEL_AREA, fail, font};
use super::path::{Pose, Ranges, View, draw_path_line, draw_vehicle, draw_wall_and_axes};
use super::{CONTACT_PATH, IMPACT, LIMIT, RELEASE, SKETCH};

/// Seconds shown before the first contact event.
const LEAD: f64 = 0.3;
/// Seconds shown after the last contact event.
const TAIL: f64 = 1.0;
/// Seconds between the sketches in contact and after a release.
const EVERY: f64 = 0.5;
/// A regular sketch is left out when another is closer than this, m.
const CROWDED: f64 = 0.05;
/// Sketches closer in time than this are one, with both labels, s.
const SAME_TIME: f64 = 0.005;
/// Height of a line of the key, px.
const KEY_ROW: i32 = 21;

/// One sketch of the inset.
struct KeyPose {
    t: f64,
    pose: Pose,
    /// What happens there (empty for a regular sketch).
    label: String,
    colour: RGBColor,
}

/// The inset: its time span, the sketches in time order, and its ranges.
pub(super) struct Inset {
    span: (f64, f64),
    poses: Vec<KeyPose>,
    ranges: Ranges,
}

impl Inset {
    /// The inset of `log`; `None` without an impact, resting contact or release.
    pub(super) fn of(log: &RunLog, params: &Params<f64>) -> Option<Self> {
        let events: Vec<_> = log
            .events
            .iter()
            .filter(|e| matches!(e.kind.as_str(), "impact" | "rest" | "release"))
            .collect();
        let (first, last) = (events.first()?.t, events.last()?.t);
        let (start, end) = log.span();
        let span = ((first - LEAD).max(start), (last + TAIL).min(end));
        let states = log.states_in(span);
        let at = |t: f64| {
            let k = log.samples.partition_point(|s| s.t < t);
            log.samples.get(k).or(log.samples.last()).map(pose)
        };
        let mut poses = Vec::new();
        let mut impacts = 0;
        for e in &events {
            let (label, colour, pose) = match e.kind.as_str() {
                "impact" => {
                    impacts += 1;
                    let before = e.before.or_else(|| {
                        let k = log.samples.partition_point(|s| s.t <= e.t);
                        k.checked_sub(1).and_then(|k| log.samples.get(k)).map(pose)
                    });
                    (format!("impact {impacts} ({})", e.name), IMPACT, before)
                }
                "rest" => ("resting contact".to_owned(), IMPACT, at(e.t)),
                _ => ("release".to_owned(), RELEASE, at(e.t)),
            };
            if let Some(pose) = pose {
                poses.push(KeyPose {
                    t: e.t,
                    pose,
                    label,
                    colour,
                });
            }
        }
        for v in &log.visits {
            match log.samples.get(v.states.0) {
                Some(s) if s.t > span.0 && s.t <= span.1 => poses.push(KeyPose {
                    t: s.t,
                    pose: pose(s),
                    label: v.name.clone(),
                    colour: if v.contact { CONTACT_PATH } else { SKETCH },
                }),
                _ => {}
            }
        }
        poses.sort_by(|a, b| a.t.total_cmp(&b.t));
        let poses = merge(poses);
        let poses = with_regular(poses, states);
        let ranges = View::around(
            states,
            (params.wall_position, 0.08),
            params.arm_length,
            (0.05, 0.0),
        )?;
        Some(Self {
            span,
            poses,
            ranges,
        })
    }

    /// Draws the inset's ranges on the path's `chart` as a dashed frame.
    pub(super) fn draw_bounds<DB: DrawingBackend>(
        &self,
        chart: &mut Chart<'_, DB>,
    ) -> Result<(), String>
    where
        DB::ErrorType: 'static,
    {
        let ((x0, x1), (z0, z1)) = self.ranges;
        chart
            .draw_series(DashedLineSeries::new(
                [(x0, z0), (x0, z1), (x1, z1), (x1, z0), (x0, z0)],
                6,
                4,
                LIMIT.stroke_width(1),
            ))
            .map_err(fail)?;
        chart
            .draw_series([Text::new(
                "inset below".to_owned(),
                (x0, z0),
                font(13).color(&LIMIT).pos(Pos::new(HPos::Right, VPos::Top)),
            )])
            .map_err(fail)?;
        Ok(())
    }

    /// Draws the inset in `area`: its title (with its zoom over the path's `main_scale`, m per
    /// px), the chart of the wall region with the path of its span and the numbered sketches,
    /// and the key of the sketches to its right.
    pub(super) fn draw<DB: DrawingBackend>(
        &self,
        area: &DrawingArea<DB, Shift>,
        log: &RunLog,
        params: &Params<f64>,
        main_scale: f64,
    ) -> Result<(), String>
    where
        DB::ErrorType: 'static,
    {
        let (width, height) = area.dim_in_pixel();
        let (width, height) = (
            i32::try_from(width).unwrap_or(1360),
            i32::try_from(height).unwrap_or(400),
        );
        let title_height = 34;
        // The chart as wide as its equal scales need, within 30-62 % of the width; the key beside.
        let ((x0, x1), (z0, z1)) = self.ranges;
        let plot_h = f64::from(height - title_height - 60);
        let wanted = ((x1 - x0) / (z1 - z0) * plot_h).ceil() as i32 + Y_LABEL_AREA + 20;
        let chart_width = wanted.clamp(width * 3 / 10, width * 62 / 100);
        let body = area.margin(title_height, 0, 0, 0);
        let (chart_area, key_area) = body.split_horizontally(chart_width);
        let chart_area = chart_area.margin(0, 0, 0, 20);
        let view = View::fit(
            self.ranges,
            (f64::from(chart_width - 20 - Y_LABEL_AREA), plot_h),
        );
        area.draw(&Text::new(
            format!(
                "wall region, zoomed x{:.1}: {:.2}-{:.2} s, the vehicle at each event and phase start",
                main_scale / view.scale,
                self.span.0,
                self.span.1,
            ),
            (Y_LABEL_AREA, 14),
            font(17).pos(Pos::new(HPos::Left, VPos::Center)),
        ))
        .map_err(fail)?;
        let mut chart = draw_wall_and_axes(&chart_area, &view, params.wall_position)?;
        for k in &self.poses {
            draw_vehicle(&mut chart, params, k.pose, k.colour, 1)?;
        }
        draw_path_line(&mut chart, log.states_in(self.span), view.scale)?;
        self.draw_numbers(&mut chart, view.scale)?;
        self.draw_key(&key_area, height - title_height)
    }

    /// Numbers each sketch on a white label above and left of its centre (clear of a level or
    /// a vertical path through it), moved right past the labels already placed there (at
    /// `scale` m per px).
    fn draw_numbers<DB: DrawingBackend>(
        &self,
        chart: &mut Chart<'_, DB>,
        scale: f64,
    ) -> Result<(), String>
    where
        DB::ErrorType: 'static,
    {
        let (step, rise) = (24.0 * scale, 18.0 * scale);
        let mut placed: Vec<(f64, f64)> = Vec::new();
        for (n, k) in self.poses.iter().enumerate() {
            let (x, z, _) = k.pose;
            let (mut x, z) = (x - step, z + rise);
            while placed
                .iter()
                .any(|&(a, b)| (a - x).abs() < step && (b - z).abs() < rise)
            {
                x += step;
            }
            placed.push((x, z));
            let (half_w, half_h) = (10.0 * scale, 8.0 * scale);
            chart
                .draw_series([Rectangle::new(
                    [(x - half_w, z - half_h), (x + half_w, z + half_h)],
                    WHITE.mix(0.85).filled(),
                )])
                .map_err(fail)?;
            chart
                .draw_series([Text::new(
                    format!("{}", n + 1),
                    (x, z),
                    font(15)
                        .color(&k.colour)
                        .pos(Pos::new(HPos::Center, VPos::Center)),
                )])
                .map_err(fail)?;
        }
        Ok(())
    }

    /// The key: each sketch's number, time and label in its colour, in as many columns as
    /// `height` (px) needs.
    fn draw_key<DB: DrawingBackend>(
        &self,
        area: &DrawingArea<DB, Shift>,
        height: i32,
    ) -> Result<(), String>
    where
        DB::ErrorType: 'static,
    {
        let rows = ((height - 20) / KEY_ROW).max(1);
        for (n, k) in self.poses.iter().enumerate() {
            let n = i32::try_from(n).unwrap_or(0);
            let (column, row) = (n / rows, n % rows);
            let (x, y) = (20 + 300 * column, 10 + row * KEY_ROW);
            let what = if k.label.is_empty() { "" } else { "  " };
            area.draw(&Text::new(
                format!("{:>2}   {:.2} s{what}{}", n + 1, k.t, k.label),
                (x, y),
                font(15).color(&k.colour),
            ))
            .map_err(fail)?;
        }
        Ok(())
    }
}

fn pose(s: &Sample) -> Pose {
    (s.x, s.z, s.theta)
}

/// `poses` (in time order) with those at the same time as one, with both labels and the first
/// one's pose and colour.
fn merge(poses: Vec<KeyPose>) -> Vec<KeyPose> {
    let mut merged: Vec<KeyPose> = Vec::new();
    for p in poses {
        match merged.last_mut() {
            Some(last) if p.t - last.t < SAME_TIME => {
                last.label = format!("{}, {}", last.label, p.label);
            }
            _ => merged.push(p),
        }
    }
    merged
}

/// `poses` with a regular sketch every `EVERY` s of `states` in wall contact and after a
/// release, where no other sketch is closer than `CROWDED`, in time order.
fn with_regular(mut poses: Vec<KeyPose>, states: &[Sample]) -> Vec<KeyPose> {
    let releases: Vec<f64> = poses
        .iter()
        .filter(|p| p.colour == RELEASE)
        .map(|p| p.t)
        .collect();
    let mut next = f64::NEG_INFINITY;
    for s in states {
        let after_release = releases.iter().any(|&r| s.t > r);
        if s.t + 1e-9 < next || !(s.contact || after_release) {
            continue;
        }
        let here = pose(s);
        if !(here.0.is_finite() && here.1.is_finite() && here.2.is_finite()) {
            continue;
        }
        next = s.t + EVERY;
        let clear = poses
            .iter()
            .all(|p| (p.pose.0 - here.0).hypot(p.pose.1 - here.1) >= CROWDED);
        if clear {
            poses.push(KeyPose {
                t: s.t,
                pose: here,
                label: String::new(),
                colour: if s.contact { CONTACT_PATH } else { SKETCH },
            });
        }
    }
    poses.sort_by(|a, b| a.t.total_cmp(&b.t));
    poses
}
