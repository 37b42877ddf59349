//! `dac bench ...`: commands that print speed figures next to a reference measured in the same run.

pub mod env;
pub mod flops;
pub mod learner;
pub mod pauses;
pub mod python_helper;
pub mod record;
pub mod robot;
pub mod ros_loop;
pub mod rustdds_floor;
pub mod scaling;
pub mod soak;
pub mod timing;
pub mod train;
