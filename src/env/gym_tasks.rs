//! Gymnasium 1.4.0's v5 MuJoCo tasks: their models, observations, rewards, termination and reset
//! noise, written to give the same numbers bit for bit (read beside gymnasium/envs/mujoco/*_v5.py).
//!
//! Float precision follows NumPy 2: costs on the float32 action are float32 (the Python float
//! weight is "weak" and rounds to float32), everything else float64; sums use NumPy's order.

use super::EnvError;
use super::numpy_sum::{sum, sum_of_squares};
use super::physics::ResetNoise;
use mujoco_rs::prelude::*;
use mujoco_rs::wrappers::mj_model::traits::ModelType;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GymTask {
    HalfCheetah,
    Hopper,
    Walker2d,
    Ant,
    Humanoid,
    HumanoidStandup,
    InvertedPendulum,
    InvertedDoublePendulum,
}

impl GymTask {
    pub fn from_id(id: &str) -> Result<Self, EnvError> {
        Ok(match id {
            "HalfCheetah-v5" => Self::HalfCheetah,
            "Hopper-v5" => Self::Hopper,
            "Walker2d-v5" => Self::Walker2d,
            "Ant-v5" => Self::Ant,
            "Humanoid-v5" => Self::Humanoid,
            "HumanoidStandup-v5" => Self::HumanoidStandup,
            "InvertedPendulum-v5" => Self::InvertedPendulum,
            "InvertedDoublePendulum-v5" => Self::InvertedDoublePendulum,
            _ => return Err(EnvError::UnknownTask(id.to_string())),
        })
    }

