//! Sensor specifications: the presets and how a scenario's overrides change them.

use crate::scenario::{SensorOverrides, SensorPreset};
use serde::Serialize;
use std::f64::consts::PI;

/// Everything that defines one rotating LiDAR's scan pattern and measurement model.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SensorSpec {
    pub model: String,
    /// Channel elevations in radians, ascending: ring r fires at `elevations[r]`.
    pub elevations: Vec<f64>,
    /// Columns per revolution.
    pub azimuth_steps: u32,
    /// Revolutions per second.
    pub frequency: f64,
    /// Counter-clockwise seen from above (azimuth increases along the revolution).
    pub ccw: bool,
    /// Azimuth of column 0 in the sensor frame (radians, CCW from x).
    pub start_azimuth: f64,
    pub min_range: f64,
    pub max_range: f64,
    /// Standard deviation of the range noise (m).
    pub range_noise: f64,
    /// Probability that a return is lost.
    pub dropout: f64,
}

#[derive(Debug, thiserror::Error, PartialEq)]
#[error("sensor override `{field}`: {message}")]
pub struct SpecError {
    pub field: &'static str,
    pub message: String,
}

/// Columns per revolution at most (real sensors have up to 4096; more only costs memory).
pub const MAX_AZIMUTH_STEPS: u32 = 65_536;
/// Revolutions per second at most (rotating LiDARs spin at 5 to 20 Hz).
pub const MAX_FREQUENCY: f64 = 100.0;

/// An agent's sensor: its preset, then `lidar.defaults`, then its own overrides, validated.
pub fn agent_spec(
    sc: &crate::scenario::Scenario,
    a: &crate::scenario::Agent,
) -> Result<SensorSpec, SpecError> {
    let mut ov = sc.lidar.defaults.clone();
    let over = &a.sensor_overrides;
    macro_rules! take {
        ($($f:ident),*) => { $( if over.$f.is_some() { ov.$f = over.$f.clone(); } )* };
    }
    take!(
        elevations_deg,
        azimuth_steps,
        frequency,
        ccw,
        min_range,
        max_range,
        range_noise,
        dropout,
        start_azimuth_deg
    );
    SensorSpec::preset(a.sensor).with_overrides(&ov)
}

fn linspace_deg(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    (0..n).map(|i| (lo + (hi - lo) * i as f64 / (n - 1) as f64).to_radians()).collect()
}

impl SensorSpec {
    /// The published geometry of each model; Velodynes spin clockwise seen from above and
    /// start their revolution facing backwards (-x), so the front is scanned mid-revolution.
    pub fn preset(p: SensorPreset) -> SensorSpec {
        let base = |model: &str, elevations: Vec<f64>, steps: u32, max_range: f64, noise: f64| {
            SensorSpec {
                model: model.into(),
                elevations,
                azimuth_steps: steps,
                frequency: 10.0,
                ccw: false,
                start_azimuth: PI,
                min_range: 0.9,
                max_range,
                range_noise: noise,
                dropout: 0.0,
            }
        };
        match p {
            SensorPreset::Vlp16 => base("vlp-16", linspace_deg(-15.0, 15.0, 16), 1800, 100.0, 0.03),
            SensorPreset::Hdl32e => {
                base("hdl-32e", linspace_deg(-30.67, 10.67, 32), 2170, 100.0, 0.02)
            }
            // As OPV2V configures CARLA's sensor: 64 channels from +2 to -25 degrees, 120 m.
            SensorPreset::Hdl64e => {
                base("hdl-64e", linspace_deg(-25.0, 2.0, 64), 2048, 120.0, 0.02)
            }
            SensorPreset::Os128 => SensorSpec {
                min_range: 0.5,
                ..base("os-128", linspace_deg(-22.5, 22.5, 128), 1024, 120.0, 0.03)
            },
        }
    }

