//! DAC's task variants, as the authors' code defines them, built on the v5 tasks:
//! - Sparse: reward 1 while the torso is more than a threshold ahead of where the model starts
//!   (x - qpos0[0], before reset noise), else 0; termination as the dense task.
//! - Delayed: the dense rewards are summed and paid out every 20 steps or at episode end, zero
//!   otherwise.

use super::{
    Actuator, Env, EnvError, EnvSnapshot, EnvSpec, JointReadings, MujocoEnv, Step,
    check_snapshot_task,
};

/// Steps between delayed payouts.
pub const DELAY_STEPS: u32 = 20;

pub struct Sparse {
    env: MujocoEnv,
    spec: EnvSpec,
    threshold: f64,
}

impl Sparse {
    /// `task` is the variant's id (`Sparse<Name>-v5`).
    pub fn new(env: MujocoEnv, task: &str) -> Self {
        let threshold = if task == "SparseHalfCheetah-v5" {
            5.0
        } else {
            1.0
        };
        let spec = EnvSpec {
            task: task.to_string(),
            ..env.spec().clone()
        };
        Self {
            env,
            spec,
            threshold,
        }
    }
}

impl Env for Sparse {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    fn reset(&mut self, seed: Option<u64>) -> Vec<f64> {
        self.env.reset(seed)
    }

    fn step(&mut self, action: &[f32]) -> Result<Step, EnvError> {
        let step = self.env.step(action)?;
        let progress = self.env.qpos()[0] - self.env.qpos0()[0];
        Ok(Step {
            reward: if progress > self.threshold { 1.0 } else { 0.0 },
            ..step
        })
    }

    fn set_state(&mut self, qpos: &[f64], qvel: &[f64]) -> Result<Vec<f64>, EnvError> {
        self.env.set_state(qpos, qvel)
    }

    fn snapshot(&self) -> EnvSnapshot {
        EnvSnapshot {
            task: self.spec.task.clone(),
            ..self.env.snapshot()
        }
    }

    fn restore(&mut self, snapshot: &EnvSnapshot) -> Result<(), EnvError> {
        restore_wrapped(&mut self.env, &self.spec, snapshot)
    }

    fn elapsed_steps(&self) -> u32 {
        self.env.elapsed_steps()
    }

    fn joints(&self) -> Option<JointReadings> {
        self.env.joints()
    }

    fn actuators(&self) -> Vec<Actuator> {
        self.env.actuators()
    }
}

pub struct Delayed {
    env: Box<dyn Env>,
    spec: EnvSpec,
    /// Reward earned since the last payout.
    withheld: f64,
}

impl Delayed {
    /// `task` is the variant's id (`Delayed<Name>-v5`).
    pub fn new(env: Box<dyn Env>, task: &str) -> Self {
        let spec = EnvSpec {
            task: task.to_string(),
            ..env.spec().clone()
        };
        Self {
            env,
            spec,
            withheld: 0.0,
        }
    }
}

impl Env for Delayed {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    fn reset(&mut self, seed: Option<u64>) -> Vec<f64> {
        self.withheld = 0.0;
        self.env.reset(seed)
    }

    fn step(&mut self, action: &[f32]) -> Result<Step, EnvError> {
        let step = self.env.step(action)?;
        self.withheld += step.reward;
        let pay = self.env.elapsed_steps().is_multiple_of(DELAY_STEPS)
            || step.terminated
            || step.truncated;
        let reward = if pay {
            std::mem::take(&mut self.withheld)
        } else {
            0.0
        };
        Ok(Step { reward, ..step })
    }

    fn set_state(&mut self, qpos: &[f64], qvel: &[f64]) -> Result<Vec<f64>, EnvError> {
        self.env.set_state(qpos, qvel)
    }

    fn snapshot(&self) -> EnvSnapshot {
        EnvSnapshot {
            task: self.spec.task.clone(),
            withheld_reward: self.withheld,
            ..self.env.snapshot()
        }
    }

    fn restore(&mut self, snapshot: &EnvSnapshot) -> Result<(), EnvError> {
        restore_wrapped(self.env.as_mut(), &self.spec, snapshot)?;
        self.withheld = snapshot.withheld_reward;
        Ok(())
    }

    fn elapsed_steps(&self) -> u32 {
        self.env.elapsed_steps()
    }

    fn joints(&self) -> Option<JointReadings> {
        self.env.joints()
    }

    fn actuators(&self) -> Vec<Actuator> {
        self.env.actuators()
    }
}

/// Restores the wrapped env from a snapshot taken of the wrapper (which carries its own task id).
fn restore_wrapped(
    env: &mut dyn Env,
    spec: &EnvSpec,
    snapshot: &EnvSnapshot,
) -> Result<(), EnvError> {
    check_snapshot_task(spec, snapshot)?;
    env.restore(&EnvSnapshot {
        task: env.spec().task.clone(),
        ..snapshot.clone()
    })
}
