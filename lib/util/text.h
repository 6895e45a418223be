#pragma once

// Small text helpers every layer uses (ASCII only: names, paths, option words).

#include <string>

namespace silk {

std::string Lower(std::string text);        // ASCII lower case
std::string Trim(const std::string& text);  // without leading/trailing " \t\r\n"
bool EndsWith(const std::string& text, const std::string& suffix);  // case-sensitive
// The full path of an executable `program` found on $PATH (an empty entry = "."), or "".
std::string FindOnPath(const std::string& program);

}  // namespace silk
