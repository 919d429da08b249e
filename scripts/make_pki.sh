#!/usr/bin/env bash
# Makes the DDS-Security files of a team (Fast DDS builtin PKI-DH,
# Access-Permissions and AES-GCM-GMAC plugins):
#
#   scripts/make_pki.sh DIR [SCENARIO] [--robots N] [--days D]
#
# DIR/ca.pem, ca.key          the certificate authority (identity and permissions CA)
# DIR/governance.xml, .p7s    domain rules: no unauthenticated participants,
#                             discovery, liveliness and every cas_* topic
#                             encrypted, read and write access controlled
# DIR/ID/cert.pem, key.pem    one identity per node, CN=ID, for ID in
#                             base_station, channel_emulator, robot_0..robot_{N-1}
# DIR/ID/permissions.xml, .p7s  what ID may publish and subscribe (by role)
#
# A node started with `--security DIR` (or $CAS_SECURITY=DIR) uses
# DIR/ca.pem, DIR/governance.p7s and DIR/ID/ of its own identity; a machine
# needs only those (never ca.key). N: the scenario's robot count (3 if it
# lists none), or --robots N. D: validity of the certificates in days
# (default 3650). Overwrites nothing: DIR must not hold a ca.pem already.
# Exit status: 0 ok, 2 bad arguments, 1 openssl failed.
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
die() { echo "make_pki.sh: $*" >&2; exit 2; }
usage() { sed -n '2,21p' "$0" | sed 's/^# \{0,1\}//'; }

dir="" scenario="" robots="" days=3650
while [ $# -gt 0 ]; do
  case "$1" in
    --robots) [ $# -ge 2 ] || die "--robots needs a count"; robots=$2; shift 2 ;;
    --days) [ $# -ge 2 ] || die "--days needs a number"; days=$2; shift 2 ;;
    -h|--help) usage; exit 0 ;;
    -*) die "unknown option '$1'" ;;
    *)
      if [ -z "$dir" ]; then dir=$1
      elif [ -z "$scenario" ]; then scenario=$1
      else die "unexpected argument '$1'"; fi
      shift ;;
  esac
done
[ -n "$dir" ] || { usage >&2; exit 2; }
if [ -z "$robots" ]; then
  if [ -n "$scenario" ]; then
    [ -f "$scenario" ] || die "scenario '$scenario': no such file"
    robots=$("$here/scripts/robot_count.py" "$scenario" 2>&1) || die "scenario '$scenario': $robots (or give --robots N)"
  else
    robots=3
  fi
fi
[[ "$robots" =~ ^[1-9][0-9]{0,2}$ ]] || die "--robots: a count from 1 to 999, not '$robots'"
[[ "$days" =~ ^[1-9][0-9]{0,5}$ ]] || die "--days: a positive whole number, not '$days'"
command -v openssl >/dev/null || { echo "make_pki.sh: openssl not found (Debian: apt-get install openssl)" >&2; exit 1; }
[ ! -e "$dir/ca.pem" ] || die "'$dir' already holds a PKI (ca.pem); remove it or choose another folder"
mkdir -p "$dir"
dir=$(cd "$dir" && pwd)
# Keys are private to the owner from their creation on.
umask 077

quiet() {  # quiet CMD...: run, show openssl's output only on failure
  local log
  log=$("$@" 2>&1) || { echo "make_pki.sh: failed: $*" >&2; echo "$log" >&2; exit 1; }
}
# The organisation in every subject. Fast DDS compares the subject of a
# certificate with the grant's <subject_name> as RFC 2253 strings, which list
# the components last first: -subj /O=cas/CN=ID reads "CN=ID,O=cas".
org=cas

quiet openssl ecparam -name prime256v1 -genkey -noout -out "$dir/ca.key"
quiet openssl req -x509 -new -key "$dir/ca.key" -sha256 -days "$days" -subj "/O=$org/CN=cas_ca" \
  -addext "basicConstraints=critical,CA:TRUE" -addext "keyUsage=critical,keyCertSign,cRLSign,digitalSignature" -out "$dir/ca.pem"

sign() {  # sign FILE.xml: FILE.p7s, S/MIME signed by the CA (what Fast DDS verifies)
  quiet openssl smime -sign -text -in "$1" -out "${1%.xml}.p7s" -signer "$dir/ca.pem" -inkey "$dir/ca.key"
}

