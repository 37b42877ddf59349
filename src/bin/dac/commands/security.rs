//! `dac security`: keystores and enclaves for the nodes' DDS Security.

use crate::cli::{EnclaveArgs, KeystoreArgs, SecurityCommand};
use anyhow::Result;

pub fn run(command: SecurityCommand) -> Result<()> {
    match command {
        SecurityCommand::CreateKeystore(args) => create_keystore(args),
        SecurityCommand::CreateEnclave(args) => create_enclave(args),
    }
}

/// `dac security create-keystore`.
fn create_keystore(args: KeystoreArgs) -> Result<()> {
    dac::ros::keystore::create_keystore(&args.keystore, args.governance)?;
    println!("keystore {}", args.keystore.display());
    Ok(())
}

/// `dac security create-enclave`.
fn create_enclave(args: EnclaveArgs) -> Result<()> {
    let EnclaveArgs {
        keystore,
        name,
        grant,
    } = args;
    let grant = match grant.is_empty() {
        true => dac::ros::keystore::DEFAULT_GRANT.map(String::from).to_vec(),
        false => grant,
    };
    let dir = dac::ros::keystore::create_enclave(&keystore, &name, &grant)?;
    println!("enclave {name}: {}", dir.display());
    Ok(())
}
