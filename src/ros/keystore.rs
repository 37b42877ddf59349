//! `dac security create-keystore` / `create-enclave`: a keystore laid out as `ros2 security`
//! (sros2) makes one, so the nodes (and any SROS2 tool) find their files where rcl looks:
//!
//! ```text
//! KEYSTORE/public/ca.cert.pem    (identity_ca.cert.pem, permissions_ca.cert.pem: links to it)
//! KEYSTORE/private/ca.key.pem    (identity_ca.key.pem, permissions_ca.key.pem: links to it)
//! KEYSTORE/enclaves/governance.xml, governance.p7s
//! KEYSTORE/enclaves/NAME/cert.pem, key.pem, permissions.xml, permissions.p7s
//!                        (and links to the two CA certificates and governance.p7s)
//! ```
//!
//! As sros2's: one EC P-256 CA (`CN=sros2CA`) for identities and permissions, each enclave's
//! certificate `CN=NAME`, valid for ten years from a day ago, keys unencrypted PKCS#8, the
//! documents signed S/MIME (text, detached) with SHA-256. Two governances ([`Governance`]), both
//! for domains 0-230 (Cyclone DDS refuses higher ids in a governance): sros2's default
//! (authenticated participants only, discovery and liveliness encrypted, whole RTPS messages
//! signed, each payload and submessage encrypted), and this project's default, which moves the
//! encryption from each payload to whole RTPS messages (rtps protection ENCRYPT, data
//! protection NONE), so that the topic announcements DDS Security has no secure endpoint for
//! (their names and types) are hidden too. An enclave's grant allows publishing and
//! subscribing the topics it is given (DDS names, `*` a wildcard), by default every ROS topic
//! and service (`rt/*`, `rq/*`, `rr/*`) and ros_discovery_info, as sros2's default policy.

use super::security::{enclave_dir, validate_enclave_name};
use anyhow::{Context, Result, ensure};
use openssl::asn1::Asn1Time;
use openssl::bn::{BigNum, MsbOption};
use openssl::ec::{EcGroup, EcKey};
use openssl::hash::MessageDigest;
use openssl::nid::Nid;
use openssl::pkcs7::{Pkcs7, Pkcs7Flags};
use openssl::pkey::{PKey, Private};
use openssl::stack::Stack;
use openssl::x509::extension::BasicConstraints;
use openssl::x509::{X509, X509NameBuilder};
use std::path::{Path, PathBuf};

/// What an enclave is granted unless told otherwise: sros2's default policy.
pub const DEFAULT_GRANT: [&str; 4] = ["rt/*", "rq/*", "rr/*", "ros_discovery_info"];

const VALID_DAYS: u32 = 3650;
const CA_CERT: &str = "public/ca.cert.pem";
const CA_KEY: &str = "private/ca.key.pem";

/// Which governance a keystore's enclaves share.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum Governance {
    /// Whole RTPS messages encrypted, payloads not again.
    #[default]
    Dac,
    /// sros2's default: RTPS messages signed, payloads and submessages encrypted.
    Sros2,
}

impl Governance {
    /// The governance document.
    pub fn xml(self) -> String {
        let (rtps, data) = match self {
            Governance::Dac => ("ENCRYPT", "NONE"),
            Governance::Sros2 => ("SIGN", "ENCRYPT"),
        };
        GOVERNANCE.replace("{rtps}", rtps).replace("{data}", data)
    }
}

/// Makes the keystore `dir` (its CA and `governance`); fails if it already has a CA, rather
/// than orphan the enclaves signed by the old one.
pub fn create_keystore(dir: &Path, governance: Governance) -> Result<()> {
    ensure!(
        !dir.join(CA_CERT).exists(),
        "{} already holds a keystore",
        dir.display()
    );
    for sub in ["public", "private", "enclaves"] {
        std::fs::create_dir_all(dir.join(sub))
            .with_context(|| format!("cannot create {}", dir.join(sub).display()))?;
    }
    let key = new_key()?;
    let ca = certificate("sros2CA", &key, None)?;
    std::fs::write(dir.join(CA_CERT), ca.to_pem()?)?;
    write_private(&dir.join(CA_KEY), &key.private_key_to_pem_pkcs8()?)?;
    for role in ["identity_ca", "permissions_ca"] {
        link("ca.cert.pem", &dir.join(format!("public/{role}.cert.pem")))?;
        link("ca.key.pem", &dir.join(format!("private/{role}.key.pem")))?;
    }
    let enclaves = dir.join("enclaves");
    let governance = governance.xml();
    std::fs::write(enclaves.join("governance.xml"), &governance)?;
    std::fs::write(
        enclaves.join("governance.p7s"),
        sign(&governance, &ca, &key)?,
    )?;
    Ok(())
}

