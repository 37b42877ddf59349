//! Any MuJoCo model as a task: a model file with a [`TaskFile`], stepped the way the Gymnasium
//! tasks are (write ctrl unclipped, `frame_skip` mj_step calls; reset to qpos0 or a keyframe plus
//! noise, then mj_forward). Every name the task file uses is looked up in the model once, when the
//! env is built; a name the model lacks is an error that lists what the model has.
//!
//! MJCF models load as they are. URDF files load through MuJoCo's own URDF import, which makes
//! bodies, joints and geoms but no actuators (URDF transmissions are ignored), so a URDF model
//! cannot be a task by itself: compile it to MJCF and add an `<actuator>` section.

use super::numpy_sum::sum_of_squares;
use super::physics::{Physics, ResetNoise};
use super::task_file::{RewardTerm, TaskFile, TerminationTerm};
use super::{Actuator, Env, EnvError, EnvSnapshot, EnvSpec, JointReadings, Step, check_size};
use mujoco_rs::prelude::*;
use std::ops::Range;
use std::path::{Path, PathBuf};

/// A task file resolved against its model: what [`ModelEnv`]s of it are made from.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelTask {
    pub file: TaskFile,
    pub task_file: PathBuf,
    pub model_path: PathBuf,
}

impl ModelTask {
    /// Reads the task file and checks it against its model (`model` overrides the file's own).
    pub fn load(task_file: &Path, model: Option<&Path>) -> Result<Self, EnvError> {
        let file = TaskFile::read(task_file)?;
        let model_path = file.model_path(task_file, model).map_err(EnvError::Model)?;
        let task = Self {
            file,
            task_file: task_file.to_path_buf(),
            model_path,
        };
        task.make(0)?;
        Ok(task)
    }

    pub fn make(&self, seed: u64) -> Result<ModelEnv, EnvError> {
        ModelEnv::new(self, seed)
    }
}

/// What the task file names, as indices into this model's arrays.
struct Plan {
    qpos: Vec<Range<usize>>,
    qvel: Vec<Range<usize>>,
    sensors: Vec<Range<usize>>,
    actuators: Vec<usize>,
    keyframe: Option<usize>,
    noise: ResetNoise,
    frame_skip: u32,
    rewards: Vec<Reward>,
    terminations: Vec<Termination>,
    /// (body, axis) of each velocity term, whose position is carried from step to step.
    tracked: Vec<(usize, usize)>,
}

enum Reward {
    Alive(f64),
    /// Index into the tracked positions.
    Velocity(usize, f64),
    Distance(usize, usize, f64),
    Control(f64),
}

enum Termination {
    /// qpos address, min, max.
    JointRange(usize, f64, f64),
    /// body, min, max of its z.
    Height(usize, f64, f64),
}

pub struct ModelEnv {
    plan: Plan,
    spec: EnvSpec,
    physics: Physics,
    /// The tracked bodies' positions where the next step's velocities are measured from.
    tracked: Vec<f64>,
    observation: Vec<f64>,
}

impl ModelEnv {
    fn new(task: &ModelTask, seed: u64) -> Result<Self, EnvError> {
        let model = MjModel::from_xml(&task.model_path).map_err(|e| {
            EnvError::Model(format!(
                "cannot load model {}: {e}",
                task.model_path.display()
            ))
        })?;
        let plan = Plan::new(&task.file, &model).map_err(|e| {
            EnvError::Model(format!(
                "task file {} against model {}: {e}",
                task.task_file.display(),
                task.model_path.display()
            ))
        })?;
        let ranges = model.actuator_ctrlrange();
        let (action_low, action_high) = plan
            .actuators
            .iter()
            .map(|&a| (ranges[a][0] as f32, ranges[a][1] as f32))
            .unzip();
        let control_period = model.ffi().opt.timestep * f64::from(plan.frame_skip);
        let spec = EnvSpec {
            task: task.file.name.clone(),
            observation_size: 0,
            action_size: plan.actuators.len(),
            action_low,
            action_high,
            control_period,
            episode_step_limit: task.file.episode_steps,
        };
        let mut env = Self {
            plan,
            spec,
            physics: Physics::new(model, seed),
            tracked: Vec::new(),
            observation: Vec::new(),
        };
        env.forward_and_observe();
        env.spec.observation_size = env.observation.len();
        Ok(env)
    }

