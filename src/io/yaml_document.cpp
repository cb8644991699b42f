#include "io/yaml_document.h"

#include <yaml-cpp/anchor.h>
#include <yaml-cpp/emitterstyle.h>
#include <yaml-cpp/eventhandler.h>
#include <fmt/format.h>

#include <fstream>
#include <sstream>
#include <vector>

#include "skein/core/error.h"

namespace skein {
namespace {

/// Records where each document starts; ignores everything else.
class DocumentStarts : public YAML::EventHandler {
 public:
  std::vector<YAML::Mark> marks;

  void OnDocumentStart(const YAML::Mark& mark) override { marks.push_back(mark); }
  void OnDocumentEnd() override {}
  void OnNull(const YAML::Mark&, YAML::anchor_t) override {}
  void OnAlias(const YAML::Mark&, YAML::anchor_t) override {}
  void OnScalar(const YAML::Mark&, const std::string&, YAML::anchor_t, const std::string&) override {}
  void OnSequenceStart(const YAML::Mark&, const std::string&, YAML::anchor_t, YAML::EmitterStyle::value) override {}
  void OnSequenceEnd() override {}
  void OnMapStart(const YAML::Mark&, const std::string&, YAML::anchor_t, YAML::EmitterStyle::value) override {}
  void OnMapEnd() override {}
};

[[noreturn]] void syntax_error(const std::string& source, const YAML::Mark& mark, const std::string& message) {
  const std::string where =
      mark.is_null() ? std::string() : fmt::format(" at line {}, column {}", mark.line + 1, mark.column + 1);
  throw InputError(source, "", fmt::format("YAML syntax error{}: {}", where, message));
}

/// The number of YAML documents in `text`. A document that consumes nothing (yaml-cpp 0.7
/// then yields the same empty document for ever) is a syntax error at its place.
std::size_t count_documents(const std::string& text, const std::string& source) {
  std::istringstream in(text);
  YAML::Parser parser(in);
  DocumentStarts starts;
  while (parser.HandleNextDocument(starts)) {
    const std::size_t k = starts.marks.size();
    if (k >= 2 && starts.marks[k - 1].pos == starts.marks[k - 2].pos) {
      const YAML::Mark& at = starts.marks[k - 1];
      const auto pos = static_cast<std::size_t>(at.pos);
      syntax_error(source, at,
                   pos < text.size() ? fmt::format("unexpected `{}`", text[pos]) : std::string("unexpected content"));
    }
  }
  return starts.marks.size();
}

}  // namespace


std::string read_input_file(const std::filesystem::path& file, const std::string& what) {
  const std::string source = file.string();
  std::error_code ec;
  if (!std::filesystem::exists(file, ec)) throw InputError(source, "", "file not found");
  if (std::filesystem::is_directory(file, ec)) throw InputError(source, "", "is a directory, expected " + what);
  std::ifstream in(file, std::ios::binary);
  if (!in) throw InputError(source, "", "cannot open the file for reading");
  std::ostringstream text;
  text << in.rdbuf();
  if (in.bad()) throw InputError(source, "", "cannot read the file");
  return text.str();
}

YAML::Node load_yaml_document(const std::string& text, const std::string& source) {
  YAML::Node root(YAML::NodeType::Null);
  try {
    const std::size_t documents = count_documents(text, source);
    if (documents > 1) throw InputError(source, "", fmt::format("expected one YAML document, got {}", documents));
    if (documents == 1) root = YAML::Load(text);
  } catch (const YAML::Exception& e) {
    syntax_error(source, e.mark, e.msg);
  }
  return root;
}

}  // namespace skein
