//! The ego's adaptive cruise control, acting on its own detections: IDM car-following
//! (Treiber, Hennecke and Helbing 2000) behind the nearest detected object in its corridor,
//! plus an emergency brake below a time to collision, and (optionally) red lights on its route
//! as standing leads at their stop lines. Commands are speeds for the next step, applied
//! through the traffic source with SUMO's own checks off (speed mode 32, lane-change mode 0).
//!
//! Detections are boxes in the ego's sensor frame at the frame's `t_aligned`; the controller
//! acts later (the loop assembles a frame one step after its revolution ends), so it ages each
//! lead's gap by its estimated closing speed over that delay.

use perception::eval::FrameDetections;
use sim::geometry::{Box3, Pose};
use sim::scenario::AccParams;
use sim::traffic::VehicleView;

/// The ego's geometry the controller needs.
#[derive(Debug, Clone, Copy)]
pub struct EgoShape {
    pub length: f64,
    pub width: f64,
    /// The sensor's mount in the carrier's box frame.
    pub mount: Pose,
}

/// The lead as last perceived.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Lead {
    /// `t_aligned` of the frame that saw it.
    pub t: f64,
    /// Bumper-to-bumper gap (m) at `t`.
    pub gap: f64,
    /// Estimated speed along the ego's heading (m/s).
    pub speed: f64,
}

#[derive(Debug, Clone)]
pub struct Acc {
    pub params: AccParams,
    pub shape: EgoShape,
    /// The lead of the newest frame (None: nothing in the corridor).
    pub lead: Option<Lead>,
    /// The ego's own speed at the newest frame (odometry: known to the ego).
    ego_speed_at_frame: f64,
    frames: usize,
    /// Whether the traffic source has handed the ego over.
    pub in_control: bool,
}

/// What the controller decided for one step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Decision {
    pub speed: f64,
    pub accel: f64,
    /// The gap (m) to the perceived lead, aged to now; None without one.
    pub gap: Option<f64>,
    pub emergency: bool,
}

/// The nearest box ahead whose footprint overlaps the corridor: (gap from the ego's front
/// bumper, the box), in the ego's box frame.
pub fn nearest_in_corridor(
    boxes: impl IntoIterator<Item = Box3>,
    shape: &EgoShape,
    half_width: f64,
) -> Option<(f64, Box3)> {
    let front = 0.5 * shape.length;
    boxes
        .into_iter()
        .filter_map(|b| {
            let (s, c) = b.yaw.sin_cos();
            let (hl, hw) = (0.5 * b.l, 0.5 * b.w);
            let corners = [(hl, hw), (hl, -hw), (-hl, hw), (-hl, -hw)]
                .map(|(u, v)| (b.x + c * u - s * v, b.y + s * u + c * v));
            let x_min = corners.iter().map(|p| p.0).fold(f64::INFINITY, f64::min);
            let y_min = corners.iter().map(|p| p.1).fold(f64::INFINITY, f64::min);
            let y_max = corners.iter().map(|p| p.1).fold(f64::NEG_INFINITY, f64::max);
            let ahead = b.x > front && y_min < half_width && y_max > -half_width;
            ahead.then_some((x_min - front, b))
        })
        .min_by(|a, b| a.0.total_cmp(&b.0))
}

impl Acc {
    pub fn new(params: AccParams, shape: EgoShape) -> Acc {
        Acc { params, shape, lead: None, ego_speed_at_frame: 0.0, frames: 0, in_control: false }
    }

    /// Whether any frame has been perceived yet.
    pub fn perceived(&self) -> bool {
        self.frames > 0
    }

    /// A new frame's detections (in the ego sensor frame at `t_aligned`); `ego_speed` is the
    /// ego's speed then.
    pub fn perceive(
        &mut self,
        t_aligned: f64,
        dets: &FrameDetections,
        ego_speed: f64,
        score_threshold: f64,
    ) {
        let boxes = dets
            .boxes
            .iter()
            .zip(&dets.scores)
            .filter(|(_, s)| **s >= score_threshold)
            .map(|(b, _)| b.from_frame(&self.shape.mount));
        let found = nearest_in_corridor(boxes, &self.shape, self.params.corridor_half_width);
        let previous = self.lead;
        self.lead = found.map(|(gap, _)| {
            // Closing speed from the gap's change since the last frame (same lead: the gap moved
            // less than a car length), else assume the lead keeps the ego's speed.
            let speed = match previous {
                Some(p) if t_aligned > p.t && (gap - p.gap).abs() < 5.0 => {
                    let closing = (gap - p.gap) / (t_aligned - p.t);
                    let raw = ego_speed + closing;
                    (0.5 * raw + 0.5 * p.speed).max(0.0)
                }
                _ => ego_speed,
            };
            Lead { t: t_aligned, gap, speed }
        });
        self.ego_speed_at_frame = ego_speed;
        self.frames += 1;
    }

