//! The paper's figures as PNG:
//! * `fig6_success.png`: successes per 100 episodes against interval, FCS (upper) and CCS
//!   (lower), every seed thin, the median bold, the threshold dashed, criterion intervals as
//!   vertical lines;
//! * `fig7_trajectories.png`: evaluation trajectories (learning off) of trained FCS and CCS
//!   robots of one seed;
//! * `fig_km_criterion.png`: Kaplan-Meier curves of the time to criterion, both arms;
//! * `fig8_activated_rules.png`: fired rules against the view angle to the light, one line per
//!   kind of action, for all rules, photo rules and IR rules (rows), FCS and CCS (columns);
//! * `fig9_biased_rules.png`: the same for fired rules biased by the SLGA (photo, IR);
//! * `fig_primary.png`: the primary outcome, the mean learning curves over the episodes it
//!   counts, both arms;
//! * `fig_ablation.png`: the ablation's contrasts on the primary measure, a forest plot.

use std::path::Path;

use anyhow::Result;
use cfcs::ActionKind;
use khepera::render::{draw_err, draw_trajectories, ensure_font, Panel, RenderError};
use khepera::WorldSpec;
use plotters::coord::Shift;
use plotters::prelude::*;

use crate::ablation::{Ablation, Condition};
use crate::compare::{RunSummary, Summary};
use cfcs_experiment::config::ExperimentConfig;
use cfcs_experiment::experiment::{Activations, Arm, ANGLE_BINS};

type Area<'a> = DrawingArea<BitMapBackend<'a>, Shift>;

/// An axis label for whole numbers only (intervals): a tick between two is left blank, so an
/// axis never shows the same interval twice.
fn whole(x: &f64) -> String {
    if (x - x.round()).abs() < 1e-6 {
        format!("{x:.0}")
    } else {
        String::new()
    }
}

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
        .x_labels(max_len.min(30) + 1)
        .x_label_formatter(&whole)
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
        .label(if runs.len() == 1 {
            "the run"
        } else {
            "median of the seeds still training"
        })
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
        .x_label_formatter(&whole)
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

/// One forest panel: each contrast's mean paired difference on the primary measure with its
/// bootstrap 95% interval, against FCS in the first colour and against CCS in the second.
fn forest_panel(area: &Area, c: &Condition, path: &Path) -> Result<(), RenderError> {
    let err = draw_err(path);
    let n = c.contrasts.len();
    let (lo, hi) = c.contrasts.iter().fold((0.0f64, 0.0f64), |(lo, hi), k| {
        (lo.min(k.primary.ci_low), hi.max(k.primary.ci_high))
    });
    let pad = 0.08 * (hi - lo).max(1.0);
    let labels: Vec<String> = c
        .contrasts
        .iter()
        .map(|k| format!("{} - {}", k.primary.other, k.primary.base))
        .collect();
    let mut chart = ChartBuilder::on(area)
        .caption(
            format!(
                "{} (world {}, {} paired seeds)",
                c.name,
                c.config.world,
                c.seeds.len()
            ),
            ("sans-serif", 19),
        )
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(190)
        .build_cartesian_2d(lo - pad..hi + pad, -0.5f64..n as f64 - 0.5)
        .map_err(&err)?;
    chart
        .configure_mesh()
        .x_desc(format!(
            "difference in successes of the first {} training episodes (mean, 95% CI)",
            c.config.curve_episodes()
        ))
        .y_labels(n)
        .y_label_formatter(&|y| {
            let i = y.round();
            if (y - i).abs() < 1e-6 && i >= 0.0 && (i as usize) < n {
                labels[n - 1 - i as usize].clone()
            } else {
                String::new()
            }
        })
        .x_label_formatter(&|x| format!("{x:.0}"))
        .disable_y_mesh()
        .draw()
        .map_err(&err)?;
    chart
        .draw_series(LineSeries::new(
            vec![(0.0, -0.5), (0.0, n as f64 - 0.5)],
            BLACK.stroke_width(1),
        ))
        .map_err(&err)?;
    for (i, k) in c.contrasts.iter().enumerate() {
        let y = (n - 1 - i) as f64;
        let colour = ARM_COLOURS[(k.primary.base != Arm::Fcs.name()) as usize];
        let p = &k.primary;
        chart
            .draw_series(LineSeries::new(
                vec![(p.ci_low, y), (p.ci_high, y)],
                colour.stroke_width(3),
            ))
            .map_err(&err)?;
        chart
            .draw_series(std::iter::once(Circle::new(
                (p.effect, y),
                6,
                colour.filled(),
            )))
            .map_err(&err)?;
        chart
            .draw_series(std::iter::once(Text::new(
                format!("p = {:.3}", p.p),
                (p.ci_high, y + 0.3),
                ("sans-serif", 14),
            )))
            .map_err(&err)?;
    }
    Ok(())
}

