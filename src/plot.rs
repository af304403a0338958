//! PNG plots of experiments in the style of the paper's Fig. 8 and 9: the time to reach the goal
//! per game, averaged over trials, with standard-deviation bars.
//!
//! The font is compiled in (DejaVu Sans), so plotting needs nothing installed on the machine.

use crate::agent::Condition;
use crate::experiment::{GameRow, mean_std};
use plotters::prelude::*;
use plotters::style::FontStyle;
use std::path::Path;
use std::sync::Once;
use thiserror::Error;

/// A plot that could not be drawn or written.
#[derive(Debug, Error)]
#[error("plot {path}: {message}")]
pub struct PlotError {
    /// The file being written.
    pub path: String,
    /// What went wrong.
    pub message: String,
}

static FONT: Once = Once::new();

fn register_font() {
    FONT.call_once(|| {
        // The bytes are a font shipped inside the binary; a failure here is a build defect and
        // shows as text-less plots, never as a crash.
        let _ = plotters::style::register_font(
            "sans-serif",
            FontStyle::Normal,
            dejavu::sans::regular(),
        );
    });
}

/// One curve of a learning plot: per game, the mean and standard deviation over trials.
#[derive(Clone, Debug, PartialEq)]
pub struct Curve {
    /// The legend.
    pub label: String,
    /// (game, mean time s, std s), games in order.
    pub points: Vec<(usize, f64, f64)>,
}

/// The learning curves of `rows`, one per condition.
pub fn curves(rows: &[GameRow]) -> Vec<Curve> {
    let mut conditions: Vec<Condition> = Vec::new();
    for r in rows {
        if !conditions.contains(&r.condition) {
            conditions.push(r.condition);
        }
    }
    let games = rows.iter().map(|r| r.game).max().unwrap_or(0);
    conditions
        .into_iter()
        .map(|c| {
            let mut per_game: Vec<Vec<f64>> = vec![Vec::new(); games + 1];
            for r in rows.iter().filter(|r| r.condition == c) {
                per_game[r.game].push(r.time_s);
            }
            let points = per_game
                .iter()
                .enumerate()
                .filter(|(_, v)| !v.is_empty())
                .map(|(g, v)| {
                    let (m, s) = mean_std(v);
                    (g, m, s)
                })
                .collect();
            Curve {
                label: condition_legend(c).to_string(),
                points,
            }
        })
        .collect()
}

/// The paper's legend for a condition.
pub fn condition_legend(c: Condition) -> &'static str {
    match c {
        Condition::GG => "LFO-Global, LFP-Global (GG)",
        Condition::LG => "LFO-Local, LFP-Global (LG)",
        Condition::LL => "LFO-Local, LFP-Local (LL)",
    }
}

/// Writes a learning plot (time to the goal per game, mean ± std bars every `bar_every` games, a
/// vertical line where practice starts) as a PNG of `size` pixels.
///
/// The PNG is drawn into a temporary file beside `path` and renamed over it when complete, so a
/// failure leaves the previous plot (if any) whole.
pub fn learning_plot(
    path: &Path,
    title: &str,
    curves: &[Curve],
    practice_from: Option<usize>,
    bar_every: usize,
    size: (u32, u32),
) -> Result<(), PlotError> {
    mbpolicy::replace_file(path, |tmp| {
        draw_learning_plot(tmp, title, curves, practice_from, bar_every, size)
            .map_err(std::io::Error::other)
    })
    .map_err(|e| PlotError {
        path: path.display().to_string(),
        message: e.to_string(),
    })
}

/// The drawing of [`learning_plot`], into `path` as is; errors are the message alone.
fn draw_learning_plot(
    path: &Path,
    title: &str,
    curves: &[Curve],
    practice_from: Option<usize>,
    bar_every: usize,
    size: (u32, u32),
) -> Result<(), String> {
    register_font();
    let err = |e: &dyn std::fmt::Display| e.to_string();
    let games = curves
        .iter()
        .flat_map(|c| c.points.iter().map(|p| p.0))
        .max()
        .unwrap_or(1)
        .max(1);
    let top = curves
        .iter()
        .flat_map(|c| c.points.iter().map(|p| p.1 + p.2))
        .filter(|v| v.is_finite())
        .fold(1.0_f64, f64::max)
        * 1.05;
    let root = BitMapBackend::new(path, size).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(0usize..games + 1, 0.0..top)
        .map_err(|e| err(&e))?;
    chart
        .configure_mesh()
        .x_desc("game")
        .y_desc("time to reach the goal (s)")
        .label_style(("sans-serif", 14))
        .draw()
        .map_err(|e| err(&e))?;
    let palette = [
        RGBColor(200, 30, 30),
        RGBColor(30, 90, 200),
        RGBColor(20, 150, 60),
        RGBColor(120, 60, 160),
    ];
    for (i, c) in curves.iter().enumerate() {
        let color = palette[i % palette.len()];
        chart
            .draw_series(LineSeries::new(
                c.points.iter().map(|p| (p.0, p.1)),
                color.stroke_width(2),
            ))
            .map_err(|e| err(&e))?
            .label(c.label.clone())
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
            });
        let every = bar_every.max(1);
        chart
            .draw_series(
                c.points
                    .iter()
                    .filter(|p| p.0 % every == (i * every / 4) % every)
                    .map(|p| {
                        ErrorBar::new_vertical(
                            p.0,
                            (p.1 - p.2).max(0.0),
                            p.1,
                            p.1 + p.2,
                            color.filled(),
                            6,
                        )
                    }),
            )
            .map_err(|e| err(&e))?;
    }
    if let Some(from) = practice_from {
        chart
            .draw_series(LineSeries::new(
                vec![(from, 0.0), (from, top)],
                BLACK.mix(0.4),
            ))
            .map_err(|e| err(&e))?;
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 14))
        .draw()
        .map_err(|e| err(&e))?;
    root.present().map_err(|e| err(&e))?;
    Ok(())
}
