//! The plain reference caster: every ray on its own, against every shape present at its time,
//! through parry's shape queries (Cuboid, TriMesh, HalfSpace). Slow; the fast caster is
//! cross-checked against it.

use super::measure::{Hit, Measurement};
use super::rig::SensorRig;
use super::scan::{Point, Scan};
use super::scene::to_local;
use super::{pose_time, rng, CastError};
use crate::geometry::Box3;
use crate::scenario::Timing;
use crate::trajectory::TrajectoryStore;
use crate::world::{Shape, Surface, World};
use parry3d::math::Vector;
use parry3d::query::{Ray, RayCast};
use parry3d::shape::{Cuboid, HalfSpace};

pub fn cast(
    world: &World,
    store: &TrajectoryStore,
    rig: &SensorRig,
    k: i64,
    timing: Timing,
    seed: u64,
) -> Result<Scan, CastError> {
    let spec = &rig.spec;
    let mut points: Vec<Point> = Vec::new();
    let measurement = Measurement::new(spec);
    let draws = rng::RayDraws::new(seed, rng::MEASUREMENT, rig.index as u64, k);
    for j in 0..spec.azimuth_steps {
        let t_pose = pose_time(timing, rig, k, j);
        let pose = rig.pose_at(store, t_pose)?;
        let origin = [pose.x, pose.y, pose.z];
        let mut shapes: Vec<(u32, Shape, Surface, Box3)> =
            world.statics.iter().map(|s| (0, s.shape.clone(), s.surface, s.bbox)).collect();
        for (info, st) in store.objects_at(t_pose) {
            if Some(info.id) != rig.carrier() {
                shapes.push((info.id, world.shape_of(info), World::surface_of(info), st.bbox));
            }
        }
        let az = spec.column_azimuth(j);
        for ring in 0..spec.channels() {
            let dir = pose.transform_point(spec.beam_direction(ring, az));
            let d = [dir[0] - origin[0], dir[1] - origin[1], dir[2] - origin[2]];
            let mut best: Option<Hit> = None;
            let ground = HalfSpace::new(Vector::Z);
            let gray =
                Ray::new(Vector::new(0.0, 0.0, (origin[2] - world.ground_z) as f32), f32v(d));
            if let Some(h) =
                ground.cast_local_ray_and_get_normal(&gray, spec.max_range as f32, true)
            {
                let r = h.time_of_impact as f64;
                if r > 0.0 {
                    best = Some(Hit {
                        range: r,
                        object: 0,
                        surface: Surface::Ground,
                        cos_incidence: d[2].abs(),
                    });
                }
            }
            for (id, shape, surface, b) in &shapes {
                let (o, dl) = (to_local(b, origin, true), to_local(b, d, false));
                let max = best.map_or(spec.max_range, |h| h.range);
                let hit = match shape {
                    Shape::Box => {
                        let cuboid = Cuboid::new(Vector::new(
                            (b.l / 2.0) as f32,
                            (b.w / 2.0) as f32,
                            (b.h / 2.0) as f32,
                        ));
                        cuboid
                            .cast_local_ray_and_get_normal(
                                &Ray::new(f32v(o), f32v(dl)),
                                max as f32,
                                true,
                            )
                            .and_then(|h| {
                                let n = [h.normal.x as f64, h.normal.y as f64, h.normal.z as f64];
                                (h.time_of_impact > 0.0).then(|| {
                                    (
                                        h.time_of_impact as f64,
                                        (n[0] * dl[0] + n[1] * dl[1] + n[2] * dl[2]).abs(),
                                    )
                                })
                            })
                    }
                    Shape::Mesh(m) => super::mesh_cast::mesh_hit(&m.mesh, b, o, dl, max),
                };
                if let Some((range, cos_incidence)) = hit {
                    if range < max {
                        best = Some(Hit { range, object: *id, surface: *surface, cos_incidence });
                    }
                }
            }
            if let Some(h) = best {
                points.extend(measurement.point(
                    ring,
                    spec.beam_direction(ring, az),
                    rig.column_time(k, j),
                    &h,
                    draws.bits(j, ring),
                ));
            }
        }
    }
    Ok(Scan {
        agent: rig.agent.clone(),
        revolution: k,
        scan_start: rig.revolution_start(k),
        scan_end: rig.revolution_end(k),
        points,
    })
}

fn f32v(p: [f64; 3]) -> Vector {
    Vector::new(p[0] as f32, p[1] as f32, p[2] as f32)
}
