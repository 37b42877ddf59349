//! What every MuJoCo-backed task does the same way ([`Physics`]): Gymnasium's reset
//! (mj_resetData or a keyframe, the initial state plus noise, mj_forward by the caller), the
//! episode's step count, an exact snapshot of the integration state with the few derived values
//! a task carries between steps, and what a robot-stack sim reads: the joints and the actuators'
//! command interfaces.

use super::{
    Actuator, CommandInterface, EnvError, EnvSnapshot, EnvSpec, JointReadings, check_size,
    check_snapshot_task, reset_rng,
};
use mujoco_rs::prelude::*;
use mujoco_rs::wrappers::mj_data::MjtState;
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

/// The part of MuJoCo's state that determines the future exactly (time, qpos, qvel, act,
/// warm-start, controls, applied forces, ...).
const FULL_STATE: u32 = MjtState::mjSTATE_INTEGRATION as u32;

pub type Data = MjData<Box<MjModel>>;

/// A model's data, the reset-noise RNG, and the steps of the episode (None before the first
/// reset).
pub struct Physics {
    pub data: Data,
    rng: ChaCha8Rng,
    elapsed_steps: Option<u32>,
}

impl Physics {
    pub fn new(model: MjModel, seed: u64) -> Self {
        Self {
            data: MjData::new(Box::new(model)),
            rng: reset_rng(seed),
            elapsed_steps: None,
        }
    }

    /// Resets to `keyframe` (else the model's defaults) plus `noise`, reseeding the noise first
    /// with `seed` if given; the episode's steps start at 0. The caller runs mj_forward.
    pub fn reset(&mut self, seed: Option<u64>, keyframe: Option<usize>, noise: ResetNoise) {
        if let Some(seed) = seed {
            self.rng = reset_rng(seed);
        }
        reset_with_noise(&mut self.data, keyframe, noise, &mut self.rng);
        self.elapsed_steps = Some(0);
    }

    /// An error before the first reset: nothing to step from.
    pub fn check_reset(&self) -> Result<(), EnvError> {
        self.elapsed_steps.map(|_| ()).ok_or(EnvError::NotReset)
    }

    /// Counts a step taken; the episode's steps so far.
    pub fn count_step(&mut self) -> u32 {
        let elapsed = self.elapsed_steps.unwrap_or(0) + 1;
        self.elapsed_steps = Some(elapsed);
        elapsed
    }

    pub fn elapsed_steps(&self) -> u32 {
        self.elapsed_steps.unwrap_or(0)
    }

    /// Writes qpos and qvel (sizes checked). The caller runs mj_forward.
    pub fn set_state(
        &mut self,
        spec: &EnvSpec,
        qpos: &[f64],
        qvel: &[f64],
    ) -> Result<(), EnvError> {
        check_size("qpos", spec, self.data.qpos().len(), qpos.len())?;
        check_size("qvel", spec, self.data.qvel().len(), qvel.len())?;
        self.data.qpos_mut().copy_from_slice(qpos);
        self.data.qvel_mut().copy_from_slice(qvel);
        self.elapsed_steps.get_or_insert(0);
        Ok(())
    }

    /// The state to continue from exactly: mjSTATE_INTEGRATION followed by `carried`, what the
    /// task keeps between steps that mj_forward on the restored state would not reproduce (body
    /// positions one substep old).
    pub fn snapshot(&self, spec: &EnvSpec, carried: &[f64]) -> EnvSnapshot {
        let mut physics = self.data.state(FULL_STATE).into_vec();
        physics.extend_from_slice(carried);
        EnvSnapshot {
            task: spec.task.clone(),
            physics,
            elapsed_steps: self.elapsed_steps.unwrap_or(0),
            rng: self.rng.clone(),
            withheld_reward: 0.0,
        }
    }

    /// Restores what [`Physics::snapshot`] took; the carried values (`carried` of them).
    pub fn restore<'a>(
        &mut self,
        spec: &EnvSpec,
        snapshot: &'a EnvSnapshot,
        carried: usize,
    ) -> Result<&'a [f64], EnvError> {
        check_snapshot_task(spec, snapshot)?;
        let size = self.data.model().state_size(FULL_STATE);
        check_size(
            "physics state",
            spec,
            size + carried,
            snapshot.physics.len(),
        )?;
        let (state, carried) = snapshot.physics.split_at(size);
        self.data
            .set_state(state, FULL_STATE)
            .map_err(|e| EnvError::Mujoco(e.to_string()))?;
        self.elapsed_steps = Some(snapshot.elapsed_steps);
        self.rng = snapshot.rng.clone();
        Ok(carried)
    }

    pub fn joints(&self) -> JointReadings {
        joint_readings(&self.data)
    }

    /// The actuators `ids`, in that order.
    pub fn actuators(&self, ids: impl Iterator<Item = usize>) -> Vec<Actuator> {
        ids.map(|id| actuator(self.data.model(), id)).collect()
    }
}

