#!/usr/bin/env bash
# A keystore as `ros2 security create_keystore` and `create_enclave` lay it out, made with the
# openssl command line instead of `dac security`: sros2's own defaults, so that the nodes are
# checked against files another tool made. One EC P-256 authority (CN=sros2CA) for identities
# and permissions, sros2's default governance (RTPS messages signed, discovery, liveliness,
# submessages and payloads encrypted) for the one domain id, each enclave's certificate
# CN=<enclave> and its permissions granting sros2's default topics, the documents S/MIME-signed.
#
#   sros2_keystore.sh KEYSTORE DOMAIN_ID ENCLAVE...
set -euo pipefail
keystore="$1" domain="$2"
shift 2
mkdir -p "$keystore"/{public,private,enclaves}
cd "$keystore"
conf="$(mktemp)"
trap 'rm -f "$conf"' EXIT
printf '[req]\ndistinguished_name=dn\n[dn]\n[ca]\nbasicConstraints=critical,CA:true\n' > "$conf"
openssl ecparam -name prime256v1 -genkey -noout 2> /dev/null | openssl pkcs8 -topk8 -nocrypt -out private/ca.key.pem
openssl req -new -x509 -days 3650 -key private/ca.key.pem -subj "/CN=sros2CA" -config "$conf" -extensions ca -out public/ca.cert.pem
for role in identity_ca permissions_ca; do
  ln -sf ca.cert.pem "public/$role.cert.pem"
  ln -sf ca.key.pem "private/$role.key.pem"
done

cat > enclaves/governance.xml <<EOF
<?xml version="1.0" encoding="UTF-8"?>
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_governance.xsd">
  <domain_access_rules>
    <domain_rule>
      <domains>
        <id>$domain</id>
      </domains>
      <allow_unauthenticated_participants>false</allow_unauthenticated_participants>
      <enable_join_access_control>true</enable_join_access_control>
      <discovery_protection_kind>ENCRYPT</discovery_protection_kind>
      <liveliness_protection_kind>ENCRYPT</liveliness_protection_kind>
      <rtps_protection_kind>SIGN</rtps_protection_kind>
      <topic_access_rules>
        <topic_rule>
          <topic_expression>*</topic_expression>
          <enable_discovery_protection>true</enable_discovery_protection>
          <enable_liveliness_protection>true</enable_liveliness_protection>
          <enable_read_access_control>true</enable_read_access_control>
          <enable_write_access_control>true</enable_write_access_control>
          <metadata_protection_kind>ENCRYPT</metadata_protection_kind>
          <data_protection_kind>ENCRYPT</data_protection_kind>
        </topic_rule>
      </topic_access_rules>
    </domain_rule>
  </domain_access_rules>
</dds>
EOF
sign() { openssl smime -sign -text -in "$1" -out "$2" -signer public/ca.cert.pem -inkey private/ca.key.pem; }
sign enclaves/governance.xml enclaves/governance.p7s

topics='<topic>rt/*</topic><topic>rq/*</topic><topic>rr/*</topic><topic>ros_discovery_info</topic>'
for enclave in "$@"; do
  dir="enclaves${enclave}"
  mkdir -p "$dir"
  openssl ecparam -name prime256v1 -genkey -noout 2> /dev/null | openssl pkcs8 -topk8 -nocrypt -out "$dir/key.pem"
  # The enclave's name holds slashes, which -subj would read as separators.
  openssl req -new -key "$dir/key.pem" -subj "/CN=${enclave//\//\\/}" -config "$conf" -out "$dir/req.pem"
  openssl x509 -req -in "$dir/req.pem" -days 3650 -CA public/ca.cert.pem -CAkey private/ca.key.pem \
    -set_serial "0x$(openssl rand -hex 8)" -out "$dir/cert.pem" 2> /dev/null
  rm "$dir/req.pem"
  not_before="$(date -u +%Y-%m-%dT%H:%M:%S)" not_after="$(date -u -d '+10 years' +%Y-%m-%dT%H:%M:%S)"
  cat > "$dir/permissions.xml" <<EOF
<?xml version="1.0" encoding="UTF-8"?>
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_permissions.xsd">
  <permissions>
    <grant name="$enclave">
      <subject_name>CN=$enclave</subject_name>
      <validity>
        <not_before>$not_before</not_before>
        <not_after>$not_after</not_after>
      </validity>
      <allow_rule>
        <domains>
          <id>$domain</id>
        </domains>
        <publish><topics>$topics</topics></publish>
        <subscribe><topics>$topics</topics></subscribe>
      </allow_rule>
      <default>DENY</default>
    </grant>
  </permissions>
</dds>
EOF
  sign "$dir/permissions.xml" "$dir/permissions.p7s"
  up="$(realpath --relative-to="$dir" .)"
  ln -sf "$up/public/ca.cert.pem" "$dir/identity_ca.cert.pem"
  ln -sf "$up/public/ca.cert.pem" "$dir/permissions_ca.cert.pem"
  ln -sf "$up/enclaves/governance.p7s" "$dir/governance.p7s"
done
