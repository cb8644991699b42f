#pragma once
// Reading one YAML document of a user's file (scenario and sweep files): the bytes of the
// file, then the document, every failure an InputError naming the source.
#include <yaml-cpp/yaml.h>

#include <filesystem>
#include <string>

namespace skein {

/// The file's bytes. InputError(file) when it is missing, a directory (`what` names the file
/// expected, e.g. "a scenario file") or unreadable.
std::string read_input_file(const std::filesystem::path& file, const std::string& what);

/// The one YAML document of `text` (a null node for an empty text). InputError(source) for a
/// syntax error (with its line and column) or more than one document.
YAML::Node load_yaml_document(const std::string& text, const std::string& source);

}  // namespace skein
