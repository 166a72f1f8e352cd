//! Figures: legend placement, axis ranges, ticks, and a drawn figure.

use super::style::{log_tick_labels, log_ticks};
use super::*;

fn scatter(points: Vec<(f64, f64)>) -> Figure {
    Figure {
        name: "t".into(),
        title: String::new(),
        x_label: String::new(),
        y_label: String::new(),
        log_x: false,
        log_y: false,
        series: vec![Series {
            label: "data".into(),
            points: points.iter().map(|&(x, y)| (x, y, None)).collect(),
            ..Default::default()
        }],
        fits: vec![],
        diagonal: false,
    }
}

#[test]
fn the_legend_sits_in_a_column_right_of_the_plot() {
    // The column is as wide as the widest entry needs, so no entry covers a point.
    let short = scatter(vec![(0.0, 1.0), (1.0, 2.0)]);
    let mut long = short.clone();
    long.series[0].label = "RD N=1024 gdot=1e-4, a long label".into();
    assert!(legend_width(&short) > 48, "{}", legend_width(&short));
    assert!(legend_width(&long) > legend_width(&short) + 100);
    // Nothing drawable (no point on a log axis): no entry, no column.
    let mut none = short.clone();
    none.log_y = true;
    none.series[0].points = vec![(1.0, -1.0, None)];
    assert_eq!(legend_width(&none), 0);
    // The drawn files are that much wider than the plot.
    let dir = tempfile::tempdir().unwrap();
    let files = draw(&long, dir.path()).unwrap();
    let svg = std::fs::read_to_string(&files[0]).unwrap();
    let width = SIZE.0 + legend_width(&long);
    assert!(svg.contains(&format!("width=\"{width}\"")), "{}", &svg[..200]);
}

#[test]
fn draws_a_log_log_figure_with_fit_and_error_bars() {
    let dir = tempfile::tempdir().unwrap();
    let fig = Figure {
        name: "t".into(),
        title: "tau against phi_J - phi".into(),
        x_label: "φ_J − φ".into(),
        y_label: "τ".into(),
        log_x: true,
        log_y: true,
        series: vec![Series {
            label: "gdot = 1e-4".into(),
            points: (1..6)
                .map(|k| (0.01 * k as f64, 10.0 / (0.01 * k as f64), Some(1.0)))
                .collect(),
            line: false,
            ..Default::default()
        }],
        fits: vec![FitLine {
            label: "beta = 1.00(2)".into(),
            amplitude: 10.0,
            exponent: -1.0,
            x_min: 0.01,
            x_max: 0.05,
            of_series: Some(0),
            dashed: false,
        }],
        diagonal: false,
    };
    let files = draw(&fig, dir.path()).unwrap();
    assert!(std::fs::read_to_string(&files[0]).unwrap().contains("gdot = 1e-4"));
    assert!(std::fs::metadata(&files[1]).unwrap().len() > 5000);
    let empty = Figure {
        series: vec![],
        fits: vec![],
        ..fig
    };
    assert!(draw(&empty, dir.path()).is_err());
}

/// Every point and both ends of every error bar lie inside the plotted ranges, on log
/// and linear axes (a bar reaching below zero on a log axis is drawn to the bottom).
#[test]
fn axis_ranges_hold_every_point_and_error_bar() {
    for (log_x, log_y) in [(false, false), (true, true), (false, true)] {
        let points: Vec<(f64, f64, Option<f64>)> = (1..40)
            .map(|k| {
                let x = 0.001 * k as f64 * k as f64;
                let y = 1e3 / x;
                // Bars of 1 % to 300 % of the value, some absent.
                let err = (k % 4 != 0).then_some(y * 0.01 * ((k * 37) % 300) as f64);
                (x, y, err)
            })
            .collect();
        let fig = Figure {
            log_x,
            log_y,
            series: vec![Series {
                points: points.clone(),
                // x bars of 40 % on every third point.
                x_errors: points
                    .iter()
                    .enumerate()
                    .map(|(k, p)| (k % 3 == 0).then_some(0.4 * p.0))
                    .collect(),
                ..Default::default()
            }],
            ..scatter(vec![])
        };
        let ((x0, x1), (y0, y1)) = axis_ranges(&fig).unwrap();
        let inside = |v: Option<f64>, lo: f64, hi: f64| v.is_none_or(|v| v >= lo && v <= hi);
        for (k, &(x, ..)) in points.iter().enumerate().filter(|(k, _)| k % 3 == 0) {
            let bar = [axis(0.6 * x, log_x), axis(1.4 * x, log_x)];
            assert!(
                bar.iter().all(|&v| inside(v, x0, x1)),
                "x bar {k} of {x} outside [{x0}, {x1}]"
            );
        }
        for (x, y, err) in points {
            assert!(
                inside(axis(x, log_x), x0, x1) && inside(axis(y, log_y), y0, y1),
                "({x}, {y})"
            );
            if let Some(e) = err {
                assert!(
                    inside(axis(y + e, log_y), y0, y1),
                    "bar top of ({x}, {y}) +- {e} outside [{y0}, {y1}]"
                );
                assert!(inside(axis(y - e, log_y), y0, y1), "bar bottom of ({x}, {y}) +- {e}");
            }
        }
    }
}

