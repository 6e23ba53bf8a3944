//! PNG plots of a flight, like the paper's figures: the 3-D path (Fig. 5), altitude with a
//! zoomed view around each release (Figs. 6 and 7), attitude and rotor speeds.
//!
//! Text is drawn with the bundled DejaVu Sans (`assets/fonts/`), so no system font library is
//! needed.

use std::path::Path;

use plotters::prelude::*;

pub use super::chart::PlotError;

use super::chart::{COLORS, err, range, register, time_chart};
use super::series_plot::{Series, release_lines, time_series};
use crate::sim::{Flight, Sample};

/// Writes `path3d.png`, `altitude.png`, `attitude.png` and `rotors.png` into `dir`.
pub fn write_all(dir: &Path, flight: &Flight) -> Result<(), PlotError> {
    register();
    path3d(&dir.join("path3d.png"), flight)?;
    altitude(&dir.join("altitude.png"), flight)?;
    lines(
        &dir.join("attitude.png"),
        flight,
        "attitude",
        "angle [deg]",
        &["roll", "pitch", "yaw"],
        &|s: &Sample| s.attitude_rad.iter().map(|a| a.to_degrees()).collect(),
    )?;
    lines(
        &dir.join("rotors.png"),
        flight,
        "rotor speeds",
        "speed [rad/s]",
        &[
            "rotor 1 (front left)",
            "rotor 2 (front right)",
            "rotor 3 (rear right)",
            "rotor 4 (rear left)",
        ],
        &|s: &Sample| s.rotor_speed_radps.to_vec(),
    )?;
    // A flight in forward flight: its airspeed and bank (the release's effect on the wing).
    if flight.samples.iter().any(|s| s.airspeed_mps > 10.0) {
        lines(
            &dir.join("airspeed.png"),
            flight,
            "airspeed and bank",
            "airspeed [m/s], bank [deg]",
            &["true airspeed", "bank (roll)"],
            &|s: &Sample| vec![s.airspeed_mps, s.attitude_rad[0].to_degrees()],
        )?;
    }
    Ok(())
}

fn path3d(file: &Path, flight: &Flight) -> Result<(), PlotError> {
    let des: Vec<[f64; 3]> = flight.samples.iter().map(|x| x.pos_des_ned_m).collect();
    let act: Vec<[f64; 3]> = flight.samples.iter().map(|x| x.pos_ned_m).collect();
    let title = format!(
        "{}: desired and actual path ({})",
        flight.summary.scenario,
        flight.summary.controller.name()
    );
    draw_path3d(file, &title, Some((&des, "desired")), &act, &[])
}

type Area<'a> = DrawingArea<BitMapBackend<'a>, plotters::coord::Shift>;

/// How an altitude chart is labelled: the reference line's name, the axes, the smallest
/// altitude span shown.
struct AltitudeStyle {
    reference: &'static str,
    x_desc: &'static str,
    y_desc: &'static str,
    min_span_m: f64,
}

/// One altitude chart over `from..to`: the reference (black) and actual altitude, a green
/// line at each of `marks` (times within the range); the altitude axis fits the data.
#[allow(clippy::too_many_arguments)]
fn altitude_chart(
    file: &Path,
    area: &Area<'_>,
    title: &str,
    font: u32,
    (from, to): (f64, f64),
    reference: Vec<(f64, f64)>,
    actual: Vec<(f64, f64)>,
    marks: &[f64],
    style: &AltitudeStyle,
) -> Result<(), PlotError> {
    let yr = range(
        reference.iter().chain(actual.iter()).map(|p| p.1),
        0.15,
        style.min_span_m,
    );
    let mut chart = time_chart(
        file,
        area,
        title,
        font,
        from..to,
        yr.clone(),
        style.x_desc,
        style.y_desc,
    )?;
    release_lines(file, &mut chart, marks, &yr)?;
    chart
        .draw_series(LineSeries::new(reference, BLACK.stroke_width(1)))
        .map_err(|e| err(file, e))?
        .label(style.reference)
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK));
    chart
        .draw_series(LineSeries::new(actual, COLORS[1].stroke_width(2)))
        .map_err(|e| err(file, e))?
        .label("actual")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], COLORS[1]));
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::LowerRight)
        .border_style(BLACK)
        .background_style(WHITE.mix(0.8))
        .label_font(("sans-serif", 13))
        .draw()
        .map_err(|e| err(file, e))
}