    pub fn id(self) -> &'static str {
        match self {
            Self::HalfCheetah => "HalfCheetah-v5",
            Self::Hopper => "Hopper-v5",
            Self::Walker2d => "Walker2d-v5",
            Self::Ant => "Ant-v5",
            Self::Humanoid => "Humanoid-v5",
            Self::HumanoidStandup => "HumanoidStandup-v5",
            Self::InvertedPendulum => "InvertedPendulum-v5",
            Self::InvertedDoublePendulum => "InvertedDoublePendulum-v5",
        }
    }

    /// The model XML, copied from the pinned gymnasium package by launch_scripts/setup.sh.
    pub fn model_xml(self) -> &'static str {
        macro_rules! asset {
            ($file:literal) => {
                include_str!(concat!(env!("CARGO_MANIFEST_DIR"), "/.deps/assets/", $file))
            };
        }
        match self {
            Self::HalfCheetah => asset!("half_cheetah.xml"),
            Self::Hopper => asset!("hopper.xml"),
            Self::Walker2d => asset!("walker2d_v5.xml"),
            Self::Ant => asset!("ant.xml"),
            Self::Humanoid => asset!("humanoid.xml"),
            Self::HumanoidStandup => asset!("humanoidstandup.xml"),
            Self::InvertedPendulum => asset!("inverted_pendulum.xml"),
            Self::InvertedDoublePendulum => asset!("inverted_double_pendulum.xml"),
        }
    }

    pub fn frame_skip(self) -> u32 {
        match self {
            Self::Hopper | Self::Walker2d => 4,
            Self::InvertedPendulum => 2,
            _ => 5,
        }
    }

    /// Whether the observation or reward reads cfrc_ext, the one thing mj_rnePostConstraint
    /// computes that these tasks use (nothing it writes feeds back into mj_step). The others
    /// skip the call: the same numbers, less work.
    pub fn reads_contact_forces(self) -> bool {
        matches!(self, Self::Ant | Self::Humanoid | Self::HumanoidStandup)
    }

    pub fn reset_noise(self) -> ResetNoise {
        match self {
            Self::HalfCheetah | Self::Ant => ResetNoise::uniform_then_normal(0.1),
            Self::InvertedDoublePendulum => ResetNoise::uniform_then_normal(0.1),
            Self::Hopper | Self::Walker2d => ResetNoise::uniform(5e-3),
            Self::Humanoid | Self::HumanoidStandup | Self::InvertedPendulum => {
                ResetNoise::uniform(1e-2)
            }
        }
    }

    /// The x position whose change over a step is the task's forward velocity. Ant and Humanoid
    /// read body positions that mj_step leaves one substep old, as Gymnasium does.
    pub fn progress_x<M: ModelType>(self, data: &MjData<M>) -> f64 {
        match self {
            Self::HalfCheetah | Self::Hopper | Self::Walker2d => data.qpos()[0],
            Self::Ant => data.xpos()[1][0],
            Self::Humanoid => mass_center_x(data),
            Self::HumanoidStandup | Self::InvertedPendulum | Self::InvertedDoublePendulum => 0.0,
        }
    }

    /// Writes the observation into `out` (cleared first).
    pub fn observe<M: ModelType>(self, data: &MjData<M>, out: &mut Vec<f64>) {
        out.clear();
        let qpos = data.qpos();
        let qvel = data.qvel();
        match self {
            Self::HalfCheetah => {
                out.extend_from_slice(&qpos[1..]);
                out.extend_from_slice(qvel);
            }
            Self::Hopper | Self::Walker2d => {
                out.extend_from_slice(&qpos[1..]);
                out.extend(qvel.iter().map(|v| v.clamp(-10.0, 10.0)));
            }
            Self::Ant => {
                out.extend_from_slice(&qpos[2..]);
                out.extend_from_slice(qvel);
                out.extend(
                    data.cfrc_ext()[1..]
                        .iter()
                        .flatten()
                        .map(|f| f.clamp(-1.0, 1.0)),
                );
            }
            Self::Humanoid | Self::HumanoidStandup => {
                out.extend_from_slice(&qpos[2..]);
                out.extend_from_slice(qvel);
                out.extend(data.cinert()[1..].iter().flatten());
                out.extend(data.cvel()[1..].iter().flatten());
                out.extend_from_slice(&data.qfrc_actuator()[6..]);
                out.extend(data.cfrc_ext()[1..].iter().flatten());
            }
            Self::InvertedPendulum => {
                out.extend_from_slice(qpos);
                out.extend_from_slice(qvel);
            }
            Self::InvertedDoublePendulum => {
                out.push(qpos[0]);
                out.extend(qpos[1..].iter().map(|q| q.sin()));
                out.extend(qpos[1..].iter().map(|q| q.cos()));
                out.extend(qvel.iter().map(|v| v.clamp(-10.0, 10.0)));
                out.push(data.qfrc_constraint()[0].clamp(-10.0, 10.0));
            }
        }
    }

    /// Reward and termination of the step that started at progress position `x_before`.
    /// `observation` is the one [`observe`](Self::observe) just wrote; `dt` is the control period.
    pub fn reward<M: ModelType>(
        self,
        data: &MjData<M>,
        x_before: f64,
        action: &[f32],
        observation: &[f64],
        dt: f64,
    ) -> (f64, bool) {
        let qpos = data.qpos();
        let x_velocity = (self.progress_x(data) - x_before) / dt;
        match self {
            Self::HalfCheetah => (
                1.0 * x_velocity - f64::from(action_cost(0.1, action)),
                false,
            ),
            Self::Hopper | Self::Walker2d => {
                let healthy = if self == Self::Hopper {
                    hopper_healthy(data)
                } else {
                    walker_healthy(qpos)
                };
                let rewards = 1.0 * x_velocity + healthy_reward(healthy, 1.0);
                (rewards - f64::from(action_cost(1e-3, action)), !healthy)
            }
            Self::Ant => {
                let state_finite = qpos.iter().chain(data.qvel()).all(|v| v.is_finite());
                let healthy = state_finite && (0.2..=1.0).contains(&qpos[2]);
                let clipped: Vec<f64> = data
                    .cfrc_ext()
                    .iter()
                    .flatten()
                    .map(|f| f.clamp(-1.0, 1.0))
                    .collect();
                let contact_cost = 5e-4 * sum_of_squares(&clipped);
                let rewards = x_velocity * 1.0 + healthy_reward(healthy, 1.0);
                let costs = f64::from(action_cost(0.5, action)) + contact_cost;
                (rewards - costs, !healthy)
            }
            Self::Humanoid => {
                let healthy = 1.0 < qpos[2] && qpos[2] < 2.0;
                let ctrl_cost = 0.1 * sum_of_squares(data.ctrl());
                let contact_cost =
                    (5e-7 * sum_of_squares(data.cfrc_ext().as_flattened())).min(10.0);
                let rewards = 1.25 * x_velocity + healthy_reward(healthy, 5.0);
                (rewards - (ctrl_cost + contact_cost), !healthy)
            }
            Self::HumanoidStandup => {
                let uph_cost = (qpos[2] - 0.0) / data.model().ffi().opt.timestep;
                let quad_ctrl_cost = 0.1 * sum_of_squares(data.ctrl());
                let quad_impact_cost =
                    (0.5e-6 * sum_of_squares(data.cfrc_ext().as_flattened())).min(10.0);
                (uph_cost - quad_ctrl_cost - quad_impact_cost + 1.0, false)
            }
            Self::InvertedPendulum => {
                let terminated =
                    !observation.iter().all(|v| v.is_finite()) || observation[1].abs() > 0.2;
                (if terminated { 0.0 } else { 1.0 }, terminated)
            }
            Self::InvertedDoublePendulum => {
                let [x, _, y] = data.site_xpos()[0];
                let terminated = y <= 1.0;
                let qvel = data.qvel();
                let dist_penalty = 0.01 * numpy_square(x) + numpy_square(y - 2.0);
                let vel_penalty = 1e-3 * numpy_square(qvel[1]) + 5e-3 * numpy_square(qvel[2]);
                let alive_bonus = if terminated { 0.0 } else { 10.0 };
                (alive_bonus - dist_penalty - vel_penalty, terminated)
            }
        }
    }
}

