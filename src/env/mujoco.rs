//! A Gymnasium v5 MuJoCo task stepped through mujoco-rs exactly as Gymnasium's `MujocoEnv` does:
//! write ctrl (unclipped: MuJoCo clamps internally), `frame_skip` mj_step calls, one
//! mj_rnePostConstraint (only where the task reads what it computes); reset is mj_resetData,
//! qpos0 + noise, mj_forward.

use super::gym_tasks::GymTask;
use super::physics::Physics;
use super::{
    Actuator, EPISODE_STEP_LIMIT, Env, EnvError, EnvSnapshot, EnvSpec, JointReadings, Step,
    check_size,
};
use mujoco_rs::prelude::*;

pub struct MujocoEnv {
    task: GymTask,
    spec: EnvSpec,
    physics: Physics,
    /// Where the next step's forward velocity is measured from (see [`GymTask::progress_x`]).
    progress_x: f64,
    observation: Vec<f64>,
}

impl MujocoEnv {
    pub(super) fn new(task: GymTask, seed: u64) -> Result<Self, EnvError> {
        let model = MjModel::from_xml_string(task.model_xml())
            .map_err(|e| EnvError::Mujoco(e.to_string()))?;
        let (action_low, action_high) = model
            .actuator_ctrlrange()
            .iter()
            .map(|[lo, hi]| (*lo as f32, *hi as f32))
            .unzip();
        let control_period = model.ffi().opt.timestep * f64::from(task.frame_skip());
        let physics = Physics::new(model, seed);
        let mut observation = Vec::new();
        task.observe(&physics.data, &mut observation);
        let spec = EnvSpec {
            task: task.id().to_string(),
            observation_size: observation.len(),
            action_size: physics.data.model().ffi().nu as usize,
            action_low,
            action_high,
            control_period,
            episode_step_limit: EPISODE_STEP_LIMIT,
        };
        Ok(Self {
            task,
            spec,
            physics,
            progress_x: 0.0,
            observation,
        })
    }

    /// Generalised positions (for x progress in the sparse variants).
    pub fn qpos(&self) -> &[f64] {
        self.physics.data.qpos()
    }

    /// Generalised velocities.
    pub fn qvel(&self) -> &[f64] {
        self.physics.data.qvel()
    }

    /// The model's initial qpos, before reset noise.
    pub fn qpos0(&self) -> &[f64] {
        self.physics.data.model().qpos0()
    }

    /// Steps the physics alone, as the task's step does but without observation or reward
    /// (the reference the env benchmark compares against).
    pub fn step_physics_only(&mut self, ctrl: &[f64]) {
        let data = &mut self.physics.data;
        data.ctrl_mut().copy_from_slice(ctrl);
        for _ in 0..self.task.frame_skip() {
            data.step();
        }
        data.rne_post_constraint();
    }

    /// Gymnasium's `set_state` tail: mj_forward, then the observation.
    fn forward_and_observe(&mut self) -> Vec<f64> {
        let data = &mut self.physics.data;
        data.forward();
        self.progress_x = self.task.progress_x(data);
        self.task.observe(data, &mut self.observation);
        self.observation.clone()
    }
}

impl Env for MujocoEnv {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    fn reset(&mut self, seed: Option<u64>) -> Vec<f64> {
        self.physics.reset(seed, None, self.task.reset_noise());
        self.forward_and_observe()
    }

    fn step(&mut self, action: &[f32]) -> Result<Step, EnvError> {
        self.physics.check_reset()?;
        check_size("action", &self.spec, self.spec.action_size, action.len())?;
        let data = &mut self.physics.data;
        for (c, &a) in data.ctrl_mut().iter_mut().zip(action) {
            *c = f64::from(a);
        }
        for _ in 0..self.task.frame_skip() {
            data.step();
        }
        if self.task.reads_contact_forces() {
            data.rne_post_constraint();
        }
        self.task.observe(data, &mut self.observation);
        let (reward, terminated) = self.task.reward(
            data,
            self.progress_x,
            action,
            &self.observation,
            self.spec.control_period,
        );
        self.progress_x = self.task.progress_x(data);
        let elapsed = self.physics.count_step();
        Ok(Step {
            observation: self.observation.clone(),
            reward,
            terminated,
            truncated: elapsed >= EPISODE_STEP_LIMIT,
        })
    }

