#include "skein/core/error.h"

#include <utility>

namespace skein {
namespace {

/// "<file>: <key>: <message>", leaving out an empty file or key.
std::string compose_error(const std::string& file, const std::string& key, const std::string& message) {
  std::string out;
  for (const std::string* part : {&file, &key}) {
    if (part->empty()) continue;
    out += *part;
    out += ": ";
  }
  return out + message;
}

}  // namespace

InputError::InputError(std::string file, std::string key, std::string message)
    : std::runtime_error(compose_error(file, key, message)),
      file_(std::move(file)),
      key_(std::move(key)),
      message_(std::move(message)) {}

}  // namespace skein