    /// The preset with `overrides` applied, validated.
    pub fn with_overrides(mut self, o: &SensorOverrides) -> Result<SensorSpec, SpecError> {
        let err = |field, message: String| Err(SpecError { field, message });
        if let Some(e) = &o.elevations_deg {
            if e.is_empty()
                || e.len() > u16::MAX as usize
                || e.iter().any(|v| !(v.is_finite() && v.abs() < 90.0))
            {
                return err(
                    "elevations_deg",
                    "expected 1 to 65535 angles in (-90, 90) degrees".into(),
                );
            }
            let mut v: Vec<f64> = e.iter().map(|d| d.to_radians()).collect();
            v.sort_by(f64::total_cmp);
            self.elevations = v;
        }
        if let Some(n) = o.azimuth_steps {
            self.azimuth_steps = n;
        }
        if let Some(f) = o.frequency {
            self.frequency = f;
        }
        if let Some(c) = o.ccw {
            self.ccw = c;
        }
        if let Some(r) = o.min_range {
            self.min_range = r;
        }
        if let Some(r) = o.max_range {
            self.max_range = r;
        }
        if let Some(s) = o.range_noise {
            self.range_noise = s;
        }
        if let Some(d) = o.dropout {
            self.dropout = d;
        }
        if let Some(a) = o.start_azimuth_deg {
            if !a.is_finite() {
                return err("start_azimuth_deg", format!("expected degrees, got {a}"));
            }
            self.start_azimuth = a.to_radians();
        }
        if !(1..=MAX_AZIMUTH_STEPS).contains(&self.azimuth_steps) {
            return err(
                "azimuth_steps",
                format!(
                    "expected 1 to {MAX_AZIMUTH_STEPS} columns per revolution, got {}",
                    self.azimuth_steps
                ),
            );
        }
        if !(self.frequency.is_finite() && self.frequency > 0.0 && self.frequency <= MAX_FREQUENCY)
        {
            return err(
                "frequency",
                format!(
                    "expected Hz in (0, {MAX_FREQUENCY}] (rotating LiDARs spin at 5 to 20 Hz), got {}",
                    self.frequency
                ),
            );
        }
        if !(self.min_range >= 0.0 && self.max_range.is_finite() && self.max_range > self.min_range)
        {
            return err(
                "max_range",
                format!(
                    "expected 0 <= min_range ({}) < max_range ({})",
                    self.min_range, self.max_range
                ),
            );
        }
        if !(self.range_noise.is_finite() && self.range_noise >= 0.0) {
            return err("range_noise", format!("expected metres >= 0, got {}", self.range_noise));
        }
        if !(0.0..=1.0).contains(&self.dropout) {
            return err(
                "dropout",
                format!("expected a probability in [0, 1], got {}", self.dropout),
            );
        }
        Ok(self)
    }

    pub fn period(&self) -> f64 {
        1.0 / self.frequency
    }

    pub fn channels(&self) -> usize {
        self.elevations.len()
    }

    /// Azimuth of column `j` in the sensor frame.
    pub fn column_azimuth(&self, j: u32) -> f64 {
        let step = 2.0 * PI / self.azimuth_steps as f64;
        let dir = if self.ccw { 1.0 } else { -1.0 };
        self.start_azimuth + dir * step * j as f64
    }

    /// `column_azimuth(j).sin_cos()` for every column j, computed once per column layout
    /// (steps, direction, start) and shared: a revolution needs one per column.
    pub fn azimuth_sin_cos(&self) -> std::sync::Arc<[(f64, f64)]> {
        use std::collections::HashMap;
        use std::sync::{Arc, Mutex};
        type Tables = Mutex<HashMap<(u32, bool, u64), Arc<[(f64, f64)]>>>;
        static TABLES: std::sync::OnceLock<Tables> = std::sync::OnceLock::new();
        let key = (self.azimuth_steps, self.ccw, self.start_azimuth.to_bits());
        let mut tables =
            TABLES.get_or_init(Default::default).lock().unwrap_or_else(|e| e.into_inner());
        tables
            .entry(key)
            .or_insert_with(|| {
                (0..self.azimuth_steps).map(|j| self.column_azimuth(j).sin_cos()).collect()
            })
            .clone()
    }

    /// The column whose azimuth is nearest `azimuth` (sensor frame).
    pub fn nearest_column(&self, azimuth: f64) -> u32 {
        let step = 2.0 * PI / self.azimuth_steps as f64;
        let dir = if self.ccw { 1.0 } else { -1.0 };
        let k = (dir * (azimuth - self.start_azimuth) / step).round() as i64;
        k.rem_euclid(self.azimuth_steps as i64) as u32
    }

    /// Unit beam direction in the sensor frame.
    pub fn beam_direction(&self, ring: usize, azimuth: f64) -> [f64; 3] {
        let (se, ce) = self.elevations[ring].sin_cos();
        let (sa, ca) = azimuth.sin_cos();
        [ce * ca, ce * sa, se]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_have_their_channel_counts_and_are_valid() {
        for (p, n) in [
            (SensorPreset::Vlp16, 16),
            (SensorPreset::Hdl32e, 32),
            (SensorPreset::Hdl64e, 64),
            (SensorPreset::Os128, 128),
        ] {
            let s = SensorSpec::preset(p).with_overrides(&SensorOverrides::default()).unwrap();
            assert_eq!(s.channels(), n);
            assert!(s.elevations.windows(2).all(|w| w[0] < w[1]));
        }
        let h = SensorSpec::preset(SensorPreset::Hdl64e);
        assert!(
            (h.elevations[0].to_degrees() + 25.0).abs() < 1e-9
                && (h.elevations[63].to_degrees() - 2.0).abs() < 1e-9
        );
    }

    #[test]
    fn nearest_column_inverts_column_azimuth() {
        for ccw in [false, true] {
            let o =
                SensorOverrides { ccw: Some(ccw), azimuth_steps: Some(360), ..Default::default() };
            let s = SensorSpec::preset(SensorPreset::Vlp16).with_overrides(&o).unwrap();
            for j in [0, 1, 90, 359] {
                assert_eq!(s.nearest_column(s.column_azimuth(j) + 0.3f64.to_radians()), j);
            }
        }
    }

    #[test]
    fn bad_overrides_name_the_field() {
        let o = SensorOverrides { dropout: Some(1.5), ..Default::default() };
        assert_eq!(
            SensorSpec::preset(SensorPreset::Vlp16).with_overrides(&o).unwrap_err().field,
            "dropout"
        );
    }
}
