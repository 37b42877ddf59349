//! DDS Security as SROS2 users set it up, resolved by rcl's rules (rcl's security.c, and
//! rmw_dds_common's list of files):
//! - `ROS_SECURITY_ENABLE` must be exactly `true`, or the node runs without security;
//! - `ROS_SECURITY_STRATEGY=Enforce` (exactly) refuses to start a node whose security files
//!   cannot be found; anything else (Permissive, the default) runs it without security instead;
//! - the enclave is `--ros-args --enclave NAME` (`/` when not given), replaced by
//!   `ROS_SECURITY_ENCLAVE_OVERRIDE` when that is set; its folder is
//!   `$ROS_SECURITY_KEYSTORE/enclaves/NAME`, holding [`FILES`].
//!
//! Files that are found but not valid (a certificate of another CA, a permissions document not
//! signed by the permissions CA, a grant for another subject) stop the node in either mode:
//! RustDDS refuses to create its participant.

use anyhow::{Result, bail};
use std::path::{Path, PathBuf};

/// What an enclave folder must hold: identity CA, certificate and private key, permissions CA,
/// signed governance and signed permissions (the names rmw_dds_common looks for).
pub const FILES: [&str; 6] = [
    "identity_ca.cert.pem",
    "cert.pem",
    "key.pem",
    "permissions_ca.cert.pem",
    "governance.p7s",
    "permissions.p7s",
];

/// The security a node's participant gets.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Security {
    Off,
    /// Authenticated, access-controlled and (as the governance says) encrypted with the files
    /// of this enclave folder.
    Enclave(PathBuf),
}

impl Security {
    /// From the environment, for a node given `enclave` on its command line.
    pub fn from_env(enclave: Option<&str>) -> Result<Self> {
        Self::from_vars(enclave, |name| std::env::var(name).unwrap_or_default())
    }

    /// As `from_env`, with the variables from `var` (unset reads as empty).
    pub fn from_vars(enclave: Option<&str>, var: impl Fn(&str) -> String) -> Result<Self> {
        let name = enclave.unwrap_or("/");
        validate_enclave_name(name)?;
        if var("ROS_SECURITY_ENABLE") != "true" {
            return Ok(Self::Off);
        }
        let enforce = var("ROS_SECURITY_STRATEGY") == "Enforce";
        let refuse_or_run_unsecured = |why: String| {
            if enforce {
                bail!("{why}; ROS_SECURITY_STRATEGY is Enforce, so the node does not start")
            }
            log::warn!("{why}; running without security (ROS_SECURITY_STRATEGY is not Enforce)");
            Ok(Self::Off)
        };
        let keystore = var("ROS_SECURITY_KEYSTORE");
        if keystore.is_empty() {
            return refuse_or_run_unsecured(
                "ROS_SECURITY_ENABLE is true but ROS_SECURITY_KEYSTORE is not set".into(),
            );
        }
        let overridden = var("ROS_SECURITY_ENCLAVE_OVERRIDE");
        let name = if overridden.is_empty() {
            name
        } else {
            overridden.as_str()
        };
        let dir = enclave_dir(Path::new(&keystore), name);
        if !dir.is_dir() {
            return refuse_or_run_unsecured(format!(
                "no enclave '{name}': directory '{}' does not exist",
                dir.display()
            ));
        }
        let missing: Vec<&str> = FILES
            .into_iter()
            .filter(|file| !dir.join(file).is_file())
            .collect();
        if !missing.is_empty() {
            return refuse_or_run_unsecured(format!(
                "enclave '{}' lacks security files: {}",
                dir.display(),
                missing.join(", ")
            ));
        }
        if !cfg!(feature = "security") {
            return refuse_or_run_unsecured(
                "this dac was built without the `security` feature".into(),
            );
        }
        Ok(Self::Enclave(dir))
    }
}

/// The folder of enclave `name` in `keystore`: `enclaves/` and the name without its leading `/`.
pub fn enclave_dir(keystore: &Path, name: &str) -> PathBuf {
    keystore.join("enclaves").join(name.trim_start_matches('/'))
}