/// Makes enclave `name` in `keystore`, granted the topics `grant`; returns its folder.
pub fn create_enclave(keystore: &Path, name: &str, grant: &[String]) -> Result<PathBuf> {
    validate_enclave_name(name)?;
    ensure!(
        !grant.is_empty(),
        "an enclave granted no topic could not even join"
    );
    let (ca, ca_key) = read_ca(keystore)?;
    let dir = enclave_dir(keystore, name);
    std::fs::create_dir_all(&dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let key = new_key()?;
    let cert = certificate(name, &key, Some((&ca, &ca_key)))?;
    std::fs::write(dir.join("cert.pem"), cert.to_pem()?)?;
    write_private(&dir.join("key.pem"), &key.private_key_to_pem_pkcs8()?)?;
    let permissions = permissions(name, &cert, grant)?;
    std::fs::write(dir.join("permissions.xml"), &permissions)?;
    std::fs::write(
        dir.join("permissions.p7s"),
        sign(&permissions, &ca, &ca_key)?,
    )?;
    // Links up to the keystore's shared files, as sros2 makes them: one `..` a name token.
    let depth = name.split('/').filter(|t| !t.is_empty()).count();
    let up = "../".repeat(depth);
    for (target, file) in [
        (
            format!("{up}../public/identity_ca.cert.pem"),
            "identity_ca.cert.pem",
        ),
        (
            format!("{up}../public/permissions_ca.cert.pem"),
            "permissions_ca.cert.pem",
        ),
        (format!("{up}governance.p7s"), "governance.p7s"),
    ] {
        let path = dir.join(file);
        if path.symlink_metadata().is_err() {
            link(&target, &path)?;
        }
    }
    Ok(dir)
}

fn read_ca(keystore: &Path) -> Result<(X509, PKey<Private>)> {
    let read = |file: &str| {
        let path = keystore.join(file);
        std::fs::read(&path).with_context(|| {
            format!(
                "{} is not a keystore (no {}): make one with `dac security create-keystore`",
                keystore.display(),
                path.display()
            )
        })
    };
    let ca = X509::from_pem(&read(CA_CERT)?).context("the keystore's CA certificate")?;
    let key = PKey::private_key_from_pem(&read(CA_KEY)?).context("the keystore's CA key")?;
    Ok((ca, key))
}

fn new_key() -> Result<PKey<Private>> {
    let group = EcGroup::from_curve_name(Nid::X9_62_PRIME256V1)?;
    Ok(PKey::from_ec_key(EcKey::generate(&group)?)?)
}

/// A certificate for `common_name` with `key`'s public half: the CA's own (self-signed, may sign
/// certificates) when `issuer` is None, else one `issuer` signs.
fn certificate(
    common_name: &str,
    key: &PKey<Private>,
    issuer: Option<(&X509, &PKey<Private>)>,
) -> Result<X509> {
    let mut name = X509NameBuilder::new()?;
    name.append_entry_by_nid(Nid::COMMONNAME, common_name)?;
    let name = name.build();
    let mut serial = BigNum::new()?;
    serial.rand(64, MsbOption::MAYBE_ZERO, false)?;
    let now = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH)?;
    let mut builder = X509::builder()?;
    builder.set_version(2)?;
    let serial = serial.to_asn1_integer()?;
    builder.set_serial_number(&serial)?;
    builder.set_subject_name(&name)?;
    builder.set_pubkey(key)?;
    let (not_before, not_after) = (
        Asn1Time::from_unix(now.as_secs() as i64 - 86_400)?,
        Asn1Time::days_from_now(VALID_DAYS)?,
    );
    builder.set_not_before(&not_before)?;
    builder.set_not_after(&not_after)?;
    let (issuer_name, signing_key) = match issuer {
        None => {
            let ca = BasicConstraints::new().critical().ca().pathlen(1).build()?;
            builder.append_extension(ca)?;
            (name.as_ref(), key)
        }
        Some((ca, ca_key)) => {
            builder.append_extension(BasicConstraints::new().build()?)?;
            (ca.subject_name(), ca_key)
        }
    };
    builder.set_issuer_name(issuer_name)?;
    builder.sign(signing_key, MessageDigest::sha256())?;
    Ok(builder.build())
}

