//! The integration tests, one module a subject, in one test binary (one link of the whole tree
//! instead of one per file; the modules' tests run at once, each DDS test in a domain of its
//! own). tests/learning.rs, the long one, is a binary of its own so that it can run beside these.

mod architecture;
mod cli;
mod common;
mod env_state;
mod env_variants;
mod experiment;
mod maze;
mod record;
mod ros_args;
mod ros_full_disk;
mod ros_hosts;
mod ros_lockstep;
mod ros_malformed;
mod ros_many_envs;
mod ros_modes;
mod ros_recording;
mod ros_robot;
mod ros_security;
mod trainer;
