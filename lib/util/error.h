#pragma once

#include <stdexcept>
#include <string>
#include <string_view>

namespace silk {

// The one exception type silk throws for bad input and failed operations. The CLI prints
// what() as a single line; so messages name the file (and line) they are about.
class Error : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Length of the valid UTF-8 sequence at text[i] (1 to 4), or 0 if the bytes there are not one
// (overlong forms, surrogates and code points above U+10FFFF are invalid).
size_t Utf8SequenceLength(std::string_view text, size_t i);
bool IsValidUtf8(std::string_view text);

// `text` safe to print on one line: control characters become \n, \r, \t or \xNN, a backslash
// stays itself, bytes that are not valid UTF-8 become \xNN; everything else is copied. The
// CLI passes every error message through it (docs/conventions.md, "Error messages").
std::string Printable(std::string_view text);

}  // namespace silk
