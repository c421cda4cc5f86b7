//! The world the sensors see: flat ground, static blocks (buildings, RSU poles; a polygon
//! building is a prism mesh in its block) and the shape of every moving object (a shared mesh
//! scaled to its box, or the box itself). Built once.
//!
//! - `buildings`: generated blocks, or a SUMO polygon file's outlines; `net`: the road map (a
//!   SUMO network's, or highway-env's lanes read from the environment, with its obstacles).
//! - `mesh`: OBJ models in the unit box; `mesh_index`: their triangles by the planes that cut them.

pub mod buildings;
pub mod mesh;
pub mod mesh_index;
pub mod net;

use crate::geometry::Box3;
use crate::scenario::{AgentKind, Engine, Scenario};
use crate::trajectory::ObjectInfo;
use mesh::MeshModel;
use std::collections::HashMap;
use std::path::Path;
use std::sync::Arc;

/// What a ray hit, for the intensity model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Surface {
    Ground,
    Building,
    Pole,
    Vehicle,
    Pedestrian,
}

impl Surface {
    /// Diffuse reflectivity in [0, 1].
    pub fn reflectivity(&self) -> f64 {
        match self {
            Surface::Ground => 0.25,
            Surface::Building => 0.45,
            Surface::Pole => 0.6,
            Surface::Vehicle => 0.7,
            Surface::Pedestrian => 0.35,
        }
    }
}

/// A static object: its (oriented) block, and what fills it: the block itself, or a mesh in
/// the block's unit box (a polygon building's prism).
#[derive(Debug, Clone)]
pub struct StaticBlock {
    pub bbox: Box3,
    pub surface: Surface,
    pub shape: Shape,
}

impl StaticBlock {
    /// A solid block.
    pub fn solid(bbox: Box3, surface: Surface) -> StaticBlock {
        StaticBlock { bbox, surface, shape: Shape::Box }
    }
}

/// How a moving object is represented for ray casting.
#[derive(Debug, Clone)]
pub enum Shape {
    Box,
    /// A unit-box model scaled to the object's (l, w, h).
    Mesh(Arc<MeshModel>),
}

#[derive(Debug, Clone)]
pub struct World {
    pub ground_z: f64,
    pub statics: Vec<StaticBlock>,
    /// Models by name (`mesh::model_for_vclass`); empty when meshes are off.
    pub models: HashMap<&'static str, Arc<MeshModel>>,
}

