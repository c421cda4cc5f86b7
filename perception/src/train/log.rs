//! The training log (`train_log.csv`: step, total loss, loss parts, lr, grad norm, seconds)
//! and its loss plot.

use super::error::{Result, TrainError};
use std::io::Write;
use std::path::{Path, PathBuf};

/// One logged training step.
#[derive(Debug, Clone, PartialEq)]
pub struct LogRow {
    /// Updates done after this row's step (1-based).
    pub step: u64,
    pub total: f32,
    pub parts: Vec<(String, f32)>,
    pub lr: f64,
    pub grad_norm: f64,
    /// Wall time of this step.
    pub seconds: f64,
}

/// An append-only CSV log.
pub struct TrainLog {
    path: PathBuf,
}

impl TrainLog {
    /// Open the log at `path`, keeping only rows up to `resume_step` (steps after the checkpoint
    /// resumed from are redone, so their rows go).
    pub fn open(path: &Path, resume_step: u64) -> Result<Self> {
        if path.exists() {
            let text = std::fs::read_to_string(path).map_err(TrainError::io(path))?;
            let mut kept = String::new();
            let columns = text.lines().next().map_or(0, |h| h.split(',').count());
            for (i, line) in text.lines().enumerate() {
                let step = line.split(',').next().and_then(|s| s.parse::<u64>().ok());
                // A line cut short by a kill mid-write has too few columns.
                let whole = line.split(',').count() == columns;
                if i == 0 || (whole && step.is_some_and(|s| s <= resume_step)) {
                    kept.push_str(line);
                    kept.push('\n');
                }
            }
            std::fs::write(path, kept).map_err(TrainError::io(path))?;
        }
        Ok(TrainLog { path: path.to_path_buf() })
    }

    pub fn append(&mut self, row: &LogRow) -> Result<()> {
        let new = !self.path.exists()
            || std::fs::metadata(&self.path).map(|m| m.len() == 0).unwrap_or(true);
        let mut f = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&self.path)
            .map_err(TrainError::io(&self.path))?;
        let mut s = String::new();
        if new {
            s.push_str("step,loss");
            for (n, _) in &row.parts {
                s.push_str(&format!(",{n}"));
            }
            s.push_str(",lr,grad_norm,seconds\n");
        }
        s.push_str(&format!("{},{}", row.step, row.total));
        for (_, v) in &row.parts {
            s.push_str(&format!(",{v}"));
        }
        s.push_str(&format!(",{:e},{},{:.4}\n", row.lr, row.grad_norm, row.seconds));
        f.write_all(s.as_bytes()).map_err(TrainError::io(&self.path))
    }

    /// All rows as (column names, values per row).
    pub fn read(path: &Path) -> Result<(Vec<String>, Vec<Vec<f64>>)> {
        let text = std::fs::read_to_string(path).map_err(TrainError::io(path))?;
        let mut lines = text.lines();
        let header: Vec<String> =
            lines.next().unwrap_or("").split(',').map(str::to_string).collect();
        let rows = lines
            .map(|l| l.split(',').map(|v| v.parse::<f64>().unwrap_or(f64::NAN)).collect())
            .collect();
        Ok((header, rows))
    }
}

/// Plot the loss columns of the CSV log at `csv` (log-scale y) into a PNG at `png`.
pub fn plot_losses(csv: &Path, png: &Path) -> Result<()> {
    use plotters::prelude::*;
    let err = |e: &dyn std::fmt::Display| TrainError::Plot {
        path: png.to_path_buf(),
        what: e.to_string(),
    };
    let (header, rows) = TrainLog::read(csv)?;
    let loss_cols: Vec<usize> = (1..header.len())
        .filter(|&i| !matches!(header[i].as_str(), "lr" | "grad_norm" | "seconds"))
        .collect();
    let positive = |v: f64| v.is_finite() && v > 0.0;
    // Per-step losses of batch-1 training scatter over two decades: each curve is the mean of
    // consecutive windows of steps (at most about 250 points), so the trend is readable.
    let window = rows.len().div_ceil(250).max(1);
    let series: Vec<Vec<(f64, f64)>> = loss_cols
        .iter()
        .map(|&c| {
            rows.chunks(window)
                .filter_map(|w| {
                    let v: Vec<f64> = w.iter().map(|r| r[c]).filter(|&v| positive(v)).collect();
                    let step = w.iter().map(|r| r[0]).sum::<f64>() / w.len() as f64;
                    (!v.is_empty()).then(|| (step, v.iter().sum::<f64>() / v.len() as f64))
                })
                .collect()
        })
        .collect();
    let values = || series.iter().flatten().map(|p| p.1);
    let (lo, hi) = values().fold((f64::MAX, f64::MIN), |(a, b), v| (a.min(v), b.max(v)));
    if rows.is_empty() || lo > hi {
        return Err(err(&"the log has no positive loss values"));
    }
    let max_step = rows.iter().map(|r| r[0]).fold(1.0, f64::max);
    let root = BitMapBackend::new(png, (1000, 600)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let caption = if window > 1 {
        format!("training loss (mean of every {window} steps)")
    } else {
        "training loss".to_string()
    };
    let mut chart = ChartBuilder::on(&root)
        .caption(caption, ("sans-serif", 24))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(0f64..max_step, (lo * 0.8..hi * 1.25).log_scale())
        .map_err(|e| err(&e))?;
    chart.configure_mesh().x_desc("step").y_desc("loss").draw().map_err(|e| err(&e))?;
    for (k, (&c, pts)) in loss_cols.iter().zip(series).enumerate() {
        let color = Palette99::pick(k).to_rgba();
        let width = if c == 1 { 3 } else { 1 };
        chart
            .draw_series(LineSeries::new(pts, color.stroke_width(width)))
            .map_err(|e| err(&e))?
            .label(header[c].clone())
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
            });
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()
        .map_err(|e| err(&e))?;
    root.present().map_err(|e| err(&e))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(step: u64, total: f32) -> LogRow {
        LogRow {
            step,
            total,
            parts: vec![("cls".into(), total / 2.0)],
            lr: 1e-3,
            grad_norm: 1.0,
            seconds: 0.1,
        }
    }

    #[test]
    fn resume_drops_rows_after_the_checkpoint_and_plot_writes_a_png() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("log.csv");
        let mut log = TrainLog::open(&p, 0).unwrap();
        for s in 1..=5 {
            log.append(&row(s, 1.0 / s as f32)).unwrap();
        }
        // A kill mid-write left a partial row.
        std::fs::OpenOptions::new().append(true).open(&p).unwrap().write_all(b"2,0.5").unwrap();
        let mut log = TrainLog::open(&p, 3).unwrap();
        log.append(&row(4, 0.3)).unwrap();
        let (h, rows) = TrainLog::read(&p).unwrap();
        assert_eq!(h, ["step", "loss", "cls", "lr", "grad_norm", "seconds"]);
        assert_eq!(rows.iter().map(|r| r[0]).collect::<Vec<_>>(), [1.0, 2.0, 3.0, 4.0]);
        let png = dir.path().join("loss.png");
        plot_losses(&p, &png).unwrap();
        assert_eq!(&std::fs::read(&png).unwrap()[1..4], b"PNG");
    }
}
