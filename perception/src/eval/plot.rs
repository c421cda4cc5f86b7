//! The precision-recall plot: one curve per IoU threshold, as a PNG.

use super::score::Metrics;
use plotters::prelude::*;

/// A plot that could not be drawn or encoded.
#[derive(Debug, thiserror::Error)]
#[error("drawing the precision-recall plot: {0}")]
pub struct PlotError(String);

const SIZE: (u32, u32) = (800, 600);
const COLORS: [RGBColor; 6] = [BLUE, RED, GREEN, MAGENTA, CYAN, BLACK];

/// PNG bytes of the precision-recall curves (recall on x, precision on y), legend with AP.
pub fn pr_plot_png(metrics: &Metrics) -> Result<Vec<u8>, PlotError> {
    let err = |e: &dyn std::fmt::Display| PlotError(e.to_string());
    let mut rgb = vec![0u8; (SIZE.0 * SIZE.1 * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, SIZE).into_drawing_area();
        root.fill(&WHITE).map_err(|e| err(&e))?;
        let title =
            format!("precision-recall, {} frames, {} objects", metrics.num_frames, metrics.num_gt);
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 24))
            .margin(16)
            .x_label_area_size(44)
            .y_label_area_size(56)
            .build_cartesian_2d(0f64..1f64, 0f64..1.02f64)
            .map_err(|e| err(&e))?;
        chart.configure_mesh().x_desc("recall").y_desc("precision").draw().map_err(|e| err(&e))?;
        for (t, &color) in metrics.thresholds.iter().zip(COLORS.iter().cycle()) {
            let Some(curve) = &t.curve else { continue };
            // Start at recall 0 with the first detection's precision, as the envelope does.
            let first = curve.precision.first().map(|&p| (0.0, p));
            let points = first
                .into_iter()
                .chain(curve.recall.iter().copied().zip(curve.precision.iter().copied()));
            let label = match t.ap {
                Some(ap) => format!("IoU {}: AP {ap:.1}", t.iou),
                None => format!("IoU {}", t.iou),
            };
            chart
                .draw_series(LineSeries::new(points, color.stroke_width(2)))
                .map_err(|e| err(&e))?
                .label(label)
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
                });
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::LowerLeft)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()
            .map_err(|e| err(&e))?;
        root.present().map_err(|e| err(&e))?;
    }
    encode_png(rgb, SIZE).map_err(|e| err(&e))
}

/// PNG bytes of an RGB buffer of `size` (every plot of the project is drawn into one).
pub fn encode_png(rgb: Vec<u8>, size: (u32, u32)) -> Result<Vec<u8>, image::ImageError> {
    let img = image::RgbImage::from_raw(size.0, size.1, rgb).expect("buffer sized for the image");
    let mut png = std::io::Cursor::new(Vec::new());
    img.write_to(&mut png, image::ImageFormat::Png)?;
    Ok(png.into_inner())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::eval::dataset::{GtFrame, GtObject};
    use crate::eval::detections::FrameDetections;
    use crate::eval::score::{evaluate, pair_frames, EvalConfig};
    use sim::geometry::Box3;

    #[test]
    fn plot_is_a_png_of_the_declared_size_with_curves() {
        let b = Box3 { x: 5.0, y: 0.0, z: -1.0, l: 4.0, w: 2.0, h: 1.5, yaw: 0.0 };
        let gt = [GtFrame {
            frame: 0,
            objects: vec![GtObject {
                bbox: b,
                speed: 0.0,
                class: sim::trajectory::ObjectClass::Car,
            }],
        }];
        let dets = [FrameDetections::new(0, vec![b], vec![0.9])];
        let m = evaluate(&pair_frames(&gt, &dets).unwrap(), &EvalConfig::default());
        let png = pr_plot_png(&m).unwrap();
        let img = image::load_from_memory(&png).unwrap().to_rgb8();
        assert_eq!(img.dimensions(), SIZE);
        // The curves are drawn in saturated colours; the background and axes are grey levels.
        let coloured = img
            .pixels()
            .filter(|p| p.0.iter().max().unwrap() - p.0.iter().min().unwrap() > 100)
            .count();
        assert!(coloured > 500, "only {coloured} coloured pixels");
    }
}