/// rcl_validate_enclave_name's rules: absolute, `/`-separated tokens of letters, digits and
/// underscores that do not start with a digit, no empty token, no trailing `/` (but `/` itself).
pub fn validate_enclave_name(name: &str) -> Result<()> {
    let why = if !name.starts_with('/') {
        Some("it must be absolute (start with '/')")
    } else if name == "/" {
        None
    } else if name.ends_with('/') {
        Some("it must not end with '/'")
    } else if name[1..].split('/').any(str::is_empty) {
        Some("it must not hold '//'")
    } else if !name
        .chars()
        .all(|c| c == '/' || c == '_' || c.is_ascii_alphanumeric())
    {
        Some("it may hold only letters, digits, '_' and '/'")
    } else if name[1..]
        .split('/')
        .any(|token| token.starts_with(|c: char| c.is_ascii_digit()))
    {
        Some("a token must not start with a digit")
    } else {
        None
    };
    match why {
        Some(why) => bail!("enclave name '{name}' is not valid: {why}"),
        None => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A keystore with enclave `/dac/learner` holding `files`.
    fn keystore(files: &[&str]) -> tempfile::TempDir {
        let keystore = tempfile::tempdir().unwrap();
        let dir = enclave_dir(keystore.path(), "/dac/learner");
        std::fs::create_dir_all(&dir).unwrap();
        for file in files {
            std::fs::write(dir.join(file), "").unwrap();
        }
        keystore
    }

    fn security(enclave: Option<&str>, vars: &[(&str, &str)]) -> Result<Security> {
        Security::from_vars(enclave, |name| {
            let value = vars.iter().find(|(key, _)| *key == name);
            value.map_or(String::new(), |(_, value)| value.to_string())
        })
    }

    #[test]
    fn security_is_off_unless_enable_is_exactly_true() {
        let keystore = keystore(&FILES);
        let path = keystore.path().to_str().unwrap();
        for enable in ["", "1", "True", "TRUE"] {
            let vars = [
                ("ROS_SECURITY_ENABLE", enable),
                ("ROS_SECURITY_KEYSTORE", path),
            ];
            assert_eq!(
                security(Some("/dac/learner"), &vars).unwrap(),
                Security::Off
            );
        }
    }

    #[test]
    fn the_enclave_comes_from_the_flag_or_the_override() {
        let keystore = keystore(&FILES);
        let path = keystore.path().to_str().unwrap();
        let dir = enclave_dir(keystore.path(), "/dac/learner");
        let on = [
            ("ROS_SECURITY_ENABLE", "true"),
            ("ROS_SECURITY_KEYSTORE", path),
        ];
        let expected = match cfg!(feature = "security") {
            true => Security::Enclave(dir),
            false => Security::Off,
        };
        assert_eq!(security(Some("/dac/learner"), &on).unwrap(), expected);
        let overridden = [
            on[0],
            on[1],
            ("ROS_SECURITY_ENCLAVE_OVERRIDE", "/dac/learner"),
        ];
        assert_eq!(security(Some("/other"), &overridden).unwrap(), expected);
    }

    #[test]
    fn enforce_refuses_what_permissive_runs_without_security() {
        let complete = keystore(&FILES);
        let partial = keystore(&FILES[..5]);
        let complete = complete.path().to_str().unwrap();
        let partial = partial.path().to_str().unwrap();
        let cases = [
            (None, "", "ROS_SECURITY_KEYSTORE is not set"),
            (Some("/dac/learner"), "", "ROS_SECURITY_KEYSTORE is not set"),
            (Some("/dac/sim"), complete, "does not exist"),
            (
                Some("/dac/learner"),
                partial,
                "lacks security files: permissions.p7s",
            ),
        ];
        for (enclave, keystore, why) in cases {
            let vars = |strategy| {
                [
                    ("ROS_SECURITY_ENABLE", "true"),
                    ("ROS_SECURITY_KEYSTORE", keystore),
                    ("ROS_SECURITY_STRATEGY", strategy),
                ]
            };
            let error = security(enclave, &vars("Enforce")).unwrap_err().to_string();
            assert!(error.contains(why), "{error}");
            for permissive in ["Permissive", "", "enforce"] {
                assert_eq!(security(enclave, &vars(permissive)).unwrap(), Security::Off);
            }
        }
    }

    #[test]
    fn enclave_names_follow_rcl() {
        for good in ["/", "/dac", "/dac/learner", "/a_1/_b"] {
            validate_enclave_name(good).unwrap();
        }
        for bad in [
            "dac",
            "/dac/",
            "/dac//learner",
            "/dac/lear-ner",
            "/1dac",
            "",
        ] {
            assert!(validate_enclave_name(bad).is_err(), "{bad}");
            assert!(
                security(Some(bad), &[]).is_err(),
                "refused even with security off"
            );
        }
    }
}