    /// The speed to command for the next step of length `dt`, at time `now`.
    pub fn decide(&self, now: f64, dt: f64, view: &VehicleView) -> Decision {
        let p = &self.params;
        let v = view.speed.max(0.0);
        let v0 = p.desired_speed.unwrap_or(view.allowed_speed).max(0.1);
        // The perceived lead, aged to now by the speeds then (the ego's own odometry is exact).
        let perceived = self.lead.map(|l| {
            let age = (now - l.t).max(0.0);
            let ego_travel = 0.5 * (self.ego_speed_at_frame + v) * age;
            (l.gap + l.speed * age - ego_travel, l.speed)
        });
        let signal = view.signal.filter(|(d, state)| {
            p.stop_at_signals
                && matches!(state, 'r' | 'u' | 'y' | 'Y')
                // Stop for yellow only where a comfortable stop is still possible.
                && (matches!(state, 'r' | 'u') || *d > v * v / (2.0 * p.comfort_decel))
        });
        let leads = perceived.into_iter().chain(signal.map(|(d, _)| (d, 0.0)));
        let mut accel = p.max_accel * (1.0 - (v / v0).powi(4));
        let (mut gap_out, mut emergency) = (None, false);
        for (gap, vl) in leads {
            let dv = v - vl;
            let s_star = p.min_gap
                + (v * p.time_gap + v * dv / (2.0 * (p.max_accel * p.comfort_decel).sqrt()))
                    .max(0.0);
            let s = gap.max(0.01);
            let a = p.max_accel * (1.0 - (v / v0).powi(4) - (s_star / s).powi(2));
            accel = accel.min(a);
            if dv > 0.0 && gap / dv < p.emergency_ttc {
                emergency = true;
            }
            if perceived.is_some_and(|(g, _)| g == gap) {
                gap_out = Some(gap);
            }
        }
        if emergency {
            accel = -p.emergency_decel;
        }
        accel = accel.max(-p.emergency_decel);
        let speed = (v + accel * dt).max(0.0);
        Decision { speed, accel: (speed - v) / dt, gap: gap_out, emergency }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn shape() -> EgoShape {
        EgoShape { length: 4.6, width: 1.85, mount: Pose { z: 1.8, ..Default::default() } }
    }

    fn car(x: f64, y: f64) -> Box3 {
        Box3 { x, y, z: 0.75, l: 4.5, w: 1.8, h: 1.5, yaw: 0.0 }
    }

    fn view(speed: f64) -> VehicleView {
        VehicleView { speed, allowed_speed: 13.89, driven: 0.0, route_length: None, signal: None }
    }

    #[test]
    fn the_corridor_takes_the_nearest_box_ahead_in_the_lane_only() {
        let boxes = [car(30.0, 0.0), car(15.0, 3.5), car(-10.0, 0.0), car(22.0, 2.3)];
        let (gap, b) = nearest_in_corridor(boxes, &shape(), 1.6).unwrap();
        // The box at y = 2.3 reaches y = 1.4 < 1.6: in the corridor, nearer than the one at 30 m.
        assert_eq!(b.x, 22.0);
        assert!((gap - (22.0 - 2.25 - 2.3)).abs() < 1e-12, "{gap}");
        assert!(nearest_in_corridor([car(15.0, 3.5)], &shape(), 1.6).is_none());
    }

    #[test]
    fn idm_brakes_for_a_standing_lead_and_cruises_without_one() {
        let mut acc = Acc::new(AccParams::default(), shape());
        let free = acc.decide(0.0, 0.05, &view(10.0));
        assert!(free.accel > 0.0 && free.gap.is_none() && !free.emergency);
        let dets = FrameDetections::new(0, vec![car(30.0, 0.0)], vec![1.0]);
        acc.perceive(1.0, &dets, 13.0, 0.5);
        let lead = acc.lead.unwrap();
        assert_eq!(lead.speed, 13.0, "a new lead is assumed to keep the ego's speed");
        // The same lead 0.1 s later 1.3 m nearer: it stands still.
        let dets = FrameDetections::new(1, vec![car(28.7, 0.0)], vec![1.0]);
        acc.perceive(1.1, &dets, 13.0, 0.5);
        assert!(acc.lead.unwrap().speed < 7.0, "{:?}", acc.lead);
        let d = acc.decide(1.15, 0.05, &view(13.0));
        assert!(d.accel < -2.0, "{d:?}");
        // Aged by 0.05 s: the gap shrank by the closing speed times the age.
        assert!(d.gap.unwrap() < acc.lead.unwrap().gap, "{d:?}");
        // Below the emergency TTC: full brake.
        let dets = FrameDetections::new(2, vec![car(15.0, 0.0)], vec![1.0]);
        let mut close = Acc::new(AccParams::default(), shape());
        close.perceive(0.0, &dets, 13.0, 0.5);
        close.lead.as_mut().unwrap().speed = 0.0;
        let d = close.decide(0.0, 0.05, &view(13.0));
        assert!(d.emergency && (d.accel + 8.0).abs() < 1e-9, "{d:?}");
        // A detection under the score threshold is not a lead.
        let mut blind = Acc::new(AccParams::default(), shape());
        blind.perceive(0.0, &FrameDetections::new(0, vec![car(15.0, 0.0)], vec![0.2]), 13.0, 0.5);
        assert!(blind.lead.is_none());
    }

    #[test]
    fn a_red_light_is_a_standing_lead() {
        let acc = Acc::new(AccParams::default(), shape());
        let mut v = view(13.0);
        v.signal = Some((25.0, 'r'));
        assert!(acc.decide(0.0, 0.05, &v).accel < -2.0);
        v.signal = Some((25.0, 'G'));
        assert!(acc.decide(0.0, 0.05, &v).accel > -0.5);
    }
}
