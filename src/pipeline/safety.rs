//! Safety of the ego from exact ground truth, step by step: collisions (SUMO's own and a
//! rotated-box overlap check of ours), time to collision by constant-velocity projection (0.1 s
//! steps up to 5 s, as nuPlan), hard brakes, jerk, route progress; one `loop.csv` row per
//! step and `loop.png` (speed, gaps and TTC over time).

use super::acc::{nearest_in_corridor, Decision, EgoShape};
use perception::boxes::iou::bev_intersection_area;
use plotters::prelude::*;
use sim::geometry::{Box3, Pose};
use sim::traffic::VehicleView;
use sim::trajectory::{EventKind, ObjectId, TrajectoryStore};
use std::collections::BTreeSet;

/// TTC horizon and step (s).
pub const TTC_HORIZON: f64 = 5.0;
pub const TTC_STEP: f64 = 0.1;
/// A deceleration harder than this (m/s^2) is a hard brake.
pub const HARD_BRAKE: f64 = -4.0;

#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Row {
    pub t: f64,
    pub speed: f64,
    pub accel: f64,
    pub commanded: Option<f64>,
    /// The controller's gap to its perceived lead (aged to now).
    pub gap_perceived: Option<f64>,
    /// The true bumper gap to the nearest object in the ego's corridor.
    pub gap_true: Option<f64>,
    pub ttc: Option<f64>,
}

#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct SafetyMetrics {
    /// Box overlaps of the ego with another object (each object's first contact counts once
    /// per contact).
    pub collisions: usize,
    /// Steps in which SUMO listed the ego as colliding.
    pub sumo_collisions: usize,
    /// Seconds; None when nothing was ever on a collision course within the horizon.
    pub min_ttc: Option<f64>,
    pub ttc_below_1s: f64,
    pub hard_brakes: usize,
    pub max_jerk: f64,
    /// Distance driven / route length, at the ego's last step in the network.
    pub progress: Option<f64>,
    pub steps: usize,
}

