//! Per-env state keyed by the `env_id` that messages from the network carry, bounded: past
//! [`MAX_ENVS`] envs the one heard from least recently is forgotten, so that messages with ever
//! new env ids cannot grow a node's memory without bound.

use std::collections::HashMap;

/// The most envs a node keeps state for.
pub const MAX_ENVS: usize = 256;

#[derive(Debug)]
pub struct EnvMap<V> {
    /// Each env's value, with the clock when it was last heard from.
    entries: HashMap<u32, (u64, V)>,
    /// Entries touched so far.
    clock: u64,
}

impl<V> Default for EnvMap<V> {
    fn default() -> Self {
        Self {
            entries: HashMap::new(),
            clock: 0,
        }
    }
}

impl<V> EnvMap<V> {
    /// The value of `env_id`, made by `make` if new, marked as heard from now; with the value
    /// forgotten to make room for it.
    pub fn touch(&mut self, env_id: u32, make: impl FnOnce() -> V) -> (&mut V, Option<V>) {
        let forgotten = self.make_room(env_id);
        self.clock += 1;
        let entry = self.entries.entry(env_id).or_insert_with(|| (0, make()));
        entry.0 = self.clock;
        (&mut entry.1, forgotten)
    }

    /// Sets the value of `env_id` (heard from now); the value forgotten to make room, if any.
    pub fn insert(&mut self, env_id: u32, value: V) -> Option<V> {
        let forgotten = self.make_room(env_id);
        self.clock += 1;
        self.entries.insert(env_id, (self.clock, value));
        forgotten
    }

    /// Forgets the env heard from least recently if `env_id` is new and the map is full.
    fn make_room(&mut self, env_id: u32) -> Option<V> {
        if self.entries.len() < MAX_ENVS || self.entries.contains_key(&env_id) {
            return None;
        }
        let (&oldest, _) = self.entries.iter().min_by_key(|(_, (heard, _))| *heard)?;
        self.entries.remove(&oldest).map(|(_, v)| v)
    }

    pub fn get(&self, env_id: u32) -> Option<&V> {
        self.entries.get(&env_id).map(|(_, v)| v)
    }

    pub fn get_mut(&mut self, env_id: u32) -> Option<&mut V> {
        self.entries.get_mut(&env_id).map(|(_, v)| v)
    }

    pub fn len(&self) -> usize {
        self.entries.len()
    }

    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn past_max_envs_the_least_recently_heard_env_is_forgotten() {
        let mut map = EnvMap::default();
        assert!(map.insert(7, "seven").is_none());
        let mut forgotten = 0;
        for env_id in 1000..1000 + 10 * MAX_ENVS as u32 {
            forgotten += usize::from(map.insert(env_id, "new").is_some());
            if env_id % 64 == 0 {
                // Env 7 stays in touch: it is never the one forgotten.
                map.touch(7, || "again");
            }
        }
        assert_eq!(map.len(), MAX_ENVS);
        assert_eq!(map.get(7), Some(&"seven"));
        assert_eq!(forgotten, 10 * MAX_ENVS + 1 - MAX_ENVS);
        // The newest are kept, the oldest newcomers gone.
        assert!(map.get(1000 + 10 * MAX_ENVS as u32 - 1).is_some());
        assert!(map.get(1000).is_none());
    }

    #[test]
    fn insert_replaces_and_touch_keeps_a_known_value() {
        let mut map = EnvMap::default();
        map.insert(1, 10);
        map.insert(1, 11);
        assert_eq!(*map.touch(1, || 0).0, 11);
        assert_eq!(*map.touch(2, || 20).0, 20);
        assert_eq!(map.len(), 2);
    }
}
