//! The wheel's vehicle meshes face +x, upright: a car's hood (front) is lower than its cabin
//! and its rear, and the roof is the top of the box (a model turned by the obj axis swap would
//! fail each).

use parry3d::math::Vector;
use parry3d::query::{Ray, RayCast};
use sim::python_env::PythonEnv;

/// The top of the model's surface (unit box, z in [-0.5, 0.5]) on the centre line at `x`.
fn top_at(mesh: &parry3d::shape::TriMesh, x: f64) -> Option<f64> {
    let ray = Ray::new(Vector::new(x as f32, 0.0, 2.0), Vector::new(0.0, 0.0, -1.0));
    mesh.cast_local_ray(&ray, 10.0, false).map(|t| 2.0 - t as f64)
}

#[test]
fn car_faces_plus_x_with_the_hood_below_the_cabin() {
    let env = PythonEnv::ensure().expect("the project's Python environment");
    let file = env.mesh_dir().join("car-normal-citrus.obj");
    let m = sim::world::mesh::load_obj(&file).expect("the wheel's car mesh");
    let profile: Vec<(f64, f64)> = (-9..=9)
        .filter_map(|i| {
            let x = i as f64 * 0.05;
            top_at(&m.mesh, x).map(|z| (x, z))
        })
        .collect();
    let at = |x: f64| profile.iter().find(|p| (p.0 - x).abs() < 1e-9).map(|p| p.1);
    let (hood, cabin, rear) = (at(0.35).unwrap(), at(0.0).unwrap(), at(-0.35).unwrap());
    let roof = profile.iter().map(|p| p.1).fold(f64::MIN, f64::max);
    assert!(roof > 0.45, "roof {roof} below the top of the unit box: {profile:?}");
    assert!(hood < cabin - 0.2, "hood {hood} not below the cabin {cabin}: {profile:?}");
    assert!(hood < rear, "front (+x, {hood}) not lower than the rear ({rear}): {profile:?}");
    // The cabin sits behind the middle, the long hood ahead of it (measured: roof over x in
    // [-0.25, 0.05], hood falling from 0.15 at x = 0.15 to 0.07 at the bumper).
    let roof_x: Vec<f64> = profile.iter().filter(|p| p.1 > 0.45).map(|p| p.0).collect();
    let roof_mid = roof_x.iter().sum::<f64>() / roof_x.len() as f64;
    assert!(roof_mid < -0.05, "cabin centred at x = {roof_mid}, not behind the middle");
    let hood_line: Vec<f64> = profile.iter().filter(|p| p.0 > 0.12).map(|p| p.1).collect();
    assert!(hood_line.windows(2).all(|w| w[1] <= w[0]), "hood not falling towards +x");
}