/// One plotted series: its name, colour and points.
type Series = (&'static str, RGBColor, Vec<(f64, f64)>);

pub struct Monitor {
    ego: String,
    shape: Option<EgoShape>,
    half_width: f64,
    rows: Vec<Row>,
    touching: BTreeSet<ObjectId>,
    m: SafetyMetrics,
    braking: bool,
    events_seen: usize,
}

fn footprint_at(b: &Box3, v: [f64; 2], tau: f64) -> Box3 {
    Box3 { x: b.x + v[0] * tau, y: b.y + v[1] * tau, ..*b }
}

/// The first projected time in (0, horizon] at which the two boxes overlap at constant
/// velocity; Some(0) when they overlap now.
pub fn time_to_collision(a: &Box3, va: [f64; 2], b: &Box3, vb: [f64; 2]) -> Option<f64> {
    let reach = 0.5 * (a.l.hypot(a.w) + b.l.hypot(b.w));
    let rel = [vb[0] - va[0], vb[1] - va[1]];
    let d = (a.x - b.x).hypot(a.y - b.y);
    if d - rel[0].hypot(rel[1]) * TTC_HORIZON > reach {
        return None;
    }
    let steps = (TTC_HORIZON / TTC_STEP).round() as usize;
    (0..=steps).map(|i| i as f64 * TTC_STEP).find(|&tau| {
        bev_intersection_area(&footprint_at(a, va, tau), &footprint_at(b, vb, tau)) > 1e-9
    })
}

impl Monitor {
    pub fn new(ego_vehicle: &str, corridor_half_width: f64) -> Monitor {
        Monitor {
            ego: ego_vehicle.to_string(),
            shape: None,
            half_width: corridor_half_width,
            rows: Vec::new(),
            touching: BTreeSet::new(),
            m: SafetyMetrics {
                collisions: 0,
                sumo_collisions: 0,
                min_ttc: None,
                ttc_below_1s: 0.0,
                hard_brakes: 0,
                max_jerk: 0.0,
                progress: None,
                steps: 0,
            },
            braking: false,
            events_seen: 0,
        }
    }

    /// The step at the store's newest time: the ego's exact state against every other object.
    pub fn observe(
        &mut self,
        store: &TrajectoryStore,
        view: Option<&VehicleView>,
        decision: Option<&Decision>,
    ) {
        let t = store.t_end;
        let dt = store.step_length;
        let new_events = &store.events[self.events_seen..];
        self.m.sumo_collisions += new_events
            .iter()
            .filter(|e| e.kind == EventKind::Collision && e.name == self.ego)
            .count();
        self.events_seen = store.events.len();
        let Some(id) = store.id_of(&self.ego) else { return };
        let Ok(ego) = store.state_at(id, t) else { return };
        let info = &store.track(id).expect("id from the store").info;
        let shape = *self.shape.get_or_insert(EgoShape {
            length: info.length,
            width: info.width,
            mount: Pose::default(),
        });
        let (mut ttc_min, mut touching, mut ahead) = (None::<f64>, BTreeSet::new(), Vec::new());
        let ego_pose = Pose {
            x: ego.bbox.x,
            y: ego.bbox.y,
            z: ego.bbox.z,
            yaw: ego.bbox.yaw,
            ..Default::default()
        };
        for (other, st) in store.objects_at(t) {
            if other.id == id {
                continue;
            }
            if let Some(ttc) = time_to_collision(&ego.bbox, ego.velocity, &st.bbox, st.velocity) {
                ttc_min = Some(ttc_min.map_or(ttc, |m| m.min(ttc)));
                if ttc == 0.0 {
                    touching.insert(other.id);
                }
            }
            ahead.push(st.bbox.in_frame(&ego_pose));
        }
        self.m.collisions += touching.difference(&self.touching).count();
        self.touching = touching;
        if let Some(ttc) = ttc_min {
            self.m.min_ttc = Some(self.m.min_ttc.map_or(ttc, |m| m.min(ttc)));
            if ttc < 1.0 {
                self.m.ttc_below_1s += dt;
            }
        }
        let gap_true = nearest_in_corridor(ahead, &shape, self.half_width).map(|(g, _)| g);
        let speed = ego.speed;
        let accel = self.rows.last().map_or(0.0, |r| (speed - r.speed) / dt);
        if let Some(prev) = self.rows.last() {
            if self.rows.len() >= 2 {
                self.m.max_jerk = self.m.max_jerk.max(((accel - prev.accel) / dt).abs());
            }
        }
        let hard = accel < HARD_BRAKE;
        if hard && !self.braking {
            self.m.hard_brakes += 1;
        }
        self.braking = hard;
        if let Some(v) = view {
            if let Some(len) = v.route_length.filter(|l| *l > 0.0) {
                self.m.progress = Some((v.driven / len).clamp(0.0, 1.0));
            }
        }
        self.m.steps += 1;
        self.rows.push(Row {
            t,
            speed,
            accel,
            commanded: decision.map(|d| d.speed),
            gap_perceived: decision.and_then(|d| d.gap),
            gap_true,
            ttc: ttc_min,
        });
    }

    pub fn metrics(&self) -> &SafetyMetrics {
        &self.m
    }

    pub fn rows(&self) -> &[Row] {
        &self.rows
    }

    /// `loop.csv`: one row per step the ego was in the network.
    pub fn csv(&self) -> String {
        let o = |v: Option<f64>| v.map_or(String::new(), |v| format!("{v}"));
        let mut s = String::from("t,speed,accel,commanded,gap_perceived,gap_true,ttc\n");
        for r in &self.rows {
            s += &format!(
                "{},{},{},{},{},{},{}\n",
                r.t,
                r.speed,
                r.accel,
                o(r.commanded),
                o(r.gap_perceived),
                o(r.gap_true),
                o(r.ttc)
            );
        }
        s
    }

    /// `loop.png`: speed, perceived and true gap, and TTC over time.
    pub fn plot_png(&self) -> Result<Vec<u8>, String> {
        const SIZE: (u32, u32) = (900, 700);
        let err = |e: &dyn std::fmt::Display| e.to_string();
        let mut rgb = vec![0u8; (SIZE.0 * SIZE.1 * 3) as usize];
        let (t0, t1) = match (self.rows.first(), self.rows.last()) {
            (Some(a), Some(b)) if b.t > a.t => (a.t, b.t),
            _ => (0.0, 1.0),
        };
        {
            let root = BitMapBackend::with_buffer(&mut rgb, SIZE).into_drawing_area();
            root.fill(&WHITE).map_err(|e| err(&e))?;
            let panels = root.split_evenly((3, 1));
            let series: [(&str, Vec<Series>); 3] = [
                (
                    "speed (m/s)",
                    vec![
                        ("speed", BLUE, self.rows.iter().map(|r| (r.t, r.speed)).collect()),
                        (
                            "commanded",
                            RED,
                            self.rows.iter().filter_map(|r| Some((r.t, r.commanded?))).collect(),
                        ),
                    ],
                ),
                (
                    "gap (m)",
                    vec![
                        (
                            "true",
                            BLACK,
                            self.rows.iter().filter_map(|r| Some((r.t, r.gap_true?))).collect(),
                        ),
                        (
                            "perceived",
                            RED,
                            self.rows
                                .iter()
                                .filter_map(|r| Some((r.t, r.gap_perceived?)))
                                .collect(),
                        ),
                    ],
                ),
                (
                    "TTC (s)",
                    vec![(
                        "TTC",
                        MAGENTA,
                        self.rows.iter().filter_map(|r| Some((r.t, r.ttc?))).collect(),
                    )],
                ),
            ];
            for (area, (label, lines)) in panels.iter().zip(series) {
                let ymax = lines
                    .iter()
                    .flat_map(|(_, _, p)| p.iter().map(|q| q.1))
                    .fold(1.0f64, f64::max)
                    .min(if label.starts_with("gap") { 80.0 } else { f64::INFINITY })
                    * 1.05;
                let mut chart = ChartBuilder::on(area)
                    .margin(10)
                    .x_label_area_size(30)
                    .y_label_area_size(50)
                    .build_cartesian_2d(t0..t1, 0f64..ymax)
                    .map_err(|e| err(&e))?;
                chart.configure_mesh().x_desc("t (s)").y_desc(label).draw().map_err(|e| err(&e))?;
                for (name, color, pts) in lines {
                    chart
                        .draw_series(
                            pts.iter()
                                .map(|&(x, y)| Circle::new((x, y.min(ymax)), 1, color.filled())),
                        )
                        .map_err(|e| err(&e))?
                        .label(name)
                        .legend(move |(x, y)| Circle::new((x + 10, y), 3, color.filled()));
                }
                chart
                    .configure_series_labels()
                    .position(SeriesLabelPosition::UpperRight)
                    .background_style(WHITE.mix(0.85))
                    .border_style(BLACK)
                    .draw()
                    .map_err(|e| err(&e))?;
            }
            root.present().map_err(|e| err(&e))?;
        }
        perception::eval::plot::encode_png(rgb, SIZE).map_err(|e| err(&e))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn car(x: f64, y: f64, yaw: f64) -> Box3 {
        Box3 { x, y, z: 0.75, l: 4.5, w: 1.8, h: 1.5, yaw }
    }

    #[test]
    fn ttc_is_the_first_projected_overlap() {
        // 20 m bumper-to-bumper... centres 24.5 m apart, closing at 10 m/s: contact after 2.0 s
        // (projected on a 0.1 s grid).
        let t =
            time_to_collision(&car(0.0, 0.0, 0.0), [10.0, 0.0], &car(24.5, 0.0, 0.0), [0.0, 0.0]);
        assert!((t.unwrap() - 2.1).abs() < 1e-9 || (t.unwrap() - 2.0).abs() < 1e-9, "{t:?}");
        // Same speed: never.
        assert!(time_to_collision(
            &car(0.0, 0.0, 0.0),
            [10.0, 0.0],
            &car(24.5, 0.0, 0.0),
            [10.0, 0.0]
        )
        .is_none());
        // Side by side in the next lane: never.
        assert!(time_to_collision(
            &car(0.0, 0.0, 0.0),
            [10.0, 0.0],
            &car(10.0, 3.5, 0.0),
            [0.0, 0.0]
        )
        .is_none());
        // Overlapping now: 0.
        assert_eq!(
            time_to_collision(&car(0.0, 0.0, 0.0), [0.0; 2], &car(3.0, 0.5, 0.3), [0.0; 2]),
            Some(0.0)
        );
        // A crossing car reaching the ego's path.
        let t = time_to_collision(
            &car(0.0, 0.0, 0.0),
            [10.0, 0.0],
            &car(30.0, -30.0, std::f64::consts::FRAC_PI_2),
            [0.0, 10.0],
        );
        assert!(t.is_some_and(|t| (2.3..3.2).contains(&t)), "{t:?}");
    }
}