/// The labels of the ticks from 10^lo to 10^hi, exponents after `^`.
fn tick_labels(lo: f64, hi: f64) -> Vec<String> {
    let text = |(b, x): (String, Option<String>)| match x {
        Some(x) => format!("{b}^{x}"),
        None => b,
    };
    log_tick_labels(&log_ticks(lo, hi)).into_iter().map(text).collect()
}

#[test]
fn log_ticks_are_1_2_5_in_one_notation_per_axis() {
    // An axis that leaves 0.01 ... 9999 has every label as a power of ten.
    let t = tick_labels(-3.1, -0.9);
    assert_eq!(
        t,
        ["10^−3", "2×10^−3", "5×10^−3", "10^−2", "2×10^−2", "5×10^−2", "10^−1"]
    );
    assert_eq!(tick_labels(3.6, 4.4), ["5×10^3", "10^4", "2×10^4"]);
    assert_eq!(tick_labels(1.69, 2.25), ["50", "60", "70", "80", "90", "100", "150"]);
    // Many decades: only the decades.
    assert_eq!(log_ticks(0.0, 8.0).len(), 9);
    assert_eq!(tick_labels(6.05, 6.2), ["1.2×10^6", "1.3×10^6", "1.4×10^6", "1.5×10^6"]);
    // Too few 1-2-5 ticks: the 1.5 x 10^k tick reads as what it is (it read 0.01).
    assert_eq!(
        tick_labels(0.0133f64.log10(), 0.0333f64.log10()),
        ["0.015", "0.02", "0.03"]
    );
    assert_eq!(tick_labels(2.9, 3.4), ["800", "900", "1000", "1500", "2000"]);
    // Narrower than one step of those: evenly spaced (the means figure's 3.0-3.9 x 10^4
    // had one tick).
    let t = tick_labels(2.98e4f64.log10(), 3.98e4f64.log10());
    assert_eq!(t, ["3×10^4", "3.2×10^4", "3.4×10^4", "3.6×10^4", "3.8×10^4"]);
    assert_eq!(
        tick_labels(1.1f64.log10(), 1.2f64.log10()),
        ["1.1", "1.12", "1.14", "1.16", "1.18", "1.2"]
    );
    // Every label names its own tick: read back, it is the tick's value.
    for lo in [-1.9, -1.2, -0.3, 0.2, 1.1, 2.5, 4.1, 0.04, 2.01] {
        for width in [0.02, 0.1, 0.4] {
            let ticks = log_ticks(lo, lo + width);
            assert!(ticks.len() >= 3, "{lo} + {width}: {ticks:?}");
            for (v, (b, x)) in ticks.iter().zip(log_tick_labels(&ticks)) {
                let back: f64 = match &x {
                    Some(x) => {
                        b.trim_end_matches("×10").parse::<f64>().unwrap_or(1.0)
                            * 10f64.powf(x.replace('−', "-").parse().unwrap())
                    }
                    None => b.parse().unwrap(),
                };
                assert!(
                    (back.log10() - v).abs() < 1e-9,
                    "tick {} labelled {b} {x:?}",
                    10f64.powf(*v)
                );
            }
        }
    }
}

