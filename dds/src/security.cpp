#include "cas_dds/security.hpp"

#include <sys/stat.h>
#include <unistd.h>

#include <climits>
#include <cstdlib>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include <fastdds/rtps/attributes/PropertyPolicy.h>
#include <openssl/bio.h>
#include <openssl/err.h>
#include <openssl/pem.h>
#include <openssl/pkcs7.h>
#include <openssl/x509.h>
#include <openssl/x509_vfy.h>

namespace cas_dds {

namespace {

// RAII for the OpenSSL objects used here.
template <class T, void (*Free)(T*)>
struct Deleter {
  void operator()(T* p) const { Free(p); }
};
using Bio = std::unique_ptr<BIO, Deleter<BIO, BIO_free_all>>;
using Cert = std::unique_ptr<X509, Deleter<X509, X509_free>>;
using Key = std::unique_ptr<EVP_PKEY, Deleter<EVP_PKEY, EVP_PKEY_free>>;
using Store = std::unique_ptr<X509_STORE, Deleter<X509_STORE, X509_STORE_free>>;
using StoreCtx = std::unique_ptr<X509_STORE_CTX, Deleter<X509_STORE_CTX, X509_STORE_CTX_free>>;
using Pkcs7 = std::unique_ptr<PKCS7, Deleter<PKCS7, PKCS7_free>>;

// The oldest OpenSSL error of this thread as text (and the queue cleared).
std::string ssl_error() {
  const unsigned long e = ERR_get_error();
  ERR_clear_error();
  if (e == 0) return "no detail from OpenSSL";
  char text[256];
  ERR_error_string_n(e, text, sizeof text);
  return text;
}

class Checker {
 public:
  Checker(std::string origin, std::string dir) : origin_(std::move(origin)), dir_(std::move(dir)) {}

  [[noreturn]] void fail(const std::string& file, const std::string& why) const {
    throw std::invalid_argument(origin_ + " " + dir_ + ": " + file + ": " + why);
  }

  // `path` is a readable regular file.
  void require_file(const std::string& path) const {
    struct stat st {};
    if (::stat(path.c_str(), &st) != 0)
      fail(path, "missing (make the folder with scripts/make_pki.sh DIR SCENARIO)");
    if (!S_ISREG(st.st_mode)) fail(path, "not a regular file");
    if (::access(path.c_str(), R_OK) != 0) fail(path, "not readable by this user");
  }

  Bio open(const std::string& path) const {
    Bio bio(BIO_new_file(path.c_str(), "r"));
    if (!bio) fail(path, "cannot open: " + ssl_error());
    return bio;
  }

  Cert certificate(const std::string& path) const {
    Bio bio = open(path);
    Cert cert(PEM_read_bio_X509(bio.get(), nullptr, nullptr, nullptr));
    if (!cert) fail(path, "not a PEM certificate: " + ssl_error());
    return cert;
  }

  // `signed_file` (S/MIME, as `openssl smime -sign -text` writes it) verified
  // against `ca`; returns the signed text.
  std::string verified_text(const std::string& signed_file, X509_STORE* ca, const std::string& ca_path) const {
    Bio in = open(signed_file);
    BIO* content = nullptr;
    Pkcs7 p7(SMIME_read_PKCS7(in.get(), &content));
    Bio content_owner(content);
    if (!p7) fail(signed_file, "not an S/MIME signed file: " + ssl_error());
    Bio out(BIO_new(BIO_s_mem()));
    if (PKCS7_verify(p7.get(), nullptr, ca, content, out.get(), PKCS7_TEXT) != 1)
      fail(signed_file, "its signature does not verify against " + ca_path + " (" + ssl_error() + ")");
    char* data = nullptr;
    const long size = BIO_get_mem_data(out.get(), &data);
    return std::string(data, static_cast<std::size_t>(size > 0 ? size : 0));
  }

