//! The paper's figures as PNG:
//! * `fig6_success.png`: successes per 100 episodes against interval, FCS (upper) and CCS
//!   (lower), every seed thin, the median bold, the threshold dashed, criterion intervals as
//!   vertical lines;
//! * `fig7_trajectories.png`: evaluation trajectories (learning off) of trained FCS and CCS
//!   robots of one seed;
//! * `fig8_activated_rules.png`: fired rules against the view angle to the light, one line per
//!   kind of action, for all rules, photo rules and IR rules (rows), FCS and CCS (columns);
//! * `fig9_biased_rules.png`: the same for fired rules biased by the SLGA (photo, IR).

use std::path::Path;

use anyhow::Result;
use cfcs::ActionKind;
use khepera::render::{draw_err, draw_trajectories, ensure_font, Panel, RenderError};
use khepera::WorldSpec;
use plotters::coord::Shift;
use plotters::prelude::*;

use crate::compare::RunSummary;
use crate::config::ExperimentConfig;
use crate::experiment::{Activations, ANGLE_BINS};

type Area<'a> = DrawingArea<BitMapBackend<'a>, Shift>;

const ARM_COLOURS: [RGBColor; 2] = [RGBColor(31, 119, 180), RGBColor(214, 39, 40)];
const KIND_COLOURS: [RGBColor; 4] = [
    RGBColor(44, 160, 44),
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(127, 127, 127),
];

fn median(xs: Vec<f64>) -> f64 {
    crate::stats::spread(&xs).map_or(0.0, |s| s.median)
}

fn success_panel(
    area: &Area,
    title: &str,
    runs: &[RunSummary],
    cfg: &ExperimentConfig,
    colour: RGBColor,
    path: &Path,
) -> Result<(), RenderError> {
    let err = draw_err(path);
    let max_len = runs
        .iter()
        .map(|r| r.successes.len())
        .max()
        .unwrap_or(1)
        .max(1);
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(35)
        .y_label_area_size(45)
        .build_cartesian_2d(
            0.5f64..max_len as f64 + 0.5,
            0f64..cfg.interval_episodes as f64,
        )
        .map_err(&err)?;
    chart
        .configure_mesh()
        .x_desc("interval (100 episodes)")
        .x_label_formatter(&|x| format!("{x:.0}"))
        .y_label_formatter(&|y| format!("{y:.0}"))
        .y_desc("successes per interval")
        .draw()
        .map_err(&err)?;
    let thr = cfg.criterion.successes as f64;
    chart
        .draw_series(DashedLineSeries::new(
            vec![(0.5, thr), (max_len as f64 + 0.5, thr)],
            6,
            4,
            BLACK.stroke_width(1),
        ))
        .map_err(&err)?;
    for r in runs {
        chart
            .draw_series(LineSeries::new(
                r.successes
                    .iter()
                    .enumerate()
                    .map(|(i, &s)| (i as f64 + 1.0, s as f64)),
                colour.mix(0.25).stroke_width(1),
            ))
            .map_err(&err)?;
        if let Some(c) = r.criterion_interval {
            chart
                .draw_series(LineSeries::new(
                    vec![(c as f64, 0.0), (c as f64, cfg.interval_episodes as f64)],
                    colour.mix(0.35).stroke_width(1),
                ))
                .map_err(&err)?;
        }
    }
    // Median over the runs still going at each interval (a run that met the criterion stops).
    let med: Vec<(f64, f64)> = (0..max_len)
        .filter_map(|i| {
            let xs: Vec<f64> = runs
                .iter()
                .filter_map(|r| r.successes.get(i).map(|&s| s as f64))
                .collect();
            (!xs.is_empty()).then(|| (i as f64 + 1.0, median(xs)))
        })
        .collect();
    chart
        .draw_series(LineSeries::new(med, colour.stroke_width(3)))
        .map_err(&err)?
        .label("median of running seeds")
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(3)));
    let crit: Vec<f64> = runs
        .iter()
        .map(|r| r.criterion_interval.unwrap_or(cfg.max_intervals + 1) as f64)
        .collect();
    let reached = runs
        .iter()
        .filter(|r| r.criterion_interval.is_some())
        .count();
    if reached * 2 > runs.len() {
        let m = median(crit);
        chart
            .draw_series(LineSeries::new(
                vec![(m, 0.0), (m, cfg.interval_episodes as f64)],
                BLACK.stroke_width(2),
            ))
            .map_err(&err)?
            .label(format!("median criterion interval {m:.1}"))
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK.stroke_width(2)));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .position(SeriesLabelPosition::UpperLeft)
        .draw()
        .map_err(&err)?;
    Ok(())
}

