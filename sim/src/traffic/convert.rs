//! The ONE conversion from each traffic source's terms to the conventions (conventions.md
//! "Frames and units"): SUMO's compass angle and front bumper, highway-env's y-down plane.

use super::{RawObject, RawPose};
use crate::geometry::wrap_angle;
use crate::trajectory::Sample;

/// `yaw = radians(90 - angle)`, wrapped into (-pi, pi].
pub fn yaw_from_sumo_angle(angle_deg: f64) -> f64 {
    wrap_angle((90.0 - angle_deg).to_radians())
}

/// highway-env's y axis points down (its screen), so its plane is the world mirrored in x:
/// a point `(x, y)` is world `(x, -y)`.
pub fn world_from_highway(p: [f64; 2]) -> [f64; 2] {
    [p[0], -p[1]]
}

/// highway-env's heading turns from +x towards its +y (clockwise in the world): yaw = -heading,
/// wrapped into (-pi, pi].
pub fn yaw_from_highway_heading(heading: f64) -> f64 {
    wrap_angle(-heading)
}

/// The box-centre sample of a source's object at time t.
pub fn sample(t: f64, o: &RawObject) -> Sample {
    match o.pose {
        RawPose::Sumo { front, angle_deg } => {
            let yaw = yaw_from_sumo_angle(angle_deg);
            let (s, c) = yaw.sin_cos();
            Sample {
                t,
                x: front[0] - o.length / 2.0 * c,
                y: front[1] - o.length / 2.0 * s,
                z: front[2] + o.height / 2.0,
                yaw,
                speed: o.speed,
            }
        }
        RawPose::HighwayEnv { position, heading } => {
            // highway-env's position is the box centre, on flat ground at z = 0.
            let [x, y] = world_from_highway(position);
            Sample {
                t,
                x,
                y,
                z: o.height / 2.0,
                yaw: yaw_from_highway_heading(heading),
                speed: o.speed,
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    fn object(pose: RawPose) -> RawObject {
        RawObject {
            name: "v".into(),
            vclass: "passenger".into(),
            type_id: "t".into(),
            length: 4.0,
            width: 1.8,
            height: 1.5,
            pose,
            speed: 3.0,
        }
    }

    #[test]
    fn compass_angles_map_to_ccw_yaw() {
        assert!((yaw_from_sumo_angle(0.0) - PI / 2.0).abs() < 1e-12); // north
        assert!(yaw_from_sumo_angle(90.0).abs() < 1e-12); // east
        assert!((yaw_from_sumo_angle(270.0) - PI).abs() < 1e-12); // west, wrapped to +pi
        assert!((yaw_from_sumo_angle(180.0) + PI / 2.0).abs() < 1e-12); // south
    }

    #[test]
    fn centre_is_half_a_length_behind_the_bumper() {
        let o = object(RawPose::Sumo { front: [10.0, 5.0, 0.0], angle_deg: 0.0 });
        let s = sample(1.0, &o);
        assert!(
            (s.x - 10.0).abs() < 1e-12 && (s.y - 3.0).abs() < 1e-12 && (s.z - 0.75).abs() < 1e-12
        );
    }

    #[test]
    fn highway_env_plane_is_mirrored_into_the_world() {
        // Driving toward +x in a lane at highway-env y = 8, heading 0.1 rad: in highway-env it
        // drifts toward larger y (the lane "below" on its screen).
        let (p, heading) = ([100.0, 8.0], 0.1);
        let s = sample(2.0, &object(RawPose::HighwayEnv { position: p, heading }));
        assert_eq!((s.x, s.y), (100.0, -8.0));
        assert!((s.yaw + 0.1).abs() < 1e-15, "yaw {}", s.yaw);
        assert!((s.z - 0.75).abs() < 1e-15);
        // Where highway-env moves it one metre along its heading lands one metre along the
        // world yaw: the mirror keeps the motion and the heading consistent.
        let next = [p[0] + heading.cos(), p[1] + heading.sin()];
        let n = sample(2.1, &object(RawPose::HighwayEnv { position: next, heading }));
        let (dx, dy) = (n.x - s.x, n.y - s.y);
        assert!((dx - s.yaw.cos()).abs() < 1e-12 && (dy - s.yaw.sin()).abs() < 1e-12);
        assert!(dy < 0.0, "moving toward highway-env +y must move toward world -y");
        // Headings wrap into (-pi, pi]: heading -pi (driving toward -x) is yaw +pi.
        assert_eq!(yaw_from_highway_heading(-PI), PI);
        assert!((yaw_from_highway_heading(PI / 2.0) + PI / 2.0).abs() < 1e-15);
        assert_eq!(world_from_highway([3.0, -4.0]), [3.0, 4.0]);
    }
}
