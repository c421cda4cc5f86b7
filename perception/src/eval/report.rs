//! The console summary of a `Metrics` (what `tacood eval` and `tacood run` print).

use super::score::Metrics;
use std::fmt::Write;

/// Headline AP of the scored class group, the other groups, and the true positives' errors.
pub fn summary(m: &Metrics) -> String {
    let fmt = |v: Option<f64>| v.map_or("n/a".to_string(), |v| format!("{v:.2}"));
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{}: AP@0.3 {}  AP@0.5 {}  AP@0.7 {}  centre error {} m  ({} frames, {} objects, {} detections)",
        m.config.classes.name(),
        fmt(m.ap(0.3)),
        fmt(m.ap(0.5)),
        fmt(m.ap(0.7)),
        fmt(m.mean_center_error),
        m.num_frames,
        m.num_gt,
        m.num_pred,
    );
    for g in m.groups.iter().filter(|g| g.group != m.config.classes) {
        let aps: Vec<String> =
            g.ap.iter().map(|(iou, ap)| format!("AP@{iou} {}", fmt(*ap))).collect();
        let _ = writeln!(s, "  {}: {}  ({} objects)", g.group.name(), aps.join("  "), g.num_gt);
    }
    let rows = std::iter::once(("all", m.tp_errors.all))
        .chain(m.tp_errors.by_speed.iter().map(|(b, e)| (b.name(), *e)));
    let _ =
        writeln!(s, "  true positives at IoU 0.5: longitudinal (bias) / lateral / size m, yaw rad");
    for (name, e) in rows {
        match e {
            Some(e) => {
                let _ = writeln!(
                    s,
                    "    {name:<7} {:>5}  {:.3} ({:+.3}) / {:.3} / {:.3}  {:.3}",
                    e.count, e.longitudinal, e.longitudinal_bias, e.lateral, e.size, e.yaw
                );
            }
            None => {
                let _ = writeln!(s, "    {name:<7}     0");
            }
        }
    }
    s
}
