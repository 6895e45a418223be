#pragma once

// Small text helpers every layer uses (ASCII only: names, paths, option words).

#include <cstdint>
#include <string>
#include <vector>

namespace silk {

std::string Lower(std::string text);        // ASCII lower case
std::string Trim(const std::string& text);  // without leading/trailing " \t\r\n"
bool EndsWith(const std::string& text, const std::string& suffix);  // case-sensitive
// The parts of `text` between commas, empty ones included ("a,,b" -> a, "", b; "" -> one "").
std::vector<std::string> SplitCommas(const std::string& text);
std::string Hex64(uint64_t value);  // 16 lower-case hex digits
// A number as a user writes it on the command line: 0.1, 2, 1e-05 (iostream's default: six
// significant digits), not std::to_string's 0.100000.
std::string ShortNumber(double value);
// The full path of an executable `program` found on $PATH (an empty entry = "."), or "".
std::string FindOnPath(const std::string& program);

}  // namespace silk