/// One altitude chart of a scenario flight: desired and actual over `t`, the releases in it
/// marked.
fn altitude_panel(
    file: &Path,
    area: &Area<'_>,
    flight: &Flight,
    title: &str,
    t: std::ops::Range<f64>,
    font: u32,
) -> Result<(), PlotError> {
    let (from, to) = (t.start, t.end);
    let w = flight
        .samples
        .iter()
        .filter(|x| x.t_s >= from && x.t_s <= to);
    let des: Vec<(f64, f64)> = w.clone().map(|x| (x.t_s, -x.pos_des_ned_m[2])).collect();
    let act: Vec<(f64, f64)> = w.map(|x| (x.t_s, -x.pos_ned_m[2])).collect();
    let marks: Vec<f64> = flight
        .summary
        .events
        .iter()
        .map(|e| e.time_s)
        .filter(|t| *t >= from && *t <= to)
        .collect();
    let style = AltitudeStyle {
        reference: "desired",
        x_desc: "time [s]",
        y_desc: "altitude [m]",
        min_span_m: 0.2,
    };
    altitude_chart(
        file,
        area,
        title,
        font,
        (from, to),
        des,
        act,
        &marks,
        &style,
    )
}

fn altitude(file: &Path, flight: &Flight) -> Result<(), PlotError> {
    let root = BitMapBackend::new(file, (1200, 900)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(file, e))?;
    let events = &flight.summary.events;
    let (top, bottom) = root.split_vertically(if events.is_empty() { 900 } else { 520 });
    let s = &flight.samples;
    let t_end = s.last().map_or(1.0, |x| x.t_s);
    let draw = |area: &Area<'_>, title: String, from: f64, to: f64, font: u32| {
        altitude_panel(file, area, flight, &title, from..to, font)
    };
    draw(
        &top,
        format!(
            "{}: altitude ({}, vehicle {}); green: releases",
            flight.summary.scenario,
            flight.summary.controller.name(),
            flight.summary.vehicle
        ),
        0.0,
        t_end,
        22,
    )?;
    if !events.is_empty() {
        let cols = bottom.split_evenly((1, events.len()));
        for (area, e) in cols.iter().zip(events) {
            draw(
                area,
                format!(
                    "{:.0} s, {}: max {:.3} m",
                    e.time_s,
                    e.stations.join(" + "),
                    e.max_altitude_error_m
                ),
                (e.time_s - 5.0).max(0.0),
                (e.time_s + 40.0).min(t_end),
                16,
            )?;
        }
    }
    root.present().map_err(|e| err(file, e))
}

fn lines(
    file: &Path,
    flight: &Flight,
    what: &str,
    y_desc: &str,
    names: &[&str],
    value: &dyn Fn(&Sample) -> Vec<f64>,
) -> Result<(), PlotError> {
    let s = &flight.samples;
    let t: Vec<f64> = s.iter().map(|x| x.t_s).collect();
    let values: Vec<Vec<f64>> = s.iter().map(value).collect();
    let series: Vec<Series<'_>> = names
        .iter()
        .enumerate()
        .map(|(i, name)| Series {
            name,
            values: values.iter().map(|v| v[i]).collect(),
        })
        .collect();
    let marks: Vec<f64> = flight.summary.events.iter().map(|e| e.time_s).collect();
    let title = format!(
        "{}: {what} ({}); green: releases",
        flight.summary.scenario,
        flight.summary.controller.name()
    );
    time_series(file, &title, ("time [s]", y_desc), &t, &series, &marks)
}

/// A release on a ground-tool plot: its time, its label, its altitude excursion.
#[derive(Clone, Debug, PartialEq)]
pub struct Mark {
    pub t_s: f64,
    pub label: String,
    pub excursion_m: f64,
}

/// One altitude chart of a ground-tool flight over `from..to`: setpoint and actual, the
/// releases in it marked; the altitude axis fits what is in the window.
#[allow(clippy::too_many_arguments)]
fn series_panel(
    file: &Path,
    area: &Area<'_>,
    title: &str,
    font: u32,
    t: &[f64],
    alt: &[f64],
    sp: &[f64],
    marks: &[Mark],
    from: f64,
    to: f64,
) -> Result<(), PlotError> {
    let pick = |v: &[f64]| -> Vec<(f64, f64)> {
        t.iter()
            .zip(v)
            .filter(|(x, _)| **x >= from && **x <= to)
            .map(|(x, y)| (*x, *y))
            .collect()
    };
    let in_window: Vec<f64> = marks
        .iter()
        .map(|m| m.t_s)
        .filter(|t| *t >= from && *t <= to)
        .collect();
    let style = AltitudeStyle {
        reference: "setpoint",
        x_desc: "time since arming [s]",
        y_desc: "altitude above home [m]",
        min_span_m: 0.05,
    };
    let (des, act) = (pick(sp), pick(alt));
    altitude_chart(
        file,
        area,
        title,
        font,
        (from, to),
        des,
        act,
        &in_window,
        &style,
    )
}