    fn observe(&mut self) {
        let data = &self.physics.data;
        let (qpos, qvel, sensors) = (data.qpos(), data.qvel(), data.sensordata());
        self.observation.clear();
        for range in &self.plan.qpos {
            self.observation.extend_from_slice(&qpos[range.clone()]);
        }
        for range in &self.plan.qvel {
            self.observation.extend_from_slice(&qvel[range.clone()]);
        }
        for range in &self.plan.sensors {
            self.observation.extend_from_slice(&sensors[range.clone()]);
        }
    }

    fn tracked_positions(&self) -> Vec<f64> {
        let xpos = self.physics.data.xpos();
        self.plan
            .tracked
            .iter()
            .map(|&(body, axis)| xpos[body][axis])
            .collect()
    }

    fn forward_and_observe(&mut self) -> Vec<f64> {
        self.physics.data.forward();
        self.tracked = self.tracked_positions();
        self.observe();
        self.observation.clone()
    }

    fn terminated(&self) -> bool {
        let data = &self.physics.data;
        let finite = self.observation.iter().all(|v| v.is_finite())
            && data.qpos().iter().all(|v| v.is_finite());
        let (qpos, xpos) = (data.qpos(), data.xpos());
        !finite
            || self.plan.terminations.iter().any(|term| match *term {
                Termination::JointRange(adr, min, max) => qpos[adr] < min || qpos[adr] > max,
                Termination::Height(body, min, max) => xpos[body][2] < min || xpos[body][2] > max,
            })
    }

    fn reward(&self, action: &[f32], terminated: bool, after: &[f64]) -> f64 {
        let dt = self.spec.control_period;
        let sites = self.physics.data.site_xpos();
        self.plan.rewards.iter().fold(0.0, |sum, term| {
            sum + match *term {
                Reward::Alive(w) if !terminated => w,
                Reward::Alive(_) => 0.0,
                Reward::Velocity(i, w) => w * ((after[i] - self.tracked[i]) / dt),
                Reward::Distance(a, b, w) => {
                    let d2: f64 = (0..3).map(|k| (sites[a][k] - sites[b][k]).powi(2)).sum();
                    w * d2.sqrt()
                }
                // float32, as `weight * np.sum(np.square(action))` is on a float32 action.
                Reward::Control(w) => f64::from(w as f32 * sum_of_squares(action)),
            }
        })
    }
}

impl Env for ModelEnv {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    fn reset(&mut self, seed: Option<u64>) -> Vec<f64> {
        self.physics
            .reset(seed, self.plan.keyframe, self.plan.noise);
        self.forward_and_observe()
    }

    fn step(&mut self, action: &[f32]) -> Result<Step, EnvError> {
        self.physics.check_reset()?;
        check_size("action", &self.spec, self.spec.action_size, action.len())?;
        if !action.iter().all(|a| a.is_finite()) {
            return Err(EnvError::NotFinite("action"));
        }
        let data = &mut self.physics.data;
        let ctrl = data.ctrl_mut();
        for (&actuator, &a) in self.plan.actuators.iter().zip(action) {
            ctrl[actuator] = f64::from(a);
        }
        for _ in 0..self.plan.frame_skip {
            data.step();
        }
        self.observe();
        let terminated = self.terminated();
        let after = self.tracked_positions();
        let reward = self.reward(action, terminated, &after);
        self.tracked = after;
        let elapsed = self.physics.count_step();
        Ok(Step {
            observation: self.observation.clone(),
            reward,
            terminated,
            truncated: elapsed >= self.spec.episode_step_limit,
        })
    }

    fn set_state(&mut self, qpos: &[f64], qvel: &[f64]) -> Result<Vec<f64>, EnvError> {
        self.physics.set_state(&self.spec, qpos, qvel)?;
        Ok(self.forward_and_observe())
    }

    fn snapshot(&self) -> EnvSnapshot {
        // The velocity terms' positions: read one substep old, mj_forward would not give them.
        self.physics.snapshot(&self.spec, &self.tracked)
    }

    fn restore(&mut self, snapshot: &EnvSnapshot) -> Result<(), EnvError> {
        let carried = self.plan.tracked.len();
        self.tracked = self
            .physics
            .restore(&self.spec, snapshot, carried)?
            .to_vec();
        Ok(())
    }