#[test]
fn marker_series_at_the_same_x_are_dodged_and_lines_stay() {
    let mut fig = scatter(vec![(0.8, 1.0), (0.81, 2.0)]);
    let series = |points: Vec<(f64, f64, Option<f64>)>, line: bool| Series {
        label: "s".into(),
        points,
        line,
        ..Default::default()
    };
    fig.series.push(series(vec![(0.8, 3.0, None)], false));
    fig.series.push(series(vec![(0.8, 4.0, None), (0.81, 1.0, None)], true));
    fig.series.push(series(vec![(0.9, 4.0, None)], false));
    let d = super::dodges(&fig);
    assert_eq!(d.len(), 4);
    assert!(d[0] < 0.0 && d[1] > 0.0 && (d[0] + d[1]).abs() < 1e-12, "{d:?}");
    assert_eq!((d[2], d[3]), (0.0, 0.0), "a line and a lone series stay");
    // Many at one x: the offsets together span at most 40 pixels.
    fig.series = (0..12)
        .map(|k| series(vec![(0.8, k as f64 + 1.0, None)], false))
        .collect();
    let d = super::dodges(&fig);
    let span = d.iter().cloned().fold(f64::MIN, f64::max) - d.iter().cloned().fold(f64::MAX, f64::min);
    assert!(span > 30.0 && span <= 40.0, "{span}");
}

#[test]
fn linear_ticks_print_the_digits_they_need() {
    use super::axes::{linear_ticks, shared_decimals, tick, tick_with};
    assert_eq!(tick(12000.000000001), "12000");
    assert_eq!(tick(0.8250000001), "0.825");
    assert_eq!(tick(-0.0), "0");
    assert_eq!(tick(2.5e6), "2.50e6");
    // One axis, one number of decimals: phi = 0.836 to 0.840 reads 0.840, not 0.84, at
    // the ticks plotters draws there; -0.000 reads 0.000.
    let ticks = linear_ticks(0.8358, 0.8402, 8);
    let d = shared_decimals(&ticks);
    let labels: Vec<String> = ticks.iter().map(|&v| tick_with(v, d)).collect();
    assert!(d == 3 && labels.contains(&"0.840".to_string()), "{labels:?}");
    assert!(labels.iter().all(|l| l.len() == 5), "{labels:?}");
    for (l, v) in labels.iter().zip(&ticks) {
        assert!((l.parse::<f64>().unwrap() - v).abs() < 1e-9, "{l} at {v}");
    }
    assert_eq!(tick_with(-0.0, 2), "0.00");
    assert_eq!(tick_with(2.5e6, 3), "2.50e6");
}

#[test]
fn a_fit_line_stays_inside_the_axes_and_reaches_their_border() {
    // Data y in [10, 100] on log axes; the fit is steeper than the data, so it starts
    // above the top of the axes and would have begun late (or stretched the axes).
    let mut fig = scatter(vec![(1.0, 100.0), (2.0, 40.0), (4.0, 10.0)]);
    (fig.log_x, fig.log_y) = (true, true);
    fig.fits.push(FitLine {
        label: "fit".into(),
        amplitude: 400.0,
        exponent: -2.0,
        x_min: 1.0,
        x_max: 4.0,
        of_series: Some(0),
        dashed: false,
    });
    let ((_, _), (y0, y1)) = axis_ranges(&fig).unwrap();
    let line = fit_points(&fig.fits[0], &fig);
    assert!(
        line.iter().all(|&(_, y)| y >= y0 - 1e-12 && y <= y1 + 1e-12),
        "{line:?}"
    );
    // It enters at the top border, and runs to its last x.
    assert!((line[0].1 - y1).abs() < 1e-12, "{:?} vs top {y1}", line[0]);
    assert!((line.last().unwrap().0 - 4f64.log10()).abs() < 1e-12);
    // A fit inside the axes starts at its first x.
    fig.fits[0].amplitude = 100.0;
    fig.fits[0].exponent = -1.0;
    let line = fit_points(&fig.fits[0], &fig);
    // Straight on log-log axes: its two ends.
    assert!(line[0].0.abs() < 1e-12 && line.len() == 2, "{line:?}");
    // A line steeper than the axes are tall enters at the top and leaves at the bottom.
    fig.fits[0].amplitude = 1e5;
    fig.fits[0].exponent = -8.0;
    let line = fit_points(&fig.fits[0], &fig);
    assert_eq!(line.len(), 2, "{line:?}");
    assert!(
        (line[0].1 - y1).abs() < 1e-12 && (line[1].1 - y0).abs() < 1e-12,
        "{line:?}"
    );
}
