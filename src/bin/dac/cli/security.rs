//! `dac security ...`'s arguments.

use clap::Subcommand;
use std::path::PathBuf;

#[derive(Subcommand)]
pub enum SecurityCommand {
    /// A new keystore: its certificate authority (EC P-256) and the signed governance.
    CreateKeystore(KeystoreArgs),
    /// An enclave: its identity certificate and key, and its permissions, signed by the
    /// keystore's authority. Give a node the enclave with `--ros-args --enclave NAME`.
    CreateEnclave(EnclaveArgs),
}

/// `dac security create-keystore`.
#[derive(clap::Args)]
pub struct KeystoreArgs {
    /// The keystore's folder (made if missing).
    pub keystore: PathBuf,
    /// dac: whole RTPS messages encrypted (topic announcements hidden too); sros2: sros2's
    /// default (messages signed, each payload and submessage encrypted).
    #[arg(long, value_enum, default_value_t = dac::ros::keystore::Governance::Dac)]
    pub governance: dac::ros::keystore::Governance,
}

/// `dac security create-enclave`.
#[derive(clap::Args)]
pub struct EnclaveArgs {
    pub keystore: PathBuf,
    /// The enclave's name, e.g. /dac/learner.
    pub name: String,
    /// A topic it may publish and subscribe, as a DDS name (`rt/dac/observation`; `*` is a
    /// wildcard), once per topic. Default: every ROS topic and service.
    #[arg(long = "grant")]
    pub grant: Vec<String>,
}
