// DDS-Security for a participant: where its files are and the properties
// that turn on Fast DDS's builtin plugins (PKI-DH authentication,
// Access-Permissions, AES-GCM-GMAC cryptography).
//
// The files come from scripts/make_pki.sh DIR: DIR/ca.pem (identity and
// permissions CA), DIR/governance.p7s, and per identity ID (the participant
// name: base_station, channel_emulator, robot_<i>) DIR/ID/cert.pem (CN=ID),
// DIR/ID/key.pem and DIR/ID/permissions.p7s. The node code only says where
// the folder is (--security DIR); what each identity may publish or read is
// in its signed permissions, and Fast DDS enforces it.
#pragma once

#include <string>

namespace eprosima::fastrtps::rtps {
class PropertyPolicy;
}  // namespace eprosima::fastrtps::rtps

namespace cas_dds {

struct SecurityFiles {
  std::string identity;        // the expected CN of the certificate
  std::string identity_ca;     // absolute paths
  std::string permissions_ca;
  std::string governance;
  std::string certificate;
  std::string private_key;
  std::string permissions;

  // The files of `identity` in `dir` (a make_pki.sh folder), checked before
  // Fast DDS sees them, so that a mistake is one clear message rather than
  // a failed handshake later: every file exists and is readable, the
  // certificate's CN is `identity`, it was signed by ca.pem, the key is the
  // certificate's, and the permissions grant that subject. Throws
  // std::invalid_argument (the nodes' bad-input exit, 2) starting with
  // `origin` (e.g. "--security") and naming the file at fault.
  static SecurityFiles in_folder(const std::string& dir, const std::string& identity, const std::string& origin);
};

// Adds the dds.sec.* properties for `files` to a participant's properties
// (paths in the file:// form Fast DDS requires).
void add_security_properties(eprosima::fastrtps::rtps::PropertyPolicy& properties, const SecurityFiles& files);

}  // namespace cas_dds