    fn elapsed_steps(&self) -> u32 {
        self.physics.elapsed_steps()
    }

    fn joints(&self) -> Option<JointReadings> {
        Some(self.physics.joints())
    }

    fn actuators(&self) -> Vec<Actuator> {
        self.physics.actuators(self.plan.actuators.iter().copied())
    }
}

/// A kind of named thing in a model, for lookups and for listing what the model has.
#[derive(Clone, Copy)]
struct Kind {
    object: MjtObjBase,
    what: &'static str,
    count: fn(&MjModel) -> usize,
}

const JOINT: Kind = Kind {
    object: MjtObjBase::mjOBJ_JOINT,
    what: "joint",
    count: |m| m.ffi().njnt as usize,
};
const BODY: Kind = Kind {
    object: MjtObjBase::mjOBJ_BODY,
    what: "body",
    count: |m| m.ffi().nbody as usize,
};
const SITE: Kind = Kind {
    object: MjtObjBase::mjOBJ_SITE,
    what: "site",
    count: |m| m.ffi().nsite as usize,
};
const SENSOR: Kind = Kind {
    object: MjtObjBase::mjOBJ_SENSOR,
    what: "sensor",
    count: |m| m.ffi().nsensor as usize,
};
const ACTUATOR: Kind = Kind {
    object: MjtObjBase::mjOBJ_ACTUATOR,
    what: "actuator",
    count: |m| m.ffi().nu as usize,
};
const KEYFRAME: Kind = Kind {
    object: MjtObjBase::mjOBJ_KEY,
    what: "keyframe",
    count: |m| m.ffi().nkey as usize,
};

/// The names of every `kind` in the model, in id order (unnamed ones left out).
fn names(model: &MjModel, kind: Kind) -> Vec<String> {
    (0..(kind.count)(model))
        .filter_map(|id| model.id_to_name(kind.object, id))
        .filter(|n| !n.is_empty())
        .map(str::to_string)
        .collect()
}

/// The id of `name`, or an error that lists what the model has.
fn lookup(model: &MjModel, kind: Kind, name: &str, field: &str) -> Result<usize, String> {
    if !name.contains('\0')
        && let Some(id) = model.name_to_id(kind.object, name)
    {
        return Ok(id);
    }
    let have = names(model, kind);
    Err(format!(
        "{field}: the model has no {} '{name}'; its {}s: {}",
        kind.what,
        kind.what,
        if have.is_empty() {
            "none".to_string()
        } else {
            have.join(", ")
        }
    ))
}

/// (qpos values, dofs) of a joint type.
fn joint_size(joint_type: MjtJoint) -> (usize, usize) {
    match joint_type {
        MjtJoint::mjJNT_FREE => (7, 6),
        MjtJoint::mjJNT_BALL => (4, 3),
        _ => (1, 1),
    }
}

