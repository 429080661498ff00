//! Text on a figure: the font, text widths, the title with its note, horizontal legends, and
//! drawing errors as messages.

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use crate::plot::run::FAULT;

/// The width of `text` in the font of `size`, px.
pub(super) fn text_width<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    text: &str,
    size: u32,
) -> Result<i32, String>
where
    DB::ErrorType: 'static,
{
    let (w, _) = area.estimate_text_size(text, &font(size)).map_err(fail)?;
    Ok(i32::try_from(w).unwrap_or(200))
}

/// The figures' font, black, at `size` px.
pub(in crate::plot::run) fn font(size: u32) -> TextStyle<'static> {
    ("sans-serif", size).into_font().color(&BLACK)
}

/// A drawing error as the message a figure reports.
pub(in crate::plot::run) fn fail<E: std::error::Error + Send + Sync>(
    e: DrawingAreaErrorKind<E>,
) -> String {
    e.to_string()
}

/// Draws a figure's title at its top left, with `note` (why the log is incomplete) under it.
pub(in crate::plot::run) fn draw_title<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    note: Option<&str>,
) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    root.draw(&Text::new(title.to_owned(), (20, 22), font(24)))
        .map_err(fail)?;
    if let Some(note) = note {
        root.draw(&Text::new(
            note.to_owned(),
            (20, 54),
            font(15).color(&FAULT),
        ))
        .map_err(fail)?;
    }
    Ok(())
}

/// Draws a horizontal legend ending at `right` (px, centre height `y`); returns its left end.
pub(in crate::plot::run) fn draw_legend<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    entries: &[(String, RGBColor, LegendMark)],
    right: i32,
    y: i32,
) -> Result<i32, String>
where
    DB::ErrorType: 'static,
{
    let style = font(15);
    let mut x = right;
    for (label, colour, mark) in entries.iter().rev() {
        let (w, _) = root.estimate_text_size(label, &style).map_err(fail)?;
        x -= i32::try_from(w).unwrap_or(100);
        root.draw(&Text::new(
            label.clone(),
            (x, y),
            style.pos(Pos::new(HPos::Left, VPos::Center)),
        ))
        .map_err(fail)?;
        x -= 30;
        let (a, b) = ((x, y), (x + 24, y));
        match mark {
            LegendMark::Line => root.draw(&PathElement::new([a, b], colour.stroke_width(2))),
            LegendMark::Dashed => {
                for k in 0..3 {
                    root.draw(&PathElement::new(
                        [(x + 9 * k, y), (x + 9 * k + 6, y)],
                        colour.stroke_width(2),
                    ))
                    .map_err(fail)?;
                }
                Ok(())
            }
            LegendMark::Dot => root.draw(&Circle::new((x + 12, y), 5, colour.filled())),
            LegendMark::Band => root.draw(&Rectangle::new(
                [(x, y - 7), (x + 24, y + 7)],
                colour.filled(),
            )),
        }
        .map_err(fail)?;
        x -= 22;
    }
    Ok(x)
}

/// The mark a legend entry shows before its label.
#[derive(Clone, Copy)]
pub(in crate::plot::run) enum LegendMark {
    /// A solid line.
    Line,
    /// A dashed line.
    Dashed,
    /// A filled dot.
    Dot,
    /// A filled band.
    Band,
}
