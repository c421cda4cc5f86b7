//! `sim`'s integration tests, one binary (each test binary links pyo3 and the whole crate).
//! Paths are from the repository root (`repo`), whatever directory cargo runs them in.

mod support;

mod export_loaders;
mod fuzz_seeded;
mod isa_cap;
mod lidar_buildings;
mod lidar_crosscheck;
mod lidar_dataset;
mod lidar_noise;
mod lidar_surface;
mod lidar_timing;
mod lidar_wall;
mod mesh_orientation;
mod traffic_highway;
mod traffic_sumo;