impl Plan {
    fn new(file: &TaskFile, model: &MjModel) -> Result<Self, String> {
        let joint = |name: &String, field: &str| lookup(model, JOINT, name, field);
        let qpos_range = |id: usize| {
            let start = model.jnt_qposadr()[id] as usize;
            start..start + joint_size(model.jnt_type()[id]).0
        };
        let qvel_range = |id: usize| {
            let start = model.jnt_dofadr()[id] as usize;
            start..start + joint_size(model.jnt_type()[id]).1
        };
        let observation = &file.observation;
        let qpos = observation
            .joint_positions
            .iter()
            .map(|j| joint(j, "observation.joint_positions").map(qpos_range))
            .collect::<Result<_, _>>()?;
        let qvel = observation
            .joint_velocities
            .iter()
            .map(|j| joint(j, "observation.joint_velocities").map(qvel_range))
            .collect::<Result<_, _>>()?;
        let sensors = observation
            .sensors
            .iter()
            .map(|s| {
                lookup(model, SENSOR, s, "observation.sensors").map(|id| {
                    let start = model.sensor_adr()[id] as usize;
                    start..start + model.sensor_dim()[id] as usize
                })
            })
            .collect::<Result<_, _>>()?;
        let actuators = Self::actuators(file, model)?;
        let keyframe = file
            .keyframe
            .as_ref()
            .map(|k| lookup(model, KEYFRAME, k, "keyframe"))
            .transpose()?;
        let mut tracked = Vec::new();
        let mut rewards = Vec::new();
        for term in &file.reward {
            rewards.push(match term {
                RewardTerm::Alive { weight } => Reward::Alive(*weight),
                RewardTerm::Velocity { body, axis, weight } => {
                    tracked.push((lookup(model, BODY, body, "reward.velocity")?, axis.index()));
                    Reward::Velocity(tracked.len() - 1, *weight)
                }
                RewardTerm::Distance { sites, weight } => Reward::Distance(
                    lookup(model, SITE, &sites[0], "reward.distance")?,
                    lookup(model, SITE, &sites[1], "reward.distance")?,
                    *weight,
                ),
                RewardTerm::Control { weight } => Reward::Control(*weight),
            });
        }
        let terminations = file
            .termination
            .iter()
            .map(|term| match term {
                TerminationTerm::JointRange { joint: j, min, max } => {
                    let id = joint(j, "termination.joint_range")?;
                    if joint_size(model.jnt_type()[id]).0 != 1 {
                        return Err(format!(
                            "termination.joint_range: joint '{j}' is a free or ball joint; a range needs a hinge or slide joint"
                        ));
                    }
                    Ok(Termination::JointRange(
                        model.jnt_qposadr()[id] as usize,
                        *min,
                        *max,
                    ))
                }
                TerminationTerm::Height { body, min, max } => Ok(Termination::Height(
                    lookup(model, BODY, body, "termination.height")?,
                    *min,
                    *max,
                )),
            })
            .collect::<Result<_, String>>()?;
        let noise = file.reset_noise;
        Ok(Self {
            qpos,
            qvel,
            sensors,
            actuators,
            keyframe,
            noise: ResetNoise {
                qpos: noise.qpos,
                qvel: noise.qvel,
                qvel_normal: noise.qvel_normal,
            },
            frame_skip: file.frame_skip,
            rewards,
            terminations,
            tracked,
        })
    }

    /// The actuators the action drives: those named, else all; each needs a ctrlrange (the
    /// action's bounds).
    fn actuators(file: &TaskFile, model: &MjModel) -> Result<Vec<usize>, String> {
        let ids: Vec<usize> = if file.actuators.is_empty() {
            (0..model.ffi().nu as usize).collect()
        } else {
            file.actuators
                .iter()
                .map(|a| lookup(model, ACTUATOR, a, "actuators"))
                .collect::<Result<_, _>>()?
        };
        if ids.is_empty() {
            return Err(
                "the model has no actuators, so no action can drive it (MuJoCo's URDF import makes none: compile the URDF to MJCF and add an <actuator> section)"
                    .into(),
            );
        }
        for &id in &ids {
            let [lo, hi] = model.actuator_ctrlrange()[id];
            if !model.actuator_ctrllimited()[id] || lo >= hi || lo.is_nan() || hi.is_nan() {
                let name = model.id_to_name(ACTUATOR.object, id).unwrap_or("(unnamed)");
                return Err(format!(
                    "actuator '{name}' has no ctrlrange: the action's bounds come from it (add ctrlrange=\"LOW HIGH\")"
                ));
            }
        }
        Ok(ids)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::env::{make, task_file::TaskFileError};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Gymnasium's InvertedPendulum-v5 written as a task file on its own model.
    const INVERTED_PENDULUM: &str = r#"
name = "InvertedPendulumFromFile-v0"
frame_skip = 2
reset_noise = { qpos = 0.01, qvel = 0.01 }
[observation]
joint_positions = ["slider", "hinge"]
joint_velocities = ["slider", "hinge"]
[[reward]]
term = "alive"
[[termination]]
term = "joint_range"
joint = "hinge"
min = -0.2
max = 0.2
"#;

    fn gymnasium_model(name: &str) -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join(".deps/assets")
            .join(name)
    }

    /// A task file in a scratch folder (kept alive by the returned guard).
    fn task_file(text: &str) -> (tempfile::TempDir, PathBuf) {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("task.toml");
        std::fs::write(&path, text).unwrap();
        (dir, path)
    }

    fn pendulum_task(text: &str) -> Result<ModelTask, EnvError> {
        let (_dir, path) = task_file(text);
        ModelTask::load(&path, Some(&gymnasium_model("inverted_pendulum.xml")))
    }

