#!/usr/bin/env bash
# A DDS Security keystore for the fleet, SROS2 style (ROS 2's `ros2 security create_keystore` /
# `create_enclave` layout), made with openssl: one CA for identities and permissions, a signed governance
# document (unauthenticated participants refused, join, read and write access control on, discovery,
# liveliness and data encrypted), and per node an enclave with its certificate, key and signed permissions.
#
#   security.sh --keystore DIR [--uavs M] [--enclave /name ...]
#
# Enclaves and permissions come from the topic contract (msgs/src/contract.rs, printed by
# `aeris-topic enclaves --uavs M`, default 3): one enclave per node of the fleet, each allowed to publish
# only its own topics (the world its observations, state, episode, markers and clock; actor N its action;
# the recorder its status; the trainer its progress; the player anything it replays) plus the ROS graph
# topics (ros_discovery_info, rt/rosout, rt/parameter_events) and services; every node may subscribe to
# every topic. Needs the built aeris-topic (launch_scripts/build.sh; AERIS_BIN=DIR for another build
# folder). Run nodes with
#   ROS_SECURITY_ENABLE=true ROS_SECURITY_STRATEGY=Enforce ROS_SECURITY_KEYSTORE=DIR
# (the enclave is the node's name, or --ros-args --enclave /uav0/actor).
set -euo pipefail
keystore="" uavs=3 extra=()
while (($#)); do
    case "$1" in
        --keystore) keystore=$2; shift 2 ;;
        --uavs) uavs=$2; shift 2 ;;
        --enclave) extra+=("$2"); shift 2 ;;
        -h|--help) sed -n '2,17p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
        *) echo "security.sh: unknown option $1" >&2; exit 2 ;;
    esac
done
[ -n "$keystore" ] || { echo "security.sh: --keystore DIR is required" >&2; exit 2; }
command -v openssl >/dev/null || { echo "security.sh: openssl not found" >&2; exit 1; }
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
topic_tool="${AERIS_BIN:-$root/target/release}/aeris-topic"
[ -x "$topic_tool" ] || { echo "security.sh: no $topic_tool (build it: launch_scripts/build.sh)" >&2; exit 1; }
nodes=$("$topic_tool" enclaves --uavs "$uavs")
mkdir -p "$keystore/private" "$keystore/public" "$keystore/enclaves"
keystore=$(cd "$keystore" && pwd)
org="AERIS-rs fleet"
ca_key="$keystore/private/ca.key.pem" ca_cert="$keystore/public/ca.cert.pem"
if [ ! -f "$ca_cert" ]; then
    openssl ecparam -name prime256v1 -out "$keystore/private/ec.pem"
    openssl req -x509 -newkey "param:$keystore/private/ec.pem" -nodes -keyout "$ca_key" -out "$ca_cert" -days 3650 \
        -subj "/O=$org/CN=aeris_ca" 2>/dev/null
fi

governance="$keystore/public/governance.xml"
cat > "$governance" <<'XML'
<?xml version="1.0" encoding="UTF-8"?>
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
     xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_governance.xsd">
  <domain_access_rules>
    <domain_rule>
      <domains><id_range><min>0</min><max>232</max></id_range></domains>
      <allow_unauthenticated_participants>false</allow_unauthenticated_participants>
      <enable_join_access_control>true</enable_join_access_control>
      <discovery_protection_kind>ENCRYPT</discovery_protection_kind>
      <liveliness_protection_kind>ENCRYPT</liveliness_protection_kind>
      <rtps_protection_kind>NONE</rtps_protection_kind>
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
XML
openssl smime -sign -in "$governance" -text -out "$keystore/public/governance.p7s" -signer "$ca_cert" -inkey "$ca_key"

# enclave NAME PUBLISH...: key, certificate (CN = the enclave name) and permissions to publish PUBLISH.
enclave() {
    local name=$1; shift
    local dir="$keystore/enclaves/${name#/}"
    mkdir -p "$dir"
    cp "$ca_cert" "$dir/identity_ca.cert.pem"
    cp "$ca_cert" "$dir/permissions_ca.cert.pem"
    cp "$keystore/public/governance.p7s" "$dir/governance.p7s"
    if [ ! -f "$dir/cert.pem" ]; then
        openssl req -newkey "param:$keystore/private/ec.pem" -nodes -keyout "$dir/key.pem" -out "$dir/req.pem" -subj "/O=$org/CN=${name//\//\\/}" 2>/dev/null
        openssl x509 -req -days 3650 -in "$dir/req.pem" -CA "$ca_cert" -CAkey "$ca_key" -set_serial "0x$(openssl rand -hex 8)" -out "$dir/cert.pem" 2>/dev/null
        rm -f "$dir/req.pem"
    fi
    {
        cat <<XML
<?xml version="1.0" encoding="UTF-8"?>
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
     xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-Security/20170901/omg_shared_ca_permissions.xsd">
  <permissions>
    <grant name="$name">
      <subject_name>CN=$name,O=$org</subject_name>
      <validity><not_before>2020-01-01T00:00:00</not_before><not_after>2099-01-01T00:00:00</not_after></validity>
      <allow_rule>
        <domains><id_range><min>0</min><max>232</max></id_range></domains>
        <publish><topics>
XML
        for topic in "$@" ros_discovery_info rt/rosout rt/parameter_events "rq/*" "rr/*"; do
            echo "          <topic>$topic</topic>"
        done
        cat <<XML
        </topics></publish>
        <subscribe><topics><topic>*</topic></topics></subscribe>
      </allow_rule>
      <default>DENY</default>
    </grant>
  </permissions>
</dds>
XML
    } > "$dir/permissions.xml"
    openssl smime -sign -in "$dir/permissions.xml" -text -out "$dir/permissions.p7s" -signer "$ca_cert" -inkey "$ca_key"
}

while read -r name topics; do
    # shellcheck disable=SC2086 # one word per topic
    enclave "$name" $topics
done <<< "$nodes"
for e in "${extra[@]}"; do
    enclave "$e"
done
echo "keystore $keystore: enclaves $(cd "$keystore/enclaves" && find . -name cert.pem | sed 's|^\./||; s|/cert.pem$||' | sort | tr '\n' ' ')" >&2
