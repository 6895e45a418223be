// SHA-256 (lib/util/sha256.h) against the FIPS 180-4 example vectors and known digests.

#include <gtest/gtest.h>

#include <string>

#include "lib/util/atomic_file.h"
#include "lib/util/sha256.h"
#include "tests/test_util.h"

namespace silk {
namespace {

TEST(Sha256, EmptyInput) {
  EXPECT_EQ(Sha256Hex(std::string()),
            "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
}

TEST(Sha256, OneBlockMessage) {
  EXPECT_EQ(Sha256Hex(std::string("abc")),
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
}

TEST(Sha256, TwoBlockMessage) {
  EXPECT_EQ(Sha256Hex(std::string("abcdbcdecdefdefgefghfghighijhijkijkljklmklmnlmnomnopnopq")),
            "248d6a61d20638b8e5c026930c3e6039a33ce45964ff2167f6ecedd419db06c1");
}

TEST(Sha256, MessageOf55And56BytesPadsIntoOneAndTwoBlocks) {
  EXPECT_EQ(Sha256Hex(std::string(55, 'a')),
            "9f4390f8d30c2dd92ec9f095b65e2b9ae9b0a925a5258e241c9f1e910f734318");
  EXPECT_EQ(Sha256Hex(std::string(56, 'a')),
            "b35439a4ac6f0948b6d6f9e3c6af0f5f590ce20f1bde7090ef7970686ec6738a");
}

TEST(Sha256, MillionAs) {
  EXPECT_EQ(Sha256Hex(std::string(1000000, 'a')),
            "cdc76e5c9914fb9281a1c7e284d73e67f1809a48a497200e046d39ccc7112cd0");
}

TEST(Sha256, FileDigestEqualsTheBytesDigestAcrossReadBuffers) {
  std::string bytes;
  for (int i = 0; i < 200000; ++i) bytes += static_cast<char>((i * 131 + 7) & 0xff);
  const std::string path = (test::FreshTestDir("sha256") / "file.bin").string();
  WriteFileAtomically(path, bytes);
  EXPECT_EQ(Sha256HexOfFile(path), Sha256Hex(bytes));
}

TEST(Sha256, MissingFileNamesThePath) {
  EXPECT_EQ(test::ErrorOf([] { Sha256HexOfFile("/nonexistent/model.safetensors"); }),
            "/nonexistent/model.safetensors: cannot read the file");
}

}  // namespace
}  // namespace silk