    fn set_state(&mut self, qpos: &[f64], qvel: &[f64]) -> Result<Vec<f64>, EnvError> {
        self.physics.set_state(&self.spec, qpos, qvel)?;
        Ok(self.forward_and_observe())
    }

    fn snapshot(&self) -> EnvSnapshot {
        // progress_x: mj_forward on the restored state would not reproduce it (it reads
        // kinematics one substep old).
        self.physics.snapshot(&self.spec, &[self.progress_x])
    }

    fn restore(&mut self, snapshot: &EnvSnapshot) -> Result<(), EnvError> {
        // The next step computes everything it returns from the restored state; only the
        // progress position is carried over.
        self.progress_x = self.physics.restore(&self.spec, snapshot, 1)?[0];
        Ok(())
    }

    fn elapsed_steps(&self) -> u32 {
        self.physics.elapsed_steps()
    }

    fn joints(&self) -> Option<JointReadings> {
        Some(self.physics.joints())
    }

    fn actuators(&self) -> Vec<Actuator> {
        self.physics
            .actuators(0..self.physics.data.model().ffi().nu as usize)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// (qpos - qpos0, qvel) over many resets.
    fn reset_noise(task: GymTask, resets: usize) -> (Vec<f64>, Vec<f64>) {
        let mut env = MujocoEnv::new(task, 1).unwrap();
        let (mut qpos, mut qvel) = (Vec::new(), Vec::new());
        for _ in 0..resets {
            env.reset(None);
            qpos.extend(env.qpos().iter().zip(env.qpos0()).map(|(q, q0)| q - q0));
            qvel.extend_from_slice(env.qvel());
        }
        (qpos, qvel)
    }

    fn mean_and_std(xs: &[f64]) -> (f64, f64) {
        let n = xs.len() as f64;
        let mean = xs.iter().sum::<f64>() / n;
        (
            mean,
            (xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n).sqrt(),
        )
    }

    #[test]
    fn uniform_reset_noise_has_the_gymnasium_range_and_spread() {
        let (qpos, qvel) = reset_noise(GymTask::Hopper, 2000);
        for noise in [&qpos, &qvel] {
            assert!(noise.iter().all(|v| v.abs() <= 5e-3));
            let (mean, std) = mean_and_std(noise);
            // U(-a, a): mean 0, std a / sqrt(3); n >= 12000 samples.
            assert!(mean.abs() < 1e-4, "mean {mean}");
            assert!((std / (5e-3 / 3f64.sqrt()) - 1.0).abs() < 0.03, "std {std}");
        }
    }

    #[test]
    fn normal_velocity_noise_has_the_gymnasium_scale() {
        let (qpos, qvel) = reset_noise(GymTask::HalfCheetah, 2000);
        assert!(qpos.iter().all(|v| v.abs() <= 0.1));
        let (mean, std) = mean_and_std(&qvel);
        assert!(mean.abs() < 4e-3, "mean {mean}");
        assert!((std / 0.1 - 1.0).abs() < 0.03, "std {std}");
        assert!(
            qvel.iter().any(|v| v.abs() > 0.25),
            "normal tails reach past 2.5 sigma"
        );
    }

    #[test]
    fn spec_matches_the_gymnasium_spaces() {
        let cases = [
            (GymTask::HalfCheetah, 17, 6, 0.05),
            (GymTask::Hopper, 11, 3, 0.008),
            (GymTask::Walker2d, 17, 6, 0.008),
            (GymTask::Ant, 105, 8, 0.05),
            (GymTask::Humanoid, 348, 17, 0.015),
            (GymTask::HumanoidStandup, 348, 17, 0.015),
            (GymTask::InvertedPendulum, 4, 1, 0.04),
            (GymTask::InvertedDoublePendulum, 9, 1, 0.05),
        ];
        for (task, obs, act, period) in cases {
            let spec = MujocoEnv::new(task, 0).unwrap().spec;
            assert_eq!(
                (spec.observation_size, spec.action_size),
                (obs, act),
                "{task:?}"
            );
            assert!(
                (spec.control_period - period).abs() < 1e-12,
                "{task:?} period {}",
                spec.control_period
            );
        }
        let pendulum = MujocoEnv::new(GymTask::InvertedPendulum, 0).unwrap().spec;
        assert_eq!(
            (pendulum.action_low, pendulum.action_high),
            (vec![-3.0], vec![3.0])
        );
    }
}