/// The noise added to the initial qpos and qvel at reset: qpos + U(-qpos, qpos), then qvel +
/// U(-qvel, qvel) or qvel * N(0, 1), drawn in that order (Gymnasium's tasks draw them so).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ResetNoise {
    pub qpos: f64,
    pub qvel: f64,
    pub qvel_normal: bool,
}

impl ResetNoise {
    /// qpos and qvel each + U(-scale, scale).
    pub const fn uniform(scale: f64) -> Self {
        Self {
            qpos: scale,
            qvel: scale,
            qvel_normal: false,
        }
    }

    /// qpos + U(-scale, scale), qvel + scale * N(0, 1).
    pub const fn uniform_then_normal(scale: f64) -> Self {
        Self {
            qpos: scale,
            qvel: scale,
            qvel_normal: true,
        }
    }
}

/// Resets `data` (to keyframe `keyframe`, else to the model's defaults) and adds the noise to
/// its qpos and qvel. The caller runs mj_forward.
fn reset_with_noise(
    data: &mut Data,
    keyframe: Option<usize>,
    noise: ResetNoise,
    rng: &mut ChaCha8Rng,
) {
    match keyframe {
        // The keyframe was looked up in this model, so it exists.
        Some(key) => data.reset_keyframe(key).expect("a keyframe of the model"),
        None => data.reset(),
    }
    let qpos_noise: Vec<f64> = (0..data.qpos().len())
        .map(|_| uniform(rng, noise.qpos))
        .collect();
    let qvel_noise: Vec<f64> = (0..data.qvel().len())
        .map(|_| {
            if noise.qvel_normal {
                noise.qvel * rng.sample::<f64, _>(StandardNormal)
            } else {
                uniform(rng, noise.qvel)
            }
        })
        .collect();
    for (q, n) in data.qpos_mut().iter_mut().zip(&qpos_noise) {
        *q += n;
    }
    for (v, n) in data.qvel_mut().iter_mut().zip(&qvel_noise) {
        *v += n;
    }
}

/// U(-scale, scale), or 0 without a draw at scale 0 (an empty range).
fn uniform(rng: &mut ChaCha8Rng, scale: f64) -> f64 {
    if scale > 0.0 {
        rng.random_range(-scale..scale)
    } else {
        0.0
    }
}

/// The model's hinge and slide joints (free and ball joints have no single position), named
/// as in the model (`joint_<id>` where unnamed); effort is the actuators' force on the joint.
fn joint_readings(data: &Data) -> JointReadings {
    let model = data.model();
    let (qpos, qvel, force) = (data.qpos(), data.qvel(), data.qfrc_actuator());
    let mut readings = JointReadings::default();
    for (id, kind) in model.jnt_type().iter().enumerate() {
        if matches!(kind, MjtJoint::mjJNT_FREE | MjtJoint::mjJNT_BALL) {
            continue;
        }
        let name = model
            .id_to_name(MjtObjBase::mjOBJ_JOINT, id)
            .filter(|n| !n.is_empty())
            .map_or_else(|| format!("joint_{id}"), str::to_string);
        let (q, v) = (
            model.jnt_qposadr()[id] as usize,
            model.jnt_dofadr()[id] as usize,
        );
        readings.names.push(name);
        readings.position.push(qpos[q]);
        readings.velocity.push(qvel[v]);
        readings.effort.push(force[v]);
    }
    readings
}

/// Actuator `id` of the model: its name and the command interface its gain and bias make it
/// (a motor: effort; kp * (ctrl - q): position; kv * (ctrl - qdot): velocity), on a joint.
fn actuator(model: &MjModel, id: usize) -> Actuator {
    let name = model
        .id_to_name(MjtObjBase::mjOBJ_ACTUATOR, id)
        .filter(|n| !n.is_empty())
        .map_or_else(|| format!("actuator_{id}"), str::to_string);
    let on_joint = matches!(
        model.actuator_trntype()[id],
        MjtTrn::mjTRN_JOINT | MjtTrn::mjTRN_JOINTINPARENT
    );
    let plain = model.actuator_dyntype()[id] == MjtDyn::mjDYN_NONE
        && model.actuator_gaintype()[id] == MjtGain::mjGAIN_FIXED;
    let gain = model.actuator_gainprm()[id][0];
    let bias = model.actuator_biasprm()[id];
    let interface = match model.actuator_biastype()[id] {
        _ if !(on_joint && plain) => None,
        MjtBias::mjBIAS_NONE => Some(CommandInterface::Effort),
        MjtBias::mjBIAS_AFFINE if bias[0] == 0.0 && bias[1] == -gain && bias[1] < 0.0 => {
            Some(CommandInterface::Position)
        }
        MjtBias::mjBIAS_AFFINE
            if bias[0] == 0.0 && bias[1] == 0.0 && bias[2] == -gain && bias[2] < 0.0 =>
        {
            Some(CommandInterface::Velocity)
        }
        _ => None,
    };
    Actuator { name, interface }
}
