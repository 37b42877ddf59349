//! The continuous four-room maze of DAC's pure-exploration experiment (paper section 6.1).
//!
//! A 100 x 100 plane with the agent starting at (0.5, 0.5). The action (dx, dy) is clipped to
//! [-1, 1]^2 and moves the agent along the straight segment to (x + dx, y + dy), stopping at the
//! first wall or boundary it would cross (no sliding along it). A vertical wall fills
//! 48 <= x < 53 and a horizontal one 48 <= y < 53, each broken by two doors at [15, 25) and
//! [75, 85) along it. A wall's faces count as free space: a blocked move ends exactly on the
//! face (so rounding never leaves the agent inside), and from there it can move away or along
//! it, never into it. No reward, no termination; episodes are cut at 1000 steps. Exploration is
//! measured by [`CellVisits`]: the distinct 1 x 1 cells the samples have visited.

use super::{
    EPISODE_STEP_LIMIT, Env, EnvError, EnvSnapshot, EnvSpec, Step, check_size, check_snapshot_task,
    reset_rng,
};
use rand_chacha::ChaCha8Rng;

pub const SIZE: f64 = 100.0;
pub const START: [f64; 2] = [0.5, 0.5];
const WALL: (f64, f64) = (48.0, 53.0);
const DOORS: [(f64, f64); 2] = [(15.0, 25.0), (75.0, 85.0)];

/// An axis-aligned box the agent may not enter.
#[derive(Debug, Clone, Copy)]
struct Block {
    min: [f64; 2],
    max: [f64; 2],
}

/// The wall pieces between the doors: three along each wall.
fn blocks() -> Vec<Block> {
    let gaps = [0.0, DOORS[0].0, DOORS[0].1, DOORS[1].0, DOORS[1].1, SIZE];
    let mut out = Vec::new();
    for span in gaps.chunks(2) {
        let along = (span[0], span[1]);
        out.push(Block {
            min: [WALL.0, along.0],
            max: [WALL.1, along.1],
        }); // vertical wall
        out.push(Block {
            min: [along.0, WALL.0],
            max: [along.1, WALL.1],
        }); // horizontal wall
    }
    out
}

/// Whether (x, y) lies inside a wall (faces excluded).
pub fn is_wall(x: f64, y: f64) -> bool {
    blocks()
        .iter()
        .any(|b| x > b.min[0] && x < b.max[0] && y > b.min[1] && y < b.max[1])
}

/// Where a segment first touches a box it goes into: the fraction of the way and the axis of the
/// face it meets. Touching or running along a face is not entering.
fn entry(from: [f64; 2], delta: [f64; 2], block: &Block) -> Option<(f64, usize)> {
    let (mut t_in, mut t_out, mut axis_in) = (f64::NEG_INFINITY, f64::INFINITY, 0);
    for axis in 0..2 {
        if delta[axis] == 0.0 {
            if from[axis] <= block.min[axis] || from[axis] >= block.max[axis] {
                return None;
            }
            continue;
        }
        let t_min = (block.min[axis] - from[axis]) / delta[axis];
        let t_max = (block.max[axis] - from[axis]) / delta[axis];
        let (near, far) = if t_min < t_max {
            (t_min, t_max)
        } else {
            (t_max, t_min)
        };
        if near > t_in {
            (t_in, axis_in) = (near, axis);
        }
        t_out = t_out.min(far);
    }
    // Entering from outside (or from its face) within this move, through the interior.
    ((0.0..1.0).contains(&t_in) && t_in < t_out).then_some((t_in, axis_in))
}

/// Moves `from` by `delta`, stopping on the face of the first wall or boundary crossed.
pub fn travel(from: [f64; 2], delta: [f64; 2]) -> [f64; 2] {
    let mut stop: Option<(f64, usize, f64)> = None; // (fraction, axis, face coordinate)
    let mut consider = |t: f64, axis: usize, face: f64| {
        if stop.is_none_or(|(best, _, _)| t < best) {
            stop = Some((t, axis, face));
        }
    };
    for block in blocks() {
        if let Some((t, axis)) = entry(from, delta, &block) {
            let face = if delta[axis] > 0.0 {
                block.min[axis]
            } else {
                block.max[axis]
            };
            consider(t, axis, face);
        }
    }
    for axis in 0..2 {
        let to = from[axis] + delta[axis];
        if to < 0.0 {
            consider(-from[axis] / delta[axis], axis, 0.0);
        } else if to > SIZE {
            consider((SIZE - from[axis]) / delta[axis], axis, SIZE);
        }
    }
    match stop {
        None => [from[0] + delta[0], from[1] + delta[1]],
        Some((t, axis, face)) => {
            let mut at = [from[0] + t * delta[0], from[1] + t * delta[1]];
            // Exactly on the face, so rounding cannot leave the agent inside the wall.
            at[axis] = face;
            at
        }
    }
}

pub struct FourRoomMaze {
    spec: EnvSpec,
    position: [f64; 2],
    elapsed_steps: u32,
    /// Unused by the maze (its start is fixed); kept so every task snapshots alike.
    rng: ChaCha8Rng,
}

impl FourRoomMaze {
    pub const ID: &'static str = "FourRoomMaze-v0";