/// `fly`'s altitude.png: the whole flight with the setpoint (green lines: releases), and a zoom
/// panel per release (5 s before to 40 s after), where a few centimetres show.
pub fn flight_altitude(
    file: &Path,
    title: &str,
    t: &[f64],
    alt: &[f64],
    sp: &[f64],
    marks: &[Mark],
) -> Result<(), PlotError> {
    register();
    let root = BitMapBackend::new(file, (1200, 900)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(file, e))?;
    let (top, bottom) = root.split_vertically(if marks.is_empty() { 900 } else { 520 });
    let t0 = t.first().copied().unwrap_or(0.0);
    let t_end = t.last().copied().unwrap_or(1.0).max(t0 + 1.0);
    let title = format!("{title}; green: releases");
    series_panel(file, &top, &title, 22, t, alt, sp, marks, t0, t_end)?;
    if !marks.is_empty() {
        let cols = bottom.split_evenly((1, marks.len()));
        for (area, m) in cols.iter().zip(marks) {
            let title = format!(
                "{:.1} s, {}: excursion {:.3} m",
                m.t_s, m.label, m.excursion_m
            );
            // Up to 40 s after, or until the setpoint moves on (the landing).
            let sp_at = t
                .iter()
                .zip(sp)
                .find(|(x, _)| **x >= m.t_s)
                .map(|(_, y)| *y);
            let moved = t
                .iter()
                .zip(sp)
                .find(|(x, y)| **x > m.t_s && sp_at.is_some_and(|a| (**y - a).abs() > 0.5));
            let end = moved.map_or(m.t_s + 40.0, |(x, _)| (*x + 2.0).min(m.t_s + 40.0));
            let (from, to) = ((m.t_s - 5.0).max(t0), end.min(t_end));
            series_panel(file, area, &title, 16, t, alt, sp, marks, from, to)?;
        }
    }
    root.present().map_err(|e| err(file, e))
}

/// The 3-D path (east, altitude, north) of `pos_ned`, the planned path if given, and a
/// labelled point at each release.
pub fn path_with_plan(
    file: &Path,
    title: &str,
    planned: Option<&[[f64; 3]]>,
    pos_ned: &[[f64; 3]],
    releases: &[([f64; 3], String)],
) -> Result<(), PlotError> {
    register();
    draw_path3d(
        file,
        title,
        planned.map(|p| (p, "planned")),
        pos_ned,
        releases,
    )
}

/// A 3-D chart (east, altitude, north) of the actual path, and of the desired one if given.
fn draw_path3d(
    file: &Path,
    title: &str,
    desired: Option<(&[[f64; 3]], &str)>,
    actual: &[[f64; 3]],
    releases: &[([f64; 3], String)],
) -> Result<(), PlotError> {
    let root = BitMapBackend::new(file, (1000, 800)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(file, e))?;
    let to_axes = |p: &[[f64; 3]]| -> Vec<(f64, f64, f64)> {
        p.iter().map(|p| (p[1], -p[2], p[0])).collect()
    };
    let act = to_axes(actual);
    let des = desired.map(|d| to_axes(d.0)).unwrap_or_default();
    let all = || des.iter().chain(act.iter());
    let xr = range(all().map(|p| p.0), 0.1, 1.0);
    let yr = range(all().map(|p| p.1), 0.1, 1.0);
    let zr = range(all().map(|p| p.2), 0.1, 1.0);
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 22))
        .margin(20)
        .build_cartesian_3d(xr, yr, zr)
        .map_err(|e| err(file, e))?;
    chart.with_projection(|mut p| {
        p.yaw = 0.6;
        p.pitch = 0.35;
        p.scale = 0.85;
        p.into_matrix()
    });
    chart
        .configure_axes()
        .x_labels(5)
        .y_labels(5)
        .z_labels(5)
        .draw()
        .map_err(|e| err(file, e))?;
    if let Some((_, label)) = desired {
        chart
            .draw_series(LineSeries::new(des, BLACK.stroke_width(1)))
            .map_err(|e| err(file, e))?
            .label(label)
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK));
    }
    chart
        .draw_series(LineSeries::new(act, COLORS[1].stroke_width(1)))
        .map_err(|e| err(file, e))?
        .label("actual")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], COLORS[1]));
    if !releases.is_empty() {
        let pts: Vec<(f64, f64, f64)> = releases.iter().map(|(p, _)| (p[1], -p[2], p[0])).collect();
        chart
            .draw_series(pts.iter().map(|p| Circle::new(*p, 6, COLORS[2].filled())))
            .map_err(|e| err(file, e))?
            .label("release")
            .legend(|(x, y)| Circle::new((x + 10, y), 5, COLORS[2].filled()));
        chart
            .draw_series(
                pts.iter()
                    .zip(releases)
                    .map(|(p, (_, l))| Text::new(format!("  {l}"), *p, ("sans-serif", 15))),
            )
            .map_err(|e| err(file, e))?;
    }
    chart
        .configure_series_labels()
        .border_style(BLACK)
        .background_style(WHITE.mix(0.8))
        .label_font(("sans-serif", 16))
        .draw()
        .map_err(|e| err(file, e))?;
    root.draw(&Text::new(
        "axes: east [m], altitude [m], north [m]",
        (20, 770),
        ("sans-serif", 14),
    ))
    .map_err(|e| err(file, e))?;
    root.present().map_err(|e| err(file, e))
}