/// `weight * np.sum(np.square(action))` on the float32 action: float32 throughout.
/// `v**2` as Gymnasium computes it on a NumPy float64 scalar: C's pow, which is off from `v * v`
/// by an ulp for about 1 value in 1200. The exponent is hidden from the optimizer, which would
/// otherwise fold `powf(2.0)` into `v * v`.
fn numpy_square(v: f64) -> f64 {
    v.powf(std::hint::black_box(2.0))
}

fn action_cost(weight: f64, action: &[f32]) -> f32 {
    weight as f32 * sum_of_squares(action)
}

/// `is_healthy * healthy_reward` (a bool times a float in Python).
fn healthy_reward(healthy: bool, reward: f64) -> f64 {
    if healthy { reward } else { 0.0 }
}

/// Hopper: z > 0.7, |angle| < 0.2, and every qpos[2:], qvel within (-100, 100).
fn hopper_healthy<M: ModelType>(data: &MjData<M>) -> bool {
    let qpos = data.qpos();
    let state_ok = qpos[2..]
        .iter()
        .chain(data.qvel())
        .all(|&v| -100.0 < v && v < 100.0);
    let (z, angle) = (qpos[1], qpos[2]);
    state_ok && 0.7 < z && z < f64::INFINITY && -0.2 < angle && angle < 0.2
}

/// Walker2d: 0.8 < z < 2 and |angle| < 1.
fn walker_healthy(qpos: &[f64]) -> bool {
    let (z, angle) = (qpos[1], qpos[2]);
    0.8 < z && z < 2.0 && -1.0 < angle && angle < 1.0
}

/// x of the mass-weighted centre of the bodies' centres of mass, summed as
/// `np.einsum("b,bj->j", body_mass, xipos) / body_mass.sum()` does (in body order).
fn mass_center_x<M: ModelType>(data: &MjData<M>) -> f64 {
    let masses = data.model().body_mass();
    let weighted_x = masses
        .iter()
        .zip(data.xipos())
        .fold(0.0, |acc, (m, p)| acc + m * p[0]);
    weighted_x / sum(masses).unwrap_or(1.0)
}
