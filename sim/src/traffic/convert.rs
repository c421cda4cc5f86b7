//! The ONE conversion from SUMO's terms to the conventions: compass angle -> yaw, front bumper
//! -> box centre (conventions.md "Frames and units").

use super::RawObject;
use crate::geometry::wrap_angle;
use crate::trajectory::Sample;

/// `yaw = radians(90 - angle)`, wrapped into (-pi, pi].
pub fn yaw_from_sumo_angle(angle_deg: f64) -> f64 {
    wrap_angle((90.0 - angle_deg).to_radians())
}

/// The box-centre sample of a SUMO object at time t.
pub fn sample_from_sumo(t: f64, o: &RawObject) -> Sample {
    let yaw = yaw_from_sumo_angle(o.angle_deg);
    let (s, c) = yaw.sin_cos();
    Sample {
        t,
        x: o.front[0] - o.length / 2.0 * c,
        y: o.front[1] - o.length / 2.0 * s,
        z: o.front[2] + o.height / 2.0,
        yaw,
        speed: o.speed,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn compass_angles_map_to_ccw_yaw() {
        assert!((yaw_from_sumo_angle(0.0) - PI / 2.0).abs() < 1e-12); // north
        assert!(yaw_from_sumo_angle(90.0).abs() < 1e-12); // east
        assert!((yaw_from_sumo_angle(270.0) - PI).abs() < 1e-12); // west, wrapped to +pi
        assert!((yaw_from_sumo_angle(180.0) + PI / 2.0).abs() < 1e-12); // south
    }

    #[test]
    fn centre_is_half_a_length_behind_the_bumper() {
        let o = RawObject {
            name: "v".into(),
            vclass: "passenger".into(),
            type_id: "t".into(),
            length: 4.0,
            width: 1.8,
            height: 1.5,
            front: [10.0, 5.0, 0.0],
            angle_deg: 0.0,
            speed: 3.0,
            slope_deg: 0.0,
        };
        let s = sample_from_sumo(1.0, &o);
        assert!(
            (s.x - 10.0).abs() < 1e-12 && (s.y - 3.0).abs() < 1e-12 && (s.z - 0.75).abs() < 1e-12
        );
    }
}
