//! A sensor as mounted in the scenario: its spec, where it sits, and its revolution clock.

use super::preset::{SensorSpec, SpecError};
use super::rng;
use crate::geometry::Pose;
use crate::scenario::{AgentKind, Scenario};
use crate::trajectory::{ObjectId, TrajectoryError, TrajectoryStore};
use rand::Rng;

/// What the sensor rides on.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Mounting {
    /// A vehicle: the mount is relative to its box frame at ground level.
    Carrier(ObjectId),
    /// A pole: the sensor's world pose.
    Fixed(Pose),
}

#[derive(Debug, Clone)]
pub struct SensorRig {
    pub agent: String,
    pub kind: AgentKind,
    /// Index of the agent in the scenario (names its RNG streams).
    pub index: usize,
    pub spec: SensorSpec,
    /// As written in the scenario (carrier box frame at ground level, or relative to the pole base).
    pub mount: Pose,
    pub mounting: Mounting,
    /// Revolution k starts at `phase + k / frequency`.
    pub phase: f64,
}

#[derive(Debug, thiserror::Error)]
pub enum RigError {
    #[error("agent `{agent}`: {source}")]
    Spec { agent: String, source: SpecError },
    #[error("agent `{agent}`: vehicle `{vehicle}` never appears in the traffic")]
    NoCarrier { agent: String, vehicle: String },
    #[error("agent `{agent}`: phase {phase} s is outside [0, 1/f) = [0, {period}) s")]
    Phase { agent: String, phase: f64, period: f64 },
}

impl SensorRig {
    /// One rig per scenario agent, carriers resolved in `store`, phases drawn from the seed
    /// where the scenario leaves them open. A cooperator whose vehicle never appears in the
    /// simulated time is left out (with a warning); the ego's is an error.
    pub fn from_scenario(
        sc: &Scenario,
        store: &TrajectoryStore,
    ) -> Result<Vec<SensorRig>, RigError> {
        let ego = sc.ego_agent().map(|a| a.id.as_str());
        let mut rigs = Vec::new();
        for (index, a) in sc.agents.iter().enumerate() {
            match Self::for_agent(sc, index, store)? {
                Some(rig) => rigs.push(rig),
                None if Some(a.id.as_str()) == ego => {
                    return Err(RigError::NoCarrier {
                        agent: a.id.clone(),
                        vehicle: a.vehicle.clone().unwrap_or_default(),
                    })
                }
                None => tracing::warn!(
                    "agent `{}`: vehicle `{}` never appears in the traffic; it contributes nothing",
                    a.id,
                    a.vehicle.as_deref().unwrap_or("")
                ),
            }
        }
        Ok(rigs)
    }

    /// The rig of agent `index` of the scenario, None for a CAV whose vehicle is not (yet) in
    /// `store` (the online loop builds it once the vehicle appears).
    pub fn for_agent(
        sc: &Scenario,
        index: usize,
        store: &TrajectoryStore,
    ) -> Result<Option<SensorRig>, RigError> {
        let a = &sc.agents[index];
        let spec = super::preset::agent_spec(sc, a)
            .map_err(|source| RigError::Spec { agent: a.id.clone(), source })?;
        let mounting = match a.kind {
            AgentKind::Cav => {
                let v = a.vehicle.as_deref().unwrap_or_default();
                match store.id_of(v) {
                    Some(id) => Mounting::Carrier(id),
                    None => return Ok(None),
                }
            }
            AgentKind::Rsu => {
                let p = a.position.unwrap_or_default();
                let base = Pose { x: p[0], y: p[1], z: p[2], ..Default::default() };
                Mounting::Fixed(base.compose(&a.mount))
            }
        };
        let period = spec.period();
        let phase = match a.phase {
            Some(p) if p < period => p,
            Some(p) => return Err(RigError::Phase { agent: a.id.clone(), phase: p, period }),
            None => rng::stream(sc.seed, rng::PHASE, index as u64, 0, 0).random::<f64>() * period,
        };
        Ok(Some(SensorRig {
            agent: a.id.clone(),
            kind: a.kind,
            index,
            spec,
            mount: a.mount,
            mounting,
            phase,
        }))
    }

    pub fn carrier(&self) -> Option<ObjectId> {
        match self.mounting {
            Mounting::Carrier(id) => Some(id),
            Mounting::Fixed(_) => None,
        }
    }

    /// The sensor's world pose at time `t` (the carrier posed by the trajectory store).
    pub fn pose_at(&self, store: &TrajectoryStore, t: f64) -> Result<Pose, TrajectoryError> {
        match self.mounting {
            Mounting::Fixed(p) => Ok(p),
            Mounting::Carrier(id) => Ok(store.state_at(id, t)?.bbox.carried_pose(&self.mount)),
        }
    }

    pub fn revolution_start(&self, k: i64) -> f64 {
        self.phase + k as f64 / self.spec.frequency
    }

    pub fn revolution_end(&self, k: i64) -> f64 {
        self.revolution_start(k + 1)
    }

    /// Firing time of column `j` of revolution `k`: columns are evenly spaced over the
    /// revolution, column 0 at its start, so every time lies in [start, end).
    pub fn column_time(&self, k: i64, j: u32) -> f64 {
        self.revolution_start(k) + j as f64 / (self.spec.azimuth_steps as f64 * self.spec.frequency)
    }

    /// The latest revolution that ended at or before `t`.
    pub fn latest_ended_by(&self, t: f64) -> i64 {
        let mut k = ((t - self.phase) * self.spec.frequency).floor() as i64 - 1;
        // Guard the floor against rounding at exact boundaries.
        while self.revolution_end(k + 1) <= t + 1e-9 {
            k += 1;
        }
        while self.revolution_end(k) > t + 1e-9 {
            k -= 1;
        }
        k
    }

    /// Whether the carrier is present for the whole of revolution `k`.
    pub fn present_during(&self, store: &TrajectoryStore, k: i64) -> bool {
        let Some(id) = self.carrier() else { return true };
        let Ok(track) = store.track(id) else { return false };
        let (a, b) = (self.revolution_start(k), self.revolution_end(k));
        track.spans(store.step_length).iter().any(|(s, e)| *s <= a + 1e-9 && b <= *e + 1e-9)
    }
}