/// The ablation as a forest plot: one panel per condition, one row per contrast (each CCS
/// variant against FCS in blue, each ablation against CCS in red).
pub fn fig_ablation(path: &Path, a: &Ablation) -> Result<()> {
    ensure_font()?;
    let k = a.conditions.len().max(1);
    let root = BitMapBackend::new(path, (1000, 380 * k as u32)).into_drawing_area();
    root.fill(&WHITE).map_err(draw_err(path))?;
    for (c, area) in a.conditions.iter().zip(root.split_evenly((k, 1)).iter()) {
        forest_panel(area, c, path)?;
    }
    root.present().map_err(draw_err(path))?;
    Ok(())
}

/// The primary outcome of a comparison: the mean successes per interval over the intervals
/// the measure counts, both arms with a normal 95% band over the seeds, captioned with the
/// paired test.
pub fn fig_primary(path: &Path, cfg: &ExperimentConfig, s: &Summary) -> Result<()> {
    fig_primary_panels(path, &[(cfg.world.as_str(), s)])
}

/// The primary outcome of several studies side by side (e.g. the two worlds), one panel each,
/// titled by its name.
pub fn fig_primary_panels(path: &Path, studies: &[(&str, &Summary)]) -> Result<()> {
    ensure_font()?;
    let n = studies.len().max(1) as u32;
    let root = BitMapBackend::new(path, (900 * n, 520)).into_drawing_area();
    root.fill(&WHITE).map_err(draw_err(path))?;
    for (area, (name, s)) in root.split_evenly((1, n as usize)).iter().zip(studies) {
        draw_primary(path, area, name, s)?;
    }
    root.present().map_err(draw_err(path))?;
    Ok(())
}

fn draw_primary(path: &Path, area: &Area, name: &str, s: &Summary) -> Result<()> {
    let err = draw_err(path);
    let cfg = &s.config;
    let intervals = (cfg.curve_episodes() / cfg.interval_episodes as u64).max(1) as usize;
    let p = &s.primary;
    let mut chart = ChartBuilder::on(area)
        .caption(
            format!(
                "{name}: CCS - FCS {:+.1} successes of the first {} (95% CI {:+.1} to {:+.1}), p = {:.3}",
                p.effect, p.episodes, p.ci_low, p.ci_high, p.p
            ),
            ("sans-serif", 18),
        )
        .margin(14)
        .x_label_area_size(35)
        .y_label_area_size(50)
        .build_cartesian_2d(0.5f64..intervals as f64 + 0.5, 0f64..cfg.interval_episodes as f64)
        .map_err(&err)?;
    chart
        .configure_mesh()
        .x_desc("interval (100 episodes)")
        .y_desc("successes per interval, mean over the seeds")
        .x_labels(intervals.min(30) + 1)
        .x_label_formatter(&whole)
        .y_label_formatter(&|y| format!("{y:.0}"))
        .draw()
        .map_err(&err)?;
    for (k, (arm, a)) in [(Arm::Fcs, &s.arms.fcs), (Arm::Ccs, &s.arms.ccs)]
        .into_iter()
        .enumerate()
    {
        let colour = ARM_COLOURS[k];
        let stats: Vec<(f64, f64, f64)> = (0..intervals)
            .filter_map(|i| {
                let xs: Vec<f64> = a
                    .runs
                    .iter()
                    .filter_map(|r| r.successes.get(i).map(|&v| v as f64))
                    .collect();
                let n = xs.len() as f64;
                (n > 0.0).then(|| {
                    let m = xs.iter().sum::<f64>() / n;
                    let var = xs.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0).max(1.0);
                    (i as f64 + 1.0, m, 1.96 * (var / n).sqrt())
                })
            })
            .collect();
        let band: Vec<(f64, f64)> = stats
            .iter()
            .map(|&(x, m, h)| (x, m + h))
            .chain(stats.iter().rev().map(|&(x, m, h)| (x, m - h)))
            .collect();
        chart
            .draw_series(std::iter::once(Polygon::new(
                band,
                colour.mix(0.2).filled(),
            )))
            .map_err(&err)?;
        chart
            .draw_series(LineSeries::new(
                stats.iter().map(|&(x, m, _)| (x, m)),
                colour.stroke_width(3),
            ))
            .map_err(&err)?
            .label(format!(
                "{} (mean {:.1} successes of {}, {} seeds)",
                arm.name().to_uppercase(),
                a.curve_successes_mean,
                p.episodes,
                a.runs.len()
            ))
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(3))
            });
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .position(SeriesLabelPosition::LowerRight)
        .draw()
        .map_err(&err)?;
    Ok(())
}