    #[test]
    fn inverted_pendulum_as_a_task_file_equals_the_builtin_bit_for_bit() {
        let task = pendulum_task(INVERTED_PENDULUM).unwrap();
        let mut from_file = task.make(7).unwrap();
        let mut builtin = make("InvertedPendulum-v5", 7).unwrap();
        assert_eq!(
            EnvSpec {
                task: "InvertedPendulum-v5".into(),
                ..from_file.spec().clone()
            },
            *builtin.spec()
        );
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let (mut steps, mut terminations) = (0, 0);
        for _ in 0..20 {
            assert_eq!(from_file.reset(None), builtin.reset(None));
            loop {
                let action = [rng.random_range(-3.0f32..3.0)];
                let (a, b) = (
                    from_file.step(&action).unwrap(),
                    builtin.step(&action).unwrap(),
                );
                assert_eq!(a, b, "step {steps}");
                steps += 1;
                if a.terminated || a.truncated {
                    terminations += u32::from(a.terminated);
                    break;
                }
            }
        }
        // Random actions topple the pole within tens of steps: the termination term was hit.
        assert_eq!(terminations, 20);
        assert!(steps > 100, "{steps}");
    }

    #[test]
    fn a_snapshot_restores_the_task_exactly() {
        let text = format!(
            "{INVERTED_PENDULUM}[[reward]]\nterm = \"velocity\"\nbody = \"cart\"\naxis = \"x\"\n\
             [[reward]]\nterm = \"control\"\nweight = -0.1\n"
        );
        let task = pendulum_task(&text).unwrap();
        let mut env = task.make(3).unwrap();
        env.reset(None);
        for _ in 0..5 {
            env.step(&[0.7]).unwrap();
        }
        let snapshot = env.snapshot();
        let ahead: Vec<Step> = (0..5).map(|_| env.step(&[-0.4]).unwrap()).collect();
        let mut other = task.make(99).unwrap();
        other.reset(None);
        other.restore(&snapshot).unwrap();
        let again: Vec<Step> = (0..5).map(|_| other.step(&[-0.4]).unwrap()).collect();
        assert_eq!(ahead, again);
        // The cart moves, so the velocity term is not zero, and the control cost is in.
        assert!(
            ahead
                .iter()
                .all(|s| s.reward != 1.0 && s.reward.is_finite())
        );
    }

    #[test]
    fn the_reward_terms_compute_what_they_say() {
        let text = r#"
name = "Terms-v0"
[observation]
joint_positions = ["slider"]
[[reward]]
term = "control"
weight = -0.5
[[reward]]
term = "distance"
sites = ["tip", "tip"]
weight = 3.0
"#;
        let task = pendulum_task(text);
        // inverted_pendulum.xml has no site: the error lists the model's (none).
        let err = task.unwrap_err().to_string();
        assert!(err.contains("no site 'tip'; its sites: none"), "{err}");
        let text = text.replace(
            "\n[[reward]]\nterm = \"distance\"\nsites = [\"tip\", \"tip\"]\nweight = 3.0\n",
            "",
        );
        let mut env = pendulum_task(&text).unwrap().make(0).unwrap();
        env.reset(None);
        let step = env.step(&[2.0]).unwrap();
        assert_eq!(step.reward, -0.5 * 4.0);
        assert!(!step.terminated, "no termination term, finite state");
    }

