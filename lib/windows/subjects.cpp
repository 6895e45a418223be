#include "lib/windows/subjects.h"

#include <algorithm>
#include <cctype>
#include <cstdint>
#include <filesystem>
#include <set>
#include <string>

#include "lib/util/error.h"
#include "lib/util/text.h"

namespace silk {

namespace {

bool IsSeparator(char c) { return c == '_' || c == '-' || c == '.' || c == ' '; }

int ParsePositiveInt(const std::string& text, const std::string& what) {
  if (text.empty() || text.size() > 6 ||
      !std::all_of(text.begin(), text.end(), [](char c) { return std::isdigit(c) != 0; })) {
    throw Error(what + ": '" + text + "' is not a subject number");
  }
  return std::stoi(text);
}

// Root-only canonicalisation needs the root to be joint 0 and the only joint without parent.
}  // namespace

int SubjectOfFileName(const std::string& file_name) {
  const std::string name = std::filesystem::path(file_name).filename().string();
  const std::string key = "subject";
  for (size_t pos = name.find(key); pos != std::string::npos; pos = name.find(key, pos + 1)) {
    if (pos > 0 && !IsSeparator(name[pos - 1])) continue;
    size_t end = pos + key.size();
    while (end < name.size() && std::isdigit(static_cast<unsigned char>(name[end]))) ++end;
    if (end == pos + key.size() || end - pos - key.size() > 6) continue;
    if (end < name.size() && !IsSeparator(name[end])) continue;
    return std::stoi(name.substr(pos + key.size(), end - pos - key.size()));
  }
  return -1;
}

std::vector<int> ParseSubjectList(const std::string& text) {
  std::set<int> subjects;
  for (const std::string& part : SplitCommas(text)) {
    const size_t dash = part.find('-');
    const std::string what = "subject list '" + text + "'";
    if (dash == std::string::npos) {
      subjects.insert(ParsePositiveInt(part, what));
    } else {
      const int lo = ParsePositiveInt(part.substr(0, dash), what);
      const int hi = ParsePositiveInt(part.substr(dash + 1), what);
      if (hi < lo) throw Error(what + ": range '" + part + "' is empty");
      if (static_cast<int64_t>(hi) - lo + 1 + static_cast<int64_t>(subjects.size()) > kMaxSubjects)
        throw Error(what + ": more than " + std::to_string(kMaxSubjects) + " subjects");
      for (int s = lo; s <= hi; ++s) subjects.insert(s);
    }
  }
  return std::vector<int>(subjects.begin(), subjects.end());
}

std::string FormatSubjectList(const std::vector<int>& subjects) {
  std::string out;
  for (size_t i = 0; i < subjects.size();) {
    size_t j = i;
    while (j + 1 < subjects.size() && subjects[j + 1] == subjects[j] + 1) ++j;
    if (!out.empty()) out += ",";
    out += std::to_string(subjects[i]);
    if (j > i) out += "-" + std::to_string(subjects[j]);
    i = j + 1;
  }
  return out;
}
}  // namespace silk
