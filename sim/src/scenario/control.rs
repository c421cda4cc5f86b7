//! The scenario's `control` section: who drives the ego (SUMO, or the loop's ACC acting on its
//! own detections) and scripted events such as a lead vehicle braking hard.

use serde::{Deserialize, Serialize};

/// Who drives the ego's vehicle.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum EgoControl {
    /// SUMO's own car-following (the ego's perception acts on nothing).
    #[default]
    Sumo,
    /// IDM car-following plus emergency braking on the nearest detection in the ego's corridor.
    Acc,
}

/// The ACC's parameters (IDM, Treiber et al. 2000, plus an emergency brake).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AccParams {
    /// Desired speed (m/s); the lane's speed limit when absent.
    pub desired_speed: Option<f64>,
    /// Desired time gap T (s).
    pub time_gap: f64,
    /// Standstill gap s0 (m).
    pub min_gap: f64,
    /// Maximum acceleration a (m/s^2).
    pub max_accel: f64,
    /// Comfortable deceleration b (m/s^2).
    pub comfort_decel: f64,
    /// Deceleration of the emergency brake (m/s^2), also IDM's floor.
    pub emergency_decel: f64,
    /// Time to collision (s) below which the emergency brake acts.
    pub emergency_ttc: f64,
    /// Half-width (m) of the corridor ahead of the ego in which a detection is a lead.
    pub corridor_half_width: f64,
    /// Stop for red and yellow traffic lights on the route (the light as a standing lead at its
    /// stop line: map knowledge, not perception).
    pub stop_at_signals: bool,
}

impl Default for AccParams {
    fn default() -> Self {
        AccParams {
            desired_speed: None,
            time_gap: 1.5,
            min_gap: 2.0,
            max_accel: 1.5,
            comfort_decel: 2.0,
            emergency_decel: 8.0,
            emergency_ttc: 1.5,
            corridor_half_width: 1.6,
            stop_at_signals: true,
        }
    }
}

/// A scripted slow-down of a vehicle (SUMO's `slowDown`), then (with `hold`) that speed kept
/// until the end.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scripted {
    pub vehicle: String,
    /// Simulation time (s) it starts.
    pub at: f64,
    /// Target speed (m/s).
    pub speed: f64,
    /// Seconds to reach it.
    pub duration: f64,
    /// Keep the speed once reached (default), instead of handing the vehicle back to SUMO.
    #[serde(default = "yes")]
    pub hold: bool,
}

fn yes() -> bool {
    true
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct ControlSection {
    pub ego: EgoControl,
    pub acc: AccParams,
    pub scripted: Vec<Scripted>,
}

impl ControlSection {
    pub fn is_default(&self) -> bool {
        *self == ControlSection::default()
    }

    /// The first invalid value as (field, message).
    pub fn check(&self) -> Result<(), (String, String)> {
        let a = &self.acc;
        let positive = [
            ("time_gap", a.time_gap),
            ("min_gap", a.min_gap),
            ("max_accel", a.max_accel),
            ("comfort_decel", a.comfort_decel),
            ("emergency_decel", a.emergency_decel),
            ("emergency_ttc", a.emergency_ttc),
            ("corridor_half_width", a.corridor_half_width),
        ];
        for (name, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err((
                    format!("control.acc.{name}"),
                    format!("expected a finite value > 0, got {v}"),
                ));
            }
        }
        if a.desired_speed.is_some_and(|v| !(v.is_finite() && v > 0.0 && v <= 70.0)) {
            return Err((
                "control.acc.desired_speed".into(),
                format!("expected m/s in (0, 70], got {:?}", a.desired_speed),
            ));
        }
        for (i, s) in self.scripted.iter().enumerate() {
            let f = |k: &str| format!("control.scripted[{i}].{k}");
            if !(s.at.is_finite() && s.at >= 0.0) {
                return Err((f("at"), format!("expected seconds >= 0, got {}", s.at)));
            }
            if !(s.speed.is_finite() && s.speed >= 0.0) {
                return Err((f("speed"), format!("expected m/s >= 0, got {}", s.speed)));
            }
            if !(s.duration.is_finite() && s.duration > 0.0) {
                return Err((f("duration"), format!("expected seconds > 0, got {}", s.duration)));
            }
            if s.vehicle.is_empty() {
                return Err((f("vehicle"), "expected a SUMO vehicle id".into()));
            }
        }
        Ok(())
    }
}