    pub fn new(seed: u64) -> Self {
        let spec = EnvSpec {
            task: Self::ID.to_string(),
            observation_size: 2,
            action_size: 2,
            action_low: vec![-1.0; 2],
            action_high: vec![1.0; 2],
            // The maze has no physical time; one step is taken as one tick of a nominal 100 Hz.
            control_period: 0.01,
            episode_step_limit: EPISODE_STEP_LIMIT,
        };
        Self {
            spec,
            position: START,
            elapsed_steps: 0,
            rng: reset_rng(seed),
        }
    }
}

impl Env for FourRoomMaze {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    fn reset(&mut self, seed: Option<u64>) -> Vec<f64> {
        if let Some(seed) = seed {
            self.rng = reset_rng(seed);
        }
        self.position = START;
        self.elapsed_steps = 0;
        self.position.to_vec()
    }

    fn step(&mut self, action: &[f32]) -> Result<Step, EnvError> {
        check_size("action", &self.spec, 2, action.len())?;
        // NaN moves nowhere rather than poisoning the position.
        let delta = [0, 1].map(|i| {
            if action[i].is_nan() {
                0.0
            } else {
                f64::from(action[i].clamp(-1.0, 1.0))
            }
        });
        self.position = travel(self.position, delta);
        self.elapsed_steps += 1;
        Ok(Step {
            observation: self.position.to_vec(),
            reward: 0.0,
            terminated: false,
            truncated: self.elapsed_steps >= EPISODE_STEP_LIMIT,
        })
    }

    fn set_state(&mut self, qpos: &[f64], qvel: &[f64]) -> Result<Vec<f64>, EnvError> {
        check_size("qpos", &self.spec, 2, qpos.len())?;
        check_size("qvel", &self.spec, 0, qvel.len())?;
        self.position = [qpos[0], qpos[1]];
        Ok(self.position.to_vec())
    }

    fn snapshot(&self) -> EnvSnapshot {
        EnvSnapshot {
            task: self.spec.task.clone(),
            physics: self.position.to_vec(),
            elapsed_steps: self.elapsed_steps,
            rng: self.rng.clone(),
            withheld_reward: 0.0,
        }
    }

    fn restore(&mut self, snapshot: &EnvSnapshot) -> Result<(), EnvError> {
        check_snapshot_task(&self.spec, snapshot)?;
        check_size("physics state", &self.spec, 2, snapshot.physics.len())?;
        self.position = [snapshot.physics[0], snapshot.physics[1]];
        self.elapsed_steps = snapshot.elapsed_steps;
        self.rng = snapshot.rng.clone();
        Ok(())
    }

    fn elapsed_steps(&self) -> u32 {
        self.elapsed_steps
    }
}

/// The four rooms, in [`CellVisits::first_entries`]' order; the agent starts in the first.
pub const ROOMS: [&str; 4] = ["bottom-left", "bottom-right", "top-left", "top-right"];

/// The room holding (x, y) (an index into [`ROOMS`]), or None inside a doorway. A wall's face
/// belongs to the room it faces.
pub fn room(x: f64, y: f64) -> Option<usize> {
    let side = |v: f64| {
        if v <= WALL.0 {
            Some(0)
        } else if v >= WALL.1 {
            Some(1)
        } else {
            None
        }
    };
    Some(side(x)? + 2 * side(y)?)
}

/// The distinct 1 x 1 cells (floor(x), floor(y)) visited so far: the paper's exploration measure;
/// and the env step at which each room was first reached (how long the far room took).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CellVisits {
    visits: Vec<u64>,
    distinct: usize,
    first_entries: [Option<u64>; 4],
}

impl Default for CellVisits {
    fn default() -> Self {
        let cells = (SIZE as usize) * (SIZE as usize);
        Self {
            visits: vec![0; cells],
            distinct: 0,
            first_entries: [None; 4],
        }
    }
}

impl CellVisits {
    /// Counts a visit of the cell holding `(x, y)`, reached at env step `step`. Points on the far
    /// boundary (x or y = 100) belong to the last cell.
    pub fn record(&mut self, x: f64, y: f64, step: u64) {
        let side = SIZE as usize;
        let cell = |v: f64| (v.max(0.0).floor() as usize).min(side - 1);
        let visits = &mut self.visits[cell(y) * side + cell(x)];
        if *visits == 0 {
            self.distinct += 1;
        }
        *visits += 1;
        if let Some(room) = room(x, y) {
            self.first_entries[room].get_or_insert(step);
        }
    }

    pub fn distinct_cells(&self) -> usize {
        self.distinct
    }

    /// The env step at which each room of [`ROOMS`] was first reached, if it was.
    pub fn first_entries(&self) -> [Option<u64>; 4] {
        self.first_entries
    }

    /// Visits per cell, row-major with y as the row (for heatmaps).
    pub fn counts(&self) -> &[u64] {
        &self.visits
    }

    /// Adds another run's visits to these (a heatmap over several seeds); a room's first entry
    /// becomes the earliest of the two.
    pub fn add(&mut self, other: &CellVisits) {
        for (mine, &theirs) in self.visits.iter_mut().zip(&other.visits) {
            *mine += theirs;
        }
        self.distinct = self.visits.iter().filter(|&&n| n > 0).count();
        for (mine, theirs) in self.first_entries.iter_mut().zip(other.first_entries) {
            *mine = [*mine, theirs].into_iter().flatten().min();
        }
    }
}
