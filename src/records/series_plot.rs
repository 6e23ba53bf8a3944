//! Named series against time with a green line at each release: `sim`'s attitude, rotor and
//! airspeed plots, and `fly`'s airspeed plot (one drawing for both tools).

use std::path::Path;

use plotters::prelude::*;

use super::chart::{COLORS, PlotError, TimeChart, err, legend, range, register, time_chart};

/// One line of a time plot: its legend name and a value per sample time.
pub struct Series<'a> {
    pub name: &'a str,
    pub values: Vec<f64>,
}

/// Draws `series` against `t_s` into `file` (1200 x 600), a green vertical line at each time in
/// `marks_s`; the value axis fits every series.
pub fn time_series(
    file: &Path,
    title: &str,
    (x_desc, y_desc): (&str, &str),
    t_s: &[f64],
    series: &[Series<'_>],
    marks_s: &[f64],
) -> Result<(), PlotError> {
    register();
    let root = BitMapBackend::new(file, (1200, 600)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(file, e))?;
    let t0 = t_s.first().copied().unwrap_or(0.0).min(0.0);
    let t_end = t_s.last().copied().unwrap_or(1.0).max(t0 + 1.0);
    let yr = range(
        series.iter().flat_map(|s| s.values.iter().copied()),
        0.1,
        0.1,
    );
    let mut chart = time_chart(
        file,
        &root,
        title,
        22,
        t0..t_end,
        yr.clone(),
        x_desc,
        y_desc,
    )?;
    release_lines(file, &mut chart, marks_s, &yr)?;
    for (i, s) in series.iter().enumerate() {
        let c = COLORS[i % COLORS.len()];
        chart
            .draw_series(LineSeries::new(
                t_s.iter().copied().zip(s.values.iter().copied()),
                c.stroke_width(2),
            ))
            .map_err(|e| err(file, e))?
            .label(s.name)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c));
    }
    legend(file, &mut chart)?;
    root.present().map_err(|e| err(file, e))
}

/// A green vertical line across `y` at each time in `marks_s` (the releases).
pub(crate) fn release_lines(
    file: &Path,
    chart: &mut TimeChart<'_, '_>,
    marks_s: &[f64],
    y: &std::ops::Range<f64>,
) -> Result<(), PlotError> {
    for &t in marks_s {
        chart
            .draw_series(LineSeries::new(
                vec![(t, y.start), (t, y.end)],
                COLORS[2].stroke_width(1),
            ))
            .map_err(|e| err(file, e))?;
    }
    Ok(())
}