/// Fig. 6 from the per-run successes of both arms.
pub fn fig6(
    path: &Path,
    cfg: &ExperimentConfig,
    fcs: &[RunSummary],
    ccs: &[RunSummary],
) -> Result<()> {
    ensure_font()?;
    let root = BitMapBackend::new(path, (900, 900)).into_drawing_area();
    root.fill(&WHITE).map_err(draw_err(path))?;
    let areas = root.split_evenly((2, 1));
    let title = |name: &str, runs: &[RunSummary]| {
        let reached = runs
            .iter()
            .filter(|r| r.criterion_interval.is_some())
            .count();
        format!(
            "{name}: successes per 100 episodes ({} seeds, {reached} reached the criterion)",
            runs.len()
        )
    };
    success_panel(
        &areas[0],
        &title("FCS", fcs),
        fcs,
        cfg,
        ARM_COLOURS[0],
        path,
    )?;
    success_panel(
        &areas[1],
        &title("CCS", ccs),
        ccs,
        cfg,
        ARM_COLOURS[1],
        path,
    )?;
    root.present().map_err(draw_err(path))?;
    Ok(())
}

/// Fig. 7: evaluation trajectories of a trained FCS (upper) and CCS (lower) robot.
pub fn fig7(path: &Path, world: &WorldSpec, fcs: Panel, ccs: Panel) -> Result<()> {
    draw_trajectories(path, world, &[fcs, ccs])?;
    Ok(())
}

fn activation_panel(
    area: &Area,
    title: &str,
    counts: &[Vec<u64>],
    path: &Path,
) -> Result<(), RenderError> {
    let err = draw_err(path);
    let ymax = counts.iter().flatten().copied().max().unwrap_or(0).max(1) as f64 * 1.1;
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", 17))
        .margin(10)
        .x_label_area_size(32)
        .y_label_area_size(55)
        .build_cartesian_2d(-180f64..180f64, 0f64..ymax)
        .map_err(&err)?;
    chart
        .configure_mesh()
        .x_desc("view angle to the light (deg, + = left)")
        .x_label_formatter(&|x| format!("{x:.0}"))
        .y_label_formatter(&|y| format!("{y:.0}"))
        .y_desc("fired rules")
        .draw()
        .map_err(&err)?;
    for (k, kind) in ActionKind::ALL.iter().enumerate() {
        let colour = KIND_COLOURS[k];
        let pts: Vec<(f64, f64)> = (0..ANGLE_BINS)
            .map(|b| (-175.0 + 10.0 * b as f64, counts[k][b] as f64))
            .collect();
        chart
            .draw_series(LineSeries::new(pts, colour.stroke_width(2)))
            .map_err(&err)?
            .label(kind.name())
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2))
            });
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .position(SeriesLabelPosition::UpperRight)
        .draw()
        .map_err(&err)?;
    Ok(())
}

/// Fig. 8: fired rules by view angle and kind of action, all / photo / IR rules, FCS and CCS.
pub fn fig8(path: &Path, fcs: &Activations, ccs: &Activations) -> Result<()> {
    ensure_font()?;
    let root = BitMapBackend::new(path, (1200, 1200)).into_drawing_area();
    root.fill(&WHITE).map_err(draw_err(path))?;
    let areas = root.split_evenly((3, 2));
    let rows = [
        ("all rules", &fcs.all, &ccs.all),
        ("photo rules", &fcs.photo, &ccs.photo),
        ("IR rules", &fcs.ir, &ccs.ir),
    ];
    for (r, (name, f, c)) in rows.iter().enumerate() {
        activation_panel(&areas[2 * r], &format!("FCS: {name}"), f, path)?;
        activation_panel(&areas[2 * r + 1], &format!("CCS: {name}"), c, path)?;
    }
    root.present().map_err(draw_err(path))?;
    Ok(())
}

/// Fig. 9: fired rules biased by the SLGA, photo (left) and IR (right).
pub fn fig9(path: &Path, ccs: &Activations) -> Result<()> {
    ensure_font()?;
    let root = BitMapBackend::new(path, (1200, 450)).into_drawing_area();
    root.fill(&WHITE).map_err(draw_err(path))?;
    let areas = root.split_evenly((1, 2));
    activation_panel(
        &areas[0],
        "CCS: fired photo rules biased by the SLGA",
        &ccs.biased_photo,
        path,
    )?;
    activation_panel(
        &areas[1],
        "CCS: fired IR rules biased by the SLGA",
        &ccs.biased_ir,
        path,
    )?;
    root.present().map_err(draw_err(path))?;
    Ok(())
}