 private:
  std::string origin_, dir_;
};

std::string common_name(X509* cert) {
  char cn[256] = {};
  const int n = X509_NAME_get_text_by_NID(X509_get_subject_name(cert), NID_commonName, cn, sizeof cn);
  return n < 0 ? std::string() : std::string(cn, static_cast<std::size_t>(n));
}

// The subject as RFC 2253 writes it ("CN=robot_1,O=cas"), as Fast DDS
// compares it with a grant's <subject_name>.
std::string rfc2253_subject(X509* cert) {
  Bio out(BIO_new(BIO_s_mem()));
  X509_NAME_print_ex(out.get(), X509_get_subject_name(cert), 0, XN_FLAG_RFC2253);
  char* data = nullptr;
  const long size = BIO_get_mem_data(out.get(), &data);
  return std::string(data, static_cast<std::size_t>(size > 0 ? size : 0));
}

std::string without_spaces(const std::string& s) {
  std::string out;
  for (char c : s)
    if (c != ' ' && c != '\t' && c != '\n' && c != '\r') out += c;
  return out;
}

// Every <subject_name> of a permissions document.
std::vector<std::string> granted_subjects(const std::string& xml) {
  std::vector<std::string> out;
  const std::string open = "<subject_name>", close = "</subject_name>";
  for (std::size_t at = xml.find(open); at != std::string::npos; at = xml.find(open, at + 1)) {
    const std::size_t begin = at + open.size(), end = xml.find(close, begin);
    if (end == std::string::npos) break;
    out.push_back(xml.substr(begin, end - begin));
  }
  return out;
}

}  // namespace

SecurityFiles SecurityFiles::in_folder(const std::string& dir_in, const std::string& identity,
                                       const std::string& origin) {
  const Checker check(origin, dir_in);
  char resolved[PATH_MAX];
  if (dir_in.empty() || ::realpath(dir_in.c_str(), resolved) == nullptr)
    throw std::invalid_argument(origin + " '" + dir_in + "': no such folder (make it with scripts/make_pki.sh DIR SCENARIO)");
  const std::string dir = resolved;
  SecurityFiles f;
  f.identity = identity;
  f.identity_ca = f.permissions_ca = dir + "/ca.pem";
  f.governance = dir + "/governance.p7s";
  f.certificate = dir + "/" + identity + "/cert.pem";
  f.private_key = dir + "/" + identity + "/key.pem";
  f.permissions = dir + "/" + identity + "/permissions.p7s";
  for (const std::string* p : {&f.identity_ca, &f.governance, &f.certificate, &f.private_key, &f.permissions})
    check.require_file(*p);

  const Cert ca = check.certificate(f.identity_ca);
  const Cert cert = check.certificate(f.certificate);
  const std::string cn = common_name(cert.get());
  if (cn != identity)
    check.fail(f.certificate, "the certificate of '" + (cn.empty() ? std::string("(no CN)") : cn) +
                                  "', not of this node ('" + identity + "'): each node needs its own identity");

  Store store(X509_STORE_new());
  X509_STORE_add_cert(store.get(), ca.get());
  StoreCtx ctx(X509_STORE_CTX_new());
  X509_STORE_CTX_init(ctx.get(), store.get(), cert.get(), nullptr);
  if (X509_verify_cert(ctx.get()) != 1)
    check.fail(f.certificate, std::string("not valid under ") + f.identity_ca + ": " +
                                  X509_verify_cert_error_string(X509_STORE_CTX_get_error(ctx.get())));

  {
    Bio bio = check.open(f.private_key);
    Key key(PEM_read_bio_PrivateKey(bio.get(), nullptr, nullptr, nullptr));
    if (!key) check.fail(f.private_key, "not a PEM private key (or one with a pass phrase): " + ssl_error());
    if (X509_check_private_key(cert.get(), key.get()) != 1)
      check.fail(f.private_key, "not the key of " + f.certificate);
  }

  check.verified_text(f.governance, store.get(), f.identity_ca);
  const std::string subject = rfc2253_subject(cert.get());
  bool granted = false;
  std::string grants;
  for (const std::string& s : granted_subjects(check.verified_text(f.permissions, store.get(), f.permissions_ca))) {
    granted = granted || without_spaces(s) == without_spaces(subject);
    grants += (grants.empty() ? "'" : ", '") + s + "'";
  }
  if (!granted)
    check.fail(f.permissions, "grants " + (grants.empty() ? std::string("no subject") : grants) +
                                  ", not this node's certificate ('" + subject + "')");
  return f;
}

void add_security_properties(eprosima::fastrtps::rtps::PropertyPolicy& properties, const SecurityFiles& f) {
  auto& p = properties.properties();
  auto add = [&](const std::string& name, const std::string& value) { p.emplace_back(name, value); };
  const std::string file = "file://";
  add("dds.sec.auth.plugin", "builtin.PKI-DH");
  add("dds.sec.auth.builtin.PKI-DH.identity_ca", file + f.identity_ca);
  add("dds.sec.auth.builtin.PKI-DH.identity_certificate", file + f.certificate);
  add("dds.sec.auth.builtin.PKI-DH.private_key", file + f.private_key);
  add("dds.sec.access.plugin", "builtin.Access-Permissions");
  add("dds.sec.access.builtin.Access-Permissions.permissions_ca", file + f.permissions_ca);
  add("dds.sec.access.builtin.Access-Permissions.governance", file + f.governance);
  add("dds.sec.access.builtin.Access-Permissions.permissions", file + f.permissions);
  add("dds.sec.crypto.plugin", "builtin.AES-GCM-GMAC");
}

}  // namespace cas_dds
