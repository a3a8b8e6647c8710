//! The paper's figures as PNG:
//! * `fig6_success.png`: successes per 100 episodes against interval, FCS (upper) and CCS
//!   (lower), every seed thin, the median bold, the threshold dashed, criterion intervals as
//!   vertical lines;
//! * `fig7_trajectories.png`: evaluation trajectories (learning off) of trained FCS and CCS
//!   robots of one seed;
//! * `fig_km_criterion.png`: Kaplan-Meier curves of the time to criterion, both arms;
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

use crate::compare::{RunSummary, Summary};
use cfcs_experiment::config::ExperimentConfig;
use cfcs_experiment::experiment::{Activations, Arm, ANGLE_BINS};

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

/// Fig. 6 from the per-run successes: one panel per arm given (FCS upper, CCS lower in a
/// comparison; only the arm that ran for a single run).
pub fn fig6(path: &Path, cfg: &ExperimentConfig, arms: &[(Arm, &[RunSummary])]) -> Result<()> {
    ensure_font()?;
    let root = BitMapBackend::new(path, (900, 450 * arms.len().max(1) as u32)).into_drawing_area();
    root.fill(&WHITE).map_err(draw_err(path))?;
    let areas = root.split_evenly((arms.len().max(1), 1));
    for ((arm, runs), area) in arms.iter().zip(&areas) {
        let reached = runs
            .iter()
            .filter(|r| r.criterion_interval.is_some())
            .count();
        let title = format!(
            "{}: successes per 100 episodes ({} seed{}, {reached} reached the criterion)",
            arm.name().to_uppercase(),
            runs.len(),
            if runs.len() == 1 { "" } else { "s" }
        );
        let colour = ARM_COLOURS[(*arm == Arm::Ccs) as usize];
        success_panel(area, &title, runs, cfg, colour, path)?;
    }
    root.present().map_err(draw_err(path))?;
    Ok(())
}

/// The Kaplan-Meier curves of the time to criterion of both arms: the share of seeds that have
/// not yet met the terminal criterion against the interval, censored runs marked at the cap.
pub fn fig_km(path: &Path, cfg: &ExperimentConfig, s: &Summary) -> Result<()> {
    ensure_font()?;
    let root = BitMapBackend::new(path, (900, 520)).into_drawing_area();
    root.fill(&WHITE).map_err(draw_err(path))?;
    let err = draw_err(path);
    let cap = cfg.max_intervals as f64;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!(
                "Time to the terminal criterion (Kaplan-Meier, {} paired seeds; log-rank p = {:.3}, Wilcoxon p = {:.3})",
                s.seeds.len(),
                s.tests.log_rank_p,
                s.tests.wilcoxon_p
            ),
            ("sans-serif", 18),
        )
        .margin(14)
        .x_label_area_size(35)
        .y_label_area_size(50)
        .build_cartesian_2d(0f64..cap + 0.5, 0f64..1.02f64)
        .map_err(&err)?;
    chart
        .configure_mesh()
        .x_desc("interval (100 episodes)")
        .y_desc("share of seeds not yet at the criterion")
        .x_label_formatter(&|x| format!("{x:.0}"))
        .y_label_formatter(&|y| format!("{y:.1}"))
        .draw()
        .map_err(&err)?;
    for (k, (arm, steps, runs)) in [
        (Arm::Fcs, &s.kaplan_meier.fcs, &s.arms.fcs),
        (Arm::Ccs, &s.kaplan_meier.ccs, &s.arms.ccs),
    ]
    .into_iter()
    .enumerate()
    {
        let colour = ARM_COLOURS[k];
        let mut pts = vec![(0.0, 1.0)];
        let mut last = 1.0;
        for st in steps.iter() {
            pts.push((st.time, last));
            pts.push((st.time, st.survival));
            last = st.survival;
        }
        pts.push((cap, last));
        chart
            .draw_series(LineSeries::new(pts, colour.stroke_width(3)))
            .map_err(&err)?
            .label(format!(
                "{} ({}/{} reached)",
                arm.name().to_uppercase(),
                runs.reached,
                runs.runs.len()
            ))
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(3))
            });
        let censored = runs.runs.len() - runs.reached;
        if censored > 0 {
            chart
                .draw_series(std::iter::once(Cross::new(
                    (cap, last),
                    6,
                    colour.stroke_width(2),
                )))
                .map_err(&err)?;
        }
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .position(SeriesLabelPosition::UpperRight)
        .draw()
        .map_err(&err)?;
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
/// Firings with no rule matching count in "all" only: a rule that did not match is neither a
/// photo nor an IR rule.
pub fn fig8(path: &Path, fcs: &Activations, ccs: &Activations) -> Result<()> {
    ensure_font()?;
    let root = BitMapBackend::new(path, (1200, 1200)).into_drawing_area();
    root.fill(&WHITE).map_err(draw_err(path))?;
    let areas = root.split_evenly((3, 2));
    let all = |a: &Activations| {
        format!(
            "all fired rules ({:.0}% with no rule matching)",
            100.0 * a.no_match_share()
        )
    };
    let rows = [
        (all(fcs), all(ccs), &fcs.all, &ccs.all),
        (
            "photo rules (matched firings)".to_string(),
            "photo rules (matched firings)".to_string(),
            &fcs.photo,
            &ccs.photo,
        ),
        (
            "IR rules (matched firings)".to_string(),
            "IR rules (matched firings)".to_string(),
            &fcs.ir,
            &ccs.ir,
        ),
    ];
    for (r, (nf, nc, f, c)) in rows.iter().enumerate() {
        activation_panel(&areas[2 * r], &format!("FCS: {nf}"), f, path)?;
        activation_panel(&areas[2 * r + 1], &format!("CCS: {nc}"), c, path)?;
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
        "CCS: fired photo rules biased by the SLGA (matched firings)",
        &ccs.biased_photo,
        path,
    )?;
    activation_panel(
        &areas[1],
        "CCS: fired IR rules biased by the SLGA (matched firings)",
        &ccs.biased_ir,
        path,
    )?;
    root.present().map_err(draw_err(path))?;
    Ok(())
}
