#pragma once
// The errors skein reports to its user.
//
// InputError: bad user input — a scenario file, a command-line argument, a measurement
// message. what() reads "<source>: <key>: <message>" (empty parts left out), so the user can
// find and fix the offending value: the source names the file (or message), the key the path
// inside it (`sensing.ranging.sigma_sh_db`, `uavs.start[3]`), the message what was expected.
// MeasurementError: measurements that are structurally invalid for the call they are given
// to (a link naming a node that does not exist, sizes that do not match the links).
#include <stdexcept>
#include <string>

namespace skein {

class InputError : public std::runtime_error {
 public:
  InputError(std::string file, std::string key, std::string message);
  const std::string& file() const { return file_; }
  const std::string& key() const { return key_; }
  const std::string& message() const { return message_; }

 private:
  std::string file_, key_, message_;
};

class MeasurementError : public std::invalid_argument {
 public:
  using std::invalid_argument::invalid_argument;
};

}  // namespace skein