    #[test]
    fn names_the_model_lacks_are_errors_that_list_what_it_has() {
        let cases = [
            (
                "[\"slider\", \"hinge\"]\njoint_velocities",
                "[\"slider\", \"elbow\"]\njoint_velocities",
                "observation.joint_positions: the model has no joint 'elbow'; its joints: slider, hinge",
            ),
            (
                "joint = \"hinge\"",
                "joint = \"knee\"",
                "termination.joint_range: the model has no joint 'knee'",
            ),
        ];
        for (from, to, expected) in cases {
            let text = INVERTED_PENDULUM.replacen(from, to, 1);
            let err = pendulum_task(&text).unwrap_err().to_string();
            assert!(err.contains(expected), "{expected}: {err}");
        }
        let err = pendulum_task(&format!("actuators = [\"motor\"]\n{INVERTED_PENDULUM}"))
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("no actuator 'motor'; its actuators: slide"),
            "{err}"
        );
        let err = pendulum_task(&format!("keyframe = \"home\"\n{INVERTED_PENDULUM}"))
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("no keyframe 'home'; its keyframes: none"),
            "{err}"
        );
    }

    #[test]
    fn actuators_are_told_apart_as_command_interfaces_and_joints_are_read_by_name() {
        use crate::env::CommandInterface::*;
        let dir = tempfile::tempdir().unwrap();
        let model = dir.path().join("arm.xml");
        std::fs::write(
            &model,
            r#"<mujoco><worldbody><body><joint name="a" type="hinge"/><geom size="0.1" mass="1"/>
               <body pos="0 0 1"><joint name="b" type="slide"/><geom size="0.1" mass="1"/>
               <body pos="0 0 1"><joint type="hinge"/><geom size="0.1" mass="1"/>
               </body></body></body></worldbody>
               <actuator><motor name="m" joint="a" ctrlrange="-1 1"/>
               <position name="p" joint="b" kp="10" ctrlrange="-1 1"/>
               <velocity name="v" joint="a" kv="3" ctrlrange="-1 1"/>
               <general name="g" joint="b" dyntype="filter" ctrlrange="-1 1"/></actuator></mujoco>"#,
        )
        .unwrap();
        let text = "name = \"Arm-v0\"\n[observation]\njoint_positions = [\"a\", \"b\"]\n";
        let task_path = dir.path().join("task.toml");
        std::fs::write(&task_path, text).unwrap();
        let mut env = ModelTask::load(&task_path, Some(&model))
            .unwrap()
            .make(0)
            .unwrap();
        let kinds: Vec<_> = env
            .actuators()
            .iter()
            .map(|a| (a.name.clone(), a.interface))
            .collect();
        assert_eq!(
            kinds,
            [
                ("m".into(), Some(Effort)),
                ("p".into(), Some(Position)),
                ("v".into(), Some(Velocity)),
                ("g".into(), None)
            ]
        );
        env.reset(None);
        env.step(&[1.0, 0.5, 0.0, 0.0]).unwrap();
        let joints = env.joints().unwrap();
        assert_eq!(joints.names, ["a", "b", "joint_2"]);
        let obs = env.step(&[1.0, 0.5, 0.0, 0.0]).unwrap().observation;
        let joints = env.joints().unwrap();
        assert_eq!(
            joints.position[..2],
            obs[..],
            "the same qpos the observation reads"
        );
        assert!(
            joints.effort[0] != 0.0 && joints.effort[2] == 0.0,
            "{joints:?}"
        );
    }

    #[test]
    fn bad_models_and_task_files_are_errors_not_panics() {
        let (dir, path) = task_file(INVERTED_PENDULUM);
        let broken = dir.path().join("broken.xml");
        std::fs::write(&broken, "<mujoco><worldbody><body></mujoco>").unwrap();
        let err = ModelTask::load(&path, Some(&broken))
            .unwrap_err()
            .to_string();
        assert!(err.contains("cannot load model"), "{err}");
        let err = ModelTask::load(&path, Some(&dir.path().join("missing.xml")))
            .unwrap_err()
            .to_string();
        assert!(err.contains("cannot load model"), "{err}");
        let err = ModelTask::load(&path, None).unwrap_err().to_string();
        assert!(err.contains("names no model"), "{err}");
        assert!(matches!(
            ModelTask::load(&dir.path().join("none.toml"), None),
            Err(EnvError::TaskFile(TaskFileError::Read { .. }))
        ));
        // No ctrlrange: the action would have no bounds.
        let unbounded = dir.path().join("unbounded.xml");
        std::fs::write(
            &unbounded,
            r#"<mujoco><worldbody><body><joint name="slider" type="slide"/><joint name="hinge"/>
               <geom size="0.1"/></body></worldbody>
               <actuator><motor name="push" joint="slider"/></actuator></mujoco>"#,
        )
        .unwrap();
        let err = ModelTask::load(&path, Some(&unbounded))
            .unwrap_err()
            .to_string();
        assert!(err.contains("actuator 'push' has no ctrlrange"), "{err}");
        // A non-finite action never reaches ctrl.
        let mut env = pendulum_task(INVERTED_PENDULUM).unwrap().make(0).unwrap();
        env.reset(None);
        assert!(matches!(
            env.step(&[f32::NAN]),
            Err(EnvError::NotFinite("action"))
        ));
        assert!(matches!(
            env.step(&[1.0, 2.0]),
            Err(EnvError::WrongSize { .. })
        ));
    }
}
