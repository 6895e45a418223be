#pragma once

// The feature stream: a self-describing, streamable binary file of root-space poses
// (docs/formats.md, "Feature stream", byte by byte). Little-endian:
//   "SILKFEAT" (8 bytes), version u32 (= 1), header length u32, the JSON header (UTF-8),
//   then per frame PoseSize(J) float32 values (features.h layout), nothing else.
// A writer can emit the header and then frames one by one to a pipe (frame_count -1), a
// reader can read frame by frame from a pipe without knowing the count.

#include <cstdint>
#include <iosfwd>
#include <string>

#include "dataio/features.h"
#include "dataio/skeleton.h"

namespace silk {

constexpr char kFeatureStreamMagic[8] = {'S', 'I', 'L', 'K', 'F', 'E', 'A', 'T'};
constexpr uint32_t kFeatureStreamVersion = 1;

struct FeatureStreamHeader {
  Skeleton skeleton;
  double frame_time = 1.0 / 30.0;
  FeatureRig rig;
  int frame_count = -1;  // -1: not known when the header was written (streaming)
};

// The JSON header text of a stream (also what `silk info --json` shows) and its inverse;
// FeatureStreamHeaderOfJson throws silk::Error naming `source_name` for anything malformed.
std::string FeatureStreamHeaderJson(const FeatureStreamHeader& header);
FeatureStreamHeader FeatureStreamHeaderOfJson(const std::string& json,
                                              const std::string& source_name);

class FeatureStreamWriter {
 public:
  // Writes the header at once.
  FeatureStreamWriter(std::ostream& out, const FeatureStreamHeader& header);
  void WriteFrame(const double* pose);  // PoseSize(J) values, stored as float32
  int frames_written() const { return frames_written_; }

 private:
  std::ostream& out_;
  int pose_size_;
  int frames_written_ = 0;
  std::string buffer_;
};

class FeatureStreamReader {
 public:
  // Reads and checks the magic, version and header; throws silk::Error naming `source_name`.
  FeatureStreamReader(std::istream& in, const std::string& source_name);
  const FeatureStreamHeader& header() const { return header_; }
  int pose_size() const { return PoseSize(header_.skeleton.joint_count()); }
  // Reads the next frame into `pose` (pose_size() values). Returns false at the clean end of
  // the stream; throws on a truncated frame, a non-finite value, or a frame count that
  // disagrees with the header's.
  bool ReadFrame(double* pose);
  int frames_read() const { return frames_read_; }

 private:
  std::istream& in_;
  std::string source_name_;
  FeatureStreamHeader header_;
  int frames_read_ = 0;
  std::string buffer_;
};

// A whole stream in memory.
struct FeatureClip {
  FeatureStreamHeader header;  // header.frame_count == poses.rows() once read
  PoseMatrix poses;
};

std::string FormatFeatureStream(const FeatureClip& clip);  // frame_count = poses.rows()
FeatureClip ParseFeatureStream(const std::string& bytes, const std::string& source_name);
FeatureClip ReadFeatureStreamFile(const std::string& path);                     // "-" = stdin
void WriteFeatureStreamFile(const std::string& path, const FeatureClip& clip);  // atomic

// True if the bytes start with the magic.
bool LooksLikeFeatureStream(const std::string& bytes);

}  // namespace silk