#[derive(Debug, thiserror::Error)]
pub enum WorldError {
    #[error(transparent)]
    Net(#[from] net::NetError),
    #[error(transparent)]
    Poly(#[from] buildings::PolyError),
    #[error(transparent)]
    Mesh(#[from] mesh::MeshError),
    /// highway-env's road, read from the environment itself.
    #[error(transparent)]
    Traffic(#[from] Box<crate::traffic::TrafficError>),
    #[error("a highway-env scenario needs Python: this build has no `sumo` feature")]
    NoPython,
}

/// Pole cross-section (m) and the gap left between its top and the sensor.
const POLE_SIZE: f64 = 0.3;
const POLE_GAP: f64 = 0.25;

/// The roads that generated blocks keep clear of, where `world.blocks` asks for blocks: a SUMO
/// network's lanes and junctions, or highway-env's lanes with anchors along them. highway-env's
/// static obstacles go into `w` whatever `world.blocks` says (they are on the road).
fn road_map(sc: &Scenario, w: &mut World) -> Result<Option<net::RoadMap>, WorldError> {
    let blocks = sc.world.blocks;
    match sc.traffic.engine {
        Engine::Sumo => match (&sc.traffic.net, blocks.unwrap_or(true)) {
            (Some(n), true) => Ok(Some(net::RoadMap::load(&sc.resolve(n))?)),
            _ => Ok(None),
        },
        Engine::HighwayEnv => {
            let (lanes, obstacles) = highway_statics(sc)?;
            w.statics
                .extend(obstacles.into_iter().map(|b| StaticBlock::solid(b, Surface::Building)));
            if !blocks.unwrap_or(false) || sc.world.buildings.is_some() {
                return Ok(None);
            }
            let junctions = anchors(&lanes, World::HIGHWAY_BLOCK_SPACING);
            Ok(Some(net::RoadMap { lanes, junctions }))
        }
    }
}

/// highway-env's lanes and obstacles, in the world frame.
#[cfg(feature = "sumo")]
fn highway_statics(sc: &Scenario) -> Result<(Vec<net::Lane>, Vec<Box3>), WorldError> {
    // Lanes sampled every 5 m: curved lanes (roundabout-v0) stay within 0.1 m of their arcs.
    let r = crate::traffic::highway::road_statics(sc, 5.0).map_err(Box::new)?;
    Ok((r.lanes, r.obstacles))
}

#[cfg(not(feature = "sumo"))]
fn highway_statics(_: &Scenario) -> Result<(Vec<net::Lane>, Vec<Box3>), WorldError> {
    Err(WorldError::NoPython)
}

/// Points every `spacing` m along the lanes, none within half a spacing of another: where a
/// road without junctions gets its blocks.
fn anchors(lanes: &[net::Lane], spacing: f64) -> Vec<[f64; 2]> {
    let mut out: Vec<[f64; 2]> = Vec::new();
    for lane in lanes {
        let mut since = spacing;
        for s in lane.shape.windows(2) {
            let len = ((s[1][0] - s[0][0]).powi(2) + (s[1][1] - s[0][1]).powi(2)).sqrt();
            since += len;
            if since < spacing {
                continue;
            }
            since = 0.0;
            let p = s[1];
            let near = |q: &[f64; 2]| {
                (q[0] - p[0]).powi(2) + (q[1] - p[1]).powi(2) < (spacing / 2.0).powi(2)
            };
            if !out.iter().any(near) {
                out.push(p);
            }
        }
    }
    out
}

impl World {
    /// An empty flat world at z = `ground_z` (tests, synthetic scenes).
    pub fn flat(ground_z: f64) -> World {
        World { ground_z, statics: vec![], models: HashMap::new() }
    }

    /// The scenario's world: buildings from `world.buildings` or generated around the net's
    /// junctions, a pole under every RSU, and the wheel's meshes from `mesh_dir` unless
    /// `world.meshes` is false.
    pub fn build(sc: &Scenario, mesh_dir: Option<&Path>) -> Result<World, WorldError> {
        let mut w = World::flat(0.0);
        let poles: Vec<[f64; 3]> = sc
            .agents
            .iter()
            .filter(|a| a.kind == AgentKind::Rsu)
            .filter_map(|a| a.position)
            .collect();
        match &sc.world.buildings {
            Some(p) => {
                // A polygon file's buildings as their outlines extruded (a box where the
                // outline is its rectangle).
                let path = sc.resolve(p);
                let file = path.display().to_string();
                for f in buildings::from_poly_file(&path)? {
                    let shape = if f.is_rectangle() {
                        Shape::Box
                    } else {
                        Shape::Mesh(Arc::new(f.prism(&file)?))
                    };
                    w.statics.push(StaticBlock {
                        bbox: f.block(),
                        surface: Surface::Building,
                        shape,
                    });
                }
            }
            None => {
                if let Some(roads) = road_map(sc, &mut w)? {
                    let keep: Vec<[f64; 2]> = poles.iter().map(|p| [p[0], p[1]]).collect();
                    let mut rng =
                        crate::lidar::rng::stream(sc.seed, crate::lidar::rng::BUILDINGS, 0, 0, 0);
                    w.statics.extend(
                        buildings::generate(&roads, &keep, &mut rng)
                            .into_iter()
                            .map(|b| StaticBlock::solid(b, Surface::Building)),
                    );
                }
            }
        }
        if sc.world.buildings.is_some() && sc.traffic.engine == Engine::HighwayEnv {
            road_map(sc, &mut w)?;
        }
        for a in sc.agents.iter().filter(|a| a.kind == AgentKind::Rsu) {
            let p = a.position.unwrap_or_default();
            let h = (a.mount.z - POLE_GAP).max(0.1);
            let bbox = Box3 {
                x: p[0] + a.mount.x,
                y: p[1] + a.mount.y,
                z: p[2] + h / 2.0,
                l: POLE_SIZE,
                w: POLE_SIZE,
                h,
                yaw: 0.0,
            };
            w.statics.push(StaticBlock::solid(bbox, Surface::Pole));
        }
        if let (Some(dir), true) = (mesh_dir, sc.world.meshes.unwrap_or(true)) {
            for name in [
                "car-normal-citrus",
                "car-microcargo-citrus",
                "car-minibus-citrus",
                "tram",
                "humanResting",
            ] {
                let path = dir.join(format!("{name}.obj"));
                if path.is_file() {
                    w.models.insert(name, Arc::new(mesh::load_obj(&path)?));
                } else {
                    tracing::warn!(
                        "mesh {} not found; objects that would use it are boxes",
                        path.display()
                    );
                }
            }
        }
        Ok(w)
    }

    /// Metres between the anchors of highway-env's roadside blocks along its lanes.
    pub const HIGHWAY_BLOCK_SPACING: f64 = 50.0;

    pub fn shape_of(&self, info: &ObjectInfo) -> Shape {
        match mesh::model_for_vclass(&info.vclass).and_then(|n| self.models.get(n)) {
            Some(m) => Shape::Mesh(m.clone()),
            None => Shape::Box,
        }
    }

    pub fn surface_of(info: &ObjectInfo) -> Surface {
        if info.class == crate::trajectory::ObjectClass::Pedestrian {
            Surface::Pedestrian
        } else {
            Surface::Vehicle
        }
    }
}