# --- governance -----------------------------------------------------------------
# Every domain id Fast DDS allows (0-232). Topics outside cas_* have no rule,
# so a secure participant cannot create them at all.
domains='<domains><id_range><min>0</min><max>232</max></id_range></domains>'
cat >"$dir/governance.xml" <<EOF
<?xml version="1.0" encoding="UTF-8"?>
<!-- Written by scripts/make_pki.sh. -->
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
     xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_governance.xsd">
  <domain_access_rules>
    <domain_rule>
      $domains
      <allow_unauthenticated_participants>false</allow_unauthenticated_participants>
      <enable_join_access_control>true</enable_join_access_control>
      <discovery_protection_kind>ENCRYPT</discovery_protection_kind>
      <liveliness_protection_kind>ENCRYPT</liveliness_protection_kind>
      <rtps_protection_kind>NONE</rtps_protection_kind>
      <topic_access_rules>
        <topic_rule>
          <topic_expression>cas_*</topic_expression>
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
sign "$dir/governance.xml"

# --- identities and permissions ---------------------------------------------------
topics() {  # topics "NAME NAME...": a <topics> list (names are patterns: no globbing here)
  local t out="" names
  read -ra names <<<"$1"
  for t in "${names[@]}"; do out+="<topic>$t</topic>"; done
  echo "<topics>$out</topics>"
}
# Every run's partition is cas_<run id> (cas_dds::run_partition); a rule
# names it, since a rule without partitions covers the default one only.
partitions='<partitions><partition>cas_*</partition></partitions>'
# permissions ID PUBLISH_TOPICS SUBSCRIBE_TOPICS: DIR/ID/permissions.{xml,p7s}.
# Topic lists are space-separated names (fnmatch patterns); anything not
# allowed is denied.
permissions() {
  local id=$1 pub=$2 sub=$3
  cat >"$dir/$id/permissions.xml" <<EOF
<?xml version="1.0" encoding="UTF-8"?>
<!-- Written by scripts/make_pki.sh: what $id may publish and subscribe. -->
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
     xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_permissions.xsd">
  <permissions>
    <grant name="$id">
      <subject_name>CN=$id,O=$org</subject_name>
      <validity>
        <not_before>$(date -u +%Y-%m-%dT%H:%M:%S -d '-1 day')</not_before>
        <not_after>$(date -u +%Y-%m-%dT%H:%M:%S -d "+$days days")</not_after>
      </validity>
      <allow_rule>
        $domains
        <publish>
          $(topics "$pub")
          $partitions
        </publish>
        <subscribe>
          $(topics "$sub")
          $partitions
        </subscribe>
      </allow_rule>
      <default>DENY</default>
    </grant>
  </permissions>
</dds>
EOF
  sign "$dir/$id/permissions.xml"
}
identity() {  # identity ID: DIR/ID/key.pem and cert.pem (CN=ID), signed by the CA
  local id=$1
  mkdir -p "$dir/$id"
  quiet openssl ecparam -name prime256v1 -genkey -noout -out "$dir/$id/key.pem"
  quiet openssl req -new -key "$dir/$id/key.pem" -subj "/O=$org/CN=$id" -out "$dir/$id/cert.csr"
  quiet openssl x509 -req -in "$dir/$id/cert.csr" -CA "$dir/ca.pem" -CAkey "$dir/ca.key" -CAcreateserial \
    -sha256 -days "$days" -out "$dir/$id/cert.pem"
  rm -f "$dir/$id/cert.csr"
}

# The topics (dds/include/cas_dds/types.hpp) by role:
#   base station  publishes step commands, the run's end and status, its own
#                 Hello; reads transmissions and everyone's Hello
#   emulator      publishes the survey, transmissions, link reports (common
#                 and per robot), its own Hello; reads every robot's map, the
#                 run's end, its own and the base station's Hello
#   robot i       publishes its own map and Hello; reads the survey, step
#                 commands and status, the common link reports and its own,
#                 its own, the base station's and the emulator's Hello
# A node reads its own Hello topic to notice a duplicate of itself.
identity base_station
permissions base_station "cas_step_command cas_run_end cas_step_status cas_hello_base_0" \
  "cas_transmission cas_step_status cas_hello_*"
identity channel_emulator
own_reports="" maps=""
for ((i = 0; i < robots; i++)); do own_reports+=" cas_link_report_r$i"; maps+=" cas_decision_map_r$i"; done
permissions channel_emulator "cas_channel_survey cas_transmission cas_link_report$own_reports cas_hello_emulator_0" \
  "$maps cas_run_end cas_hello_emulator_0 cas_hello_base_0"
for ((i = 0; i < robots; i++)); do
  identity "robot_$i"
  permissions "robot_$i" "cas_decision_map_r$i cas_hello_robot_$i" \
    "cas_channel_survey cas_step_command cas_step_status cas_link_report cas_link_report_r$i cas_hello_robot_$i cas_hello_base_0 cas_hello_emulator_0"
done
rm -f "$dir/ca.srl"
chmod 644 "$dir"/ca.pem "$dir"/governance.* "$dir"/*/cert.pem "$dir"/*/permissions.*
chmod 755 "$dir" "$dir"/*/
echo "make_pki.sh: CA, governance and $((robots + 2)) identities (base_station, channel_emulator, robot_0..robot_$((robots - 1))) in $dir"
