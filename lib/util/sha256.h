#pragma once
// SHA-256 (FIPS 180-4), so that a model file can name the file it started from by a checksum
// anyone can check with sha256sum.

#include <cstddef>
#include <cstdint>
#include <string>

namespace silk {

// Lower-case hex digest of a byte range.
std::string Sha256Hex(const void* data, size_t size);
std::string Sha256Hex(const std::string& bytes);
// Of a whole file; throws silk::Error naming the path when it cannot be read.
std::string Sha256HexOfFile(const std::string& path);

}  // namespace silk
