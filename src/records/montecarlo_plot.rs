//! A Monte Carlo study's plots: `histograms.png` (each release's altitude excursion, position
//! error, recovery and tilt over the study's flights) and, when the interval between the
//! first two releases is swept, `exceedance.png` (each limit's exceedance probability
//! against the interval, with its 95 % interval).

use std::path::Path;

use plotters::prelude::*;

use super::chart::{COLORS, PlotError, err, legend, register};
use crate::sim::montecarlo::rows::{EventRow, RunRow};
use crate::sim::montecarlo::stats::StudySummary;

/// Bins of a histogram.
const BINS: usize = 40;

/// Writes the study's plots into `dir`.
pub fn write_all(
    dir: &Path,
    rows: &[RunRow],
    summary: &StudySummary,
    releases: usize,
) -> Result<(), PlotError> {
    register();
    histograms(&dir.join("histograms.png"), rows, summary, releases)?;
    if summary.intervals.len() >= 2 {
        exceedance(&dir.join("exceedance.png"), summary)?;
    }
    Ok(())
}

type Metric = (&'static str, fn(&EventRow) -> Option<f64>);

const METRICS: [Metric; 4] = [
    ("altitude excursion [m]", |e| Some(e.altitude_excursion_m)),
    ("position error [m]", |e| Some(e.position_error_m)),
    ("recovery (5 cm band) [s]", |e| e.recovery_s),
    ("tilt [deg]", |e| Some(e.tilt_deg)),
];

fn histograms(
    file: &Path,
    rows: &[RunRow],
    summary: &StudySummary,
    releases: usize,
) -> Result<(), PlotError> {
    let root = BitMapBackend::new(file, (1200, 900)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(file, e))?;
    let title = format!(
        "{}: {} flights ({} runs{}), {} controller",
        summary.scenario,
        summary.flights,
        summary.runs,
        if summary.intervals.len() > 1 {
            " x intervals"
        } else {
            ""
        },
        summary.controller.name()
    );
    let (top, body) = root.split_vertically(40);
    top.titled(&title, ("sans-serif", 20))
        .map_err(|e| err(file, e))?;
    for (area, (name, get)) in body.split_evenly((2, 2)).iter().zip(METRICS) {
        let per: Vec<Vec<f64>> = (0..releases)
            .map(|i| {
                rows.iter()
                    .filter_map(|r| r.events.get(i).and_then(get))
                    .filter(|v| v.is_finite())
                    .collect()
            })
            .collect();
        let hi = per.iter().flatten().fold(0.0f64, |a, &b| a.max(b));
        let hi = if hi > 0.0 { hi * 1.05 } else { 1.0 };
        let w = hi / BINS as f64;
        let counts: Vec<Vec<usize>> = per
            .iter()
            .map(|v| {
                let mut c = vec![0; BINS];
                for x in v {
                    c[((x / w) as usize).min(BINS - 1)] += 1;
                }
                c
            })
            .collect();
        let top = counts.iter().flatten().copied().max().unwrap_or(1).max(1);
        let mut chart = ChartBuilder::on(area)
            .margin(10)
            .x_label_area_size(40)
            .y_label_area_size(55)
            .build_cartesian_2d(0.0..hi, 0usize..(top + top / 10 + 1))
            .map_err(|e| err(file, e))?;
        chart
            .configure_mesh()
            .x_desc(name)
            .y_desc("flights")
            .label_style(("sans-serif", 13))
            .draw()
            .map_err(|e| err(file, e))?;
        for (i, c) in counts.iter().enumerate() {
            let color = COLORS[i % COLORS.len()];
            chart
                .draw_series(c.iter().enumerate().map(|(b, &n)| {
                    let x0 = b as f64 * w;
                    Rectangle::new([(x0, 0), (x0 + w, n)], color.mix(0.45).filled())
                }))
                .map_err(|e| err(file, e))?
                .label(format!("release {}", i + 1))
                .legend(move |(x, y)| {
                    Rectangle::new([(x, y - 5), (x + 15, y + 5)], color.filled())
                });
        }
        legend(file, &mut chart)?;
    }
    root.present().map_err(|e| err(file, e))
}

/// The curves: each limit's exceedance, then the sweep's criterion.
fn curves(summary: &StudySummary) -> Vec<(String, Vec<Point>)> {
    let n = summary.intervals.first().map_or(0, |i| i.exceedance.len());
    let mut curves: Vec<(String, Vec<Point>)> = (0..n)
        .map(|k| {
            let e = &summary.intervals[0].exceedance[k];
            (
                format!("{} > {}", e.metric, e.limit),
                summary
                    .intervals
                    .iter()
                    .filter_map(|i| {
                        Some((
                            i.interval_s?,
                            i.exceedance[k].probability,
                            i.exceedance[k].ci95,
                        ))
                    })
                    .collect(),
            )
        })
        .collect();
    if summary.intervals[0].unsettled_at_second_release.is_some() {
        curves.push((
            format!("not within {} m at the second release", summary.band_m),
            summary
                .intervals
                .iter()
                .filter_map(|i| {
                    let e = i.unsettled_at_second_release.as_ref()?;
                    Some((i.interval_s?, e.probability, e.ci95))
                })
                .collect(),
        ));
    }
    curves
}

/// A curve's point: interval, probability, its 95 % interval.
type Point = (f64, f64, [f64; 2]);

fn exceedance(file: &Path, summary: &StudySummary) -> Result<(), PlotError> {
    let root = BitMapBackend::new(file, (1000, 650)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(file, e))?;
    let xs: Vec<f64> = summary
        .intervals
        .iter()
        .filter_map(|i| i.interval_s)
        .collect();
    let (lo, hi) = (
        xs.iter().copied().fold(f64::INFINITY, f64::min),
        xs.iter().copied().fold(f64::NEG_INFINITY, f64::max),
    );
    let pad = ((hi - lo) * 0.03).max(0.5);
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!(
                "{}: probability of exceeding, against the release interval ({} runs each, 95 % intervals)",
                summary.scenario, summary.runs
            ),
            ("sans-serif", 17),
        )
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(60)
        .build_cartesian_2d((lo - pad)..(hi + pad), 0.0..1.05)
        .map_err(|e| err(file, e))?;
    chart
        .configure_mesh()
        .x_desc("interval between the first two releases [s]")
        .y_desc("probability")
        .label_style(("sans-serif", 13))
        .draw()
        .map_err(|e| err(file, e))?;
    let curves = curves(summary);
    for (k, (label, pts)) in curves.into_iter().enumerate() {
        let color = COLORS[k % COLORS.len()];
        chart
            .draw_series(pts.iter().map(|&(x, _, [a, b])| {
                PathElement::new(vec![(x, a), (x, b)], color.stroke_width(1))
            }))
            .map_err(|e| err(file, e))?;
        chart
            .draw_series(LineSeries::new(
                pts.iter().map(|&(x, p, _)| (x, p)),
                color.stroke_width(2),
            ))
            .map_err(|e| err(file, e))?
            .label(label)
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
            });
    }
    legend(file, &mut chart)?;
    root.present().map_err(|e| err(file, e))
}