/// `document` signed by `signer`: S/MIME, text, detached (as `openssl smime -sign -text`).
fn sign(document: &str, signer: &X509, key: &PKey<Private>) -> Result<Vec<u8>> {
    let flags = Pkcs7Flags::TEXT | Pkcs7Flags::DETACHED;
    let no_more_certificates: Stack<X509> = Stack::new()?;
    let signed = Pkcs7::sign(
        signer,
        key,
        &no_more_certificates,
        document.as_bytes(),
        flags,
    )?;
    Ok(signed.to_smime(document.as_bytes(), flags)?)
}

/// The permissions of enclave `name`, for its certificate's validity, granted `grant`.
fn permissions(name: &str, cert: &X509, grant: &[String]) -> Result<String> {
    let topics: String = grant
        .iter()
        .map(|topic| format!("<topic>{}</topic>", xml_escape(topic)))
        .collect();
    let name = xml_escape(name);
    Ok(format!(
        r#"<?xml version="1.0" encoding="UTF-8"?>
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_permissions.xsd">
  <permissions>
    <grant name="{name}">
      <subject_name>CN={name}</subject_name>
      <validity>
        <not_before>{}</not_before>
        <not_after>{}</not_after>
      </validity>
      <allow_rule>
        <domains><id_range><min>0</min><max>230</max></id_range></domains>
        <publish><topics>{topics}</topics></publish>
        <subscribe><topics>{topics}</topics></subscribe>
      </allow_rule>
      <default>DENY</default>
    </grant>
  </permissions>
</dds>
"#,
        xml_time(cert.not_before())?,
        xml_time(cert.not_after())?
    ))
}

/// An ASN.1 time as the permissions' validity is written: `YYYY-MM-DDTHH:MM:SS` (UTC).
fn xml_time(time: &openssl::asn1::Asn1TimeRef) -> Result<String> {
    let epoch = Asn1Time::from_unix(0)?;
    let diff = epoch.diff(time)?;
    let seconds = i64::from(diff.days) * 86_400 + i64::from(diff.secs);
    let time = chrono::DateTime::from_timestamp(seconds, 0).context("a certificate's date")?;
    Ok(time.format("%Y-%m-%dT%H:%M:%S").to_string())
}

fn xml_escape(text: &str) -> String {
    text.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

fn write_private(path: &Path, pem: &[u8]) -> Result<()> {
    use std::io::Write;
    use std::os::unix::fs::OpenOptionsExt;
    let mut file = std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .mode(0o600)
        .open(path)
        .with_context(|| format!("cannot create {}", path.display()))?;
    Ok(file.write_all(pem)?)
}

fn link(target: &str, path: &Path) -> Result<()> {
    std::os::unix::fs::symlink(target, path)
        .with_context(|| format!("cannot link {} to {target}", path.display()))
}

/// sros2's default governance (sros2/policy/defaults/dds/governance.xml), with the protection
/// of whole RTPS messages `{rtps}` and of each payload `{data}`.
const GOVERNANCE: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_governance.xsd">
  <domain_access_rules>
    <domain_rule>
      <domains><id_range><min>0</min><max>230</max></id_range></domains>
      <allow_unauthenticated_participants>false</allow_unauthenticated_participants>
      <enable_join_access_control>true</enable_join_access_control>
      <discovery_protection_kind>ENCRYPT</discovery_protection_kind>
      <liveliness_protection_kind>ENCRYPT</liveliness_protection_kind>
      <rtps_protection_kind>{rtps}</rtps_protection_kind>
      <topic_access_rules>
        <topic_rule>
          <topic_expression>*</topic_expression>
          <enable_discovery_protection>true</enable_discovery_protection>
          <enable_liveliness_protection>true</enable_liveliness_protection>
          <enable_read_access_control>true</enable_read_access_control>
          <enable_write_access_control>true</enable_write_access_control>
          <metadata_protection_kind>ENCRYPT</metadata_protection_kind>
          <data_protection_kind>{data}</data_protection_kind>
        </topic_rule>
      </topic_access_rules>
    </domain_rule>
  </domain_access_rules>
</dds>
"#;
